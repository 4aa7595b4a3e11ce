//! Acceptance test of the pair EKF (paper §3.2.4) on a simulated left wrist relative to
//! the pelvis node: 60 s of a walking, reaching and waving wearer.
//!
//! Truth: analytic, C²-smooth body motion (walking on a circle, arm swing and tasks
//! blended with quintic steps); accelerations by central differences of positions.
//! IMU (100 Hz), modelled as the real pipeline sees it: specific force in the sensor
//! frame + LSM6DS white noise (90 µg/√Hz over 100 Hz) + a constant residual bias,
//! rotated to the world by an orientation estimate that is off by a slowly varying
//! 1–2° (tilt and heading), gravity then removed — so a tilt error leaks ≈0.2–0.3 m/s²
//! of gravity into the "free" acceleration.
//! UWB (25 Hz): true mount distance + Gaussian noise, σ 0.051 m with line of sight and
//! 0.083 m when the torso occludes ≥ 20 % of the path (paper Eq. 11; occlusion from an
//! elliptic-cylinder torso), plus a positive NLOS bias of 2–6 cm drawn per occluded
//! segment. The filter is told LOS/NLOS from a classifier that is wrong 10 % of the
//! time (as a link-quality threshold would be).

use glam::{DQuat, DVec3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use uip_fusion::pair_ekf::{PairEkf, PairEkfConfig, UpdateOutcome, LOS_RANGE_STD_M, NLOS_RANGE_STD_M};
use uip_proto::STANDARD_GRAVITY_MPS2;
use uip_fusion::uwb::PlausibleRanges;
use uip_proto::{Pair, SensorId};

const IMU_DT_S: f64 = 0.01;
const UWB_EVERY: usize = 4; // 25 Hz
const DURATION_S: f64 = 60.0;
const G_UP: DVec3 = DVec3::new(0.0, 0.0, STANDARD_GRAVITY_MPS2);
/// LSM6DS accelerometer noise density 90 µg/√Hz over a 100 Hz bandwidth, m/s².
const ACC_WHITE_STD_MPS2: f64 = 90e-6 * STANDARD_GRAVITY_MPS2 * 10.0;
/// Residual accelerometer bias after the T-pose calibration, per axis, m/s² (≈2 mg).
const ACC_BIAS_STD_MPS2: f64 = 0.02;
/// Evaluation starts after the filter has settled from its T-pose prior, s.
const SETTLE_S: f64 = 1.0;

// --- body model (body frame at the pelvis node: x forward, y left, z up) ---------

/// Left shoulder joint relative to the lower-back node, m (1.75 m wearer).
const SHOULDER: DVec3 = DVec3::new(0.07, 0.19, 0.42);
const UPPER_ARM_M: f64 = 0.30;
const FOREARM_M: f64 = 0.26;
/// Torso cross-section: elliptic cylinder in front of the node (which sits on its back
/// surface), half-depth and half-width, m, over a height range, m.
const TORSO_CENTRE_X: f64 = 0.10;
const TORSO_HALF_DEPTH: f64 = 0.10;
const TORSO_HALF_WIDTH: f64 = 0.14;
const TORSO_Z: (f64, f64) = (-0.15, 0.55);
/// Paper Eq. 11: a link is NLOS when at least this fraction of it is inside the body.
const OCCLUDED_FRACTION: f64 = 0.2;

/// Arm angles of one phase, degrees, each `mean + amplitude · sin(2π f t)`.
#[derive(Clone, Copy)]
struct ArmTask {
    flexion: (f64, f64),
    abduction: f64,
    /// Rotation of the arm's plane towards the midline (negative) about the vertical.
    horizontal: f64,
    elbow: (f64, f64),
    freq_hz: f64,
}

const T_POSE: ArmTask = ArmTask { flexion: (0.0, 0.0), abduction: 90.0, horizontal: 0.0, elbow: (0.0, 0.0), freq_hz: 0.0 };
const SWING: ArmTask = ArmTask { flexion: (0.0, 25.0), abduction: 8.0, horizontal: 0.0, elbow: (25.0, 10.0), freq_hz: 0.9 };
const REACH_FORWARD: ArmTask = ArmTask { flexion: (60.0, 15.0), abduction: 0.0, horizontal: -35.0, elbow: (50.0, 15.0), freq_hz: 0.4 };
const HAND_ON_BELLY: ArmTask = ArmTask { flexion: (25.0, 5.0), abduction: 0.0, horizontal: -60.0, elbow: (95.0, 8.0), freq_hz: 1.2 };
const WAVE_OVERHEAD: ArmTask = ArmTask { flexion: (140.0, 20.0), abduction: 20.0, horizontal: 0.0, elbow: (20.0, 15.0), freq_hz: 0.6 };
const REACH_ACROSS: ArmTask = ArmTask { flexion: (50.0, 10.0), abduction: 0.0, horizontal: -80.0, elbow: (30.0, 10.0), freq_hz: 0.5 };

/// (start time s, task): T-pose, then walking with arm swing interleaved with tasks.
const PHASES: [(f64, ArmTask); 8] = [
    (0.0, T_POSE),
    (3.0, SWING),
    (13.0, REACH_FORWARD),
    (21.0, SWING),
    (29.0, HAND_ON_BELLY),
    (37.0, WAVE_OVERHEAD),
    (44.0, REACH_ACROSS),
    (51.0, SWING),
];
/// Blend time between phases, s.
const BLEND_S: f64 = 1.5;

/// Quintic smooth step, C² at both ends.
fn smootherstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (s * (6.0 * s - 15.0) + 10.0)
}

/// C² ramp: 0 before 0, s − 1/2 after 1 (its derivative is a smooth 0→1 step).
fn ramp(s: f64) -> f64 {
    if s <= 0.0 {
        0.0
    } else if s >= 1.0 {
        s - 0.5
    } else {
        s * s * s - 0.5 * s * s * s * s
    }
}

/// Arm angles (flexion, abduction, horizontal, elbow), radians.
fn arm_angles(t: f64) -> [f64; 4] {
    let eval = |task: &ArmTask| {
        let osc = (2.0 * std::f64::consts::PI * task.freq_hz * t).sin();
        [
            task.flexion.0 + task.flexion.1 * osc,
            task.abduction,
            task.horizontal,
            task.elbow.0 + task.elbow.1 * osc,
        ]
    };
    let k = PHASES.iter().rposition(|(start, _)| *start <= t).unwrap_or(0);
    let current = eval(&PHASES[k].1);
    let angles = if k == 0 {
        current
    } else {
        let previous = eval(&PHASES[k - 1].1);
        let w = smootherstep((t - PHASES[k].0) / BLEND_S);
        std::array::from_fn(|i| (1.0 - w) * previous[i] + w * current[i])
    };
    angles.map(f64::to_radians)
}

/// Orientations of upper arm and forearm in the body frame.
fn arm_rotations(t: f64) -> (DQuat, DQuat) {
    let [flex, abd, horiz, elbow] = arm_angles(t);
    let upper = DQuat::from_rotation_z(horiz) * DQuat::from_rotation_y(-flex) * DQuat::from_rotation_x(abd);
    (upper, upper * DQuat::from_rotation_y(-elbow))
}

/// Weight of walking, 0 → 1 from 3 s to 5 s.
fn walking(t: f64) -> f64 {
    smootherstep((t - 3.0) / 2.0)
}

/// Pelvis node pose in the world (position m, world-from-body orientation): walking
/// at 0.5 m/s on a circle of radius 4 m, with gait bob, sway and pelvis rotation.
fn pelvis_pose(t: f64) -> (DVec3, DQuat) {
    let (radius, speed) = (4.0, 0.5);
    let theta = speed / radius * 2.0 * ramp((t - 3.0) / 2.0);
    let w = walking(t);
    let step = 2.0 * std::f64::consts::PI * 1.8 * t;
    let stride = 0.5 * step;
    let p = DVec3::new(radius * theta.sin(), radius * (1.0 - theta.cos()), 1.0 + w * 0.02 * step.sin())
        + w * 0.02 * stride.sin() * DVec3::new(-theta.sin(), theta.cos(), 0.0);
    let q = DQuat::from_rotation_z(theta + w * 0.09 * stride.sin())
        * DQuat::from_rotation_x(w * 0.03 * stride.cos())
        * DQuat::from_rotation_y(0.05 + w * 0.02 * step.sin());
    (p, q)
}

/// Left wrist node relative to the pelvis node, body frame, m.
fn wrist_in_body(t: f64) -> DVec3 {
    let (upper, fore) = arm_rotations(t);
    SHOULDER + upper * DVec3::new(0.0, 0.0, -UPPER_ARM_M) + fore * DVec3::new(0.0, 0.0, -FOREARM_M)
}

/// World positions of (wrist, pelvis) node.
fn positions(t: f64) -> (DVec3, DVec3) {
    let (p, q) = pelvis_pose(t);
    (p + q * wrist_in_body(t), p)
}

/// World-from-sensor orientations of (wrist, pelvis): the forearm and the pelvis.
fn orientations(t: f64) -> (DQuat, DQuat) {
    let (_, q) = pelvis_pose(t);
    (q * arm_rotations(t).1, q)
}

/// True world accelerations of (wrist, pelvis), m/s², by central differences.
fn accelerations(t: f64) -> (DVec3, DVec3) {
    let h = 1e-3;
    let (w0, p0) = positions(t - h);
    let (w1, p1) = positions(t);
    let (w2, p2) = positions(t + h);
    ((w0 - 2.0 * w1 + w2) / (h * h), (p0 - 2.0 * p1 + p2) / (h * h))
}

/// True when the torso occludes at least [`OCCLUDED_FRACTION`] of the link.
fn occluded(t: f64) -> bool {
    let wrist = wrist_in_body(t);
    let start = DVec3::new(-0.005, 0.0, 0.0);
    let n = 100;
    let inside = (0..n)
        .filter(|k| {
            let p = start.lerp(wrist, (*k as f64 + 0.5) / n as f64);
            let ex = (p.x - TORSO_CENTRE_X) / TORSO_HALF_DEPTH;
            let ey = p.y / TORSO_HALF_WIDTH;
            ex * ex + ey * ey < 1.0 && p.z > TORSO_Z.0 && p.z < TORSO_Z.1
        })
        .count();
    inside as f64 / n as f64 >= OCCLUDED_FRACTION
}

// --- sensor error models ---------------------------------------------------------

/// Slowly varying orientation error of one node's estimate: a world-frame rotation
/// vector, per axis a constant plus a slow sinusoid (1–2° in total).
struct OrientationError {
    constant: DVec3,
    amplitude: DVec3,
    freq_hz: DVec3,
    phase: DVec3,
}

impl OrientationError {
    fn draw(rng: &mut StdRng) -> Self {
        let mut v = |lo: f64, hi: f64| {
            DVec3::new(rng.random_range(lo..hi), rng.random_range(lo..hi), rng.random_range(lo..hi))
        };
        let sign = v(-1.0, 1.0).map(f64::signum);
        OrientationError {
            constant: sign * v(0.4, 0.9).map(f64::to_radians),
            amplitude: v(0.3, 0.7).map(f64::to_radians),
            freq_hz: v(0.01, 0.05),
            phase: v(0.0, std::f64::consts::TAU),
        }
    }

    fn at(&self, t: f64) -> DQuat {
        let s = (std::f64::consts::TAU * self.freq_hz * t + self.phase).map(f64::sin);
        DQuat::from_scaled_axis(self.constant + self.amplitude * s)
    }
}

/// One node's IMU and orientation filter as the fusion sees them.
struct ImuModel {
    bias: DVec3,
    orientation_error: OrientationError,
    white: Normal<f64>,
}

impl ImuModel {
    fn draw(rng: &mut StdRng) -> Self {
        let bias = Normal::new(0.0, ACC_BIAS_STD_MPS2).unwrap();
        ImuModel {
            bias: DVec3::new(bias.sample(rng), bias.sample(rng), bias.sample(rng)),
            orientation_error: OrientationError::draw(rng),
            white: Normal::new(0.0, ACC_WHITE_STD_MPS2).unwrap(),
        }
    }

    /// Estimated gravity-free world acceleration and orientation, from the true ones.
    fn measure(&self, t: f64, acc_world: DVec3, q_true: DQuat, rng: &mut StdRng) -> (DVec3, DQuat) {
        let noise = DVec3::new(self.white.sample(rng), self.white.sample(rng), self.white.sample(rng));
        let specific_force_sensor = q_true.inverse() * (acc_world + G_UP) + self.bias + noise;
        let q_est = self.orientation_error.at(t) * q_true;
        (q_est * specific_force_sensor - G_UP, q_est)
    }
}

// --- the run -----------------------------------------------------------------------

#[derive(Default, Debug)]
struct Rmse {
    sum_sq: f64,
    n: usize,
}

impl Rmse {
    fn add(&mut self, e: f64) {
        self.sum_sq += e * e;
        self.n += 1;
    }
    fn get(&self) -> f64 {
        (self.sum_sq / self.n.max(1) as f64).sqrt()
    }
}

#[derive(Default, Debug)]
struct Metrics {
    raw_los: Rmse,
    raw_nlos: Rmse,
    filtered_los: Rmse,
    filtered_nlos: Rmse,
    /// Filtered distance at every IMU step (100 Hz), all conditions.
    filtered_100hz: Rmse,
    occluded_segments: usize,
    occluded_time_s: f64,
    rejected: usize,
    reacquired: usize,
}

fn run(config: PairEkfConfig, seed: u64) -> Metrics {
    run_scaled(config, seed, 1.0)
}

/// [`run`] with every IMU and orientation error scaled by `imu_error_scale`.
fn run_scaled(config: PairEkfConfig, seed: u64, imu_error_scale: f64) -> Metrics {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut imu_wrist, mut imu_pelvis) = (ImuModel::draw(&mut rng), ImuModel::draw(&mut rng));
    for imu in [&mut imu_wrist, &mut imu_pelvis] {
        imu.bias *= imu_error_scale;
        imu.orientation_error.constant *= imu_error_scale;
        imu.orientation_error.amplitude *= imu_error_scale;
        imu.white = Normal::new(0.0, ACC_WHITE_STD_MPS2 * imu_error_scale).unwrap();
    }
    let los = Normal::new(0.0, LOS_RANGE_STD_M).unwrap();
    let nlos = Normal::new(0.0, NLOS_RANGE_STD_M).unwrap();
    let pair = Pair::new(SensorId::LeftWrist, SensorId::Pelvis).unwrap();
    let gate = PlausibleRanges::default();

    // i = wrist (the pair's lower id), j = pelvis; the T-pose prior is off by ~3 cm.
    let (w0, p0) = positions(0.0);
    let model_error = Normal::new(0.0, 0.03).unwrap();
    let prior = p0 - w0 + DVec3::new(model_error.sample(&mut rng), model_error.sample(&mut rng), model_error.sample(&mut rng));
    let mut ekf = PairEkf::new(prior, config).unwrap();

    let mut m = Metrics::default();
    let mut was_occluded = false;
    let mut bias_m = 0.0;
    let steps = (DURATION_S / IMU_DT_S) as usize;
    for k in 1..=steps {
        let t = k as f64 * IMU_DT_S;
        let (acc_w, acc_p) = accelerations(t);
        let (q_w, q_p) = orientations(t);
        let (a_w, qe_w) = imu_wrist.measure(t, acc_w, q_w, &mut rng);
        let (a_p, qe_p) = imu_pelvis.measure(t, acc_p, q_p, &mut rng);
        ekf.predict(IMU_DT_S, a_w, a_p).unwrap();
        ekf.set_orientations(qe_w, qe_p).unwrap();

        let (wrist, pelvis) = positions(t);
        let truth = wrist.distance(pelvis);
        let is_occluded = occluded(t);
        if is_occluded {
            m.occluded_time_s += IMU_DT_S;
            if !was_occluded {
                m.occluded_segments += 1;
                bias_m = rng.random_range(0.02..0.06);
            }
        }
        was_occluded = is_occluded;
        if k % UWB_EVERY == 0 {
            let raw = truth + if is_occluded { nlos.sample(&mut rng) + bias_m } else { los.sample(&mut rng) };
            let believed_occluded = if rng.random_bool(0.1) { !is_occluded } else { is_occluded };
            let sigma = if believed_occluded { NLOS_RANGE_STD_M } else { LOS_RANGE_STD_M };
            if gate.check(pair, raw).is_ok() {
                match ekf.update_range(raw, sigma * sigma).unwrap() {
                    UpdateOutcome::Rejected { .. } => m.rejected += 1,
                    UpdateOutcome::Reacquired { .. } => m.reacquired += 1,
                    _ => {}
                }
            }
            if t >= SETTLE_S {
                let filtered = ekf.distance_m();
                if is_occluded {
                    m.raw_nlos.add(raw - truth);
                    m.filtered_nlos.add(filtered - truth);
                } else {
                    m.raw_los.add(raw - truth);
                    m.filtered_los.add(filtered - truth);
                }
            }
        }
        if t >= SETTLE_S {
            m.filtered_100hz.add(ekf.distance_m() - truth);
        }
    }
    m
}

fn report(name: &str, m: &Metrics) {
    println!(
        "{name}: LOS raw {:.1} cm -> filtered {:.1} cm ({} ranges); occluded raw {:.1} cm -> filtered {:.1} cm ({} ranges); \
         100 Hz filtered {:.1} cm; {} occluded segments, {:.1} s occluded; {} gated, {} reacquired",
        100.0 * m.raw_los.get(),
        100.0 * m.filtered_los.get(),
        m.raw_los.n,
        100.0 * m.raw_nlos.get(),
        100.0 * m.filtered_nlos.get(),
        m.raw_nlos.n,
        100.0 * m.filtered_100hz.get(),
        m.occluded_segments,
        m.occluded_time_s,
        m.rejected,
        m.reacquired,
    );
}

#[test]
fn filtered_distance_beats_raw_ranges_under_occlusion() {
    let m = run(PairEkfConfig::default(), 2024);
    report("default", &m);
    assert!(m.occluded_segments >= 3, "scenario must contain several occluded segments");
    assert!(m.raw_nlos.n >= 200 && m.raw_los.n >= 200, "both conditions must be well sampled: {m:?}");
    let reduction = 1.0 - m.filtered_nlos.get() / m.raw_nlos.get();
    println!("occluded RMSE reduction: {:.0} %", 100.0 * reduction);
    assert!(reduction >= 0.30, "filtered occluded RMSE only {:.0} % below raw", 100.0 * reduction);
    // Line of sight must not get worse either.
    assert!(m.filtered_los.get() < m.raw_los.get());
}

#[test]
fn variants_for_the_record() {
    // Printed so the design choices can be quoted (ARCHITECTURE.md); asserted only to
    // stay finite. `cargo test -p uip-fusion --test pair_ekf -- --nocapture`.
    let mut paper = PairEkfConfig::default();
    paper.acceleration_bias = None;
    paper.velocity_prior_std_mps = None;
    paper.max_tangential_std_ratio = None;
    paper.disagreement = None;
    let mut no_cusum = PairEkfConfig::default();
    no_cusum.disagreement = None;
    let mut previous = PairEkfConfig::default();
    previous.disagreement = None;
    previous.velocity_prior_std_mps = Some(0.5);
    previous.gate_nis = 12.0;
    let mut with_rate = PairEkfConfig::default();
    with_rate.range_rate_from_differences = true;
    let mut damped = PairEkfConfig::default();
    damped.velocity_damping_time_s = Some(2.0);
    let mut no_cap = PairEkfConfig::default();
    no_cap.max_tangential_std_ratio = None;
    let variants = [
        ("paper 6-state model", paper, 1.0),
        ("paper 6-state model, perfect IMU", paper, 0.0),
        ("default, perfect IMU", PairEkfConfig::default(), 0.0),
        ("with range rate", with_rate, 1.0),
        ("with velocity damping 2 s", damped, 1.0),
        ("without tangential cap", no_cap, 1.0),
        ("without disagreement test", no_cusum, 1.0),
        ("previous defaults (prior 0.5 m/s, gate 12, no disagreement test)", previous, 1.0),
    ];
    for (name, config, imu_error_scale) in variants {
        let m = run_scaled(config, 2024, imu_error_scale);
        report(name, &m);
        assert!(m.filtered_nlos.get().is_finite() && m.filtered_los.get().is_finite());
    }
    for seed in [1, 2, 3] {
        let m = run(PairEkfConfig::default(), seed);
        report(&format!("default, seed {seed}"), &m);
    }
}

#[test]
fn simulated_accelerations_match_the_trajectory() {
    // The truth must be self-consistent: perfect accelerations dead-reckon the relative
    // position for the whole minute (what is left is the filter's one-sided Euler
    // step on a ~10 m/s² arm swing, a few mm/s of velocity).
    let (w0, p0) = positions(0.0);
    let mut ekf = PairEkf::new(p0 - w0, PairEkfConfig::default()).unwrap();
    let steps = (DURATION_S / IMU_DT_S) as usize;
    let mut worst: f64 = 0.0;
    for k in 1..=steps {
        let t = k as f64 * IMU_DT_S;
        let (aw, ap) = accelerations(t);
        ekf.predict(IMU_DT_S, aw, ap).unwrap();
        let (w, p) = positions(t);
        worst = worst.max((ekf.relative_position_m() - (p - w)).length());
    }
    assert!(worst < 0.03, "dead reckoning drifted {worst} m");
}

