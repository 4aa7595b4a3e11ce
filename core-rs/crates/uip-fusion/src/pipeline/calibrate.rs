//! The guided calibration steps (still, T-pose, heading) run on the nodes' recent
//! history, and the per-node calibration they produce.

use glam::{DQuat, DVec3};
use uip_proto::{SensorId, SENSOR_COUNT};

use super::Pipeline;
pub use crate::calibration::MAX_TPOSE_ERROR_DEG;
use crate::calibration::{estimate_imu_offsets, solve_tpose, ImuOffsets, StillPeriodLimits};
use crate::frames::EARTH_TO_MODEL_WORLD;

/// Per-node calibration: sensor offsets, the node's heading in the shared body frame and
/// its mount. Identity until a calibration step sets it.
///
/// `R_segment_world = E2W · earth_heading · q_sensor_to_earth · inv(sensor_to_segment)`,
/// with `E2W` the one earth-to-model-world relabelling ([`crate::frames`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeCalibration {
    /// Subtracted from raw samples before the orientation filter.
    pub offsets: ImuOffsets,
    /// Yaw about earth z that takes this node's own (arbitrary) 6D heading to the shared
    /// body heading: every node's VQF starts with a heading of its own.
    pub earth_heading: DQuat,
    /// Rotation from the sensor frame to the segment frame (as `uip_body::SensorMount`).
    pub sensor_to_segment: DQuat,
}

impl Default for NodeCalibration {
    fn default() -> Self {
        NodeCalibration { offsets: ImuOffsets::ZERO, earth_heading: DQuat::IDENTITY, sensor_to_segment: DQuat::IDENTITY }
    }
}

impl NodeCalibration {
    /// Segment orientation in the model world from the node's 6D orientation.
    #[must_use]
    pub fn segment_to_world(&self, quat_sensor_to_earth: DQuat) -> DQuat {
        (EARTH_TO_MODEL_WORLD * self.earth_heading * quat_sensor_to_earth * self.sensor_to_segment.conjugate()).normalize()
    }

    /// Free acceleration in the model world from the earth-frame one.
    #[must_use]
    pub fn acc_to_world(&self, free_acc_earth_mps2: DVec3) -> DVec3 {
        EARTH_TO_MODEL_WORLD * (self.earth_heading * free_acc_earth_mps2)
    }
}

/// Uncertainty of a gyro bias measured by the still step, rad/s per axis (0.05°/s):
/// the mean of ≥ 1.2 s of samples with 4.3 mdps/√Hz of noise is good to a few mdps;
/// this leaves VQF's motion bias estimation room for the slow drift after it.
const STILL_BIAS_SIGMA_RAD_S: f64 = 0.05 * core::f64::consts::PI / 180.0;

/// The guided calibration steps, in the order a user performs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationStep {
    /// Nodes lying still (or worn, standing still): gyro and accelerometer offsets.
    Still,
    /// Standing in a T-pose, facing forward: each node's heading and mount.
    TPose,
    /// Standing facing the direction that should be the avatar's forward: re-zeroes the
    /// shared heading from the pelvis node (also corrects heading drift later).
    Heading,
}

impl CalibrationStep {
    /// Step for its name (`still`, `tpose`, `heading`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "still" => Some(Self::Still),
            "tpose" => Some(Self::TPose),
            "heading" => Some(Self::Heading),
            _ => None,
        }
    }

    /// Name of the step.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Still => "still",
            Self::TPose => "tpose",
            Self::Heading => "heading",
        }
    }
}

/// Why a calibration step was rejected; the message tells the user what to do.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CalibrationError {
    /// A node delivered no samples in the window.
    NoData(SensorId),
    /// A node moved during a step that needs stillness.
    Moved {
        /// Which node.
        node: SensorId,
        /// What the still-period check said.
        detail: String,
    },
    /// A segment is too far from the T-pose.
    NotInTPose {
        /// Which node.
        node: SensorId,
        /// Angle between its segment and the T-pose, degrees.
        off_by_deg: f64,
    },
    /// The pelvis node's forward direction is too steep to define a heading.
    HeadingUndefined,
}

impl std::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoData(n) => write!(f, "no data from the {} node during the step: check it is connected", n.name()),
            Self::Moved { node, detail } => write!(f, "the {} node moved ({detail}): hold still and repeat", node.name()),
            Self::NotInTPose { node, off_by_deg } => write!(
                f,
                "the {} segment is {off_by_deg:.0}° away from a T-pose: stand upright, arms straight out sideways, palms down, and repeat",
                node.name()
            ),
            Self::HeadingUndefined => write!(f, "the pelvis node is not upright: stand straight and repeat"),
        }
    }
}

impl std::error::Error for CalibrationError {}

impl Pipeline {
    /// Runs one calibration step on the samples of every node between host times
    /// `from_s` and `to_s`; on success the new calibration applies at once (to the
    /// history too, except offsets, which need new samples through the filter).
    ///
    /// # Errors
    /// The first node that fails the step, with the reason; nothing is changed then.
    pub fn calibrate(&mut self, step: CalibrationStep, from_s: f64, to_s: f64) -> Result<(), CalibrationError> {
        let mut windows: Vec<Vec<(f64, DQuat, DVec3, DVec3)>> = Vec::with_capacity(SENSOR_COUNT);
        for id in SensorId::ALL {
            let w: Vec<_> = self.window(id, from_s, to_s).collect();
            if w.is_empty() {
                return Err(CalibrationError::NoData(id));
            }
            windows.push(w);
        }
        // Every step is performed holding still: check that first.
        let mut offsets = [ImuOffsets::ZERO; SENSOR_COUNT];
        for id in SensorId::ALL {
            let w = &windows[id.index()];
            let gyr: Vec<DVec3> = w.iter().map(|s| s.2).collect();
            let acc: Vec<DVec3> = w.iter().map(|s| s.3).collect();
            let limits = StillPeriodLimits { min_duration_s: (to_s - from_s).min(1.5) * 0.8, ..StillPeriodLimits::default() };
            let period = self.nodes[id.index()].sample_period_s().ok_or(CalibrationError::NoData(id))?;
            offsets[id.index()] = estimate_imu_offsets(&gyr, &acc, period, &limits)
                .map_err(|e| CalibrationError::Moved { node: id, detail: e.to_string() })?;
        }
        match step {
            CalibrationStep::Still => {
                for (node, extra) in self.nodes.iter_mut().zip(offsets) {
                    let o = &mut node.calibration.offsets;
                    o.gyr_bias_rad_s += extra.gyr_bias_rad_s;
                    o.acc_offset_mps2 += extra.acc_offset_mps2;
                    // VQF has been estimating the same bias during the still period (its
                    // rest bias estimation): the input is now corrected by the measured
                    // mean, so the filter's own estimate restarts from zero, or the bias
                    // would be subtracted twice.
                    if let Some(f) = node.filter.as_mut() {
                        f.set_gyro_bias(DVec3::ZERO, STILL_BIAS_SIGMA_RAD_S);
                    }
                }
            }
            CalibrationStep::TPose => {
                let mut solved = Vec::with_capacity(SENSOR_COUNT);
                for id in SensorId::ALL {
                    let i = id.index();
                    let q = mean_quat(windows[i].iter().map(|s| s.1));
                    let s = solve_tpose(q, self.nominal_sensor_to_segment[i])
                        .map_err(|off_by_deg| CalibrationError::NotInTPose { node: id, off_by_deg })?;
                    solved.push(s);
                }
                for (node, s) in self.nodes.iter_mut().zip(solved) {
                    node.calibration.earth_heading = s.earth_heading;
                    node.calibration.sensor_to_segment = s.sensor_to_segment;
                    node.heading.reset();
                }
                self.reset_pair_filters();
            }
            CalibrationStep::Heading => {
                let p = SensorId::Pelvis.index();
                let q = mean_quat(windows[p].iter().map(|s| s.1));
                let seg = self.nodes[p].calibration.segment_to_world(q);
                let forward = seg * DVec3::Z;
                let horizontal = DVec3::new(forward.x, 0.0, forward.z);
                if horizontal.length() < 0.5 {
                    return Err(CalibrationError::HeadingUndefined);
                }
                // Rotate the whole body about the vertical so the pelvis faces +z.
                let yaw_world = -forward.x.atan2(forward.z);
                // The same yaw about earth z (E2W maps earth z to world y).
                let yaw_earth = DQuat::from_rotation_z(yaw_world);
                for node in &mut self.nodes {
                    node.calibration.earth_heading = (yaw_earth * node.calibration.earth_heading).normalize();
                }
                self.reset_pair_filters();
            }
        }
        Ok(())
    }

    /// Restarts the pair filters (their relative positions live in the world frame,
    /// which a heading change rotates).
    pub(super) fn reset_pair_filters(&mut self) {
        for p in &mut self.pairs {
            p.ekf = None;
        }
        self.body = None;
    }
}

/// Mean of nearby unit quaternions (sign-aligned sum, normalised): adequate for the
/// small spread of a held pose.
fn mean_quat(qs: impl Iterator<Item = DQuat>) -> DQuat {
    let mut first: Option<DQuat> = None;
    let mut sum = glam::DVec4::ZERO;
    for q in qs {
        let f = *first.get_or_insert(q);
        let v = glam::DVec4::from(q);
        sum += if f.dot(q) < 0.0 { -v } else { v };
    }
    if sum.length_squared() < 1e-24 {
        DQuat::IDENTITY
    } else {
        DQuat::from_vec4(sum.normalize())
    }
}
