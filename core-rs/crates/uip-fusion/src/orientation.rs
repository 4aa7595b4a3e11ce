//! Per-node 6D orientation (gyroscope + accelerometer, no magnetometer).
//!
//! The filter is VQF (D. Laidig and T. Seel, "VQF: Highly accurate IMU orientation
//! estimation with bias estimation and magnetic disturbance rejection", Information
//! Fusion 91, 2023), run through the crates.io port `vqf-rs` 0.3 in its f64 build.
//! The reference implementation is the C++ core shipped in the PyPI package `vqf` 2.1.2;
//! `tests/python/test_orientation_vs_vqf.py` checks that this module agrees with it to
//! better than 0.01 deg at every sample of real recordings.
//!
//! # Where `vqf-rs` 0.3 differs from the reference, and what this module does about it
//!
//! Reading both sources side by side (`vqf-rs` `src/lib.rs` against `vqf/cpp/vqf.cpp`)
//! the update equations, filter initialisation, bias Kalman filter and defaults agree,
//! except for two corner cases:
//!
//! 1. **Upside-down inclination step.** When the low-pass filtered gravity in the 6D
//!    earth frame points straight down (within ~0.0001 deg), the reference applies a
//!    180 deg correction about the earth x axis, quaternion `[0, 1, 0, 0]`. `vqf-rs`
//!    uses `[0, 1, 0, 1]`, which after normalisation is a 180 deg turn about
//!    `(1, 0, 1)/sqrt 2`: it tips gravity onto the horizontal plane, a 90 deg error
//!    that then takes seconds (tau_acc) to decay. Real sensors essentially never hit
//!    this window (noise is far larger than 0.0001 deg), but simulated, noise-free
//!    nodes that start upside down always do. [`OrientationFilter`] detects the case
//!    exactly (it recomputes the same quantity from the filter state) and redoes the
//!    step with the correct 180 deg pre-rotation; see [`OrientationFilter::update`].
//! 2. **Very long sample periods.** The reference turns a Butterworth low-pass into a
//!    pass-through when its time constant is below half the sample period; `vqf-rs`
//!    does not, and its filter becomes unstable there. With the reference defaults this
//!    first matters for the rest-detection filter (tau 0.5 s) at periods above 1 s, so
//!    periods above [`MAX_SAMPLE_PERIOD_S`] are rejected.
//!
//! Two more differences need no action: `vqf-rs` panics (`unwrap`) where the reference
//! zeroes the Kalman gain on a singular matrix, but that matrix is `W + R P R^T` with
//! `W` a positive diagonal (about 1e6 at 100 Hz in the filter's internal units, never
//! below 90 at the accepted rates), so it is never singular for finite input; and it
//! asserts on
//! non-positive sample periods, which [`OrientationFilter::try_new`] rejects first.
//! Non-finite samples never reach it (see [`OrientationFilter::update`]).
//!
//! # Frames
//! - Sensor frame `S`: the IMU's own accelerometer/gyroscope axes.
//! - 6D earth frame `E`: z points up (against gravity), x and y are horizontal; the
//!   heading of x is arbitrary (it is the sensor's heading when the filter started and
//!   drifts slowly, since nothing observes it). Each node has its own `E`.
//!
//! Quaternions are Hamilton, active, `v_E = q_sensor_to_earth * v_S`, as in VQF.

use core::fmt;

use glam::{DQuat, DVec3};
use vqf_rs::{Params, Quaternion, VQF};

// Gravity removed from earth-frame accelerations is `uip_proto::STANDARD_GRAVITY_MPS2`.
// VQF itself never needs g (it only uses the direction of the specific force). Local
// gravity differs by up to about 0.3 % (latitude, altitude), which would show as a
// constant vertical free acceleration; the still-period accelerometer offset of
// `calibration` removes exactly that component.
use uip_proto::STANDARD_GRAVITY_MPS2;

/// Longest sample period accepted (s).
///
/// Twice the shortest low-pass time constant in the reference defaults (the 0.5 s
/// rest-detection filter). Beyond it the reference switches that filter to pass-through
/// and `vqf-rs` does not, so the two would disagree (and `vqf-rs` goes unstable).
pub const MAX_SAMPLE_PERIOD_S: f64 = 2.0 * REST_FILTER_TAU_S;

/// Rest-detection low-pass time constant of the reference defaults (s).
const REST_FILTER_TAU_S: f64 = 0.5;

/// Smallest `q_w` the reference's inclination step accepts before it switches to the
/// fixed 180 deg correction (`vqf.cpp`, `updateAcc`).
const FLIP_QW_THRESHOLD: f64 = 1e-6;

/// The VQF tuning this project uses: the reference defaults (PyPI `vqf` 2.1.2).
///
/// Spelled out, rather than taken from `Params::default()`, so that a change of default
/// in a future `vqf-rs` cannot silently change our filter; a unit test checks these
/// are still equal to the crate's defaults and the Python test checks them against
/// PyPI `vqf`. Magnetometer parameters stay at their defaults (unused in 6D).
#[must_use]
pub fn reference_params() -> Params {
    Params {
        tau_acc: 3.0,
        motion_bias_est_enabled: true,
        rest_bias_est_enabled: true,
        rest_min_t: 1.5,
        rest_filter_tau: REST_FILTER_TAU_S,
        rest_th_gyr: 2.0,     // deg/s
        rest_th_acc: 0.5,     // m/s^2
        bias_sigma_init: 0.5, // deg/s
        bias_forgetting_time: 100.0,
        bias_clip: 2.0, // deg/s
        bias_sigma_motion: 0.1,
        bias_vertical_forgetting_factor: 0.0001,
        bias_sigma_rest: 0.03,
        ..Params::default()
    }
}

/// Why an orientation could not be computed.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum OrientationError {
    /// The sample period is zero, negative or not finite. Usually a missing or garbled
    /// `sampling_rate`.
    InvalidSamplePeriod {
        /// The rejected period (s).
        sample_period_s: f64,
    },
    /// The sample period is longer than [`MAX_SAMPLE_PERIOD_S`] (rate below 1 Hz): the
    /// rate was probably given in kHz, or as a period instead of a rate.
    SamplePeriodTooLong {
        /// The rejected period (s).
        sample_period_s: f64,
    },
    /// Gyroscope and accelerometer sequences have different lengths.
    LengthMismatch {
        /// Number of gyroscope samples.
        gyr_len: usize,
        /// Number of accelerometer samples.
        acc_len: usize,
    },
    /// No samples were given.
    Empty,
    /// A sample holds NaN or infinity (a dropped packet decoded as garbage, or a gap
    /// filled with NaN).
    NonFinite {
        /// Index of the first offending sample.
        sample: usize,
        /// Which signal: `"gyr"` or `"acc"`.
        signal: &'static str,
    },
}

impl fmt::Display for OrientationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidSamplePeriod { sample_period_s } => write!(
                f,
                "sample period must be finite and positive, got {sample_period_s} s"
            ),
            Self::SamplePeriodTooLong { sample_period_s } => write!(
                f,
                "sample period {sample_period_s} s is longer than {MAX_SAMPLE_PERIOD_S} s \
                 (rate below {} Hz); was the rate given in the wrong unit?",
                1.0 / MAX_SAMPLE_PERIOD_S
            ),
            Self::LengthMismatch { gyr_len, acc_len } => write!(
                f,
                "gyr has {gyr_len} samples but acc has {acc_len}; they must be sampled together"
            ),
            Self::Empty => write!(f, "no samples given"),
            Self::NonFinite { sample, signal } => {
                write!(
                    f,
                    "{signal} sample {sample} is not finite (NaN or infinity)"
                )
            }
        }
    }
}

impl std::error::Error for OrientationError {}

/// Checks a sample period for use with [`OrientationFilter`].
fn check_sample_period(sample_period_s: f64) -> Result<(), OrientationError> {
    if !(sample_period_s.is_finite() && sample_period_s > 0.0) {
        return Err(OrientationError::InvalidSamplePeriod { sample_period_s });
    }
    if sample_period_s > MAX_SAMPLE_PERIOD_S {
        return Err(OrientationError::SamplePeriodTooLong { sample_period_s });
    }
    Ok(())
}

/// One node's 6D orientation filter (VQF, reference defaults).
///
/// Feed every IMU sample, in order, at the fixed rate given at construction.
pub struct OrientationFilter {
    vqf: VQF,
    sample_period_s: f64,
    /// Samples offered so far (applied or skipped): the index of the next one.
    skipped_samples: u64,
}

impl fmt::Debug for OrientationFilter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OrientationFilter")
            .field("sample_period_s", &self.sample_period_s)
            .field("quat_sensor_to_earth", &self.quat_sensor_to_earth())
            .field("gyro_bias_rad_s", &self.gyro_bias_rad_s())
            .field("is_resting", &self.is_resting())
            .field("skipped_samples", &self.skipped_samples)
            .finish()
    }
}

impl OrientationFilter {
    /// Creates a filter for samples `sample_period_s` seconds apart.
    ///
    /// # Panics
    /// If the period is not finite, not positive, or above [`MAX_SAMPLE_PERIOD_S`]; a
    /// period is configuration, fixed before any data flows. Use [`Self::try_new`] when
    /// the period comes from a file or a user.
    #[must_use]
    pub fn new(sample_period_s: f64) -> Self {
        match Self::try_new(sample_period_s) {
            Ok(filter) => filter,
            Err(err) => panic!("OrientationFilter::new: {err}"),
        }
    }

    /// Creates a filter, or says why the sample period is unusable.
    pub fn try_new(sample_period_s: f64) -> Result<Self, OrientationError> {
        check_sample_period(sample_period_s)?;
        Ok(Self {
            vqf: VQF::new(sample_period_s, None, None, Some(reference_params())),
            sample_period_s,
            skipped_samples: 0,
        })
    }

    /// The sample period this filter was built for (s).
    #[must_use]
    pub fn sample_period_s(&self) -> f64 {
        self.sample_period_s
    }

    /// Processes one sample: angular rate (rad/s) and specific force (m/s^2), both in
    /// the sensor frame.
    ///
    /// A sample with a NaN or infinite component is skipped (the state is left as it
    /// was, since one NaN would poison the filter for good) and counted in
    /// [`Self::skipped_samples`].
    /// As in VQF, an all-zero `acc_mps2` means "no accelerometer sample": only the
    /// gyroscope step runs.
    pub fn update(&mut self, gyr_rad_s: DVec3, acc_mps2: DVec3) {
        if gyr_rad_s.is_finite() && acc_mps2.is_finite() {
            self.step(gyr_rad_s.to_array(), acc_mps2.to_array());
        } else {
            self.skipped_samples += 1;
        }
    }

    /// Number of samples [`Self::update`] skipped because they were not finite.
    #[must_use]
    pub fn skipped_samples(&self) -> u64 {
        self.skipped_samples
    }

    /// One VQF step on finite input, with the upside-down correction (module docs, 1).
    fn step(&mut self, gyr: [f64; 3], acc: [f64; 3]) {
        self.vqf.update_gyr(gyr);
        let before = *self.vqf.state();
        self.vqf.update_acc(acc);
        if acc != [0.0; 3] && took_flipped_branch(&before, self.vqf.state()) {
            // Redo the accelerometer step from the state it started from, with the
            // reference's 180 deg correction about earth x applied first. Gravity then
            // points (almost exactly) up and `vqf-rs` takes its ordinary branch, whose
            // remaining correction is below 0.0001 deg: the result equals the
            // reference's to that accuracy, bias estimation included.
            let state = self.vqf.state_mut();
            *state = before;
            let mut flipped = Quaternion(0.0, 1.0, 0.0, 0.0) * before.acc_quat;
            flipped.normalize();
            state.acc_quat = flipped;
            self.vqf.update_acc(acc);
        }
    }

    /// Restarts the filter's low-passed gravity direction, as at power-on, keeping its
    /// orientation and bias. After a gap in the samples that direction is stale: it is
    /// held in the gyro-integrated frame, which misses the rotation made meanwhile, and
    /// would pull the tilt off for seconds (`tau_acc`) while it decays. Restarted, the
    /// tilt follows the new samples' mean at once.
    pub fn restart_tilt(&mut self) {
        self.vqf.state_mut().acc_lp_state = [[f64::NAN; 2]; 3];
    }

    /// The 6D orientation: rotation from the sensor frame to this node's earth frame
    /// (z up, arbitrary heading), `v_E = q * v_S`.
    #[must_use]
    pub fn quat_sensor_to_earth(&self) -> DQuat {
        let q = self.vqf.quat_6d();
        DQuat::from_xyzw(q.1, q.2, q.3, q.0)
    }

    /// True while VQF's rest detector sees the node at rest (gyro and accelerometer
    /// within 2 deg/s and 0.5 m/s^2 of their low-passed values for 1.5 s).
    #[must_use]
    pub fn is_resting(&self) -> bool {
        self.vqf.rest_detected()
    }

    /// Current gyroscope bias estimate in the sensor frame (rad/s). It is already
    /// subtracted inside the filter; it is exposed for logging and calibration.
    #[must_use]
    pub fn gyro_bias_rad_s(&self) -> DVec3 {
        DVec3::from_array(self.vqf.bias_estimate().0)
    }

    /// Replaces the filter's gyroscope bias estimate (sensor frame, rad/s) and its
    /// uncertainty (standard deviation per axis, rad/s), e.g. after the input has been
    /// corrected by a bias measured over a still period: the filter's own estimate,
    /// learnt from the same data, is then reset to zero with the measurement's
    /// uncertainty, or both corrections would be subtracted.
    pub fn set_gyro_bias(&mut self, bias_rad_s: DVec3, sigma_rad_s: f64) {
        if bias_rad_s.is_finite() && sigma_rad_s.is_finite() && sigma_rad_s > 0.0 {
            self.vqf.set_bias_estimate(bias_rad_s.to_array(), Some(sigma_rad_s));
        }
    }

    /// A sensor-frame specific force rotated into the earth frame with gravity
    /// ([`STANDARD_GRAVITY_MPS2`], along earth +z) removed: the node's free acceleration (m/s^2).
    ///
    /// Pass the same sample last given to [`Self::update`] to get the current free
    /// acceleration.
    #[must_use]
    pub fn free_acc_earth_mps2(&self, acc_mps2: DVec3) -> DVec3 {
        self.quat_sensor_to_earth() * acc_mps2 - DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2)
    }
}

/// Whether the `update_acc` that turned `before` into `after` took the reference's
/// fallback branch (gravity pointing straight down in the 6D earth frame).
///
/// Recomputes, with the same operations as `vqf-rs`, the normalised earth-frame
/// low-passed acceleration the step used: the low-passed acceleration it stored
/// (`after.last_acc_lp`, inertial frame) rotated by the inclination quaternion it started
/// from (`before.acc_quat`).
fn took_flipped_branch(before: &vqf_rs::State, after: &vqf_rs::State) -> bool {
    let v = before.acc_quat.rotate(after.last_acc_lp);
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let z = if norm < f64::EPSILON {
        v[2]
    } else {
        v[2] / norm
    };
    let q_w = ((z + 1.0) / 2.0).sqrt();
    q_w <= FLIP_QW_THRESHOLD
}

/// Runs a fresh [`OrientationFilter`] over a whole recording and returns the 6D
/// quaternion after every sample as `[w, x, y, z]` (sensor to earth).
///
/// Inputs are N x 3: angular rate in rad/s and specific force in m/s^2, sensor frame.
pub fn orient_batch(
    gyr_rad_s: &[[f64; 3]],
    acc_mps2: &[[f64; 3]],
    sample_period_s: f64,
) -> Result<Vec<[f64; 4]>, OrientationError> {
    check_sample_period(sample_period_s)?;
    if gyr_rad_s.len() != acc_mps2.len() {
        return Err(OrientationError::LengthMismatch {
            gyr_len: gyr_rad_s.len(),
            acc_len: acc_mps2.len(),
        });
    }
    if gyr_rad_s.is_empty() {
        return Err(OrientationError::Empty);
    }
    for (sample, (g, a)) in gyr_rad_s.iter().zip(acc_mps2).enumerate() {
        if !g.iter().all(|v| v.is_finite()) {
            return Err(OrientationError::NonFinite {
                sample,
                signal: "gyr",
            });
        }
        if !a.iter().all(|v| v.is_finite()) {
            return Err(OrientationError::NonFinite {
                sample,
                signal: "acc",
            });
        }
    }
    let mut filter = OrientationFilter::try_new(sample_period_s)?;
    Ok(gyr_rad_s
        .iter()
        .zip(acc_mps2)
        .map(|(g, a)| {
            filter.step(*g, *a);
            let q = filter.quat_sensor_to_earth();
            [q.w, q.x, q.y, q.z]
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = core::f64::consts::PI / 180.0;

    /// Angle of the rotation taking `a` to `b`, sign-invariant (rad).
    fn angle(a: DQuat, b: DQuat) -> f64 {
        2.0 * a.dot(b).abs().min(1.0).acos()
    }

    #[test]
    fn reference_params_equal_vqf_rs_defaults_and_the_brief() {
        let ours = reference_params();
        let theirs = Params::default();
        for (name, a, b) in [
            ("tau_acc", ours.tau_acc, theirs.tau_acc),
            ("rest_min_t", ours.rest_min_t, theirs.rest_min_t),
            (
                "rest_filter_tau",
                ours.rest_filter_tau,
                theirs.rest_filter_tau,
            ),
            ("rest_th_gyr", ours.rest_th_gyr, theirs.rest_th_gyr),
            ("rest_th_acc", ours.rest_th_acc, theirs.rest_th_acc),
            (
                "bias_sigma_init",
                ours.bias_sigma_init,
                theirs.bias_sigma_init,
            ),
            (
                "bias_forgetting_time",
                ours.bias_forgetting_time,
                theirs.bias_forgetting_time,
            ),
            ("bias_clip", ours.bias_clip, theirs.bias_clip),
            (
                "bias_sigma_motion",
                ours.bias_sigma_motion,
                theirs.bias_sigma_motion,
            ),
            (
                "bias_sigma_rest",
                ours.bias_sigma_rest,
                theirs.bias_sigma_rest,
            ),
            (
                "bias_vertical_forgetting_factor",
                ours.bias_vertical_forgetting_factor,
                theirs.bias_vertical_forgetting_factor,
            ),
        ] {
            assert_eq!(a, b, "{name}");
        }
        assert!(ours.motion_bias_est_enabled && ours.rest_bias_est_enabled);
        // The values named in reference.md.
        assert_eq!(
            [
                ours.tau_acc,
                ours.rest_min_t,
                ours.rest_th_gyr,
                ours.rest_th_acc
            ],
            [3.0, 1.5, 2.0, 0.5]
        );
        assert_eq!(
            [ours.bias_sigma_init, ours.bias_forgetting_time],
            [0.5, 100.0]
        );
    }

    #[test]
    fn still_and_level_converges_to_identity_inclination_and_rests() {
        let mut f = OrientationFilter::new(0.01);
        for _ in 0..300 {
            f.update(DVec3::ZERO, DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2));
        }
        let up = f.quat_sensor_to_earth() * DVec3::Z;
        assert!(up.angle_between(DVec3::Z) < 1e-9);
        assert!(
            f.is_resting(),
            "3 s still must count as rest (restMinT 1.5 s)"
        );
        assert!(f.free_acc_earth_mps2(DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2)).length() < 1e-9);
    }

    #[test]
    fn tilted_sensor_maps_gravity_to_earth_up() {
        // Sensor pitched 30 deg about its y axis: gravity reaction seen in the sensor.
        let q_true = DQuat::from_rotation_y(30.0 * DEG);
        let acc = q_true.inverse() * DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2);
        let mut f = OrientationFilter::new(0.01);
        for _ in 0..2000 {
            f.update(DVec3::ZERO, acc);
        }
        let acc_earth = f.quat_sensor_to_earth() * acc;
        assert!(acc_earth.angle_between(DVec3::Z) < 1e-6, "{acc_earth}");
        // 1e-6 rad of inclination error leaves up to 9.81e-6 m/s^2 of gravity.
        assert!(f.free_acc_earth_mps2(acc).length() < 1e-5);
    }

    #[test]
    fn constant_gyro_bias_is_estimated_at_rest() {
        let bias = DVec3::new(0.5, -0.3, 0.2) * DEG;
        let mut f = OrientationFilter::new(0.01);
        for _ in 0..6000 {
            f.update(bias, DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2));
        }
        assert!(f.is_resting());
        let err = (f.gyro_bias_rad_s() - bias).length();
        assert!(err < 0.01 * DEG, "bias error {} deg/s", err / DEG);
    }

    #[test]
    fn gyro_rotation_about_vertical_is_integrated() {
        // 90 deg/s about earth z for 1 s on a level sensor: heading turns 90 deg.
        let mut f = OrientationFilter::new(0.001);
        let rate = DVec3::new(0.0, 0.0, 90.0 * DEG);
        for _ in 0..1000 {
            f.update(rate, DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2));
        }
        let expected = DQuat::from_rotation_z(90.0 * DEG);
        let err = angle(f.quat_sensor_to_earth(), expected);
        assert!(err < 0.05 * DEG, "error {} deg", err / DEG);
    }

    #[test]
    fn upside_down_start_is_corrected_like_the_reference() {
        // Reference (PyPI vqf 2.1.2): quat6D == [0, 1, 0, 0] from the first sample on.
        // Plain vqf-rs 0.3 tips gravity onto the horizontal plane here.
        let mut plain = VQF::new(0.01, None, None, Some(reference_params()));
        plain.update([0.0; 3], [0.0, 0.0, -9.81], None);
        let p = plain.quat_6d();
        let plain_q = DQuat::from_xyzw(p.1, p.2, p.3, p.0);
        let plain_up = plain_q * DVec3::new(0.0, 0.0, -STANDARD_GRAVITY_MPS2);
        assert!(
            plain_up.angle_between(DVec3::Z) > 45.0 * DEG,
            "vqf-rs fixed upstream?"
        );

        let mut f = OrientationFilter::new(0.01);
        let reference = DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0);
        for i in 0..500 {
            f.update(DVec3::ZERO, DVec3::new(0.0, 0.0, -STANDARD_GRAVITY_MPS2));
            let err = angle(f.quat_sensor_to_earth(), reference);
            assert!(
                err < 1e-4 * DEG,
                "sample {i}: {} deg from reference",
                err / DEG
            );
        }
    }

    #[test]
    fn non_finite_samples_are_skipped() {
        let mut f = OrientationFilter::new(0.01);
        f.update(DVec3::ZERO, DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2));
        let q = f.quat_sensor_to_earth();
        f.update(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2));
        f.update(DVec3::ZERO, DVec3::new(0.0, f64::INFINITY, STANDARD_GRAVITY_MPS2));
        assert_eq!(f.skipped_samples(), 2);
        assert_eq!(f.quat_sensor_to_earth(), q);
        assert!(f.quat_sensor_to_earth().is_finite());
    }

    #[test]
    fn bad_sample_periods_are_errors() {
        for ts in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                OrientationFilter::try_new(ts),
                Err(OrientationError::InvalidSamplePeriod { .. })
            ));
        }
        assert!(matches!(
            OrientationFilter::try_new(1.5),
            Err(OrientationError::SamplePeriodTooLong { .. })
        ));
        assert!(OrientationFilter::try_new(MAX_SAMPLE_PERIOD_S).is_ok());
    }

    #[test]
    #[should_panic(expected = "sample period")]
    fn new_panics_with_a_message_on_a_bad_period() {
        let _ = OrientationFilter::new(0.0);
    }

    #[test]
    fn batch_matches_streaming_and_checks_input() {
        let gyr: Vec<[f64; 3]> = (0..400)
            .map(|i| {
                let t = i as f64 * 0.01;
                [0.3 * t.sin(), 0.2 * (2.0 * t).cos(), 0.1]
            })
            .collect();
        let acc: Vec<[f64; 3]> = (0..400)
            .map(|i| [0.1 * (i as f64 * 0.05).sin(), 0.2, 9.8])
            .collect();
        let batch = orient_batch(&gyr, &acc, 0.01).unwrap();
        let mut f = OrientationFilter::new(0.01);
        for (i, (g, a)) in gyr.iter().zip(&acc).enumerate() {
            f.update(DVec3::from_array(*g), DVec3::from_array(*a));
            let q = f.quat_sensor_to_earth();
            assert_eq!(batch[i], [q.w, q.x, q.y, q.z]);
        }

        assert_eq!(orient_batch(&[], &[], 0.01), Err(OrientationError::Empty));
        assert_eq!(
            orient_batch(&gyr, &acc[..3], 0.01),
            Err(OrientationError::LengthMismatch {
                gyr_len: 400,
                acc_len: 3
            })
        );
        let mut bad = acc.clone();
        bad[17][1] = f64::NAN;
        assert_eq!(
            orient_batch(&gyr, &bad, 0.01),
            Err(OrientationError::NonFinite {
                sample: 17,
                signal: "acc"
            })
        );
        assert!(matches!(
            orient_batch(&gyr, &acc, -1.0),
            Err(OrientationError::InvalidSamplePeriod { .. })
        ));
        let msg = OrientationError::NonFinite {
            sample: 17,
            signal: "acc",
        }
        .to_string();
        assert!(msg.contains("17") && msg.contains("acc"), "{msg}");
    }
}
