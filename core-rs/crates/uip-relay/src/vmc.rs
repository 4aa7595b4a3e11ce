//! VMC protocol output (Performer -> Marionette, protocol.vmc.info): one OSC bundle per
//! pose frame with `/VMC/Ext/OK`, `/VMC/Ext/T`, `/VMC/Ext/Root/Pos` and one
//! `/VMC/Ext/Bone/Pos` per humanoid bone our joints map to.
//!
//! Bone values are Unity `Transform.localPosition` / `localRotation` of a humanoid whose
//! T-pose has every bone rotation at identity (a VRM 0.x normalised model, what
//! VSeeFace, EVMC4U, VMC4B and the other Marionettes load), so a bone's local rotation is
//! the SMPL local rotation after the frame change of [`crate::unity`]. The root stays at
//! the origin; `Hips` carries the pelvis position and world orientation.

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use uip_body::{Body, Joint};

use crate::frame::PoseFrame;
use crate::unity;

/// Default Marionette port (VMC protocol).
pub const DEFAULT_PORT: u16 = 39539;

/// The Unity `HumanBodyBones` name of each joint that has one. SMPL's hand joints
/// (`l_hand`, `r_hand`: the knuckles) have no humanoid bone and are not sent.
pub const HUMANOID_BONES: [(Joint, &str); 22] = [
    (Joint::Pelvis, "Hips"),
    (Joint::LHip, "LeftUpperLeg"),
    (Joint::RHip, "RightUpperLeg"),
    (Joint::Spine1, "Spine"),
    (Joint::LKnee, "LeftLowerLeg"),
    (Joint::RKnee, "RightLowerLeg"),
    (Joint::Spine2, "Chest"),
    (Joint::LAnkle, "LeftFoot"),
    (Joint::RAnkle, "RightFoot"),
    (Joint::Spine3, "UpperChest"),
    (Joint::LFoot, "LeftToes"),
    (Joint::RFoot, "RightToes"),
    (Joint::Neck, "Neck"),
    (Joint::LCollar, "LeftShoulder"),
    (Joint::RCollar, "RightShoulder"),
    (Joint::Head, "Head"),
    (Joint::LShoulder, "LeftUpperArm"),
    (Joint::RShoulder, "RightUpperArm"),
    (Joint::LElbow, "LeftLowerArm"),
    (Joint::RElbow, "RightLowerArm"),
    (Joint::LWrist, "LeftHand"),
    (Joint::RWrist, "RightHand"),
];

fn msg(addr: &str, args: Vec<OscType>) -> OscPacket {
    OscPacket::Message(OscMessage { addr: addr.to_owned(), args })
}

fn floats<const N: usize>(v: [f32; N]) -> impl Iterator<Item = OscType> {
    v.into_iter().map(OscType::Float)
}

/// The bundle of one frame. `body` gives the bones' local positions (its rest offsets)
/// and `scale` multiplies every position (the user's height over the avatar's).
#[must_use]
pub fn bundle(frame: &PoseFrame, body: &Body, scale: f64) -> OscPacket {
    let mut content = vec![
        // Model loaded (1): the bones below are valid.
        msg("/VMC/Ext/OK", vec![OscType::Int(1)]),
        msg("/VMC/Ext/T", vec![OscType::Float(frame.time_s as f32)]),
        msg(
            "/VMC/Ext/Root/Pos",
            std::iter::once(OscType::String("root".into())).chain(floats([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])).collect(),
        ),
    ];
    for (joint, name) in HUMANOID_BONES {
        let local = if joint == Joint::Pelvis { frame.pose.root_translation_m } else { body.rest_offset_m(joint) };
        let args = std::iter::once(OscType::String(name.into()))
            .chain(floats(unity::position(local * scale)))
            .chain(floats(unity::rotation(frame.pose.local_rotations[joint.index()])))
            .collect();
        content.push(msg("/VMC/Ext/Bone/Pos", args));
    }
    // Immediate: Marionettes apply a bundle when it arrives.
    OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content })
}
