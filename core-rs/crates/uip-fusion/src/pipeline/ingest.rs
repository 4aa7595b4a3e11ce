//! Ingest of one node's IMU and status packets: sequence and reboot tracking, the
//! node-to-host clock map, the node's own IMU sample period, gap bridging, the VQF
//! filter and the processed-sample history the frame clock interpolates.

use std::collections::VecDeque;

use glam::{DQuat, DVec3};
use uip_proto::{ImuBatch, SensorId, Status};

use super::heading::{HeadingLoss, HeadingTracker};
use super::{NodeCalibration, Pipeline};
use crate::orientation::OrientationFilter;
use crate::timing::{ClockMap, SeqEvent, SeqTracker, Unwrap32};

/// One node's processed sample on the host time line. Kept in the sensor's own terms
/// so that a new calibration applies to the whole history at once.
#[derive(Debug, Clone, Copy)]
pub(super) struct NodeSample {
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

/// A node clock that steps back by more than this (s) has rebooted; a smaller step back,
/// or one ahead that neither lost packets nor the host clock explain, is a clock step.
const REBOOT_STEP_BACK_S: f64 = 1.0;

/// A gap longer than this (node time, s) also restarts the filter's gravity estimate
/// ([`OrientationFilter::restart_tilt`]). Measured on a walk (`tests/live_faults.rs`): a
/// 0.3 s gap leaves the wrist's end error 0.9° lower without the restart, 1 s and 5 s
/// gaps 0.5° and 3.3° lower with it.
const TILT_RESTART_GAP_S: f64 = 0.5;

/// Seconds of processed samples kept per node: covers interpolation, calibration
/// windows (a still period or T-pose of a few seconds) and plots.
const HISTORY_S: f64 = 12.0;

/// Shortest and longest IMU sample period a node may declare through its time stamps, s:
/// the LSM6DS family's fastest ODR (6.66 kHz) and [`crate::orientation`]'s limit.
const MIN_SAMPLE_PERIOD_S: f64 = 1.0 / 6667.0;
const MAX_SAMPLE_PERIOD_S: f64 = crate::orientation::MAX_SAMPLE_PERIOD_S;

/// A node's IMU sample period, learnt from its own sample time stamps.
///
/// Nodes do not all sample at the same rate (the firmware runs the LSM6DSO at 104 Hz,
/// the simulator at 100 Hz; any ODR of the family may be configured), and a filter
/// integrating at an assumed rate turns every rotation 4 % too far or short. The first
/// batch with two samples gives the period to within its time stamps' jitter (median
/// interval); every later interval between consecutive samples refines it (mean of the
/// intervals within 25 % of the estimate, so a lost sample inside a batch is not taken
/// for a slower rate).
#[derive(Debug, Clone, Copy, Default)]
struct SamplePeriod {
    sum_us: f64,
    intervals: u64,
}

impl SamplePeriod {
    fn period_us(&self) -> Option<f64> {
        (self.intervals > 0).then(|| self.sum_us / self.intervals as f64)
    }

    /// Learns from the intervals between consecutive time stamps (µs, unwrapped).
    fn observe(&mut self, times_us: &[i64]) {
        let intervals = times_us.windows(2).map(|w| (w[1] - w[0]) as f64);
        let plausible = |d: f64| (MIN_SAMPLE_PERIOD_S * 1e6..=MAX_SAMPLE_PERIOD_S * 1e6).contains(&d);
        let Some(estimate) = self.period_us() else {
            let mut first: Vec<f64> = intervals.filter(|&d| plausible(d)).collect();
            if first.is_empty() {
                return;
            }
            first.sort_by(f64::total_cmp);
            self.sum_us = first[first.len() / 2];
            self.intervals = 1;
            return;
        };
        for d in intervals {
            if (d - estimate).abs() <= 0.25 * estimate {
                self.sum_us += d;
                self.intervals += 1;
            }
        }
    }
}

#[derive(Debug)]
pub(super) struct Node {
    pub(super) id: SensorId,
    unwrap: Unwrap32,
    pub(super) clock: ClockMap,
    pub(super) imu_seq: SeqTracker,
    pub(super) uwb_seq: SeqTracker,
    pub(super) status_seq: SeqTracker,
    period: SamplePeriod,
    /// Built once the node's sample period is known (its first batch of two samples).
    pub(super) filter: Option<OrientationFilter>,
    pub(super) calibration: NodeCalibration,
    pub(super) history: VecDeque<NodeSample>,
    newest_node_us: Option<i64>,
    pub(super) last_heard_host_s: Option<f64>,
    pub(super) status: Option<Status>,
    pub(super) reboots: u32,
    pub(super) imu_samples: u64,
    /// Samples synthesised to bridge gaps (see [`MAX_BRIDGED_GAP_S`]).
    pub(super) imu_bridged: u64,
    /// Samples dropped because the node's sample period was not known yet (a first
    /// batch of one sample).
    pub(super) imu_before_rate: u64,
    /// Newest sample fed to the filter: node time (µs, unwrapped), gyro (rad/s) and
    /// accelerometer (m/s²) before offsets.
    last_input: Option<(i64, DVec3, DVec3)>,
    pub(super) first_sample_host_s: Option<f64>,
    /// Whether the node's heading can be trusted (see [`super::heading`]).
    pub(super) heading: HeadingTracker,
    /// Added to the node's (unwrapped) time stamps, µs: undoes its clock steps.
    clock_shift_us: i64,
    /// Clock steps undone (see [`Node::undo_clock_step`]).
    pub(super) clock_steps: u32,
    /// Host time of the newest IMU batch taken, s.
    last_imu_host_s: Option<f64>,
}

impl Node {
    pub(super) fn new(id: SensorId) -> Self {
        Node {
            id,
            unwrap: Unwrap32::default(),
            clock: ClockMap::new(10.0),
            imu_seq: SeqTracker::default(),
            uwb_seq: SeqTracker::default(),
            status_seq: SeqTracker::default(),
            period: SamplePeriod::default(),
            filter: None,
            calibration: NodeCalibration::default(),
            history: VecDeque::new(),
            newest_node_us: None,
            last_heard_host_s: None,
            status: None,
            reboots: 0,
            imu_samples: 0,
            imu_bridged: 0,
            imu_before_rate: 0,
            last_input: None,
            first_sample_host_s: None,
            heading: HeadingTracker::default(),
            clock_shift_us: 0,
            clock_steps: 0,
            last_imu_host_s: None,
        }
    }

    /// The node's IMU sample period in force, s (`None` before its first batch).
    pub(super) fn sample_period_s(&self) -> Option<f64> {
        self.period.period_us().map(|p| p * 1e-6)
    }

    /// A reboot restarts clocks, sequence numbers, the sample period and the filter;
    /// calibration stays (the node is still strapped on the same way) but the new
    /// filter's heading is its own: lost until re-estimated or recalibrated. The last
    /// status is forgotten, so the new boot's first status is not taken for a second
    /// reboot.
    fn reboot(&mut self, host_s: f64) {
        self.unwrap.reset();
        self.clock.reset();
        self.imu_seq.reset();
        self.uwb_seq.reset();
        self.status_seq.reset();
        self.period = SamplePeriod::default();
        self.filter = None;
        self.newest_node_us = None;
        self.last_input = None;
        self.clock_shift_us = 0;
        self.last_imu_host_s = None;
        self.status = None;
        self.reboots += 1;
        self.heading.lose(HeadingLoss::Reboot, host_s);
    }

    /// Node time of raw time stamp `raw_us`, µs: unwrapped, clock steps undone.
    fn node_time_us(&mut self, raw_us: u32) -> i64 {
        self.unwrap.unwrap(raw_us) + self.clock_shift_us
    }

    /// Undoes a step of the node's clock between the newest sample taken and a new batch
    /// (`first_us`..`last_us`, node time) whose sequence number says it follows with
    /// `missing` batches lost, received at `host_s`. Returns the shift applied, µs.
    ///
    /// A step back that is no reboot (under [`REBOOT_STEP_BACK_S`]) would have every
    /// sample up to the old newest dropped as already seen; a step ahead would map the
    /// samples seconds into the future and leave a false gap. Neither is a real gap when
    /// the sequence numbers and the host clock say the batches kept coming: then the new
    /// batch is put where its sequence number says, and the samples stay continuous.
    fn undo_clock_step(&mut self, first_us: i64, last_us: i64, batch_len: usize, missing: u16, host_s: f64) -> i64 {
        let (Some(newest), Some(period_us), Some(prev_host_s)) = (self.newest_node_us, self.period.period_us(), self.last_imu_host_s) else {
            return 0;
        };
        let node_advance_s = (first_us - newest) as f64 * 1e-6;
        let host_advance_s = (host_s - prev_host_s).max(0.0);
        // Lost batches explain a gap; so does the host clock having moved on as far.
        let slack_s = if missing == 0 { MAX_BRIDGED_GAP_S } else { REBOOT_STEP_BACK_S };
        let stepped_back = last_us <= newest;
        let stepped_ahead = node_advance_s > host_advance_s + slack_s;
        if !(stepped_back || stepped_ahead) {
            return 0;
        }
        let expected_us = (period_us * (1.0 + f64::from(missing) * batch_len as f64)).round() as i64;
        let shift = newest + expected_us - first_us;
        self.clock_shift_us += shift;
        self.clock_steps += 1;
        shift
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
    ///
    /// VQF integrates over its fixed construction period; the rate is scaled by this
    /// sample's own interval over that period, so the integrated angle follows the
    /// node's time stamps (jitter telescopes: the angles of a run of samples sum to the
    /// rate times the run's true span) and a refined period estimate needs no new filter.
    fn process(&mut self, node_us: i64, gyr_raw: DVec3, acc_raw: DVec3) {
        let (Some(period_us), Some(filter)) = (self.period.period_us(), self.filter.as_mut()) else { return };
        let offsets = self.calibration.offsets;
        let gyr = offsets.correct_gyr_rad_s(gyr_raw);
        let acc = offsets.correct_acc_mps2(acc_raw);
        let (gyr_interval, interval_us) = match self.last_input {
            Some((prev_us, prev, _)) => {
                let d = (node_us - prev_us) as f64;
                // Outside 0.5–1.5 periods the stamps disagree with the rate (a gap too
                // long to bridge, a glitch): integrate one period, as for a first sample.
                let d = if (0.5 * period_us..=1.5 * period_us).contains(&d) { d } else { period_us };
                (0.5 * (offsets.correct_gyr_rad_s(prev) + gyr), d)
            }
            None => (gyr, period_us),
        };
        let scale = interval_us * 1e-6 / filter.sample_period_s();
        filter.update(gyr_interval * scale, acc);
        let quat_sensor_to_earth = filter.quat_sensor_to_earth();
        let free_acc_earth = filter.free_acc_earth_mps2(acc);
        self.last_input = Some((node_us, gyr_raw, acc_raw));
        self.imu_samples += 1;
        let Some(host_s) = self.clock.to_host(node_us as f64 * 1e-6) else { return };
        let sample = NodeSample { host_s, quat_sensor_to_earth, free_acc_earth, gyr_rad_s: gyr, acc_mps2: acc };
        if self.history.back().is_some_and(|b| b.host_s >= sample.host_s) {
            return; // clock map moved backwards by jitter: keep the history monotonic
        }
        self.first_sample_host_s.get_or_insert(sample.host_s);
        self.history.push_back(sample);
    }

    /// Bridges missing samples between the last one fed and the next one (`node_us`,
    /// raw values) by linear interpolation, on the node's own sample grid.
    /// A longer gap loses the node's heading.
    fn bridge_gap(&mut self, node_us: i64, gyr_raw: DVec3, acc_raw: DVec3, host_s: f64) {
        let (Some((last_us, last_gyr, last_acc)), Some(period_us)) = (self.last_input, self.period.period_us()) else { return };
        let gap_us = (node_us - last_us) as f64;
        if gap_us > MAX_BRIDGED_GAP_S * 1e6 {
            self.heading.lose(HeadingLoss::Gap { seconds: gap_us * 1e-6 }, host_s);
            if gap_us > TILT_RESTART_GAP_S * 1e6 {
                if let Some(f) = self.filter.as_mut() {
                    f.restart_tilt();
                }
            }
            return;
        }
        if gap_us < 1.5 * period_us {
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

    /// Learns the sample period from a batch's time stamps and builds the filter once
    /// the period is known.
    fn learn_period(&mut self, times_us: &[i64]) {
        let mut stamps: Vec<i64> = Vec::with_capacity(times_us.len() + 1);
        // The previous batch's last sample joins the first of this one when they are
        // consecutive: a node sending one sample per batch still gets a rate.
        stamps.extend(self.newest_node_us.filter(|&n| times_us.first().is_some_and(|&f| f > n)));
        stamps.extend_from_slice(times_us);
        self.period.observe(&stamps);
        if self.filter.is_none() {
            if let Some(p) = self.sample_period_s() {
                // The period is checked against the filter's own limits above.
                self.filter = OrientationFilter::try_new(p).ok();
            }
        }
    }

    pub(super) fn newest_host_s(&self) -> Option<f64> {
        self.history.back().map(|s| s.host_s)
    }

    /// True when the node has samples around host time `t` no further apart than the
    /// longest bridged gap: its state at `t` is measured, not held or interpolated
    /// across a gap (the samples before and after a long gap are both real, but nothing
    /// between them is).
    pub(super) fn fresh_at(&self, t: f64) -> bool {
        let idx = self.history.partition_point(|s| s.host_s < t);
        let Some(after) = self.history.get(idx) else { return false };
        match idx.checked_sub(1).and_then(|i| self.history.get(i)) {
            Some(before) => after.host_s - before.host_s <= MAX_BRIDGED_GAP_S,
            None => after.host_s - t <= MAX_BRIDGED_GAP_S,
        }
    }

    /// Host time of the node's first sample after `t`, if any.
    pub(super) fn first_sample_after(&self, t: f64) -> Option<f64> {
        let idx = self.history.partition_point(|s| s.host_s <= t);
        self.history.get(idx).map(|s| s.host_s)
    }

    /// VQF's rest detector (false before the filter exists).
    pub(super) fn resting(&self) -> bool {
        self.filter.as_ref().is_some_and(OrientationFilter::is_resting)
    }

    /// Latest processed gyro and accelerometer samples after offsets.
    pub(super) fn latest_signals(&self) -> Option<(DVec3, DVec3)> {
        self.history.back().map(|s| (s.gyr_rad_s, s.acc_mps2))
    }

    /// Segment orientation and free acceleration in the model world at `t` (slerp /
    /// linear between the two samples around it; held at the ends).
    pub(super) fn at(&self, t: f64) -> Option<(DQuat, DVec3)> {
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

impl Pipeline {
    pub(super) fn push_status(&mut self, id: SensorId, seq: u16, status: &Status, host_s: f64) {
        let node = &mut self.nodes[id.index()];
        if node.status_seq.observe(seq) == SeqEvent::Duplicate {
            return;
        }
        // Uptime back by more than a second: a reboot (the same rule as the IMU clock's).
        if node.status.is_some_and(|old| f64::from(status.uptime_ms) + REBOOT_STEP_BACK_S * 1e3 < f64::from(old.uptime_ms)) {
            node.reboot(host_s);
        }
        node.status = Some(*status);
        node.last_heard_host_s = Some(host_s);
    }

    pub(super) fn push_imu(&mut self, id: SensorId, seq: u16, batch: &ImuBatch, host_s: f64) {
        let node = &mut self.nodes[id.index()];
        let samples = batch.samples();
        let Some(last) = samples.len().checked_sub(1) else {
            node.imu_seq.observe(seq);
            return;
        };
        // A node clock that jumps back by more than a second is a reboot. Checked before
        // the sequence number: a rebooted node restarts its sequence too, and its new
        // batches would otherwise be dropped as duplicates of the old ones.
        let last_us = node.node_time_us(batch.sample_time_us(last));
        if node.newest_node_us.is_some_and(|n| (last_us as f64) < n as f64 - REBOOT_STEP_BACK_S * 1e6) {
            node.reboot(host_s);
            node.node_time_us(batch.sample_time_us(last));
        }
        let event = node.imu_seq.observe(seq);
        let missing = match event {
            SeqEvent::InOrder => 0,
            SeqEvent::Gap(n) => n,
            // A late batch cannot be fed to the filter out of order: it is counted (it
            // fills the loss statistics) and dropped.
            SeqEvent::Duplicate | SeqEvent::Late => return,
        };
        node.last_heard_host_s = Some(host_s);
        let acc_scale = batch.accel_range.mps2_per_lsb();
        let gyr_scale = batch.gyro_range.rad_s_per_lsb();
        let mut times_us: Vec<i64> = (0..samples.len()).map(|i| node.node_time_us(batch.sample_time_us(i))).collect();
        let shift = node.undo_clock_step(times_us[0], times_us[last], samples.len(), missing, host_s);
        times_us.iter_mut().for_each(|t| *t += shift);
        node.last_imu_host_s = Some(host_s);
        node.learn_period(&times_us);
        for (i, (s, &node_us)) in samples.iter().zip(&times_us).enumerate() {
            if node.newest_node_us.is_some_and(|n| node_us <= n) {
                continue; // overlaps what was already processed
            }
            if node.filter.is_none() {
                node.imu_before_rate += 1;
                node.newest_node_us = Some(node_us);
                continue;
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
            node.bridge_gap(node_us, gyr, acc, host_s);
            node.process(node_us, gyr, acc);
        }
        while node.history.front().is_some_and(|f| host_s - f.host_s > HISTORY_S) {
            node.history.pop_front();
        }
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
