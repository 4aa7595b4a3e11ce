//! UWB ranging on the host (paper §3.2.3–3.2.4), in the order the data flows:
//!
//! 1. [`ranging`]: pairs the broadcast timestamp reports of the six nodes into
//!    double-sided two-way-ranging exchanges and solves one raw range per pair and round.
//! 2. [`range_calibration`]: the one affine map raw → true range, for all nodes.
//! 3. [`gating`]: drops ranges no human body of 1.5–2.0 m could produce, before the
//!    per-pair EKF ([`crate::pair_ekf`]) sees them.
//!
//! See `ARCHITECTURE.md`, section "UWB and pair EKF", for the design choices.

pub mod gating;
pub mod range_calibration;
pub mod ranging;

pub use gating::{GateConfigError, GateReject, PlausibleRanges};
pub use range_calibration::RangeCalibration;
pub use ranging::{BroadcastRanging, RangingError, RangingStats, RawRange};
