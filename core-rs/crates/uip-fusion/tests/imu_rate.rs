//! The pipeline at the nodes' real sample rates: the firmware samples the LSM6DSO at
//! 104 Hz, the simulator and the training data at 100 Hz, and any ODR of the family
//! may be configured. Each node's period comes from its own time stamps, with no rate
//! setting anywhere: a stream at any of these rates must fuse as well as one at 100 Hz.
//!
//! - A real walking clip at 52, 104 and 208 Hz: every node's orientation error against
//!   the truth within 10 % of the 100 Hz run's (same seed, same noise densities).
//! - Ten turns on the spot (3600° of heading): at 104 Hz the pelvis ends within 1° of
//!   the 100 Hz run's own final error. A filter integrating a 104 Hz stream at an
//!   assumed 100 Hz ends 144° off.

mod common;
use common::*;
use glam::{DQuat, DVec3};
use uip_body::{Body, Joint, Pose};
use uip_fusion::pipeline::PipelineConfig;
use uip_proto::SensorId;
use uip_sim::SimConfig;

fn at_rate(rate_hz: f64) -> SimConfig {
    let mut c = SimConfig::default();
    c.imu_rate_hz = rate_hz;
    c
}

#[test]
fn orientation_error_is_the_same_at_every_odr() {
    let m = import_clip("cmu-bvh.tar.xz", "cmu-bvh/subjects/07/07_01.bvh");
    // Per node, the mean over seeds of the RMS error: one seed's strap errors and noise
    // move a node's figure by more than the rate does.
    let seeds = [1, 2, 3];
    let mean_rms = |rate: f64| {
        let mut sum = [0.0; 6];
        for seed in seeds {
            let r = run(&m, 1.75, &at_rate(rate), PipelineConfig::default(), seed);
            assert!(r.frames.len() > 100, "{rate} Hz: {} frames", r.frames.len());
            for (s, e) in sum.iter_mut().zip(node_errors(&r, 0.0)) {
                *s += rms(&e.ori_deg) / seeds.len() as f64;
            }
        }
        sum
    };
    let base = mean_rms(100.0);
    println!("  100 Hz: {}", fmt(&base));
    for rate in [52.0, 104.0, 208.0] {
        let e = mean_rms(rate);
        println!("{rate:>5} Hz: {}", fmt(&e));
        for (n, (&got, &want)) in e.iter().zip(&base).enumerate() {
            assert!(
                got <= 1.10 * want,
                "{rate} Hz: {} orientation error {got:.3}° RMS, above 110 % of the 100 Hz run's {want:.3}°",
                NAMES[n]
            );
        }
    }
}

fn fmt(e: &[f64; 6]) -> String {
    e.iter().zip(NAMES).map(|(v, n)| format!("{n} {v:.2}°")).collect::<Vec<_>>().join(", ")
}

/// Standing in the T-pose rest and turning on the spot about the vertical, `turns`
/// times over `turn_s` seconds (smooth start and stop), at 60 fps.
fn spin(turns: f64, turn_s: f64) -> Vec<Pose> {
    let fps = 60.0;
    let hold = (1.0 * fps) as usize;
    let n = (turn_s * fps) as usize;
    let mut poses = Vec::with_capacity(n + 2 * hold);
    for k in 0..n + 2 * hold {
        let u = (k.saturating_sub(hold) as f64 / n as f64).clamp(0.0, 1.0);
        // Smoothstep: zero rate at both ends, peak 1.5 × the mean rate.
        let s = u * u * (3.0 - 2.0 * u);
        let yaw = turns * std::f64::consts::TAU * s;
        let mut pose = Pose::rest(DVec3::ZERO);
        pose.local_rotations[Joint::Pelvis.index()] = DQuat::from_rotation_y(yaw);
        poses.push(pose);
    }
    poses
}

#[test]
fn ten_turns_at_104_hz_end_where_100_hz_does() {
    let body = Body::canonical().unwrap().scaled_to_height(1.75).unwrap();
    let poses = spin(10.0, 20.0);
    let final_error = |rate: f64| {
        let sim = uip_sim::simulate(&body, &poses, 60.0, &at_rate(rate), 5).expect("simulate");
        let r = fuse(sim, PipelineConfig::default());
        let e = &node_errors(&r, 0.0)[SensorId::Pelvis.index()].ori_deg;
        // The last 0.5 s, standing still after the turns.
        let tail = &e[e.len() - 30..];
        tail.iter().sum::<f64>() / tail.len() as f64
    };
    let base = final_error(100.0);
    let at_104 = final_error(104.0);
    println!("pelvis error after 10 turns: 100 Hz {base:.3}°, 104 Hz {at_104:.3}°");
    assert!(at_104 < base + 1.0, "104 Hz: {at_104:.2}° after 10 turns, 100 Hz: {base:.2}°");
}
