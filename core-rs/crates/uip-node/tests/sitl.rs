//! Software-in-the-loop test of the node protocol: six virtual nodes for 60 s of
//! simulated time, ±20 ppm clocks, 100 ps RX timestamp noise, 40-bit counters starting
//! near the wrap, 5 % frame loss per receiver, node 0 (the round master) power-cycled
//! mid-run. The browser's view is the gateway's BLE stream only; from it this test
//! solves every pair with DS-TWR (`uip_proto::twr`) and a minimal pairing of reports,
//! standing in for the host's `BroadcastRanging` (uip-fusion) until that lands.
//!
//! Checks: all 15 distances at ≥ 23 Hz effective, RMSE ≤ 3 cm against the body model's
//! truth, ranging with the rebooted node back within 2 rounds, IMU forwarding; and the
//! same stream through the host's `BroadcastRanging` (uip-fusion), now that it exists.
//! Also writes/compares the 2 s gateway-stream fixture `tests/vectors/sitl-gateway.bin`.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;

use uip_node::sitl::{BodyModel, Notification, Sim, SimConfig, SimOutput};
use uip_proto::twr::{DsTwrExchange, DwTimestamp, SPEED_OF_LIGHT_AIR_M_S};
use uip_proto::{decode, Body, Pair, SensorId, PAIR_COUNT};

/// Reports seen in the gateway stream.
#[derive(Default)]
struct Reports {
    /// TX timestamp of (sender, round).
    tx: HashMap<(SensorId, u16), DwTimestamp>,
    /// RX timestamp at `receiver` of (sender, sender round).
    rx: HashMap<(SensorId, SensorId, u16), DwTimestamp>,
    /// IMU sample times (node clock, µs, to the batch's 10 µs resolution) that reached
    /// the host, per node, sorted.
    imu: Vec<Vec<u32>>,
    packets: usize,
}

impl Reports {
    fn from_stream(notes: &[Notification]) -> Reports {
        let mut r = Reports { imu: vec![Vec::new(); 6], ..Reports::default() };
        for n in notes {
            let (p, used) = decode(&n.bytes).expect("gateway notification decodes");
            assert_eq!(used, n.bytes.len(), "one gateway frame per notification");
            let Body::Gateway(g) = p.body else { panic!("gateway stream carries gateway frames") };
            for inner in g.packets() {
                r.packets += 1;
                match inner.body {
                    Body::UwbTimestamps(ts) => {
                        r.tx.insert((inner.node, ts.round), ts.tx);
                        for e in ts.entries() {
                            r.rx.insert((inner.node, e.peer, e.peer_round), e.rx);
                        }
                    }
                    Body::Imu(b) => {
                        for i in 0..b.samples().len() {
                            r.imu[inner.node as usize].push(b.sample_time_us(i));
                        }
                    }
                    _ => {}
                }
            }
        }
        for v in &mut r.imu {
            v.sort_unstable();
            v.dedup();
        }
        r
    }

    /// Whether a sample generated at `t_us` reached the host (batch offsets are rounded
    /// to 10 µs, so within 5 µs).
    fn has_imu(&self, node: SensorId, t_us: u32) -> bool {
        let v = &self.imu[node as usize];
        let i = v.partition_point(|&x| x < t_us.saturating_sub(5));
        v.get(i).is_some_and(|&x| x <= t_us + 5)
    }
}

/// Position of frame (node, round) in transmission order.
fn order(node: SensorId, round: u16) -> i64 {
    round as i64 * 6 + node as i64
}

/// Outcome of solving one exchange.
struct Solved {
    distance_m: f64,
}

/// Solves the exchange whose middle (reply) frame is `n`'s frame of round `k`, with the
/// other node `m` initiating: X = latest earlier frame of `m` that `n` heard, Z = the
/// first later one. Any X and Z within three rounds serve: DS-TWR does not need equal
/// or short reply times.
fn solve(r: &Reports, n: SensorId, k: u16, m: SensorId) -> Option<Solved> {
    let b_tx2 = *r.tx.get(&(n, k))?;
    let a_rx2 = *r.rx.get(&(m, n, k))?;
    let me = order(n, k);
    let heard = |round: u16| Some((*r.tx.get(&(m, round))?, *r.rx.get(&(n, m, round))?));
    let x = (0..=3u16).filter_map(|d| {
        let round = k.wrapping_sub(d);
        (order(m, round) < me).then(|| heard(round)).flatten()
    }).next()?;
    let z = (0..=3u16).filter_map(|d| {
        let round = k.wrapping_add(d);
        (order(m, round) > me).then(|| heard(round)).flatten()
    }).next()?;
    let ex = DsTwrExchange { a_tx1: x.0, b_rx1: x.1, b_tx2, a_rx2, a_tx3: z.0, b_rx3: z.1 };
    Some(Solved { distance_m: ex.tof_s()? * SPEED_OF_LIGHT_AIR_M_S })
}

/// Per pair: round → (estimated distance, true distance), averaging the (up to) two
/// exchanges of a round.
struct Ranging {
    per_pair: Vec<BTreeMap<u16, (f64, f64)>>,
    exchanges: usize,
}

fn solve_all(r: &Reports, out: &SimOutput) -> Ranging {
    let body = BodyModel::new();
    let mut per_pair = vec![BTreeMap::new(); PAIR_COUNT];
    let mut exchanges = 0;
    let rounds: HashSet<u16> = r.tx.keys().map(|&(_, k)| k).collect();
    for pair in Pair::all() {
        for &k in &rounds {
            let mut sum = (0.0, 0.0, 0);
            for (n, m) in [(pair.a(), pair.b()), (pair.b(), pair.a())] {
                let Some(s) = solve(r, n, k, m) else { continue };
                let Some(&t) = out.tx_times.get(&(n, k)) else { continue };
                exchanges += 1;
                sum = (sum.0 + s.distance_m, sum.1 + body.distance(pair.a(), pair.b(), t), sum.2 + 1);
            }
            if sum.2 > 0 {
                let c = sum.2 as f64;
                per_pair[pair.index()].insert(k, (sum.0 / c, sum.1 / c));
            }
        }
    }
    Ranging { per_pair, exchanges }
}

#[test]
fn sixty_seconds_six_nodes_with_loss_drift_wrap_and_reboot() {
    let cfg = SimConfig {
        // UIP_SITL_SEED explores other seeds; the default is the committed one.
        seed: std::env::var("UIP_SITL_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x5EED_0001),
        duration_s: 60.0,
        reboot: Some((SensorId::LeftWrist, 30.0, 30.4)),
        ..SimConfig::default()
    };
    let duration = cfg.duration_s;
    let out = Sim::new(cfg).run();
    let reports = Reports::from_stream(&out.notifications);
    let ranging = solve_all(&reports, &out);
    println!(
        "frames: sent {} delivered {} lost {} collided {}; notifications {}, packets {}",
        out.frames_sent, out.frames_delivered, out.frames_lost, out.frames_collided,
        out.notifications.len(), reports.packets
    );
    println!("exchanges solved {}", ranging.exchanges);
    // Nodes booting up to 50 ms apart may free-run on their own for a round before
    // they hear a lower node; after that, slots must never overlap.
    let late: Vec<_> = out.collision_times.iter().filter(|&&t| t > 0.5).collect();
    assert!(late.is_empty(), "slots overlapped after start-up at {late:?}");

    let mut all_sq = 0.0;
    let mut all_n = 0usize;
    let mut worst_rate = f64::INFINITY;
    let mut worst_rmse: f64 = 0.0;
    for pair in Pair::all() {
        let rounds = &ranging.per_pair[pair.index()];
        let rate = rounds.len() as f64 / duration;
        let sq: f64 = rounds.values().map(|(d, t)| (d - t).powi(2)).sum();
        let rmse = (sq / rounds.len().max(1) as f64).sqrt();
        let max_err = rounds.values().map(|(d, t)| (d - t).abs()).fold(0.0, f64::max);
        let (lo, hi) = rounds.values().fold((f64::MAX, 0.0f64), |(lo, hi), &(_, t)| (lo.min(t), hi.max(t)));
        println!(
            "pair {}-{}: {:5.2} Hz  RMSE {:5.2} cm  max |err| {:5.2} cm  truth {:.2}..{:.2} m",
            pair.a().name(), pair.b().name(), rate, rmse * 100.0, max_err * 100.0, lo, hi
        );
        worst_rate = worst_rate.min(rate);
        worst_rmse = worst_rmse.max(rmse);
        all_sq += sq;
        all_n += rounds.len();
    }
    let rmse = (all_sq / all_n as f64).sqrt();
    println!("worst pair rate {worst_rate:.2} Hz, worst pair RMSE {:.2} cm, overall RMSE {:.2} cm", worst_rmse * 100.0, rmse * 100.0);
    assert!(worst_rate >= 23.0, "every pair at >= 23 Hz, worst {worst_rate:.2} Hz");
    assert!(worst_rmse <= 0.03, "RMSE <= 3 cm for every pair, worst {:.2} cm", worst_rmse * 100.0);

    host_ranging_agrees(&out, duration);

    // Reboot: rounds from the rebooted node's power-on to the first solved round of
    // each of its five pairs.
    let up_round = out.reboot_up_round.expect("reboot happened");
    let mut worst_resume = 0;
    for pair in Pair::all().filter(|p| p.a() == SensorId::LeftWrist) {
        let first = ranging.per_pair[pair.index()]
            .keys()
            .map(|&k| k.wrapping_sub(up_round) as i16)
            .filter(|&d| d >= 0)
            .min()
            .expect("pair ranged again after the reboot");
        println!("after reboot: pair {}-{} back after {} rounds", pair.a().name(), pair.b().name(), first);
        worst_resume = worst_resume.max(first);
    }
    assert!(worst_resume <= 2, "ranging resumes within 2 rounds, took {worst_resume}");

    // IMU: share of each node's samples that reached the browser through the gateway.
    for id in SensorId::ALL {
        let generated = &out.imu_generated[id as usize];
        let got = generated.iter().filter(|&&t| reports.has_imu(id, t)).count();
        let share = got as f64 / generated.len() as f64;
        println!("imu {}: {} of {} samples forwarded ({:.1} %)", id.name(), got, generated.len(), share * 100.0);
        assert!(share >= 0.93, "IMU forwarding of {} too lossy: {share:.3}", id.name());
    }
}

/// The same stream through the host's own `BroadcastRanging` (uip-fusion): every pair at
/// ≥ 23 Hz, RMSE ≤ 3 cm. It labels a range with its reply round without saying which of
/// the two frames of that round replied, so the truth here is the mean over both frames'
/// times, which adds up to ~1 cm of label error for a fast limb (the minimal pairing
/// above uses the exact reply time).
fn host_ranging_agrees(out: &SimOutput, duration: f64) {
    use uip_fusion::uwb::BroadcastRanging;
    let body = BodyModel::new();
    let mut host = BroadcastRanging::new();
    let mut per_pair = vec![BTreeMap::new(); PAIR_COUNT];
    for n in &out.notifications {
        let Ok((p, _)) = decode(&n.bytes) else { continue };
        let Body::Gateway(g) = p.body else { continue };
        for inner in g.packets() {
            let Body::UwbTimestamps(ts) = inner.body else { continue };
            for r in host.push(inner.node, &ts).unwrap_or_default() {
                let truth = [r.pair.a(), r.pair.b()]
                    .iter()
                    .filter_map(|&s| out.tx_times.get(&(s, r.round)))
                    .map(|&t| body.distance(r.pair.a(), r.pair.b(), t))
                    .collect::<Vec<_>>();
                if !truth.is_empty() {
                    let t = truth.iter().sum::<f64>() / truth.len() as f64;
                    per_pair[r.pair.index()].insert(r.round, (r.distance_m, t));
                }
            }
        }
    }
    let mut worst_rate = f64::INFINITY;
    let (mut sq, mut n) = (0.0, 0usize);
    for pair in Pair::all() {
        let rounds = &per_pair[pair.index()];
        worst_rate = worst_rate.min(rounds.len() as f64 / duration);
        sq += rounds.values().map(|(d, t)| (d - t).powi(2)).sum::<f64>();
        n += rounds.len();
    }
    let rmse = (sq / n.max(1) as f64).sqrt();
    println!("host BroadcastRanging: worst pair {worst_rate:.2} Hz, RMSE {:.2} cm (truth label ±1 slot), {:?}", rmse * 100.0, host.stats());
    assert!(worst_rate >= 23.0, "host ranging on the gateway stream: worst pair {worst_rate:.2} Hz");
    assert!(rmse <= 0.03, "host ranging on the gateway stream: RMSE {:.2} cm", rmse * 100.0);
    assert_eq!(host.stats().conflicts, 0, "the gateway never reports a frame two ways");
}

fn fixture_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../tests/vectors/sitl-gateway.bin")
}

/// The first 2 s of a run as length-prefixed notifications (u16 LE length + bytes).
fn short_stream() -> Vec<u8> {
    let cfg = SimConfig { seed: 0xF1C7_0002, duration_s: 2.0, ..SimConfig::default() };
    let out = Sim::new(cfg).run();
    let mut bytes = Vec::new();
    for n in &out.notifications {
        bytes.extend_from_slice(&(n.bytes.len() as u16).to_le_bytes());
        bytes.extend_from_slice(&n.bytes);
    }
    bytes
}

#[test]
fn gateway_stream_fixture_is_current() {
    let stream = short_stream();
    // Every record is a valid gateway frame.
    let mut rest = &stream[..];
    let mut records = 0;
    while !rest.is_empty() {
        let len = u16::from_le_bytes([rest[0], rest[1]]) as usize;
        let (p, used) = decode(&rest[2..2 + len]).unwrap();
        assert_eq!(used, len);
        assert!(matches!(p.body, Body::Gateway(_)));
        rest = &rest[2 + len..];
        records += 1;
    }
    assert!(records > 40, "2 s of stream holds {records} notifications");
    let path = fixture_path();
    if std::env::var_os("UIP_BLESS").is_some() || !path.exists() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &stream).unwrap();
        println!("wrote {} ({} bytes, {records} notifications)", path.display(), stream.len());
    } else {
        let on_disk = std::fs::read(&path).unwrap();
        assert!(on_disk == stream, "{} is stale: rerun with UIP_BLESS=1 and commit it", path.display());
    }
}
