use crate::bounded::BoundedList;
use crate::packet::{Reader, Writer};
use crate::{DecodeError, EncodeError};

/// Most samples in one IMU batch: keeps a packet under [`crate::MAX_PACKET_LEN`] and a
/// batch under 0.33 s at 100 Hz.
pub const MAX_IMU_SAMPLES: usize = 32;

const SAMPLE_LEN: usize = 14;
const BATCH_HEADER_LEN: usize = 8;

/// Standard gravity, m/s^2: converts g to m/s^2 here, and is the one value of g in the
/// whole project (fusion, pair filters, simulator). Local gravity differs by up to
/// about 0.3 %; the still calibration step removes that offset.
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// Accelerometer full scale of the LSM6DS. The wire code is the discriminant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum AccelRange {
    /// ±2 g.
    G2 = 0,
    /// ±4 g.
    G4 = 1,
    /// ±8 g.
    G8 = 2,
    /// ±16 g (the project's default: fast limb motion exceeds 8 g at the wrist).
    G16 = 3,
}

impl AccelRange {
    /// Sensitivity in m/s^2 per LSB, from the LSM6DSO/LSM6DSL datasheets (0.061, 0.122,
    /// 0.244, 0.488 mg/LSB): the chip's own scale, not full scale / 32768.
    #[must_use]
    pub const fn mps2_per_lsb(self) -> f64 {
        let mg = match self {
            AccelRange::G2 => 0.061,
            AccelRange::G4 => 0.122,
            AccelRange::G8 => 0.244,
            AccelRange::G16 => 0.488,
        };
        mg * 1e-3 * STANDARD_GRAVITY_MPS2
    }

    /// Full scale in g.
    #[must_use]
    pub const fn full_scale_g(self) -> u8 {
        match self {
            AccelRange::G2 => 2,
            AccelRange::G4 => 4,
            AccelRange::G8 => 8,
            AccelRange::G16 => 16,
        }
    }

    /// Range for a wire code.
    pub const fn from_code(code: u8) -> Result<Self, DecodeError> {
        match code {
            0 => Ok(AccelRange::G2),
            1 => Ok(AccelRange::G4),
            2 => Ok(AccelRange::G8),
            3 => Ok(AccelRange::G16),
            c => Err(DecodeError::BadAccelRange(c)),
        }
    }
}

/// Gyroscope full scale of the LSM6DS. The wire code is the discriminant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum GyroRange {
    /// ±125 deg/s.
    Dps125 = 0,
    /// ±250 deg/s.
    Dps250 = 1,
    /// ±500 deg/s.
    Dps500 = 2,
    /// ±1000 deg/s.
    Dps1000 = 3,
    /// ±2000 deg/s (the project's default).
    Dps2000 = 4,
}

impl GyroRange {
    /// Sensitivity in rad/s per LSB, from the datasheet (4.375, 8.75, 17.5, 35, 70
    /// mdps/LSB).
    #[must_use]
    pub const fn rad_s_per_lsb(self) -> f64 {
        let mdps = match self {
            GyroRange::Dps125 => 4.375,
            GyroRange::Dps250 => 8.75,
            GyroRange::Dps500 => 17.5,
            GyroRange::Dps1000 => 35.0,
            GyroRange::Dps2000 => 70.0,
        };
        mdps * 1e-3 * core::f64::consts::PI / 180.0
    }

    /// Full scale in deg/s.
    #[must_use]
    pub const fn full_scale_dps(self) -> u16 {
        match self {
            GyroRange::Dps125 => 125,
            GyroRange::Dps250 => 250,
            GyroRange::Dps500 => 500,
            GyroRange::Dps1000 => 1000,
            GyroRange::Dps2000 => 2000,
        }
    }

    /// Range for a wire code.
    pub const fn from_code(code: u8) -> Result<Self, DecodeError> {
        match code {
            0 => Ok(GyroRange::Dps125),
            1 => Ok(GyroRange::Dps250),
            2 => Ok(GyroRange::Dps500),
            3 => Ok(GyroRange::Dps1000),
            4 => Ok(GyroRange::Dps2000),
            c => Err(DecodeError::BadGyroRange(c)),
        }
    }
}

/// One raw IMU sample as the LSM6DS FIFO gives it, in the sensor's own axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImuSample {
    /// Time after the batch's `t0_us` in units of 10 µs, node clock (a batch spans at
    /// most 655 ms; finer than the LSM6DS's own 25 µs timestamp resolution).
    pub offset_10us: u16,
    /// Accelerometer, raw counts (x, y, z).
    pub acc: [i16; 3],
    /// Gyroscope, raw counts (x, y, z).
    pub gyr: [i16; 3],
}

/// A batch of consecutive IMU samples from one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ImuBatch {
    /// Node clock in microseconds at the first sample (wraps every ~71.6 min).
    pub t0_us: u32,
    /// Accelerometer full scale in force for every sample of the batch.
    pub accel_range: AccelRange,
    /// Gyroscope full scale in force for every sample of the batch.
    pub gyro_range: GyroRange,
    /// Set when the node's FIFO overflowed before this batch: samples were lost there.
    pub fifo_overflow: bool,
    samples: BoundedList<ImuSample, MAX_IMU_SAMPLES>,
}

impl ImuBatch {
    /// An empty batch; add samples with [`ImuBatch::push`].
    #[must_use]
    pub const fn new(t0_us: u32, accel_range: AccelRange, gyro_range: GyroRange) -> Self {
        ImuBatch {
            t0_us,
            accel_range,
            gyro_range,
            fifo_overflow: false,
            samples: BoundedList::new(ImuSample { offset_10us: 0, acc: [0; 3], gyr: [0; 3] }),
        }
    }

    /// Appends a sample; gives it back if the batch is full.
    pub fn push(&mut self, sample: ImuSample) -> Result<(), ImuSample> {
        self.samples.push(sample)
    }

    /// The samples, oldest first.
    #[must_use]
    pub fn samples(&self) -> &[ImuSample] {
        self.samples.as_slice()
    }

    /// True when the batch holds [`MAX_IMU_SAMPLES`].
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.samples.is_full()
    }

    /// Node time of sample `i` in microseconds (wrapping u32).
    #[must_use]
    pub fn sample_time_us(&self, i: usize) -> u32 {
        self.t0_us.wrapping_add(self.samples()[i].offset_10us as u32 * 10)
    }

    pub(crate) fn payload_len(&self) -> usize {
        BATCH_HEADER_LEN + SAMPLE_LEN * self.samples.len()
    }

    pub(crate) fn write(&self, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        if self.samples.is_empty() || !strictly_increasing(self.samples()) {
            return Err(EncodeError::Invalid);
        }
        w.u32(self.t0_us);
        w.u8(self.accel_range as u8);
        w.u8(self.gyro_range as u8);
        w.u8(self.samples.len() as u8);
        w.u8(self.fifo_overflow as u8);
        for s in self.samples() {
            w.u16(s.offset_10us);
            for v in s.acc {
                w.i16(v);
            }
            for v in s.gyr {
                w.i16(v);
            }
        }
        Ok(())
    }

    pub(crate) fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let declared = r.remaining();
        let t0_us = r.u32()?;
        let accel_range = AccelRange::from_code(r.u8()?)?;
        let gyro_range = GyroRange::from_code(r.u8()?)?;
        let count = r.u8()?;
        let flags = r.u8()?;
        if count == 0 || count as usize > MAX_IMU_SAMPLES {
            return Err(DecodeError::BadSampleCount(count));
        }
        if flags & !1 != 0 {
            return Err(DecodeError::ReservedBits(flags));
        }
        let expected = BATCH_HEADER_LEN + SAMPLE_LEN * count as usize;
        if expected != declared {
            return Err(DecodeError::PayloadLength { expected, declared });
        }
        let mut batch = ImuBatch::new(t0_us, accel_range, gyro_range);
        batch.fifo_overflow = flags & 1 != 0;
        for _ in 0..count {
            let offset_10us = r.u16()?;
            let acc = [r.i16()?, r.i16()?, r.i16()?];
            let gyr = [r.i16()?, r.i16()?, r.i16()?];
            // Cannot overflow: count <= MAX_IMU_SAMPLES was checked above.
            let _ = batch.push(ImuSample { offset_10us, acc, gyr });
        }
        if !strictly_increasing(batch.samples()) {
            return Err(DecodeError::NonMonotonicSamples);
        }
        Ok(batch)
    }
}

fn strictly_increasing(samples: &[ImuSample]) -> bool {
    samples.windows(2).all(|w| w[0].offset_10us < w[1].offset_10us)
}
