//! IMU model: kinematic consistency of the noise-free signals, gravity, noise densities.

mod support;

use glam::{DQuat, DVec3};
use support::*;
use uip_proto::{AccelRange, GyroRange, SensorId};
use uip_sim::{simulate, SimConfig};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Rotation increment over one step from two body-rate samples: trapezoid plus the
/// first coning correction (Bortz).
fn increment(w0: DVec3, w1: DVec3, dt: f64) -> DQuat {
    let v = (w0 + w1) * 0.5 * dt + w0.cross(w1) * dt * dt / 12.0;
    let a = v.length();
    if a < 1e-15 { DQuat::IDENTITY } else { DQuat::from_axis_angle(v / a, a) }
}

#[test]
fn noise_free_gyro_integrates_to_the_true_orientation() {
    let b = body();
    let fps = 60.0;
    let poses = walk_and_turn(&b, 10.0, fps);
    let sim = simulate(&b, &poses, fps, &plain(SimConfig::noise_free()), 7).unwrap();
    let dec = decode_sim(&sim);
    let mut worst = 0.0f64;
    for id in SensorId::ALL {
        let n = id.index();
        let truth = &sim.truth.imu[n];
        let raw = &dec.imu[n];
        assert_eq!(raw.len(), truth.len(), "{id:?}: every sample arrives once");
        assert!(truth.last().unwrap().time_s - truth[0].time_s > 9.8, "covers 10 s");
        let mut q = truth[0].sensor_to_world;
        let mut max_rate = 0.0f64;
        for k in 1..raw.len() {
            assert_eq!(raw[k].node_time_us, truth[k].node_time_us);
            let dt = raw[k].node_time_us.wrapping_sub(raw[k - 1].node_time_us) as f64 * 1e-6;
            q = (q * increment(raw[k - 1].gyro_rad_s(), raw[k].gyro_rad_s(), dt)).normalize();
            let err = q.angle_between(truth[k].sensor_to_world);
            worst = worst.max(err);
            max_rate = max_rate.max(truth[k].angular_rate_sensor_rad_s.length());
        }
        let err_end = q.angle_between(truth.last().unwrap().sensor_to_world) / DEG;
        println!("{id:?}: max rate {:.0} deg/s, final error {err_end:.4} deg", max_rate / DEG);
        // The motion really turns every sensor.
        assert!(max_rate > 0.4, "{id:?} barely moves");
    }
    println!("worst orientation error over 10 s: {:.4} deg", worst / DEG);
    assert!(worst < 0.1 * DEG, "worst error {} deg", worst / DEG);
}

#[test]
fn noise_free_gyro_matches_the_frame_truth() {
    // At frame times the per-sample truth and the per-frame truth agree, and the
    // per-frame orientation follows the posed body's segment with the mount rotation.
    let b = body();
    let fps = 60.0;
    let poses = walk_and_turn(&b, 3.0, fps);
    let sim = simulate(&b, &poses, fps, &plain(SimConfig::noise_free()), 3).unwrap();
    for f in sim.truth.frames.iter().step_by(7) {
        let g = b.forward_kinematics(&poses[f.clip_frame.unwrap()]);
        for id in SensorId::ALL {
            let sp = b.sensor_pose(&g, id);
            // B-spline approximation of 60 Hz frames: well under a degree, a few mm.
            assert!(f.sensor_to_world[id.index()].angle_between(sp.sensor_to_world) < 0.5 * DEG, "{id:?} at {}", f.time_s);
            assert!((f.position_world_m[id.index()] - sp.position_m).length() < 0.005, "{id:?} at {}", f.time_s);
        }
    }
}

#[test]
fn still_accelerometer_reads_gravity_along_its_up_axis() {
    let b = body();
    // T-pose and a turned, leaning pose: the sensors' up axes differ.
    let mut lean = hands_behind_back(&b);
    lean.local_rotations[0] = DQuat::from_rotation_y(2.0) * DQuat::from_rotation_x(0.3);
    for pose in [t_pose(&b), lean] {
        let sim = simulate(&b, &still(pose, 2.0, 60.0), 60.0, &plain(SimConfig::noise_free()), 11).unwrap();
        let dec = decode_sim(&sim);
        let g = b.forward_kinematics(&pose);
        for id in SensorId::ALL {
            let up_sensor = b.sensor_pose(&g, id).sensor_to_world.inverse() * DVec3::Y;
            let lsb = AccelRange::G16.mps2_per_lsb();
            for s in &dec.imu[id.index()] {
                let a = s.accel_mps2();
                // 9.81 m/s² along the world up direction seen in the sensor frame,
                // within half an LSB per axis.
                assert!((a - 9.81 * up_sensor).abs().max_element() <= 0.5 * lsb + 1e-9, "{id:?}: {a} vs {}", 9.81 * up_sensor);
                assert!((a.dot(up_sensor) - 9.81).abs() < 2.0 * lsb);
                assert_eq!(s.gyr, [0, 0, 0], "{id:?}: still gyro reads zero");
            }
        }
    }
}

/// Allan deviation of every axis of every node at τ = 0.1, 0.3, 1 s against the
/// expected white-noise level; returns the worst ratio measured / expected.
fn check_allan(config: &SimConfig, expect_gyro: f64, expect_accel: f64, seconds: f64, label: &str) {
    let b = body();
    let (poses, fps) = still_long(t_pose(&b), seconds);
    let sim = simulate(&b, &poses, fps, config, 2024).unwrap();
    let dec = decode_sim(&sim);
    let rate = config.imu_rate_hz;
    for (what, expected) in [("gyro", expect_gyro), ("accel", expect_accel)] {
        for tau in [0.1, 0.3, 1.0] {
            let m = (tau * rate).round() as usize;
            let mut ratios = Vec::new();
            for id in SensorId::ALL {
                // Pool the three axes of a node: mean of the Allan variances.
                let mut var = 0.0;
                for axis in 0..3 {
                    let x: Vec<f64> = dec.imu[id.index()]
                        .iter()
                        .map(|s| if what == "gyro" { s.gyro_rad_s()[axis] } else { s.accel_mps2()[axis] })
                        .collect();
                    var += allan_deviation(&x, rate, m).powi(2) / 3.0;
                }
                let adev = var.sqrt();
                let want = expected / tau.sqrt();
                ratios.push(adev / want);
                assert!((adev / want - 1.0).abs() < 0.10, "{label} {what} {id:?} τ={tau}: ADEV {adev:.3e}, expected {want:.3e}");
            }
            let worst = ratios.iter().fold(0.0f64, |a, r| a.max((r - 1.0).abs()));
            println!("{label} {what} τ={tau}: measured/expected per node {:?} (worst {:.1}%)", ratios.iter().map(|r| (r * 1000.0).round() / 1000.0).collect::<Vec<_>>(), worst * 100.0);
        }
    }
}

#[test]
fn allan_deviation_matches_the_datasheet_densities_at_fine_ranges() {
    // ±250 dps and ±2 g: the LSB (8.75 mdps, 0.061 mg) is small against the noise, so
    // the Allan deviation is the configured density alone.
    let mut c = plain(SimConfig::default());
    c.gyro_range = GyroRange::Dps250;
    c.accel_range = AccelRange::G2;
    let (ng, na) = (c.gyro_noise_density_rad_s_sqrt_hz, c.accel_noise_density_mps2_sqrt_hz);
    check_allan(&c, ng, na, 400.0, "±250dps/±2g");
}

#[test]
fn allan_deviation_at_the_project_ranges_includes_quantisation() {
    // ±2000 dps and ±16 g: rounding to 70 mdps / 0.488 mg counts adds white noise of
    // LSB²/12 per sample, i.e. a density of LSB / √(12 · rate).
    let c = plain(SimConfig::default());
    let rate = c.imu_rate_hz;
    let q = |lsb: f64| lsb / (12.0 * rate).sqrt();
    let ng = c.gyro_noise_density_rad_s_sqrt_hz.hypot(q(c.gyro_range.rad_s_per_lsb()));
    let na = c.accel_noise_density_mps2_sqrt_hz.hypot(q(c.accel_range.mps2_per_lsb()));
    println!("expected densities with quantisation: gyro {:.2} mdps/√Hz, accel {:.1} µg/√Hz", ng / DEG * 1e3, na / 9.80665 * 1e6);
    check_allan(&c, ng, na, 400.0, "±2000dps/±16g");
}

#[test]
fn biases_are_drawn_per_node_and_reported_in_the_truth() {
    let b = body();
    let (poses, fps) = still_long(t_pose(&b), 20.0);
    let sim = simulate(&b, &poses, fps, &plain(SimConfig::default()), 5).unwrap();
    let dec = decode_sim(&sim);
    for id in SensorId::ALL {
        let truth = &sim.truth.imu[id.index()];
        let raw = &dec.imu[id.index()];
        // Mean gyro over 20 s equals the truth bias (plus the tiny walk) within noise.
        let mean: DVec3 = raw.iter().map(|s| s.gyro_rad_s()).sum::<DVec3>() / raw.len() as f64;
        let bias: DVec3 = truth.iter().map(|s| s.gyro_bias_rad_s).sum::<DVec3>() / truth.len() as f64;
        assert!((mean - bias).length() < 0.02 * DEG, "{id:?}: mean {mean} vs bias {bias}");
        assert!(bias.length() > 1e-4, "{id:?}: a turn-on bias was drawn");
    }
}
