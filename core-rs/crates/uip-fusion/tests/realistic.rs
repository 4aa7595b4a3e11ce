//! Realistic acceptance: real walking clips from the shared mocap archives through the
//! simulator (`uip-sim`, default noise model) and the pipeline, exactly as a live
//! stream: still + T-pose calibration on the simulated prefix, then every frame of the
//! clip compared with the simulator's truth at the right instant (`common`).
//!
//! Bounds and why (figures in `ARCHITECTURE.md`, "Realistic acceptance"):
//! - Noise-free sensors: orientation within 2° RMS. What remains is VQF 6D's own tilt
//!   error while the body speeds up from standing to walking (≈ Δv / (g·τ_acc), 1–1.5°,
//!   decaying with τ_acc = 3 s); free acceleration within 0.5 m/s² RMS.
//! - Realistic sensors: a T-pose cannot observe the part of a strap's misalignment
//!   about the vertical (heading and mount share one degree of freedom). A segment that
//!   then swings away from the T-pose reads up to √2 times that angle wrong, on top of
//!   the tilt error: per node, RMS ≤ 2.5° + 1.5·|vertical strap error|. Free
//!   acceleration error below 15 % of the signal's RMS.
//! - Distances: the body EKF's RMSE at most 90 % of the pair EKFs' and every pair's at
//!   most its raw ranges'. The pair EKF's RMSE at most the raw ranges' over all pairs and frames,
//!   and below it on occluded ones, for every seed; no single pair more than 50 % worse
//!   than its raw ranges (the knee–knee distance of a brisk 2.5 s walk swings by 0.5 m
//!   at 1.8 Hz and is the one pair the filter can lose to the raw ranges, by up to 28 %).

mod common;
use common::*;
use uip_fusion::pipeline::PipelineConfig;
use uip_sim::SimConfig;

/// Seeds of the realistic runs (strap errors, IMU and UWB noise, clocks).
const SEEDS: [u64; 3] = [1, 2, 3];

fn acceptance(motion: &uip_motion::Motion, label: &str) {
    let nf = run(motion, 1.75, &SimConfig::noise_free(), PipelineConfig::default(), 1);
    report(&format!("{label}, noise-free"), &nf, 0.0);
    for (n, e) in node_errors(&nf, 0.0).iter().enumerate() {
        let (ori, acc) = (rms(&e.ori_deg), rms(&e.acc_err));
        assert!(ori < 2.0, "{label} noise-free: {} orientation error {ori:.2}° RMS", NAMES[n]);
        assert!(acc < 0.5, "{label} noise-free: {} free-acceleration error {acc:.2} m/s² RMS", NAMES[n]);
    }
    for seed in SEEDS {
        let r = run(motion, 1.75, &SimConfig::default(), PipelineConfig::default(), seed);
        report(&format!("{label}, seed {seed}"), &r, 0.0);
        for (n, e) in node_errors(&r, 0.0).iter().enumerate() {
            let ori = rms(&e.ori_deg);
            let strap = vertical_strap_error_deg(&r, n);
            let bound = 2.5 + 1.5 * strap.abs();
            println!("  {:6} orientation {ori:.2}° RMS, vertical strap error {strap:+.2}°, bound {bound:.2}°", NAMES[n]);
            assert!(ori <= bound, "{label} seed {seed}: {} orientation error {ori:.2}° RMS > {bound:.2}°", NAMES[n]);
            let (acc, signal) = (rms(&e.acc_err), rms(&e.acc_true));
            assert!(acc <= 0.15 * signal, "{label} seed {seed}: {} free-acceleration error {acc:.2} of {signal:.2} m/s² RMS", NAMES[n]);
        }
        let pairs = pair_errors(&r, 0.0);
        let all = pooled(&pairs);
        let (fa, ra, _) = all.rmse(None);
        let (fo, ro, no) = all.rmse(Some(true));
        assert!(no > 1000, "{label} seed {seed}: only {no} occluded samples");
        assert!(fa <= ra, "{label} seed {seed}: filtered distance RMSE {fa:.4} m above raw {ra:.4} m");
        assert!(fo < ro, "{label} seed {seed}: occluded filtered RMSE {fo:.4} m not below raw {ro:.4} m");
        for (k, p) in pairs.iter().enumerate() {
            let (f, r, _) = p.rmse(None);
            assert!(f <= 1.5 * r, "{label} seed {seed}: pair {k} filtered {f:.3} m vs raw {r:.3} m");
        }
        // The body filter on the same stream: every pair at most its raw ranges' error,
        // and all together well below the pair filters.
        let body = fuse(r.sim.clone(), PipelineConfig { body_filter: Some(Default::default()), body_height_m: 1.75, ..PipelineConfig::default() });
        let body_pairs = pair_errors(&body, 0.0);
        let (fb, rb, _) = pooled(&body_pairs).rmse(None);
        println!("  body filter: pooled {fb:.4} m (pair filters {fa:.4}, raw {rb:.4})");
        assert!(fb <= 0.9 * fa, "{label} seed {seed}: body filter {fb:.4} m, pair filters {fa:.4} m");
        for (k, p) in body_pairs.iter().enumerate() {
            let (f, r, _) = p.rmse(None);
            assert!(f <= r, "{label} seed {seed}: body filter pair {k} {f:.3} m vs raw {r:.3} m");
        }
    }
}

/// CMU 07_01 (cgspeed BVH, 120 fps, a 2.5 s walk): the clip of the original findings.
#[test]
fn cmu_walk_07_01() {
    let m = import_clip("cmu-bvh.tar.xz", "cmu-bvh/subjects/07/07_01.bvh");
    acceptance(&m, "CMU 07_01");
}

/// Bandai Namco dataset-2 (training split) normal walk: 9 s at 30 fps.
#[test]
fn bandai_walk_normal_001() {
    let m = import_clip("bandai-namco.tar.xz", "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh");
    acceptance(&m, "Bandai walk_normal_001");
}

/// Diagnostic run on any clip: `UIP_CLIP=/path/to.bvh cargo test -p uip-fusion --test
/// realistic diagnose -- --ignored --nocapture`.
#[test]
#[ignore]
fn diagnose() {
    let path = std::env::var("UIP_CLIP").expect("UIP_CLIP");
    let seed: u64 = std::env::var("UIP_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let skip: f64 = std::env::var("UIP_SKIP").ok().and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let m = import_file(std::path::Path::new(&path));
    println!("{path}: {} frames", m.frames());
    let nf = run(&m, 1.75, &SimConfig::noise_free(), PipelineConfig::default(), seed);
    report("noise-free", &nf, skip);
    error_profile(&nf, skip);
    lag_scan(&nf, skip);
    let r = run(&m, 1.75, &SimConfig::default(), PipelineConfig::default(), seed);
    report("default", &r, skip);
    error_profile(&r, skip);
    if std::env::var("UIP_ORACLE").is_ok() {
        use uip_fusion::pair_ekf::PairEkfConfig;
        let cfg = |f: &dyn Fn(&mut PairEkfConfig)| {
            let mut c = PairEkfConfig::default();
            c.gravity_world_mps2 = glam::DVec3::new(0.0, -9.81, 0.0);
            f(&mut c);
            c
        };
        let mut z_up = PairEkfConfig::default();
        z_up.gravity_world_mps2 = glam::DVec3::new(0.0, 0.0, -9.81);
        let configs: Vec<(&str, PairEkfConfig)> = vec![
            ("default z-up g", z_up),
            ("default y-up g", cfg(&|_| {})),
            ("no vel prior", cfg(&|c| c.velocity_prior_std_mps = None)),
            ("no cap", cfg(&|c| c.max_tangential_std_ratio = None)),
            ("no prior, no cap", cfg(&|c| { c.velocity_prior_std_mps = None; c.max_tangential_std_ratio = None })),
            ("paper 6-state", cfg(&|c| { c.velocity_prior_std_mps = None; c.max_tangential_std_ratio = None; c.acceleration_bias = None })),
        ];
        for (label, cfg) in configs {
            for acc in [OracleAcc::Truth, OracleAcc::Pipeline] {
                for noisy in [false, true] {
                    let r0 = &r;
                    let ((fa, ra), (fo, ro)) = oracle_ekf(r0, cfg, acc, noisy, skip);
                    println!("oracle {label:>16} acc {acc:?} noisy {noisy}: all {fa:.4}/{ra:.4} occl {fo:.4}/{ro:.4}");
                }
            }
        }
    }
    if std::env::var("UIP_ABLATE").is_ok() {
        let with = |f: &dyn Fn(&mut SimConfig)| {
            let mut c = SimConfig::default();
            f(&mut c);
            c
        };
        let variants: Vec<(&str, SimConfig)> = vec![
            ("no gyro bias", with(&|c| { c.gyro_bias_sigma_rad_s = 0.0; c.gyro_bias_walk_rad_s_sqrt_s = 0.0 })),
            ("no accel bias", with(&|c| { c.accel_bias_sigma_mps2 = 0.0; c.accel_bias_walk_mps2_sqrt_s = 0.0 })),
            ("no strap error", with(&|c| { c.mount_position_sigma_m = 0.0; c.mount_rotation_sigma_rad = 0.0 })),
            ("no uwb frame loss", with(&|c| { c.uwb_rx_loss_los = 0.0; c.uwb_rx_loss_nlos = 0.0 })),
            ("no white noise", with(&|c| { c.gyro_noise_density_rad_s_sqrt_hz = 0.0; c.accel_noise_density_mps2_sqrt_hz = 0.0 })),
        ];
        let d = SimConfig::default();
        let only = |f: &dyn Fn(&mut SimConfig)| {
            let mut c = SimConfig::noise_free();
            f(&mut c);
            c
        };
        let variants2: Vec<(&str, SimConfig)> = vec![
            ("only gyro bias", only(&|c| { c.gyro_bias_sigma_rad_s = d.gyro_bias_sigma_rad_s; c.gyro_bias_walk_rad_s_sqrt_s = d.gyro_bias_walk_rad_s_sqrt_s })),
            ("only accel bias", only(&|c| { c.accel_bias_sigma_mps2 = d.accel_bias_sigma_mps2; c.accel_bias_walk_mps2_sqrt_s = d.accel_bias_walk_mps2_sqrt_s })),
            ("only strap pos", only(&|c| c.mount_position_sigma_m = d.mount_position_sigma_m)),
            ("only strap rot", only(&|c| c.mount_rotation_sigma_rad = d.mount_rotation_sigma_rad)),
            ("only white noise", only(&|c| { c.gyro_noise_density_rad_s_sqrt_hz = d.gyro_noise_density_rad_s_sqrt_hz; c.accel_noise_density_mps2_sqrt_hz = d.accel_noise_density_mps2_sqrt_hz })),
            ("only clocks+jitter", only(&|c| { c.clock_drift_ppm_max = d.clock_drift_ppm_max; c.imu_timestamp_jitter_s = d.imu_timestamp_jitter_s })),
        ];
        for (label, c) in variants.into_iter().chain(variants2) {
            let r = run(&m, 1.75, &c, PipelineConfig::default(), seed);
            summary(label, &r, skip);
        }
    }
}

/// Summary over clips × seeds: `UIP_CLIPS=a.bvh,b.bvh UIP_SEEDS=1,2,3 cargo test -p
/// uip-fusion --test realistic sweep -- --ignored --nocapture`.
#[test]
#[ignore]
fn sweep() {
    let clips = std::env::var("UIP_CLIPS").expect("UIP_CLIPS");
    let seeds: Vec<u64> = std::env::var("UIP_SEEDS").unwrap_or_else(|_| "1,2,3".into()).split(',').map(|s| s.parse().unwrap()).collect();
    for path in clips.split(',') {
        let m = import_file(std::path::Path::new(path));
        for &seed in &seeds {
            let r = run(&m, 1.75, &SimConfig::default(), PipelineConfig::default(), seed);
            let name = std::path::Path::new(path).file_stem().unwrap().to_string_lossy().to_string();
            summary(&format!("{name} s{seed}"), &r, 0.0);
        }
    }
}

/// Strap rotation errors only, per seed: orientation error per node vs the drawn
/// strap error and its part about the vertical at the T-pose.
#[test]
#[ignore]
fn strap() {
    let path = std::env::var("UIP_CLIP").expect("UIP_CLIP");
    let m = import_file(std::path::Path::new(&path));
    for seed in 1..=6u64 {
        let mut c = SimConfig::noise_free();
        c.mount_rotation_sigma_rad = SimConfig::default().mount_rotation_sigma_rad;
        let r = run(&m, 1.75, &c, PipelineConfig::default(), seed);
        let ne = node_errors(&r, 0.0);
        let info: Vec<String> = (0..6)
            .map(|n| {
                let nt = &r.sim.truth.nodes[n];
                // Strap error expressed in the world at the T-pose: vertical part.
                let seg_to_world = r.sim.truth.frames[0].sensor_to_world[n] * nt.mount.sensor_to_segment.inverse();
                let err_world = seg_to_world * nt.mount.sensor_to_segment * nt.mount.rotation_error * (seg_to_world * nt.mount.sensor_to_segment).inverse();
                let (axis, ang) = err_world.to_axis_angle();
                format!("{}: {:.1} (strap {:.1}, vertical {:.1})", NAMES[n], rms(&ne[n].ori_deg), ang.to_degrees(), (axis.y * ang).to_degrees())
            })
            .collect();
        println!("seed {seed}: {}", info.join(" | "));
    }
}

/// EKF settings over clips × seeds, one simulation each: `UIP_CLIPS=... cargo test -p
/// uip-fusion --test realistic ekf_sweep -- --ignored --nocapture`.
#[test]
#[ignore]
fn ekf_sweep() {
    let clips = std::env::var("UIP_CLIPS").expect("UIP_CLIPS");
    let seeds: Vec<u64> = std::env::var("UIP_SEEDS").unwrap_or_else(|_| "1,2,3".into()).split(',').map(|s| s.parse().unwrap()).collect();
    let mut sims = Vec::new();
    for path in clips.split(',') {
        let m = import_file(std::path::Path::new(path));
        for &seed in &seeds {
            sims.push(simulate(&m, 1.75, &SimConfig::default(), seed));
        }
    }
    let configs = ekf_variants();
    for (label, ekf) in configs {
        let mut floors = Vec::new();
        let mut worst_pair = Vec::new();
        let mut ratios = Vec::new();
        let mut occl = Vec::new();
        let (mut f_all, mut r_all) = (Vec::new(), Vec::new());
        for sim in &sims {
            let r = fuse(sim.clone(), PipelineConfig { ekf, ..PipelineConfig::default() });
            let all = pooled(&pair_errors(&r, 0.0));
            let (fa, ra, _) = all.rmse(None);
            let (fo, ro, _) = all.rmse(Some(true));
            ratios.push(fa / ra);
            let pe = pair_errors(&r, 0.0);
            worst_pair.push(pe.iter().map(|p| { let (f, r, _) = p.rmse(None); f / r }).fold(0.0, f64::max));
            floors.push(nlos_bias_floor(&r, 0.0));
            occl.push(fo / ro);
            f_all.push(fa);
            r_all.push(ra);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        println!(
            "{label:>40}: filt/raw mean {:.3} worst {:.3} | occluded mean {:.3} worst {:.3} | rmse mean {:.4} vs raw {:.4}, NLOS bias floor {:.4}, worst pair ratio mean {:.2} max {:.2}",
            mean(&ratios), worst(&ratios), mean(&occl), worst(&occl), mean(&f_all), mean(&r_all), mean(&floors), mean(&worst_pair), worst(&worst_pair)
        );
    }
}

type EkfVariant = (String, uip_fusion::pair_ekf::PairEkfConfig);

/// The default EKF settings changed by `f`.
fn cfg(f: &dyn Fn(&mut uip_fusion::pair_ekf::PairEkfConfig)) -> uip_fusion::pair_ekf::PairEkfConfig {
    let mut c = uip_fusion::pair_ekf::PairEkfConfig::default();
    f(&mut c);
    c
}

/// The settings `ekf_sweep` compares (edit while tuning).
fn ekf_variants() -> Vec<EkfVariant> {
    let mut v = vec![("default".to_string(), cfg(&|_| {}))];
    v.push(("no acceleration bias".into(), cfg(&|c| c.acceleration_bias = None)));
    for (initial, walk) in [(0.1, 0.01), (0.1, 0.05), (0.2, 0.02)] {
        v.push((format!("acceleration bias {initial} m/s2, walk {walk}"), cfg(&|c| {
            c.acceleration_bias = Some(uip_fusion::pair_ekf::BiasModel { initial_std_mps2: initial, random_walk_mps2_per_sqrt_s: walk });
        })));
    }
    for deg in [1.0f64, 2.5, 4.0] {
        v.push((format!("no acceleration bias, orientation std {deg} deg"), cfg(&|c| {
            c.acceleration_bias = None;
            c.noise_i.orientation_std_rad = deg.to_radians();
            c.noise_j.orientation_std_rad = deg.to_radians();
        })));
    }
    for acc in [0.3, 1.0, 1.5] {
        v.push((format!("no acceleration bias, acc std {acc}"), cfg(&|c| {
            c.acceleration_bias = None;
            c.noise_i.acc_std_mps2 = acc;
            c.noise_j.acc_std_mps2 = acc;
        })));
    }
    for cap in [0.1, 0.15, 0.3] {
        v.push((format!("no acceleration bias, tangential cap {cap}"), cfg(&|c| { c.acceleration_bias = None; c.max_tangential_std_ratio = Some(cap); })));
    }
    for prior in [0.8, 1.2, 1.5] {
        v.push((format!("no acceleration bias, velocity prior {prior}"), cfg(&|c| { c.acceleration_bias = None; c.velocity_prior_std_mps = Some(prior); })));
    }
    v.push(("no acceleration bias, range rate".into(), cfg(&|c| { c.acceleration_bias = None; c.range_rate_from_differences = true; })));
    for prior in [0.7, 1.5] {
        v.push((format!("velocity prior {prior} m/s"), cfg(&|c| c.velocity_prior_std_mps = Some(prior))));
    }
    v.push(("no velocity prior".into(), cfg(&|c| c.velocity_prior_std_mps = None)));
    v.push(("no tangential cap".into(), cfg(&|c| c.max_tangential_std_ratio = None)));
    v.push(("no disagreement test".into(), cfg(&|c| c.disagreement = None)));
    v.push((
        "paper 6-state".into(),
        cfg(&|c| {
            c.disagreement = None;
            c.velocity_prior_std_mps = None;
            c.max_tangential_std_ratio = None;
            c.acceleration_bias = None;
        }),
    ));
    v
}

/// The whole-body EKF against the 15 pair filters, outside the pipeline on the same
/// time line, accelerations and range draws (`common::oracle_body`, `oracle_ekf`):
/// `UIP_CLIPS=a.bvh,b.bvh [UIP_SEEDS=1,2] cargo test --release -p uip-fusion --test
/// realistic -- --ignored body_vs_pair --nocapture`. Prints the pooled RMSE per run and
/// its mean: through the pipeline with each filter, then outside it with the pipeline's
/// accelerations and the true ones.
#[test]
#[ignore]
fn body_vs_pair() {
    use uip_fusion::body_ekf::BodyEkfConfig;
    let clips = std::env::var("UIP_CLIPS").expect("UIP_CLIPS");
    let seeds: Vec<u64> = std::env::var("UIP_SEEDS").unwrap_or_else(|_| "1,2".into()).split(',').map(|s| s.parse().unwrap()).collect();
    let mut runs = Vec::new();
    for path in clips.split(',') {
        let m = import_file(std::path::Path::new(path));
        for &seed in &seeds {
            runs.push(run(&m, 1.75, &SimConfig::default(), PipelineConfig::default(), seed));
        }
    }
    let line = |label: &str, v: Vec<(f64, f64)>| {
        let mean = |f: fn(&(f64, f64)) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
        let per: Vec<String> = v.iter().map(|x| format!("{:.4}", x.0)).collect();
        println!("{label:>44}: {:.4} (raw {:.4}) per run {}", mean(|x| x.0), mean(|x| x.1), per.join(" "));
    };
    // Through the pipeline itself: ranges 40-90 ms late and replayed into place, link
    // quality for line of sight, the calibration's heading.
    let pooled_rmse = |r: &Run| {
        let (f, raw, _) = pooled(&pair_errors(r, 0.0)).rmse(None);
        (f, raw)
    };
    line("pipeline, pair EKFs", runs.iter().map(pooled_rmse).collect());
    let body = PipelineConfig { body_filter: Some(BodyEkfConfig::default()), body_height_m: 1.75, ..PipelineConfig::default() };
    line("pipeline, body EKF", runs.iter().map(|r| pooled_rmse(&fuse(r.sim.clone(), body.clone()))).collect());
    // What each costs: the whole pipeline (decode, VQF, ranging, filters) over every run.
    let pairs = PipelineConfig { body_height_m: 1.75, ..PipelineConfig::default() };
    for (label, config) in [("pair EKFs", pairs), ("body EKF", body.clone())] {
        let t0 = std::time::Instant::now();
        let frames: usize = runs.iter().map(|r| fuse(r.sim.clone(), config.clone()).frames.len()).sum();
        let s = t0.elapsed().as_secs_f64();
        println!("{label:>44}: pipeline {:.1} µs per frame ({frames} frames, release build)", 1e6 * s / frames as f64);
    }
    let pair = cfg(&|c| c.gravity_world_mps2 = glam::DVec3::new(0.0, -9.81, 0.0));
    for acc in [OracleAcc::Pipeline, OracleAcc::Truth] {
        line(&format!("pair EKFs, {acc:?} acc"), runs.iter().map(|r| oracle_ekf(r, pair, acc, true, 0.0).0).collect());
        let mut variants = vec![("body EKF".to_string(), BodyEkfConfig::default())];
        for a in [0.65, 1.5] {
            variants.push((format!("body EKF, acc std {a}"), BodyEkfConfig { acc_std_mps2: a, ..BodyEkfConfig::default() }));
        }
        for prior in [None, Some(2.0)] {
            variants.push((format!("body EKF, velocity prior {prior:?}"), BodyEkfConfig { velocity_prior_std_mps: prior, ..BodyEkfConfig::default() }));
        }
        for (label, c) in variants {
            line(&format!("{label}, {acc:?} acc"), runs.iter().map(|r| oracle_body(r, c, acc, 0.0)).collect());
        }
    }
}

/// Time series of one pair: `UIP_CLIP=... UIP_SEED=2 UIP_PAIR=6 cargo test ... pair_trace`.
#[test]
#[ignore]
fn pair_trace() {
    let path = std::env::var("UIP_CLIP").expect("UIP_CLIP");
    let seed: u64 = std::env::var("UIP_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let k: usize = std::env::var("UIP_PAIR").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let m = import_file(std::path::Path::new(&path));
    let r = run(&m, 1.75, &SimConfig::default(), PipelineConfig::default(), seed);
    let pair = uip_proto::Pair::from_index(k).unwrap();
    let lat = 0.5 * (r.latency_s[pair.a().index()] + r.latency_s[pair.b().index()]);
    for f in r.frames.iter().step_by(3) {
        let Some((truth, c)) = r.pair_truth(pair, f.time_s - lat) else { continue };
        println!("{:6.3} truth {:.3} filtered {:+.3} raw {:+.3} occl {:.2} var {:.4}", f.time_s, truth, f.distance_m[k] - truth, f.raw_distance_m[k] - truth, c, f.distance_var_m2[k]);
    }
}
