//! Simulator → pipeline harness for the realistic tests: a real clip from the shared
//! mocap archives, simulated by `uip-sim`, fused by [`Pipeline`] exactly as a live
//! stream, and every output compared with the simulator's truth at the right instant.
//!
//! Time alignment. The pipeline puts each node's samples on the host clock with a
//! minimum-delay estimator, so a node's samples carry its *minimum link latency*
//! (FIFO read, gateway forwarding, BLE): `host = true + latency`. The harness measures
//! that latency per node from the clock offset the pipeline uses and the simulator's
//! true clocks, and evaluates the truth at `frame time − latency` by interpolating the
//! truth IMU samples (100 Hz: slerp for orientations, linear for accelerations) and
//! the truth frames (distances).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DQuat, DVec3};
use uip_fusion::pipeline::{CalibrationStep, Frame, Pipeline, PipelineConfig};
use uip_proto::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};
use uip_sim::{SimConfig, Simulation};

/// `<repo>/../shared/data/mocap`.
pub fn mocap_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../../shared/data/mocap")
}

/// Imports one BVH member of a mocap archive (extracted with the system `tar` into a
/// temporary directory).
pub fn import_clip(archive: &str, member: &str) -> uip_motion::Motion {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = mocap_dir().join(archive);
    assert!(path.exists(), "mocap archive missing: {}", path.display());
    let out = Command::new("tar").arg("-xJf").arg(&path).arg("-C").arg(dir.path()).arg(member).output().expect("run tar");
    assert!(out.status.success(), "tar failed: {}", String::from_utf8_lossy(&out.stderr));
    uip_motion::import_bvh_file(&dir.path().join(member)).expect("import")
}

/// Imports a BVH file from disk.
pub fn import_file(path: &Path) -> uip_motion::Motion {
    uip_motion::import_bvh_file(path).expect("import")
}

/// One simulated session fused by the pipeline.
#[derive(Clone)]
pub struct Run {
    pub sim: Simulation,
    pub frames: Vec<Frame>,
    /// Minimum link latency per node folded into its clock map, s (`host − true`).
    pub latency_s: [f64; SENSOR_COUNT],
    /// Heading of the T-pose in the truth world: the pipeline's world is the truth
    /// world turned by its inverse (calibration makes the T-posed body face +z).
    pub tpose_heading: DQuat,
}

/// Simulates `motion` on the canonical body scaled to `height_m`.
pub fn simulate(motion: &uip_motion::Motion, height_m: f64, config: &SimConfig, seed: u64) -> Simulation {
    let body = uip_body::Body::canonical().unwrap().scaled_to_height(height_m).unwrap();
    let poses: Vec<_> = (0..motion.frames()).map(|k| motion.pose(k).unwrap()).collect();
    uip_sim::simulate(&body, &poses, f64::from(motion.fps), config, seed).expect("simulate")
}

/// Simulates `motion` on a body of `height_m` and runs the pipeline on the stream,
/// calibrating (still, then T-pose) on the still prefix as a user would.
pub fn run(motion: &uip_motion::Motion, height_m: f64, config: &SimConfig, pipeline: PipelineConfig, seed: u64) -> Run {
    fuse(simulate(motion, height_m, config, seed), PipelineConfig { body_height_m: height_m, ..pipeline })
}

/// Runs the pipeline on a simulated stream (see [`run`]).
pub fn fuse(sim: Simulation, pipeline: PipelineConfig) -> Run {
    let still_s = sim.truth.prefix.still_s;
    assert!(still_s >= 2.0, "the harness needs a still prefix");
    let mut p = Pipeline::new(pipeline).unwrap();
    let mut frames = Vec::new();
    let mut calibrated = false;
    for n in &sim.notifications {
        p.push_bytes(&n.bytes, n.host_time_s);
        p.poll(n.host_time_s);
        if calibrate_after_still(&mut p, n.host_time_s, still_s, &mut calibrated) {
            continue;
        }
        frames.extend(p.take_frames());
    }
    let latency_s = SensorId::ALL.map(|id| {
        let truth = &sim.truth.imu[id.index()];
        let offset = p.clock_offset_s(id).expect("clock offset");
        // Node clock without wrap (uptimes are below the u32 µs wrap of 71 min).
        let lat: Vec<f64> = truth.iter().map(|s| f64::from(s.node_time_us) * 1e-6 + offset - s.time_s).collect();
        median(lat)
    });
    let pelvis = SensorId::Pelvis.index();
    let tpose_heading = sim.truth.frames[0].sensor_to_world[pelvis] * sim.truth.nodes[pelvis].mount.sensor_to_segment.inverse();
    Run { sim, frames, latency_s, tpose_heading }
}

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Truth of one node at true time `t`, from its IMU samples.
pub struct NodeTruthAt {
    /// Segment to world (truth world).
    pub segment_to_world: DQuat,
    /// Free acceleration of the mount point, world, m/s².
    pub free_acc_world: DVec3,
    /// Angular rate magnitude, rad/s.
    pub rate_rad_s: f64,
}

impl Run {
    /// Truth of node `n` at true time `t` (interpolated between its IMU samples).
    pub fn node_truth(&self, n: usize, t: f64) -> Option<NodeTruthAt> {
        let s = &self.sim.truth.imu[n];
        let k = s.partition_point(|x| x.time_s <= t);
        if k == 0 || k >= s.len() {
            return None;
        }
        let (a, b) = (&s[k - 1], &s[k]);
        let w = (t - a.time_s) / (b.time_s - a.time_s);
        let g = DVec3::new(0.0, -9.81, 0.0);
        let q = a.sensor_to_world.slerp(b.sensor_to_world, w);
        let free = |x: &uip_sim::ImuSampleTruth| x.sensor_to_world * x.specific_force_sensor_mps2 + g;
        let mount = self.sim.truth.nodes[n].mount.sensor_to_segment;
        Some(NodeTruthAt {
            segment_to_world: (q * mount.inverse()).normalize(),
            free_acc_world: free(a).lerp(free(b), w),
            rate_rad_s: a.angular_rate_sensor_rad_s.lerp(b.angular_rate_sensor_rad_s, w).length(),
        })
    }

    /// True distance and occluded fraction of `pair` at true time `t` (linear between
    /// truth frames; occlusion of the nearest frame).
    pub fn pair_truth(&self, pair: Pair, t: f64) -> Option<(f64, f64)> {
        let fr = &self.sim.truth.frames;
        let u = t * self.sim.truth.fps;
        if u < 0.0 || u >= (fr.len() - 1) as f64 {
            return None;
        }
        let i = u.floor() as usize;
        let w = u - i as f64;
        let k = pair.index();
        let d = fr[i].distance_m[k] * (1.0 - w) + fr[i + 1].distance_m[k] * w;
        let c = fr[if w < 0.5 { i } else { i + 1 }].occluded_fraction[k];
        Some((d, c))
    }

    /// Frames inside the clip (after the prefix), with `skip_s` more left out.
    pub fn clip_frames(&self, skip_s: f64) -> impl Iterator<Item = &Frame> {
        let start = self.sim.truth.prefix.duration_s + skip_s;
        self.frames.iter().filter(move |f| f.time_s >= start)
    }
}

/// Errors of one node.
#[derive(Debug, Default, Clone)]
pub struct NodeErrors {
    /// Segment orientation error per frame, degrees.
    pub ori_deg: Vec<f64>,
    /// Free acceleration error magnitude per frame, m/s².
    pub acc_err: Vec<f64>,
    /// True free acceleration magnitude per frame, m/s².
    pub acc_true: Vec<f64>,
    /// True angular rate per frame, deg/s.
    pub rate_dps: Vec<f64>,
}

/// Orientation and acceleration errors per node over the clip frames.
pub fn node_errors(run: &Run, skip_s: f64) -> [NodeErrors; SENSOR_COUNT] {
    let align = run.tpose_heading.inverse();
    // Diagnostics only: evaluate with another alignment (UIP_SHIFT_MS more, or a fixed
    // latency as a naive script would use).
    let shift = std::env::var("UIP_SHIFT_MS").ok().and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0) * 1e-3;
    let fixed = std::env::var("UIP_FIXED_LATENCY_MS").ok().and_then(|v| v.parse::<f64>().ok()).map(|ms| ms * 1e-3);
    let mut out: [NodeErrors; SENSOR_COUNT] = Default::default();
    for f in run.clip_frames(skip_s) {
        for (n, e) in out.iter_mut().enumerate() {
            let latency = fixed.unwrap_or(run.latency_s[n]);
            let Some(t) = run.node_truth(n, f.time_s - latency + shift) else { continue };
            let seg = (align * t.segment_to_world).normalize();
            e.ori_deg.push(f.ori_world[n].angle_between(seg).to_degrees());
            let acc = align * t.free_acc_world;
            e.acc_err.push((f.acc_world[n] - acc).length());
            e.acc_true.push(acc.length());
            e.rate_dps.push(t.rate_rad_s.to_degrees());
        }
    }
    out
}

/// Distance errors of one pair.
#[derive(Debug, Default, Clone)]
pub struct PairErrors {
    /// (filtered − true, raw − true, occluded) per frame.
    pub samples: Vec<(f64, f64, bool)>,
}

impl PairErrors {
    pub fn rmse(&self, occluded: Option<bool>) -> (f64, f64, usize) {
        let s: Vec<_> = self.samples.iter().filter(|x| occluded.is_none_or(|o| x.2 == o)).collect();
        let f: Vec<f64> = s.iter().map(|x| x.0).collect();
        let r: Vec<f64> = s.iter().map(|x| x.1).collect();
        (rms(&f), rms(&r), s.len())
    }
}

/// Filtered and raw distance errors per pair over the clip frames (truth at the frame
/// time minus the pair's mean latency; occluded: fraction ≥ 0.2, paper Eq. 11).
pub fn pair_errors(run: &Run, skip_s: f64) -> [PairErrors; PAIR_COUNT] {
    let mut out: [PairErrors; PAIR_COUNT] = Default::default();
    for (k, filtered, raw, occluded) in distance_errors(run, skip_s, 0.0) {
        out[k].samples.push((filtered, raw, occluded >= 0.2));
    }
    out
}

/// `(pair index, filtered error, raw error, occluded fraction)` of every finite pair
/// distance over the clip frames, against the truth at the frame time minus the pair's
/// mean latency and `lag_s`.
fn distance_errors(run: &Run, skip_s: f64, lag_s: f64) -> impl Iterator<Item = (usize, f64, f64, f64)> + '_ {
    run.clip_frames(skip_s).flat_map(move |f| {
        Pair::all().filter_map(move |pair| {
            let k = pair.index();
            let (d, r) = (f.distance_m[k], f.raw_distance_m[k]);
            if !(d.is_finite() && r.is_finite()) {
                return None;
            }
            let lat = 0.5 * (run.latency_s[pair.a().index()] + run.latency_s[pair.b().index()]);
            let (truth, occluded) = run.pair_truth(pair, f.time_s - lat - lag_s)?;
            Some((k, d - truth, r - truth, occluded))
        })
    })
}

/// All pairs' samples together.
pub fn pooled(p: &[PairErrors; PAIR_COUNT]) -> PairErrors {
    PairErrors { samples: p.iter().flat_map(|x| x.samples.iter().copied()).collect() }
}

pub const NAMES: [&str; SENSOR_COUNT] = ["lw", "rw", "lk", "rk", "head", "pelvis"];

/// Prints everything measured (for the record and for tuning).
pub fn report(label: &str, run: &Run, skip_s: f64) {
    println!("== {label}: {} frames evaluated, latency ms {:?}", run.clip_frames(skip_s).count(), run.latency_s.map(|l| (l * 1e4).round() / 10.0));
    let ne = node_errors(run, skip_s);
    for (n, e) in ne.iter().enumerate() {
        let split = |lo: f64, hi: f64| {
            let v: Vec<f64> = e.ori_deg.iter().zip(&e.rate_dps).filter(|(_, r)| (lo..hi).contains(*r)).map(|(o, _)| *o).collect();
            (rms(&v), v.len())
        };
        let accs = |lo: f64, hi: f64| {
            let v: Vec<f64> = e.acc_err.iter().zip(&e.acc_true).filter(|(_, a)| (lo..hi).contains(*a)).map(|(x, _)| *x).collect();
            (rms(&v), v.len())
        };
        println!(
            "{:6} ori rms {:5.2} p95 {:5.2} max {:6.2} deg | by rate <30/30-150/>150 dps: {:?} {:?} {:?} | acc err rms {:5.2} (true rms {:5.2}) by |a| <2/2-8/>8: {:?} {:?} {:?} | true rate rms {:4.0} max {:4.0} dps",
            NAMES[n],
            rms(&e.ori_deg),
            quantile(e.ori_deg.clone(), 0.95),
            quantile(e.ori_deg.clone(), 1.0),
            split(0.0, 30.0),
            split(30.0, 150.0),
            split(150.0, 1e9),
            rms(&e.acc_err),
            rms(&e.acc_true),
            accs(0.0, 2.0),
            accs(2.0, 8.0),
            accs(8.0, 1e9),
            rms(&e.rate_dps),
            quantile(e.rate_dps.clone(), 1.0)
        );
    }
    let pe = pair_errors(run, skip_s);
    for pair in Pair::all() {
        let e = &pe[pair.index()];
        let (fa, ra, na) = e.rmse(None);
        let (fo, ro, no) = e.rmse(Some(true));
        println!(
            "{:>6}-{:<6} filtered/raw rmse all {:.3}/{:.3} ({na}) occluded {:.3}/{:.3} ({no})",
            NAMES[pair.a().index()],
            NAMES[pair.b().index()],
            fa,
            ra,
            fo,
            ro
        );
    }
    let all = pooled(&pe);
    let (fa, ra, na) = all.rmse(None);
    let (fl, rl, nl) = all.rmse(Some(false));
    let (fo, ro, no) = all.rmse(Some(true));
    println!("pooled filtered/raw rmse: all {fa:.4}/{ra:.4} ({na}), LOS {fl:.4}/{rl:.4} ({nl}), occluded {fo:.4}/{ro:.4} ({no})");
}

/// One line: orientation RMS per node and pooled distance RMSE.
pub fn summary(label: &str, run: &Run, skip_s: f64) {
    let ne = node_errors(run, skip_s);
    let ori: Vec<String> = ne.iter().map(|e| format!("{:.1}", rms(&e.ori_deg))).collect();
    let acc: Vec<String> = ne.iter().map(|e| format!("{:.2}", rms(&e.acc_err))).collect();
    let all = pooled(&pair_errors(run, skip_s));
    let (fa, ra, _) = all.rmse(None);
    let (fo, ro, _) = all.rmse(Some(true));
    println!("{label:>24}: ori deg {} | acc err {} | dist filt/raw all {fa:.3}/{ra:.3} occl {fo:.3}/{ro:.3}", ori.join(" "), acc.join(" "));
}

/// Orientation error RMS per second of the clip, per node (to see transients).
pub fn error_profile(run: &Run, skip_s: f64) {
    let ne = node_errors(run, skip_s);
    let per_s = run.sim.truth.fps as usize;
    for (n, e) in ne.iter().enumerate() {
        let v: Vec<String> = e.ori_deg.chunks(per_s).map(|c| format!("{:.1}", rms(c))).collect();
        println!("{:6} ori per s: {}", NAMES[n], v.join(" "));
    }
}

/// Pooled raw and filtered distance RMSE against the truth delayed by `lag_s` more
/// than the pair latency (to find the effective delay of each).
pub fn lag_scan(run: &Run, skip_s: f64) {
    for lag_ms in [-20.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0] {
        let (fe, re): (Vec<f64>, Vec<f64>) =
            distance_errors(run, skip_s, lag_ms * 1e-3).map(|(_, filtered, raw, _)| (filtered, raw)).unzip();
        println!("lag {lag_ms:5.0} ms: filtered {:.4} raw {:.4}", rms(&fe), rms(&re));
    }
}

/// Where the oracle filter's accelerations come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OracleAcc {
    /// The simulator's true free accelerations at the frame times.
    Truth,
    /// The pipeline's frame accelerations (turned back into the truth world).
    Pipeline,
}

/// Every node's gravity-free world acceleration at truth frame `fr`, in the truth world:
/// the simulator's, or the pipeline's frame at that instant (its latency added, turned
/// back by the T-pose heading; the simulator's before the pipeline has one).
pub fn oracle_accelerations(run: &Run, acc: OracleAcc, fr: &uip_sim::FrameTruth) -> [DVec3; SENSOR_COUNT] {
    core::array::from_fn(|n| {
        let truth = fr.free_accel_world_mps2[n];
        if acc == OracleAcc::Truth {
            return truth;
        }
        let host = fr.time_s + run.latency_s[n];
        let i = run.frames.partition_point(|f| f.time_s <= host);
        i.checked_sub(1).and_then(|i| run.frames.get(i)).map_or(truth, |f| run.tpose_heading * f.acc_world[n])
    })
}

/// Runs one [`uip_fusion::pair_ekf::PairEkf`] per pair outside the pipeline, on the
/// truth time line: predict at the 60 Hz truth frames, fuse every completed exchange at
/// the first frame at or after its time, with its true distance plus (if `noisy`) the
/// simulator's NLOS bias and a Gaussian draw of its σ. Returns pooled (filtered, raw)
/// RMSE for (all, occluded) frames of the clip.
pub fn oracle_ekf(run: &Run, config: uip_fusion::pair_ekf::PairEkfConfig, acc: OracleAcc, noisy: bool, skip_s: f64) -> ((f64, f64), (f64, f64)) {
    use rand::{RngExt, SeedableRng};
    use uip_fusion::pair_ekf::PairEkf;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let normal = rand_distr::Normal::new(0.0, 1.0).unwrap();
    let t = &run.sim.truth;
    let dt = 1.0 / t.fps;
    let start_k = t.prefix.frames;
    let mut filters: Vec<Option<PairEkf>> = (0..PAIR_COUNT).map(|_| None).collect();
    let mut raw = [f64::NAN; PAIR_COUNT];
    let mut ex = t.uwb.iter().filter(|e| e.complete).peekable();
    let (mut fe, mut re, mut fo, mut ro) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in 1..t.frames.len() {
        let fr = &t.frames[k];
        let time = fr.time_s;
        if k >= start_k.saturating_sub(60) {
            let a = oracle_accelerations(run, acc, fr);
            for pair in Pair::all() {
                if let Some(f) = filters[pair.index()].as_mut() {
                    f.predict(dt, a[pair.a().index()], a[pair.b().index()]).unwrap();
                }
            }
        }
        while let Some(e) = ex.peek() {
            if e.time_s > time {
                break;
            }
            let e = ex.next().unwrap();
            let mut d = e.distance_m;
            if noisy {
                let z: f64 = rng.sample(normal);
                d += e.bias_m + e.sigma_m * z;
            }
            let k_pair = e.pair.index();
            raw[k_pair] = d;
            let var = if e.nlos { 0.083f64.powi(2) } else { 0.051f64.powi(2) };
            match filters[k_pair].as_mut() {
                Some(f) => {
                    let _ = f.update_range(d, var);
                }
                None if k >= start_k.saturating_sub(60) => {
                    let p = &fr.position_world_m;
                    filters[k_pair] = PairEkf::new(p[e.pair.b().index()] - p[e.pair.a().index()], config).ok();
                }
                None => {}
            }
        }
        if time < t.prefix.duration_s + skip_s {
            continue;
        }
        for pair in Pair::all() {
            let kp = pair.index();
            let Some(f) = &filters[kp] else { continue };
            if !raw[kp].is_finite() {
                continue;
            }
            let truth = fr.distance_m[kp];
            let occl = fr.occluded_fraction[kp] >= 0.2;
            fe.push(f.distance_m() - truth);
            re.push(raw[kp] - truth);
            if occl {
                fo.push(f.distance_m() - truth);
                ro.push(raw[kp] - truth);
            }
        }
    }
    ((rms(&fe), rms(&re)), (rms(&fo), rms(&ro)))
}

/// [`oracle_ekf`] with one [`uip_fusion::body_ekf::BodyEkf`] for the whole body in place
/// of the 15 pair filters, on the same time line, accelerations and range draws; its
/// velocity prior once per ranging round. Returns pooled (filtered, raw) RMSE over all
/// pairs and frames.
pub fn oracle_body(run: &Run, config: uip_fusion::body_ekf::BodyEkfConfig, acc: OracleAcc, skip_s: f64) -> (f64, f64) {
    use rand::{RngExt, SeedableRng};
    use uip_fusion::body_ekf::BodyEkf;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let normal = rand_distr::Normal::new(0.0, 1.0).unwrap();
    let t = &run.sim.truth;
    let dt = 1.0 / t.fps;
    let start_k = t.prefix.frames;
    let pelvis = SensorId::Pelvis.index();
    let mut filter: Option<BodyEkf> = None;
    let mut raw = [f64::NAN; PAIR_COUNT];
    let mut ex = t.uwb.iter().filter(|e| e.complete).peekable();
    let (mut fe, mut re) = (Vec::new(), Vec::new());
    let mut last_round_s = f64::NEG_INFINITY;
    for k in 1..t.frames.len() {
        let fr = &t.frames[k];
        let time = fr.time_s;
        if k >= start_k.saturating_sub(60) {
            let a = oracle_accelerations(run, acc, fr);
            match filter.as_mut() {
                Some(f) => f.predict(dt, &a).unwrap(),
                None => {
                    let p = &fr.position_world_m;
                    filter = BodyEkf::new(&core::array::from_fn(|n| p[n] - p[pelvis]), config).ok();
                }
            }
        }
        while let Some(e) = ex.peek() {
            if e.time_s > time {
                break;
            }
            let e = ex.next().unwrap();
            let z: f64 = rng.sample(normal);
            let d = e.distance_m + e.bias_m + e.sigma_m * z;
            raw[e.pair.index()] = d;
            let var = if e.nlos { 0.083f64.powi(2) } else { 0.051f64.powi(2) };
            if let Some(f) = filter.as_mut() {
                let _ = f.update_range(e.pair, d, var);
                if e.time_s - last_round_s > 0.02 {
                    let _ = f.apply_velocity_prior();
                    last_round_s = e.time_s;
                }
            }
        }
        if time < t.prefix.duration_s + skip_s {
            continue;
        }
        let Some(f) = &filter else { continue };
        for pair in Pair::all() {
            let kp = pair.index();
            if raw[kp].is_finite() {
                fe.push(f.distance_m(pair) - fr.distance_m[kp]);
                re.push(raw[kp] - fr.distance_m[kp]);
            }
        }
    }
    (rms(&fe), rms(&re))
}

/// RMS over the evaluated frames of the NLOS bias of each pair's latest exchange: what
/// remains of the raw error once its noise is averaged away (a filter that trusts its
/// ranges cannot go below it).
pub fn nlos_bias_floor(run: &Run, skip_s: f64) -> f64 {
    let start = run.sim.truth.prefix.duration_s + skip_s;
    let mut latest = [0.0f64; PAIR_COUNT];
    let mut ex = run.sim.truth.uwb.iter().filter(|e| e.complete).peekable();
    let mut v = Vec::new();
    for fr in &run.sim.truth.frames {
        while let Some(e) = ex.peek() {
            if e.time_s > fr.time_s {
                break;
            }
            latest[e.pair.index()] = e.bias_m;
            ex.next();
        }
        if fr.time_s >= start {
            v.extend_from_slice(&latest);
        }
    }
    rms(&v)
}

/// The part of node `n`'s strap rotation error about the vertical at the T-pose,
/// degrees (signed): what a T-pose calibration cannot observe (`ARCHITECTURE.md`).
pub fn vertical_strap_error_deg(run: &Run, n: usize) -> f64 {
    let nt = &run.sim.truth.nodes[n];
    let sensor_to_world = run.sim.truth.frames[0].sensor_to_world[n];
    // The strap error is a rotation in the sensor frame; in the world at the T-pose:
    let err_world = sensor_to_world * nt.mount.rotation_error * sensor_to_world.inverse();
    let (axis, angle) = err_world.to_axis_angle();
    (axis.y * angle).to_degrees()
}

/// Runs the still and T-pose steps over the simulated still prefix once the stream is
/// past it (`still_s`), and drops the frames made before: true when it just did.
pub fn calibrate_after_still(p: &mut Pipeline, host_time_s: f64, still_s: f64, calibrated: &mut bool) -> bool {
    if *calibrated || host_time_s <= still_s {
        return false;
    }
    p.calibrate(CalibrationStep::Still, 0.5, still_s - 0.2).expect("still step");
    p.calibrate(CalibrationStep::TPose, 0.5, still_s - 0.2).expect("T-pose step");
    *calibrated = true;
    // Frames before the calibration are not evaluated.
    p.take_frames();
    true
}
