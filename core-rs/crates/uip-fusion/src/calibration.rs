//! Session calibration (paper 3.2.2 and 4.1: a T-pose at the start of every session).
//!
//! Three steps, each its own function:
//! 1. [`estimate_imu_offsets`]: gyroscope bias and accelerometer offset from a still
//!    period, which is rejected if the node was not still.
//! 2. [`solve_tpose`]: each node's heading and constant mount rotation, sensor to
//!    segment, from its orientation in the T-pose and its segment's nominal mount.
//!
//! # Frames (see also [`crate::frames`])
//! - `S`: a node's sensor frame (its IMU axes).
//! - `E`: the node's VQF 6D earth frame: z up, heading arbitrary.
//! - `W`: the model world frame: y up, the T-posed model faces +z
//!   ([`MODEL_FORWARD`]).
//! - `B`: the frame of the body segment the node is strapped to, as the body model
//!   defines it (e.g. an SMPL joint frame; `reference.md` lists which segment each node
//!   follows).
//!
//! Rotations are named `quat_a_to_b`: `v_b = quat_a_to_b * v_a`. A node's segment
//! orientation at any time is
//! `quat_segment_to_world = E2W * earth_heading * quat_sensor_to_earth * inv(quat_sensor_to_segment)`
//! (`E2W` = [`earth_to_model_world`]); the T-pose fixes the node's `earth_heading` and
//! `quat_sensor_to_segment` by requiring that this be the identity (every segment of
//! the SMPL rest pose is aligned with the world). One T-pose cannot separate a node's
//! heading from the yaw part of its mount: the nominal mount of the canonical body
//! breaks the tie, and a strap-on error about the vertical shows up as a heading error
//! of the same size.

use core::fmt;

use glam::{DQuat, DVec3};

use crate::frames::earth_to_model_world;
use uip_proto::STANDARD_GRAVITY_MPS2 as G;

const DEG: f64 = core::f64::consts::PI / 180.0;

/// Gyroscope bias and accelerometer offset of one node, sensor frame.
///
/// Subtract them from raw samples before the orientation filter
/// ([`Self::correct_gyr_rad_s`], [`Self::correct_acc_mps2`]). VQF keeps estimating the
/// remaining gyro bias on its own; removing the bulk first keeps that estimate inside
/// its +-2 deg/s clip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuOffsets {
    /// Mean angular rate over the still period (rad/s).
    pub gyr_bias_rad_s: DVec3,
    /// Accelerometer offset (m/s^2): `(|mean acc| - g) * direction of mean acc`.
    ///
    /// One still pose only observes the offset along gravity, so this is the part of a
    /// bias or scale error that shows as a wrong gravity magnitude; a full per-axis
    /// calibration needs several poses and is not attempted.
    pub acc_offset_mps2: DVec3,
}

impl ImuOffsets {
    /// No correction.
    pub const ZERO: Self = Self {
        gyr_bias_rad_s: DVec3::ZERO,
        acc_offset_mps2: DVec3::ZERO,
    };

    /// Raw angular rate minus the bias (rad/s).
    #[must_use]
    pub fn correct_gyr_rad_s(&self, gyr_rad_s: DVec3) -> DVec3 {
        gyr_rad_s - self.gyr_bias_rad_s
    }

    /// Raw specific force minus the offset (m/s^2).
    #[must_use]
    pub fn correct_acc_mps2(&self, acc_mps2: DVec3) -> DVec3 {
        acc_mps2 - self.acc_offset_mps2
    }
}

/// What counts as "still" for [`estimate_imu_offsets`].
///
/// Spreads are RMS distances from the mean vector, `sqrt(mean |x - mean x|^2)`, i.e. the
/// norm over axes, as VQF's rest thresholds are norms of a deviation.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct StillPeriodLimits {
    /// Shortest usable period (s). Default 1.5 s, VQF's `restMinT`.
    pub min_duration_s: f64,
    /// Largest gyroscope spread (rad/s). Default 2 deg/s, VQF's `restThGyr`.
    pub max_gyr_spread_rad_s: f64,
    /// Largest accelerometer spread (m/s^2). Default 0.5 m/s^2, VQF's `restThAcc`.
    pub max_acc_spread_mps2: f64,
    /// Largest mean angular rate accepted as bias (rad/s). Default 10 deg/s: well above
    /// the zero-rate offset of consumer MEMS gyroscopes (a few deg/s), so anything
    /// larger is a steady turn, not bias.
    pub max_gyr_bias_rad_s: f64,
    /// Largest accepted `| |mean acc| - g |` (m/s^2). Default 1.0 m/s^2 (10 % of g):
    /// beyond it the data are in the wrong unit or the sensor is faulty.
    pub max_gravity_error_mps2: f64,
}

impl Default for StillPeriodLimits {
    fn default() -> Self {
        Self {
            min_duration_s: 1.5,
            max_gyr_spread_rad_s: 2.0 * DEG,
            max_acc_spread_mps2: 0.5,
            max_gyr_bias_rad_s: 10.0 * DEG,
            max_gravity_error_mps2: 1.0,
        }
    }
}

/// Why a still period was rejected (checks run in the order listed).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum StillPeriodError {
    /// No samples.
    Empty,
    /// Gyroscope and accelerometer sequences differ in length.
    LengthMismatch {
        /// Gyroscope samples.
        gyr_len: usize,
        /// Accelerometer samples.
        acc_len: usize,
    },
    /// The sample period is not finite and positive.
    InvalidSamplePeriod {
        /// The period given (s).
        sample_period_s: f64,
    },
    /// A sample holds NaN or infinity.
    NonFinite {
        /// Index of the first such sample.
        sample: usize,
        /// `"gyr"` or `"acc"`.
        signal: &'static str,
    },
    /// The period is shorter than [`StillPeriodLimits::min_duration_s`].
    TooShort {
        /// Its duration (s).
        duration_s: f64,
        /// The minimum (s).
        min_duration_s: f64,
    },
    /// The gyroscope varied too much: the node was turning back and forth.
    GyroMoving {
        /// Measured spread (rad/s).
        spread_rad_s: f64,
        /// The limit (rad/s).
        max_rad_s: f64,
    },
    /// The accelerometer varied too much: the node was shaken or moved.
    AccelMoving {
        /// Measured spread (m/s^2).
        spread_mps2: f64,
        /// The limit (m/s^2).
        max_mps2: f64,
    },
    /// A steady angular rate too large to be bias: the node was turning steadily.
    SteadyRotation {
        /// Magnitude of the mean rate (rad/s).
        mean_rate_rad_s: f64,
        /// The limit (rad/s).
        max_rad_s: f64,
    },
    /// The mean specific force is far from g: wrong unit (g instead of m/s^2?), free
    /// fall, or a faulty sensor.
    GravityImplausible {
        /// Magnitude of the mean specific force (m/s^2).
        magnitude_mps2: f64,
        /// The accepted deviation from g (m/s^2).
        max_error_mps2: f64,
    },
}

impl fmt::Display for StillPeriodError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "still period has no samples"),
            Self::LengthMismatch { gyr_len, acc_len } => {
                write!(f, "still period: {gyr_len} gyr samples but {acc_len} acc samples")
            }
            Self::InvalidSamplePeriod { sample_period_s } => {
                write!(f, "sample period must be finite and positive, got {sample_period_s} s")
            }
            Self::NonFinite { sample, signal } => {
                write!(f, "still period: {signal} sample {sample} is not finite")
            }
            Self::TooShort { duration_s, min_duration_s } => write!(
                f,
                "still period lasts {duration_s:.2} s, at least {min_duration_s:.2} s needed"
            ),
            Self::GyroMoving { spread_rad_s, max_rad_s } => {
                let (spread, max) = (DegPerS(*spread_rad_s), DegPerS(*max_rad_s));
                write!(f, "not still: gyro spread {spread} exceeds {max}")
            }
            Self::AccelMoving { spread_mps2, max_mps2 } => write!(
                f,
                "not still: accelerometer spread {spread_mps2:.3} m/s^2 exceeds {max_mps2:.3} m/s^2"
            ),
            Self::SteadyRotation { mean_rate_rad_s, max_rad_s } => {
                let (rate, max) = (DegPerS(*mean_rate_rad_s), DegPerS(*max_rad_s));
                write!(f, "not still: steady rotation of {rate} exceeds the {max} accepted as bias")
            }
            Self::GravityImplausible { magnitude_mps2, max_error_mps2 } => write!(
                f,
                "mean specific force {magnitude_mps2:.3} m/s^2 is more than {max_error_mps2} m/s^2 \
                 from g = {G}; are the data in m/s^2?"
            ),
        }
    }
}

impl std::error::Error for StillPeriodError {}

/// An angular rate held in rad/s, shown in deg/s (the unit people read rates in).
struct DegPerS(f64);

impl fmt::Display for DegPerS {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.2} deg/s", self.0 / DEG)
    }
}

/// Mean vector and RMS distance from it.
fn mean_and_spread(samples: &[DVec3]) -> (DVec3, f64) {
    let n = samples.len() as f64;
    let mean = samples.iter().copied().sum::<DVec3>() / n;
    let spread = (samples
        .iter()
        .map(|s| (*s - mean).length_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    (mean, spread)
}

/// Estimates a node's [`ImuOffsets`] from raw samples of a still period (e.g. the
/// T-pose hold), after checking that the node really was still.
///
/// `gyr_rad_s` and `acc_mps2` are sensor-frame samples taken together, `sample_period_s`
/// apart. The duration is `len * sample_period_s`.
pub fn estimate_imu_offsets(
    gyr_rad_s: &[DVec3],
    acc_mps2: &[DVec3],
    sample_period_s: f64,
    limits: &StillPeriodLimits,
) -> Result<ImuOffsets, StillPeriodError> {
    if gyr_rad_s.is_empty() && acc_mps2.is_empty() {
        return Err(StillPeriodError::Empty);
    }
    if gyr_rad_s.len() != acc_mps2.len() {
        return Err(StillPeriodError::LengthMismatch {
            gyr_len: gyr_rad_s.len(),
            acc_len: acc_mps2.len(),
        });
    }
    if !(sample_period_s.is_finite() && sample_period_s > 0.0) {
        return Err(StillPeriodError::InvalidSamplePeriod { sample_period_s });
    }
    for (sample, (g, a)) in gyr_rad_s.iter().zip(acc_mps2).enumerate() {
        if !g.is_finite() {
            return Err(StillPeriodError::NonFinite {
                sample,
                signal: "gyr",
            });
        }
        if !a.is_finite() {
            return Err(StillPeriodError::NonFinite {
                sample,
                signal: "acc",
            });
        }
    }
    let duration_s = gyr_rad_s.len() as f64 * sample_period_s;
    if duration_s < limits.min_duration_s {
        return Err(StillPeriodError::TooShort {
            duration_s,
            min_duration_s: limits.min_duration_s,
        });
    }
    let (gyr_mean, gyr_spread) = mean_and_spread(gyr_rad_s);
    if gyr_spread > limits.max_gyr_spread_rad_s {
        return Err(StillPeriodError::GyroMoving {
            spread_rad_s: gyr_spread,
            max_rad_s: limits.max_gyr_spread_rad_s,
        });
    }
    let (acc_mean, acc_spread) = mean_and_spread(acc_mps2);
    if acc_spread > limits.max_acc_spread_mps2 {
        return Err(StillPeriodError::AccelMoving {
            spread_mps2: acc_spread,
            max_mps2: limits.max_acc_spread_mps2,
        });
    }
    if gyr_mean.length() > limits.max_gyr_bias_rad_s {
        return Err(StillPeriodError::SteadyRotation {
            mean_rate_rad_s: gyr_mean.length(),
            max_rad_s: limits.max_gyr_bias_rad_s,
        });
    }
    let magnitude = acc_mean.length();
    // A zero mean has no direction to put the offset along, whatever the limit.
    if magnitude == 0.0 || (magnitude - G).abs() > limits.max_gravity_error_mps2 {
        return Err(StillPeriodError::GravityImplausible {
            magnitude_mps2: magnitude,
            max_error_mps2: limits.max_gravity_error_mps2,
        });
    }
    Ok(ImuOffsets {
        gyr_bias_rad_s: gyr_mean,
        acc_offset_mps2: (magnitude - G) * (acc_mean / magnitude),
    })
}

/// Largest angle (deg) between a segment and its T-pose orientation (after the node's
/// own heading is solved) that the T-pose step accepts: strap-on misalignment is well
/// below it, an arm hanging down or raised forward is far above.
pub const MAX_TPOSE_ERROR_DEG: f64 = 35.0;

/// One node's calibration from a T-pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TPoseSolution {
    /// Rotation about earth z that aligns the node's earth frame with the shared one.
    pub earth_heading: DQuat,
    /// The node's mount, sensor to segment.
    pub sensor_to_segment: DQuat,
}

/// The T-pose step for one node: in the T-pose every segment is aligned with the world
/// (SMPL rest). The node's heading is the yaw that best explains its orientation
/// `quat_sensor_to_earth` with the nominal mount of its segment; the exact mount then
/// follows from that heading. Each node gets its own heading, so nodes whose 6D filters
/// started with different yaws still share one world.
///
/// # Errors
/// The angle (deg) between the segment and the T-pose when it exceeds
/// [`MAX_TPOSE_ERROR_DEG`]: the wearer is not in a T-pose (or the node is worn far
/// from its nominal mount).
pub fn solve_tpose(quat_sensor_to_earth: DQuat, nominal_sensor_to_segment: DQuat) -> Result<TPoseSolution, f64> {
    let e2w = earth_to_model_world();
    // Wanted: E2W · H · q · inv(M) = I  =>  H = inv(E2W) · M · inv(q).
    let target = e2w.conjugate() * nominal_sensor_to_segment * quat_sensor_to_earth.conjugate();
    let earth_heading = yaw_about_z(target);
    let implied = e2w * earth_heading * quat_sensor_to_earth * nominal_sensor_to_segment.conjugate();
    let off_by_deg = implied.angle_between(DQuat::IDENTITY).to_degrees();
    if off_by_deg > MAX_TPOSE_ERROR_DEG {
        return Err(off_by_deg);
    }
    let sensor_to_segment = (e2w * earth_heading * quat_sensor_to_earth).normalize();
    Ok(TPoseSolution { earth_heading, sensor_to_segment })
}

/// Rotation about z closest to `q`: its yaw (swing-twist decomposition about z).
#[must_use]
pub fn yaw_about_z(q: DQuat) -> DQuat {
    let twist = DQuat::from_xyzw(0.0, 0.0, q.z, q.w);
    if twist.length_squared() < 1e-12 {
        DQuat::IDENTITY
    } else {
        twist.normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::Normal;

    fn noisy(rng: &mut StdRng, n: usize, mean: DVec3, sigma: f64) -> Vec<DVec3> {
        let normal = Normal::new(0.0, sigma).unwrap();
        (0..n)
            .map(|_| mean + DVec3::new(rng.sample(normal), rng.sample(normal), rng.sample(normal)))
            .collect()
    }

    fn angle(a: DQuat, b: DQuat) -> f64 {
        a.angle_between(b)
    }

    fn random_quat(rng: &mut StdRng) -> DQuat {
        let normal = Normal::new(0.0, 1.0).unwrap();
        DQuat::from_xyzw(
            rng.sample(normal),
            rng.sample(normal),
            rng.sample(normal),
            rng.sample(normal),
        )
        .normalize()
    }

    #[test]
    fn rate_errors_read_in_deg_per_s() {
        let gyro = StillPeriodError::GyroMoving { spread_rad_s: 3.0 * DEG, max_rad_s: 2.0 * DEG };
        assert_eq!(gyro.to_string(), "not still: gyro spread 3.00 deg/s exceeds 2.00 deg/s");
        let steady = StillPeriodError::SteadyRotation { mean_rate_rad_s: 12.5 * DEG, max_rad_s: 10.0 * DEG };
        assert_eq!(
            steady.to_string(),
            "not still: steady rotation of 12.50 deg/s exceeds the 10.00 deg/s accepted as bias"
        );
    }

    #[test]
    fn offsets_from_a_noisy_still_period() {
        let mut rng = StdRng::seed_from_u64(7);
        let n = 300; // 3 s at 100 Hz
        let bias = DVec3::new(1.2, -0.7, 0.4) * DEG;
        // Tilted node whose accelerometer reads 9.91 m/s^2 instead of 9.81.
        let up_in_sensor = DVec3::new(0.3, -0.5, 0.8).normalize();
        let acc_true = up_in_sensor * 9.91;
        let gyr = noisy(&mut rng, n, bias, 0.3 * DEG);
        let acc = noisy(&mut rng, n, acc_true, 0.05);
        let off = estimate_imu_offsets(&gyr, &acc, 0.01, &StillPeriodLimits::default()).unwrap();
        // Noise of the mean: sigma / sqrt(n) per axis.
        assert!((off.gyr_bias_rad_s - bias).length() < 0.1 * DEG);
        assert!(
            (off.acc_offset_mps2 - up_in_sensor * 0.1).length() < 0.02,
            "{off:?}"
        );
        let corrected = off.correct_acc_mps2(acc_true).length();
        assert!((corrected - G).abs() < 0.02, "{corrected}");
        assert!(off.correct_gyr_rad_s(bias).length() < 0.1 * DEG);
    }

    #[test]
    fn moving_periods_are_rejected_with_the_reason() {
        let limits = StillPeriodLimits::default();
        let n = 300;
        let still_acc = vec![DVec3::new(0.0, 0.0, 9.81); n];
        let still_gyr = vec![DVec3::ZERO; n];

        // Arm swinging: +-20 deg/s about x.
        let swing: Vec<DVec3> = (0..n)
            .map(|i| DVec3::new(20.0 * DEG * (i as f64 * 0.05).sin(), 0.0, 0.0))
            .collect();
        assert!(matches!(
            estimate_imu_offsets(&swing, &still_acc, 0.01, &limits),
            Err(StillPeriodError::GyroMoving { .. })
        ));

        // Shaking: +-2 m/s^2 along y.
        let shake: Vec<DVec3> = (0..n)
            .map(|i| DVec3::new(0.0, 2.0 * (i as f64 * 0.3).sin(), 9.81))
            .collect();
        let err = estimate_imu_offsets(&still_gyr, &shake, 0.01, &limits).unwrap_err();
        assert!(matches!(err, StillPeriodError::AccelMoving { .. }));
        assert!(err.to_string().contains("accelerometer spread"), "{err}");

        // Turning steadily at 30 deg/s.
        let turn = vec![DVec3::new(0.0, 0.0, 30.0 * DEG); n];
        assert!(matches!(
            estimate_imu_offsets(&turn, &still_acc, 0.01, &limits),
            Err(StillPeriodError::SteadyRotation { .. })
        ));

        // Too short: 1 s < 1.5 s.
        assert!(matches!(
            estimate_imu_offsets(&still_gyr[..100], &still_acc[..100], 0.01, &limits),
            Err(StillPeriodError::TooShort { .. })
        ));

        // Accelerometer in g, not m/s^2.
        let in_g = vec![DVec3::new(0.0, 0.0, 1.0); n];
        let err = estimate_imu_offsets(&still_gyr, &in_g, 0.01, &limits).unwrap_err();
        assert!(
            matches!(err, StillPeriodError::GravityImplausible { .. }),
            "{err}"
        );
        let zero = vec![DVec3::ZERO; n];
        assert!(matches!(
            estimate_imu_offsets(&still_gyr, &zero, 0.01, &limits),
            Err(StillPeriodError::GravityImplausible { .. })
        ));
    }

    #[test]
    fn malformed_still_input_is_an_error() {
        let limits = StillPeriodLimits::default();
        let g = vec![DVec3::ZERO; 200];
        let a = vec![DVec3::new(0.0, 0.0, 9.81); 200];
        assert_eq!(
            estimate_imu_offsets(&[], &[], 0.01, &limits),
            Err(StillPeriodError::Empty)
        );
        assert_eq!(
            estimate_imu_offsets(&g, &a[..10], 0.01, &limits),
            Err(StillPeriodError::LengthMismatch {
                gyr_len: 200,
                acc_len: 10
            })
        );
        assert!(matches!(
            estimate_imu_offsets(&g, &a, f64::NAN, &limits),
            Err(StillPeriodError::InvalidSamplePeriod { .. })
        ));
        let mut bad = g.clone();
        bad[42].y = f64::INFINITY;
        assert_eq!(
            estimate_imu_offsets(&bad, &a, 0.01, &limits),
            Err(StillPeriodError::NonFinite {
                sample: 42,
                signal: "gyr"
            })
        );
    }

    #[test]
    fn tpose_solution_recovers_heading_and_mount() {
        let mut rng = StdRng::seed_from_u64(7);
        let e2w = earth_to_model_world();
        for _ in 0..50 {
            let heading = DQuat::from_rotation_z(rng.random_range(-3.1..3.1));
            let nominal = random_quat(&mut rng);
            // Strapped on 10 deg off the nominal mount, about a random axis.
            let axis = random_quat(&mut rng) * DVec3::X;
            let mount = nominal * DQuat::from_axis_angle(axis, 10.0 * DEG);
            // In the T-pose the segment is the world: E2W · H · q · inv(M) = I.
            let q = ((e2w * heading).conjugate() * mount).normalize();
            let s = solve_tpose(q, nominal).unwrap();
            let segment = e2w * s.earth_heading * q * s.sensor_to_segment.conjugate();
            assert!(angle(segment, DQuat::IDENTITY) < 1e-6, "the solved mount explains the T-pose");
            assert!(angle(s.earth_heading, heading) < 10.5 * DEG, "heading within the misalignment");
        }
    }

    #[test]
    fn an_arm_hanging_down_is_not_a_tpose() {
        let e2w = earth_to_model_world();
        let nominal = DQuat::IDENTITY;
        let down = DQuat::from_rotation_x(90.0 * DEG);
        let q = (e2w.conjugate() * down).normalize();
        let off = solve_tpose(q, nominal).unwrap_err();
        assert!((off - 90.0).abs() < 1e-6, "{off}");
    }
}
