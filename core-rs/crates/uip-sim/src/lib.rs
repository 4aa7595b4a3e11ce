//! What six real UIP nodes would emit for a motion.
//!
//! Input: a pose sequence on the canonical body ([`uip_body::Pose`], 24 local joint
//! rotations + root translation) at some frame rate, normally 60 Hz. Output: the stream
//! of BLE notifications the host would receive, in the live wire format of
//! [`uip_proto`] (IMU batches at 100 Hz, broadcast UWB ranging at 25 Hz, status once a
//! second, optionally through a gateway node), with host receive times, plus the
//! ground truth behind every byte ([`Truth`]).
//!
//! The pipeline, one module each:
//! 1. `prefix` ([`CalibrationPrefix`]): optional still T-pose blended into the clip;
//! 2. `kinematics`: forward kinematics per frame, the session's strap errors, B-spline
//!    trajectories of every mount (orientation on SO(3)), occlusion per frame;
//! 3. `imu`: LSM6DS error model sampled on each node's drifting clock;
//! 4. `uwb`: broadcast DS-TWR at the DW1000 timestamp level, with the paper's
//!    occlusion-dependent noise (Eq. 11);
//! 5. `transport`: packets, gateway frames and BLE connection-event timing.
//!
//! Everything random is drawn from named streams of one seed: the same inputs and seed
//! give the same bytes. The noise model and its sources are in `docs/simulator.md`.
//!
//! Sensor ids are [`uip_proto::SensorId`] everywhere, in this API and the body crate's.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod clock;
mod config;
mod error;
mod imu;
mod kinematics;
mod prefix;
mod rng;
mod spline;
mod transport;
mod truth;
mod uwb;

pub use clock::NodeClocks;
pub use config::{CalibrationPrefix, SimConfig, Transport, UwbOutput, NLOS_BIAS_VARIANT_M};
pub use error::SimError;
pub use imu::ImuSampleTruth;
pub use kinematics::MountTruth;
pub use transport::Notification;
pub use truth::{FrameTruth, NodeTruth, PrefixTruth, Truth};
pub use uwb::UwbExchangeTruth;

use uip_body::{Body, Joint, Pose};
use uip_proto::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};

use crate::rng::Stream;

/// Longest stream simulated, seconds: DW1000 timestamps stay exact to a few hundredths
/// of a tick and the truth stays within a few hundred MB.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Highest accepted input frame rate, frames per second (mocap runs at up to a few
/// hundred).
pub const MAX_FPS: f64 = 1000.0;

/// A simulated session: the host's view and the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// Notifications in host receive order.
    pub notifications: Vec<Notification>,
    /// What really happened.
    pub truth: Truth,
}

/// The rest T-pose of the canonical body standing at the origin, facing +z.
#[must_use]
pub fn t_pose(body: &Body) -> Pose {
    Pose::rest(body.rest_offset_m(uip_body::Joint::Pelvis))
}

fn validate_poses(poses: &[Pose]) -> Result<(), SimError> {
    for (frame, p) in poses.iter().enumerate() {
        if !p.root_translation_m.is_finite() {
            return Err(SimError::BadPose { frame, what: "root translation is not finite" });
        }
        for q in &p.local_rotations {
            if !q.is_finite() {
                return Err(SimError::BadPose { frame, what: "a joint rotation is not finite" });
            }
            if q.length() < 1e-6 {
                return Err(SimError::BadPose { frame, what: "a joint rotation has zero length" });
            }
        }
    }
    Ok(())
}

/// Simulates what the six nodes on `body` emit while it performs `poses` (taken at
/// `fps` frames per second), with the errors of `config`, drawn from `seed`.
///
/// # Errors
/// [`SimError::EmptyMotion`], [`SimError::BadFrameRate`] (not in `(0, MAX_FPS]`),
/// [`SimError::BadPose`] (NaN,
/// infinite or zero quaternions, non-finite root), [`SimError::BadConfig`],
/// [`SimError::TooShort`] (less than one UWB round) or [`SimError::TooLong`].
pub fn simulate(body: &Body, poses: &[Pose], fps: f64, config: &SimConfig, seed: u64) -> Result<Simulation, SimError> {
    if poses.is_empty() {
        return Err(SimError::EmptyMotion);
    }
    if !(fps.is_finite() && fps > 0.0 && fps <= MAX_FPS) {
        return Err(SimError::BadFrameRate(fps));
    }
    config.validate()?;
    validate_poses(poses)?;

    // 1. Calibration prefix.
    let (still, blend) = config.calibration_prefix.map_or((0, 0), |p| prefix::prefix_frames(&p, fps));
    let duration_s = (still + blend + poses.len() - 1) as f64 / fps;
    if duration_s < config.uwb_round_s * 2.0 {
        return Err(SimError::TooShort { duration_s });
    }
    if duration_s > MAX_DURATION_S {
        return Err(SimError::TooLong { duration_s });
    }
    let mut all = prefix::build(body, poses, fps, still, blend);
    let prefix_frames = all.len();
    all.extend_from_slice(poses);

    // 2. Kinematics.
    let mounts = kinematics::draw_mounts(body, config, &mut rng::stream(seed, Stream::Mounts, 0));
    let kin = kinematics::build(body, &all, fps, &mounts, config);

    // 3. Clocks and IMU.
    let mut clock_rng = rng::stream(seed, Stream::Clocks, 0);
    let clocks: [NodeClocks; SENSOR_COUNT] = std::array::from_fn(|_| NodeClocks::draw(config, &mut clock_rng));
    let mut samples: [Vec<imu::SimSample>; SENSOR_COUNT] = std::array::from_fn(|n| {
        imu::simulate_node(&kin.nodes[n], &clocks[n], duration_s, config, &mut rng::stream(seed, Stream::Imu, n))
    });

    // 4. UWB.
    let (rounds, uwb_truth) = uwb::simulate(&kin, &clocks, config, &mut rng::stream(seed, Stream::Uwb, 0));
    if rounds.is_empty() {
        return Err(SimError::TooShort { duration_s });
    }
    // Samples after a node's last frame are never sent.
    if let Some(last) = rounds.last() {
        for (n, s) in samples.iter_mut().enumerate() {
            let cut = last.tx_time_s[n] - transport::FIFO_READ_LEAD_S;
            s.retain(|x| x.truth.time_s <= cut);
        }
    }

    // 5. Transport.
    let notifications = transport::build(
        &rounds,
        &samples,
        &clocks,
        config,
        &mut rng::stream(seed, Stream::Transport, 0),
        &mut rng::stream(seed, Stream::Status, 0),
    )?;

    // Truth per frame.
    let frames = (0..all.len())
        .map(|k| {
            let t = k as f64 / fps;
            let states: [kinematics::NodeState; SENSOR_COUNT] = std::array::from_fn(|n| kin.nodes[n].eval(t));
            let mut distance_m = [0.0; PAIR_COUNT];
            for pair in Pair::all() {
                distance_m[pair.index()] =
                    (states[pair.a().index()].position_world_m - states[pair.b().index()].position_world_m).length();
            }
            FrameTruth {
                time_s: t,
                clip_frame: k.checked_sub(prefix_frames),
                sensor_to_world: states.map(|s| s.sensor_to_world),
                position_world_m: states.map(|s| s.position_world_m),
                free_accel_world_mps2: states.map(|s| s.free_accel_world_mps2),
                distance_m,
                occluded_fraction: kin.occluded[k],
            }
        })
        .collect();
    let truth = Truth {
        fps,
        duration_s,
        prefix: PrefixTruth {
            frames: prefix_frames,
            duration_s: prefix_frames as f64 / fps,
            still_s: still as f64 / fps,
            heading_rad: prefix::heading_rad(poses[0].local_rotations[Joint::Pelvis.index()].normalize()),
        },
        frames,
        imu: samples.map(|v| v.into_iter().map(|s| s.truth).collect()),
        uwb: uwb_truth,
        nodes: std::array::from_fn(|n| NodeTruth { sensor: SensorId::ALL[n], mount: mounts[n], clocks: clocks[n] }),
    };
    Ok(Simulation { notifications, truth })
}
