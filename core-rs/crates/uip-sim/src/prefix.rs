//! The calibration prefix: a still T-pose blended into the clip's first frame.

use glam::{DQuat, DVec3};
use uip_body::{Body, Joint, Pose, JOINT_COUNT};

use crate::spline::{exp, log};

use crate::CalibrationPrefix;

/// Frames of the prefix at `fps`: `(still_frames, blend_frames)`, rounded to whole frames.
pub(crate) fn prefix_frames(prefix: &CalibrationPrefix, fps: f64) -> (usize, usize) {
    ((prefix.still_s * fps).round() as usize, (prefix.blend_s * fps).round() as usize)
}

/// Heading-only part of a pelvis orientation: the rotation about world +y that turns
/// the rest facing direction (+z) to the horizontal projection of the pelvis's +z.
fn heading(q: DQuat) -> DQuat {
    DQuat::from_rotation_y(heading_rad(q))
}

/// The angle of [`heading`] about world +y, radians (0 lying face up or down: no
/// heading to keep).
pub(crate) fn heading_rad(q: DQuat) -> f64 {
    let f = q * DVec3::Z;
    if f.x.hypot(f.z) < 1e-6 {
        return 0.0;
    }
    f.x.atan2(f.z)
}

/// Quintic ease 0→1 with zero first and second derivative at both ends.
fn smootherstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
}

/// Quintic with zero value, slope and curvature at 0, zero value and curvature and unit
/// slope at 1: added times `velocity × duration`, it makes a blend arrive with that
/// velocity without changing where it starts or ends.
fn arrival(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (-4.0 + x * (7.0 - 3.0 * x))
}

/// The T-pose the clip starts from: rest joint rotations, pelvis turned to the first
/// frame's heading, standing on the floor (pelvis at its rest height), half the
/// blend's travel behind the first frame's root (`velocity_m_s × blend_s / 2`
/// horizontally; see [`build`]).
pub(crate) fn t_pose_for(body: &Body, first: &Pose, velocity_m_s: DVec3, blend_s: f64) -> Pose {
    let behind = DVec3::new(velocity_m_s.x, 0.0, velocity_m_s.z) * (0.5 * blend_s);
    let mut p = Pose::rest(DVec3::new(
        first.root_translation_m.x - behind.x,
        body.rest_offset_m(Joint::Pelvis).y,
        first.root_translation_m.z - behind.z,
    ));
    p.local_rotations[Joint::Pelvis.index()] = heading(first.local_rotations[Joint::Pelvis.index()].normalize());
    p
}

/// `still` frames of T-pose then `blend` frames easing into `poses[0]` (not included)
/// and arriving with the clip's own velocity: the root's and every joint's rate over
/// the clip's first frame interval (`fps`). A plain ease (zero velocity at the end)
/// would put a velocity step at the join, e.g. 1.2 m/s for a walk: a jolt of ≈ 18 m/s²
/// on every node for a few frames (with the Eq. 10 smoothing), which no body makes.
/// Each joint follows `q0 · exp((1 − S) · log(q0⁻¹ q_T) + T · A · ω0)` (S the
/// smootherstep, A [`arrival`], T the blend time, ω0 the joint's first rate), the
/// root the same in position. The T-pose stands half the blend's travel behind the
/// clip's start, so the root moves forward all the way ([`t_pose_for`]).
pub(crate) fn build(body: &Body, poses: &[Pose], fps: f64, still: usize, blend: usize) -> Vec<Pose> {
    let first = poses[0];
    let blend_s = blend as f64 / fps;
    let (velocity, rates) = match poses.get(1) {
        Some(second) => (
            (second.root_translation_m - first.root_translation_m) * fps,
            core::array::from_fn(|j| log(first.local_rotations[j].normalize().inverse() * second.local_rotations[j].normalize()) * fps),
        ),
        None => (DVec3::ZERO, [DVec3::ZERO; JOINT_COUNT]),
    };
    let t = t_pose_for(body, &first, velocity, blend_s);
    let mut out = Vec::with_capacity(still + blend);
    out.extend(std::iter::repeat_n(t, still));
    let from_first: [DVec3; JOINT_COUNT] =
        core::array::from_fn(|j| log(first.local_rotations[j].normalize().inverse() * t.local_rotations[j]));
    for k in 0..blend {
        // Frame `blend` would be `first` itself.
        let x = k as f64 / blend as f64;
        let (back, ahead) = (1.0 - smootherstep(x), arrival(x) * blend_s);
        let mut p = t;
        for (j, dst) in p.local_rotations.iter_mut().enumerate() {
            *dst = (first.local_rotations[j].normalize() * exp(from_first[j] * back + rates[j] * ahead)).normalize();
        }
        p.root_translation_m = first.root_translation_m + (t.root_translation_m - first.root_translation_m) * back + velocity * ahead;
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrival_has_the_documented_ends() {
        let d = |f: fn(f64) -> f64, x: f64| (f(x + 1e-6) - f(x - 1e-6)) / 2e-6;
        let dd = |f: fn(f64) -> f64, x: f64| (f(x + 1e-4) - 2.0 * f(x) + f(x - 1e-4)) / 1e-8;
        assert!(arrival(0.0).abs() < 1e-12 && arrival(1.0).abs() < 1e-12);
        assert!(d(arrival, 1e-3).abs() < 1e-4 && (d(arrival, 1.0 - 1e-6) - 1.0).abs() < 1e-4);
        assert!(dd(arrival, 0.5e-3).abs() < 1e-1 && dd(arrival, 1.0 - 1e-3).abs() < 1e-1);
    }
}
