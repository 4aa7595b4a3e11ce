//! The over-the-air UWB frame of broadcast ranging.
//!
//! Every node broadcasts one frame per round in its slot. The frame is the node's
//! ranging report (its round, the transmit timestamp of this very frame, known in
//! advance because the transmission is delayed to a chosen time, and the receive
//! timestamps of the latest frame from every peer) plus its newest IMU samples, so
//! every node hears the whole body and any one node can forward it over BLE.
//!
//! The frame fits a standard IEEE 802.15.4 UWB PHY frame (127 bytes including the
//! 2-byte FCS the DW1000 appends and checks), so no long-frame mode is needed. There is
//! no MAC header: the body network owns its channel and frame filtering is off.
//!
//! ```text
//! offset size field
//! 0      1    magic 0xE1 (UIP ranging frame, version 1)
//! 1      1    flags: bits 0..2 sender id, 3 synced, 4 has_prev_tx, 5 imu_overflow,
//!             6..7 zero
//! 2      2    round, u16 LE
//! 4      5    tx: DW1000 transmit timestamp of this frame (antenna delay included)
//! 9      2    only if has_prev_tx: (tx − prev_tx − ROUND_TICKS) / 512 as i16 LE, where
//!             prev_tx is this node's transmit timestamp in round − 1 (lets a receiver
//!             that missed that frame recover its time)
//! ..     1    n: number of RX entries, 0..=5
//! ..     7n   RX entry: peer id (bits 0..2) | age (bits 3..7, rounds: peer round =
//!             round − age), link quality u8, rx timestamp (5 bytes, receiver clock)
//! ..     1    m: number of IMU samples, 0..=5
//! ..          only if m > 0: t0_us u32 LE (node clock of the first sample),
//!             ranges u8 (accel code bits 0..3, gyro code bits 4..7),
//!             m × (dt_us u16 after t0, acc x,y,z i16, gyr x,y,z i16)
//! ```
//!
//! Largest frame: 9 + 2 + 1 + 35 + 1 + 5 + 70 = 123 bytes ≤ [`MAX_FRAME_LEN`].
//! Decoding never panics; every malformed input is a [`FrameError`].

use uip_proto::twr::DwTimestamp;
use uip_proto::{AccelRange, BoundedList, GyroRange, LinkQuality, RxEntry, SensorId, UwbTimestamps, MAX_PEERS};

use crate::timing::ROUND_TICKS;

/// First byte of every ranging frame.
pub const FRAME_MAGIC: u8 = 0xE1;
/// Largest frame payload: 127-byte PHY frame minus the 2-byte FCS.
pub const MAX_FRAME_LEN: usize = 125;
/// Most IMU samples one frame carries (the newest ones: 104 Hz ODR gives 4.16 per
/// round, so consecutive frames overlap by about one sample).
pub const MAX_FRAME_IMU_SAMPLES: usize = 5;
/// Oldest peer frame an RX entry may describe, in rounds (5 bits on the wire).
pub const MAX_ENTRY_AGE: u16 = 31;

const FLAG_SYNCED: u8 = 1 << 3;
const FLAG_PREV_TX: u8 = 1 << 4;
const FLAG_IMU_OVERFLOW: u8 = 1 << 5;
const ENTRY_LEN: usize = 7;
const SAMPLE_LEN: usize = 14;

/// Why bytes are not a valid ranging frame.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FrameError {
    /// Frame shorter than its fields need: cut off, or the length from the radio is
    /// wrong.
    Truncated,
    /// Bytes left over after the last field: not one of our frames, or a newer version.
    TrailingBytes,
    /// First byte is not [`FRAME_MAGIC`]: another UWB network on the channel.
    BadMagic(u8),
    /// Reserved flag bits set: a newer protocol version.
    ReservedFlags(u8),
    /// Sender or peer id outside `0..6`.
    BadNode(u8),
    /// More than five RX entries, an entry about the sender itself, or a peer twice.
    BadEntries,
    /// More than [`MAX_FRAME_IMU_SAMPLES`] samples, or sample times not increasing.
    BadImu,
    /// Unknown accelerometer or gyroscope range code.
    BadRange(u8),
    /// The frame would exceed [`MAX_FRAME_LEN`] or its fields are inconsistent (encode).
    Invalid,
}

/// One IMU sample in a frame: µs after the frame's `t0_us` (lossless; a `uip-proto`
/// `ImuBatch` built from it rounds to its 10 µs offsets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameSample {
    /// Microseconds after `FrameImu::t0_us`, node clock.
    pub dt_us: u16,
    /// Accelerometer, raw counts (x, y, z).
    pub acc: [i16; 3],
    /// Gyroscope, raw counts (x, y, z).
    pub gyr: [i16; 3],
}

/// IMU samples riding in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameImu {
    /// Node clock (µs) of the first sample.
    pub t0_us: u32,
    /// Accelerometer full scale of every sample.
    pub accel_range: AccelRange,
    /// Gyroscope full scale of every sample.
    pub gyro_range: GyroRange,
    samples: BoundedList<FrameSample, MAX_FRAME_IMU_SAMPLES>,
}

impl FrameImu {
    /// An empty set of samples.
    #[must_use]
    pub const fn new(t0_us: u32, accel_range: AccelRange, gyro_range: GyroRange) -> Self {
        FrameImu {
            t0_us,
            accel_range,
            gyro_range,
            samples: BoundedList::new(FrameSample { dt_us: 0, acc: [0; 3], gyr: [0; 3] }),
        }
    }

    /// Adds a sample (its `dt_us` is after `t0_us`); gives it back when full.
    pub fn push(&mut self, s: FrameSample) -> Result<(), FrameSample> {
        self.samples.push(s)
    }

    /// The samples, oldest first.
    #[must_use]
    pub fn samples(&self) -> &[FrameSample] {
        self.samples.as_slice()
    }
}

/// One decoded (or to-be-encoded) ranging frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RangingFrame {
    /// Sending node (its slot).
    pub sender: SensorId,
    /// Sender follows a lower node's round clock, or is the lowest node alive.
    pub synced: bool,
    /// The sender's IMU FIFO overflowed since its last frame.
    pub imu_overflow: bool,
    /// Ranging report: round, this frame's TX timestamp, latest RX from each peer.
    pub report: UwbTimestamps,
    /// Sender's TX timestamp in round `report.round − 1`, if it transmitted then.
    pub prev_tx: Option<DwTimestamp>,
    /// Newest IMU samples, if any.
    pub imu: Option<FrameImu>,
}

impl RangingFrame {
    /// Encodes into `out`; returns the length. Fails with [`FrameError::Invalid`] when an
    /// entry is older than [`MAX_ENTRY_AGE`], a peer is the sender or repeats, the
    /// samples are not increasing, or `out` is too small.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, FrameError> {
        let entries = self.report.entries();
        let samples = self.imu.as_ref().map_or(&[][..], |i| i.samples());
        let len = self.encoded_len();
        if len > MAX_FRAME_LEN || out.len() < len || !valid_peers(self.sender, entries) {
            return Err(FrameError::Invalid);
        }
        if samples.windows(2).any(|w| w[0].dt_us >= w[1].dt_us) {
            return Err(FrameError::Invalid);
        }
        let prev_delta = match self.prev_tx {
            Some(prev) => Some(prev_delta(self.report.tx, prev).ok_or(FrameError::Invalid)?),
            None => None,
        };
        let mut w = W { buf: out, pos: 0 };
        let mut flags = self.sender as u8;
        if self.synced {
            flags |= FLAG_SYNCED;
        }
        if prev_delta.is_some() {
            flags |= FLAG_PREV_TX;
        }
        if self.imu_overflow {
            flags |= FLAG_IMU_OVERFLOW;
        }
        w.put(&[FRAME_MAGIC, flags]);
        w.put(&self.report.round.to_le_bytes());
        w.put(&self.report.tx.to_le_bytes());
        if let Some(d) = prev_delta {
            w.put(&d.to_le_bytes());
        }
        w.put(&[entries.len() as u8]);
        for e in entries {
            let age = self.report.round.wrapping_sub(e.peer_round);
            if age > MAX_ENTRY_AGE {
                return Err(FrameError::Invalid);
            }
            w.put(&[e.peer as u8 | (age as u8) << 3, e.quality.0]);
            w.put(&e.rx.to_le_bytes());
        }
        w.put(&[samples.len() as u8]);
        if let Some(imu) = self.imu.as_ref().filter(|i| !i.samples().is_empty()) {
            w.put(&imu.t0_us.to_le_bytes());
            w.put(&[imu.accel_range as u8 | (imu.gyro_range as u8) << 4]);
            for s in imu.samples() {
                w.put(&s.dt_us.to_le_bytes());
                for v in s.acc.iter().chain(s.gyr.iter()) {
                    w.put(&v.to_le_bytes());
                }
            }
        }
        debug_assert_eq!(w.pos, len);
        Ok(len)
    }

    /// Bytes the encoded frame occupies.
    #[must_use]
    pub fn encoded_len(&self) -> usize {
        let m = self.imu.as_ref().map_or(0, |i| i.samples().len());
        9 + if self.prev_tx.is_some() { 2 } else { 0 }
            + 1
            + ENTRY_LEN * self.report.entries().len()
            + 1
            + if m > 0 { 5 + SAMPLE_LEN * m } else { 0 }
    }

    /// Decodes a frame (payload without FCS). Never panics.
    pub fn decode(bytes: &[u8]) -> Result<RangingFrame, FrameError> {
        let mut r = R { buf: bytes, pos: 0 };
        let magic = r.u8()?;
        if magic != FRAME_MAGIC {
            return Err(FrameError::BadMagic(magic));
        }
        let flags = r.u8()?;
        if flags & 0xC0 != 0 {
            return Err(FrameError::ReservedFlags(flags));
        }
        let sender = SensorId::from_u8(flags & 7).map_err(|_| FrameError::BadNode(flags & 7))?;
        let round = r.u16()?;
        let tx = DwTimestamp::from_le_bytes(r.array()?);
        let prev_tx = if flags & FLAG_PREV_TX != 0 {
            let d = i16::from_le_bytes(r.array()?);
            let ticks = ROUND_TICKS as i64 + d as i64 * 512;
            Some(DwTimestamp::from_ticks(tx.ticks().wrapping_sub(ticks as u64)))
        } else {
            None
        };
        let n = r.u8()?;
        if n as usize > MAX_PEERS {
            return Err(FrameError::BadEntries);
        }
        let mut report = UwbTimestamps::new(round, tx);
        for _ in 0..n {
            let [id_age, q] = r.array()?;
            let peer = SensorId::from_u8(id_age & 7).map_err(|_| FrameError::BadNode(id_age & 7))?;
            let age = (id_age >> 3) as u16;
            let rx = DwTimestamp::from_le_bytes(r.array()?);
            let entry =
                RxEntry { peer, peer_round: round.wrapping_sub(age), rx, quality: LinkQuality(q) };
            report.push(entry).map_err(|_| FrameError::BadEntries)?;
        }
        if !valid_peers(sender, report.entries()) {
            return Err(FrameError::BadEntries);
        }
        let m = r.u8()?;
        if m as usize > MAX_FRAME_IMU_SAMPLES {
            return Err(FrameError::BadImu);
        }
        let imu = if m > 0 {
            let t0_us = u32::from_le_bytes(r.array()?);
            let ranges = r.u8()?;
            let accel = AccelRange::from_code(ranges & 0x0F).map_err(|_| FrameError::BadRange(ranges))?;
            let gyro = GyroRange::from_code(ranges >> 4).map_err(|_| FrameError::BadRange(ranges))?;
            let mut imu = FrameImu::new(t0_us, accel, gyro);
            let mut last: Option<u16> = None;
            for _ in 0..m {
                let dt_us = u16::from_le_bytes(r.array()?);
                if last.is_some_and(|l| l >= dt_us) {
                    return Err(FrameError::BadImu);
                }
                last = Some(dt_us);
                let mut v = [0i16; 6];
                for x in &mut v {
                    *x = i16::from_le_bytes(r.array()?);
                }
                let s = FrameSample { dt_us, acc: [v[0], v[1], v[2]], gyr: [v[3], v[4], v[5]] };
                imu.push(s).map_err(|_| FrameError::BadImu)?;
            }
            Some(imu)
        } else {
            None
        };
        if r.pos != bytes.len() {
            return Err(FrameError::TrailingBytes);
        }
        Ok(RangingFrame {
            sender,
            synced: flags & FLAG_SYNCED != 0,
            imu_overflow: flags & FLAG_IMU_OVERFLOW != 0,
            report,
            prev_tx,
            imu,
        })
    }
}

/// The prev-TX field for `tx` and `prev`, if it fits (both are 512-tick aligned plus
/// the same antenna delay, about one round apart).
fn prev_delta(tx: DwTimestamp, prev: DwTimestamp) -> Option<i16> {
    let d = tx.ticks_since(prev) as i64 - ROUND_TICKS as i64;
    if d % 512 != 0 {
        return None;
    }
    i16::try_from(d / 512).ok()
}

/// Whether `prev` can ride in a frame with transmit time `tx`.
#[must_use]
pub fn prev_tx_encodable(tx: DwTimestamp, prev: DwTimestamp) -> bool {
    prev_delta(tx, prev).is_some()
}

fn valid_peers(sender: SensorId, entries: &[RxEntry]) -> bool {
    let mut seen = 0u8;
    for e in entries {
        let bit = 1u8 << e.peer as u8;
        if e.peer == sender || seen & bit != 0 {
            return false;
        }
        seen |= bit;
    }
    true
}

struct W<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl W<'_> {
    fn put(&mut self, b: &[u8]) {
        // Length was checked against the buffer before writing.
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
    }
}

struct R<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl R<'_> {
    fn array<const N: usize>(&mut self) -> Result<[u8; N], FrameError> {
        let s = self.buf.get(self.pos..self.pos + N).ok_or(FrameError::Truncated)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        self.pos += N;
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, FrameError> {
        Ok(self.array::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, FrameError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn full_frame() -> RangingFrame {
        let tx = DwTimestamp::from_ticks((1 << 40) - 1000 * 512 + 16436);
        let mut report = UwbTimestamps::new(65535, tx);
        for (i, p) in [0u8, 1, 2, 4, 5].iter().enumerate() {
            let peer = SensorId::from_u8(*p).unwrap();
            let rx = DwTimestamp::from_ticks(0xFF_FFFF_FF00 + i as u64 * 1000);
            let e = RxEntry { peer, peer_round: 65535u16.wrapping_sub(i as u16), rx, quality: LinkQuality(200) };
            report.push(e).unwrap();
        }
        let mut imu = FrameImu::new(u32::MAX - 5000, AccelRange::G16, GyroRange::Dps2000);
        for k in 0..MAX_FRAME_IMU_SAMPLES {
            let s = FrameSample { dt_us: k as u16 * 9615, acc: [i16::MIN, -1, 2048], gyr: [i16::MAX, 0, k as i16] };
            imu.push(s).unwrap();
        }
        let prev = DwTimestamp::from_ticks(tx.ticks().wrapping_sub(ROUND_TICKS + 3 * 512));
        RangingFrame { sender: SensorId::RightKnee, synced: true, imu_overflow: true, report, prev_tx: Some(prev), imu: Some(imu) }
    }

    #[test]
    fn largest_frame_fits_a_standard_phy_frame() {
        let f = full_frame();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = f.encode(&mut buf).unwrap();
        assert_eq!(n, 123);
        assert_eq!(RangingFrame::decode(&buf[..n]), Ok(f));
    }

    #[test]
    fn minimal_frame_round_trips() {
        let f = RangingFrame {
            sender: SensorId::LeftWrist,
            synced: false,
            imu_overflow: false,
            report: UwbTimestamps::new(7, DwTimestamp::from_ticks(42)),
            prev_tx: None,
            imu: None,
        };
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = f.encode(&mut buf).unwrap();
        assert_eq!(n, 11);
        assert_eq!(RangingFrame::decode(&buf[..n]), Ok(f));
    }

    #[test]
    fn every_truncation_and_corruption_is_an_error_not_a_panic() {
        let f = full_frame();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = f.encode(&mut buf).unwrap();
        for cut in 0..n {
            assert!(RangingFrame::decode(&buf[..cut]).is_err(), "cut {cut}");
        }
        // Flip every bit once: decode must return, whatever it returns.
        for i in 0..n {
            for b in 0..8 {
                let mut c = buf;
                c[i] ^= 1 << b;
                let _ = RangingFrame::decode(&c[..n]);
            }
        }
        let mut long = [0u8; MAX_FRAME_LEN + 1];
        long[..n].copy_from_slice(&buf[..n]);
        assert_eq!(RangingFrame::decode(&long[..n + 1]), Err(FrameError::TrailingBytes));
    }

    #[test]
    fn bad_frames_are_rejected_on_encode() {
        let mut f = full_frame();
        let mut e = f.report.entries()[0];
        e.peer = f.sender;
        let mut report = UwbTimestamps::new(f.report.round, f.report.tx);
        report.push(e).unwrap();
        f.report = report;
        let mut buf = [0u8; MAX_FRAME_LEN];
        assert_eq!(f.encode(&mut buf), Err(FrameError::Invalid));
    }
}
