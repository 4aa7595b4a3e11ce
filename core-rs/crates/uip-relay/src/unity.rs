//! The frame change from the body's frame to Unity's, which both protocols use.
//!
//! The body (uip-body, the avatar, the model) is right-handed, metres, y up, facing +z
//! with its left at +x. Unity is left-handed, metres, y up; a humanoid faces +z with its
//! left at -x. So a point maps by mirroring x, `(x, y, z) -> (-x, y, z)`, and a rotation
//! by the same mirror, which for a quaternion is `(w, x, y, z) -> (w, x, -y, -z)`
//! (the rotation axis is a pseudovector: mirrored, then negated). Left and right stay
//! the body's own: SMPL's `l_hip` is Unity's `LeftUpperLeg`.

use glam::{DQuat, DVec3, EulerRot};

/// A point or offset in Unity's frame, `[x, y, z]`, metres.
#[must_use]
pub fn position(p: DVec3) -> [f32; 3] {
    [-p.x as f32, p.y as f32, p.z as f32]
}

/// A rotation in Unity's frame as Unity orders a quaternion: `[x, y, z, w]`.
#[must_use]
pub fn rotation(q: DQuat) -> [f32; 4] {
    [q.x as f32, -q.y as f32, -q.z as f32, q.w as f32]
}

/// A rotation in Unity's frame as `Transform.eulerAngles` gives it, degrees `[x, y, z]`:
/// applied z first, then x, then y (`q = qy * qx * qz`). Each in (-180, 180].
#[must_use]
pub fn euler_degrees(q: DQuat) -> [f32; 3] {
    let u = DQuat::from_xyzw(q.x, -q.y, -q.z, q.w);
    let (y, x, z) = u.to_euler(EulerRot::YXZ);
    [x.to_degrees() as f32, y.to_degrees() as f32, z.to_degrees() as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_keeps_rotation_and_point_consistent() {
        // Rotating a point then mirroring equals mirroring both then rotating.
        let q = DQuat::from_euler(EulerRot::XYZ, 0.3, -1.1, 0.4);
        let p = DVec3::new(0.2, -0.5, 0.9);
        let [x, y, z, w] = rotation(q);
        let qu = DQuat::from_xyzw(x.into(), y.into(), z.into(), w.into());
        let [px, py, pz] = position(p);
        let rotated_then_mirrored = position(q * p);
        let mirrored_then_rotated = qu * DVec3::new(px.into(), py.into(), pz.into());
        for k in 0..3 {
            assert!((f64::from(rotated_then_mirrored[k]) - mirrored_then_rotated[k]).abs() < 1e-6);
        }
    }

    #[test]
    fn euler_angles_rebuild_the_unity_quaternion() {
        let q = DQuat::from_euler(EulerRot::XYZ, 0.3, -1.1, 0.4);
        let [ex, ey, ez] = euler_degrees(q).map(|d| f64::from(d).to_radians());
        let rebuilt = DQuat::from_rotation_y(ey) * DQuat::from_rotation_x(ex) * DQuat::from_rotation_z(ez);
        let [x, y, z, w] = rotation(q);
        let unity = DQuat::from_xyzw(x.into(), y.into(), z.into(), w.into());
        assert!(rebuilt.angle_between(unity) < 1e-5);
        // A quarter turn to the left about y in the body's frame turns the other way in Unity's.
        let turn = euler_degrees(DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2));
        assert!((turn[1] + 90.0).abs() < 1e-4, "{turn:?}");
    }
}
