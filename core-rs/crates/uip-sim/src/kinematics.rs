//! Kinematics at the sensor mounts: forward kinematics per frame, the session's strap
//! placement errors, continuous trajectories per node and per-frame occlusion.

use glam::{DQuat, DVec3};
use uip_body::{Body, GlobalPose, Pose};
use uip_proto::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};

use crate::rng::{gauss, SimRng};
use crate::spline::{eq10_prefilter, exp, PositionSpline, RotationSpline};
use crate::SimConfig;

/// Where one node really sits this session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountTruth {
    /// Mount point in the segment frame, metres (nominal point plus the strap error).
    pub position_segment_m: DVec3,
    /// Strap error along the skin, segment frame, metres.
    pub position_error_segment_m: DVec3,
    /// Sensor frame to segment frame as worn (nominal mount rotation times the error).
    pub sensor_to_segment: DQuat,
    /// Strap rotation error: nominal sensor frame to actual sensor frame.
    pub rotation_error: DQuat,
}

/// Draws the strap errors of the six nodes.
pub(crate) fn draw_mounts(body: &Body, config: &SimConfig, rng: &mut SimRng) -> [MountTruth; SENSOR_COUNT] {
    SensorId::ALL.map(|id| {
        let m = body.mount(id);
        // Along the skin: the sensor's own x/y plane (+z points out of the skin).
        let dx = gauss(rng, config.mount_position_sigma_m);
        let dy = gauss(rng, config.mount_position_sigma_m);
        let err_seg = m.sensor_to_segment * DVec3::new(dx, dy, 0.0);
        let r = DVec3::new(
            gauss(rng, config.mount_rotation_sigma_rad),
            gauss(rng, config.mount_rotation_sigma_rad),
            gauss(rng, config.mount_rotation_sigma_rad),
        );
        let rot_err = exp(r);
        MountTruth {
            position_segment_m: m.position_m + err_seg,
            position_error_segment_m: err_seg,
            sensor_to_segment: (m.sensor_to_segment * rot_err).normalize(),
            rotation_error: rot_err,
        }
    })
}

/// Continuous trajectory of one node.
#[derive(Debug, Clone)]
pub(crate) struct NodeTrajectory {
    /// Mount point, world, for positions and distances.
    pub position: PositionSpline,
    /// Mount point after the Eq. 10 prefilter, for accelerations only.
    pub accel: PositionSpline,
    /// Sensor frame to world.
    pub rotation: RotationSpline,
}

/// Kinematic state of one node at one instant.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NodeState {
    pub position_world_m: DVec3,
    pub sensor_to_world: DQuat,
    /// Angular velocity, sensor frame, rad/s.
    pub angular_rate_sensor_rad_s: DVec3,
    /// Acceleration of the mount point, world, m/s² (gravity not included).
    pub free_accel_world_mps2: DVec3,
}

impl NodeTrajectory {
    pub(crate) fn eval(&self, t: f64) -> NodeState {
        let r = self.rotation.eval(t);
        NodeState {
            position_world_m: self.position.eval(t).position,
            sensor_to_world: r.rotation,
            angular_rate_sensor_rad_s: r.angular_velocity_body,
            free_accel_world_mps2: self.accel.eval(t).acceleration,
        }
    }
}

/// Everything the rest of the simulator needs about the motion.
pub(crate) struct Kinematics {
    pub fps: f64,
    /// Seconds from the first to the last frame.
    pub duration_s: f64,
    pub nodes: Vec<NodeTrajectory>,
    /// Occluded fraction of each pair's line, per frame.
    pub occluded: Vec<[f64; PAIR_COUNT]>,
}

impl Kinematics {
    /// Frame nearest to time `t`.
    pub(crate) fn nearest_frame(&self, t: f64) -> usize {
        let k = (t * self.fps).round();
        if k <= 0.0 { 0 } else { (k as usize).min(self.occluded.len() - 1) }
    }

    /// Occluded fraction of `pair` at time `t` (held from the nearest frame).
    pub(crate) fn occluded_at(&self, pair: Pair, t: f64) -> f64 {
        self.occluded[self.nearest_frame(t)][pair.index()]
    }

    /// Distance between the mount points of `pair` at time `t`, metres.
    pub(crate) fn distance_at(&self, a: SensorId, b: SensorId, t: f64) -> f64 {
        let pa = self.nodes[a.index()].position.eval(t).position;
        let pb = self.nodes[b.index()].position.eval(t).position;
        (pa - pb).length()
    }
}

/// Longest push from a mount point out to the body's surface, metres.
const MAX_SURFACE_PUSH_M: f64 = 0.06;
/// Step of that push, metres.
const SURFACE_PUSH_STEP_M: f64 = 0.002;

/// The node's antenna point for line-of-sight queries: the mount point moved out of
/// the skin (along the sensor's +z) until it leaves the body's capsules. The capsules
/// only approximate the skin: the wrist and pelvis mount points of the canonical body
/// lie 2–4 cm inside them, which would count a few centimetres of every line from
/// those nodes as occluded whatever its direction.
fn antenna_point(body: &Body, g: &GlobalPose, position: DVec3, sensor_to_world: DQuat) -> DVec3 {
    let out = sensor_to_world * DVec3::Z;
    let mut d = 0.0;
    while d < MAX_SURFACE_PUSH_M && body.contains(g, position + out * d) {
        d += SURFACE_PUSH_STEP_M;
    }
    if d >= MAX_SURFACE_PUSH_M { position } else { position + out * d }
}

/// World mount point and sensor orientation of every node in one posed frame.
fn mount_poses(body: &Body, g: &GlobalPose, mounts: &[MountTruth; SENSOR_COUNT]) -> [(DVec3, DQuat); SENSOR_COUNT] {
    SensorId::ALL.map(|id| {
        let joint = body.mount(id).joint;
        let m = &mounts[id.index()];
        (g.point(joint, m.position_segment_m), (g.rotation(joint) * m.sensor_to_segment).normalize())
    })
}

/// Builds the trajectories and per-frame occlusion of `poses` (already validated).
pub(crate) fn build(body: &Body, poses: &[Pose], fps: f64, mounts: &[MountTruth; SENSOR_COUNT], config: &SimConfig) -> Kinematics {
    let mut positions: Vec<Vec<DVec3>> = (0..SENSOR_COUNT).map(|_| Vec::with_capacity(poses.len())).collect();
    let mut rotations: Vec<Vec<DQuat>> = (0..SENSOR_COUNT).map(|_| Vec::with_capacity(poses.len())).collect();
    let mut occluded = Vec::with_capacity(poses.len());
    for pose in poses {
        let g = body.forward_kinematics(pose);
        let mp = mount_poses(body, &g, mounts);
        for (n, (p, q)) in mp.iter().enumerate() {
            positions[n].push(*p);
            // Keep consecutive quaternions in one hemisphere (not needed by the spline's
            // shortest-arc logs, but keeps truth output continuous).
            let q = match rotations[n].last() {
                Some(prev) if prev.dot(*q) < 0.0 => -*q,
                _ => *q,
            };
            rotations[n].push(q);
        }
        let antennas = mp.map(|(p, q)| antenna_point(body, &g, p, q));
        let mut occ = [0.0; PAIR_COUNT];
        for pair in Pair::all() {
            let (pa, pb) = (antennas[pair.a().index()], antennas[pair.b().index()]);
            let samples = ((pa - pb).length() / config.occlusion_resolution_m).ceil().max(8.0) as usize;
            // The query of `Body::occluded_fraction_between`, on the antenna points of
            // the mounts as worn this session.
            occ[pair.index()] = body.occluded_fraction(&g, pa, pb, samples);
        }
        occluded.push(occ);
    }
    let nodes = (0..SENSOR_COUNT)
        .map(|n| NodeTrajectory {
            position: PositionSpline::new(&positions[n], fps),
            accel: PositionSpline::new(&eq10_prefilter(&positions[n], config.accel_smoothing_frames), fps),
            rotation: RotationSpline::new(&rotations[n], fps),
        })
        .collect();
    Kinematics { fps, duration_s: (poses.len() - 1) as f64 / fps, nodes, occluded }
}
