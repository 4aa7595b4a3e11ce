//! `uip relay`: the app's pose frames out to the tools people use, live.
//!
//! A browser cannot send UDP, so the app streams its pose frames over a localhost
//! WebSocket to this relay, which turns each frame into OSC and sends it on: the VMC
//! protocol (VSeeFace, Warudo, VNyan, Blender through VMC4B, Unity through EVMC4U) and
//! VRChat's OSC trackers. docs/stream.md has the wire format, the frame change, the
//! bones and trackers sent, and the receivers it was written against.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod frame;
pub mod pacer;
pub mod server;
pub mod unity;
pub mod vmc;
pub mod vrchat;

pub use server::{serve, RelayConfig};
