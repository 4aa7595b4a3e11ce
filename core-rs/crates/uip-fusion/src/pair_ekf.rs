//! Per-pair extended Kalman filter (paper §3.2.4): fuses the UWB range of two nodes
//! with their world-frame accelerations, so the distance stays steady when the body
//! blocks the line of sight.
//!
//! # Model
//! State `[x_ij, v_ij, b_ij]` (9, world frame): position of node j's mount relative to
//! node i's, m; its rate, m/s; and the bias of the relative acceleration input, m/s²
//! (an addition to the paper, see below). The relative orientation `q_ij = q_i⁻¹ q_j`
//! is carried alongside as paper Eq. 2 does; nothing in the model depends on it, so it
//! has no covariance.
//!
//! Predict (Eq. 2) with the gravity-free world accelerations `a_i`, `a_j`, and
//! `a = a_j − a_i − b_ij`: `x += dt·v + dt²/2·a`, `v += dt·a`, `b_ij` a random walk;
//! `Q = W Σu Wᵀ` (Eq. 3) with `W = ∂f/∂u`. Σu holds, per node, a white per-axis
//! acceleration variance and an orientation-error variance; the latter maps to an
//! acceleration error `δθ × f` through the node's specific force `f = a − g` (a tilt
//! of δθ leaks that much gravity into the "gravity-free" acceleration), so this is
//! the orientation column of W that the paper's independence assumption leaves out.
//!
//! Updates, each a scalar EKF step behind a Mahalanobis gate:
//! - range `d = ‖x‖`, `H = [xᵀ/‖x‖, 0, 0]`, variance per pair and link condition
//!   (paper Eq. 11 σ [`LOS_RANGE_STD_M`] / [`NLOS_RANGE_STD_M`], the pipeline's
//!   defaults) or caller-supplied;
//! - optionally the range rate `ḋ = x·v/‖x‖`,
//!   `H = [(v − (x̂·v) x̂)ᵀ/‖x‖, x̂ᵀ, 0]`.
//!
//! # Deviations from the paper
//! **Acceleration bias state.** A tilt error δθ of a node's orientation estimate leaks
//! `g·δθ` of gravity into its "gravity-free" world acceleration: 0.17–0.34 m/s² for the
//! 1–2° a VQF 6D estimate is typically off, far above the accelerometer noise, and it
//! changes only slowly. Double-integrated between ranges this is harmless radially
//! (the ranges correct it) but builds an unobserved tangential velocity that rotates
//! x and, through `v_t²/‖x‖`, corrupts the predicted range. In this crate's acceptance
//! simulation the paper's 6-state filter ended up *worse* than the raw ranges; with
//! `b_ij` estimated (observable through the ranges as the limbs move) it is far better
//! (figures in `ARCHITECTURE.md`). [`PairEkfConfig::acceleration_bias`] set to `None`
//! gives back the paper's model exactly (bias pinned at zero, no covariance).
//!
//! **Range rate, not speed.** Eq. 4 measures `‖v_ij‖`, the relative *speed*, "from raw distance measurements".
//! Successive ranges do not observe the speed: they observe the range rate, its
//! radial part only (a wrist circling the pelvis has a large speed and zero range
//! rate). Feeding a differenced range as `‖v‖` would pull the tangential velocity to
//! zero. This filter uses the range rate with its proper Jacobian instead, and makes it
//! optional ([`PairEkfConfig::range_rate_from_differences`], off by default): a
//! difference of two 25 Hz ranges has σ ≈ √2·0.051/0.04 ≈ 1.8 m/s and its error is
//! correlated with the range update of the same epoch, so it adds little.
//!
//! # Drift
//! Only `‖x‖` is observed; the direction of x follows from the accelerations, and its
//! error random-walks. Three measures keep it usable, each switchable in
//! [`PairEkfConfig`]: the bias state above, a zero-mean prior on the relative velocity
//! applied with every range ([`PairEkfConfig::velocity_prior_std_mps`]), and a cap on
//! the tangential position uncertainty ([`PairEkfConfig::max_tangential_std_ratio`]).
//! A plain velocity decay ([`PairEkfConfig::velocity_damping_time_s`]) is available but
//! off. `ARCHITECTURE.md` ("UWB and pair EKF") gives the reasons and the figures.

pub use crate::matrix::Mat;

use uip_proto::STANDARD_GRAVITY_MPS2;
use glam::{DQuat, DVec3};
use crate::matrix::Vector;

/// Size of the filter state `[x_ij, v_ij, b_ij]`.
pub const STATE_DIM: usize = 9;
/// Covariance of `[x_ij (0..3), v_ij (3..6), b_ij (6..9)]`.
pub type Covariance = Mat<STATE_DIM>;
type StateVec = Vector<STATE_DIM>;

/// Stacks the three 3-vector parts of a state-sized vector.
fn state_vec(x: DVec3, v: DVec3, b: DVec3) -> StateVec {
    [x.x, x.y, x.z, v.x, v.y, v.z, b.x, b.y, b.z]
}

/// Longest prediction step accepted, s. Longer gaps (a stalled link) break the
/// constant-acceleration step; re-initialise the filter instead.
pub const MAX_PREDICT_DT_S: f64 = 0.5;
/// Range noise with line of sight, m (paper Eq. 11, σ0).
pub const LOS_RANGE_STD_M: f64 = 0.051;
/// Range noise when the body occludes ≥ 20 % of the path, m (paper Eq. 11, σ1).
pub const NLOS_RANGE_STD_M: f64 = 0.083;
/// Longest gap between two ranges whose difference still makes a range rate, s.
pub const MAX_RATE_BASELINE_S: f64 = 0.2;

/// Input noise of one node (a block of Σu).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    /// Per-axis standard deviation of the world acceleration error, per IMU sample,
    /// m/s², modelled as white.
    pub acc_std_mps2: f64,
    /// Per-axis standard deviation of the orientation error, rad; leaks the specific
    /// force into the acceleration error.
    pub orientation_std_rad: f64,
}

impl Default for SensorNoise {
    /// Defaults for an LSM6DS-class IMU behind VQF, per 100 Hz sample:
    /// - acceleration 0.6 m/s²: the white noise itself is tiny (90 µg/√Hz over 100 Hz
    ///   ≈ 0.009 m/s²); what dominates is residual bias and the slowly varying
    ///   orientation error, which a white model can only cover by inflating it. Over
    ///   one 40 ms range interval (4 samples) a bias b moves v by 0.04·b, a white
    ///   σ by 0.02·σ, so σ ≈ 2b covers b ≈ 0.3 m/s² of what the bias state has not
    ///   (yet) learnt: the gravity leak of a 1.7° tilt. Tuned within 0.3–1.0 on the
    ///   acceptance simulation (`tests/pair_ekf.rs`); 0.6 was the most robust.
    /// - orientation 1.5° (0.026 rad): VQF 6D tilt error on body-worn nodes is 1–2°
    ///   (paper §5.1 drift figures, reference VQF evaluation); 1.5° leaks 0.26 m/s².
    fn default() -> Self {
        SensorNoise { acc_std_mps2: 0.6, orientation_std_rad: 1.5_f64.to_radians() }
    }
}

impl SensorNoise {
    /// Per-axis acceleration error covariance (3×3 rows) of a node whose specific
    /// force is `f`: `σa² I + σθ² (‖f‖² I − f fᵀ)` (the covariance of `δθ × f`).
    fn acc_covariance(&self, specific_force: DVec3) -> [DVec3; 3] {
        let sa2 = self.acc_std_mps2 * self.acc_std_mps2;
        let st2 = self.orientation_std_rad * self.orientation_std_rad;
        let f = specific_force;
        let ff = f.length_squared();
        [
            DVec3::new(sa2 + st2 * (ff - f.x * f.x), -st2 * f.x * f.y, -st2 * f.x * f.z),
            DVec3::new(-st2 * f.y * f.x, sa2 + st2 * (ff - f.y * f.y), -st2 * f.y * f.z),
            DVec3::new(-st2 * f.z * f.x, -st2 * f.z * f.y, sa2 + st2 * (ff - f.z * f.z)),
        ]
    }
}

/// How the relative acceleration bias `b_ij` is modelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasModel {
    /// Initial per-axis uncertainty, m/s². Default 0.35: each node's 1–2° tilt error
    /// leaks up to ≈0.26 m/s² (1.5°), and the pair's bias is the difference of two.
    pub initial_std_mps2: f64,
    /// Random-walk density, m/s² per √s. Default 0.05: tilt errors drift by degrees per
    /// minute (paper §5.1: 3.21°/min roll), i.e. ≈0.01 m/s² of leak per second, and
    /// VQF's tilt wanders by a fraction of a degree over tens of seconds during motion;
    /// 0.05 lets the estimate follow that (0.02 and 0.05 did equally well in the
    /// acceptance simulation).
    pub random_walk_mps2_per_sqrt_s: f64,
}

impl Default for BiasModel {
    fn default() -> Self {
        BiasModel { initial_std_mps2: 0.35, random_walk_mps2_per_sqrt_s: 0.05 }
    }
}

/// Two-sided CUSUM test on the normalised range innovations (see
/// [`PairEkfConfig::disagreement`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisagreementTest {
    /// Allowance per range, in standard deviations of the innovation: innovations below
    /// it never accumulate.
    pub drift: f64,
    /// Alarm level of the cumulative sum, in standard deviations.
    pub threshold: f64,
    /// Innovations are clipped to ± this many standard deviations first, so that one
    /// gross outlier (which the gate refuses) cannot raise the alarm alone.
    pub clip: f64,
}

impl Default for DisagreementTest {
    /// Drift 0.5σ, alarm at 6σ, clip at 3σ: a filter off by 2σ on every range alarms
    /// at the fourth range (0.16 s at 25 Hz), off by 3σ or more at the third; zero-mean
    /// Gaussian noise only after thousands of ranges. In the realistic simulation,
    /// clipping at 3σ, 4σ or not at all did equally well.
    fn default() -> Self {
        DisagreementTest { drift: 0.5, threshold: 6.0, clip: 3.0 }
    }
}

/// Settings of one pair filter.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairEkfConfig {
    /// Input noise of node i (the pair's lower id).
    pub noise_i: SensorNoise,
    /// Input noise of node j.
    pub noise_j: SensorNoise,
    /// Gravity in the world frame of the accelerations given to the filter, m/s²;
    /// default `(0, 0, −g)`, VQF's z-up earth frame. Only used to recover the specific
    /// force for the orientation term. The pipeline feeds model-world (y-up)
    /// accelerations and sets `(0, −g, 0)`.
    pub gravity_world_mps2: DVec3,
    /// Initial per-axis position uncertainty, m: how far the wearer's actual T-pose
    /// may be from the body model's.
    pub initial_position_std_m: f64,
    /// Initial per-axis velocity uncertainty, m/s (standing still in T-pose).
    pub initial_velocity_std_mps: f64,
    /// Relative acceleration bias model; `None` pins the bias at zero (the paper's
    /// 6-state model).
    pub acceleration_bias: Option<BiasModel>,
    /// Mahalanobis gate on the normalised innovation squared (1 dof). Default 50 (7σ):
    /// it only has to catch gross outliers (multipath, corrupted exchanges; the
    /// plausibility gate before it takes the wildest). A run of moderate disagreement
    /// is [`PairEkfConfig::disagreement`]'s business. In the realistic simulation
    /// (`tests/realistic.rs`) the earlier 12 (3.5σ) refused good ranges in fast
    /// swings (RMSE 0.799 of raw's vs 0.783 at 50; 25: 0.812); 100 and no gate did as
    /// well as 50.
    pub gate_nis: f64,
    /// After this many ranges rejected in a row the filter assumes it lost track: it
    /// widens its radial uncertainty and takes the next range past the gate (0.2 s at
    /// 25 Hz).
    pub max_consecutive_rejections: u32,
    /// Time constant of a decay of the relative velocity towards zero, s, or `None` for
    /// the paper's undamped model. Body parts cannot drift apart, so over seconds the
    /// relative velocity is zero-mean; a decay bounds the velocity error that
    /// acceleration bias builds up, at the cost of lagging sustained relative motion.
    pub velocity_damping_time_s: Option<f64>,
    /// Standard deviation of a zero-mean prior on each axis of the relative velocity,
    /// m/s, applied as a pseudo-measurement with every fused range; `None` for none.
    /// Body parts move back and forth around each other, so over seconds their
    /// relative velocity averages to zero; this prior stops the unobserved
    /// (tangential) velocity from drifting and, through the model, lets the ranges
    /// inform every axis of the acceleration bias. Default 1.0 m/s at 25 Hz: applied
    /// that often it acts like a velocity decay of a few seconds that also teaches the
    /// bias. 0.5 m/s (the earlier default) holds real limb speeds back: in the
    /// realistic simulation of walks and martial arts, 0.7 and 1.5 m/s did slightly
    /// worse than 1.0, none at all far worse. See `ARCHITECTURE.md`.
    pub velocity_prior_std_mps: Option<f64>,
    /// Cap on the tangential position uncertainty, as a fraction of ‖x‖, or `None`.
    /// Ranges only observe ‖x‖; past a direction uncertainty of ~30° the EKF's
    /// Gaussian no longer describes the spherical shell the state lies on, and a range
    /// innovation gets turned into a large tangential jump. The cap shrinks the
    /// tangential part of the position covariance (and its cross terms, keeping P a
    /// covariance) after each prediction. Default 0.2 (≈11° of direction): 0.3 and 0.5
    /// let occasional large tangential jumps through in the acceptance simulation.
    /// It makes the filter overconfident about the direction when the direction really
    /// is lost; the range gate and reacquisition bound the damage.
    pub max_tangential_std_ratio: Option<f64>,
    /// Derive a range-rate measurement from successive accepted ranges (see the module
    /// docs: off by default).
    pub range_rate_from_differences: bool,
    /// Below this ‖x‖, m, the direction of x is numerically unreliable: the range
    /// update keeps the last good direction and the range-rate update is skipped.
    /// Two mounts cannot be closer than the nodes' thickness anyway.
    pub min_distance_m: f64,
    /// Reacquire when the ranges disagree with the filter persistently on one side,
    /// or `None`. The gate catches single wild ranges; a filter whose direction has
    /// drifted instead sees a run of moderate innovations of one sign that the gate
    /// lets through one by one while the error stays (in the realistic simulation,
    /// 20–45 cm for half a second on a wrist–knee pair). A CUSUM test spots the run:
    /// the filter then widens its position and velocity uncertainty and takes the
    /// range, as after [`PairEkfConfig::max_consecutive_rejections`].
    pub disagreement: Option<DisagreementTest>,
}

impl Default for PairEkfConfig {
    fn default() -> Self {
        PairEkfConfig {
            noise_i: SensorNoise::default(),
            noise_j: SensorNoise::default(),
            gravity_world_mps2: DVec3::new(0.0, 0.0, -STANDARD_GRAVITY_MPS2),
            initial_position_std_m: 0.1,
            initial_velocity_std_mps: 0.1,
            acceleration_bias: Some(BiasModel::default()),
            gate_nis: 50.0,
            max_consecutive_rejections: 5,
            velocity_damping_time_s: None,
            velocity_prior_std_mps: Some(1.0),
            max_tangential_std_ratio: Some(0.2),
            range_rate_from_differences: false,
            min_distance_m: 0.02,
            disagreement: Some(DisagreementTest::default()),
        }
    }
}

/// Why an input was refused. The filter state is unchanged after any error.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EkfError {
    /// An input (acceleration, range, orientation) is NaN or infinite: a sensor or
    /// upstream filter failed.
    NonFiniteInput,
    /// Time step not in `(0, MAX_PREDICT_DT_S]`: out-of-order or stalled samples.
    BadTimeStep {
        /// Step given, s.
        dt_s: f64,
    },
    /// Measurement variance not finite and positive.
    BadVariance,
    /// An orientation quaternion of (near) zero length.
    BadOrientation,
    /// A configuration value is out of its domain (negative noise, gate ≤ 0, …).
    BadConfig,
    /// The update would have produced a non-finite or non-covariance state; it was
    /// discarded. Indicates wildly inconsistent inputs.
    Diverged,
}

impl core::fmt::Display for EkfError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NonFiniteInput => write!(f, "pair EKF input is not finite"),
            Self::BadTimeStep { dt_s } => write!(f, "pair EKF time step {dt_s} s out of range"),
            Self::BadVariance => write!(f, "measurement variance must be finite and positive"),
            Self::BadOrientation => write!(f, "orientation quaternion has zero length"),
            Self::BadConfig => write!(f, "invalid pair EKF configuration"),
            Self::Diverged => write!(f, "pair EKF update diverged and was discarded"),
        }
    }
}

impl std::error::Error for EkfError {}

/// What a measurement update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// Fused.
    Accepted {
        /// Measurement minus prediction.
        innovation: f64,
        /// Normalised innovation squared.
        nis: f64,
    },
    /// Outside the gate; the state is unchanged.
    Rejected {
        /// Measurement minus prediction.
        innovation: f64,
        /// Normalised innovation squared.
        nis: f64,
    },
    /// Fused past the gate after too many rejections in a row, with the radial
    /// uncertainty widened first: the filter had lost track.
    Reacquired {
        /// Measurement minus prediction.
        innovation: f64,
    },
    /// Not applied: the geometry was degenerate (‖x‖ below the minimum for a range-rate
    /// update).
    Skipped,
}

impl UpdateOutcome {
    /// True when the measurement changed the state.
    #[must_use]
    pub fn is_fused(&self) -> bool {
        matches!(self, UpdateOutcome::Accepted { .. } | UpdateOutcome::Reacquired { .. })
    }
}

/// The EKF of one node pair (i, j).
#[derive(Debug, Clone, PartialEq)]
pub struct PairEkf {
    config: PairEkfConfig,
    /// Relative position of j's mount with respect to i's, world frame, m.
    x: DVec3,
    /// Its rate, m/s.
    v: DVec3,
    /// Bias of the relative acceleration input `a_j − a_i`, m/s².
    b: DVec3,
    /// Covariance of `[x, v, b]`.
    p: Covariance,
    /// `q_i⁻¹ q_j` (paper Eq. 2).
    q_ij: DQuat,
    /// Unit direction of x when ‖x‖ was last above the minimum.
    last_direction: DVec3,
    /// Time since the last fused range (or since initialisation), s.
    since_range_s: f64,
    /// Last fused range, m, and its variance, m², for the range-rate difference.
    last_range: Option<(f64, f64)>,
    rejections: u32,
    /// CUSUM of normalised range innovations above / below zero.
    cusum: (f64, f64),
}

impl PairEkf {
    /// A filter at the T-pose relative position `initial_rel_pos_m` (world frame, j's
    /// mount minus i's), at rest, with the configured initial uncertainty.
    pub fn new(initial_rel_pos_m: DVec3, config: PairEkfConfig) -> Result<Self, EkfError> {
        validate(&config)?;
        if !initial_rel_pos_m.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        let sp = config.initial_position_std_m.powi(2);
        let sv = config.initial_velocity_std_mps.powi(2);
        let sb = config.acceleration_bias.map_or(0.0, |m| m.initial_std_mps2.powi(2));
        Ok(PairEkf {
            config,
            x: initial_rel_pos_m,
            v: DVec3::ZERO,
            b: DVec3::ZERO,
            p: Covariance::from_diagonal([sp, sp, sp, sv, sv, sv, sb, sb, sb]),
            q_ij: DQuat::IDENTITY,
            last_direction: initial_rel_pos_m.try_normalize().unwrap_or(DVec3::X),
            since_range_s: 0.0,
            last_range: None,
            rejections: 0,
            cusum: (0.0, 0.0),
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PairEkfConfig {
        &self.config
    }

    /// Dead-reckons `dt_s` ahead with the nodes' gravity-free world accelerations, m/s²
    /// (paper Eq. 2–3).
    pub fn predict(&mut self, dt_s: f64, acc_i_world_mps2: DVec3, acc_j_world_mps2: DVec3) -> Result<(), EkfError> {
        let (noise_i, noise_j) = (self.config.noise_i, self.config.noise_j);
        self.predict_with_noise(dt_s, acc_i_world_mps2, acc_j_world_mps2, &noise_i, &noise_j)
    }

    /// [`PairEkf::predict`] with the input noise given per call (a node whose IMU
    /// sample is missing is predicted at zero acceleration with a large noise).
    pub(crate) fn predict_with_noise(
        &mut self,
        dt_s: f64,
        acc_i_world_mps2: DVec3,
        acc_j_world_mps2: DVec3,
        noise_i: &SensorNoise,
        noise_j: &SensorNoise,
    ) -> Result<(), EkfError> {
        if !dt_s.is_finite() || dt_s <= 0.0 || dt_s > MAX_PREDICT_DT_S {
            return Err(EkfError::BadTimeStep { dt_s });
        }
        if !acc_i_world_mps2.is_finite() || !acc_j_world_mps2.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        let a = acc_j_world_mps2 - acc_i_world_mps2 - self.b;
        let decay = self.config.velocity_damping_time_s.map_or(1.0, |tau| (-dt_s / tau).exp());
        let x = self.x + dt_s * self.v + 0.5 * dt_s * dt_s * a;
        let v = decay * self.v + dt_s * a;

        // F = [[I, dt I, −dt²/2 I], [0, decay I, −dt I], [0, 0, I]], applied by its
        // block structure (see `propagate`).
        // Q = W Σu Wᵀ: both nodes' acceleration errors enter through
        // W_a = [±dt²/2 I; ±dt I], the sign squares away.
        let g = self.config.gravity_world_mps2;
        let si = noise_i.acc_covariance(acc_i_world_mps2 - g);
        let sj = noise_j.acc_covariance(acc_j_world_mps2 - g);
        let sigma = [si[0] + sj[0], si[1] + sj[1], si[2] + sj[2]];
        let (w_x, w_v) = (0.5 * dt_s * dt_s, dt_s);
        let mut q = Covariance::ZERO;
        q.set_block(0, 0, sigma.map(|r| w_x * w_x * r));
        q.set_block(0, 3, sigma.map(|r| w_x * w_v * r));
        q.set_block(3, 0, sigma.map(|r| w_v * w_x * r));
        q.set_block(3, 3, sigma.map(|r| w_v * w_v * r));
        if let Some(model) = self.config.acceleration_bias {
            let rw = model.random_walk_mps2_per_sqrt_s.powi(2) * dt_s;
            for k in 6..9 {
                q.0[k][k] = rw;
            }
        }
        let mut p = propagate(&self.p, dt_s, decay).add(&q);
        if !p.symmetrize_covariance() {
            return Err(EkfError::Diverged);
        }
        if !x.is_finite() || !v.is_finite() {
            return Err(EkfError::Diverged);
        }
        self.x = x;
        self.v = v;
        self.p = p;
        self.since_range_s += dt_s;
        self.remember_direction();
        if let Some(ratio) = self.config.max_tangential_std_ratio {
            self.cap_tangential_uncertainty(ratio);
        }
        Ok(())
    }

    /// Applies [`PairEkfConfig::max_tangential_std_ratio`]: `P ← S P Sᵀ` with
    /// `S = I − (1 − s)·T` on the position block, `T = I − x̂x̂ᵀ`, `s ≤ 1` chosen so the
    /// mean tangential variance is at most `(ratio·‖x‖)²`. A congruence, so P stays a
    /// covariance; radial, velocity and bias parts are untouched.
    fn cap_tangential_uncertainty(&mut self, ratio: f64) {
        let length = self.x.length();
        if length < self.config.min_distance_m {
            return;
        }
        let u = self.x / length;
        let (t1, t2) = u.any_orthonormal_pair();
        let var = |w: DVec3| self.p.quadratic_form(&state_vec(w, DVec3::ZERO, DVec3::ZERO));
        let tangential = 0.5 * (var(t1) + var(t2));
        let limit = (ratio * length).powi(2);
        // NaN (a broken P) is left alone as well: the next finite check reports it.
        if tangential.is_nan() || tangential <= limit {
            return;
        }
        let shrink = (limit / tangential).sqrt();
        // S = blockdiag(A, I) with A = I − (1 − shrink)(I − u uᵀ): S P Sᵀ only changes
        // the rows and columns of the position block, so apply A there alone.
        let mut a = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let t_ij = f64::from(u8::from(i == j)) - u[i] * u[j];
                a[i][j] = f64::from(u8::from(i == j)) - (1.0 - shrink) * t_ij;
            }
        }
        let mut m = self.p.0;
        for c in 0..STATE_DIM {
            let col = [m[0][c], m[1][c], m[2][c]];
            for i in 0..3 {
                m[i][c] = a[i][0] * col[0] + a[i][1] * col[1] + a[i][2] * col[2];
            }
        }
        for row in m.iter_mut() {
            let r = [row[0], row[1], row[2]];
            for j in 0..3 {
                row[j] = a[j][0] * r[0] + a[j][1] * r[1] + a[j][2] * r[2];
            }
        }
        let mut p = Covariance::from_rows(m);
        if p.symmetrize_covariance() {
            self.p = p;
        }
    }

    /// Carries the relative orientation `q_ij = q_i⁻¹ q_j` (paper Eq. 2) from the nodes'
    /// world-from-sensor orientations.
    pub fn set_orientations(&mut self, q_i: DQuat, q_j: DQuat) -> Result<(), EkfError> {
        if !q_i.is_finite() || !q_j.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        if q_i.length_squared() < 1e-12 || q_j.length_squared() < 1e-12 {
            return Err(EkfError::BadOrientation);
        }
        self.q_ij = (q_i.normalize().inverse() * q_j.normalize()).normalize();
        Ok(())
    }

    /// Puts back a relative orientation (after a replay rebuilt the state).
    pub(crate) fn restore_relative_orientation(&mut self, q_ij: DQuat) {
        self.q_ij = q_ij;
    }

    /// Fuses a range of the pair, m, with its variance, m² (calibrated and gated
    /// before; see [`LOS_RANGE_STD_M`]). With
    /// [`PairEkfConfig::range_rate_from_differences`] a fused range is followed by a
    /// range-rate update from the previous fused range; its outcome is not reported.
    pub fn update_range(&mut self, distance_m: f64, variance_m2: f64) -> Result<UpdateOutcome, EkfError> {
        if !distance_m.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        check_variance(variance_m2)?;
        let length = self.x.length();
        let u = self.direction();
        let h = state_vec(u, DVec3::ZERO, DVec3::ZERO);
        let innovation = distance_m - length;
        let previous = self.last_range.map(|r| (r, self.since_range_s));
        let z = innovation / (self.p.quadratic_form(&h) + variance_m2).sqrt();
        let disagrees = self.disagreement_alarm(z);
        let mut outcome = if disagrees {
            UpdateOutcome::Rejected { innovation, nis: f64::INFINITY }
        } else {
            self.scalar_update(&h, innovation, variance_m2)?
        };
        if let UpdateOutcome::Rejected { nis, .. } = outcome {
            self.rejections += 1;
            if !disagrees && self.rejections <= self.config.max_consecutive_rejections {
                return Ok(UpdateOutcome::Rejected { innovation, nis });
            }
            // Lost track: make the radial uncertainty cover the innovation, then fuse.
            let backup = self.clone();
            let sv = self.config.initial_velocity_std_mps.powi(2);
            self.p = self.p.add(&Covariance::outer(&h, &h, innovation * innovation));
            for k in 3..6 {
                self.p.0[k][k] += sv;
            }
            self.cusum = (0.0, 0.0);
            match self.apply(&h, innovation, variance_m2) {
                Ok(()) => outcome = UpdateOutcome::Reacquired { innovation },
                Err(e) => {
                    *self = backup;
                    return Err(e);
                }
            }
        }
        self.rejections = 0;
        if let Some(std) = self.config.velocity_prior_std_mps {
            // Best effort: a failure here leaves the fused range in place.
            let _ = self.update_velocity_prior(std);
        }
        if self.config.range_rate_from_differences {
            if let Some(((d0, var0), dt)) = previous {
                if dt > 0.0 && dt <= MAX_RATE_BASELINE_S {
                    let rate = (distance_m - d0) / dt;
                    let rate_var = (variance_m2 + var0) / (dt * dt);
                    // A rejected or skipped rate is no reason to fail the range.
                    let _ = self.update_range_rate(rate, rate_var);
                }
            }
        }
        self.last_range = Some((distance_m, variance_m2));
        self.since_range_s = 0.0;
        Ok(outcome)
    }

    /// Applies the zero-mean velocity prior (one ungated scalar pseudo-measurement per
    /// axis, value 0, standard deviation `std_mps`); also usable at standstill with a
    /// small `std_mps` as a zero-velocity update.
    pub fn update_velocity_prior(&mut self, std_mps: f64) -> Result<(), EkfError> {
        let variance = std_mps * std_mps;
        check_variance(variance)?;
        let backup = self.clone();
        for axis in DVec3::AXES {
            let h = state_vec(DVec3::ZERO, axis, DVec3::ZERO);
            if let Err(e) = self.apply(&h, -axis.dot(self.v), variance) {
                *self = backup;
                return Err(e);
            }
        }
        Ok(())
    }

    /// Fuses a range-rate measurement, m/s, with its variance, (m/s)².
    pub fn update_range_rate(&mut self, rate_mps: f64, variance: f64) -> Result<UpdateOutcome, EkfError> {
        if !rate_mps.is_finite() {
            return Err(EkfError::NonFiniteInput);
        }
        check_variance(variance)?;
        let length = self.x.length();
        if length < self.config.min_distance_m {
            return Ok(UpdateOutcome::Skipped);
        }
        let predicted = self.x.dot(self.v) / length;
        let h = range_rate_jacobian(self.x, self.v);
        self.scalar_update(&h, rate_mps - predicted, variance)
    }

    /// Filtered distance ‖x_ij‖, m.
    #[must_use]
    pub fn distance_m(&self) -> f64 {
        self.x.length()
    }

    /// Variance of the filtered distance, `H P Hᵀ` with the range Jacobian, m².
    #[must_use]
    pub fn distance_variance_m2(&self) -> f64 {
        let h = state_vec(self.direction(), DVec3::ZERO, DVec3::ZERO);
        self.p.quadratic_form(&h)
    }

    /// Filtered range rate `x·v/‖x‖`, m/s (tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn range_rate_mps(&self) -> f64 {
        self.direction().dot(self.v)
    }

    /// Time since the last fused range (or since initialisation, which counts as a fix
    /// from the T-pose), s (tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn time_since_range_s(&self) -> f64 {
        self.since_range_s
    }

    /// Relative position estimate x_ij, world frame, m (for tests: the pipeline reads
    /// only the distance).
    #[cfg(any(test, feature = "test-support"))]
    #[must_use]
    pub fn relative_position_m(&self) -> DVec3 {
        self.x
    }

    /// Relative velocity estimate v_ij, world frame, m/s (tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn relative_velocity_mps(&self) -> DVec3 {
        self.v
    }

    /// Estimated bias of the relative acceleration input `a_j − a_i`, world frame, m/s²
    /// (zero when [`PairEkfConfig::acceleration_bias`] is `None`; tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn acceleration_bias_mps2(&self) -> DVec3 {
        self.b
    }

    /// Relative orientation `q_i⁻¹ q_j` last set.
    #[must_use]
    pub fn relative_orientation(&self) -> DQuat {
        self.q_ij
    }

    /// Covariance of `[x_ij, v_ij, b_ij]` (see [`Covariance`]; tests only).
    #[cfg(test)]
    #[must_use]
    pub(crate) fn covariance(&self) -> &Covariance {
        &self.p
    }

    /// Unit direction of x, or the last reliable one when ‖x‖ is below the minimum.
    fn direction(&self) -> DVec3 {
        let length = self.x.length();
        if length >= self.config.min_distance_m {
            self.x / length
        } else {
            self.last_direction
        }
    }

    fn remember_direction(&mut self) {
        if self.x.length() >= self.config.min_distance_m {
            self.last_direction = self.x.normalize();
        }
    }

    /// Gated scalar update; `Rejected` leaves the state untouched.
    fn scalar_update(&mut self, h: &StateVec, innovation: f64, variance: f64) -> Result<UpdateOutcome, EkfError> {
        let s = self.p.quadratic_form(h) + variance;
        let nis = innovation * innovation / s;
        if !nis.is_finite() {
            return Err(EkfError::Diverged);
        }
        if nis > self.config.gate_nis {
            return Ok(UpdateOutcome::Rejected { innovation, nis });
        }
        self.apply(h, innovation, variance)?;
        Ok(UpdateOutcome::Accepted { innovation, nis })
    }

    /// Feeds one normalised range innovation to the CUSUM test; true when it alarms.
    fn disagreement_alarm(&mut self, z: f64) -> bool {
        let Some(test) = self.config.disagreement else { return false };
        if !z.is_finite() {
            return false;
        }
        let z = z.clamp(-test.clip, test.clip);
        let (up, down) = self.cusum;
        self.cusum = ((up + z - test.drift).max(0.0), (down - z - test.drift).max(0.0));
        self.cusum.0 > test.threshold || self.cusum.1 > test.threshold
    }

    /// Kalman step with the Joseph form `P = (I − K h) P (I − K h)ᵀ + r K Kᵀ`, which
    /// stays a covariance under rounding; commits only a finite result.
    fn apply(&mut self, h: &StateVec, innovation: f64, variance: f64) -> Result<(), EkfError> {
        let ph = self.p.mul_vec(h);
        let s: f64 = (0..STATE_DIM).map(|k| h[k] * ph[k]).sum::<f64>() + variance;
        if s.is_nan() || s <= 0.0 {
            return Err(EkfError::Diverged);
        }
        let k = ph.map(|v| v / s);
        let mut p = self.p;
        p.joseph_update(&k, &core::array::from_fn::<_, STATE_DIM, _>(|i| (i, h[i])), variance);
        if !p.symmetrize_covariance() {
            return Err(EkfError::Diverged);
        }
        let x = self.x + innovation * DVec3::new(k[0], k[1], k[2]);
        let v = self.v + innovation * DVec3::new(k[3], k[4], k[5]);
        let b = self.b + innovation * DVec3::new(k[6], k[7], k[8]);
        if !x.is_finite() || !v.is_finite() || !b.is_finite() {
            return Err(EkfError::Diverged);
        }
        self.x = x;
        self.v = v;
        self.b = b;
        self.p = p;
        self.remember_direction();
        Ok(())
    }
}

/// Jacobian of `ḋ = x·v/‖x‖` with respect to `[x, v, b]`:
/// `[(v − (x̂·v) x̂)/‖x‖, x̂, 0]`. The caller guarantees ‖x‖ > 0.
fn range_rate_jacobian(x: DVec3, v: DVec3) -> StateVec {
    let length = x.length();
    let u = x / length;
    state_vec((v - u.dot(v) * u) / length, u, DVec3::ZERO)
}

fn check_variance(variance: f64) -> Result<(), EkfError> {
    if variance.is_finite() && variance > 0.0 {
        Ok(())
    } else {
        Err(EkfError::BadVariance)
    }
}

fn validate(c: &PairEkfConfig) -> Result<(), EkfError> {
    let non_negative = |v: f64| v.is_finite() && v >= 0.0;
    let noise_ok = |n: &SensorNoise| non_negative(n.acc_std_mps2) && non_negative(n.orientation_std_rad);
    let ok = noise_ok(&c.noise_i)
        && noise_ok(&c.noise_j)
        && c.gravity_world_mps2.is_finite()
        && c.initial_position_std_m.is_finite()
        && c.initial_position_std_m > 0.0
        && c.initial_velocity_std_mps.is_finite()
        && c.initial_velocity_std_mps > 0.0
        && c.gate_nis.is_finite()
        && c.gate_nis > 0.0
        && c.velocity_damping_time_s.is_none_or(|t| t.is_finite() && t > 0.0)
        && c.velocity_prior_std_mps.is_none_or(|s| s.is_finite() && s > 0.0)
        && c.max_tangential_std_ratio.is_none_or(|r| r.is_finite() && r > 0.0)
        && c.acceleration_bias.is_none_or(|m| non_negative(m.initial_std_mps2) && non_negative(m.random_walk_mps2_per_sqrt_s))
        && non_negative(c.min_distance_m)
        && c.disagreement.is_none_or(|d| d.drift.is_finite() && d.drift >= 0.0 && d.threshold.is_finite() && d.threshold > 0.0 && d.clip > 0.0);
    if ok {
        Ok(())
    } else {
        Err(EkfError::BadConfig)
    }
}

#[cfg(test)]
mod tests;

/// `F P Fᵀ` for the prediction's `F = [[I, dt I, −dt²/2 I], [0, decay I, −dt I], [0, 0,
/// I]]`, using its block structure: each row (then column) of the result is a
/// combination of at most three rows (columns) of `P`. A third of the work of two dense
/// 9×9 products, on the hot path of 15 filters per frame.
fn propagate(p: &Covariance, dt_s: f64, decay: f64) -> Covariance {
    let h = 0.5 * dt_s * dt_s;
    // Row operation of F on any 9-column matrix, in place: rows 0..3 use 3..9, rows
    // 3..6 use 6..9, so update in increasing row order.
    let rows = |m: &mut [[f64; 9]; 9]| {
        for k in 0..3 {
            for c in 0..9 {
                m[k][c] += dt_s * m[k + 3][c] - h * m[k + 6][c];
                m[k + 3][c] = decay * m[k + 3][c] - dt_s * m[k + 6][c];
            }
        }
    };
    let mut m = p.0;
    rows(&mut m); // F P
    // (F P) Fᵀ = (F (F P)ᵀ)ᵀ.
    let mut t = [[0.0; 9]; 9];
    for i in 0..9 {
        for j in 0..9 {
            t[i][j] = m[j][i];
        }
    }
    rows(&mut t);
    let mut out = Covariance::ZERO;
    for i in 0..9 {
        for j in 0..9 {
            out.0[i][j] = t[j][i];
        }
    }
    out
}

#[cfg(test)]
mod propagate_tests {
    use super::*;

    #[test]
    fn structured_propagation_equals_dense() {
        let (dt, decay) = (1.0 / 60.0, 0.97);
        let mut f = Covariance::identity();
        for k in 0..3 {
            f.0[k][k + 3] = dt;
            f.0[k][k + 6] = -0.5 * dt * dt;
            f.0[k + 3][k + 3] = decay;
            f.0[k + 3][k + 6] = -dt;
        }
        let mut p = Covariance::ZERO;
        for i in 0..9 {
            for j in 0..9 {
                p.0[i][j] = ((i * 7 + j * 3) % 11) as f64 * 0.01 + if i == j { 1.0 } else { 0.0 };
            }
        }
        let p = p.symmetrized();
        let dense = f.mul(&p).mul(&f.transpose());
        let fast = propagate(&p, dt, decay);
        for i in 0..9 {
            for j in 0..9 {
                assert!((dense.0[i][j] - fast.0[i][j]).abs() < 1e-12, "({i},{j})");
            }
        }
    }
}

