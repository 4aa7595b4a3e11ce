//! The UWB side: ranging reports to timed ranges (broadcast DS-TWR, range calibration,
//! plausibility gating), and the filters they update at each frame: the per-pair EKFs,
//! or one body EKF ([`super::PipelineConfig::body_filter`]).

use glam::{DQuat, DVec3};
use uip_proto::{Pair, SensorId, UwbDistances, UwbTimestamps, PAIR_COUNT, SENSOR_COUNT};

use super::Pipeline;
use crate::body_ekf::{BodyEkf, BodyMeasurement, ReplayBodyEkf};
use crate::pair_ekf::{PairEkf, UpdateOutcome, MAX_PREDICT_DT_S};
use crate::replay::ReplayPairEkf;
use crate::timing::SeqEvent;
use crate::uwb::ranging::RawRange;

/// Why a range was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RangeCounters {
    /// Ranges accepted into a pair filter.
    pub accepted: u64,
    /// Ranges outside the pair's plausible interval.
    pub implausible: u64,
    /// Ranges the EKF's innovation gate refused.
    pub outliers: u64,
    /// Ranges the filter could not take at all (a non-finite value, a filter that
    /// failed to start): counted, never silently dropped.
    pub rejected: u64,
}

#[derive(Debug)]
pub(super) struct PairState {
    pub(super) ekf: Option<ReplayPairEkf>,
    pub(super) last_range_host_s: Option<f64>,
    pub(super) raw_distance_m: f64,
    pub(super) quality: u8,
    pub(super) counters: RangeCounters,
    pub(super) ranges: u64,
}

/// A range waiting for the frame clock to reach its time.
#[derive(Debug, Clone, Copy)]
pub(super) struct PendingRange {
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
pub(super) struct RoundClock {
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

/// The pair filters' output at one frame time, per pair.
pub(super) struct PairOutputs {
    pub(super) distance_m: [f64; PAIR_COUNT],
    pub(super) distance_var_m2: [f64; PAIR_COUNT],
    pub(super) distance_age_s: [f64; PAIR_COUNT],
    pub(super) raw_distance_m: [f64; PAIR_COUNT],
}

impl Pipeline {
    /// Takes a node's ranging report of any kind in: `None` for a duplicate; else the
    /// report's time on the pipeline's line (the node's newest sample, or its arrival
    /// before the node has samples), with `slot_round` observed at that time.
    fn uwb_report_time(&mut self, id: SensorId, seq: u16, slot_round: u16, host_s: f64) -> Option<f64> {
        let node = &mut self.nodes[id.index()];
        if node.uwb_seq.observe(seq) == SeqEvent::Duplicate {
            return None;
        }
        node.last_heard_host_s = Some(host_s);
        match node.newest_host_s() {
            Some(t) => {
                self.rounds.observe(slot_round, t);
                Some(t)
            }
            None => Some(host_s),
        }
    }

    pub(super) fn push_uwb_timestamps(&mut self, id: SensorId, seq: u16, report: &UwbTimestamps, host_s: f64) {
        let Some(t) = self.uwb_report_time(id, seq, report.round, host_s) else { return };
        match self.ranging.push(id, report) {
            Ok(ranges) => {
                for r in ranges {
                    let at = self.rounds.time_of(r.round).unwrap_or(t);
                    self.queue_range(r, at);
                }
            }
            // Counted by the ranging itself (stale reports, conflicts), shown in the stats.
            Err(_) => {}
        }
    }

    pub(super) fn push_uwb_distances(&mut self, id: SensorId, seq: u16, report: &UwbDistances, host_s: f64) {
        // The report rides in the node's frame of the round after the one it is about.
        let Some(t) = self.uwb_report_time(id, seq, report.round.wrapping_add(1), host_s) else { return };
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

    /// Advances every pair filter to frame time `t` (predict with the nodes' state,
    /// then the ranges measured up to `t` in time order) and reads their distances.
    pub(super) fn advance_pairs(
        &mut self,
        t: f64,
        ori_world: &[DQuat; SENSOR_COUNT],
        acc_world: &[DVec3; SENSOR_COUNT],
        node_stale: &[bool; SENSOR_COUNT],
    ) -> PairOutputs {
        self.pending_ranges.sort_by(|a, b| a.host_s.total_cmp(&b.host_s));
        let due = self.pending_ranges.partition_point(|r| r.host_s <= t);
        let due_ranges: Vec<PendingRange> = self.pending_ranges.drain(..due).collect();
        if let Some(config) = self.config.body_filter {
            return self.advance_body(t, acc_world, node_stale, due_ranges, config);
        }
        for pair in Pair::all() {
            let (i, j) = (pair.a().index(), pair.b().index());
            let state = &mut self.pairs[pair.index()];
            let Some(ekf) = state.ekf.as_mut() else { continue };
            if node_stale[i] && node_stale[j] {
                continue;
            }
            if t - ekf.time_s() > MAX_PREDICT_DT_S {
                // Both nodes were gone too long to predict through: start over.
                state.ekf = None;
                continue;
            }
            // A non-finite input is refused by the filter with its state kept; counted.
            if ekf.predict_to(t, acc_world[i], acc_world[j]).is_err() {
                self.predict_refused += 1;
            }
            if ekf.set_orientations(ori_world[i], ori_world[j]).is_err() {
                self.predict_refused += 1;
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
                    match PairEkf::new(dir * r.distance_m.max(0.05), self.config.ekf) {
                        Ok(f) => {
                            state.ekf = Some(ReplayPairEkf::new(f, t));
                            state.counters.accepted += 1;
                            state.last_range_host_s = Some(r.host_s);
                        }
                        Err(_) => state.counters.rejected += 1,
                    }
                }
                Some(ekf) => match ekf.update_range(r.host_s, r.distance_m, sigma * sigma) {
                    Ok(o) if o.is_fused() => {
                        state.counters.accepted += 1;
                        state.last_range_host_s = Some(r.host_s);
                    }
                    Ok(_) => state.counters.outliers += 1,
                    Err(_) => state.counters.rejected += 1,
                },
            }
        }
        let mut out = self.outputs(t);
        for (k, state) in self.pairs.iter().enumerate() {
            if let Some(ekf) = &state.ekf {
                out.distance_m[k] = ekf.filter().distance_m();
                out.distance_var_m2[k] = ekf.filter().distance_variance_m2();
            }
        }
        out
    }

    /// [`Pipeline::advance_pairs`] with one body EKF: predicted to `t` with every node's
    /// acceleration (a stale node's taken as the pelvis's: no relative motion), then the
    /// due ranges in time order, a velocity prior at each new ranging round. A pair's
    /// distance is the filter's once the pair has had a range, NaN before (as a pair
    /// filter that never started).
    fn advance_body(
        &mut self,
        t: f64,
        acc_world: &[DVec3; SENSOR_COUNT],
        node_stale: &[bool; SENSOR_COUNT],
        due_ranges: Vec<PendingRange>,
        config: crate::body_ekf::BodyEkfConfig,
    ) -> PairOutputs {
        let pelvis = SensorId::Pelvis.index();
        // Nobody delivering: the body is held as it was.
        let anyone = node_stale.iter().any(|&s| !s);
        if let Some(body) = self.body.as_mut().filter(|_| anyone) {
            if t - body.time_s() > MAX_PREDICT_DT_S {
                self.body = None; // everyone gone too long to predict through: start over
            } else {
                let base = if node_stale[pelvis] { DVec3::ZERO } else { acc_world[pelvis] };
                let acc = core::array::from_fn(|n| if node_stale[n] { base } else { acc_world[n] });
                if body.predict_with(t, acc).is_err() {
                    self.predict_refused += 1;
                }
            }
        }
        if !due_ranges.is_empty() && self.body.is_none() {
            let mounts = self.tpose_mounts_m.map(|m| m - self.tpose_mounts_m[pelvis]);
            match BodyEkf::new(&mounts, config) {
                Ok(f) => self.body = Some(ReplayBodyEkf::new(f, t)),
                Err(_) => {
                    for r in &due_ranges {
                        self.pairs[r.pair.index()].counters.rejected += 1;
                    }
                }
            }
        }
        if let Some(body) = self.body.as_mut() {
            // The round's ranges in one batch (one replay of the steps since the earliest),
            // a velocity prior ahead of the first range of each new round.
            let mut batch = Vec::with_capacity(due_ranges.len() + 2);
            for r in &due_ranges {
                if r.host_s - self.body_prior_host_s > BODY_PRIOR_SPACING_S {
                    batch.push((r.host_s, BodyMeasurement::VelocityPrior));
                    self.body_prior_host_s = r.host_s;
                }
                let nlos = r.quality != 0 && r.quality < self.config.nlos_quality_threshold;
                let sigma = if nlos { self.config.range_sigma_nlos_m } else { self.config.range_sigma_los_m };
                batch.push((r.host_s, BodyMeasurement::Range { pair: r.pair, distance_m: r.distance_m, variance_m2: sigma * sigma }));
            }
            for (&(host_s, m), outcome) in batch.iter().zip(body.measure_all_at(&batch)) {
                // The velocity prior is a pseudo-measurement, counted nowhere.
                let BodyMeasurement::Range { pair, .. } = m else { continue };
                let state = &mut self.pairs[pair.index()];
                match outcome {
                    Ok(o) if o.is_fused() => {
                        state.counters.accepted += 1;
                        state.last_range_host_s = Some(host_s);
                    }
                    Ok(UpdateOutcome::Skipped) | Err(_) => state.counters.rejected += 1,
                    Ok(_) => state.counters.outliers += 1,
                }
            }
        }
        let mut out = self.outputs(t);
        if let Some(body) = &self.body {
            for pair in Pair::all() {
                let k = pair.index();
                if self.pairs[k].last_range_host_s.is_some() {
                    out.distance_m[k] = body.filter().distance_m(pair);
                    out.distance_var_m2[k] = body.filter().distance_variance_m2(pair);
                }
            }
        }
        out
    }

    /// The per-pair outputs that do not depend on the filter (ages, raw ranges), with
    /// the distances NaN and their variances infinite for the filter to fill in.
    fn outputs(&self, t: f64) -> PairOutputs {
        let mut out = PairOutputs {
            distance_m: [f64::NAN; PAIR_COUNT],
            distance_var_m2: [f64::INFINITY; PAIR_COUNT],
            distance_age_s: [f64::INFINITY; PAIR_COUNT],
            raw_distance_m: [f64::NAN; PAIR_COUNT],
        };
        for (k, state) in self.pairs.iter().enumerate() {
            if let Some(last) = state.last_range_host_s {
                out.distance_age_s[k] = (t - last).max(0.0);
            }
            out.raw_distance_m[k] = state.raw_distance_m;
        }
        out
    }
}

/// Ranges of one round arrive within a few ms of each other; one round is 40 ms. A range
/// more than this after the last velocity prior starts a new round and gets one, s.
const BODY_PRIOR_SPACING_S: f64 = 0.02;
