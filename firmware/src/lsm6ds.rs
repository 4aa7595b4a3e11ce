//! Small async driver for the LSM6DSO-family IMU over SPI: WHO_AM_I check, 104 Hz ODR,
//! configurable full scales (project default ±16 g / ±2000 dps), and the tagged FIFO
//! with a timestamp word per sample batch, so every sample carries the chip's own 25 µs
//! timestamp.
//!
//! Supported: LSM6DSO / LSM6DSOX (WHO_AM_I 0x6C) and LSM6DSR (0x6B), which share the
//! tagged FIFO. The older LSM6DSL (0x6A) has a pattern-based FIFO without tags; it is
//! recognised and refused with [`Error::UnsupportedChip`] rather than misread.
//!
//! Register addresses and bit fields: LSM6DSO datasheet DS12140 rev 2, section 9.

use embassy_nrf::gpio::Output;
use embassy_nrf::spim::{self, Spim};
use embassy_time::{Duration, Timer};
use uip_node::ImuReading;
use uip_proto::{AccelRange, GyroRange};

/// The registers the driver touches (their datasheet names); the discriminant is the
/// address, so only these can be read or written.
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[derive(Clone, Copy)]
#[repr(u8)]
enum Reg {
    FIFO_CTRL1 = 0x07,
    FIFO_CTRL3 = 0x09,
    FIFO_CTRL4 = 0x0A,
    INT1_CTRL = 0x0D,
    WHO_AM_I = 0x0F,
    CTRL1_XL = 0x10,
    CTRL2_G = 0x11,
    CTRL3_C = 0x12,
    CTRL10_C = 0x19,
    FIFO_STATUS1 = 0x3A,
    TIMESTAMP2 = 0x42,
    FIFO_DATA_OUT_TAG = 0x78,
}

const ODR_104HZ: u8 = 0b0100 << 4;
const CTRL3_BDU: u8 = 1 << 6;
const CTRL3_IF_INC: u8 = 1 << 2;
const CTRL3_SW_RESET: u8 = 1 << 0;
const CTRL10_TIMESTAMP_EN: u8 = 1 << 5;
/// FIFO_CTRL4: a timestamp word every batch (DEC_TS_BATCH = 01), continuous mode.
const FIFO_TS_EVERY_BATCH_CONTINUOUS: u8 = (0b01 << 6) | 0b110;
const INT1_FIFO_TH: u8 = 1 << 3;
const INT1_FIFO_OVR: u8 = 1 << 4;
const STATUS2_OVR: u8 = 1 << 6;

const TAG_GYRO: u8 = 0x01;
const TAG_ACCEL: u8 = 0x02;
const TAG_TIMESTAMP: u8 = 0x04;

/// One timestamp LSB, µs (datasheet: 25 µs typical, trimmable).
pub const TIMESTAMP_US: u32 = 25;

/// Which chip answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum Chip {
    /// LSM6DSO or LSM6DSOX.
    Lsm6dso,
    /// LSM6DSR.
    Lsm6dsr,
}

/// Driver settings.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub struct Config {
    /// Accelerometer full scale.
    pub accel: AccelRange,
    /// Gyroscope full scale.
    pub gyro: GyroRange,
    /// Samples (accel + gyro pairs) in the FIFO before INT1 fires; 4 ≈ 38 ms at 104 Hz,
    /// about one ranging round.
    pub watermark_samples: u8,
}

impl Default for Config {
    fn default() -> Self {
        Config { accel: AccelRange::G16, gyro: GyroRange::Dps2000, watermark_samples: 4 }
    }
}

/// What went wrong talking to the IMU.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum Error {
    /// The SPI transfer failed (buffer not in RAM, or the bus is misconfigured).
    Spi(spim::Error),
    /// WHO_AM_I is not an LSM6DS at all: wrong chip, not powered, or MISO/CS miswired
    /// (0x00 or 0xFF usually means nothing is answering).
    WrongChip(u8),
    /// An LSM6DS variant without the tagged FIFO (e.g. LSM6DSL, 0x6A).
    UnsupportedChip(u8),
    /// The software reset did not complete within 10 ms.
    ResetTimeout,
}

impl From<spim::Error> for Error {
    fn from(e: spim::Error) -> Self {
        Error::Spi(e)
    }
}

/// Result of one FIFO drain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, defmt::Format)]
pub struct FifoRead {
    /// Samples written to the output slice.
    pub samples: usize,
    /// The FIFO had overflowed: samples were lost before these.
    pub overflow: bool,
}

/// An LSM6DSO-family IMU on an SPI bus with its own chip select.
pub struct Lsm6ds<'d> {
    spi: Spim<'d>,
    cs: Output<'d>,
    timestamp: Option<u32>,
    acc: Option<[i16; 3]>,
    gyr: Option<[i16; 3]>,
}

impl<'d> Lsm6ds<'d> {
    /// A driver for the chip behind `spi` (mode 3, ≤ 8 MHz) and `cs` (idle high).
    pub fn new(spi: Spim<'d>, cs: Output<'d>) -> Self {
        Lsm6ds { spi, cs, timestamp: None, acc: None, gyr: None }
    }

    /// Checks the chip, resets it and starts 104 Hz sampling into the FIFO with
    /// timestamps; INT1 goes high at the watermark or on overflow.
    pub async fn init(&mut self, config: &Config) -> Result<Chip, Error> {
        let who = self.read_reg(Reg::WHO_AM_I).await?;
        let chip = match who {
            0x6C => Chip::Lsm6dso,
            0x6B => Chip::Lsm6dsr,
            0x6A | 0x69 => return Err(Error::UnsupportedChip(who)),
            other => return Err(Error::WrongChip(other)),
        };
        self.write_reg(Reg::CTRL3_C, CTRL3_SW_RESET).await?;
        let mut reset_done = false;
        for _ in 0..10 {
            Timer::after(Duration::from_millis(1)).await;
            if self.read_reg(Reg::CTRL3_C).await? & CTRL3_SW_RESET == 0 {
                reset_done = true;
                break;
            }
        }
        if !reset_done {
            return Err(Error::ResetTimeout);
        }
        self.write_reg(Reg::CTRL3_C, CTRL3_BDU | CTRL3_IF_INC).await?;
        self.write_reg(Reg::CTRL1_XL, ODR_104HZ | accel_fs_bits(config.accel)).await?;
        self.write_reg(Reg::CTRL2_G, ODR_104HZ | gyro_fs_bits(config.gyro)).await?;
        self.write_reg(Reg::CTRL10_C, CTRL10_TIMESTAMP_EN).await?;
        // Writing 0xAA to TIMESTAMP2 resets the timestamp counter.
        self.write_reg(Reg::TIMESTAMP2, 0xAA).await?;
        // Watermark in FIFO words: accel + gyro + timestamp per sample.
        let wtm = config.watermark_samples as u16 * 3;
        self.write_regs(Reg::FIFO_CTRL1, &[wtm as u8, (wtm >> 8) as u8 & 1]).await?;
        self.write_reg(Reg::FIFO_CTRL3, (0b0100 << 4) | 0b0100).await?; // BDR gyro, accel 104 Hz
        self.write_reg(Reg::FIFO_CTRL4, FIFO_TS_EVERY_BATCH_CONTINUOUS).await?;
        self.write_reg(Reg::INT1_CTRL, INT1_FIFO_TH | INT1_FIFO_OVR).await?;
        self.timestamp = None;
        self.acc = None;
        self.gyr = None;
        Ok(chip)
    }

    /// Reads every complete sample waiting in the FIFO into `out` (oldest first),
    /// pairing accelerometer and gyroscope words under their batch timestamp.
    pub async fn read_fifo(&mut self, out: &mut [ImuReading]) -> Result<FifoRead, Error> {
        let mut status = [0u8; 2];
        self.read_regs(Reg::FIFO_STATUS1, &mut status).await?;
        let words = (((status[1] & 0b11) as usize) << 8) | status[0] as usize;
        let overflow = status[1] & STATUS2_OVR != 0;
        let mut n = 0;
        for _ in 0..words {
            if n == out.len() {
                break; // the rest waits for the next call
            }
            let mut word = [0u8; 7];
            self.read_regs(Reg::FIFO_DATA_OUT_TAG, &mut word).await?;
            let tag = word[0] >> 3;
            let xyz = [
                i16::from_le_bytes([word[1], word[2]]),
                i16::from_le_bytes([word[3], word[4]]),
                i16::from_le_bytes([word[5], word[6]]),
            ];
            match tag {
                TAG_TIMESTAMP => {
                    let ts = u32::from_le_bytes([word[1], word[2], word[3], word[4]]);
                    self.timestamp = Some(ts);
                    self.acc = None;
                    self.gyr = None;
                }
                TAG_ACCEL => self.acc = Some(xyz),
                TAG_GYRO => self.gyr = Some(xyz),
                _ => {} // temperature, config-change and sensor-hub words
            }
            if let (Some(ts), Some(acc), Some(gyr)) = (self.timestamp, self.acc, self.gyr) {
                out[n] = ImuReading { t_us: ts.wrapping_mul(TIMESTAMP_US), acc, gyr };
                n += 1;
                self.acc = None;
                self.gyr = None;
            }
        }
        Ok(FifoRead { samples: n, overflow })
    }

    async fn read_reg(&mut self, reg: Reg) -> Result<u8, Error> {
        let mut b = [0u8; 1];
        self.read_regs(reg, &mut b).await?;
        Ok(b[0])
    }

    async fn read_regs(&mut self, reg: Reg, out: &mut [u8]) -> Result<(), Error> {
        let mut tx = [0u8; 8];
        let mut rx = [0u8; 8];
        let n = out.len().min(7);
        tx[0] = reg as u8 | 0x80;
        self.cs.set_low();
        let r = self.spi.transfer(&mut rx[..n + 1], &tx[..n + 1]).await;
        self.cs.set_high();
        r?;
        out[..n].copy_from_slice(&rx[1..n + 1]);
        Ok(())
    }

    async fn write_reg(&mut self, reg: Reg, value: u8) -> Result<(), Error> {
        self.write_regs(reg, &[value]).await
    }

    async fn write_regs(&mut self, reg: Reg, values: &[u8]) -> Result<(), Error> {
        let mut tx = [0u8; 8];
        let n = values.len().min(7);
        tx[0] = reg as u8 & 0x7F;
        tx[1..n + 1].copy_from_slice(&values[..n]);
        self.cs.set_low();
        let r = self.spi.write(&tx[..n + 1]).await;
        self.cs.set_high();
        Ok(r?)
    }
}

/// CTRL1_XL FS_XL bits (note the non-monotonic encoding: 01 is ±16 g).
const fn accel_fs_bits(r: AccelRange) -> u8 {
    (match r {
        AccelRange::G2 => 0b00,
        AccelRange::G16 => 0b01,
        AccelRange::G4 => 0b10,
        AccelRange::G8 => 0b11,
    }) << 2
}

/// CTRL2_G FS_G / FS_125 bits.
const fn gyro_fs_bits(r: GyroRange) -> u8 {
    match r {
        GyroRange::Dps125 => 0b0010,
        GyroRange::Dps250 => 0b00 << 2,
        GyroRange::Dps500 => 0b01 << 2,
        GyroRange::Dps1000 => 0b10 << 2,
        GyroRange::Dps2000 => 0b11 << 2,
    }
}
