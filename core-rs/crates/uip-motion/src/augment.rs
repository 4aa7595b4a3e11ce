//! Training augmentations of an imported [`Motion`]: left/right mirror, playback
//! speed and time reversal. Height and mount jitter are the simulator's business (`uip-sim`).

use glam::{DQuat, DVec3};
use uip_body::{Joint, JOINT_COUNT};

use crate::{retarget, Motion, MOTION_FPS};

/// Left/right joint pairs of the SMPL-24 topology, by name.
const MIRROR_PAIRS: [(&str, &str); 9] = [
    ("l_hip", "r_hip"),
    ("l_knee", "r_knee"),
    ("l_ankle", "r_ankle"),
    ("l_foot", "r_foot"),
    ("l_collar", "r_collar"),
    ("l_shoulder", "r_shoulder"),
    ("l_elbow", "r_elbow"),
    ("l_wrist", "r_wrist"),
    ("l_hand", "r_hand"),
];

/// Reflection of a rotation through the body's sagittal plane (x → −x; left is +x):
/// `M R M` with `M = diag(−1, 1, 1)`, i.e. (w, x, y, z) → (w, x, −y, −z).
fn reflect(q: DQuat) -> DQuat {
    DQuat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

impl Motion {
    /// The clip performed mirror-image: left and right swapped, reflected through the
    /// sagittal plane. Exact for the canonical body, which is left/right symmetric.
    #[must_use]
    pub fn mirrored(&self) -> Motion {
        let mut swap: [usize; JOINT_COUNT] = core::array::from_fn(|i| i);
        for (l, r) in MIRROR_PAIRS {
            if let (Some(a), Some(b)) = (Joint::from_name(l), Joint::from_name(r)) {
                swap[a.index()] = b.index();
                swap[b.index()] = a.index();
            }
        }
        let local_rotations = self
            .local_rotations
            .iter()
            .map(|frame| core::array::from_fn(|i| reflect(frame[swap[i]])))
            .collect();
        let root_translation = self.root_translation.iter().map(|t| DVec3::new(-t.x, t.y, t.z)).collect();
        Motion {
            fps: self.fps,
            local_rotations,
            root_translation,
            source: format!("{} (mirrored)", self.source),
            info: self.info.clone(),
        }
    }

    /// The clip played `speed` times faster (0.8–1.2 for augmentation), resampled to
    /// 60 Hz with slerp.
    ///
    /// # Panics
    /// If `speed` is not finite and positive (augmentation parameters are code, not
    /// data).
    #[must_use]
    pub fn time_scaled(&self, speed: f64) -> Motion {
        assert!(speed.is_finite() && speed > 0.0, "speed must be positive, got {speed}");
        // Treat the frames as recorded at 60·speed Hz and resample to 60 Hz.
        let (local_rotations, root_translation) =
            retarget::resample(&self.local_rotations, &self.root_translation, MOTION_FPS as f64 * speed);
        Motion {
            fps: self.fps,
            local_rotations,
            root_translation,
            source: format!("{} (x{speed:.3})", self.source),
            info: self.info.clone(),
        }
    }

    /// The clip played backwards. A forward walk becomes a backward one: the mocap
    /// archives hold almost no backward walking, and the root velocity and foot
    /// contacts learnt from forward walks alone point the wrong way when the wearer
    /// steps back. Accelerations are even in time and come out the same; the foot
    /// contacts swap heel strike for toe-off, which the contact labels (speed and height
    /// per frame) follow.
    #[must_use]
    pub fn time_reversed(&self) -> Motion {
        Motion {
            fps: self.fps,
            local_rotations: self.local_rotations.iter().rev().copied().collect(),
            root_translation: self.root_translation.iter().rev().copied().collect(),
            source: format!("{} (reversed)", self.source),
            info: self.info.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_twice_is_identity_reversal_flips_time_and_speed_changes_length() {
        let frames = 120;
        let local_rotations: Vec<[DQuat; JOINT_COUNT]> = (0..frames)
            .map(|k| core::array::from_fn(|j| DQuat::from_euler(glam::EulerRot::XYZ, 0.01 * k as f64, 0.02 * j as f64, 0.3)))
            .collect();
        let root_translation = (0..frames).map(|k| DVec3::new(0.01 * k as f64, 0.9, 0.0)).collect();
        let info = crate::SourceInfo {
            skeleton: crate::SkeletonKind::Smpl,
            source_fps: 60.0,
            source_frames: frames,
            lead_in_frames: 0,
            unit: None,
            translation_scale: 1.0,
            floor_shift_m: 0.0,
            floor_tilt_deg: 0.0,
        };
        let m = Motion { fps: MOTION_FPS, local_rotations, root_translation, source: "t".into(), info };
        let back = m.mirrored().mirrored();
        for (a, b) in m.local_rotations.iter().zip(&back.local_rotations) {
            for j in 0..JOINT_COUNT {
                assert!(a[j].angle_between(b[j]) < 1e-6);
            }
        }
        let l = Joint::from_name("l_elbow").unwrap().index();
        let r = Joint::from_name("r_elbow").unwrap().index();
        let mir = m.mirrored();
        assert!(mir.local_rotations[5][l].angle_between(reflect(m.local_rotations[5][r])) < 1e-6);
        let rev = m.time_reversed();
        assert_eq!(rev.frames(), frames);
        assert_eq!(rev.root_translation[0], m.root_translation[frames - 1]);
        assert!(rev.local_rotations[3][l].angle_between(m.local_rotations[frames - 4][l]) < 1e-12);
        assert_eq!(rev.time_reversed().root_translation, m.root_translation);
        let fast = m.time_scaled(1.2);
        assert!((fast.frames() as f64 - frames as f64 / 1.2).abs() <= 2.0, "{}", fast.frames());
    }
}
