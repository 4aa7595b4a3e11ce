//! Ground truth that travels with the simulated stream.

use glam::{DQuat, DVec3};
use uip_proto::{SensorId, PAIR_COUNT, SENSOR_COUNT};

use crate::clock::NodeClocks;
use crate::imu::ImuSampleTruth;
use crate::kinematics::MountTruth;
use crate::uwb::UwbExchangeTruth;

/// Truth at one motion frame (input rate, normally 60 Hz). Arrays are indexed by
/// [`SensorId::index`] or [`uip_proto::Pair::index`].
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTruth {
    /// True time, seconds from the start of the stream (prefix included).
    pub time_s: f64,
    /// Index into the caller's pose slice; `None` inside the calibration prefix.
    pub clip_frame: Option<usize>,
    /// Sensor frame to world of each node (as worn: strap error included).
    pub sensor_to_world: [DQuat; SENSOR_COUNT],
    /// Mount point of each node, world, metres.
    pub position_world_m: [DVec3; SENSOR_COUNT],
    /// Free (gravity-removed) acceleration of each node's mount point, world, m/s²,
    /// with the configured Eq. 10 smoothing: what the host's orientation filter should
    /// recover from the accelerometer.
    pub free_accel_world_mps2: [DVec3; SENSOR_COUNT],
    /// True mount-to-mount distance of each pair, metres.
    pub distance_m: [f64; PAIR_COUNT],
    /// Occluded fraction of each pair's line (Eq. 11's `c`).
    pub occluded_fraction: [f64; PAIR_COUNT],
}

/// The calibration prefix as it was laid out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrefixTruth {
    /// Frames before the clip's first frame (still + blend).
    pub frames: usize,
    /// Seconds before the clip's first frame (`frames / fps`).
    pub duration_s: f64,
    /// The motionless window is `[0, still_s)`.
    pub still_s: f64,
    /// Heading of the T-pose (the clip's first pelvis heading) about world +y, radians:
    /// the T-pose calibration makes that facing the capture's +z, so the pipeline's world
    /// is the motion's world turned by `-heading_rad` about +y.
    pub heading_rad: f64,
}

/// Per-node session parameters drawn from the seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeTruth {
    /// The node.
    pub sensor: SensorId,
    /// Where it really sits.
    pub mount: MountTruth,
    /// Its clocks.
    pub clocks: NodeClocks,
}

/// Everything true about a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Frame rate of [`Truth::frames`] (the input's).
    pub fps: f64,
    /// Total simulated time, seconds (prefix included).
    pub duration_s: f64,
    /// The calibration prefix; zero-length when none was asked for.
    pub prefix: PrefixTruth,
    /// One entry per motion frame, prefix first.
    pub frames: Vec<FrameTruth>,
    /// Each node's IMU samples, oldest first (index = [`SensorId::index`]). Samples
    /// taken after the node's last UWB slot are not sent and not listed.
    pub imu: [Vec<ImuSampleTruth>; SENSOR_COUNT],
    /// Every pair's DS-TWR exchange, in round then pair order.
    pub uwb: Vec<UwbExchangeTruth>,
    /// Session parameters of each node.
    pub nodes: [NodeTruth; SENSOR_COUNT],
}
