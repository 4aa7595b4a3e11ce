//! SMPL parameter import (AMASS-style `poses`, `trans`, `mocap_framerate`).
//!
//! SMPL's zero pose is a T-pose whose joint frames are the world axes, like the
//! canonical body's, so SMPL local rotations apply unchanged; only the world's up axis
//! may differ (AMASS is z-up) and translation is re-floored. The arrays come in from the
//! caller (Python reads the `.npz`); no SMPL model file is read or needed.

use glam::{DQuat, DVec3};
use uip_body::{Body, JOINT_COUNT};

use crate::error::{MotionError, MotionErrorKind as K};
use crate::retarget::{level_and_floor, resample};
use crate::skeletons::SkeletonKind;
use crate::{LengthUnit, Motion, SourceInfo, MOTION_FPS};

/// World up axis of the source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpAxis {
    /// y up (SMPL model space, most BVH).
    Y,
    /// z up (AMASS world frame).
    Z,
}

/// SMPL parameters of one sequence, row-major arrays as stored in AMASS `.npz` files.
#[derive(Debug, Clone, Copy)]
pub struct SmplParams<'a> {
    /// `N x stride` axis-angle values (radians); the first 72 are the 24 body joints in
    /// SMPL order (SMPL-H/X have more columns: hands, face, ignored).
    pub poses: &'a [f64],
    /// Columns per row of `poses` (>= 72; 156 for SMPL-H AMASS files).
    pub stride: usize,
    /// `N x 3` root translation, metres.
    pub trans: &'a [f64],
    /// Frame rate (`mocap_framerate`), Hz.
    pub fps: f64,
    /// Up axis of `poses[0..3]` and `trans`.
    pub up: UpAxis,
    /// Hip-knee-ankle length of the subject, metres, if known (from its SMPL shape).
    /// Root translation is scaled by canonical / this; `None` keeps it unscaled.
    pub leg_length_m: Option<f64>,
}

/// Import SMPL parameters onto `body`. `source` names the sequence in errors.
///
/// # Errors
/// [`K::Shape`] for inconsistent arrays, [`K::BadNumber`] for non-finite values (with
/// the frame in the message), [`K::NoMotion`] for no frames or a bad rate.
pub fn import_smpl(p: &SmplParams<'_>, body: &Body, source: &str) -> Result<Motion, MotionError> {
    let e = |k: K| MotionError::new(source, None, k);
    if p.stride < 3 * JOINT_COUNT {
        return Err(e(K::Shape(format!("poses has {} columns, need >= 72", p.stride))));
    }
    if !p.poses.len().is_multiple_of(p.stride) {
        return Err(e(K::Shape(format!("poses length {} is not a multiple of {}", p.poses.len(), p.stride))));
    }
    let n = p.poses.len() / p.stride;
    if p.trans.len() != 3 * n {
        return Err(e(K::Shape(format!("trans has {} values, expected {} (N x 3 for N = {n})", p.trans.len(), 3 * n))));
    }
    if n == 0 {
        return Err(e(K::NoMotion("0 frames".into())));
    }
    if !(p.fps.is_finite() && p.fps > 0.0) {
        return Err(e(K::NoMotion(format!("mocap_framerate {} Hz", p.fps))));
    }
    let scale = match p.leg_length_m {
        Some(l) if l.is_finite() && l > 0.0 => body.leg_length_m() / l,
        Some(l) => return Err(e(K::Shape(format!("leg length {l} m")))),
        None => 1.0,
    };
    // z-up world -> y-up world: rotate -90 deg about x (z -> y, y -> -z).
    let world = match p.up {
        UpAxis::Y => DQuat::IDENTITY,
        UpAxis::Z => DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
    };
    let mut locals = Vec::with_capacity(n);
    let mut roots = Vec::with_capacity(n);
    for f in 0..n {
        let row = &p.poses[f * p.stride..f * p.stride + 3 * JOINT_COUNT];
        let t = &p.trans[3 * f..3 * f + 3];
        if let Some(bad) = row.iter().chain(t).position(|v| !v.is_finite()) {
            return Err(e(K::BadNumber(format!("frame {f}: value {bad} is not finite"))));
        }
        let mut q = [DQuat::IDENTITY; JOINT_COUNT];
        for (j, aa) in row.chunks_exact(3).enumerate() {
            q[j] = DQuat::from_scaled_axis(DVec3::new(aa[0], aa[1], aa[2]));
        }
        q[0] = world * q[0];
        locals.push(q);
        roots.push(world * DVec3::new(t[0], t[1], t[2]) * scale);
    }
    let (mut local_rotations, mut root_translation) = resample(&locals, &roots, p.fps);
    let ground = level_and_floor(body, &mut local_rotations, &mut root_translation);
    Ok(Motion {
        fps: MOTION_FPS,
        local_rotations,
        root_translation,
        source: source.to_string(),
        info: SourceInfo {
            skeleton: SkeletonKind::Smpl,
            source_fps: p.fps,
            source_frames: n,
            lead_in_frames: 0,
            unit: Some(LengthUnit::Metre),
            translation_scale: scale,
            floor_shift_m: ground.shift_m,
            floor_tilt_deg: ground.tilt_deg,
        },
    })
}
