//! The 24 SMPL joints and the six sensors, as enums rather than raw indices.

use uip_proto::SensorId;

/// One of the 24 joints of the SMPL kinematic tree, in SMPL order.
///
/// `Joint as usize` is the SMPL index (the layout of every `[_; 24]` array in this
/// crate); public APIs take a `Joint`, never a bare index.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Joint {
    Pelvis = 0,
    LHip,
    RHip,
    Spine1,
    LKnee,
    RKnee,
    Spine2,
    LAnkle,
    RAnkle,
    Spine3,
    LFoot,
    RFoot,
    Neck,
    LCollar,
    RCollar,
    Head,
    LShoulder,
    RShoulder,
    LElbow,
    RElbow,
    LWrist,
    RWrist,
    LHand,
    RHand,
}

/// Number of joints of the canonical body.
pub const JOINT_COUNT: usize = 24;

const NAMES: [&str; JOINT_COUNT] = [
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle",
    "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder",
    "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_hand", "r_hand",
];

/// SMPL parent table (reference.md); -1 for the root.
const PARENTS: [i8; JOINT_COUNT] =
    [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21];

impl Joint {
    /// All joints in SMPL order; parents always come before their children.
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::Pelvis, Joint::LHip, Joint::RHip, Joint::Spine1, Joint::LKnee, Joint::RKnee,
        Joint::Spine2, Joint::LAnkle, Joint::RAnkle, Joint::Spine3, Joint::LFoot, Joint::RFoot,
        Joint::Neck, Joint::LCollar, Joint::RCollar, Joint::Head, Joint::LShoulder,
        Joint::RShoulder, Joint::LElbow, Joint::RElbow, Joint::LWrist, Joint::RWrist,
        Joint::LHand, Joint::RHand,
    ];

    /// SMPL index of this joint (position in every `[_; 24]` array).
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Joint with SMPL index `i`, or `None` when `i >= 24`.
    #[must_use]
    pub fn from_index(i: usize) -> Option<Joint> {
        Joint::ALL.get(i).copied()
    }

    /// Parent in the SMPL tree; `None` for the pelvis (root).
    #[must_use]
    pub fn parent(self) -> Option<Joint> {
        let p = PARENTS[self.index()];
        if p < 0 { None } else { Joint::from_index(p as usize) }
    }

    /// SMPL joint name (`"l_elbow"`), as used in body.json and body.glb.
    #[must_use]
    pub const fn name(self) -> &'static str {
        NAMES[self as usize]
    }

    /// Joint named `name` (SMPL spelling, e.g. `"r_knee"`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Joint> {
        NAMES.iter().position(|n| *n == name).and_then(Joint::from_index)
    }

    /// Children of this joint in the SMPL tree.
    pub fn children(self) -> impl Iterator<Item = Joint> {
        Joint::ALL.into_iter().filter(move |j| j.parent() == Some(self))
    }
}

/// Segment whose orientation a node follows (reference.md: forearm = elbow joint
/// 18/19, shank = knee joint 4/5, head 15, pelvis 0). The nodes themselves are
/// `uip_proto::SensorId`, the one sensor type of the project.
#[must_use]
pub const fn segment(sensor: SensorId) -> Joint {
    match sensor {
        SensorId::LeftWrist => Joint::LElbow,
        SensorId::RightWrist => Joint::RElbow,
        SensorId::LeftKnee => Joint::LKnee,
        SensorId::RightKnee => Joint::RKnee,
        SensorId::Head => Joint::Head,
        SensorId::Pelvis => Joint::Pelvis,
    }
}
