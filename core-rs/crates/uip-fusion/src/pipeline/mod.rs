//! The whole host-side fusion: packets in, model-rate frames out.
//!
//! ```text
//! notification bytes ─ decode ─┬─ IMU batch ─ clock map ─ offsets ─ VQF 6D ─ node history
//!                              ├─ UWB report ─ broadcast DS-TWR ─ range cal. ─ gating ─┐
//!                              └─ status                                              │
//! frame clock (60 Hz) ── interpolate nodes ─ calibration ─ pair EKFs (predict + ranges)┘
//!                     └─ Frame { orientations, accelerations, distances, ages } ─ features
//! ```
//!
//! All time comes from the caller: each push carries the host receive time, and
//! [`Pipeline::poll`] the current host time. Live capture passes the wall clock;
//! replay and training pass recorded or simulated times and get identical results.
//!
//! A frame at time `t` is emitted once every node seen recently has delivered samples
//! past `t`, or `max_wait_s` after `t` (whichever is first): a late or vanished node is
//! then held at its last state and flagged stale in the frame, never blocking the body.

mod calibrate;
mod frame_clock;
mod heading;
mod ingest;
mod ranges;
mod stats;

pub use calibrate::{CalibrationError, CalibrationStep, NodeCalibration, MAX_TPOSE_ERROR_DEG};
pub use frame_clock::{Frame, MAX_CATCH_UP_S};
pub use heading::{Heading, HeadingLoss, REESTIMATE_WINDOW_S};
pub use ingest::MAX_BRIDGED_GAP_S;
pub use ranges::RangeCounters;
pub use stats::{DroppedCounters, NodeStats, PairStats, PipelineStats};

use std::collections::VecDeque;

use glam::{DQuat, DVec3};
use uip_body::Pose;
use uip_proto::{Body, DecodeError, Packet, PacketIter, SensorId, PAIR_COUNT, SENSOR_COUNT};

use crate::body_ekf::{BodyEkfConfig, ReplayBodyEkf};
use crate::pair_ekf::{PairEkfConfig, LOS_RANGE_STD_M, NLOS_RANGE_STD_M};
use crate::uwb::gating::PlausibleRanges;
use crate::uwb::range_calibration::RangeCalibration;
use crate::uwb::ranging::BroadcastRanging;
use ingest::Node;
use ranges::{PairState, PendingRange, RoundClock};

/// Model rates a pipeline accepts, Hz: the model runs at 60; far outside this range a
/// frame clock either emits nothing useful or floods its caller.
pub const MIN_MODEL_RATE_HZ: f64 = 10.0;
/// See [`MIN_MODEL_RATE_HZ`].
pub const MAX_MODEL_RATE_HZ: f64 = 240.0;

/// Link quality below which a range counts as occluded: Eq. 11 counts a link as occluded
/// from an occluded fraction of 0.2, and the link-quality byte falls from 230 in the clear
/// by 150 per unit of occluded fraction (`docs/simulator.md`), to 200 at 0.2. At 128, links
/// 0.2-0.68 occluded were fused with line-of-sight confidence, and on three sets of 150
/// train clips the body filter's distances were 1.7 % further off. Real nodes report the
/// DW1000's first-path power fraction in this byte: calibrate it against this.
pub const NLOS_QUALITY_THRESHOLD: u8 = 200;

/// Settings of a [`Pipeline`]. There is no IMU rate: each node's sample period comes
/// from its own time stamps.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Output frame rate, Hz (the model's rate; 60 in the research convention).
    pub model_rate_hz: f64,
    /// Wearer's height, m (normalisation fallback and EKF initial geometry).
    pub body_height_m: f64,
    /// Longest a frame waits for a late node before it is emitted without it, s.
    pub max_wait_s: f64,
    /// A node not heard for this long no longer holds frames back, s.
    pub node_timeout_s: f64,
    /// Raw → true range map (one for all pairs, paper §3.2.3).
    pub range_calibration: RangeCalibration,
    /// Pair EKF tuning.
    pub ekf: PairEkfConfig,
    /// One EKF over the whole body in place of the 15 pair filters (`ekf` then unused),
    /// or `None` for the pair filters. The body filter observes the nodes' shape from all
    /// 15 ranges at once (`crate::body_ekf`): in the realistic simulation its distances
    /// are a third closer to the truth.
    pub body_filter: Option<BodyEkfConfig>,
    /// Range standard deviation in line of sight / occluded, m (paper Eq. 11).
    pub range_sigma_los_m: f64,
    /// See `range_sigma_los_m`.
    pub range_sigma_nlos_m: f64,
    /// Link quality (0..=255) below which a range is treated as occluded (its noise
    /// `range_sigma_nlos_m`). Default [`NLOS_QUALITY_THRESHOLD`].
    pub nlos_quality_threshold: u8,
    /// Re-estimate a lost heading from the body ([`Heading`]); off, a lost heading stays
    /// lost until the next T-pose.
    pub reestimate_heading: bool,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            model_rate_hz: 60.0,
            body_height_m: 1.75,
            max_wait_s: 0.1,
            node_timeout_s: 0.5,
            range_calibration: RangeCalibration::IDENTITY,
            ekf: PairEkfConfig::default(),
            body_filter: None,
            range_sigma_los_m: LOS_RANGE_STD_M,
            range_sigma_nlos_m: NLOS_RANGE_STD_M,
            nlos_quality_threshold: NLOS_QUALITY_THRESHOLD,
            reestimate_heading: true,
        }
    }
}

/// Packets in, frames out. See the module docs.
#[derive(Debug)]
pub struct Pipeline {
    config: PipelineConfig,
    nodes: [Node; SENSOR_COUNT],
    pairs: [PairState; PAIR_COUNT],
    /// The body filter, with [`PipelineConfig::body_filter`], once the first range came.
    body: Option<ReplayBodyEkf>,
    /// Time of the last velocity prior given to the body filter, host s.
    body_prior_host_s: f64,
    ranging: BroadcastRanging,
    plausible: PlausibleRanges,
    pending_ranges: Vec<PendingRange>,
    rounds: RoundClock,
    next_frame_s: Option<f64>,
    ready: VecDeque<Frame>,
    decode_errors: Vec<(&'static str, u64)>,
    /// Pair-filter predictions refused for a non-finite input (shown with the stats).
    predict_refused: u64,
    /// Frames the clock skipped over a host clock jump ([`frame_clock::MAX_CATCH_UP_S`]).
    frames_skipped: u64,
    latest_host_s: f64,
    /// Mount points in the T-pose, model world, m: seed each pair filter's direction.
    tpose_mounts_m: [DVec3; SENSOR_COUNT],
    /// Nominal mount rotations (sensor to segment) of the canonical body.
    nominal_sensor_to_segment: [DQuat; SENSOR_COUNT],
}

impl Pipeline {
    /// A pipeline with no data yet, for the canonical body scaled to
    /// `config.body_height_m`.
    ///
    /// # Errors
    /// If the body height is outside 1.0–2.5 m or not finite.
    pub fn new(config: PipelineConfig) -> Result<Self, PipelineError> {
        let h = config.body_height_m;
        if !(h.is_finite() && (1.0..=2.5).contains(&h)) {
            return Err(PipelineError::BodyHeight(h));
        }
        if !(config.model_rate_hz.is_finite() && (MIN_MODEL_RATE_HZ..=MAX_MODEL_RATE_HZ).contains(&config.model_rate_hz)) {
            return Err(PipelineError::Rate(config.model_rate_hz));
        }
        let body = uip_body::Body::canonical().and_then(|b| b.scaled_to_height(h)).map_err(|e| PipelineError::Body(e.to_string()))?;
        // The pair filters get model-world (y up) accelerations; their orientation-error
        // term needs gravity in that frame, not in VQF's z-up one.
        let mut config = config;
        config.ekf.gravity_world_mps2 = -crate::frames::MODEL_UP * uip_proto::STANDARD_GRAVITY_MPS2;
        let global = body.forward_kinematics(&Pose::rest(DVec3::ZERO));
        let poses = body.sensor_poses(&global);
        let tpose_mounts_m = core::array::from_fn(|i| poses[i].position_m);
        let nominal_sensor_to_segment = core::array::from_fn(|i| body.mount(SensorId::ALL[i]).sensor_to_segment);
        let nodes = SensorId::ALL.map(Node::new);
        let pairs = core::array::from_fn(|_| PairState {
            ekf: None,
            last_range_host_s: None,
            raw_distance_m: f64::NAN,
            quality: 0,
            counters: RangeCounters::default(),
            ranges: 0,
        });
        Ok(Pipeline {
            tpose_mounts_m,
            nominal_sensor_to_segment,
            plausible: PlausibleRanges::default(),
            config,
            nodes,
            pairs,
            body: None,
            body_prior_host_s: f64::NEG_INFINITY,
            ranging: BroadcastRanging::new(),
            pending_ranges: Vec::new(),
            rounds: RoundClock::default(),
            next_frame_s: None,
            ready: VecDeque::new(),
            decode_errors: Vec::new(),
            predict_refused: 0,
            frames_skipped: 0,
            latest_host_s: f64::NEG_INFINITY,
        })
    }

    /// Head–pelvis mount distance of the canonical body in the T-pose at the configured
    /// height, m: what every distance of the model input is divided by
    /// ([`Frame::model_input`], [`crate::features::model_input`]).
    #[must_use]
    pub fn distance_normaliser_m(&self) -> f64 {
        let pair = crate::features::normalising_pair();
        (self.tpose_mounts_m[pair.a().index()] - self.tpose_mounts_m[pair.b().index()]).length()
    }

    /// The configuration in force.
    #[must_use]
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Ingests one notification received at `host_s`. Malformed packets are counted
    /// (by error code) and skipped; the packets before them in the notification are
    /// kept. Returns the first decode error, if any, for the caller's log.
    pub fn push_bytes(&mut self, bytes: &[u8], host_s: f64) -> Option<DecodeError> {
        let mut first_error = None;
        for item in PacketIter::new(bytes) {
            match item {
                Ok(packet) => self.push_packet(&packet, host_s),
                Err(e) => {
                    self.count_decode_error(e.code());
                    first_error.get_or_insert(e);
                }
            }
        }
        first_error
    }

    fn count_decode_error(&mut self, code: &'static str) {
        match self.decode_errors.iter_mut().find(|(c, _)| *c == code) {
            Some((_, n)) => *n += 1,
            None => self.decode_errors.push((code, 1)),
        }
    }

    /// Ingests one decoded packet received at `host_s`.
    pub fn push_packet(&mut self, packet: &Packet<'_>, host_s: f64) {
        if !host_s.is_finite() {
            return;
        }
        self.latest_host_s = self.latest_host_s.max(host_s);
        match &packet.body {
            Body::Gateway(g) => {
                for inner in g.packets() {
                    self.push_packet(&inner, host_s);
                }
            }
            Body::Imu(batch) => self.push_imu(packet.node, packet.seq, batch, host_s),
            Body::UwbTimestamps(report) => self.push_uwb_timestamps(packet.node, packet.seq, report, host_s),
            Body::UwbDistances(report) => self.push_uwb_distances(packet.node, packet.seq, report, host_s),
            Body::Status(status) => self.push_status(packet.node, packet.seq, status, host_s),
        }
    }

    /// Takes the frames emitted so far, oldest first.
    pub fn take_frames(&mut self) -> Vec<Frame> {
        self.ready.drain(..).collect()
    }

    /// Calibration of a node in force.
    #[must_use]
    pub fn calibration(&self, id: SensorId) -> NodeCalibration {
        self.nodes[id.index()].calibration
    }

    /// Offset from a node's clock to host time in force, s (`host = node + offset`): the
    /// windowed minimum of `arrival − node time`, so it includes the link's minimum
    /// latency (see [`crate::timing::ClockMap`]). `None` before the node's first batch.
    /// For tests, which align the simulator's truth with the frames.
    #[cfg(any(test, feature = "test-support"))]
    #[must_use]
    pub fn clock_offset_s(&self, id: SensorId) -> Option<f64> {
        self.nodes[id.index()].clock.to_host(0.0)
    }
}

/// Why a pipeline could not be built.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum PipelineError {
    /// Body height outside 1.0–2.5 m.
    BodyHeight(f64),
    /// Model rate outside [`MIN_MODEL_RATE_HZ`]–[`MAX_MODEL_RATE_HZ`].
    Rate(f64),
    /// The canonical body failed to load or scale.
    Body(String),
}

impl std::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BodyHeight(h) => write!(f, "body height {h} m is outside 1.0–2.5 m"),
            Self::Rate(r) => write!(f, "model rate {r} Hz is outside {MIN_MODEL_RATE_HZ}–{MAX_MODEL_RATE_HZ} Hz"),
            Self::Body(e) => write!(f, "canonical body: {e}"),
        }
    }
}

impl std::error::Error for PipelineError {}
