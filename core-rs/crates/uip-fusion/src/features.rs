//! The model's input features: one definition, used by training (through `uip-py`) and
//! the browser (through `uip-wasm`) alike, so the two can never disagree.
//!
//! Layout of one frame, `f32`, [`MODEL_INPUT_LEN`] values, sensors in
//! [`SensorId::ALL`] order `[lw, rw, lk, rk, head, pelvis]` and pairs in
//! [`Pair::index`] order:
//!
//! | offset | len | content |
//! |---|---|---|
//! | [`ACC_OFFSET`] = 0 | 18 | accelerations, m/s^2, root frame: leaves `R_rootᵀ (a_i − a_root)`, pelvis `R_rootᵀ a_root` |
//! | [`ORI_OFFSET`] = 18 | 54 | orientations as row-major 3×3: leaves `R_rootᵀ R_i`, pelvis `R_root` (global) |
//! | [`DIST_OFFSET`] = 72 | 15 | pair distances divided by the wearer's head–pelvis normaliser |
//!
//! This is the PIP/TransPose input convention (accelerations not rescaled, as PIP and
//! UIP do) plus UIP's normalised distances. `R_i` is the *segment* orientation in the
//! model world frame (y up), after sensor-to-segment and heading calibration; `a_i` is
//! the gravity-free acceleration in that frame.

use glam::{DMat3, DVec3};
use uip_proto::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};

/// Offset of the accelerations.
pub const ACC_OFFSET: usize = 0;
/// Offset of the orientations.
pub const ORI_OFFSET: usize = ACC_OFFSET + 3 * SENSOR_COUNT;
/// Offset of the normalised distances.
pub const DIST_OFFSET: usize = ORI_OFFSET + 9 * SENSOR_COUNT;
/// Values per frame.
pub const MODEL_INPUT_LEN: usize = DIST_OFFSET + PAIR_COUNT;

/// The root sensor of the body model.
pub const ROOT: SensorId = SensorId::Pelvis;

/// Pair whose T-pose length on the wearer's body normalises the distances: head–pelvis
/// is nearly rigid (the spine), so the normalised distances are body-size invariant.
#[must_use]
pub fn normalising_pair() -> Pair {
    // Two distinct constants: cannot fail.
    Pair::new(SensorId::Head, SensorId::Pelvis).unwrap_or_else(|| unreachable!())
}

/// Normalisers below this (m) are implausible (the sensors are ~0.5–0.7 m apart on an
/// adult): the distances are then emitted as NaN, i.e. missing.
pub const MIN_NORMALISER_M: f64 = 0.2;

/// Builds one frame of model input.
///
/// `ori_world[i]`: segment-to-world rotation of sensor i; `acc_world[i]`: its free
/// acceleration (m/s^2, world); `distance_m`: the 15 (filtered) pair distances;
/// `normaliser_m`: the head–pelvis mount distance of the wearer's body in the T-pose
/// (from the configured body height), the same for every frame of a session. A
/// constant, not the frame's own filtered head–pelvis distance: dividing by a measured
/// value would put that one pair's noise into all fifteen.
///
/// Non-finite inputs propagate as NaN into the affected values only; callers check
/// that the values are finite before running the model.
#[must_use]
pub fn model_input(
    ori_world: &[DMat3; SENSOR_COUNT],
    acc_world: &[DVec3; SENSOR_COUNT],
    distance_m: &[f64; PAIR_COUNT],
    normaliser_m: f64,
) -> [f32; MODEL_INPUT_LEN] {
    let mut out = [0f32; MODEL_INPUT_LEN];
    let r = ROOT.index();
    let root_inv = ori_world[r].transpose();
    let a_root = acc_world[r];
    for s in SensorId::ALL {
        let i = s.index();
        let (acc, ori) = if i == r {
            (root_inv * a_root, ori_world[r])
        } else {
            (root_inv * (acc_world[i] - a_root), root_inv * ori_world[i])
        };
        out[ACC_OFFSET + 3 * i..ACC_OFFSET + 3 * i + 3].copy_from_slice(&acc.as_vec3().to_array());
        // glam is column-major; the layout is row-major: write the transpose's columns.
        let rows = ori.transpose().to_cols_array();
        for (k, v) in rows.iter().enumerate() {
            out[ORI_OFFSET + 9 * i + k] = *v as f32;
        }
    }
    let norm = if normaliser_m.is_finite() && normaliser_m >= MIN_NORMALISER_M { normaliser_m } else { f64::NAN };
    for (k, d) in distance_m.iter().enumerate() {
        out[DIST_OFFSET + k] = (d / norm) as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn root_frame_is_invariant_to_a_global_rotation() {
        let ori: [DMat3; 6] = core::array::from_fn(|i| DMat3::from_quat(DQuat::from_rotation_y(0.3 * i as f64)));
        let acc: [DVec3; 6] = core::array::from_fn(|i| DVec3::new(i as f64, 1.0, -2.0));
        let dist: [f64; 15] = core::array::from_fn(|k| 0.3 + 0.05 * k as f64);
        let a = model_input(&ori, &acc, &dist, 0.6);
        // Rotate the whole body about the vertical: leaves' features must not change.
        let g = DMat3::from_rotation_y(1.1);
        let ori2 = ori.map(|m| g * m);
        let acc2 = acc.map(|v| g * v);
        let b = model_input(&ori2, &acc2, &dist, 0.6);
        for k in 0..MODEL_INPUT_LEN {
            let root_ori = (ORI_OFFSET + 45..ORI_OFFSET + 54).contains(&k);
            if !root_ori {
                assert!((a[k] - b[k]).abs() < 1e-5, "value {k}: {} vs {}", a[k], b[k]);
            }
        }
        // Every distance is divided by the normaliser, the head-pelvis one included.
        let hp = normalising_pair().index();
        assert!((a[DIST_OFFSET + hp] - (dist[hp] / 0.6) as f32).abs() < 1e-6);
    }

    #[test]
    fn row_major_orientation_layout() {
        let m = DMat3::from_rotation_z(0.5);
        let ori = [DMat3::IDENTITY, DMat3::IDENTITY, DMat3::IDENTITY, DMat3::IDENTITY, DMat3::IDENTITY, m];
        let f = model_input(&ori, &[DVec3::ZERO; 6], &[0.5; 15], 0.6);
        let root = &f[ORI_OFFSET + 45..ORI_OFFSET + 54];
        // Row 0 of Rz(0.5) = [cos, -sin, 0].
        assert!((root[0] - 0.5f32.cos()).abs() < 1e-6);
        assert!((root[1] + 0.5f32.sin()).abs() < 1e-6);
    }

    #[test]
    fn one_noisy_pair_moves_only_its_own_value() {
        let mut dist = [0.5; 15];
        let a = model_input(&[DMat3::IDENTITY; 6], &[DVec3::ZERO; 6], &dist, 0.55);
        dist[normalising_pair().index()] += 0.05;
        let b = model_input(&[DMat3::IDENTITY; 6], &[DVec3::ZERO; 6], &dist, 0.55);
        for k in 0..PAIR_COUNT {
            let moved = (a[DIST_OFFSET + k] - b[DIST_OFFSET + k]).abs() > 1e-7;
            assert_eq!(moved, k == normalising_pair().index(), "pair {k}");
        }
    }

    #[test]
    fn implausible_normaliser_gives_missing_distances() {
        for bad in [f64::NAN, 0.0, 0.1] {
            let f = model_input(&[DMat3::IDENTITY; 6], &[DVec3::ZERO; 6], &[0.5; 15], bad);
            assert!(f[DIST_OFFSET..].iter().all(|v| v.is_nan()), "normaliser {bad}");
        }
    }
}
