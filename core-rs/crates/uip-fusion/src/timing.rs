//! Time on a body network: per-node clocks mapped onto the host's, and packet-stream
//! accounting (lost, duplicated, reordered).
//!
//! Every node stamps IMU samples with its own free-running microsecond clock (offset
//! arbitrary, rate within ±20 ppm of nominal, u32 wrapping). The host only knows when
//! packets *arrived*, which is the node time plus a positive, jittery link delay. The
//! smallest observed `arrival − node_time` over a sliding window estimates the clock
//! offset with the link's minimum latency folded in (the usual minimum-delay estimator);
//! the window is short enough that 20 ppm drift (1.2 ms/min) stays below a millisecond.

use std::collections::VecDeque;

/// Unwraps a wrapping u32 microsecond counter into a monotonic i64.
#[derive(Debug, Clone, Default)]
pub struct Unwrap32 {
    /// Newest raw value and its unwrapped value.
    last: Option<(u32, i64)>,
}

impl Unwrap32 {
    /// Unwrapped value of `raw`, assuming it is within half the counter range (35 min at
    /// 1 µs) of the newest value seen. A value slightly *before* the newest (a reordered
    /// packet) unwraps backwards rather than jumping a whole period.
    pub fn unwrap(&mut self, raw: u32) -> i64 {
        let Some((last_raw, last)) = self.last else {
            self.last = Some((raw, raw as i64));
            return raw as i64;
        };
        let delta = raw.wrapping_sub(last_raw) as i32; // signed, wrap-aware
        let value = last + delta as i64;
        if delta >= 0 {
            self.last = Some((raw, value));
        }
        value
    }

    /// Forgets the counter (after a node reboot).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// Maps one node's clock onto host seconds.
#[derive(Debug, Clone)]
pub struct ClockMap {
    window_s: f64,
    /// (arrival host s, arrival − node s), oldest first, minimum maintained lazily.
    samples: VecDeque<(f64, f64)>,
    offset_s: Option<f64>,
}

impl ClockMap {
    /// A map that forgets observations older than `window_s` seconds.
    #[must_use]
    pub fn new(window_s: f64) -> Self {
        ClockMap { window_s, samples: VecDeque::new(), offset_s: None }
    }

    /// Records that data stamped `node_s` (node clock, unwrapped, seconds) arrived at
    /// `host_s`.
    pub fn observe(&mut self, node_s: f64, host_s: f64) {
        if !(node_s.is_finite() && host_s.is_finite()) {
            return;
        }
        let d = host_s - node_s;
        // Keep a monotonic deque of candidates for the windowed minimum.
        while self.samples.back().is_some_and(|&(_, v)| v >= d) {
            self.samples.pop_back();
        }
        self.samples.push_back((host_s, d));
        while self.samples.front().is_some_and(|&(t, _)| host_s - t > self.window_s) {
            self.samples.pop_front();
        }
        self.offset_s = self.samples.front().map(|&(_, v)| v);
    }

    /// Host time of node time `node_s`, once anything was observed.
    #[must_use]
    pub fn to_host(&self, node_s: f64) -> Option<f64> {
        self.offset_s.map(|o| node_s + o)
    }

    /// Forgets everything (after a node reboot its clock restarts).
    pub fn reset(&mut self) {
        self.samples.clear();
        self.offset_s = None;
    }
}

/// What happened to one packet's sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqEvent {
    /// The expected next packet (or the first).
    InOrder,
    /// Newer than expected: this many packets in between are missing (for now).
    Gap(u16),
    /// Seen before: drop it.
    Duplicate,
    /// Older than the newest but not seen: a late, reordered packet (fills a gap).
    Late,
}

/// Sequence accounting for one stream (one node, one packet kind).
#[derive(Debug, Clone, Default)]
pub struct SeqTracker {
    newest: Option<u16>,
    /// Bit k set: packet `newest - k` was received (k < 64).
    seen: u64,
    /// Packets received, not counting duplicates.
    pub received: u64,
    /// Packets never received so far (late arrivals are subtracted again).
    pub lost: u64,
    /// Duplicates dropped.
    pub duplicates: u64,
    /// Late packets accepted.
    pub reordered: u64,
}

impl SeqTracker {
    /// Classifies `seq` and updates the counters.
    pub fn observe(&mut self, seq: u16) -> SeqEvent {
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            self.seen = 1;
            self.received = 1;
            return SeqEvent::InOrder;
        };
        let ahead = seq.wrapping_sub(newest);
        if ahead == 0 {
            self.duplicates += 1;
            return SeqEvent::Duplicate;
        }
        if ahead < 0x8000 {
            // Newer.
            self.seen = if ahead >= 64 { 0 } else { self.seen << ahead };
            self.seen |= 1;
            self.newest = Some(seq);
            self.received += 1;
            let missing = ahead - 1;
            self.lost += missing as u64;
            return if missing == 0 { SeqEvent::InOrder } else { SeqEvent::Gap(missing) };
        }
        // Older.
        let back = newest.wrapping_sub(seq);
        if back >= 64 {
            // Too old to tell: count it as a duplicate-like stale packet and drop it.
            self.duplicates += 1;
            return SeqEvent::Duplicate;
        }
        let bit = 1u64 << back;
        if self.seen & bit != 0 {
            self.duplicates += 1;
            return SeqEvent::Duplicate;
        }
        self.seen |= bit;
        self.received += 1;
        self.reordered += 1;
        self.lost = self.lost.saturating_sub(1);
        SeqEvent::Late
    }

    /// Forgets the stream position (after a reboot restarts the sequence).
    pub fn reset(&mut self) {
        self.newest = None;
        self.seen = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwraps_across_the_u32_boundary_and_tolerates_reordering() {
        let mut u = Unwrap32::default();
        assert_eq!(u.unwrap(u32::MAX - 10), (u32::MAX - 10) as i64);
        assert_eq!(u.unwrap(5), u32::MAX as i64 + 6);
        // A late packet from before the wrap.
        assert_eq!(u.unwrap(u32::MAX - 3), (u32::MAX - 3) as i64);
        assert_eq!(u.unwrap(20), u32::MAX as i64 + 21);
    }

    #[test]
    fn clock_map_recovers_offset_under_jitter_and_drift() {
        let mut m = ClockMap::new(5.0);
        let offset = 1234.5;
        let drift = 20e-6;
        let mut worst: f64 = 0.0;
        let mut state = 1u64;
        for k in 0..6000 {
            let node_s = k as f64 * 0.01;
            // Delay 5..25 ms, pseudo-random.
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let delay = 0.005 + 0.020 * ((state >> 33) as f64 / (1u64 << 31) as f64);
            let true_host = node_s * (1.0 + drift) + offset;
            m.observe(node_s, true_host + delay);
            if k > 500 {
                let err = m.to_host(node_s).unwrap() - true_host;
                worst = worst.max(err.abs());
            }
        }
        // Minimum delay (5 ms) plus drift over the window stays within ~6 ms.
        assert!(worst < 0.0065, "worst {worst}");
    }

    #[test]
    fn sequence_accounting() {
        let mut s = SeqTracker::default();
        assert_eq!(s.observe(65534), SeqEvent::InOrder);
        assert_eq!(s.observe(65535), SeqEvent::InOrder);
        assert_eq!(s.observe(2), SeqEvent::Gap(2)); // 0 and 1 missing, across the wrap
        assert_eq!(s.observe(0), SeqEvent::Late);
        assert_eq!(s.observe(0), SeqEvent::Duplicate);
        assert_eq!(s.observe(2), SeqEvent::Duplicate);
        assert_eq!((s.received, s.lost, s.duplicates, s.reordered), (4, 1, 2, 1));
    }
}
