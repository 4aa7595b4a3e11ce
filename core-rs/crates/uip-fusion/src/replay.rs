//! A filter that takes its ranges late.
//!
//! A broadcast DS-TWR range is the distance at its reply frame, but the host can only
//! solve it once the final frame's reception has been reported, one or two rounds
//! later, and then the BLE link adds its own delay: in the simulated sessions a range
//! reaches the pipeline 40–90 ms after the instant it measures, while the IMU samples
//! of that instant have long been predicted through. Fused on arrival, a wrist range
//! changing at 1 m/s reads 4–9 cm wrong.
//!
//! [`Replayed`] keeps a filter's inputs of a short window. A measurement stamped with its
//! own time goes where it belongs: the filter is restored to the state before it, the
//! measurement is fused, and the predictions since (and any other measurement of the
//! window) are applied again. This is exact for an EKF (the same steps in the right
//! order) and adds no output latency. Each logged prediction keeps the filter as it was
//! before it, so a late range replays only the steps after its own time (the 40–90 ms
//! of its delay, 3–6 steps), not the whole window: replaying from the window's start
//! made the fusion 6.6x slower (`npm run bench`, docs/results/performance.md). A logged
//! measurement keeps no copy: the state before it is the last prediction's copy with the
//! measurements between applied again, the same arithmetic and so the same state to the
//! bit. The body filter fuses about seven measurements a frame for its one prediction,
//! and each copy holds 7 KB of covariance. One implementation for both filters:
//! [`ReplayPairEkf`] and [`crate::body_ekf`]'s.

use std::collections::VecDeque;

use glam::{DQuat, DVec3};

use crate::pair_ekf::{EkfError, PairEkf, UpdateOutcome};

/// How far back a late range can still be put in its place, s: two ranging rounds
/// plus BLE and gateway delays with margin. Older ranges are fused on arrival.
pub const REPLAY_WINDOW_S: f64 = 0.25;

/// A filter [`Replayed`] can log and replay: a prediction over `dt` with an input held
/// constant over the step, and a measurement.
pub trait Replayable: Clone + core::fmt::Debug + PartialEq {
    /// What a prediction step takes (the nodes' accelerations).
    type Input: Copy + core::fmt::Debug + PartialEq;
    /// One measurement.
    type Measurement: Copy + core::fmt::Debug + PartialEq;
    /// Predicts `dt_s` ahead.
    ///
    /// # Errors
    /// As the filter's own prediction; the state is then unchanged.
    fn predict(&mut self, dt_s: f64, input: &Self::Input) -> Result<(), EkfError>;
    /// Fuses one measurement.
    ///
    /// # Errors
    /// As the filter's own update; the state is then unchanged.
    fn measure(&mut self, m: &Self::Measurement) -> Result<UpdateOutcome, EkfError>;
    /// After a replay rebuilt the state from a logged one: keep what the log does not
    /// carry from `previous` (default: nothing).
    fn keep_unlogged(&mut self, previous: &Self) {
        let _ = previous;
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Event<I, M> {
    /// Prediction over `(t_end − dt, t_end]` with a constant input.
    Predict { t_end: f64, dt: f64, input: I },
    /// Measurement at time `t`.
    Measure { t: f64, m: M },
}

impl<I: Copy, M: Copy> Event<I, M> {
    fn time(&self) -> f64 {
        match *self {
            Event::Predict { t_end, .. } => t_end,
            Event::Measure { t, .. } => t,
        }
    }

    fn apply<F: Replayable<Input = I, Measurement = M>>(&self, f: &mut F) -> Result<Option<UpdateOutcome>, EkfError> {
        match self {
            Event::Predict { dt, input, .. } => f.predict(*dt, input).map(|()| None),
            Event::Measure { m, .. } => f.measure(m).map(Some),
        }
    }
}

/// One logged input, and for a prediction the filter as it was before it (boxed: a
/// replay moves the log's tail).
#[derive(Debug, Clone, PartialEq)]
struct Logged<F: Replayable> {
    before: Option<Box<F>>,
    event: Event<F::Input, F::Measurement>,
}

impl<F: Replayable> Logged<F> {
    /// `event`, about to be applied to `state`.
    fn new(event: Event<F::Input, F::Measurement>, state: &F) -> Self {
        let before = matches!(event, Event::Predict { .. }).then(|| Box::new(state.clone()));
        Logged { before, event }
    }
}

/// A filter on a time line, fusing measurements at their own time (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed<F: Replayable> {
    /// Time of the state before the oldest logged input, s.
    anchor_time_s: f64,
    /// The state before the oldest logged input is `origin` with `origin_events`
    /// applied: the copy of the last prediction dropped from the log, and the inputs
    /// dropped since (needed only to replay from before the log's first prediction).
    origin: F,
    origin_events: Vec<Event<F::Input, F::Measurement>>,
    /// Inputs since the anchor, in time order.
    events: VecDeque<Logged<F>>,
    /// The filter with every logged input applied: as of `time_s`.
    current: F,
    /// Time of the newest prediction, s.
    time_s: f64,
    /// Measurements too old for the window, fused on arrival.
    stale_ranges: u64,
}

/// The pair EKF on a time line.
pub type ReplayPairEkf = Replayed<PairEkf>;

impl Replayable for PairEkf {
    type Input = (DVec3, DVec3);
    type Measurement = (f64, f64);

    fn predict(&mut self, dt_s: f64, &(acc_i, acc_j): &(DVec3, DVec3)) -> Result<(), EkfError> {
        PairEkf::predict(self, dt_s, acc_i, acc_j)
    }

    fn measure(&mut self, &(distance_m, variance_m2): &(f64, f64)) -> Result<UpdateOutcome, EkfError> {
        self.update_range(distance_m, variance_m2)
    }

    /// The relative orientation is carried alongside, not predicted: the newest stays.
    fn keep_unlogged(&mut self, previous: &Self) {
        self.restore_relative_orientation(previous.relative_orientation());
    }
}

impl<F: Replayable> Replayed<F> {
    /// Starts the time line at `time_s` with `filter`.
    #[must_use]
    pub fn new(filter: F, time_s: f64) -> Self {
        Replayed {
            anchor_time_s: time_s,
            origin: filter.clone(),
            origin_events: Vec::new(),
            events: VecDeque::new(),
            current: filter,
            time_s,
            stale_ranges: 0,
        }
    }

    /// The filter as of the newest prediction.
    #[must_use]
    pub fn filter(&self) -> &F {
        &self.current
    }

    /// Time of the newest prediction, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Measurements that arrived after [`REPLAY_WINDOW_S`] and were fused on arrival.
    #[must_use]
    pub fn stale_ranges(&self) -> u64 {
        self.stale_ranges
    }

    /// Predicts to `time_s` with `input` constant over the step. A step that fails
    /// leaves everything as it was.
    ///
    /// # Errors
    /// As [`Replayable::predict`].
    pub fn predict_with(&mut self, time_s: f64, input: F::Input) -> Result<(), EkfError> {
        let dt = time_s - self.time_s;
        let event = Event::Predict { t_end: time_s, dt, input };
        let logged = Logged::new(event, &self.current);
        event.apply(&mut self.current)?;
        self.events.push_back(logged);
        self.time_s = time_s;
        self.trim();
        Ok(())
    }

    /// Fuses a measurement taken at `time_s`. At or after the newest prediction it is
    /// fused at once; within [`REPLAY_WINDOW_S`] before it, at its own time (module
    /// docs); older, on arrival. Returns the measurement's own outcome: a batch of one
    /// for [`Replayed::measure_all_at`].
    ///
    /// # Errors
    /// As [`Replayable::measure`]; everything is then as it was.
    pub fn measure_at(&mut self, time_s: f64, m: F::Measurement) -> Result<UpdateOutcome, EkfError> {
        self.measure_all_at(&[(time_s, m)]).pop().unwrap_or(Err(EkfError::Diverged))
    }

    /// Fuses a measurement now, logged at the newest time: nothing later to replay, or
    /// too old to place (counted as stale).
    fn fuse_on_arrival(&mut self, time_s: f64, m: F::Measurement) -> Result<UpdateOutcome, EkfError> {
        if time_s < self.anchor_time_s {
            self.stale_ranges += 1;
        }
        let t = time_s.max(self.time_s);
        let outcome = self.current.measure(&m)?;
        self.events.push_back(Logged { before: None, event: Event::Measure { t, m } });
        Ok(outcome)
    }

    /// Fuses several measurements, each at its own time (in time order, ties in the order
    /// given): at or after the newest prediction at once, within [`REPLAY_WINDOW_S`]
    /// before it in place, older on arrival; the steps since the earliest placed one are
    /// replayed once, so a ranging round's 15 ranges, 40–90 ms late, cost one replay
    /// instead of 15. Returns each measurement's outcome, in the order given. A
    /// measurement that fails is not fused or logged; if none of the placed ones is
    /// fused, filter and log stay exactly as they were.
    pub fn measure_all_at(&mut self, measurements: &[(f64, F::Measurement)]) -> Vec<Result<UpdateOutcome, EkfError>> {
        let mut results: Vec<Result<UpdateOutcome, EkfError>> = vec![Err(EkfError::Diverged); measurements.len()];
        let mut order: Vec<usize> = (0..measurements.len()).collect();
        order.sort_by(|&a, &b| measurements[a].0.total_cmp(&measurements[b].0));
        // Too old to place: fused on arrival, before the rest.
        let placeable = order.partition_point(|&i| measurements[i].0 < self.anchor_time_s);
        for &i in &order[..placeable] {
            results[i] = self.fuse_on_arrival(measurements[i].0, measurements[i].1);
        }
        let order = &order[placeable..];
        let Some(&first) = order.first() else { return results };
        let Some(at) = self.events.iter().position(|l| l.event.time() > measurements[first].0) else {
            // Nothing to replay: all at or after the newest input.
            for &i in order {
                results[i] = self.fuse_on_arrival(measurements[i].0, measurements[i].1);
            }
            return results;
        };
        // The inputs from `at` on, merged with the measurements in time order: each goes
        // after every input of its time or earlier, a prediction step spanning it split.
        let mut merged: Vec<(Event<F::Input, F::Measurement>, Option<usize>)> = Vec::new();
        let mut tail = self.events.range(at..).map(|l| l.event);
        let mut pending = tail.next();
        for &i in order {
            let t = measurements[i].0;
            while let Some(event) = pending {
                if event.time() > t {
                    if let Event::Predict { t_end, dt, input } = event {
                        let t_start = t_end - dt;
                        if t > t_start {
                            merged.push((Event::Predict { t_end: t, dt: t - t_start, input }, None));
                            pending = Some(Event::Predict { t_end, dt: t_end - t, input });
                        }
                    }
                    break;
                }
                merged.push((event, None));
                pending = tail.next();
            }
            merged.push((Event::Measure { t, m: measurements[i].1 }, Some(i)));
        }
        merged.extend(pending.into_iter().chain(tail).map(|e| (e, None)));
        let Ok(mut replayed) = self.state_before(at) else {
            for &i in order {
                results[i] = Err(EkfError::Diverged);
            }
            return results;
        };
        let mut logged = Vec::with_capacity(merged.len());
        let mut fused_any = false;
        for (event, index) in merged {
            let entry = Logged::new(event, &replayed);
            match (event.apply(&mut replayed), index) {
                (Ok(outcome), Some(i)) => {
                    results[i] = outcome.ok_or(EkfError::Diverged);
                    fused_any = true;
                }
                // A failed measurement changed nothing: it is not logged either.
                (Err(err), Some(i)) => {
                    results[i] = Err(err);
                    continue;
                }
                // Replayed steps fail only where they failed the first time.
                (_, None) => {}
            }
            logged.push(entry);
        }
        if !fused_any {
            // Keep the log as it was, not its replay with prediction steps split.
            return results;
        }
        replayed.keep_unlogged(&self.current);
        self.current = replayed;
        self.events.truncate(at);
        self.events.extend(logged);
        results
    }

    /// The filter as it was before `events[at]`: the nearest logged prediction's copy at
    /// or before it (or the origin) with the inputs from there to `at` applied again.
    ///
    /// # Errors
    /// None in practice: each input applied again succeeded the first time on the same
    /// state.
    fn state_before(&self, at: usize) -> Result<F, EkfError> {
        let copy = self.events.range(..=at).enumerate().rev().find_map(|(k, l)| l.before.as_deref().map(|b| (k, b)));
        let (mut state, from) = match copy {
            Some((k, before)) => (before.clone(), k),
            None => {
                let mut state = self.origin.clone();
                for event in &self.origin_events {
                    event.apply(&mut state)?;
                }
                (state, 0)
            }
        };
        for l in self.events.range(from..at) {
            l.event.apply(&mut state)?;
        }
        Ok(state)
    }

    /// Forgets inputs older than the window: the time of the newest forgotten one is the
    /// anchor, and the state there stays reachable from the origin.
    fn trim(&mut self) {
        while let Some(l) = self.events.front() {
            if l.event.time() >= self.time_s - REPLAY_WINDOW_S {
                break;
            }
            self.anchor_time_s = l.event.time();
            let Some(l) = self.events.pop_front() else { break };
            if let Some(before) = l.before {
                self.origin = *before;
                self.origin_events.clear();
            }
            self.origin_events.push(l.event);
        }
    }
}

impl ReplayPairEkf {
    /// Predicts to `time_s` with the nodes' gravity-free world accelerations (constant
    /// over the step). A step that fails leaves everything as it was.
    ///
    /// # Errors
    /// As [`PairEkf::predict`].
    pub fn predict_to(&mut self, time_s: f64, acc_i_world_mps2: DVec3, acc_j_world_mps2: DVec3) -> Result<(), EkfError> {
        self.predict_with(time_s, (acc_i_world_mps2, acc_j_world_mps2))
    }

    /// Carries the nodes' orientations (see [`PairEkf::set_orientations`]); not replayed.
    ///
    /// # Errors
    /// As [`PairEkf::set_orientations`].
    pub fn set_orientations(&mut self, q_i: DQuat, q_j: DQuat) -> Result<(), EkfError> {
        self.current.set_orientations(q_i, q_j)
    }

    /// Fuses a range measured at `time_s` ([`Replayed::measure_at`]).
    ///
    /// # Errors
    /// As [`PairEkf::update_range`].
    pub fn update_range(&mut self, time_s: f64, distance_m: f64, variance_m2: f64) -> Result<UpdateOutcome, EkfError> {
        self.measure_at(time_s, (distance_m, variance_m2))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pair_ekf::PairEkfConfig;

    /// Relative motion `x(t) = (0.5 + 0.2 sin 3t, 0.1, 0.3 cos 2t)`.
    fn x(t: f64) -> DVec3 {
        DVec3::new(0.5 + 0.2 * (3.0 * t).sin(), 0.1, 0.3 * (2.0 * t).cos())
    }
    fn a(t: f64) -> DVec3 {
        DVec3::new(-1.8 * (3.0 * t).sin(), 0.0, -1.2 * (2.0 * t).cos())
    }

    fn config() -> PairEkfConfig {
        PairEkfConfig { velocity_prior_std_mps: None, initial_velocity_std_mps: 0.01, ..PairEkfConfig::default() }
    }

    #[test]
    fn late_ranges_fused_in_place_equal_ranges_fused_in_time() {
        // The same ranges, once fused as they happen and once each delivered 70 ms late:
        // the replayed filter ends where the punctual one does.
        let dt = 1.0 / 60.0;
        let mut punctual = PairEkf::new(x(0.0), config()).unwrap();
        let mut late = ReplayPairEkf::new(PairEkf::new(x(0.0), config()).unwrap(), 0.0);
        let ranges: Vec<f64> = (1..75).map(|k| k as f64 * 0.04 + 0.003).collect();
        let mut next = 0;
        let mut pending: Vec<f64> = Vec::new();
        for k in 1..=180 {
            let t = k as f64 * dt;
            let acc = a(t - dt / 2.0);
            // Punctual filter: split the step at each range time in it.
            let mut t_prev = t - dt;
            while next < ranges.len() && ranges[next] <= t {
                let tr = ranges[next];
                punctual.predict(tr - t_prev, DVec3::ZERO, acc).unwrap();
                punctual.update_range(x(tr).length(), 0.05f64.powi(2)).unwrap();
                pending.push(tr);
                t_prev = tr;
                next += 1;
            }
            punctual.predict(t - t_prev, DVec3::ZERO, acc).unwrap();
            late.predict_to(t, DVec3::ZERO, acc).unwrap();
            // Ranges arrive 70 ms after their time.
            while let Some(&tr) = pending.first() {
                if tr + 0.07 > t {
                    break;
                }
                pending.remove(0);
                late.update_range(tr, x(tr).length(), 0.05f64.powi(2)).unwrap();
            }
        }
        // Let the last late ranges in before comparing at the same state.
        let t_end = 180.0 * dt;
        for tr in pending.drain(..) {
            late.update_range(tr, x(tr).length(), 0.05f64.powi(2)).unwrap();
        }
        assert_eq!(late.time_s(), t_end);
        let (p, l) = (punctual.relative_position_m(), late.filter().relative_position_m());
        assert!((p - l).length() < 1e-9, "punctual {p} vs replayed {l}");
        assert_eq!(late.stale_ranges(), 0);
    }

    #[test]
    fn measurements_fused_together_equal_measurements_fused_one_by_one() {
        // Batches of late ranges (some in the same step, one too old for the window, one
        // newer than the last prediction) give the state that one call each gives.
        let mut one = ReplayPairEkf::new(PairEkf::new(x(0.0), config()).unwrap(), 0.0);
        let mut all = one.clone();
        let dt = 1.0 / 60.0;
        for k in 1..=120 {
            let t = k as f64 * dt;
            let acc = a(t - dt / 2.0);
            one.predict_to(t, DVec3::ZERO, acc).unwrap();
            all.predict_to(t, DVec3::ZERO, acc).unwrap();
            if k % 6 == 0 {
                // In time order, ties kept: the reference is one measure_at call each.
                let times = [t - 0.3, t - 0.09, t - 0.07, t - 0.07, t - 0.0605, t + 0.001];
                let batch: Vec<(f64, (f64, f64))> =
                    times.iter().enumerate().map(|(n, &tr)| (tr, (x(tr.max(0.0)).length() + 0.01 * n as f64, 0.05f64.powi(2)))).collect();
                let each: Vec<_> = batch.iter().map(|&(tr, m)| one.measure_at(tr, m)).collect();
                // The batch is given out of order (the two at t - 0.07 keep theirs).
                let shuffled = [5, 2, 0, 3, 4, 1].map(|n| batch[n]);
                let out = all.measure_all_at(&shuffled);
                let together: Vec<_> = (0..6).map(|n| out[[2, 5, 1, 3, 4, 0][n]]).collect();
                assert_eq!(each.iter().map(Result::is_ok).collect::<Vec<_>>(), together.iter().map(Result::is_ok).collect::<Vec<_>>());
            }
        }
        let (o, a) = (one.filter().relative_position_m(), all.filter().relative_position_m());
        assert!((o - a).length() < 1e-9, "one by one {o} vs together {a}");
        assert_eq!(one.stale_ranges(), all.stale_ranges());
        assert!(all.stale_ranges() > 0);
    }

    #[test]
    fn a_late_range_that_fails_leaves_filter_and_log_as_they_were() {
        // A refused input inside the window must not leave its replay behind (the
        // prediction step it would have split stays whole).
        let mut f = ReplayPairEkf::new(PairEkf::new(x(0.0), config()).unwrap(), 0.0);
        for k in 1..=30 {
            f.predict_to(k as f64 / 60.0, DVec3::ZERO, a(k as f64 / 60.0)).unwrap();
        }
        let before = f.clone();
        assert_eq!(f.update_range(0.4567, f64::NAN, 0.01), Err(EkfError::NonFiniteInput));
        assert_eq!(f.measure_all_at(&[(0.4567, (f64::NAN, 0.01)), (0.46, (0.5, -1.0))]).iter().filter(|r| r.is_err()).count(), 2);
        assert_eq!(f, before);
    }

    #[test]
    fn a_replay_from_before_the_first_logged_prediction_starts_from_the_origin() {
        // Steps of 20 ms, each followed by a range fused on arrival 15 ms into it: once
        // the window has cut between a prediction and its range, the log starts with a
        // range (which keeps no copy of the state), and a late range just before it
        // starts its replay from the last prediction dropped. The result is the same
        // inputs applied in time order, to the bit.
        let dt = 0.02;
        let range = |t: f64| (x(t).length(), 0.05f64.powi(2));
        let mut punctual = PairEkf::new(x(0.0), config()).unwrap();
        let mut late = ReplayPairEkf::new(PairEkf::new(x(0.0), config()).unwrap(), 0.0);
        let steps = 40;
        let cut = (steps as f64 - 12.5) * dt; // the window's start after the last step
        let late_t = (steps - 13) as f64 * dt + 0.012;
        for k in 1..=steps {
            let t = k as f64 * dt;
            let acc = a(t - dt / 2.0);
            punctual.predict(t - (k - 1) as f64 * dt, DVec3::ZERO, acc).unwrap(); // the step the time line takes
            late.predict_to(t, DVec3::ZERO, acc).unwrap();
            if k == steps - 13 {
                let (d, v) = range(late_t);
                punctual.update_range(d, v).unwrap();
            }
            let (d, v) = range(t + 0.015);
            punctual.update_range(d, v).unwrap();
            late.update_range(t + 0.015, d, v).unwrap();
        }
        assert!(late.events.front().is_some_and(|l| l.before.is_none() && l.event.time() >= cut));
        assert!(late_t >= late.anchor_time_s && late_t < late.events[0].event.time());
        let (d, v) = range(late_t);
        assert!(late.update_range(late_t, d, v).unwrap().is_fused());
        assert_eq!(late.stale_ranges(), 0);
        assert_eq!(late.filter().relative_position_m(), punctual.relative_position_m());
        assert_eq!(late.filter().covariance(), punctual.covariance());
    }

    #[test]
    fn a_range_older_than_the_window_is_fused_on_arrival() {
        let mut f = ReplayPairEkf::new(PairEkf::new(x(0.0), config()).unwrap(), 0.0);
        for k in 1..=60 {
            f.predict_to(k as f64 / 60.0, DVec3::ZERO, DVec3::ZERO).unwrap();
        }
        assert!(f.update_range(0.2, x(0.0).length(), 0.01).unwrap().is_fused());
        assert_eq!(f.stale_ranges(), 1);
    }
}
