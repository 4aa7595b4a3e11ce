//! Spreads bursts of frames back out to the model's rate.
//!
//! Frames reach the relay in bursts (a pipeline step brings the frames that became due
//! since the last one, about four every 70 ms from the demo's gateway link), but a
//! receiver draws what it gets when it gets it. The pacer is a jitter buffer: each
//! frame is sent at its own time plus a delay equal to the worst lateness seen over the
//! last [`WINDOW_S`], so the output keeps the frames' 60 Hz spacing and never waits
//! longer than the recent bursts need. A new timeline (a replay that looped, a new
//! session) starts with the jitter the last one had, so its delay does not ramp up over
//! its first seconds (each increase stretches the output). More than [`MAX_QUEUED`]
//! frames waiting (a stalled output) drops the oldest, counted.

use std::collections::VecDeque;

use crate::frame::PoseFrame;

/// How far back the delay looks at lateness, s.
pub const WINDOW_S: f64 = 2.0;
/// Frames held at most (two seconds at 60 Hz: a pipeline that stalls a second on a busy
/// laptop then delivers a second's frames at once).
pub const MAX_QUEUED: usize = 120;
/// A jump in frame time larger than this (or backwards) starts a new timeline: a
/// replay that looped, a new session.
const GAP_S: f64 = 1.0;

/// The jitter buffer of one connection.
#[derive(Debug, Default)]
pub struct Pacer {
    queue: VecDeque<PoseFrame>,
    /// (arrival, lateness = arrival - frame time) of the frames of the last WINDOW_S.
    lateness: VecDeque<(f64, f64)>,
    last_time_s: Option<f64>,
    /// Spread of lateness (max - min over the window) the previous timeline ended with,
    /// and when the current timeline started: the delay is at least the current
    /// timeline's least lateness plus that spread until a window has passed.
    carried: Option<(f64, f64)>,
    /// Frames dropped so far (queue overflow or a new timeline with frames waiting).
    pub dropped: u64,
}

impl Pacer {
    /// Takes a frame that arrived at `now_s` (the relay's clock).
    pub fn push(&mut self, frame: PoseFrame, now_s: f64) {
        if let Some(last) = self.last_time_s {
            if frame.time_s <= last || frame.time_s > last + GAP_S {
                self.dropped += self.queue.len() as u64;
                self.queue.clear();
                let (lo, hi) = self.lateness.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, l)| (lo.min(l), hi.max(l)));
                self.carried = (hi >= lo).then_some((hi - lo, now_s));
                self.lateness.clear();
            }
        }
        self.last_time_s = Some(frame.time_s);
        self.lateness.push_back((now_s, now_s - frame.time_s));
        while self.lateness.front().is_some_and(|&(at, _)| at < now_s - WINDOW_S) {
            self.lateness.pop_front();
        }
        self.queue.push_back(frame);
        while self.queue.len() > MAX_QUEUED {
            self.queue.pop_front();
            self.dropped += 1;
        }
    }

    /// The next frame whose send time has come, if any.
    pub fn pop_due(&mut self, now_s: f64) -> Option<PoseFrame> {
        let (lo, hi) = self.lateness.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, l)| (lo.min(l), hi.max(l)));
        let delay = match self.carried {
            Some((spread, since)) if now_s < since + WINDOW_S => hi.max(lo + spread),
            _ => hi,
        };
        let next = self.queue.front()?;
        (now_s >= next.time_s + delay).then(|| self.queue.pop_front()).flatten()
    }

    /// Frames waiting.
    #[must_use]
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// No frame waiting.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use uip_body::Pose;

    fn frame(t: f64) -> PoseFrame {
        PoseFrame { time_s: t, pose: Pose::rest(DVec3::ZERO) }
    }

    #[test]
    fn bursts_come_out_at_the_frame_spacing() {
        let mut pacer = Pacer::default();
        let mut sent = Vec::new();
        // Bursts of four frames, one burst every 67 ms (the demo's gateway link).
        let mut k = 0;
        for ms in 0..3000 {
            let now = f64::from(ms) / 1000.0;
            if ms % 67 == 0 {
                for _ in 0..4 {
                    pacer.push(frame(f64::from(k) / 60.0), now);
                    k += 1;
                }
            }
            while let Some(f) = pacer.pop_due(now) {
                sent.push((now, f.time_s));
            }
        }
        assert_eq!(pacer.dropped, 0);
        // After the first second, consecutive sends are a frame period apart (±2 ms).
        let late: Vec<_> = sent.iter().filter(|s| s.0 > 1.0).collect();
        let gaps = late.windows(2).map(|w| w[1].0 - w[0].0);
        assert!(gaps.clone().all(|g| (g - 1.0 / 60.0).abs() < 0.003), "{:?}", gaps.collect::<Vec<_>>());
    }

    #[test]
    fn a_new_timeline_starts_with_the_last_ones_jitter() {
        let mut pacer = Pacer::default();
        // First timeline: frames 0.1 s late, every tenth 0.3 s late (a slow step).
        for k in 0..120 {
            let t = f64::from(k) / 60.0;
            pacer.push(frame(t), t + if k % 10 == 0 { 0.3 } else { 0.1 });
            while pacer.pop_due(t + 0.3).is_some() {}
        }
        // A new timeline arriving 0.1 s late: its first frame waits for the carried
        // 0.2 s spread, not just its own lateness.
        pacer.push(frame(100.0), 10.1);
        assert!(pacer.pop_due(10.25).is_none());
        assert!(pacer.pop_due(10.3).is_some());
    }

    #[test]
    fn a_stalled_output_drops_the_oldest_and_a_new_timeline_restarts() {
        let mut pacer = Pacer::default();
        for k in 0..150 {
            pacer.push(frame(10.0 + f64::from(k) / 60.0), -100.0); // nothing popped: a stalled output
        }
        assert_eq!(pacer.len(), MAX_QUEUED);
        assert_eq!(pacer.dropped, 30);
        pacer.push(frame(0.0), 0.0); // time went back: the loop restarted
        assert_eq!(pacer.len(), 1);
        assert_eq!(pacer.dropped, 150);
        assert!(pacer.pop_due(WINDOW_S).is_some()); // after the carried spread at the latest
    }
}
