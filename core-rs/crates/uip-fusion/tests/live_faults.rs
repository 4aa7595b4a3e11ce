//! Live faults: a 15.5 s walk (Bandai dataset-2 `walk_elderly_004`, training split),
//! simulated with the default noise model over direct BLE links, then broken the way
//! radios, hosts and nodes break: loss bursts, duplicates, reordering, a node gone for
//! 0.3 / 1 / 5 s, every node gone for 5 s, the host clock jumping +10 s / +1 h, a node
//! clock stepping +5 s / -0.5 s, a node rebooting with and without a status packet.
//! Each fault runs with heading re-estimation on and off, and is compared with the
//! fault-free run.
//!
//! Prints the table of `docs/results/live-faults.md`:
//! `cargo test --release -p uip-fusion --test live_faults -- --nocapture`.

mod common;
use common::*;

use glam::DQuat;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use uip_fusion::pipeline::{Frame, Heading, Pipeline, PipelineConfig};
use uip_proto::{encode, Body, Packet, PacketIter, SensorId, MAX_PACKET_LEN, SENSOR_COUNT};
use uip_sim::{Notification, SimConfig, Simulation, Transport};

/// Host time (after the prefix) at which each fault starts, s: 5 s of walking first, so
/// the heading trackers have a trusted mean.
const FAULT_AT_S: f64 = 5.0;
/// The node the single-node faults hit.
const VICTIM: SensorId = SensorId::LeftWrist;
/// Orientation error averaged over the last second of the clip, degrees.
const END_WINDOW_S: f64 = 1.0;

#[derive(Clone, Copy, Debug)]
enum Fault {
    None,
    LossBursts,
    Duplicates,
    Reordering,
    NodeGone(f64),
    AllGone(f64),
    HostClock(f64),
    NodeClock(f64),
    Reboot { status: bool },
}

impl Fault {
    fn label(self) -> String {
        match self {
            Fault::None => "no fault".into(),
            Fault::LossBursts => "loss bursts (40-160 ms, about 10 % of the time)".into(),
            Fault::Duplicates => "duplicates (5 % of notifications twice)".into(),
            Fault::Reordering => "reordering (5 % of notifications swapped)".into(),
            Fault::NodeGone(s) => format!("left wrist gone {s} s"),
            Fault::AllGone(s) => format!("all nodes gone {s} s"),
            Fault::HostClock(s) if s >= 3600.0 => format!("host clock +{} h", s / 3600.0),
            Fault::HostClock(s) => format!("host clock +{s} s"),
            Fault::NodeClock(s) => format!("left wrist clock {s:+} s"),
            Fault::Reboot { status: true } => "left wrist reboot, with status".into(),
            Fault::Reboot { status: false } => "left wrist reboot, no status".into(),
        }
    }

    /// Seconds the fault lasts (0 for instantaneous ones).
    fn duration_s(self) -> f64 {
        match self {
            Fault::NodeGone(s) | Fault::AllGone(s) => s,
            Fault::Reboot { .. } => REBOOT_SILENCE_S,
            _ => 0.0,
        }
    }
}

/// A rebooting node is silent this long.
const REBOOT_SILENCE_S: f64 = 1.0;

/// Rewrites every packet of one notification.
fn rewrite(n: &Notification, f: &mut dyn FnMut(Packet<'_>) -> Option<Packet<'_>>) -> Option<Notification> {
    let mut bytes = Vec::new();
    for p in PacketIter::new(&n.bytes) {
        let p = p.expect("simulated packets decode");
        if let Some(q) = f(p) {
            let mut buf = [0u8; MAX_PACKET_LEN];
            let len = encode(&q, &mut buf).expect("re-encode");
            bytes.extend_from_slice(&buf[..len]);
        }
    }
    (!bytes.is_empty()).then(|| Notification { bytes, ..n.clone() })
}

/// The notifications as the host receives them under `fault`, and the host clock's
/// offset from true time at each (for the truth lookup).
fn inject(sim: &Simulation, fault: Fault) -> Vec<(Notification, f64)> {
    let t0 = sim.truth.prefix.duration_s + FAULT_AT_S;
    let t1 = t0 + fault.duration_s();
    let victim = |n: &Notification| n.link == VICTIM;
    // Seeded, so every run breaks the same notifications.
    let mut rng = StdRng::seed_from_u64(7);
    let mut out: Vec<(Notification, f64)> = Vec::new();
    let mut burst_until = [f64::NEG_INFINITY; SENSOR_COUNT];
    let mut held: Option<Notification> = None;
    let first_seq = first_seq_after(sim, t1);
    let boot_node_us = sim.truth.nodes[VICTIM.index()].clocks.node_us(t1) as i64;
    for n in &sim.notifications {
        let t = n.host_time_s;
        let after_prefix = t > sim.truth.prefix.duration_s;
        match fault {
            Fault::None => out.push((n.clone(), 0.0)),
            Fault::LossBursts => {
                // Bursts of 40-160 ms, about 10 % of the time, per link: within what the
                // pipeline bridges (MAX_BRIDGED_GAP_S).
                let k = n.link.index();
                // (At least 0.1 s apart: two bursts in a row would be one too long.)
                if t >= burst_until[k] + 0.1 && after_prefix && rng.random::<f64>() < 0.04 {
                    burst_until[k] = t + 0.04 + rng.random::<f64>() * 0.12;
                }
                if t >= burst_until[k] {
                    out.push((n.clone(), 0.0));
                }
            }
            Fault::Duplicates => {
                out.push((n.clone(), 0.0));
                if after_prefix && rng.random::<f64>() < 0.05 {
                    out.push((Notification { host_time_s: t + 0.005, ..n.clone() }, 0.0));
                }
            }
            Fault::Reordering => {
                if let Some(h) = held.take() {
                    // The held one arrives after this one, with this one's time.
                    out.push((n.clone(), 0.0));
                    out.push((Notification { host_time_s: t, ..h }, 0.0));
                } else if after_prefix && rng.random::<f64>() < 0.05 {
                    held = Some(n.clone());
                } else {
                    out.push((n.clone(), 0.0));
                }
            }
            Fault::NodeGone(_) => {
                if !(victim(n) && t >= t0 && t < t1) {
                    out.push((n.clone(), 0.0));
                }
            }
            Fault::AllGone(_) => {
                if !(t >= t0 && t < t1) {
                    out.push((n.clone(), 0.0));
                }
            }
            Fault::HostClock(jump) => {
                let shift = if t >= t0 { jump } else { 0.0 };
                out.push((Notification { host_time_s: t + shift, ..n.clone() }, shift));
            }
            Fault::NodeClock(step) => {
                if !(victim(n) && t >= t0) {
                    out.push((n.clone(), 0.0));
                    continue;
                }
                let step_us = (step * 1e6).round() as i64;
                let m = rewrite(n, &mut |mut p| {
                    match &mut p.body {
                        Body::Imu(b) => b.t0_us = (i64::from(b.t0_us) + step_us) as u32,
                        Body::Status(s) => s.uptime_ms = (i64::from(s.uptime_ms) + step_us / 1000) as u32,
                        _ => {}
                    }
                    Some(p)
                });
                out.extend(m.map(|m| (m, 0.0)));
            }
            Fault::Reboot { status } => {
                if !(victim(n) && t >= t0) {
                    out.push((n.clone(), 0.0));
                    continue;
                }
                if t < t1 {
                    continue; // booting
                }
                // The new boot: node clock and sequence numbers from zero.
                let m = rewrite(n, &mut |mut p| {
                    p.seq = p.seq.wrapping_sub(first_seq[p.body.kind() as usize]);
                    match &mut p.body {
                        Body::Imu(b) => b.t0_us = (i64::from(b.t0_us) - boot_node_us + 1000) as u32,
                        Body::Status(s) if status => s.uptime_ms = ((i64::from(s.uptime_ms) * 1000 - boot_node_us) / 1000 + 1) as u32,
                        Body::Status(_) => return None,
                        _ => {}
                    }
                    Some(p)
                });
                out.extend(m.map(|m| (m, 0.0)));
            }
        }
    }
    out
}

/// Sequence number of the victim's first packet of each kind sent after `t`.
fn first_seq_after(sim: &Simulation, t: f64) -> [u16; 8] {
    let mut first = [None; 8];
    for n in sim.notifications.iter().filter(|n| n.link == VICTIM && n.host_time_s >= t) {
        for p in PacketIter::new(&n.bytes).flatten() {
            first[p.body.kind() as usize].get_or_insert(p.seq);
        }
    }
    first.map(|s| s.unwrap_or(0))
}

struct Outcome {
    frames: Vec<(Frame, f64)>,
    pipeline: Pipeline,
}

/// Runs the pipeline on the stream, calibrating on the still prefix as a user would.
fn fuse_stream(sim: &Simulation, stream: &[(Notification, f64)], reestimate: bool) -> Outcome {
    fuse_stream_with(sim, stream, PipelineConfig { reestimate_heading: reestimate, ..PipelineConfig::default() })
}

/// [`fuse_stream`] with any pipeline settings.
fn fuse_stream_with(sim: &Simulation, stream: &[(Notification, f64)], config: PipelineConfig) -> Outcome {
    let still_s = sim.truth.prefix.still_s;
    let mut p = Pipeline::new(config).unwrap();
    let mut frames = Vec::new();
    let mut calibrated = false;
    let mut shift = 0.0;
    let mut next_poll_s = f64::NEG_INFINITY;
    for (n, s) in stream {
        // The app polls on a timer too, whether or not anything arrives (60 Hz).
        if n.host_time_s - next_poll_s < 10.0 {
            while next_poll_s < n.host_time_s {
                p.poll(next_poll_s);
                frames.extend(p.take_frames().into_iter().map(|f| (f, shift)));
                next_poll_s += 1.0 / 60.0;
            }
        }
        next_poll_s = next_poll_s.max(n.host_time_s);
        p.push_bytes(&n.bytes, n.host_time_s);
        p.poll(n.host_time_s);
        if calibrate_after_still(&mut p, n.host_time_s, still_s, &mut calibrated) {
            continue;
        }
        shift = *s;
        frames.extend(p.take_frames().into_iter().map(|f| (f, shift)));
    }
    let end = stream.last().map_or(0.0, |(n, _)| n.host_time_s) + 1.0;
    p.poll(end);
    frames.extend(p.take_frames().into_iter().map(|f| (f, shift)));
    Outcome { frames, pipeline: p }
}

/// The truth side of a fault-free run: each node's latency and the T-pose heading that
/// align the simulator's truth with the pipeline's frames (no frames of its own).
fn truth_run(sim: &Simulation, clean: &Outcome) -> Run {
    let latency_s = SensorId::ALL.map(|id| {
        let truth = &sim.truth.imu[id.index()];
        let offset = clean.pipeline.clock_offset_s(id).unwrap();
        median(truth.iter().map(|s| f64::from(s.node_time_us) * 1e-6 + offset - s.time_s).collect())
    });
    let pelvis = SensorId::Pelvis.index();
    let tpose_heading = sim.truth.frames[0].sensor_to_world[pelvis] * sim.truth.nodes[pelvis].mount.sensor_to_segment.inverse();
    Run { sim: sim.clone(), frames: Vec::new(), latency_s, tpose_heading }
}

/// Orientation error of node `n` per frame (time after the prefix, degrees).
fn errors(run: &Run, frames: &[(Frame, f64)], n: usize) -> Vec<(f64, f64)> {
    let align = run.tpose_heading.inverse();
    frames
        .iter()
        .filter_map(|(f, shift)| {
            let t = f.time_s - shift - run.latency_s[n];
            let truth = run.node_truth(n, t)?;
            let seg: DQuat = (align * truth.segment_to_world).normalize();
            Some((t - run.sim.truth.prefix.duration_s, f.ori_world[n].angle_between(seg).to_degrees()))
        })
        .collect()
}

fn mean_from(e: &[(f64, f64)], from_s: f64) -> f64 {
    let v: Vec<f64> = e.iter().filter(|x| x.0 >= from_s).map(|x| x.1).collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

struct Row {
    label: String,
    frames_out: usize,
    frames_expected: usize,
    stale: usize,
    heading_lost: usize,
    end_on: f64,
    end_off: f64,
    end_clean: f64,
    recovery_s: Option<f64>,
    note: String,
}

#[test]
fn live_faults() {
    let motion = import_clip("bandai-namco.tar.xz", "bandai-namco/dataset-2/dataset-2_walk_elderly_004.bvh");
    let mut config = SimConfig::default();
    config.transport = Transport::Direct;
    let sim = simulate(&motion, 1.75, &config, 7);
    let clip_s = sim.truth.duration_s - sim.truth.prefix.duration_s;
    assert!(clip_s > 15.0, "the clip is {clip_s:.1} s");
    let end_from = clip_s - END_WINDOW_S - 0.2;

    // Fault-free reference: the latency per node and the error to compare with.
    let clean_stream = inject(&sim, Fault::None);
    let clean = fuse_stream(&sim, &clean_stream, true);
    let run = truth_run(&sim, &clean);
    let clean_err: Vec<Vec<(f64, f64)>> = (0..SENSOR_COUNT).map(|n| errors(&run, &clean.frames, n)).collect();
    let expected = clean.frames.len();

    let faults = [
        Fault::None,
        Fault::LossBursts,
        Fault::Duplicates,
        Fault::Reordering,
        Fault::NodeGone(0.3),
        Fault::NodeGone(1.0),
        Fault::NodeGone(5.0),
        Fault::AllGone(5.0),
        Fault::HostClock(10.0),
        Fault::HostClock(3600.0),
        Fault::NodeClock(5.0),
        Fault::NodeClock(-0.5),
        Fault::Reboot { status: true },
        Fault::Reboot { status: false },
    ];
    let mut rows = Vec::new();
    let mut failures: Vec<String> = Vec::new();
    macro_rules! check {
        ($cond:expr, $($msg:tt)+) => {
            if !$cond {
                failures.push(format!($($msg)+));
            }
        };
    }
    for fault in faults {
        let stream = inject(&sim, fault);
        let on = fuse_stream(&sim, &stream, true);
        let off = fuse_stream(&sim, &stream, false);
        let fault_end = FAULT_AT_S + fault.duration_s();
        // The nodes the fault hits: the victim, or all of them.
        let hit: Vec<usize> = match fault {
            Fault::NodeGone(_) | Fault::NodeClock(_) | Fault::Reboot { .. } => vec![VICTIM.index()],
            _ => (0..SENSOR_COUNT).collect(),
        };
        let worst = |o: &Outcome| -> f64 { hit.iter().map(|&n| mean_from(&errors(&run, &o.frames, n), end_from)).fold(0.0, f64::max) };
        let end_clean = hit.iter().map(|&n| mean_from(&clean_err[n], end_from)).fold(0.0, f64::max);
        // Recovery: from the end of the fault until every hit node's error stays within
        // 5 degrees of the fault-free run's.
        let mut last_bad: Option<f64> = None;
        for &n in &hit {
            let e = errors(&run, &on.frames, n);
            for &(t, err) in &e {
                let clean_at = clean_err[n].iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).map_or(0.0, |c| c.1);
                if t >= FAULT_AT_S && err > clean_at + 5.0 {
                    last_bad = Some(last_bad.map_or(t, |b: f64| b.max(t)));
                }
            }
        }
        let recovery_s = match last_bad {
            None => Some(0.0),
            Some(t) if t < end_from => Some((t - fault_end).max(0.0)),
            Some(_) => None,
        };
        let stale = on.frames.iter().filter(|(f, _)| hit.iter().any(|&n| f.node_stale[n])).count();
        let heading_lost = on.frames.iter().filter(|(f, _)| hit.iter().any(|&n| f.heading_lost[n])).count();
        let stats = on.pipeline.stats(f64::INFINITY);
        let v = &stats.nodes[VICTIM.index()];
        let reest: Vec<String> = stats
            .nodes
            .iter()
            .filter_map(|n| match n.heading {
                Heading::Reestimated { correction_rad, .. } => Some(format!("{} {:+.0}°", n.id.name(), correction_rad.to_degrees())),
                _ => None,
            })
            .collect();
        let mut note = Vec::new();
        if stats.dropped.frames_skipped > 0 {
            note.push(format!("{} frames skipped", stats.dropped.frames_skipped));
        }
        if v.reboots > 0 {
            note.push(format!("{} reboot", v.reboots));
        }
        if v.clock_steps > 0 {
            note.push(format!("{} clock step undone", v.clock_steps));
        }
        if !reest.is_empty() {
            note.push(format!("re-estimated: {}", reest.join(", ")));
        }
        rows.push(Row {
            label: fault.label(),
            frames_out: on.frames.len(),
            frames_expected: expected,
            stale,
            heading_lost,
            end_on: worst(&on),
            end_off: worst(&off),
            end_clean,
            recovery_s,
            note: note.join("; "),
        });

        // What must hold.
        let label = fault.label();
        if std::env::var("UIP_DEBUG").is_ok() {
            for n in &stats.nodes {
                eprintln!("{label}: {} heading {:?} steps {} reboots {} lost {} bridged {}", n.id.name(), n.heading, n.clock_steps, n.reboots, n.imu_lost, n.imu_bridged);
            }
        }
        let r = rows.last().unwrap();
        match fault {
            Fault::None | Fault::LossBursts | Fault::Duplicates | Fault::Reordering => {
                check!(r.heading_lost == 0, "{label}: heading flagged lost");
                check!(r.frames_out.abs_diff(expected) <= 2, "{label}: {} frames of {expected}", r.frames_out);
                // Bridged bursts cost heading (the gyro is interpolated across them).
                let allowed = if matches!(fault, Fault::LossBursts) { 8.0 } else { 0.5 };
                check!(r.end_on <= r.end_clean + allowed, "{label}: end error {:.1}° vs {:.1}°", r.end_on, r.end_clean);
            }
            Fault::NodeGone(s) => {
                let gone_frames = (s * 60.0) as usize;
                check!(r.stale + 12 >= gone_frames, "{label}: only {} stale frames", r.stale);
                check!(r.frames_out.abs_diff(expected) <= 2, "{label}: {} frames of {expected}", r.frames_out);
                check!(r.heading_lost > 0, "{label}: heading loss not flagged");
                check!(!stats.nodes[VICTIM.index()].heading.is_lost(), "{label}: heading still lost at the end");
                check!(r.end_on <= r.end_off + 1.0, "{label}: re-estimation made it worse: {:.1}° vs {:.1}°", r.end_on, r.end_off);
            }
            Fault::AllGone(s) => {
                // The clock stops: no frames made of nothing.
                let missing = expected.saturating_sub(r.frames_out);
                check!(missing as f64 >= (s - 0.6) * 60.0, "{label}: only {missing} frames fewer");
                check!(stats.nodes.iter().all(|n| !n.heading.is_lost()), "{label}: a heading still lost at the end");
                check!(r.end_on <= r.end_off + 1.0, "{label}: re-estimation made it worse: {:.1}° vs {:.1}°", r.end_on, r.end_off);
            }
            Fault::HostClock(_) => {
                check!(stats.dropped.frames_skipped > 0, "{label}: nothing skipped");
                check!(r.frames_out <= expected + 2 * 60, "{label}: {} frames for {expected}", r.frames_out);
                check!(r.heading_lost == 0, "{label}: heading flagged lost");
            }
            Fault::NodeClock(_) => {
                check!(v.clock_steps == 1, "{label}: clock step not undone");
                check!(r.heading_lost == 0, "{label}: heading flagged lost");
                check!(r.end_on <= r.end_clean + 2.0, "{label}: end error {:.1}° vs {:.1}°", r.end_on, r.end_clean);
            }
            Fault::Reboot { .. } => {
                check!(v.reboots == 1, "{label}: reboots {}", v.reboots);
                check!(r.heading_lost > 0, "{label}: heading loss not flagged");
                // A reboot's heading is arbitrary; re-estimated, it is back within a few degrees.
                check!(r.end_off > 20.0, "{label}: the reboot left the heading nearly right ({:.1}°): not a test", r.end_off);
                check!(r.end_on <= r.end_clean + 3.0, "{label}: re-estimated {:.1}° vs {:.1}° fault-free", r.end_on, r.end_clean);
                // The new boot's packets are taken, not dropped as duplicates: the node is
                // fresh again within half a second of its return.
                let back = FAULT_AT_S + REBOOT_SILENCE_S + 0.5 + sim.truth.prefix.duration_s;
                let fresh_after = on.frames.iter().filter(|(f, _)| f.time_s > back && !f.node_stale[VICTIM.index()]).count();
                let after = on.frames.iter().filter(|(f, _)| f.time_s > back).count();
                check!(fresh_after + 6 >= after, "{label}: {fresh_after} fresh frames of {after} after the reboot");
            }
        }
    }

    println!("\n| fault | frames out / fault-free | stale frames | heading-lost frames | error at end, re-estimation on / off / fault-free | recovery | notes |");
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        let rec = r.recovery_s.map_or("not within the clip".to_string(), |s| format!("{s:.1} s"));
        println!(
            "| {} | {} / {} | {} | {} | {:.1}° / {:.1}° / {:.1}° | {} | {} |",
            r.label, r.frames_out, r.frames_expected, r.stale, r.heading_lost, r.end_on, r.end_off, r.end_clean, rec, r.note
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The body filter (`PipelineConfig::body_filter`) through the faults that take nodes or
/// the link away: from 2 s after the fault ends, every pair's distance is back (finite)
/// and the pooled error below the pair filters' and the raw ranges' on the same stream,
/// and within 1.5 times the fault-free run's once the fault is over (loss bursts go on
/// to the end: 5.9 cm there, against the pair filters' 8.1).
#[test]
fn body_filter_through_faults() {
    let motion = import_clip("bandai-namco.tar.xz", "bandai-namco/dataset-2/dataset-2_walk_elderly_004.bvh");
    let mut config = SimConfig::default();
    config.transport = Transport::Direct;
    let sim = simulate(&motion, 1.75, &config, 7);
    let body = PipelineConfig { body_filter: Some(Default::default()), ..PipelineConfig::default() };
    let clean = fuse_stream_with(&sim, &inject(&sim, Fault::None), body.clone());
    let reference = truth_run(&sim, &clean);
    let as_run = |o: &Outcome| Run { frames: o.frames.iter().map(|(f, _)| f.clone()).collect(), ..reference.clone() };
    let mut failures = Vec::new();
    for fault in [Fault::LossBursts, Fault::Reordering, Fault::NodeGone(1.0), Fault::NodeGone(5.0), Fault::AllGone(5.0), Fault::Reboot { status: false }] {
        let label = fault.label();
        let out = fuse_stream_with(&sim, &inject(&sim, fault), body.clone());
        let from_s = FAULT_AT_S + fault.duration_s() + 2.0;
        let (f, raw, n) = pooled(&pair_errors(&as_run(&out), from_s)).rmse(None);
        let (fc, _, _) = pooled(&pair_errors(&as_run(&clean), from_s)).rmse(None);
        let pairs = fuse_stream_with(&sim, &inject(&sim, fault), PipelineConfig::default());
        let (fp, _, _) = pooled(&pair_errors(&as_run(&pairs), from_s)).rmse(None);
        println!("body filter, {label}: {f:.4} m from {from_s} s (fault-free {fc:.4}, pair filters {fp:.4}, raw {raw:.4}, {n} samples)");
        let start = sim.truth.prefix.duration_s + from_s;
        let unfinished = out.frames.iter().filter(|(fr, _)| fr.time_s > start + 1.0 && fr.distance_m.iter().any(|d| !d.is_finite())).count();
        let over = !matches!(fault, Fault::LossBursts);
        if n < 1000 || !(f <= fp && f < raw) || (over && f > 1.5 * fc) || unfinished > 0 {
            failures.push(format!("{label}: {f:.4} m (fault-free {fc:.4}, pair filters {fp:.4}, raw {raw:.4}, {n} samples), {unfinished} frames with a missing distance"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
