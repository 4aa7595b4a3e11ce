//! VRChat OSC trackers (docs.vrchat.com, "OSC Trackers"): `/tracking/trackers/1..8/
//! position|rotation` and, optionally, `/tracking/trackers/head/position|rotation`,
//! each three floats: world position in metres and Unity Euler angles in degrees.
//!
//! The eight trackers are the ones VRChat lists (hip, chest, both feet, both knees, both
//! elbows), placed on the joints of the avatar's body posed by the frame and scaled by
//! the user's height over the avatar's, as VRChat expects real-world metres; VRChat's
//! calibration then binds each tracker to its bone, so the tracker's orientation is the
//! segment's. The head is sent only when asked: VRChat uses it to align the trackers'
//! space with the headset's, which a head-mounted display usually does better.

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use uip_body::{Body, GlobalPose, Joint};

use crate::frame::PoseFrame;
use crate::unity;

/// Default VRChat OSC input port.
pub const DEFAULT_PORT: u16 = 9000;

/// Tracker number and the joint it sits on, in VRChat's order of listing.
pub const TRACKERS: [(u8, Joint); 8] = [
    (1, Joint::Pelvis),
    (2, Joint::Spine3),
    (3, Joint::LAnkle),
    (4, Joint::RAnkle),
    (5, Joint::LKnee),
    (6, Joint::RKnee),
    (7, Joint::LElbow),
    (8, Joint::RElbow),
];

fn vec3(addr: String, v: [f32; 3]) -> OscPacket {
    OscPacket::Message(OscMessage { addr, args: v.into_iter().map(OscType::Float).collect() })
}

/// The bundle of one frame: forward kinematics of `body` (the avatar's) posed by the
/// frame, positions times `scale`.
#[must_use]
pub fn bundle(frame: &PoseFrame, body: &Body, scale: f64, head: bool) -> OscPacket {
    let global: GlobalPose = body.forward_kinematics(&frame.pose);
    let mut content = Vec::with_capacity(18);
    let mut put = |name: String, joint: Joint| {
        content.push(vec3(format!("/tracking/trackers/{name}/position"), unity::position(global.position(joint) * scale)));
        content.push(vec3(format!("/tracking/trackers/{name}/rotation"), unity::euler_degrees(global.rotation(joint))));
    };
    for (n, joint) in TRACKERS {
        put(n.to_string(), joint);
    }
    if head {
        put("head".into(), Joint::Head);
    }
    OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content })
}
