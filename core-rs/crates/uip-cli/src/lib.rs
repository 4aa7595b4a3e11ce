//! The `uip` command line, as a library so that subcommands can be tested directly.
//!
//! One module per subcommand, each exposing a `clap::Args` struct and a `run` function
//! returning its own error enum; `main.rs` only parses and dispatches.

pub mod bench;
pub mod broad;
pub mod npz;
pub mod orient;
pub mod relay;
