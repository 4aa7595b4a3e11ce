//! Software-in-the-loop network: six [`Node`]s in simulated time (host only, `std`).
//!
//! Each virtual node runs the real [`Node`] state machine. The simulator plays the
//! hardware around it:
//!
//! - a DW1000 clock per node: its own rate error (uniform in ±`ppm_max`), a random
//!   40-bit start value (near the wrap when `start_near_wrap`), a fresh random start
//!   after a reboot;
//! - radio: a frame leaves at its TX timestamp, reaches each other node after the true
//!   flight time from [`BodyModel`], gets an RX timestamp with Gaussian noise
//!   (`rx_noise_s`, then rounded to a tick) and is lost with probability `loss`
//!   independently per receiver; a node hears nothing while it transmits, and frames
//!   that overlap at a receiver collide and are both lost;
//! - an IMU per node at 104 Hz on the node's clock, timestamps in 25 µs steps like the
//!   LSM6DSO;
//! - a status report per node every second, a power cycle of one node if asked;
//! - the BLE link of the gateway node: every notification it emits is recorded with
//!   the simulated time, as a browser would receive it.
//!
//! Deterministic for a given seed.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use glam::{DQuat, DVec3};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;
use uip_body::{Joint, Pose};
use uip_proto::twr::{DwTimestamp, COUNTER_MODULUS, SPEED_OF_LIGHT_AIR_M_S, TICK_S};
use uip_proto::{LinkQuality, SensorId, Status, SENSOR_COUNT};

use crate::timing::{airtime_s, signed_ticks};
use crate::{Actions, Config, ImuReading, Node, Role, TxRequest};

/// IMU output data rate in the simulation, Hz.
pub const IMU_ODR_HZ: f64 = 104.0;

/// The seeded generator of the simulated hardware: the same kind as the sensor
/// simulator's (`uip-sim`), from the same crates.
#[derive(Debug, Clone)]
pub struct Rng(Pcg64Mcg);

impl Rng {
    /// A generator from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Rng(Pcg64Mcg::seed_from_u64(seed))
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0.random::<f64>()
    }

    /// Standard normal.
    pub fn gauss(&mut self) -> f64 {
        StandardNormal.sample(&mut self.0)
    }
}

/// The canonical body (`uip-body`, 1.75 m) stepping in place, swaying and raising its
/// left arm every 10 s: the true node positions the radio's flight times come from.
/// Pair distances span about 0.2 to 1.7 m.
#[derive(Debug, Clone)]
pub struct BodyModel {
    body: uip_body::Body,
}

impl Default for BodyModel {
    fn default() -> Self {
        Self::new()
    }
}

impl BodyModel {
    /// The canonical body at 1.75 m.
    ///
    /// # Panics
    /// If the body compiled into `uip-body` fails to load (a build defect).
    #[must_use]
    pub fn new() -> Self {
        let body = uip_body::Body::canonical().and_then(|b| b.scaled_to_height(1.75)).expect("canonical body");
        BodyModel { body }
    }

    /// The body's pose at time `t` (s).
    fn pose(t: f64) -> Pose {
        use std::f64::consts::TAU;
        let gait = TAU * 0.9 * t; // steps in place, 0.9 Hz
        let reach = 0.5 + 0.5 * (TAU * 0.1 * t).sin(); // arm raise every 10 s, 0..1
        let lean = 0.15 * (TAU * 0.07 * t).sin(); // torso bends forward and back
        let mut p = Pose::rest(DVec3::new(0.05 * (TAU * 0.3 * t).sin(), 0.0, 0.0));
        let r = &mut p.local_rotations;
        r[Joint::Spine1.index()] = DQuat::from_rotation_x(lean);
        // Arms down from the T-pose, swinging opposite to the legs; the left arm rises.
        r[Joint::LShoulder.index()] = DQuat::from_rotation_z(-1.3 * (1.0 - reach) + 0.3 * reach) * DQuat::from_rotation_x(0.4 * gait.sin() * (1.0 - reach));
        r[Joint::RShoulder.index()] = DQuat::from_rotation_z(1.3) * DQuat::from_rotation_x(-0.4 * gait.sin());
        r[Joint::LElbow.index()] = DQuat::from_rotation_y(0.3 + 0.3 * gait.cos());
        r[Joint::LHip.index()] = DQuat::from_rotation_x(-0.5 * gait.sin().max(0.0));
        r[Joint::RHip.index()] = DQuat::from_rotation_x(-0.5 * (-gait.sin()).max(0.0));
        r[Joint::LKnee.index()] = DQuat::from_rotation_x(0.9 * gait.sin().max(0.0));
        r[Joint::RKnee.index()] = DQuat::from_rotation_x(0.9 * (-gait.sin()).max(0.0));
        p
    }

    /// Positions of the six nodes at time `t` (s), in [`SensorId`] order, metres, y up.
    #[must_use]
    pub fn positions(&self, t: f64) -> [[f64; 3]; SENSOR_COUNT] {
        let global = self.body.forward_kinematics(&Self::pose(t));
        self.body.sensor_poses(&global).map(|s| s.position_m.to_array())
    }

    /// True distance between nodes `a` and `b` at time `t`.
    #[must_use]
    pub fn distance(&self, a: SensorId, b: SensorId, t: f64) -> f64 {
        let p = self.positions(t);
        let (pa, pb) = (DVec3::from(p[a as usize]), DVec3::from(p[b as usize]));
        (pa - pb).length()
    }
}

/// Settings of one simulated run.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// PRNG seed; the run is a function of it.
    pub seed: u64,
    /// Simulated seconds.
    pub duration_s: f64,
    /// Largest clock rate error, ppm (each node draws uniformly in ±this).
    pub ppm_max: f64,
    /// Standard deviation of RX timestamp noise, seconds.
    pub rx_noise_s: f64,
    /// Probability that one receiver misses one frame.
    pub loss: f64,
    /// Start each DW1000 counter within 2 s of its 40-bit wrap.
    pub start_near_wrap: bool,
    /// The node whose BLE link is recorded, in gateway role; the others run direct.
    pub gateway: SensorId,
    /// Power a node off at the first time and on again at the second (seconds).
    pub reboot: Option<(SensorId, f64, f64)>,
    /// Notification length limit of the gateway's link (ATT MTU − 3).
    pub notify_limit: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 1,
            duration_s: 60.0,
            ppm_max: 20.0,
            rx_noise_s: 100e-12,
            loss: 0.05,
            start_near_wrap: true,
            gateway: SensorId::Pelvis,
            reboot: None,
            notify_limit: 244,
        }
    }
}

/// One BLE notification of the gateway, as the browser receives it.
#[derive(Debug, Clone)]
pub struct Notification {
    /// Simulated time it was emitted, seconds.
    pub t_s: f64,
    /// Its bytes (one `uip-proto` gateway frame).
    pub bytes: Vec<u8>,
}

/// What a run produced: the gateway stream and the ground truth to judge it.
#[derive(Debug, Clone, Default)]
pub struct SimOutput {
    /// The gateway's notifications in order.
    pub notifications: Vec<Notification>,
    /// True departure time (s) of each frame, keyed by (sender, round); the latest one
    /// wins if a round number repeats.
    pub tx_times: HashMap<(SensorId, u16), f64>,
    /// IMU sample times (node clock µs) generated by each node, in order.
    pub imu_generated: Vec<Vec<u32>>,
    /// Frames sent, delivered, lost at random, lost to collisions or deafness.
    pub frames_sent: u64,
    /// Frames delivered to a receiver.
    pub frames_delivered: u64,
    /// Frames dropped at random (`loss`).
    pub frames_lost: u64,
    /// Frames lost because they overlapped another at a receiver or it was sending.
    pub frames_collided: u64,
    /// When each collision happened (s): expected only while nodes elect a master at
    /// power-up, when two may free-run before hearing each other.
    pub collision_times: Vec<f64>,
    /// Time (s) the rebooted node was powered on again, if any.
    pub reboot_up_s: Option<f64>,
    /// The gateway's next round number when the rebooted node came back.
    pub reboot_up_round: Option<u16>,
}

#[derive(Debug, Clone)]
enum Ev {
    Timer,
    /// The armed frame's RMARKER leaves the antenna.
    TxStart(TxRequest),
    TxDone(DwTimestamp),
    Rx { frame: Vec<u8>, sender: usize, t_arrive: f64, air_id: u64 },
    Imu,
    Status,
    PowerOff,
    PowerOn,
}

struct Queued {
    t: f64,
    seq: u64,
    node: usize,
    /// Node generation the event belongs to; stale after a reboot or a timer re-arm.
    gen: u64,
    ev: Ev,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on (t, seq).
        o.t.total_cmp(&self.t).then(o.seq.cmp(&self.seq))
    }
}

struct SimNode {
    node: Node,
    alive: bool,
    /// Bumped on every power cycle: events of the old life are ignored.
    life: u64,
    /// Bumped on every timer re-arm.
    timer_gen: u64,
    rate: f64,
    offset_ticks: f64,
    boot_t: f64,
    imu_k: u64,
    /// Deaf (arming or sending) from this time ...
    busy_from: f64,
    /// ... until this time.
    busy_until: f64,
}

impl SimNode {
    fn dw(&self, t: f64) -> DwTimestamp {
        let ticks = self.offset_ticks + t * self.rate / TICK_S;
        DwTimestamp::from_ticks(ticks.floor() as u64 % COUNTER_MODULUS)
    }

    /// True time at which this node's clock reads `target`, seen from time `t`.
    fn time_of(&self, target: DwTimestamp, t: f64) -> f64 {
        t + signed_ticks(target, self.dw(t)) as f64 * TICK_S / self.rate
    }
}

/// A frame on the air, for collision checks.
struct Air {
    id: u64,
    sender: usize,
    start: f64,
    end: f64,
}

/// The simulated network.
pub struct Sim {
    cfg: SimConfig,
    rng: Rng,
    body: BodyModel,
    nodes: Vec<SimNode>,
    queue: BinaryHeap<Queued>,
    seq: u64,
    air: Vec<Air>,
    air_seq: u64,
    out: SimOutput,
}

impl Sim {
    /// A network of six nodes, not yet started.
    #[must_use]
    pub fn new(cfg: SimConfig) -> Self {
        let mut rng = Rng::new(cfg.seed);
        let nodes = SensorId::ALL
            .iter()
            .map(|&id| {
                let rate = 1.0 + (2.0 * rng.uniform() - 1.0) * cfg.ppm_max * 1e-6;
                SimNode {
                    node: Node::new(node_config(&cfg, id)),
                    alive: false,
                    life: 0,
                    timer_gen: 0,
                    rate,
                    offset_ticks: 0.0,
                    boot_t: 0.0,
                    imu_k: 0,
                    busy_from: f64::NEG_INFINITY,
                    busy_until: f64::NEG_INFINITY,
                }
            })
            .collect();
        let out = SimOutput { imu_generated: vec![Vec::new(); SENSOR_COUNT], ..SimOutput::default() };
        Sim { cfg, rng, body: BodyModel::new(), nodes, queue: BinaryHeap::new(), seq: 0, air: Vec::new(), air_seq: 0, out }
    }

    /// Runs the whole simulation and returns what it produced.
    #[must_use]
    pub fn run(mut self) -> SimOutput {
        for i in 0..SENSOR_COUNT {
            // Nodes come up within the first 50 ms, in any order.
            let t = 0.05 * self.rng.uniform();
            self.push(t, i, Ev::PowerOn);
        }
        if let Some((id, down, up)) = self.cfg.reboot {
            self.push(down, id as usize, Ev::PowerOff);
            self.push(up, id as usize, Ev::PowerOn);
        }
        while let Some(q) = self.queue.pop() {
            if q.t > self.cfg.duration_s {
                break;
            }
            self.step(q);
        }
        self.out
    }

    fn push(&mut self, t: f64, node: usize, ev: Ev) {
        let gen = match ev {
            Ev::PowerOn | Ev::PowerOff => u64::MAX,
            Ev::Timer => self.nodes[node].timer_gen,
            _ => self.nodes[node].life,
        };
        self.seq += 1;
        self.queue.push(Queued { t, seq: self.seq, node, gen, ev });
    }

    fn step(&mut self, q: Queued) {
        let i = q.node;
        let t = q.t;
        match q.ev {
            Ev::PowerOn => return self.power_on(i, t),
            Ev::PowerOff => {
                let n = &mut self.nodes[i];
                n.alive = false;
                n.life += 1;
                n.timer_gen += 1;
                return;
            }
            _ => {}
        }
        let n = &self.nodes[i];
        let current = match q.ev {
            Ev::Timer => q.gen == n.timer_gen,
            _ => q.gen == n.life,
        };
        if !n.alive || !current {
            return;
        }
        match q.ev {
            Ev::Timer => {
                let now = self.nodes[i].dw(t);
                let a = self.nodes[i].node.on_timer(now);
                self.apply(i, t, a);
            }
            Ev::TxStart(req) => self.transmit(i, t, req),
            Ev::TxDone(ts) => {
                let a = self.nodes[i].node.on_tx_done(ts);
                self.apply(i, t, a);
            }
            Ev::Rx { frame, sender, t_arrive, air_id } => self.receive(i, t, &frame, sender, t_arrive, air_id),
            Ev::Imu => self.imu(i, t),
            Ev::Status => {
                let n = &mut self.nodes[i];
                let uptime_ms = ((t - n.boot_t) * 1e3) as u32;
                n.node.on_status(Status { battery_mv: 3900, battery_percent: 80, uptime_ms, ..Status::default() });
                self.drain(i, t);
                self.push(t + 1.0, i, Ev::Status);
            }
            Ev::PowerOn | Ev::PowerOff => {}
        }
    }

    fn power_on(&mut self, i: usize, t: f64) {
        let start_ticks = if self.cfg.start_near_wrap {
            COUNTER_MODULUS as f64 - (2.0 / TICK_S) * self.rng.uniform()
        } else {
            self.rng.uniform() * COUNTER_MODULUS as f64
        };
        let id = SensorId::ALL[i];
        let cfg = node_config(&self.cfg, id);
        let n = &mut self.nodes[i];
        n.life += 1;
        n.timer_gen += 1;
        n.alive = true;
        n.node = Node::new(cfg);
        n.boot_t = t;
        n.imu_k = 0;
        n.busy_from = f64::NEG_INFINITY;
        n.busy_until = f64::NEG_INFINITY;
        // The counter reads start_ticks at power-on.
        n.offset_ticks = start_ticks - t * n.rate / TICK_S;
        if self.cfg.reboot.is_some_and(|(r, _, up)| r == id && (t - up).abs() < 1e-9) {
            self.out.reboot_up_s = Some(t);
            self.out.reboot_up_round = Some(self.nodes[self.cfg.gateway as usize].node.round());
        }
        // DW1000 and IMU bring-up take a few milliseconds.
        let now = self.nodes[i].dw(t + 0.005);
        let a = self.nodes[i].node.start(now);
        self.apply(i, t + 0.005, a);
        let phase = 1.0 / IMU_ODR_HZ * self.rng.uniform();
        self.push(t + 0.01 + phase, i, Ev::Imu);
        let t_status = t + 0.5 + 0.5 * self.rng.uniform();
        self.push(t_status, i, Ev::Status);
    }

    /// Carries out a node's actions.
    fn apply(&mut self, i: usize, t: f64, a: Actions) {
        if let Some(req) = a.transmit {
            let n = &mut self.nodes[i];
            let t_tx = n.time_of(req.tx_timestamp, t);
            // The radio leaves receive mode while it loads and sends the frame.
            let (_, after) = airtime_s(req.frame().len());
            n.busy_from = t;
            n.busy_until = t_tx + after;
            self.push(t_tx, i, Ev::TxStart(req));
        }
        if let Some(w) = a.wake_at {
            let n = &mut self.nodes[i];
            n.timer_gen += 1;
            let tw = n.time_of(w, t).max(t);
            self.push(tw, i, Ev::Timer);
        }
        self.drain(i, t);
    }

    fn drain(&mut self, i: usize, t: f64) {
        let mut buf = [0u8; 512];
        while let Some(len) = self.nodes[i].node.pop_notification(&mut buf) {
            if i == self.cfg.gateway as usize {
                self.out.notifications.push(Notification { t_s: t, bytes: buf[..len].to_vec() });
            }
        }
    }

    fn transmit(&mut self, i: usize, t: f64, req: TxRequest) {
        self.out.frames_sent += 1;
        self.out.tx_times.insert((SensorId::ALL[i], req.round), t);
        let (before, after) = airtime_s(req.frame().len());
        self.air_seq += 1;
        let air_id = self.air_seq;
        self.air.retain(|a| a.end > t - 0.01);
        self.air.push(Air { id: air_id, sender: i, start: t - before, end: t + after });
        let sender = SensorId::ALL[i];
        for j in 0..SENSOR_COUNT {
            if j == i {
                continue;
            }
            let d = self.body.distance(sender, SensorId::ALL[j], t);
            let t_arrive = t + d / SPEED_OF_LIGHT_AIR_M_S;
            // The RX interrupt comes at the end of the frame.
            let ev = Ev::Rx { frame: req.frame().to_vec(), sender: i, t_arrive, air_id };
            self.push(t_arrive + after, j, ev);
        }
        // TX done at the end of the frame.
        self.push(t + after, i, Ev::TxDone(req.tx_timestamp));
    }

    fn receive(&mut self, j: usize, t: f64, frame: &[u8], sender: usize, t_arrive: f64, air_id: u64) {
        let (before, _) = airtime_s(frame.len());
        let start = t_arrive - before;
        let collided = self
            .air
            .iter()
            .any(|a| a.id != air_id && a.sender != j && a.start < t && a.end > start)
            || (self.nodes[j].busy_from < t && self.nodes[j].busy_until > start);
        if collided {
            self.out.frames_collided += 1;
            self.out.collision_times.push(t);
            return;
        }
        if self.rng.uniform() < self.cfg.loss {
            self.out.frames_lost += 1;
            return;
        }
        let _ = sender;
        let n = &self.nodes[j];
        let ticks = n.offset_ticks + t_arrive * n.rate / TICK_S + self.rng.gauss() * self.cfg.rx_noise_s / TICK_S;
        let rx_ts = DwTimestamp::from_ticks(ticks.round() as u64 % COUNTER_MODULUS);
        self.out.frames_delivered += 1;
        let a = self.nodes[j].node.on_uwb_rx(frame, rx_ts, LinkQuality(200));
        self.apply(j, t, a);
    }

    fn imu(&mut self, i: usize, t: f64) {
        let n = &mut self.nodes[i];
        let local_s = (t - n.boot_t) * n.rate;
        // LSM6DSO timestamps count 25 µs ticks.
        let t_us = ((local_s * 1e6 / 25.0).round() as u64 * 25) as u32;
        let k = n.imu_k as f64;
        let acc = [(2000.0 * (0.3 * k).sin()) as i16, (2000.0 * (0.2 * k).cos()) as i16, 2048];
        let gyr = [(n.imu_k % 30000) as i16, -((n.imu_k % 1000) as i16), i as i16];
        n.node.on_imu_sample(ImuReading { t_us, acc, gyr });
        n.imu_k += 1;
        self.out.imu_generated[i].push(t_us);
        let next = t + 1.0 / (IMU_ODR_HZ * n.rate);
        self.push(next, i, Ev::Imu);
    }
}

fn node_config(cfg: &SimConfig, id: SensorId) -> Config {
    let role = if id == cfg.gateway { Role::Gateway } else { Role::Direct };
    let mut c = Config::new(id, role);
    c.notify_limit = cfg.notify_limit;
    c
}
