//! Health and counters of every node and pair: what the status panel shows.

use glam::DVec3;
use uip_proto::{Pair, SensorId, Status, PAIR_COUNT, SENSOR_COUNT};

use super::{Heading, Pipeline, RangeCounters};
use crate::uwb::ranging::RangingStats;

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
    /// The node's IMU sample rate, learnt from its time stamps, Hz.
    pub imu_rate_hz: Option<f64>,
    /// Samples dropped before the rate was known (a first batch of one sample).
    pub imu_before_rate: u64,
    /// Seconds since anything was heard.
    pub last_heard_s_ago: Option<f64>,
    /// Latest status report.
    pub status: Option<Status>,
    /// Reboots detected.
    pub reboots: u32,
    /// Clock steps of the node undone (its time stamps jumped while its packets kept
    /// coming in sequence).
    pub clock_steps: u32,
    /// Whether its heading can be trusted.
    pub heading: Heading,
    /// Seconds since the heading was lost or re-estimated (`None` while trusted).
    pub heading_changed_s_ago: Option<f64>,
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
    /// Inputs that decoded but could not be used, by reason.
    pub dropped: DroppedCounters,
}

/// Inputs the pipeline decoded but could not use: every one is counted here or in a
/// node's or pair's counters, none is dropped silently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DroppedCounters {
    /// The broadcast ranging's counters (stale reports, conflicting time stamps,
    /// inconsistent exchanges, ...).
    pub ranging: RangingStats,
    /// Pair-filter predictions refused for a non-finite acceleration or orientation.
    pub predict_refused: u64,
    /// Frames skipped over a host clock jump instead of emitted.
    pub frames_skipped: u64,
}

impl Pipeline {
    /// Health and counters of every node and pair, at host time `now_s`.
    #[must_use]
    pub fn stats(&self, now_s: f64) -> PipelineStats {
        let nodes = core::array::from_fn(|i| {
            let n = &self.nodes[i];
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
                imu_rate_hz: n.sample_period_s().map(|p| 1.0 / p),
                imu_before_rate: n.imu_before_rate,
                last_heard_s_ago: n.last_heard_host_s.map(|t| (now_s - t).max(0.0)),
                status: n.status,
                reboots: n.reboots,
                clock_steps: n.clock_steps,
                heading: n.heading.state,
                heading_changed_s_ago: n.heading.state.changed_at_s().map(|t| (now_s - t).max(0.0)),
                resting: n.resting(),
                latest_gyr_rad_s: n.latest_signals().map(|s| s.0),
                latest_acc_mps2: n.latest_signals().map(|s| s.1),
            }
        });
        let pairs = core::array::from_fn(|k| {
            let p = &self.pairs[k];
            PairStats {
                pair: Pair::from_index(k).unwrap_or_else(|| unreachable!()),
                ranges: p.ranges,
                counters: p.counters,
                raw_distance_m: p.raw_distance_m,
                distance_m: match &self.body {
                    Some(body) => p.last_range_host_s.map(|_| body.filter().distance_m(Pair::from_index(k).unwrap_or_else(|| unreachable!()))),
                    None => p.ekf.as_ref().map(|e| e.filter().distance_m()),
                },
                quality: p.quality,
                age_s: p.last_range_host_s.map(|t| (now_s - t).max(0.0)),
            }
        });
        PipelineStats {
            nodes,
            pairs,
            decode_errors: self.decode_errors.clone(),
            dropped: DroppedCounters { ranging: self.ranging.stats(), predict_refused: self.predict_refused, frames_skipped: self.frames_skipped },
        }
    }
}
