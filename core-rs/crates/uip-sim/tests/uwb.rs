//! UWB model: occlusion, Eq. 11 noise per occlusion state, NLOS bias, loss, link
//! quality, and DS-TWR from the broadcast timestamps (solved here as the host would).

mod support;

use std::collections::HashMap;

use support::*;
use uip_proto::twr::{DsTwrExchange, DwTimestamp};
use uip_proto::{Pair, SensorId, UwbTimestamps};
use uip_sim::{simulate, SimConfig, Simulation, Transport, UwbExchangeTruth, UwbOutput, NLOS_BIAS_VARIANT_M};

fn pair(a: SensorId, b: SensorId) -> Pair {
    Pair::new(a, b).unwrap()
}

#[test]
fn wrists_are_occluded_behind_the_back_but_not_in_front() {
    let b = body();
    let ww = pair(SensorId::LeftWrist, SensorId::RightWrist);
    let mut got = Vec::new();
    for (name, pose) in [("arms forward", arms_forward(&b)), ("hands behind back", hands_behind_back(&b)), ("t-pose", t_pose(&b))] {
        let sim = simulate(&b, &still(pose, 1.0, 60.0), 60.0, &plain(SimConfig::noise_free()), 1).unwrap();
        let c = sim.truth.frames[30].occluded_fraction[ww.index()];
        // The body crate's own query on the raw mount points, for comparison: it also
        // counts the few centimetres inside each wrist's own capsule.
        let g = b.forward_kinematics(&pose);
        let raw = b.occluded_fraction_between(&g, uip_proto::SensorId::LeftWrist, uip_proto::SensorId::RightWrist, 200);
        println!("{name}: wrist-wrist occluded fraction {c:.3} (raw mount points {raw:.3})");
        got.push(c);
        let ex: Vec<&UwbExchangeTruth> = sim.truth.uwb.iter().filter(|e| e.pair == ww).collect();
        assert!(!ex.is_empty());
        assert!(ex.iter().all(|e| e.nlos == (c >= 0.2)), "{name}: exchange truth follows the frame's occlusion");
    }
    assert!(got[0] < 0.05, "hands in front see each other: {}", got[0]);
    assert!(got[1] > 0.2, "hands behind the back are occluded: {}", got[1]);
    // In the T-pose the line between the backs of the wrists runs along the arms, a
    // couple of centimetres above their axes, through the upper arms and shoulders.
    assert!(got[2] > 0.2, "T-pose wrist line runs through the arms: {}", got[2]);
    // Lines beside the body are clear in the T-pose.
    let sim = simulate(&b, &still(t_pose(&b), 1.0, 60.0), 60.0, &plain(SimConfig::noise_free()), 1).unwrap();
    for (x, y) in [(SensorId::LeftWrist, SensorId::LeftKnee), (SensorId::RightWrist, SensorId::RightKnee), (SensorId::LeftKnee, SensorId::RightKnee)] {
        let c = sim.truth.frames[30].occluded_fraction[pair(x, y).index()];
        assert!(c < 0.2, "{x:?}-{y:?} in T-pose: {c}");
    }
}

/// Residuals (measured − true) of every solved range, per exchange.
fn residuals(sim: &Simulation, measured: &HashMap<(u16, Pair), f64>) -> Vec<(UwbExchangeTruth, f64)> {
    sim.truth
        .uwb
        .iter()
        .filter_map(|e| measured.get(&(e.round, e.pair)).map(|m| (*e, m - e.distance_m)))
        .collect()
}

/// Ranges the nodes solved (distances mode), keyed by (round, pair).
fn node_ranges(sim: &Simulation) -> HashMap<(u16, Pair), f64> {
    let dec = decode_sim(sim);
    let mut out = HashMap::new();
    for (node, _, d) in &dec.distances {
        for e in d.entries() {
            assert!(e.peer < *node, "the higher id reports");
            out.insert((d.round, pair(*node, e.peer)), e.distance_mm as f64 / 1000.0);
        }
    }
    out
}

/// Ranges solved from the broadcast reports by DS-TWR, as the host does: for pair
/// (i < j) and round r, i's TX of r, j's RX of it, j's TX of r, i's RX of that (in i's
/// report of r+1), i's TX of r+1 and j's RX of it.
fn host_ranges(sim: &Simulation) -> HashMap<(u16, Pair), f64> {
    let dec = decode_sim(sim);
    let reports: HashMap<(SensorId, u16), UwbTimestamps> = dec.timestamps.iter().map(|(n, _, t)| ((*n, t.round), *t)).collect();
    let rx = |rep: &UwbTimestamps, peer: SensorId, round: u16| rep.entries().iter().find(|e| e.peer == peer && e.peer_round == round).map(|e| e.rx);
    let mut out = HashMap::new();
    for (&(i, r), rep_i) in &reports {
        let r1 = r.wrapping_add(1);
        let Some(next_i) = reports.get(&(i, r1)) else { continue };
        for j in SensorId::ALL.into_iter().filter(|j| *j > i) {
            let (Some(rep_j), Some(next_j)) = (reports.get(&(j, r)), reports.get(&(j, r1))) else { continue };
            let (Some(b_rx1), Some(a_rx2), Some(b_rx3)) = (rx(rep_j, i, r), rx(next_i, j, r), rx(next_j, i, r1)) else { continue };
            let ex = DsTwrExchange { a_tx1: rep_i.tx, b_rx1, b_tx2: rep_j.tx, a_rx2, a_tx3: next_i.tx, b_rx3 };
            if let Some(d) = DsTwrExchange::distance_m(&ex) {
                out.insert((r, pair(i, j)), d);
            }
        }
    }
    out
}

/// Per occlusion state: σ of the residuals after removing each pair's mean, the number
/// of ranges, and the worst |mean residual − mean truth bias| over pairs.
fn sigma_by_state(res: &[(UwbExchangeTruth, f64)]) -> [(f64, usize, f64); 2] {
    let mut by_pair: HashMap<(Pair, bool), Vec<(f64, f64)>> = HashMap::new();
    for (e, r) in res {
        by_pair.entry((e.pair, e.nlos)).or_default().push((*r, e.bias_m));
    }
    let mut out = [(0.0, 0usize, 0.0f64); 2];
    let mut sq = [0.0; 2];
    let mut dof = [0usize; 2];
    for ((_, nlos), v) in &by_pair {
        if v.len() < 50 {
            continue;
        }
        let s = *nlos as usize;
        let mean = v.iter().map(|x| x.0).sum::<f64>() / v.len() as f64;
        let bias = v.iter().map(|x| x.1).sum::<f64>() / v.len() as f64;
        sq[s] += v.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>();
        dof[s] += v.len() - 1;
        out[s].1 += v.len();
        out[s].2 = out[s].2.max((mean - bias).abs());
    }
    for s in 0..2 {
        out[s].0 = (sq[s] / dof[s].max(1) as f64).sqrt();
    }
    out
}

fn static_sessions(config: &SimConfig, seconds: f64) -> Vec<Simulation> {
    let b = body();
    [t_pose(&b), hands_behind_back(&b), arms_forward(&b)]
        .into_iter()
        .enumerate()
        .map(|(k, pose)| {
            let (poses, fps) = still_long(pose, seconds);
            simulate(&b, &poses, fps, config, 100 + k as u64).unwrap()
        })
        .collect()
}

fn check_sigma(label: &str, res: &[(UwbExchangeTruth, f64)], config: &SimConfig) {
    let [(s_los, n_los, b_los), (s_nlos, n_nlos, b_nlos)] = sigma_by_state(res);
    println!("{label}: LOS σ = {s_los:.4} m over {n_los} ranges (Eq. 11: {}), NLOS σ = {s_nlos:.4} m over {n_nlos} (Eq. 11: {}); worst |mean − bias| {b_los:.4} / {b_nlos:.4} m", config.uwb_sigma_los_m, config.uwb_sigma_nlos_m);
    assert!(n_los > 2000 && n_nlos > 2000, "{label}: thousands of ranges per state");
    assert!((s_los / config.uwb_sigma_los_m - 1.0).abs() < 0.10, "{label}: LOS σ {s_los}");
    assert!((s_nlos / config.uwb_sigma_nlos_m - 1.0).abs() < 0.10, "{label}: NLOS σ {s_nlos}");
    // Mean error equals the modelled NLOS bias (positive when occluded, 0 in LOS).
    assert!(b_los < 0.01 && b_nlos < 0.01, "{label}: mean residual departs from the modelled bias");
}

#[test]
fn node_solved_ranges_have_the_eq11_sigma_per_occlusion_state() {
    let mut c = SimConfig::default();
    c.calibration_prefix = None;
    c.uwb_nlos_bias_per_fraction_m = NLOS_BIAS_VARIANT_M; // the variant: its bias must show
    c.uwb_output = UwbOutput::Distances;
    let mut res = Vec::new();
    for sim in static_sessions(&c, 120.0) {
        res.extend(residuals(&sim, &node_ranges(&sim)));
    }
    check_sigma("node-solved ranges", &res, &c);
    // NLOS ranges read long by the modelled bias.
    let nlos: Vec<f64> = res.iter().filter(|(e, _)| e.nlos).map(|(_, r)| *r).collect();
    let bias: Vec<f64> = res.iter().filter(|(e, _)| e.nlos).map(|(e, _)| e.bias_m).collect();
    let (m, _) = mean_std(&nlos);
    let (mb, _) = mean_std(&bias);
    println!("NLOS mean residual {m:.4} m, modelled bias {mb:.4} m");
    assert!(mb > 0.02 && (m - mb).abs() < 0.003);
}

#[test]
fn host_solved_timestamps_have_the_eq11_sigma_per_occlusion_state() {
    let mut c = SimConfig::default();
    c.calibration_prefix = None;
    c.transport = Transport::Direct;
    let mut res = Vec::new();
    for sim in static_sessions(&c, 120.0) {
        // 120 s spans several 17.2 s wraps of every node's 40-bit counter.
        let dec = decode_sim(&sim);
        let wraps = dec.timestamps.windows(2).filter(|w| w[0].0 == w[1].0 && w[1].2.tx < w[0].2.tx).count();
        let per_node: Vec<_> = SensorId::ALL
            .iter()
            .map(|id| {
                let tx: Vec<DwTimestamp> = dec.timestamps.iter().filter(|t| t.0 == *id).map(|t| t.2.tx).collect();
                tx.windows(2).filter(|w| w[1] < w[0]).count()
            })
            .collect();
        assert!(per_node.iter().all(|&w| w >= 6), "counter wraps per node {per_node:?} ({wraps})");
        res.extend(residuals(&sim, &host_ranges(&sim)));
    }
    check_sigma("host DS-TWR on broadcast timestamps", &res, &c);
}

#[test]
fn noise_free_timestamps_give_the_true_range_despite_drift_motion_and_wrap() {
    let b = body();
    let mut c = plain(SimConfig::noise_free());
    c.clock_drift_ppm_max = 20.0; // drifting clocks: DS-TWR must cancel them
    let poses = walk_and_turn(&b, 30.0, 60.0);
    let sim = simulate(&b, &poses, 60.0, &c, 77).unwrap();
    let ranges = host_ranges(&sim);
    let res = residuals(&sim, &ranges);
    assert_eq!(res.len(), sim.truth.uwb.len(), "no loss: every exchange solves");
    let worst = res.iter().fold(0.0f64, |a, (_, r)| a.max(r.abs()));
    println!("noise-free DS-TWR worst error {:.2} mm over {} ranges", worst * 1000.0, res.len());
    assert!(worst < 0.004, "worst error {worst} m");
    // The motion really changes the ranges.
    let spread = Pair::all()
        .map(|p| {
            let d: Vec<f64> = sim.truth.uwb.iter().filter(|e| e.pair == p).map(|e| e.distance_m).collect();
            d.iter().fold(f64::MIN, |a, &x| a.max(x)) - d.iter().fold(f64::MAX, |a, &x| a.min(x))
        })
        .fold(0.0f64, f64::max);
    assert!(spread > 0.15, "largest range change {spread} m");
    // Clocks really drift.
    assert!(sim.truth.nodes.iter().any(|n| n.clocks.dw_ppm.abs() > 5.0));
}

#[test]
fn reports_follow_the_slot_scheme_and_quality_drops_when_occluded() {
    let mut c = SimConfig::default();
    c.calibration_prefix = None;
    c.transport = Transport::Direct;
    let sims = static_sessions(&c, 30.0);
    let mut q = [Vec::new(), Vec::new()];
    let mut stale = 0usize;
    let mut entries = 0usize;
    for sim in &sims {
        let dec = decode_sim(sim);
        let occ = &sim.truth.frames[0].occluded_fraction;
        for (node, _, rep) in &dec.timestamps {
            for e in rep.entries() {
                entries += 1;
                // Peers in earlier slots were heard this round, later slots last round.
                let expected = if e.peer < *node { rep.round } else { rep.round.wrapping_sub(1) };
                if e.peer_round != expected {
                    stale += 1; // an older frame after a lost one
                    assert!(expected.wrapping_sub(e.peer_round) < 100);
                }
                let nlos = occ[pair(*node, e.peer).index()] >= c.uwb_nlos_threshold;
                q[nlos as usize].push(e.quality.0 as f64);
            }
        }
    }
    let (q_los, _) = mean_std(&q[0]);
    let (q_nlos, _) = mean_std(&q[1]);
    println!("link quality: LOS {q_los:.0}, NLOS {q_nlos:.0}; stale entries {stale} of {entries}");
    assert!(q_los > q_nlos + 50.0);
    // Stale entries come from lost frames only (1-5 % loss).
    assert!(stale > 0 && (stale as f64) < 0.08 * entries as f64);
}

#[test]
fn lost_frames_follow_the_configured_probabilities() {
    let mut c = SimConfig::default();
    c.calibration_prefix = None;
    c.uwb_rx_loss_los = 0.02;
    c.uwb_rx_loss_nlos = 0.10;
    for sim in static_sessions(&c, 60.0) {
        let mut done = [0usize; 2];
        let mut all = [0usize; 2];
        for e in &sim.truth.uwb {
            all[e.nlos as usize] += 1;
            if e.complete {
                done[e.nlos as usize] += 1;
            }
        }
        for (s, p) in [(0, c.uwb_rx_loss_los), (1, c.uwb_rx_loss_nlos)] {
            if all[s] < 1000 {
                continue;
            }
            // An exchange needs three receptions.
            let want = (1.0 - p).powi(3);
            let got = done[s] as f64 / all[s] as f64;
            println!("state {s}: {got:.3} of exchanges complete (expected {want:.3})");
            assert!((got - want).abs() < 0.02);
        }
    }
}
