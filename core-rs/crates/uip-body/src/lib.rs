//! The project's canonical, licence-clean human body.
//!
//! A 24-joint skeleton with SMPL's joint names and tree, built from the CC0 MakeHuman
//! mesh by `train/body/build_body.py` (no SMPL data is used or shipped). It is the one
//! body every other part shares: the sensor simulator places virtual nodes on it, motion
//! import retargets clips onto it, training reads poses expressed on it (through
//! `uip-py`), and the browser draws `public/avatar/body.glb`, made by the same script.
//!
//! Conventions (the same as SMPL, so SMPL-style pose parameters carry over):
//! - metres; world y up; at rest the body faces +z and its left is +x; floor at y = 0;
//! - the rest pose is a T-pose (arms horizontal) and every joint's rest *global*
//!   rotation is the identity, so a zero pose (all local rotations identity) is that
//!   T-pose and a joint's local rotation is relative to it;
//! - a pose's root translation is the world position of the pelvis joint.
//!
//! The data (`data/body.json`) is compiled in; [`Body::canonical`] parses it once.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod error;
mod joint;
mod schema;

use std::sync::OnceLock;

pub use error::BodyError;
use glam::{DQuat, DVec3};
pub use joint::{segment, Joint, JOINT_COUNT};
pub use uip_proto::{SensorId, SENSOR_COUNT};

/// body.json as built by `python -m train.body.build_body`.
pub const BODY_JSON: &str = include_str!("../data/body.json");

/// Where a node sits on its segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorMount {
    /// Segment the node is strapped to; the node's orientation follows it.
    pub joint: Joint,
    /// Mount point on the skin, in the segment frame (origin at the joint, axes = world
    /// axes at rest), metres.
    pub position_m: DVec3,
    /// Rotation from the sensor frame to the segment frame. Sensor frame: +z out of the
    /// skin; +x along the segment towards its distal end (limbs) or up (head, pelvis).
    pub sensor_to_segment: DQuat,
}

/// A capsule (segment swept by a sphere), fixed to one body segment, used as the body's
/// volume for line-of-sight queries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// Segment it moves with.
    pub joint: Joint,
    /// First axis end point, segment frame, metres.
    pub a_m: DVec3,
    /// Second axis end point, segment frame, metres.
    pub b_m: DVec3,
    /// Radius, metres.
    pub radius_m: f64,
}

/// Which point of the sole a [`Contact`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ContactKind {
    /// Rearmost sole point (ankle segment).
    Heel,
    /// Sole under the foot joint, the toe-off pivot (ankle segment).
    Ball,
    /// Foremost sole point (foot segment: moves with the toes). Rigid-toed sources dip
    /// it through the floor at toe-off, so floor finding uses heel and ball only.
    Toe,
}

/// Body side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The body's left (+x at rest).
    Left,
    /// The body's right.
    Right,
}

/// A point of the sole fixed to a foot segment, used to find the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// `"l_heel"`, `"l_ball"`, `"l_toe"`, and the same with `r_`.
    pub name: String,
    /// Heel, ball or toe.
    pub kind: ContactKind,
    /// Which foot.
    pub side: Side,
    /// Segment it moves with (ankle for heels, foot for toes).
    pub joint: Joint,
    /// Point in the segment frame, metres.
    pub position_m: DVec3,
}

/// A pose of the body: what motion import produces and the simulator consumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation of each joint relative to its parent, from the T-pose rest (index =
    /// [`Joint::index`]). The pelvis entry is its global orientation.
    pub local_rotations: [DQuat; JOINT_COUNT],
    /// World position of the pelvis joint, metres.
    pub root_translation_m: DVec3,
}

impl Pose {
    /// The rest T-pose with the pelvis at `root_translation_m`.
    #[must_use]
    pub fn rest(root_translation_m: DVec3) -> Pose {
        Pose { local_rotations: [DQuat::IDENTITY; JOINT_COUNT], root_translation_m }
    }
}

/// World-frame joint positions and orientations of a posed body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalPose {
    /// Joint positions, world, metres (index = [`Joint::index`]).
    pub positions_m: [DVec3; JOINT_COUNT],
    /// Joint orientations: segment frame to world (index = [`Joint::index`]).
    pub rotations: [DQuat; JOINT_COUNT],
}

impl GlobalPose {
    /// World position of `joint`, metres.
    #[must_use]
    pub fn position(&self, joint: Joint) -> DVec3 {
        self.positions_m[joint.index()]
    }

    /// Orientation of `joint`'s segment, segment frame to world.
    #[must_use]
    pub fn rotation(&self, joint: Joint) -> DQuat {
        self.rotations[joint.index()]
    }

    /// A point fixed in `joint`'s segment frame, in world coordinates.
    #[must_use]
    pub fn point(&self, joint: Joint, local_m: DVec3) -> DVec3 {
        self.position(joint) + self.rotation(joint) * local_m
    }
}

/// World pose of one node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorPose {
    /// Mount point, world, metres.
    pub position_m: DVec3,
    /// Sensor frame to world.
    pub sensor_to_world: DQuat,
}

/// The canonical body at some height.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    height_m: f64,
    offsets_m: [DVec3; JOINT_COUNT],
    mounts: [SensorMount; SENSOR_COUNT],
    capsules: Vec<Capsule>,
    contacts: Vec<Contact>,
}

static CANONICAL: OnceLock<Result<Body, BodyError>> = OnceLock::new();

impl Body {
    /// The compiled-in canonical body at its reference height
    /// ([`Body::reference_height_m`]).
    ///
    /// # Errors
    /// Only if the compiled-in body.json is broken (a build error of this crate, which
    /// its tests catch).
    pub fn canonical() -> Result<Body, BodyError> {
        CANONICAL.get_or_init(|| Body::from_json(BODY_JSON)).clone()
    }

    /// Parse and check a body.json text.
    ///
    /// # Errors
    /// [`BodyError`] naming what is wrong (JSON line/column, joint order, parents,
    /// sensor order, bad numbers).
    pub fn from_json(text: &str) -> Result<Body, BodyError> {
        schema::parse(text)
    }

    /// Standing height (sole to top of head) this body was built or scaled to, metres.
    #[must_use]
    pub fn height_m(&self) -> f64 {
        self.height_m
    }

    /// Height of the compiled-in canonical body, metres.
    ///
    /// # Errors
    /// As [`Body::canonical`].
    pub fn reference_height_m() -> Result<f64, BodyError> {
        Body::canonical().map(|b| b.height_m)
    }

    /// The same body scaled uniformly to a standing height of `height_m` metres
    /// (offsets, mounts, capsules and contacts all scale; rotations do not change).
    ///
    /// # Errors
    /// [`BodyError::BadHeight`] if `height_m` is not finite and positive.
    pub fn scaled_to_height(&self, height_m: f64) -> Result<Body, BodyError> {
        if !(height_m.is_finite() && height_m > 0.0) {
            return Err(BodyError::BadHeight(height_m));
        }
        let s = height_m / self.height_m;
        let mut b = self.clone();
        b.height_m = height_m;
        b.offsets_m.iter_mut().for_each(|o| *o *= s);
        b.mounts.iter_mut().for_each(|m| m.position_m *= s);
        for c in &mut b.capsules {
            c.a_m *= s;
            c.b_m *= s;
            c.radius_m *= s;
        }
        b.contacts.iter_mut().for_each(|c| c.position_m *= s);
        Ok(b)
    }

    /// Rest offset of `joint` from its parent (for the pelvis: its rest position above
    /// the floor origin), metres, world axes.
    #[must_use]
    pub fn rest_offset_m(&self, joint: Joint) -> DVec3 {
        self.offsets_m[joint.index()]
    }

    /// Rest (T-pose) world positions of all joints, feet on y = 0.
    #[must_use]
    pub fn rest_positions_m(&self) -> [DVec3; JOINT_COUNT] {
        self.forward_kinematics(&Pose::rest(self.offsets_m[0])).positions_m
    }

    /// Rest length of the bone from `joint`'s parent to `joint`, metres (0 for the pelvis).
    #[must_use]
    pub fn bone_length_m(&self, joint: Joint) -> f64 {
        if joint.parent().is_some() { self.offsets_m[joint.index()].length() } else { 0.0 }
    }

    /// Mean leg length hip-knee-ankle, metres: what motion import scales root
    /// translation by.
    #[must_use]
    pub fn leg_length_m(&self) -> f64 {
        0.5 * (self.bone_length_m(Joint::LKnee)
            + self.bone_length_m(Joint::LAnkle)
            + self.bone_length_m(Joint::RKnee)
            + self.bone_length_m(Joint::RAnkle))
    }

    /// Mount of `sensor`.
    #[must_use]
    pub fn mount(&self, sensor: SensorId) -> SensorMount {
        self.mounts[sensor.index()]
    }

    /// Collision capsules, each fixed to one segment.
    #[must_use]
    pub fn capsules(&self) -> &[Capsule] {
        &self.capsules
    }

    /// Sole points (heels and toes).
    #[must_use]
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Forward kinematics: world joint positions and orientations of `pose`.
    ///
    /// Rotations are normalised on the way (a caller's accumulated drift does not
    /// stretch the body); bone lengths are the rest offsets by construction.
    #[must_use]
    pub fn forward_kinematics(&self, pose: &Pose) -> GlobalPose {
        let mut rot = [DQuat::IDENTITY; JOINT_COUNT];
        let mut pos = [DVec3::ZERO; JOINT_COUNT];
        for j in Joint::ALL {
            let local = pose.local_rotations[j.index()].normalize();
            match j.parent() {
                None => {
                    rot[j.index()] = local;
                    pos[j.index()] = pose.root_translation_m;
                }
                Some(p) => {
                    rot[j.index()] = rot[p.index()] * local;
                    pos[j.index()] = pos[p.index()] + rot[p.index()] * self.offsets_m[j.index()];
                }
            }
        }
        GlobalPose { positions_m: pos, rotations: rot }
    }

    /// World position and orientation of `sensor` on the posed body.
    #[must_use]
    pub fn sensor_pose(&self, global: &GlobalPose, sensor: SensorId) -> SensorPose {
        let m = self.mounts[sensor.index()];
        SensorPose {
            position_m: global.point(m.joint, m.position_m),
            sensor_to_world: global.rotation(m.joint) * m.sensor_to_segment,
        }
    }

    /// Poses of all six sensors, in sensor order.
    #[must_use]
    pub fn sensor_poses(&self, global: &GlobalPose) -> [SensorPose; SENSOR_COUNT] {
        SensorId::ALL.map(|s| self.sensor_pose(global, s))
    }

    /// World position of each sole contact point (same order as [`Body::contacts`]).
    #[must_use]
    pub fn contact_points_m(&self, global: &GlobalPose) -> Vec<DVec3> {
        self.contacts.iter().map(|c| global.point(c.joint, c.position_m)).collect()
    }

    /// Whether world point `p` lies inside any capsule of the posed body.
    #[must_use]
    pub fn contains(&self, global: &GlobalPose, p: DVec3) -> bool {
        self.capsules.iter().any(|c| {
            let a = global.point(c.joint, c.a_m);
            let b = global.point(c.joint, c.b_m);
            distance_to_segment(p, a, b) <= c.radius_m
        })
    }

    /// Fraction (0..=1) of the straight segment from `a` to `b` (world, metres) that
    /// lies inside the body, from `samples` points at the centres of equal sub-intervals.
    ///
    /// This is the occlusion measure of the paper's UWB noise model (Eq. 11: the larger
    /// noise applies when it is 0.2 or more). Mount points sit on the skin, so a segment
    /// between two nodes usually starts and ends at a capsule surface; `samples = 0` is
    /// treated as 1.
    #[must_use]
    pub fn occluded_fraction(&self, global: &GlobalPose, a: DVec3, b: DVec3, samples: usize) -> f64 {
        let n = samples.max(1);
        let inside = (0..n)
            .filter(|&k| self.contains(global, a.lerp(b, (k as f64 + 0.5) / n as f64)))
            .count();
        inside as f64 / n as f64
    }

    /// [`Body::occluded_fraction`] of the segment between two sensors' mount points.
    #[must_use]
    pub fn occluded_fraction_between(&self, global: &GlobalPose, a: SensorId, b: SensorId, samples: usize) -> f64 {
        let pa = self.sensor_pose(global, a).position_m;
        let pb = self.sensor_pose(global, b).position_m;
        self.occluded_fraction(global, pa, pb, samples)
    }
}

/// Distance from point `p` to the segment `a`-`b`.
fn distance_to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).length()
}
