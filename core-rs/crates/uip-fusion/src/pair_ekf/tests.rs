//! Unit tests of the pair EKF: exact dead reckoning, gating, refusal of bad input,
//! Jacobians, reacquisition and the degenerate ‖x‖ → 0 case.

use super::*;

const DT: f64 = 0.01;

fn filter_at(x: DVec3) -> PairEkf {
    PairEkf::new(x, PairEkfConfig::default()).unwrap()
}

#[test]
fn predict_only_integrates_constant_acceleration_exactly() {
    let x0 = DVec3::new(0.3, -0.2, 0.5);
    let (ai, aj) = (DVec3::new(0.5, 1.0, -2.0), DVec3::new(-1.0, 0.25, 1.0));
    let mut f = filter_at(x0);
    let steps = 137;
    for _ in 0..steps {
        f.predict(DT, ai, aj).unwrap();
    }
    let t = steps as f64 * DT;
    let a = aj - ai;
    let expected_x = x0 + 0.5 * a * t * t;
    assert!((f.relative_position_m() - expected_x).length() < 1e-12, "{:?}", f.relative_position_m());
    assert!((f.relative_velocity_mps() - a * t).length() < 1e-12);
    assert!((f.time_since_range_s() - t).abs() < 1e-12);
    // Uncertainty only grows without measurements.
    assert!(f.distance_variance_m2() > 0.1 * 0.1);
}

#[test]
fn covariance_follows_the_discrete_model() {
    // Zero input noise: P evolves as F P Fᵀ only, P_xx(t) = σp² + t² σv² per axis.
    // Without the bias state, to compare with the plain constant-velocity model.
    let quiet = SensorNoise { acc_std_mps2: 0.0, orientation_std_rad: 0.0 };
    let config =
        PairEkfConfig { noise_i: quiet, noise_j: quiet, acceleration_bias: None, ..PairEkfConfig::default() };
    let mut f = PairEkf::new(DVec3::X, config).unwrap();
    for _ in 0..100 {
        f.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
    }
    let expected = 0.1f64.powi(2) + 1.0 * 0.1f64.powi(2);
    assert!((f.covariance().get(0, 0) - expected).abs() < 1e-12);
    assert!((f.covariance().get(0, 3) - 0.1f64.powi(2)).abs() < 1e-12);
    // With the orientation term, a node at rest (specific force straight up) gains
    // uncertainty horizontally only.
    let tilt = SensorNoise { acc_std_mps2: 0.0, orientation_std_rad: 0.02 };
    let config = PairEkfConfig { noise_i: tilt, noise_j: quiet, acceleration_bias: None, ..PairEkfConfig::default() };
    let mut f = PairEkf::new(DVec3::X, config).unwrap();
    let before = *f.covariance();
    f.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
    let grown = |k: usize| f.covariance().get(k + 3, k + 3) - before.get(k + 3, k + 3);
    let expected = (0.02 * STANDARD_GRAVITY_MPS2 * DT).powi(2);
    assert!((grown(0) - expected).abs() < 1e-15 && (grown(1) - expected).abs() < 1e-15);
    assert!(grown(2).abs() < 1e-15);
}

#[test]
fn ranges_pull_the_distance_and_shrink_its_variance() {
    let mut f = filter_at(DVec3::new(0.5, 0.0, 0.0));
    let before = f.distance_variance_m2();
    let outcome = f.update_range(0.6, LOS_RANGE_STD_M.powi(2)).unwrap();
    assert!(matches!(outcome, UpdateOutcome::Accepted { .. }));
    // Prior σ 0.1 m, measurement σ 0.051 m: the estimate moves ≈ 80 % of the way.
    let w = 0.01 / (0.01 + 0.051f64.powi(2));
    assert!((f.distance_m() - (0.5 + w * 0.1)).abs() < 1e-9, "{}", f.distance_m());
    assert!(f.distance_variance_m2() < before);
    assert_eq!(f.time_since_range_s(), 0.0);
}

#[test]
fn gross_outlier_is_rejected_by_the_gate() {
    let mut f = filter_at(DVec3::new(0.0, 0.6, 0.0));
    let var = LOS_RANGE_STD_M.powi(2);
    for _ in 0..25 {
        f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
        assert!(f.update_range(0.6, var).unwrap().is_fused());
    }
    f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
    let before = f.clone();
    let outcome = f.update_range(1.6, var).unwrap();
    assert!(matches!(outcome, UpdateOutcome::Rejected { nis, .. } if nis > 12.0), "{outcome:?}");
    assert_eq!(f.relative_position_m(), before.relative_position_m());
    assert_eq!(f.covariance(), before.covariance());
    assert!((f.distance_m() - 0.6).abs() < 0.02);
}

#[test]
fn persistent_step_is_reacquired_after_the_rejection_limit() {
    // The rejection counter alone (the disagreement test would step in earlier).
    let config = PairEkfConfig { disagreement: None, ..PairEkfConfig::default() };
    let mut f = PairEkf::new(DVec3::new(0.0, 0.6, 0.0), config).unwrap();
    let var = LOS_RANGE_STD_M.powi(2);
    for _ in 0..25 {
        f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
        f.update_range(0.6, var).unwrap();
    }
    // The true distance jumped (a missed fast motion): 5 rejections, then reacquire.
    let mut outcomes = Vec::new();
    for _ in 0..10 {
        f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
        outcomes.push(f.update_range(1.2, var).unwrap());
    }
    let rejected = outcomes.iter().take_while(|o| matches!(o, UpdateOutcome::Rejected { .. })).count();
    assert_eq!(rejected, 5);
    assert!(matches!(outcomes[5], UpdateOutcome::Reacquired { .. }));
    assert!(outcomes[6..].iter().all(UpdateOutcome::is_fused));
    assert!((f.distance_m() - 1.2).abs() < 0.05, "{}", f.distance_m());
}

#[test]
fn bad_inputs_are_refused_without_touching_the_state() {
    let mut f = filter_at(DVec3::new(0.2, 0.3, -0.4));
    f.predict(DT, DVec3::X, DVec3::Y).unwrap();
    let before = f.clone();
    let nan = DVec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(f.predict(DT, nan, DVec3::ZERO), Err(EkfError::NonFiniteInput));
    assert_eq!(f.predict(DT, DVec3::ZERO, DVec3::INFINITY), Err(EkfError::NonFiniteInput));
    for dt in [f64::NAN, 0.0, -0.01, 2.0] {
        assert!(matches!(f.predict(dt, DVec3::ZERO, DVec3::ZERO), Err(EkfError::BadTimeStep { .. })));
    }
    assert_eq!(f.update_range(f64::NAN, 0.01), Err(EkfError::NonFiniteInput));
    for var in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        assert_eq!(f.update_range(0.5, var), Err(EkfError::BadVariance));
    }
    assert_eq!(f.update_range_rate(f64::NAN, 1.0), Err(EkfError::NonFiniteInput));
    let nan_q = DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    assert_eq!(f.set_orientations(nan_q, DQuat::IDENTITY), Err(EkfError::NonFiniteInput));
    assert_eq!(f.set_orientations(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), DQuat::IDENTITY), Err(EkfError::BadOrientation));
    assert_eq!(f, before);
    assert!(PairEkf::new(nan, PairEkfConfig::default()).is_err());
    let bad = PairEkfConfig { gate_nis: -1.0, ..PairEkfConfig::default() };
    assert_eq!(PairEkf::new(DVec3::X, bad), Err(EkfError::BadConfig));
}

#[test]
fn zero_relative_position_stays_finite() {
    // Initialised (wrongly) at zero distance: the range update still has a direction
    // and pulls the estimate out; the rate update declines.
    let mut f = filter_at(DVec3::ZERO);
    assert_eq!(f.update_range_rate(0.5, 1.0), Ok(UpdateOutcome::Skipped));
    for _ in 0..20 {
        f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
        f.update_range(0.4, 0.051f64.powi(2)).unwrap();
    }
    assert!(f.relative_position_m().is_finite() && f.covariance().is_finite());
    assert!((f.distance_m() - 0.4).abs() < 0.05, "{}", f.distance_m());
}

#[test]
fn range_rate_jacobian_matches_finite_differences() {
    let (x, v) = (DVec3::new(0.3, -0.4, 0.2), DVec3::new(1.0, 0.5, -0.7));
    let rate = |x: DVec3, v: DVec3| x.dot(v) / x.length();
    let h = range_rate_jacobian(x, v);
    let eps = 1e-6;
    for k in 0..3 {
        let e = DVec3::AXES[k] * eps;
        let dx = (rate(x + e, v) - rate(x - e, v)) / (2.0 * eps);
        let dv = (rate(x, v + e) - rate(x, v - e)) / (2.0 * eps);
        assert!((h[k] - dx).abs() < 1e-8 && (h[k + 3] - dv).abs() < 1e-8, "axis {k}");
    }
}

#[test]
fn range_rate_update_corrects_radial_velocity_only() {
    let mut f = filter_at(DVec3::new(0.5, 0.0, 0.0));
    // Tangential velocity is not observed by the range rate.
    let outcome = f.update_range_rate(0.3, 0.01).unwrap();
    assert!(outcome.is_fused());
    let v = f.relative_velocity_mps();
    // Prior σv² 0.01 and measurement variance 0.01: half-way to 0.3.
    assert!((v.x - 0.15).abs() < 1e-12 && v.y.abs() < 1e-12 && v.z.abs() < 1e-12, "{v:?}");
    assert!((f.range_rate_mps() - v.x).abs() < 1e-12);
}

#[test]
fn relative_orientation_is_qi_inverse_qj() {
    let mut f = filter_at(DVec3::X);
    let qi = DQuat::from_rotation_z(0.3);
    let qj = DQuat::from_rotation_x(-0.5) * DQuat::from_rotation_z(0.3);
    f.set_orientations(qi, qj).unwrap();
    let expected = qi.inverse() * qj;
    assert!(f.relative_orientation().abs_diff_eq(expected, 1e-12) || f.relative_orientation().abs_diff_eq(-expected, 1e-12));
}

#[test]
fn bias_state_couples_into_position_and_can_be_switched_off() {
    // With the bias state, uncertainty of b leaks into x as dt²/2 per step...
    let mut with_bias = filter_at(DVec3::X);
    let no_bias_config = PairEkfConfig { acceleration_bias: None, ..PairEkfConfig::default() };
    let mut without = PairEkf::new(DVec3::X, no_bias_config).unwrap();
    for _ in 0..100 {
        with_bias.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
        without.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
    }
    // ...σb² t⁴/4 = 0.35² / 4 more position variance after 1 s (plus the random walk).
    let extra = with_bias.covariance().get(0, 0) - without.covariance().get(0, 0);
    assert!((extra - 0.35f64.powi(2) / 4.0).abs() < 1e-3, "{extra}");
    assert!(with_bias.covariance().get(0, 6) < 0.0);
    // Switched off, the bias block stays exactly zero.
    assert!((6..9).all(|k| without.covariance().get(k, k) == 0.0 && without.covariance().get(0, k) == 0.0));
    assert_eq!(without.acceleration_bias_mps2(), DVec3::ZERO);
}

#[test]
fn constant_input_bias_is_learnt_from_ranges() {
    // Node j is at rest 0.5 m along x from i, but its acceleration reads 0.3 m/s²
    // along x (a tilt leak). Ranges keep the distance; the filter learns the bias.
    let mut f = filter_at(DVec3::new(0.5, 0.0, 0.0));
    let leak = DVec3::new(0.3, 0.0, 0.0);
    for k in 1..=1000 {
        f.predict(DT, DVec3::ZERO, leak).unwrap();
        if k % 4 == 0 {
            f.update_range(0.5, LOS_RANGE_STD_M.powi(2)).unwrap();
        }
    }
    assert!((f.acceleration_bias_mps2().x - 0.3).abs() < 0.03, "{:?}", f.acceleration_bias_mps2());
    assert!((f.distance_m() - 0.5).abs() < 0.01);
}

#[test]
fn tangential_uncertainty_is_capped_radial_is_not() {
    let mut f = filter_at(DVec3::new(0.0, 0.0, 0.5));
    for _ in 0..300 {
        f.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
    }
    let p = f.covariance();
    // Tangential (x, y here) at most (0.2 · 0.5 m)², radial (z) free to grow.
    assert!(p.get(0, 0) <= 0.1f64.powi(2) * 1.0001 && p.get(1, 1) <= 0.1f64.powi(2) * 1.0001, "{p:?}");
    assert!(p.get(2, 2) > 0.1f64.powi(2) * 2.0);
    assert!(p.looks_like_covariance());
    // Without the cap the same prediction lets the tangential variance grow on.
    let config = PairEkfConfig { max_tangential_std_ratio: None, ..PairEkfConfig::default() };
    let mut free = PairEkf::new(DVec3::new(0.0, 0.0, 0.5), config).unwrap();
    for _ in 0..300 {
        free.predict(DT, DVec3::ZERO, DVec3::ZERO).unwrap();
    }
    assert!(free.covariance().get(0, 0) > 0.1f64.powi(2) * 2.0);
}

#[test]
fn velocity_prior_pulls_unobserved_velocity_towards_zero() {
    let mut f = filter_at(DVec3::new(0.5, 0.0, 0.0));
    // A tangential acceleration burst the ranges cannot see.
    for _ in 0..20 {
        f.predict(DT, DVec3::ZERO, DVec3::new(0.0, 2.0, 0.0)).unwrap();
    }
    let before = f.relative_velocity_mps().y;
    f.update_velocity_prior(0.5).unwrap();
    let after = f.relative_velocity_mps().y;
    assert!(after > 0.0 && after < before, "{before} -> {after}");
    assert_eq!(f.update_velocity_prior(f64::NAN), Err(EkfError::BadVariance));
}

#[test]
fn persistent_disagreement_is_reacquired_by_the_cusum_test() {
    let var = LOS_RANGE_STD_M.powi(2);
    let settled = || {
        let mut f = filter_at(DVec3::new(0.0, 0.6, 0.0));
        for _ in 0..25 {
            f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
            f.update_range(0.6, var).unwrap();
        }
        f
    };
    // A step far outside the gate: the test reacquires at the third range in a row.
    let mut f = settled();
    let mut outcomes = Vec::new();
    for _ in 0..6 {
        f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
        outcomes.push(f.update_range(1.2, var).unwrap());
    }
    assert!(outcomes[..2].iter().all(|o| matches!(o, UpdateOutcome::Rejected { .. })), "{outcomes:?}");
    assert!(matches!(outcomes[2], UpdateOutcome::Reacquired { .. }), "{outcomes:?}");
    assert!((f.distance_m() - 1.2).abs() < 0.05, "{}", f.distance_m());
    // Gross outliers between good ranges, of alternating sign or of one sign but
    // isolated (one range in eight), never add up to an alarm: the gate refuses each.
    for pattern in [[1.6, 0.6, 0.1, 0.6, 1.6, 0.6, 0.1, 0.6], [1.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6]] {
        let mut f = settled();
        for k in 0..40 {
            f.predict(0.04, DVec3::ZERO, DVec3::ZERO).unwrap();
            let outcome = f.update_range(pattern[k % 8], var).unwrap();
            assert!(!matches!(outcome, UpdateOutcome::Reacquired { .. }), "{pattern:?}, range {k}: {outcome:?}");
        }
        assert!((f.distance_m() - 0.6).abs() < 0.02);
    }
}
