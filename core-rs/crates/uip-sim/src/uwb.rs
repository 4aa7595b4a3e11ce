//! Broadcast UWB ranging at the DW1000 timestamp level.
//!
//! Every round each node transmits once, in slot order (slot = node id), with a delayed
//! transmission whose time is truncated to 512 ticks; every other node timestamps the
//! frame's arrival on its own drifting, wrapping 40-bit counter. A node's report holds
//! its frame's round and TX timestamp and the RX timestamp (and round) of the latest
//! frame it heard from each peer. Pair (i < j) is then one asymmetric DS-TWR exchange
//! over two rounds: i's frame of round r, j's frame of round r, i's frame of round r+1.
//!
//! Noise is put where the DW1000 has it, on RX timestamps (leading-edge detection);
//! scheduled TX timestamps are exact. For that exchange the solved time of flight is
//! `Σ c_k · rx_k` plus TX terms with `c = [(Rb+Db)/S, Da/S, Ra/S]` for
//! `[a_rx2, b_rx1, b_rx3]`, which sum to 1 (so a common NLOS delay passes through
//! one to one) and whose norm depends only on the slot gap. Each RX timestamp of link
//! (i, j) gets Gaussian noise `σ_Eq11(c_ij) / |c|` (less the tick-rounding variance),
//! so the DS-TWR range noise is exactly the paper's σ0/σ1 (Eq. 11).

use uip_proto::twr::{DsTwrExchange, DwTimestamp, DELAYED_TX_GRANULARITY, METRES_PER_TICK, SPEED_OF_LIGHT_AIR_M_S};
use uip_proto::{LinkQuality, Pair, RangeEntry, RxEntry, SensorId, UwbDistances, UwbTimestamps, SENSOR_COUNT};

use crate::clock::NodeClocks;
use crate::kinematics::Kinematics;
use crate::rng::{chance, gauss, uniform, SimRng};
use crate::{SimConfig, UwbOutput};

/// Ground truth of one pair's DS-TWR exchange (started by the lower id in round
/// `round`, completed in the next round).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UwbExchangeTruth {
    /// Wire round number of the exchange's first frame.
    pub round: u16,
    /// Round index from the start of the stream (does not wrap).
    pub round_index: usize,
    /// The pair; `a` initiates.
    pub pair: Pair,
    /// True time of the responder's (`b`'s) transmission, seconds.
    pub time_s: f64,
    /// What an ideal DS-TWR solve of this exchange measures: the coefficient-weighted
    /// mean of the true distances at the three emissions, metres.
    pub distance_m: f64,
    /// Occluded fraction of the pair's line at `time_s`.
    pub occluded_fraction: f64,
    /// `occluded_fraction >= uwb_nlos_threshold` (Eq. 11's σ1 applies).
    pub nlos: bool,
    /// Standard deviation of the solved range's noise, metres (Eq. 11 σ when the
    /// occlusion state held through the exchange; tick rounding included).
    pub sigma_m: f64,
    /// Mean NLOS excess of the solved range, metres (0 in line of sight).
    pub bias_m: f64,
    /// All three receptions happened, so the host (or node) can solve it.
    pub complete: bool,
}

/// One reception of a frame.
#[derive(Debug, Clone, Copy)]
struct Rx {
    /// RX timestamp, receiver's clock, not wrapped.
    ticks: u64,
    quality: LinkQuality,
    /// True distance at emission, metres.
    distance_m: f64,
    /// Standard deviation of this timestamp's noise, metres.
    sigma_m: f64,
    /// NLOS excess, metres.
    bias_m: f64,
}

/// What a node puts into its frame (and reports to the host) in one round.
#[derive(Debug, Clone, Copy)]
pub(crate) enum UwbReport {
    Timestamps(UwbTimestamps),
    Distances(UwbDistances),
}

/// The outcome of one round.
#[derive(Debug, Clone)]
pub(crate) struct Round {
    pub wire_round: u16,
    /// True transmission time of each node's frame.
    pub tx_time_s: [f64; SENSOR_COUNT],
    /// `received[tx][rx]`: node `rx` decoded node `tx`'s frame.
    pub received: [[bool; SENSOR_COUNT]; SENSOR_COUNT],
    /// Each node's report, `None` when it has nothing to say.
    pub reports: [Option<UwbReport>; SENSOR_COUNT],
}

/// Receptions of one round: `[tx][rx]`.
type Receptions = [[Option<Rx>; SENSOR_COUNT]; SENSOR_COUNT];

/// What the next round needs of the previous one.
struct PrevRound {
    tx_ticks: [u64; SENSOR_COUNT],
    rx: Receptions,
    tx_time: [f64; SENSOR_COUNT],
}

/// DS-TWR timestamp coefficients `[a_rx2, b_rx1, b_rx3]` of pair (i < j) for the
/// nominal schedule: `Ra = Db = gap`, `Da = Rb = round - gap`.
fn coefficients(i: usize, j: usize, config: &SimConfig) -> [f64; 3] {
    let gap = (j - i) as f64 * config.uwb_slot_s;
    let long = config.uwb_round_s - gap;
    let s = 2.0 * config.uwb_round_s;
    [(long + gap) / s, long / s, gap / s]
}

fn norm(c: &[f64; 3]) -> f64 {
    c.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Variance of rounding a timestamp to whole ticks, in metres².
const TICK_ROUNDING_VAR_M2: f64 = METRES_PER_TICK * METRES_PER_TICK / 12.0;

/// Simulates all rounds that fit in the motion; returns them and the exchange truth.
pub(crate) fn simulate(
    kin: &Kinematics,
    clocks: &[NodeClocks; SENSOR_COUNT],
    config: &SimConfig,
    rng: &mut SimRng,
) -> (Vec<Round>, Vec<UwbExchangeTruth>) {
    let n = SENSOR_COUNT;
    // The first node's clock paces the rounds; everyone else slaves to its frames.
    let period = config.uwb_round_s / (1.0 + clocks[0].dw_ppm * 1e-6);
    let phase = uniform(rng, 0.0, config.uwb_round_s);
    let first_wire_round = uniform(rng, 0.0, 65536.0) as u16;
    let last_slot = (n - 1) as f64 * config.uwb_slot_s;
    let count = if kin.duration_s >= phase + last_slot {
        ((kin.duration_s - phase - last_slot) / period).floor() as usize + 1
    } else {
        0
    };
    // rx_norm[i][j]: |c| of the pair, per link direction (same for both).
    let mut rx_norm = [[1.0; SENSOR_COUNT]; SENSOR_COUNT];
    for pair in Pair::all() {
        let (i, j) = (pair.a().index(), pair.b().index());
        let c = norm(&coefficients(i, j, config));
        rx_norm[i][j] = c;
        rx_norm[j][i] = c;
    }

    let mut rounds = Vec::with_capacity(count);
    let mut truth = Vec::with_capacity(count.saturating_sub(1) * 15);
    // Latest frame each node heard from each peer: (round index, wire round, rx).
    let mut last_heard: [[Option<(usize, u16, Rx)>; SENSOR_COUNT]; SENSOR_COUNT] = [[None; SENSOR_COUNT]; SENSOR_COUNT];
    // Previous round's TX ticks and receptions, for the distances and the truth.
    let mut prev: Option<PrevRound> = None;

    for r in 0..count {
        let wire_round = first_wire_round.wrapping_add(r as u16);
        let start = phase + r as f64 * period;
        let mut tx_ticks = [0u64; SENSOR_COUNT];
        let mut tx_time = [0.0; SENSOR_COUNT];
        let mut rx: Receptions = [[None; SENSOR_COUNT]; SENSOR_COUNT];
        let mut reports: [Option<UwbReport>; SENSOR_COUNT] = [None; SENSOR_COUNT];

        for (sender, clk) in clocks.iter().enumerate() {
            // Delayed TX: the node asks for its slot time on its own counter; the chip
            // ignores the low 9 bits.
            let wanted = clk.dw_ticks(start + sender as f64 * config.uwb_slot_s);
            let sched = (wanted as u64) / DELAYED_TX_GRANULARITY * DELAYED_TX_GRANULARITY;
            let t_tx = clk.true_time_of_dw_ticks(sched as f64);
            tx_ticks[sender] = sched;
            tx_time[sender] = t_tx;

            // The report that rides this frame (built before this frame's receptions).
            reports[sender] = match config.uwb_output {
                UwbOutput::Timestamps => {
                    let mut rep = UwbTimestamps::new(wire_round, DwTimestamp::from_ticks(sched));
                    for (peer, heard) in last_heard[sender].iter().enumerate() {
                        if let Some((_, peer_round, h)) = *heard {
                            // Cannot overflow: at most five peers.
                            let _ = rep.push(RxEntry { peer: SensorId::ALL[peer], peer_round, rx: DwTimestamp::from_ticks(h.ticks), quality: h.quality });
                        }
                    }
                    Some(UwbReport::Timestamps(rep))
                }
                UwbOutput::Distances => node_ranges(sender, wire_round, &prev, &rx, &tx_ticks),
            };

            // Receptions of this frame.
            for (receiver, rclk) in clocks.iter().enumerate() {
                if receiver == sender {
                    continue;
                }
                let (a, b) = (SensorId::ALL[sender], SensorId::ALL[receiver]);
                let Some(pair) = Pair::new(a, b) else { continue };
                let occ = kin.occluded_at(pair, t_tx);
                let nlos = occ >= config.uwb_nlos_threshold;
                let sigma = if nlos { config.uwb_sigma_nlos_m } else { config.uwb_sigma_los_m };
                let sigma_rx = ((sigma / rx_norm[sender][receiver]).powi(2) - TICK_ROUNDING_VAR_M2).max(0.0).sqrt();
                let bias = if nlos { config.uwb_nlos_bias_per_fraction_m * occ } else { 0.0 };
                // Draws happen whether or not the frame is lost, keeping streams aligned.
                let lost = chance(rng, if nlos { config.uwb_rx_loss_nlos } else { config.uwb_rx_loss_los });
                let noise = gauss(rng, sigma_rx);
                let q_mean = config.link_quality_los + (config.link_quality_occluded - config.link_quality_los) * occ;
                let q = (q_mean + gauss(rng, config.link_quality_sigma)).round().clamp(1.0, 255.0) as u8;
                if lost {
                    continue;
                }
                let d = kin.distance_at(a, b, t_tx);
                let arrival = t_tx + (d + bias + noise) / SPEED_OF_LIGHT_AIR_M_S;
                let ticks = rclk.dw_ticks(arrival).round() as u64;
                rx[sender][receiver] = Some(Rx { ticks, quality: LinkQuality(q), distance_m: d, sigma_m: sigma_rx, bias_m: bias });
            }
            for receiver in 0..n {
                if let Some(h) = rx[sender][receiver] {
                    last_heard[receiver][sender] = Some((r, wire_round, h));
                }
            }
        }

        // Truth of the exchanges that started last round and completed in this one.
        if let Some(PrevRound { rx: prx, tx_time: ptime, .. }) = &prev {
            for pair in Pair::all() {
                let (i, j) = (pair.a().index(), pair.b().index());
                let c = coefficients(i, j, config);
                // [a_rx2, b_rx1, b_rx3] = [j→i round r-1, i→j round r-1, i→j round r].
                let events = [prx[j][i], prx[i][j], rx[i][j]];
                let complete = events.iter().all(Option::is_some);
                let t_b = ptime[j];
                let occ = kin.occluded_at(pair, t_b);
                // Lost receptions still have a true distance; recompute it for them.
                let times = [ptime[j], ptime[i], tx_time[i]];
                let mut distance = 0.0;
                let mut bias = 0.0;
                let mut var = 0.0;
                for k in 0..3 {
                    let (d, s, b) = match events[k] {
                        Some(e) => (e.distance_m, e.sigma_m, e.bias_m),
                        None => {
                            let occ_k = kin.occluded_at(pair, times[k]);
                            let nlos_k = occ_k >= config.uwb_nlos_threshold;
                            let sig = if nlos_k { config.uwb_sigma_nlos_m } else { config.uwb_sigma_los_m };
                            let s = ((sig / rx_norm[i][j]).powi(2) - TICK_ROUNDING_VAR_M2).max(0.0).sqrt();
                            let b = if nlos_k { config.uwb_nlos_bias_per_fraction_m * occ_k } else { 0.0 };
                            (kin.distance_at(pair.a(), pair.b(), times[k]), s, b)
                        }
                    };
                    distance += c[k] * d;
                    bias += c[k] * b;
                    var += c[k] * c[k] * (s * s + TICK_ROUNDING_VAR_M2);
                }
                truth.push(UwbExchangeTruth {
                    round: wire_round.wrapping_sub(1),
                    round_index: r - 1,
                    pair,
                    time_s: t_b,
                    distance_m: distance,
                    occluded_fraction: occ,
                    nlos: occ >= config.uwb_nlos_threshold,
                    sigma_m: var.sqrt(),
                    bias_m: bias,
                    complete,
                });
            }
        }

        let received = rx.map(|row| row.map(|e| e.is_some()));
        rounds.push(Round { wire_round, tx_time_s: tx_time, received, reports });
        prev = Some(PrevRound { tx_ticks, rx, tx_time });
    }
    (rounds, truth)
}

/// Ranges node `b` solves when it transmits in round r (its UWB output in distances
/// mode): for every lower peer `a`, the exchange of round r-1 (a's frame r-1, b's frame
/// r-1, a's frame r), if all three frames got through. Frames of round r from lower
/// peers were already received (`rx`, earlier slots).
fn node_ranges(
    b: usize,
    wire_round: u16,
    prev: &Option<PrevRound>,
    rx: &Receptions,
    tx_ticks: &[u64; SENSOR_COUNT],
) -> Option<UwbReport> {
    let PrevRound { tx_ticks: ptx, rx: prx, .. } = prev.as_ref()?;
    let mut out = UwbDistances::new(wire_round.wrapping_sub(1));
    for a in 0..b {
        let (Some(b_rx1), Some(a_rx2), Some(b_rx3)) = (prx[a][b], prx[b][a], rx[a][b]) else { continue };
        // a's TX of this round, carried in a's frame that b just received.
        let a_tx3 = tx_ticks[a];
        let ex = DsTwrExchange {
            a_tx1: DwTimestamp::from_ticks(ptx[a]),
            b_rx1: DwTimestamp::from_ticks(b_rx1.ticks),
            b_tx2: DwTimestamp::from_ticks(ptx[b]),
            a_rx2: DwTimestamp::from_ticks(a_rx2.ticks),
            a_tx3: DwTimestamp::from_ticks(a_tx3),
            b_rx3: DwTimestamp::from_ticks(b_rx3.ticks),
        };
        let Some(d) = ex.distance_m() else { continue };
        let mm = (d * 1000.0).round().clamp(0.0, u16::MAX as f64) as u16;
        let _ = out.push(RangeEntry { peer: SensorId::ALL[a], distance_mm: mm, quality: b_rx3.quality });
    }
    (!out.entries().is_empty()).then_some(UwbReport::Distances(out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use uip_proto::twr::{ds_twr_tof_ticks, TICK_S};

    /// An exchange between pair (i, j) on the nominal schedule with true flight time
    /// `tof_s`, built on clocks that read true time exactly.
    fn exchange(i: usize, j: usize, tof_s: f64, config: &SimConfig) -> [f64; 6] {
        let t_i = i as f64 * config.uwb_slot_s;
        let t_j = j as f64 * config.uwb_slot_s;
        let t_i2 = t_i + config.uwb_round_s;
        // [a_tx1, b_rx1, b_tx2, a_rx2, a_tx3, b_rx3] in ticks.
        [t_i, t_i + tof_s, t_j, t_j + tof_s, t_i2, t_i2 + tof_s].map(|t| 1e6 + t / TICK_S)
    }

    /// The time of flight of `e` in (fractional) ticks, by the one DS-TWR solver; the
    /// formula is homogeneous, so solving in milli-ticks keeps the fraction.
    fn tof_ticks(e: &[f64; 6]) -> f64 {
        let m = e.map(|t| (t * 1000.0).round() as u64);
        ds_twr_tof_ticks(m[3] - m[0], m[4] - m[3], m[5] - m[2], m[2] - m[1]).unwrap() / 1000.0
    }

    #[test]
    fn rx_coefficients_are_the_ds_twr_sensitivities() {
        let config = SimConfig::default();
        for (i, j) in [(0, 1), (0, 5), (2, 4), (4, 5)] {
            let c = coefficients(i, j, &config);
            assert!((c.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let base = exchange(i, j, 4e-9, &config);
            let t0 = tof_ticks(&base);
            // Perturb each RX timestamp by 100 ticks: [a_rx2, b_rx1, b_rx3] = [3, 1, 5].
            for (k, idx) in [3usize, 1, 5].into_iter().enumerate() {
                let mut e = base;
                e[idx] += 100.0;
                let sens = (tof_ticks(&e) - t0) / 100.0;
                assert!((sens - c[k]).abs() < 1e-4, "pair ({i},{j}) rx {idx}: {sens} vs {}", c[k]);
            }
            // TX timestamps (exact in the model) would matter too, but are not noisy.
            assert!((t0 * TICK_S - 4e-9).abs() < 1e-13);
        }
    }

    #[test]
    fn the_proto_exchange_solves_the_nominal_schedule() {
        let config = SimConfig::default();
        let e = exchange(1, 3, 5e-9, &config).map(|t| DwTimestamp::from_ticks(t.round() as u64));
        let ex = DsTwrExchange { a_tx1: e[0], b_rx1: e[1], b_tx2: e[2], a_rx2: e[3], a_tx3: e[4], b_rx3: e[5] };
        let d = ex.distance_m().unwrap();
        assert!((d - 5e-9 * SPEED_OF_LIGHT_AIR_M_S).abs() < 0.01);
    }
}
