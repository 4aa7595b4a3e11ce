//! The relay's one input: pose frames, as the app sends them (docs/stream.md).
//!
//! A binary WebSocket message holds 1 to [`MAX_FRAMES_PER_MESSAGE`] frames of
//! [`FLOATS_PER_FRAME`] little-endian `f32` each: the frame time (s, session clock), the
//! pelvis position (3, m, y up) and the 24 SMPL local rotations (w x y z each, relative
//! to the T-pose rest; the pelvis entry is its world orientation) — the model's pose
//! output as the avatar draws it. Nothing else is ever turned into OSC.

use std::fmt;

use glam::{DQuat, DVec3};
use uip_body::{Pose, JOINT_COUNT};

/// Floats per frame: time, root (3), 24 rotations (4 each).
pub const FLOATS_PER_FRAME: usize = 1 + 3 + 4 * JOINT_COUNT;
/// Bytes per frame on the wire.
pub const BYTES_PER_FRAME: usize = 4 * FLOATS_PER_FRAME;
/// Frames one message may carry: two seconds at the model's 60 Hz (a step brings a
/// few; anything larger is not from the app).
pub const MAX_FRAMES_PER_MESSAGE: usize = 120;

/// One pose frame, checked: finite values, unit-length rotations (within 1e-3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    /// Frame time, s, on the app's session clock.
    pub time_s: f64,
    /// The pose (local rotations as sent, f32 widened to f64).
    pub pose: Pose,
}

/// Why a message was refused. The relay answers with its text and keeps running.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameError {
    /// The message is not a whole number of frames, or holds none or too many.
    Length(usize),
    /// A value of a frame is NaN or infinite.
    NotFinite {
        /// Index of the frame in the message.
        frame: usize,
    },
    /// A rotation is not a unit quaternion.
    NotUnit {
        /// Index of the frame in the message.
        frame: usize,
        /// SMPL index of the joint.
        joint: usize,
        /// Its norm.
        norm: f64,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Length(n) => write!(
                f,
                "a pose message is 1 to {MAX_FRAMES_PER_MESSAGE} frames of {BYTES_PER_FRAME} bytes; got {n} bytes"
            ),
            Self::NotFinite { frame } => write!(f, "frame {frame}: a value is NaN or infinite"),
            Self::NotUnit { frame, joint, norm } => {
                write!(f, "frame {frame}: rotation of joint {joint} has norm {norm:.4}, not 1")
            }
        }
    }
}

impl std::error::Error for FrameError {}

/// Parses a binary message into frames; refuses the whole message on any bad frame.
pub fn parse_frames(bytes: &[u8]) -> Result<Vec<PoseFrame>, FrameError> {
    let n = bytes.len() / BYTES_PER_FRAME;
    if bytes.len() % BYTES_PER_FRAME != 0 || n == 0 || n > MAX_FRAMES_PER_MESSAGE {
        return Err(FrameError::Length(bytes.len()));
    }
    bytes
        .chunks_exact(BYTES_PER_FRAME)
        .enumerate()
        .map(|(k, chunk)| {
            let v: Vec<f64> = chunk
                .chunks_exact(4)
                .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])))
                .collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(FrameError::NotFinite { frame: k });
            }
            let mut local_rotations = [DQuat::IDENTITY; JOINT_COUNT];
            for (j, q) in local_rotations.iter_mut().enumerate() {
                let at = 4 + 4 * j;
                // w x y z on the wire; glam takes x y z w.
                let r = DQuat::from_xyzw(v[at + 1], v[at + 2], v[at + 3], v[at]);
                let norm = r.length();
                if (norm - 1.0).abs() > 1e-3 {
                    return Err(FrameError::NotUnit { frame: k, joint: j, norm });
                }
                *q = r;
            }
            Ok(PoseFrame {
                time_s: v[0],
                pose: Pose { local_rotations, root_translation_m: DVec3::new(v[1], v[2], v[3]) },
            })
        })
        .collect()
}

/// Encodes frames as the app does (tests, and the format's one definition in Rust).
#[must_use]
pub fn encode_frames(frames: &[PoseFrame]) -> Vec<u8> {
    let mut out = Vec::with_capacity(frames.len() * BYTES_PER_FRAME);
    for f in frames {
        let mut put = |x: f64| out.extend_from_slice(&(x as f32).to_le_bytes());
        put(f.time_s);
        let r = f.pose.root_translation_m;
        [r.x, r.y, r.z].into_iter().for_each(&mut put);
        for q in f.pose.local_rotations {
            [q.w, q.x, q.y, q.z].into_iter().for_each(&mut put);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: f64) -> PoseFrame {
        let mut pose = Pose::rest(DVec3::new(0.1, 0.9, -0.2));
        pose.local_rotations[18] = DQuat::from_rotation_y(0.7);
        PoseFrame { time_s: t, pose }
    }

    #[test]
    fn round_trips_through_the_wire_format() {
        let frames = [frame(1.0), frame(1.0 + 1.0 / 60.0)];
        let back = parse_frames(&encode_frames(&frames)).unwrap();
        assert_eq!(back.len(), 2);
        let q = back[0].pose.local_rotations[18];
        assert!(q.angle_between(DQuat::from_rotation_y(0.7)) < 1e-6);
        assert!((back[1].time_s - frames[1].time_s).abs() < 1e-6);
    }

    #[test]
    fn refuses_bad_lengths_nan_and_non_unit_rotations() {
        assert_eq!(parse_frames(&[]), Err(FrameError::Length(0)));
        assert_eq!(parse_frames(&[0; 401]), Err(FrameError::Length(401)));
        assert!(matches!(parse_frames(&vec![0; BYTES_PER_FRAME * 121]), Err(FrameError::Length(_))));
        let mut bytes = encode_frames(&[frame(0.0), frame(0.1)]);
        bytes[BYTES_PER_FRAME + 8..BYTES_PER_FRAME + 12].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(parse_frames(&bytes), Err(FrameError::NotFinite { frame: 1 }));
        let mut bytes = encode_frames(&[frame(0.0)]);
        bytes[16..20].copy_from_slice(&2f32.to_le_bytes()); // pelvis w = 2
        assert!(matches!(parse_frames(&bytes), Err(FrameError::NotUnit { frame: 0, joint: 0, .. })));
    }
}
