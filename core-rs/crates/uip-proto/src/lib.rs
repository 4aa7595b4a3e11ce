//! Wire format between UIP sensor nodes and the host.
//!
//! One crate, used unchanged by the node firmware (`no_std`, no allocator), the
//! browser (through `uip-wasm`), the training pipeline (through `uip-py`) and the
//! sensor simulator, so that every producer and consumer of packets agrees on every
//! byte. The format is specified in `docs/protocol.md`; byte-level test vectors live in
//! `tests/vectors/protocol.json` at the repository root.
//!
//! Decoding never panics: every malformed input is reported as a [`DecodeError`].
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod ble;
mod bounded;
mod error;
mod imu;
mod packet;
mod sensor;
mod status;
pub mod twr;
mod uwb;
#[cfg(feature = "std")]
pub mod raw_stream;
#[cfg(feature = "serde")]
pub mod view;

pub use bounded::BoundedList;
pub use error::{DecodeError, EncodeError};
pub use imu::{AccelRange, GyroRange, ImuBatch, ImuSample, MAX_IMU_SAMPLES, STANDARD_GRAVITY_MPS2};
pub use packet::{
    crc16, decode, encode, Body, Gateway, GatewayIter, Header, Packet, PacketIter, PacketKind,
    CRC_LEN, HEADER_LEN, MAGIC, MAX_GATEWAY_PACKETS, MAX_PACKET_LEN, VERSION,
};
pub use sensor::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};
pub use status::{ErrorFlags, FirmwareVersion, Status};
pub use twr::DwTimestamp;
pub use uwb::{LinkQuality, RangeEntry, RxEntry, UwbDistances, UwbTimestamps, MAX_PEERS};
