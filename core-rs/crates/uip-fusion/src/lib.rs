//! Host-side sensor fusion of the UIP body network (paper §3.2).
//!
//! Raw node packets in, model-ready frames out: per-node orientation (VQF 6D) and
//! calibration, UWB ranging from broadcast timestamps, range calibration and gating,
//! the per-pair EKFs (or one EKF over the whole body) that stabilise distances under
//! occlusion, frame timing at the model rate, and the one definition of the model's
//! input features. See `ARCHITECTURE.md`.

pub mod bench;
pub mod body_ekf;
pub mod calibration;
pub mod frames;
pub mod layout;
mod matrix;
pub mod orientation;
pub mod pipeline;
pub mod pair_ekf;
pub mod replay;
pub mod report;
pub mod uwb;
pub mod timing;
pub mod features;
