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

use std::collections::VecDeque;

use glam::{DQuat, DVec3};
use uip_proto::{
    Body, DecodeError, ImuBatch, Packet, PacketIter, Pair, SensorId, Status, UwbDistances,
    UwbTimestamps, PAIR_COUNT, SENSOR_COUNT,
};

use uip_body::Pose;

use crate::calibration::{estimate_imu_offsets, ImuOffsets, StillPeriodLimits};
use crate::features::{self, MODEL_INPUT_LEN};
use crate::frames::EARTH_TO_MODEL_WORLD;
use crate::orientation::OrientationFilter;
use crate::pair_ekf::{PairEkf, PairEkfConfig, ReplayPairEkf, MAX_PREDICT_DT_S};
use crate::timing::{ClockMap, SeqEvent, SeqTracker, Unwrap32};
use crate::uwb::gating::PlausibleRanges;
use crate::uwb::range_calibration::RangeCalibration;
use crate::uwb::ranging::{BroadcastRanging, RawRange};

/// Settings of a [`Pipeline`].
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Output frame rate, Hz (the model's rate; 60 in the research convention).
    pub model_rate_hz: f64,
    /// Nominal IMU rate of the nodes, Hz (sets the VQF sample period).
    pub imu_rate_hz: f64,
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
    /// Range standard deviation in line of sight / occluded, m (paper Eq. 11).
    pub range_sigma_los_m: f64,
    /// See `range_sigma_los_m`.
    pub range_sigma_nlos_m: f64,
    /// Link quality (0..=255) below which a range is treated as occluded.
    pub nlos_quality_threshold: u8,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            model_rate_hz: 60.0,
            imu_rate_hz: 100.0,
            body_height_m: 1.75,
            max_wait_s: 0.1,
            node_timeout_s: 0.5,
            range_calibration: RangeCalibration::IDENTITY,
            ekf: PairEkfConfig::default(),
            range_sigma_los_m: 0.051,
            range_sigma_nlos_m: 0.083,
            nlos_quality_threshold: 128,
        }
    }
}

/// Per-node calibration: sensor offsets, the node's heading in the shared body frame and
/// its mount. Identity until a calibration step sets it.
///
/// `R_segment_world = E2W · earth_heading · q_sensor_to_earth · inv(sensor_to_segment)`,
/// with `E2W` the one earth-to-model-world relabelling ([`crate::frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeCalibration {
    /// Subtracted from raw samples before the orientation filter.
    pub offsets: ImuOffsets,
    /// Yaw about earth z that takes this node's own (arbitrary) 6D heading to the shared
    /// body heading: every node's VQF starts with a heading of its own.
    pub earth_heading: DQuat,
    /// Rotation from the sensor frame to the segment frame (as `uip_body::SensorMount`).
    pub sensor_to_segment: DQuat,
}

impl Default for NodeCalibration {
    fn default() -> Self {
        NodeCalibration { offsets: ImuOffsets::ZERO, earth_heading: DQuat::IDENTITY, sensor_to_segment: DQuat::IDENTITY }
    }
}

impl NodeCalibration {
    /// Segment orientation in the model world from the node's 6D orientation.
    #[must_use]
    pub fn segment_to_world(&self, quat_sensor_to_earth: DQuat) -> DQuat {
        (EARTH_TO_MODEL_WORLD * self.earth_heading * quat_sensor_to_earth * self.sensor_to_segment.conjugate()).normalize()
    }

    /// Free acceleration in the model world from the earth-frame one.
    #[must_use]
    pub fn acc_to_world(&self, free_acc_earth_mps2: DVec3) -> DVec3 {
        EARTH_TO_MODEL_WORLD * (self.earth_heading * free_acc_earth_mps2)
    }
}

/// One node's processed sample on the host time line. Kept in the sensor's own terms
/// so that a new calibration applies to the whole history at once.
#[derive(Debug, Clone, Copy)]
struct NodeSample {
    host_s: f64,
    /// 6D orientation, sensor to the node's earth frame.
    quat_sensor_to_earth: DQuat,
    /// Free acceleration, node earth frame, m/s^2.
    free_acc_earth: DVec3,
    /// Sensor signals after offsets (for plots and calibration).
    gyr_rad_s: DVec3,
    acc_mps2: DVec3,
}

/// Longest gap in a node's IMU stream (node time, s) that is bridged with interpolated
/// samples. A lost 40 ms frame (4 samples) is the common case: the gateway forwards
/// only the UWB frames it heard, and 1–5 % of them are lost. Skipping the missing
/// samples would leave a hole in the gyro integration of the rotation made meanwhile,
/// 6° for a wrist swinging at 150°/s, which VQF 6D never recovers in heading. A gap
/// longer than this (a node out of range) is not guessed at.
pub const MAX_BRIDGED_GAP_S: f64 = 0.25;

/// Uncertainty of a gyro bias measured by the still step, rad/s per axis (0.05°/s):
/// the mean of ≥ 1.2 s of samples with 4.3 mdps/√Hz of noise is good to a few mdps;
/// this leaves VQF's motion bias estimation room for the slow drift after it.
const STILL_BIAS_SIGMA_RAD_S: f64 = 0.05 * core::f64::consts::PI / 180.0;

/// Seconds of processed samples kept per node: covers interpolation, calibration
/// windows (a still period or T-pose of a few seconds) and plots.
const HISTORY_S: f64 = 12.0;

#[derive(Debug)]
struct Node {
    id: SensorId,
    unwrap: Unwrap32,
    clock: ClockMap,
    imu_seq: SeqTracker,
    uwb_seq: SeqTracker,
    status_seq: SeqTracker,
    filter: OrientationFilter,
    calibration: NodeCalibration,
    history: VecDeque<NodeSample>,
    newest_node_us: Option<i64>,
    last_heard_host_s: Option<f64>,
    status: Option<Status>,
    reboots: u32,
    imu_samples: u64,
    /// Samples synthesised to bridge gaps (see [`MAX_BRIDGED_GAP_S`]).
    imu_bridged: u64,
    /// Newest sample fed to the filter: node time (µs, unwrapped), gyro (rad/s) and
    /// accelerometer (m/s²) before offsets.
    last_input: Option<(i64, DVec3, DVec3)>,
    first_sample_host_s: Option<f64>,
}

impl Node {
    fn new(id: SensorId, imu_rate_hz: f64) -> Self {
        Node {
            id,
            unwrap: Unwrap32::default(),
            clock: ClockMap::new(10.0),
            imu_seq: SeqTracker::default(),
            uwb_seq: SeqTracker::default(),
            status_seq: SeqTracker::default(),
            filter: OrientationFilter::new(1.0 / imu_rate_hz),
            calibration: NodeCalibration::default(),
            history: VecDeque::new(),
            newest_node_us: None,
            last_heard_host_s: None,
            status: None,
            reboots: 0,
            imu_samples: 0,
            imu_bridged: 0,
            last_input: None,
            first_sample_host_s: None,
        }
    }

    /// A reboot restarts clocks, sequence numbers and the filter; calibration stays
    /// (the node is still strapped on the same way).
    fn reboot(&mut self, imu_rate_hz: f64) {
        self.unwrap.reset();
        self.clock.reset();
        self.imu_seq.reset();
        self.uwb_seq.reset();
        self.status_seq.reset();
        self.filter = OrientationFilter::new(1.0 / imu_rate_hz);
        self.newest_node_us = None;
        self.last_input = None;
        self.reboots += 1;
    }

    /// Feeds one sample (before offsets) to the filter and, once the clock map has
    /// data, the history.
    ///
    /// The filter gets the mean of this and the previous gyro sample. VQF integrates
    /// each rate over the sample period before it (a rectangle rule); fed the
    /// instantaneous rate at the end of that period, its orientation runs half a
    /// sample (5 ms) ahead of the sample's time stamp, 1.2° at 250°/s (measured in
    /// `tests/realistic.rs`). The mean of the two rates is the trapezoid rule: the
    /// orientation then belongs to the sample's own time, as the history records it.
    fn process(&mut self, node_us: i64, gyr_raw: DVec3, acc_raw: DVec3) {
        let offsets = self.calibration.offsets;
        let gyr = offsets.correct_gyr_rad_s(gyr_raw);
        let acc = offsets.correct_acc_mps2(acc_raw);
        let gyr_interval = match self.last_input {
            Some((_, prev, _)) => 0.5 * (offsets.correct_gyr_rad_s(prev) + gyr),
            None => gyr,
        };
        self.filter.update(gyr_interval, acc);
        self.last_input = Some((node_us, gyr_raw, acc_raw));
        self.imu_samples += 1;
        let Some(host_s) = self.clock.to_host(node_us as f64 * 1e-6) else { return };
        let sample = NodeSample {
            host_s,
            quat_sensor_to_earth: self.filter.quat_sensor_to_earth(),
            free_acc_earth: self.filter.free_acc_earth_mps2(acc),
            gyr_rad_s: gyr,
            acc_mps2: acc,
        };
        if self.history.back().is_some_and(|b| b.host_s >= sample.host_s) {
            return; // clock map moved backwards by jitter: keep the history monotonic
        }
        self.first_sample_host_s.get_or_insert(sample.host_s);
        self.history.push_back(sample);
    }

    /// Bridges missing samples between the last one fed and the next one (`node_us`,
    /// raw values) by linear interpolation, on the nominal sample grid.
    fn bridge_gap(&mut self, node_us: i64, gyr_raw: DVec3, acc_raw: DVec3, period_us: f64) {
        let Some((last_us, last_gyr, last_acc)) = self.last_input else { return };
        let gap_us = (node_us - last_us) as f64;
        if gap_us < 1.5 * period_us || gap_us > MAX_BRIDGED_GAP_S * 1e6 {
            return;
        }
        let missing = (gap_us / period_us).round() as i64 - 1;
        for k in 1..=missing {
            let w = k as f64 / (missing + 1) as f64;
            let t_us = last_us + (gap_us * w).round() as i64;
            self.process(t_us, last_gyr.lerp(gyr_raw, w), last_acc.lerp(acc_raw, w));
            self.imu_bridged += 1;
        }
    }

    fn newest_host_s(&self) -> Option<f64> {
        self.history.back().map(|s| s.host_s)
    }

    /// Segment orientation and free acceleration in the model world at `t` (slerp /
    /// linear between the two samples around it; held at the ends).
    fn at(&self, t: f64) -> Option<(DQuat, DVec3)> {
        let idx = self.history.partition_point(|s| s.host_s <= t);
        let (q, a) = match (idx.checked_sub(1).and_then(|i| self.history.get(i)), self.history.get(idx)) {
            (Some(a), Some(b)) => {
                let span = b.host_s - a.host_s;
                let w = if span > 0.0 { ((t - a.host_s) / span).clamp(0.0, 1.0) } else { 0.0 };
                (a.quat_sensor_to_earth.slerp(b.quat_sensor_to_earth, w), a.free_acc_earth.lerp(b.free_acc_earth, w))
            }
            (Some(a), None) => (a.quat_sensor_to_earth, a.free_acc_earth),
            (None, Some(b)) => (b.quat_sensor_to_earth, b.free_acc_earth),
            (None, None) => return None,
        };
        Some((self.calibration.segment_to_world(q), self.calibration.acc_to_world(a)))
    }
}

/// One output frame at the model rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Host time of the frame, s.
    pub time_s: f64,
    /// Segment orientation per sensor, model world (y up).
    pub ori_world: [DQuat; SENSOR_COUNT],
    /// Free acceleration per sensor, model world, m/s^2.
    pub acc_world: [DVec3; SENSOR_COUNT],
    /// Filtered distance per pair, m (NaN until the pair's filter has started).
    pub distance_m: [f64; PAIR_COUNT],
    /// Variance of the filtered distance, m^2.
    pub distance_var_m2: [f64; PAIR_COUNT],
    /// Time since the pair's last accepted range, s (infinite if none yet).
    pub distance_age_s: [f64; PAIR_COUNT],
    /// Latest calibrated raw range per pair, m (NaN if none).
    pub raw_distance_m: [f64; PAIR_COUNT],
    /// Node had no fresh data for this frame (held at its last state, or absent).
    pub node_stale: [bool; SENSOR_COUNT],
}

impl Frame {
    /// The model's input for this frame (see [`crate::features`]).
    #[must_use]
    pub fn model_input(&self, fallback_normaliser_m: f64) -> [f32; MODEL_INPUT_LEN] {
        let ori = self.ori_world.map(glam::DMat3::from_quat);
        let dist = core::array::from_fn(|k| {
            let d = self.distance_m[k];
            if d.is_finite() { d } else { self.raw_distance_m[k] }
        });
        features::model_input(&ori, &self.acc_world, &dist, fallback_normaliser_m)
    }
}

/// Why a range was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RangeCounters {
    /// Ranges accepted into a pair filter.
    pub accepted: u64,
    /// Ranges outside the pair's plausible interval.
    pub implausible: u64,
    /// Ranges the EKF's innovation gate refused.
    pub outliers: u64,
}

#[derive(Debug)]
struct PairState {
    ekf: Option<ReplayPairEkf>,
    last_range_host_s: Option<f64>,
    raw_distance_m: f64,
    quality: u8,
    counters: RangeCounters,
    ranges: u64,
}

/// A range waiting for the frame clock to reach its time.
#[derive(Debug, Clone, Copy)]
struct PendingRange {
    /// When the range was measured, host time line, s ([`RoundClock`]).
    host_s: f64,
    pair: Pair,
    distance_m: f64,
    quality: u8,
}

/// Host time of each recent ranging round, from the nodes' IMU samples.
///
/// A node's frame of round `r` carries the IMU samples read just before its slot and
/// then its ranging report for `r`, so when the report arrives the node's newest sample
/// marks its slot in `r` on the pipeline's time line to within a sample period. The
/// mean over the nodes that reported is the round's time, to a few ms: what a range
/// labelled with round `r` is stamped with, instead of its arrival 40–90 ms later.
#[derive(Debug, Clone, Default)]
struct RoundClock {
    /// (round, sum of slot times, count), indexed by `round % ROUND_SLOTS`.
    slots: [(u16, f64, u32); ROUND_SLOTS],
}

/// Rounds remembered by [`RoundClock`] (0.64 s at 25 Hz: ranges are solved within 3).
const ROUND_SLOTS: usize = 16;

impl RoundClock {
    fn observe(&mut self, round: u16, host_s: f64) {
        let slot = &mut self.slots[round as usize % ROUND_SLOTS];
        if slot.0 != round || slot.2 == 0 {
            *slot = (round, 0.0, 0);
        }
        slot.1 += host_s;
        slot.2 += 1;
    }

    fn time_of(&self, round: u16) -> Option<f64> {
        let (r, sum, n) = self.slots[round as usize % ROUND_SLOTS];
        (r == round && n > 0).then(|| sum / f64::from(n))
    }
}

/// Packets in, frames out. See the module docs.
#[derive(Debug)]
pub struct Pipeline {
    config: PipelineConfig,
    nodes: [Node; SENSOR_COUNT],
    pairs: [PairState; PAIR_COUNT],
    ranging: BroadcastRanging,
    plausible: PlausibleRanges,
    pending_ranges: Vec<PendingRange>,
    rounds: RoundClock,
    next_frame_s: Option<f64>,
    ready: VecDeque<Frame>,
    decode_errors: Vec<(&'static str, u64)>,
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
        if !(config.model_rate_hz.is_finite() && config.model_rate_hz > 0.0 && config.imu_rate_hz.is_finite() && config.imu_rate_hz > 1.0) {
            return Err(PipelineError::Rate);
        }
        let body = uip_body::Body::canonical().and_then(|b| b.scaled_to_height(h)).map_err(|e| PipelineError::Body(e.to_string()))?;
        // The pair filters get model-world (y up) accelerations; their orientation-error
        // term needs gravity in that frame, not in VQF's z-up one.
        let mut config = config;
        config.ekf.gravity_world_mps2 = -crate::frames::MODEL_UP * crate::orientation::GRAVITY_MPS2;
        let global = body.forward_kinematics(&Pose::rest(DVec3::ZERO));
        let poses = body.sensor_poses(&global);
        let tpose_mounts_m = core::array::from_fn(|i| poses[i].position_m);
        let nominal_sensor_to_segment = core::array::from_fn(|i| body.mount(uip_body::Sensor::ALL[i]).sensor_to_segment);
        let nodes = SensorId::ALL.map(|id| Node::new(id, config.imu_rate_hz));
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
            ranging: BroadcastRanging::new(),
            pending_ranges: Vec::new(),
            rounds: RoundClock::default(),
            next_frame_s: None,
            ready: VecDeque::new(),
            decode_errors: Vec::new(),
            latest_host_s: f64::NEG_INFINITY,
        })
    }

    /// Head–pelvis mount distance of the canonical body at the configured height, m: the
    /// distance normaliser until the pair filter has a measurement
    /// ([`Frame::model_input`]).
    #[must_use]
    pub fn normaliser_fallback_m(&self) -> f64 {
        (self.tpose_mounts_m[SensorId::Head.index()] - self.tpose_mounts_m[SensorId::Pelvis.index()]).length()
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

    fn push_status(&mut self, id: SensorId, seq: u16, status: &Status, host_s: f64) {
        let rate = self.config.imu_rate_hz;
        let node = &mut self.nodes[id.index()];
        if node.status_seq.observe(seq) == SeqEvent::Duplicate {
            return;
        }
        if node.status.is_some_and(|old| status.uptime_ms < old.uptime_ms) {
            node.reboot(rate);
        }
        node.status = Some(*status);
        node.last_heard_host_s = Some(host_s);
    }

    fn push_imu(&mut self, id: SensorId, seq: u16, batch: &ImuBatch, host_s: f64) {
        let rate = self.config.imu_rate_hz;
        let node = &mut self.nodes[id.index()];
        let event = node.imu_seq.observe(seq);
        if matches!(event, SeqEvent::Duplicate | SeqEvent::Late) {
            // A late batch cannot be fed to the filter out of order: it is counted (it
            // fills the loss statistics) and dropped.
            return;
        }
        node.last_heard_host_s = Some(host_s);
        let acc_scale = batch.accel_range.mps2_per_lsb();
        let gyr_scale = batch.gyro_range.rad_s_per_lsb();
        let samples = batch.samples();
        let Some(last) = samples.len().checked_sub(1) else { return };
        // A node clock that jumps back by more than a second is a reboot.
        let last_us = node.unwrap.unwrap(batch.sample_time_us(last));
        if node.newest_node_us.is_some_and(|n| last_us < n - 1_000_000) {
            node.reboot(rate);
            node.unwrap.unwrap(batch.sample_time_us(last));
        }
        let period_us = 1e6 / rate;
        for (i, s) in samples.iter().enumerate() {
            let node_us = node.unwrap.unwrap(batch.sample_time_us(i));
            if node.newest_node_us.is_some_and(|n| node_us <= n) {
                continue; // overlaps what was already processed
            }
            node.newest_node_us = Some(node_us);
            // The last sample of the batch is the freshest: the one the link delay
            // applies to. Provisional until the clock map has data; refined as batches
            // arrive.
            if i == last || node.clock.to_host(0.0).is_none() {
                node.clock.observe(node_us as f64 * 1e-6, host_s);
            }
            let gyr = DVec3::new(s.gyr[0] as f64, s.gyr[1] as f64, s.gyr[2] as f64) * gyr_scale;
            let acc = DVec3::new(s.acc[0] as f64, s.acc[1] as f64, s.acc[2] as f64) * acc_scale;
            node.bridge_gap(node_us, gyr, acc, period_us);
            node.process(node_us, gyr, acc);
        }
        while node.history.front().is_some_and(|f| host_s - f.host_s > HISTORY_S) {
            node.history.pop_front();
        }
    }

    fn push_uwb_timestamps(&mut self, id: SensorId, seq: u16, report: &UwbTimestamps, host_s: f64) {
        let node = &mut self.nodes[id.index()];
        if node.uwb_seq.observe(seq) == SeqEvent::Duplicate {
            return;
        }
        node.last_heard_host_s = Some(host_s);
        let t = node.newest_host_s().unwrap_or(host_s);
        if node.newest_host_s().is_some() {
            self.rounds.observe(report.round, t);
        }
        if let Ok(ranges) = self.ranging.push(id, report) {
            for r in ranges {
                let at = self.rounds.time_of(r.round).unwrap_or(t);
                self.queue_range(r, at);
            }
        }
    }

    fn push_uwb_distances(&mut self, id: SensorId, seq: u16, report: &UwbDistances, host_s: f64) {
        let node = &mut self.nodes[id.index()];
        if node.uwb_seq.observe(seq) == SeqEvent::Duplicate {
            return;
        }
        node.last_heard_host_s = Some(host_s);
        let t = node.newest_host_s().unwrap_or(host_s);
        // The report rides in the node's frame of the round after the one it is about.
        if node.newest_host_s().is_some() {
            self.rounds.observe(report.round.wrapping_add(1), t);
        }
        let at = self.rounds.time_of(report.round).unwrap_or(t);
        for e in report.entries() {
            if let Some(pair) = Pair::new(id, e.peer) {
                let r = RawRange { pair, distance_m: e.distance_mm as f64 * 1e-3, quality: e.quality, round: report.round };
                self.queue_range(r, at);
            }
        }
    }

    fn queue_range(&mut self, r: RawRange, host_s: f64) {
        let distance_m = self.config.range_calibration.apply(r.distance_m);
        let p = &mut self.pairs[r.pair.index()];
        p.ranges += 1;
        if self.plausible.check(r.pair, distance_m).is_err() {
            p.counters.implausible += 1;
            return;
        }
        p.raw_distance_m = distance_m;
        p.quality = r.quality.0;
        self.pending_ranges.push(PendingRange { host_s, pair: r.pair, distance_m, quality: r.quality.0 });
    }

    /// Nodes that currently hold frames back: heard within the timeout.
    fn active(&self, now_s: f64) -> [bool; SENSOR_COUNT] {
        core::array::from_fn(|i| {
            self.nodes[i].last_heard_host_s.is_some_and(|t| now_s - t <= self.config.node_timeout_s)
                && !self.nodes[i].history.is_empty()
        })
    }

    /// Emits every frame due by host time `now_s`; returns how many are ready.
    pub fn poll(&mut self, now_s: f64) -> usize {
        if !now_s.is_finite() {
            return self.ready.len();
        }
        let now_s = now_s.max(self.latest_host_s);
        let dt = 1.0 / self.config.model_rate_hz;
        if self.next_frame_s.is_none() {
            // Start the frame clock at the first moment every node seen so far has data.
            let starts: Vec<f64> = self.nodes.iter().filter_map(|n| n.first_sample_host_s).collect();
            if let Some(start) = starts.iter().cloned().reduce(f64::max) {
                self.next_frame_s = Some(start);
            } else {
                return self.ready.len();
            }
        }
        loop {
            let Some(t) = self.next_frame_s else { break };
            let active = self.active(now_s);
            let all_fresh = (0..SENSOR_COUNT).all(|i| !active[i] || self.nodes[i].newest_host_s().is_some_and(|n| n >= t));
            let any_data = self.nodes.iter().any(|n| !n.history.is_empty());
            if !any_data || !(all_fresh || now_s >= t + self.config.max_wait_s) || t > now_s + dt {
                break;
            }
            if !(0..SENSOR_COUNT).any(|i| active[i]) && now_s >= t + self.config.node_timeout_s {
                // Everyone vanished: stop the clock rather than emit frames of nothing;
                // restart when data flows again.
                self.next_frame_s = None;
                for n in &mut self.nodes {
                    n.first_sample_host_s = None;
                }
                break;
            }
            let frame = self.make_frame(t);
            self.ready.push_back(frame);
            self.next_frame_s = Some(t + dt);
        }
        self.ready.len()
    }

    fn make_frame(&mut self, t: f64) -> Frame {
        let mut ori_world = [DQuat::IDENTITY; SENSOR_COUNT];
        let mut acc_world = [DVec3::ZERO; SENSOR_COUNT];
        let mut node_stale = [true; SENSOR_COUNT];
        for (i, n) in self.nodes.iter().enumerate() {
            if let Some((q, a)) = n.at(t) {
                ori_world[i] = q;
                acc_world[i] = a;
                node_stale[i] = !n.newest_host_s().is_some_and(|newest| newest >= t);
            }
        }
        // Pair filters: predict to t, then apply the ranges measured up to t in time order.
        self.pending_ranges.sort_by(|a, b| a.host_s.total_cmp(&b.host_s));
        let due = self.pending_ranges.partition_point(|r| r.host_s <= t);
        let due_ranges: Vec<PendingRange> = self.pending_ranges.drain(..due).collect();
        for pair in Pair::all() {
            let (i, j) = (pair.a().index(), pair.b().index());
            let state = &mut self.pairs[pair.index()];
            if let Some(ekf) = state.ekf.as_mut() {
                if !(node_stale[i] && node_stale[j]) {
                    if t - ekf.time_s() > MAX_PREDICT_DT_S {
                        // Both nodes were gone too long to predict through: start over.
                        state.ekf = None;
                        continue;
                    }
                    // Non-finite accelerations are refused with the state kept.
                    let _ = ekf.predict_to(t, acc_world[i], acc_world[j]);
                    let _ = ekf.set_orientations(ori_world[i], ori_world[j]);
                }
            }
        }
        for r in due_ranges {
            let state = &mut self.pairs[r.pair.index()];
            let nlos = r.quality != 0 && r.quality < self.config.nlos_quality_threshold;
            let sigma = if nlos { self.config.range_sigma_nlos_m } else { self.config.range_sigma_los_m };
            match state.ekf.as_mut() {
                None => {
                    let (a, b) = (r.pair.a().index(), r.pair.b().index());
                    let dir = (self.tpose_mounts_m[b] - self.tpose_mounts_m[a]).normalize_or(DVec3::X);
                    state.ekf = PairEkf::new(dir * r.distance_m.max(0.05), self.config.ekf).ok().map(|f| ReplayPairEkf::new(f, t));
                    state.counters.accepted += 1;
                    state.last_range_host_s = Some(r.host_s);
                }
                Some(ekf) => {
                    if ekf.update_range(r.host_s, r.distance_m, sigma * sigma).is_ok_and(|o| o.is_fused()) {
                        state.counters.accepted += 1;
                        state.last_range_host_s = Some(r.host_s);
                    } else {
                        state.counters.outliers += 1;
                    }
                }
            }
        }
        let mut distance_m = [f64::NAN; PAIR_COUNT];
        let mut distance_var_m2 = [f64::INFINITY; PAIR_COUNT];
        let mut distance_age_s = [f64::INFINITY; PAIR_COUNT];
        let mut raw_distance_m = [f64::NAN; PAIR_COUNT];
        for (k, state) in self.pairs.iter().enumerate() {
            if let Some(ekf) = &state.ekf {
                distance_m[k] = ekf.filter().distance_m();
                distance_var_m2[k] = ekf.filter().distance_variance_m2();
            }
            if let Some(last) = state.last_range_host_s {
                distance_age_s[k] = (t - last).max(0.0);
            }
            raw_distance_m[k] = state.raw_distance_m;
        }
        Frame { time_s: t, ori_world, acc_world, distance_m, distance_var_m2, distance_age_s, raw_distance_m, node_stale }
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
    #[must_use]
    pub fn clock_offset_s(&self, id: SensorId) -> Option<f64> {
        self.nodes[id.index()].clock.to_host(0.0)
    }

    /// Replaces a node's calibration (e.g. restored from a recording). Applies to samples
    /// processed from now on.
    pub fn set_calibration(&mut self, id: SensorId, calibration: NodeCalibration) {
        self.nodes[id.index()].calibration = calibration;
    }

    /// Health and counters of every node and pair, at host time `now_s`.
    #[must_use]
    pub fn stats(&self, now_s: f64) -> PipelineStats {
        let nodes = core::array::from_fn(|i| {
            let n = &self.nodes[i];
            let span = match (n.history.front(), n.history.back()) {
                (Some(a), Some(b)) if b.host_s - a.host_s > 0.5 => Some((n.history.len() - 1) as f64 / (b.host_s - a.host_s)),
                _ => None,
            };
            NodeStats {
                id: n.id,
                imu_packets: n.imu_seq.received,
                imu_lost: n.imu_seq.lost,
                duplicates: n.imu_seq.duplicates + n.uwb_seq.duplicates + n.status_seq.duplicates,
                reordered: n.imu_seq.reordered + n.uwb_seq.reordered,
                uwb_packets: n.uwb_seq.received,
                uwb_lost: n.uwb_seq.lost,
                imu_samples: n.imu_samples,
                imu_bridged: n.imu_bridged,
                imu_rate_hz: span,
                last_heard_s_ago: n.last_heard_host_s.map(|t| (now_s - t).max(0.0)),
                status: n.status,
                reboots: n.reboots,
                resting: n.filter.is_resting(),
                latest_gyr_rad_s: n.history.back().map(|s| s.gyr_rad_s),
                latest_acc_mps2: n.history.back().map(|s| s.acc_mps2),
            }
        });
        let pairs = core::array::from_fn(|k| {
            let p = &self.pairs[k];
            PairStats {
                pair: Pair::from_index(k).unwrap_or_else(|| unreachable!()),
                ranges: p.ranges,
                counters: p.counters,
                raw_distance_m: p.raw_distance_m,
                distance_m: p.ekf.as_ref().map(|e| e.filter().distance_m()),
                quality: p.quality,
                age_s: p.last_range_host_s.map(|t| (now_s - t).max(0.0)),
            }
        });
        PipelineStats { nodes, pairs, decode_errors: self.decode_errors.clone() }
    }

    /// Processed samples of a node between host times `from_s` and `to_s`
    /// (sensor-to-earth orientation, gyro, accelerometer), for calibration steps.
    pub fn window(&self, id: SensorId, from_s: f64, to_s: f64) -> impl Iterator<Item = (f64, DQuat, DVec3, DVec3)> + '_ {
        self.nodes[id.index()]
            .history
            .iter()
            .filter(move |s| s.host_s >= from_s && s.host_s <= to_s)
            .map(|s| (s.host_s, s.quat_sensor_to_earth, s.gyr_rad_s, s.acc_mps2))
    }
}

/// Counters and health of one node.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeStats {
    /// Which node.
    pub id: SensorId,
    /// IMU batches received.
    pub imu_packets: u64,
    /// IMU batches missing.
    pub imu_lost: u64,
    /// Duplicates dropped (all kinds).
    pub duplicates: u64,
    /// Late packets (all kinds).
    pub reordered: u64,
    /// Ranging reports received.
    pub uwb_packets: u64,
    /// Ranging reports missing.
    pub uwb_lost: u64,
    /// IMU samples processed (bridged ones included).
    pub imu_samples: u64,
    /// IMU samples interpolated across gaps of lost batches ([`MAX_BRIDGED_GAP_S`]).
    pub imu_bridged: u64,
    /// Measured sample rate over the history, Hz.
    pub imu_rate_hz: Option<f64>,
    /// Seconds since anything was heard.
    pub last_heard_s_ago: Option<f64>,
    /// Latest status report.
    pub status: Option<Status>,
    /// Reboots detected.
    pub reboots: u32,
    /// VQF rest detector.
    pub resting: bool,
    /// Latest gyro sample after offsets, rad/s.
    pub latest_gyr_rad_s: Option<DVec3>,
    /// Latest accelerometer sample after offsets, m/s^2.
    pub latest_acc_mps2: Option<DVec3>,
}

/// Counters and state of one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PairStats {
    /// Which pair.
    pub pair: Pair,
    /// Ranges received.
    pub ranges: u64,
    /// What happened to them.
    pub counters: RangeCounters,
    /// Latest calibrated raw range, m.
    pub raw_distance_m: f64,
    /// Filtered distance, m.
    pub distance_m: Option<f64>,
    /// Latest link quality byte.
    pub quality: u8,
    /// Seconds since the last accepted range.
    pub age_s: Option<f64>,
}

/// Everything the status panel shows.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineStats {
    /// Per node.
    pub nodes: [NodeStats; SENSOR_COUNT],
    /// Per pair.
    pub pairs: [PairStats; PAIR_COUNT],
    /// Malformed packets by error code.
    pub decode_errors: Vec<(&'static str, u64)>,
}

/// Why a pipeline could not be built.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum PipelineError {
    /// Body height outside 1.0–2.5 m.
    BodyHeight(f64),
    /// Model or IMU rate not positive and finite.
    Rate,
    /// The canonical body failed to load or scale.
    Body(String),
}

impl std::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BodyHeight(h) => write!(f, "body height {h} m is outside 1.0–2.5 m"),
            Self::Rate => write!(f, "model and IMU rates must be positive"),
            Self::Body(e) => write!(f, "canonical body: {e}"),
        }
    }
}

impl std::error::Error for PipelineError {}

/// The guided calibration steps, in the order a user performs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationStep {
    /// Nodes lying still (or worn, standing still): gyro and accelerometer offsets.
    Still,
    /// Standing in a T-pose, facing forward: each node's heading and mount.
    TPose,
    /// Standing facing the direction that should be the avatar's forward: re-zeroes the
    /// shared heading from the pelvis node (also corrects heading drift later).
    Heading,
}

impl CalibrationStep {
    /// Step for its name (`still`, `tpose`, `heading`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "still" => Some(Self::Still),
            "tpose" => Some(Self::TPose),
            "heading" => Some(Self::Heading),
            _ => None,
        }
    }

    /// Name of the step.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Still => "still",
            Self::TPose => "tpose",
            Self::Heading => "heading",
        }
    }
}

/// Why a calibration step was rejected; the message tells the user what to do.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CalibrationError {
    /// A node delivered no samples in the window.
    NoData(SensorId),
    /// A node moved during a step that needs stillness.
    Moved {
        /// Which node.
        node: SensorId,
        /// What the still-period check said.
        detail: String,
    },
    /// A segment is too far from the T-pose.
    NotInTPose {
        /// Which node.
        node: SensorId,
        /// Angle between its segment and the T-pose, degrees.
        off_by_deg: f64,
    },
    /// The pelvis node's forward direction is too steep to define a heading.
    HeadingUndefined,
}

impl std::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoData(n) => write!(f, "no data from the {} node during the step: check it is connected", n.name()),
            Self::Moved { node, detail } => write!(f, "the {} node moved ({detail}): hold still and repeat", node.name()),
            Self::NotInTPose { node, off_by_deg } => write!(
                f,
                "the {} segment is {off_by_deg:.0}° away from a T-pose: stand upright, arms straight out sideways, palms down, and repeat",
                node.name()
            ),
            Self::HeadingUndefined => write!(f, "the pelvis node is not upright: stand straight and repeat"),
        }
    }
}

impl std::error::Error for CalibrationError {}

/// Largest angle (deg) between a segment and its T-pose orientation (after the node's
/// own heading is solved) that the T-pose step accepts: strap-on misalignment is well
/// below it, an arm hanging down or raised forward is far above.
pub const MAX_TPOSE_ERROR_DEG: f64 = 35.0;

impl Pipeline {
    /// Runs one calibration step on the samples of every node between host times
    /// `from_s` and `to_s`; on success the new calibration applies at once (to the
    /// history too, except offsets, which need new samples through the filter).
    ///
    /// # Errors
    /// The first node that fails the step, with the reason; nothing is changed then.
    pub fn calibrate(&mut self, step: CalibrationStep, from_s: f64, to_s: f64) -> Result<(), CalibrationError> {
        let period = 1.0 / self.config.imu_rate_hz;
        let mut windows: Vec<Vec<(f64, DQuat, DVec3, DVec3)>> = Vec::with_capacity(SENSOR_COUNT);
        for id in SensorId::ALL {
            let w: Vec<_> = self.window(id, from_s, to_s).collect();
            if w.is_empty() {
                return Err(CalibrationError::NoData(id));
            }
            windows.push(w);
        }
        // Every step is performed holding still: check that first.
        let mut offsets = [ImuOffsets::ZERO; SENSOR_COUNT];
        for id in SensorId::ALL {
            let w = &windows[id.index()];
            let gyr: Vec<DVec3> = w.iter().map(|s| s.2).collect();
            let acc: Vec<DVec3> = w.iter().map(|s| s.3).collect();
            let limits = StillPeriodLimits { min_duration_s: (to_s - from_s).min(1.5) * 0.8, ..StillPeriodLimits::default() };
            offsets[id.index()] = estimate_imu_offsets(&gyr, &acc, period, &limits)
                .map_err(|e| CalibrationError::Moved { node: id, detail: e.to_string() })?;
        }
        match step {
            CalibrationStep::Still => {
                for (node, extra) in self.nodes.iter_mut().zip(offsets) {
                    let o = &mut node.calibration.offsets;
                    o.gyr_bias_rad_s += extra.gyr_bias_rad_s;
                    o.acc_offset_mps2 += extra.acc_offset_mps2;
                    // VQF has been estimating the same bias during the still period (its
                    // rest bias estimation): the input is now corrected by the measured
                    // mean, so the filter's own estimate restarts from zero, or the bias
                    // would be subtracted twice.
                    node.filter.set_gyro_bias(DVec3::ZERO, STILL_BIAS_SIGMA_RAD_S);
                }
            }
            CalibrationStep::TPose => {
                // In the T-pose every segment is aligned with the world (SMPL rest): solve
                // each node's heading as the yaw that best explains its orientation with
                // the nominal mount, then take the exact mount from that heading.
                let mut solved = [(DQuat::IDENTITY, DQuat::IDENTITY); SENSOR_COUNT];
                for id in SensorId::ALL {
                    let i = id.index();
                    let q = mean_quat(windows[i].iter().map(|s| s.1));
                    let nominal = self.nominal_sensor_to_segment[i];
                    // Wanted: E2W · H · q · inv(M) = I  =>  H = inv(E2W) · M · inv(q).
                    let target = EARTH_TO_MODEL_WORLD.conjugate() * nominal * q.conjugate();
                    let heading = yaw_about_z(target);
                    let implied = EARTH_TO_MODEL_WORLD * heading * q * nominal.conjugate();
                    let off_by_deg = implied.angle_between(DQuat::IDENTITY).to_degrees();
                    if off_by_deg > MAX_TPOSE_ERROR_DEG {
                        return Err(CalibrationError::NotInTPose { node: id, off_by_deg });
                    }
                    let mount = (EARTH_TO_MODEL_WORLD * heading * q).normalize();
                    solved[i] = (heading, mount);
                }
                for (node, (heading, mount)) in self.nodes.iter_mut().zip(solved) {
                    node.calibration.earth_heading = heading;
                    node.calibration.sensor_to_segment = mount;
                }
                self.reset_pair_filters();
            }
            CalibrationStep::Heading => {
                let p = SensorId::Pelvis.index();
                let q = mean_quat(windows[p].iter().map(|s| s.1));
                let seg = self.nodes[p].calibration.segment_to_world(q);
                let forward = seg * DVec3::Z;
                let horizontal = DVec3::new(forward.x, 0.0, forward.z);
                if horizontal.length() < 0.5 {
                    return Err(CalibrationError::HeadingUndefined);
                }
                // Rotate the whole body about the vertical so the pelvis faces +z.
                let yaw_world = -forward.x.atan2(forward.z);
                // The same yaw about earth z (E2W maps earth z to world y).
                let yaw_earth = DQuat::from_rotation_z(yaw_world);
                for node in &mut self.nodes {
                    node.calibration.earth_heading = (yaw_earth * node.calibration.earth_heading).normalize();
                }
                self.reset_pair_filters();
            }
        }
        Ok(())
    }

    /// Restarts the pair filters (their relative positions live in the world frame,
    /// which a heading change rotates).
    fn reset_pair_filters(&mut self) {
        for p in &mut self.pairs {
            p.ekf = None;
        }
    }
}

/// Rotation about z closest to `q`: its yaw (swing-twist decomposition about z).
fn yaw_about_z(q: DQuat) -> DQuat {
    let twist = DQuat::from_xyzw(0.0, 0.0, q.z, q.w);
    if twist.length_squared() < 1e-12 {
        DQuat::IDENTITY
    } else {
        twist.normalize()
    }
}

/// Mean of nearby unit quaternions (sign-aligned sum, normalised): adequate for the
/// small spread of a held pose.
fn mean_quat(qs: impl Iterator<Item = DQuat>) -> DQuat {
    let mut first: Option<DQuat> = None;
    let mut sum = glam::DVec4::ZERO;
    for q in qs {
        let f = *first.get_or_insert(q);
        let v = glam::DVec4::from(q);
        sum += if f.dot(q) < 0.0 { -v } else { v };
    }
    if sum.length_squared() < 1e-24 {
        DQuat::IDENTITY
    } else {
        DQuat::from_vec4(sum.normalize())
    }
}
