//! The node protocol state machine: one ranging round clock, one UWB frame per round,
//! BLE packets out.
//!
//! [`Node`] owns no hardware. The firmware (or the SITL simulator) feeds it events and
//! carries out the [`Actions`] it returns:
//!
//! | event                          | when                                             |
//! |--------------------------------|--------------------------------------------------|
//! | [`Node::start`]                | once, after the radio is up                      |
//! | [`Node::on_timer`]             | when the DW1000 clock reaches `Actions::wake_at` |
//! | [`Node::on_uwb_rx`]            | a good frame arrived (RXFCG)                     |
//! | [`Node::on_tx_done`]           | the armed frame left (TXFRS)                     |
//! | [`Node::on_tx_failed`]         | the DW1000 refused the delayed TX (HPDWARN)      |
//! | [`Node::on_imu_sample`]        | per IMU sample read from the FIFO                |
//! | [`Node::on_status`]            | about once a second                              |
//!
//! Actions: arm a delayed transmission of `transmit.frame()` at `transmit.dx_time`
//! (then return to receive), re-arm the one timer at `wake_at`, and drain
//! `notifications` BLE notifications with [`Node::pop_notification`].
//!
//! Round synchronisation: a node follows the round clock of the lowest-numbered node it
//! has heard in the last [`SYNC_TIMEOUT_ROUNDS`] rounds, if that node is below itself,
//! re-aligning to every frame from it (ids below come earlier in the round, so their
//! frames precede its own slot). A node that hears no lower node free-runs as round
//! master. A (re)booted node listens first ([`LISTEN_BASE_TICKS`] + one slot per id) and
//! joins the first frame it hears, whatever its sender, adopting its round number, so
//! a rebooted node 0 rejoins the running network instead of restarting it.

use uip_proto::twr::{DwTimestamp, DEFAULT_ANTENNA_DELAY};
use uip_proto::{
    AccelRange, Body, BoundedList, ErrorFlags, GyroRange, ImuBatch, ImuSample, LinkQuality, Packet, RxEntry,
    SensorId, Status, UwbTimestamps, MAX_IMU_SAMPLES, SENSOR_COUNT,
};

use crate::frame::{prev_tx_encodable, FrameImu, FrameSample, RangingFrame, MAX_FRAME_IMU_SAMPLES, MAX_FRAME_LEN};
use crate::outbox::{Outbox, OutboxStats, Role};
use crate::timing::{
    offset, signed_ticks, truncate_to_tx_granularity, LISTEN_BASE_TICKS, MIN_TX_MARGIN_TICKS,
    PREPARE_LEAD_TICKS, ROUND_TICKS, SLOT_TICKS, SYNC_TIMEOUT_ROUNDS, TICKS_PER_MS,
};

/// RX entries older than this many rounds are left out of a report.
pub const MAX_REPORT_AGE_ROUNDS: u16 = 3;
/// A timer call this early (0.2 ms) before the prepare time is taken as on time.
const EARLY_TOLERANCE_TICKS: i64 = (TICKS_PER_MS / 5) as i64;
/// Assumed delay from a frame's RX timestamp to its `on_uwb_rx` call.
const RX_PROCESSING_TICKS: i64 = TICKS_PER_MS as i64;
/// Own IMU samples kept for the BLE batch (0.6 s at 104 Hz).
const OWN_IMU_CAPACITY: usize = 64;
/// A gateway forgets a peer not heard for this many rounds (it may have rebooted).
const GATEWAY_FORGET_ROUNDS: u32 = 8;
/// A peer's IMU clock that jumps back by more than this rebooted.
const IMU_REBOOT_JUMP_US: i32 = 1_000_000;

/// Fixed settings of a node.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// This node's id, which is also its slot in the round.
    pub id: SensorId,
    /// Whether its BLE link forwards the whole body or only itself.
    pub role: Role,
    /// TX antenna delay in ticks, as programmed into `TX_ANTD` (from calibration). The
    /// DW1000 adds it to the delayed TX time to form the TX timestamp.
    pub tx_antenna_delay: u16,
    /// Longest BLE notification in bytes (ATT MTU − 3); see
    /// [`Node::set_notify_limit`].
    pub notify_limit: usize,
}

impl Config {
    /// Settings for node `id` in `role`, default antenna delay (half of the vendor's
    /// 16436 each way), 244-byte notifications (ATT MTU 247).
    #[must_use]
    pub const fn new(id: SensorId, role: Role) -> Self {
        Config { id, role, tx_antenna_delay: DEFAULT_ANTENNA_DELAY / 2, notify_limit: 244 }
    }
}

/// One IMU sample with its time on the node clock (LSM6DS FIFO timestamp, µs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImuReading {
    /// Node clock in microseconds (wrapping).
    pub t_us: u32,
    /// Accelerometer, raw counts.
    pub acc: [i16; 3],
    /// Gyroscope, raw counts.
    pub gyr: [i16; 3],
}

/// A frame to send with a delayed transmission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TxRequest {
    /// Round this frame belongs to.
    pub round: u16,
    /// Value for `DX_TIME` (low nine bits zero).
    pub dx_time: DwTimestamp,
    /// The TX timestamp the frame will get (`dx_time` + antenna delay), already
    /// written into the frame.
    pub tx_timestamp: DwTimestamp,
    len: u8,
    buf: [u8; MAX_FRAME_LEN],
}

impl TxRequest {
    /// Frame payload for the TX buffer (the DW1000 appends the 2-byte FCS, so
    /// `TX_FCTRL.TFLEN` = `frame().len() + 2`).
    #[must_use]
    pub fn frame(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

/// What the caller must do after an event.
#[must_use]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Actions {
    /// Arm this delayed transmission (then go back to receive).
    pub transmit: Option<TxRequest>,
    /// Call [`Node::on_timer`] when the DW1000 clock reaches this time (replaces any
    /// earlier request). `None` only before [`Node::start`].
    pub wake_at: Option<DwTimestamp>,
    /// BLE notifications waiting in [`Node::pop_notification`].
    pub notifications: usize,
}

/// Where the node's round clock comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SyncState {
    /// Not started.
    Off,
    /// Just booted: listening for a running network.
    Listening,
    /// Hears no lower node: free-running, others follow it.
    Master,
    /// Aligned to frames of this lower node.
    Following(SensorId),
}

/// Event counters, for the status LED and debugging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodeStats {
    /// Good frames received.
    pub frames_rx: u32,
    /// Frames that did not decode (another network, corruption past the FCS).
    pub frames_bad: u32,
    /// Frames carrying this node's own id: two nodes are configured alike.
    pub frames_own_id: u32,
    /// Frames transmitted.
    pub tx_done: u32,
    /// Rounds skipped because the timer came too late to arm the transmission.
    pub tx_late: u32,
    /// Transmissions the radio refused.
    pub tx_failed: u32,
    /// Times the node switched sync source or joined a network.
    pub resyncs: u32,
}

#[derive(Debug, Clone, Copy)]
struct Heard {
    round: u16,
    rx: DwTimestamp,
    quality: LinkQuality,
    /// Value of `Node::epoch` when heard.
    epoch: u32,
}

#[derive(Debug, Clone, Copy)]
struct Armed {
    round: u16,
    tx: DwTimestamp,
    report: UwbTimestamps,
}

#[derive(Debug, Clone, Copy, Default)]
struct GatewayPeer {
    report_round: Option<u16>,
    imu_t: Option<u32>,
    epoch: u32,
    imu_seq: u16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Off,
    Listening { until: DwTimestamp },
    Running,
}

/// The protocol state of one node. About 7 KB; keep it in a `StaticCell`.
pub struct Node {
    cfg: Config,
    state: State,
    source: Option<SensorId>,
    /// Round of this node's next transmission.
    next_round: u16,
    /// Start (slot-0 time) of `next_round`, node's DW1000 clock.
    next_start: DwTimestamp,
    /// Rounds this node has passed through since boot (never renumbered).
    epoch: u32,
    latest: [Option<Heard>; SENSOR_COUNT],
    armed: Option<Armed>,
    last_tx: Option<(u16, DwTimestamp)>,
    accel_range: AccelRange,
    gyro_range: GyroRange,
    /// The newest samples, for the next frame.
    window: BoundedList<ImuReading, MAX_FRAME_IMU_SAMPLES>,
    /// Samples since the last round, for this node's own BLE batches.
    own_imu: BoundedList<ImuReading, OWN_IMU_CAPACITY>,
    last_imu_t: Option<u32>,
    overflow_frame: bool,
    overflow_ble: bool,
    own_imu_seq: u16,
    status_seq: u16,
    gw: [GatewayPeer; SENSOR_COUNT],
    outbox: Outbox,
    stats: NodeStats,
}

impl Node {
    /// A node that does nothing until [`Node::start`].
    #[must_use]
    pub const fn new(cfg: Config) -> Self {
        const NO_PEER: GatewayPeer = GatewayPeer { report_round: None, imu_t: None, epoch: 0, imu_seq: 0 };
        const ZERO: ImuReading = ImuReading { t_us: 0, acc: [0; 3], gyr: [0; 3] };
        Node {
            cfg,
            state: State::Off,
            source: None,
            next_round: 0,
            next_start: DwTimestamp::ZERO,
            epoch: 0,
            latest: [None; SENSOR_COUNT],
            armed: None,
            last_tx: None,
            accel_range: AccelRange::G16,
            gyro_range: GyroRange::Dps2000,
            window: BoundedList::new(ZERO),
            own_imu: BoundedList::new(ZERO),
            last_imu_t: None,
            overflow_frame: false,
            overflow_ble: false,
            own_imu_seq: 0,
            status_seq: 0,
            gw: [NO_PEER; SENSOR_COUNT],
            outbox: Outbox::new(cfg.id, cfg.role, cfg.notify_limit),
            stats: NodeStats {
                frames_rx: 0,
                frames_bad: 0,
                frames_own_id: 0,
                tx_done: 0,
                tx_late: 0,
                tx_failed: 0,
                resyncs: 0,
            },
        }
    }

    /// Settings.
    #[must_use]
    pub const fn config(&self) -> &Config {
        &self.cfg
    }

    /// Round number of this node's next transmission.
    #[must_use]
    pub const fn round(&self) -> u16 {
        self.next_round
    }

    /// Where the round clock comes from.
    #[must_use]
    pub const fn sync_state(&self) -> SyncState {
        match self.state {
            State::Off => SyncState::Off,
            State::Listening { .. } => SyncState::Listening,
            State::Running => match self.source {
                Some(s) => SyncState::Following(s),
                None => SyncState::Master,
            },
        }
    }

    /// Event counters.
    #[must_use]
    pub const fn stats(&self) -> NodeStats {
        self.stats
    }

    /// Drop counters of the BLE side.
    #[must_use]
    pub const fn outbox_stats(&self) -> OutboxStats {
        self.outbox.stats()
    }

    /// Sets the longest BLE notification (ATT MTU − 3) after an MTU exchange.
    pub fn set_notify_limit(&mut self, limit: usize) {
        self.outbox.set_notify_limit(limit);
    }

    /// Switches between gateway and direct role at run time (the host's stream
    /// command); takes effect with the next packets.
    pub fn set_role(&mut self, role: Role) {
        if role != self.cfg.role {
            self.outbox.set_role(role, self.next_round);
            self.cfg.role = role;
            self.gw = [GatewayPeer::default(); SENSOR_COUNT];
        }
    }

    /// Full scales in force for the following IMU samples.
    pub fn set_imu_ranges(&mut self, accel: AccelRange, gyro: GyroRange) {
        self.accel_range = accel;
        self.gyro_range = gyro;
    }

    /// Starts listening for a running network; `now` is the DW1000 clock.
    pub fn start(&mut self, now: DwTimestamp) -> Actions {
        let listen = LISTEN_BASE_TICKS + self.cfg.id as u64 * SLOT_TICKS;
        self.state = State::Listening { until: now.wrapping_add(listen) };
        self.actions(None)
    }

    /// The timer requested in `wake_at` fired; `now` is the DW1000 clock.
    pub fn on_timer(&mut self, now: DwTimestamp) -> Actions {
        match self.state {
            State::Off => self.actions(None),
            State::Listening { until } => {
                if signed_ticks(now, until) < 0 {
                    return self.actions(None);
                }
                // Nobody out there: become round master, transmit 2 leads from now.
                self.state = State::Running;
                self.source = None;
                self.next_round = 0;
                let tx_at = 2 * PREPARE_LEAD_TICKS as i64;
                self.next_start = offset(now, tx_at - (self.cfg.id as u64 * SLOT_TICKS) as i64);
                self.actions(None)
            }
            State::Running => self.on_timer_running(now),
        }
    }

    fn on_timer_running(&mut self, now: DwTimestamp) -> Actions {
        if signed_ticks(now, self.prepare_time()) < -EARLY_TOLERANCE_TICKS {
            return self.actions(None);
        }
        self.drop_stale_source();
        let dx = self.tx_dx_time();
        let round = self.next_round;
        self.advance_round();
        if signed_ticks(dx, now) < MIN_TX_MARGIN_TICKS as i64 {
            self.stats.tx_late += 1;
            return self.actions(None);
        }
        if self.armed.take().is_some() {
            // The previous transmission never reported back.
            self.stats.tx_failed += 1;
        }
        let tx = dx.wrapping_add(self.cfg.tx_antenna_delay as u64);
        let frame = self.build_frame(round, tx);
        let mut req = TxRequest { round, dx_time: dx, tx_timestamp: tx, len: 0, buf: [0; MAX_FRAME_LEN] };
        match frame.encode(&mut req.buf) {
            Ok(n) => req.len = n as u8,
            Err(_) => {
                // Cannot happen with frames built above; skip the round rather than panic.
                self.stats.tx_failed += 1;
                return self.actions(None);
            }
        }
        self.armed = Some(Armed { round, tx, report: frame.report });
        self.overflow_frame = false;
        self.actions(Some(req))
    }

    /// The armed frame was sent; `tx_ts` is the DW1000's TX timestamp of it.
    pub fn on_tx_done(&mut self, tx_ts: DwTimestamp) -> Actions {
        let Some(armed) = self.armed.take() else {
            return self.actions(None);
        };
        self.stats.tx_done += 1;
        if tx_ts != armed.tx {
            // The radio sent at another time than announced in the frame: the frame's
            // timestamp is wrong, so report nothing for this round.
            self.stats.tx_failed += 1;
            return self.actions(None);
        }
        self.last_tx = Some((armed.round, armed.tx));
        let report = Packet { node: self.cfg.id, seq: armed.round, body: Body::UwbTimestamps(armed.report) };
        self.outbox.add(&report, armed.round);
        self.queue_own_imu(armed.round);
        self.outbox.flush(armed.round);
        self.actions(None)
    }

    /// The radio refused the armed transmission (late or busy).
    pub fn on_tx_failed(&mut self) -> Actions {
        if self.armed.take().is_some() {
            self.stats.tx_failed += 1;
        }
        self.actions(None)
    }

    /// A frame arrived: `frame` is the payload without FCS, `rx_ts` its RX timestamp
    /// (antenna delay applied), `quality` from [`crate::link_quality`].
    pub fn on_uwb_rx(&mut self, frame: &[u8], rx_ts: DwTimestamp, quality: LinkQuality) -> Actions {
        if self.state == State::Off {
            return self.actions(None);
        }
        let f = match RangingFrame::decode(frame) {
            Ok(f) => f,
            Err(_) => {
                self.stats.frames_bad += 1;
                return self.actions(None);
            }
        };
        if f.sender == self.cfg.id {
            self.stats.frames_own_id += 1;
            return self.actions(None);
        }
        self.stats.frames_rx += 1;
        let j = f.sender;
        let rj = f.report.round;
        self.latest[j as usize] = Some(Heard { round: rj, rx: rx_ts, quality, epoch: self.epoch });
        match self.state {
            State::Listening { .. } => {
                self.state = State::Running;
                self.source = (j < self.cfg.id).then_some(j);
                self.stats.resyncs += 1;
                self.align(j, rj, rx_ts);
            }
            State::Running => {
                if j < self.cfg.id {
                    let better = match self.source {
                        None => true,
                        Some(s) => j <= s || self.is_stale(s),
                    };
                    if better {
                        if self.source != Some(j) {
                            self.stats.resyncs += 1;
                        }
                        self.source = Some(j);
                        self.align(j, rj, rx_ts);
                    }
                }
            }
            State::Off => {}
        }
        if self.cfg.role == Role::Gateway {
            self.forward(&f);
        }
        self.actions(None)
    }

    /// A new IMU sample (oldest first). Samples whose time does not increase are
    /// dropped.
    pub fn on_imu_sample(&mut self, s: ImuReading) {
        if let Some(last) = self.last_imu_t {
            if (s.t_us.wrapping_sub(last) as i32) <= 0 {
                return;
            }
        }
        self.last_imu_t = Some(s.t_us);
        self.window.push_dropping_oldest(s);
        if self.own_imu.push_dropping_oldest(s) {
            self.overflow_ble = true;
        }
    }

    /// The IMU FIFO overflowed: samples were lost before the next one.
    pub fn on_imu_overflow(&mut self) {
        self.overflow_frame = true;
        self.overflow_ble = true;
    }

    /// Queues this node's health report (sent with the next round's packets). The
    /// `ROUND_UNSYNCED` flag is set here from the sync state.
    pub fn on_status(&mut self, mut status: Status) {
        let unsynced = match self.sync_state() {
            SyncState::Following(_) => false,
            SyncState::Master => self.cfg.id != SensorId::LeftWrist,
            SyncState::Off | SyncState::Listening => true,
        };
        if unsynced {
            status.flags.0 |= ErrorFlags::ROUND_UNSYNCED;
        }
        let p = Packet { node: self.cfg.id, seq: self.status_seq, body: Body::Status(status) };
        self.status_seq = self.status_seq.wrapping_add(1);
        self.outbox.add(&p, self.next_round);
    }

    /// Moves the oldest waiting BLE notification into `out`; returns its length.
    pub fn pop_notification(&mut self, out: &mut [u8]) -> Option<usize> {
        self.outbox.pop(out)
    }

    // --- round clock -----------------------------------------------------------------

    fn tx_dx_time(&self) -> DwTimestamp {
        truncate_to_tx_granularity(self.next_start.wrapping_add(self.cfg.id as u64 * SLOT_TICKS))
    }

    fn prepare_time(&self) -> DwTimestamp {
        offset(self.tx_dx_time(), -(PREPARE_LEAD_TICKS as i64))
    }

    fn advance_round(&mut self) {
        self.next_round = self.next_round.wrapping_add(1);
        self.next_start = self.next_start.wrapping_add(ROUND_TICKS);
        self.epoch = self.epoch.wrapping_add(1);
    }

    fn is_stale(&self, s: SensorId) -> bool {
        match self.latest[s as usize] {
            Some(h) => self.epoch.wrapping_sub(h.epoch) > SYNC_TIMEOUT_ROUNDS as u32,
            None => true,
        }
    }

    /// Drops a silent sync source and falls back to the lowest lower node still heard;
    /// the next frame from it re-aligns the clock.
    fn drop_stale_source(&mut self) {
        let Some(s) = self.source else { return };
        if !self.is_stale(s) {
            return;
        }
        self.source = (0..self.cfg.id as u8)
            .filter_map(|i| SensorId::from_u8(i).ok())
            .find(|&i| !self.is_stale(i));
        self.stats.resyncs += 1;
    }

    /// Aligns the round clock to a frame of node `j` in round `rj` received at `rx_ts`.
    fn align(&mut self, j: SensorId, rj: u16, rx_ts: DwTimestamp) {
        // j transmitted at (its round start + j slots) + its antenna delay; flight time
        // (ns) and the 512-tick truncation are far inside the guard time.
        let back = (j as u64 * SLOT_TICKS + (DEFAULT_ANTENNA_DELAY / 2) as u64) as i64;
        let mut start = offset(rx_ts, -back);
        let mut round = rj;
        if j > self.cfg.id {
            // Our slot in round rj is already past.
            start = start.wrapping_add(ROUND_TICKS);
            round = round.wrapping_add(1);
        }
        let now = offset(rx_ts, RX_PROCESSING_TICKS);
        let sent_already = |r: u16| {
            self.armed.is_some_and(|a| a.round == r) || self.last_tx.is_some_and(|(lr, _)| lr == r)
        };
        loop {
            let dx = truncate_to_tx_granularity(start.wrapping_add(self.cfg.id as u64 * SLOT_TICKS));
            let prepare = offset(dx, -(PREPARE_LEAD_TICKS as i64));
            if signed_ticks(prepare, now) > 0 && !sent_already(round) {
                break;
            }
            start = start.wrapping_add(ROUND_TICKS);
            round = round.wrapping_add(1);
        }
        if round != self.next_round {
            // Counts as passing rounds, so staleness keeps working after renumbering.
            self.epoch = self.epoch.wrapping_add(1);
        }
        self.next_round = round;
        self.next_start = start;
    }

    // --- frames ----------------------------------------------------------------------

    fn build_frame(&self, round: u16, tx: DwTimestamp) -> RangingFrame {
        let mut report = UwbTimestamps::new(round, tx);
        for (i, h) in self.latest.iter().enumerate() {
            let Some(h) = h else { continue };
            if i == self.cfg.id as usize || round.wrapping_sub(h.round) > MAX_REPORT_AGE_ROUNDS {
                continue;
            }
            let Ok(peer) = SensorId::from_u8(i as u8) else { continue };
            let _ = report.push(RxEntry { peer, peer_round: h.round, rx: h.rx, quality: h.quality });
        }
        let prev_tx = match self.last_tx {
            Some((r, t)) if r == round.wrapping_sub(1) && prev_tx_encodable(tx, t) => Some(t),
            _ => None,
        };
        let imu = self.frame_imu();
        RangingFrame {
            sender: self.cfg.id,
            synced: !matches!(self.sync_state(), SyncState::Listening | SyncState::Off),
            imu_overflow: self.overflow_frame,
            report,
            prev_tx,
            imu,
        }
    }

    /// The newest samples whose offsets from the first fit 16 bits.
    fn frame_imu(&self) -> Option<FrameImu> {
        let samples = self.window.as_slice();
        let newest = samples.last()?.t_us;
        let first = samples.iter().position(|s| newest.wrapping_sub(s.t_us) <= u16::MAX as u32)?;
        let t0 = samples[first].t_us;
        let mut imu = FrameImu::new(t0, self.accel_range, self.gyro_range);
        for s in &samples[first..] {
            let dt_us = s.t_us.wrapping_sub(t0) as u16;
            let _ = imu.push(FrameSample { dt_us, acc: s.acc, gyr: s.gyr });
        }
        Some(imu)
    }

    // --- BLE packets -----------------------------------------------------------------

    /// Queues this node's IMU samples since the last round as batches.
    fn queue_own_imu(&mut self, round: u16) {
        let max = self.max_batch_samples();
        let mut i = 0;
        while i < self.own_imu.len() {
            let t0 = self.own_imu.as_slice()[i].t_us;
            let mut batch = ImuBatch::new(t0, self.accel_range, self.gyro_range);
            batch.fifo_overflow = self.overflow_ble;
            self.overflow_ble = false;
            while i < self.own_imu.len() && batch.samples().len() < max {
                let s = self.own_imu.as_slice()[i];
                let Some(offset) = offset_10us(t0, s.t_us) else { break };
                if batch.samples().last().is_some_and(|l| l.offset_10us >= offset) {
                    i += 1; // closer than 10 µs to the previous sample: not a new sample
                    continue;
                }
                let _ = batch.push(ImuSample { offset_10us: offset, acc: s.acc, gyr: s.gyr });
                i += 1;
            }
            let p = Packet { node: self.cfg.id, seq: self.own_imu_seq, body: Body::Imu(batch) };
            self.own_imu_seq = self.own_imu_seq.wrapping_add(1);
            self.outbox.add(&p, round);
        }
        self.own_imu.clear();
    }

    fn max_batch_samples(&self) -> usize {
        // Packet = 8 header + 8 batch header + 14 per sample + 2 CRC.
        ((self.outbox.max_packet_len() - 18) / 14).min(MAX_IMU_SAMPLES)
    }

    /// Gateway role: turns a peer's frame into that peer's packets.
    fn forward(&mut self, f: &RangingFrame) {
        let j = f.sender as usize;
        let round = self.next_round;
        let mut peer = self.gw[j];
        if self.epoch.wrapping_sub(peer.epoch) > GATEWAY_FORGET_ROUNDS {
            peer = GatewayPeer { imu_seq: peer.imu_seq, ..GatewayPeer::default() };
        }
        peer.epoch = self.epoch;
        let newer = |r: u16, last: Option<u16>| last.is_none_or(|l| (r.wrapping_sub(l) as i16) > 0);
        let rj = f.report.round;
        if let Some(prev) = f.prev_tx {
            let rp = rj.wrapping_sub(1);
            if newer(rp, peer.report_round) {
                // We missed that frame: its TX time still completes exchanges.
                let r = UwbTimestamps::new(rp, prev);
                self.outbox.add(&Packet { node: f.sender, seq: rp, body: Body::UwbTimestamps(r) }, round);
            }
        }
        if newer(rj, peer.report_round) {
            self.outbox.add(&Packet { node: f.sender, seq: rj, body: Body::UwbTimestamps(f.report) }, round);
            peer.report_round = Some(rj);
        }
        if let Some(imu) = &f.imu {
            let newest = imu.samples().last().map(|s| imu.t0_us.wrapping_add(s.dt_us as u32));
            if let (Some(last), Some(newest)) = (peer.imu_t, newest) {
                if (last.wrapping_sub(newest) as i32) > IMU_REBOOT_JUMP_US {
                    peer.imu_t = None;
                }
            }
            let mut batch: Option<ImuBatch> = None;
            for s in imu.samples() {
                let t = imu.t0_us.wrapping_add(s.dt_us as u32);
                if peer.imu_t.is_some_and(|l| (t.wrapping_sub(l) as i32) <= 0) {
                    continue;
                }
                let b = batch.get_or_insert_with(|| {
                    let mut b = ImuBatch::new(t, imu.accel_range, imu.gyro_range);
                    b.fifo_overflow = f.imu_overflow;
                    b
                });
                // A frame spans < 65.5 ms, far inside the 655 ms an ImuBatch allows.
                if let Some(offset) = offset_10us(b.t0_us, t) {
                    if b.samples().last().is_none_or(|l| l.offset_10us < offset) {
                        let _ = b.push(ImuSample { offset_10us: offset, acc: s.acc, gyr: s.gyr });
                    }
                }
                peer.imu_t = Some(t);
            }
            if let Some(b) = batch {
                self.outbox.add(&Packet { node: f.sender, seq: peer.imu_seq, body: Body::Imu(b) }, round);
                peer.imu_seq = peer.imu_seq.wrapping_add(1);
            }
        }
        self.gw[j] = peer;
    }

    fn actions(&self, transmit: Option<TxRequest>) -> Actions {
        let wake_at = match self.state {
            State::Off => None,
            State::Listening { until } => Some(until),
            State::Running => Some(self.prepare_time()),
        };
        Actions { transmit, wake_at, notifications: self.outbox.len() }
    }
}

/// Offset of `t_us` after `t0_us` in the 10 µs units of `uip_proto::ImuSample`, rounded;
/// `None` past the 655 ms a batch can span.
fn offset_10us(t0_us: u32, t_us: u32) -> Option<u16> {
    let d = t_us.wrapping_sub(t0_us);
    (d <= u16::MAX as u32 * 10).then(|| ((d + 5) / 10).min(u16::MAX as u32) as u16)
}
