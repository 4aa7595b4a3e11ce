//! Simulator settings: one struct, every field documented with its unit, default and
//! source (`docs/simulator.md` has the full table).

use uip_proto::{AccelRange, GyroRange, SensorId};

use crate::SimError;

/// NLOS range bias per unit occluded fraction of the harsher UWB variant, metres (an
/// assumption, not a measurement: 2 cm at the occlusion threshold, 10 cm through the
/// body). Set [`SimConfig::uwb_nlos_bias_per_fraction_m`] to it for that variant.
pub const NLOS_BIAS_VARIANT_M: f64 = 0.10;

const DEG: f64 = core::f64::consts::PI / 180.0;
/// Standard gravity used to convert datasheet `g` figures to m/s^2.
const G0: f64 = uip_proto::STANDARD_GRAVITY_MPS2;

/// How the nodes report UWB ranging.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UwbOutput {
    /// Broadcast ranging reports ([`uip_proto::UwbTimestamps`]): raw DW1000 TX/RX
    /// timestamps that the host solves by DS-TWR. What the project's firmware sends.
    Timestamps,
    /// Ranges solved on the nodes ([`uip_proto::UwbDistances`]): for each pair the
    /// higher-id node reports the DS-TWR range of the exchange that started one round
    /// earlier, computed from the same simulated timestamps.
    Distances,
}

/// How packets reach the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// One node forwards every node's packets it heard over UWB in
    /// [`uip_proto::Gateway`] frames over its single BLE link (split to stay within
    /// [`uip_proto::MAX_PACKET_LEN`]). A frame the gateway failed to receive is lost.
    Gateway {
        /// The forwarding node.
        node: SensorId,
    },
    /// Every node has its own BLE link and sends its own packets.
    Direct,
}

/// A still standing T-pose before the clip, so the host's calibration steps
/// (stand still, then T-pose) run on the simulated stream as on real nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationPrefix {
    /// Seconds of motionless T-pose (the canonical rest pose, facing the clip's first
    /// heading, feet on the floor). Default 3 s.
    pub still_s: f64,
    /// Seconds over which the T-pose blends into the clip's first frame (a smooth
    /// quintic ease, zero velocity and acceleration at both ends). Default 1 s.
    pub blend_s: f64,
}

impl Default for CalibrationPrefix {
    fn default() -> Self {
        CalibrationPrefix { still_s: 3.0, blend_s: 1.0 }
    }
}

/// Every setting of a simulation.
///
/// `SimConfig::default()` is a realistic session of the project's nodes;
/// [`SimConfig::noise_free`] turns every random error off while keeping the timing,
/// quantisation and wire format. Change fields on a default:
/// `let mut c = SimConfig::default(); c.transport = Transport::Direct;`.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    // --- kinematics -------------------------------------------------------------
    /// Gravity magnitude, m/s^2, along world −y. Default 9.81 (the project brief).
    pub gravity_mps2: f64,
    /// Smoothing of the acceleration signal: at frame times the specific force uses
    /// exactly the paper's Eq. 10 second difference with `n` = this value; `1` is the
    /// plain second difference of the B-spline. Positions, distances and orientations
    /// are not smoothed by it. Default 4 (paper / reference code at 60 Hz).
    pub accel_smoothing_frames: usize,
    /// Per-session strap placement error along the skin (sensor x/y plane), metres,
    /// standard deviation per axis. Default 0.01.
    pub mount_position_sigma_m: f64,
    /// Per-session strap rotation error, radians, standard deviation per axis of a
    /// small rotation in the sensor frame. Default 3°.
    pub mount_rotation_sigma_rad: f64,
    /// Optional still T-pose before the clip. Default `Some` (3 s still + 1 s blend).
    pub calibration_prefix: Option<CalibrationPrefix>,

    // --- IMU (LSM6DSO) ----------------------------------------------------------
    /// Output data rate in node-clock time, Hz. Default 100 (paper §3.2.2).
    pub imu_rate_hz: f64,
    /// Accelerometer full scale. Default ±16 g.
    pub accel_range: AccelRange,
    /// Gyroscope full scale. Default ±2000 dps.
    pub gyro_range: GyroRange,
    /// Gyroscope white-noise density, rad/s/√Hz. Default 3.8 mdps/√Hz (LSM6DSO
    /// datasheet, high-performance mode, independent of ODR and full scale).
    pub gyro_noise_density_rad_s_sqrt_hz: f64,
    /// Accelerometer white-noise density, m/s^2/√Hz. Default 90 µg/√Hz (upper end
    /// of the LSM6DSO's 70–90 µg/√Hz high-performance figures; noise grows with full
    /// scale and the project runs at ±16 g).
    pub accel_noise_density_mps2_sqrt_hz: f64,
    /// Gyroscope turn-on bias, rad/s, standard deviation per axis. Default 0.5 dps
    /// (datasheet zero-rate level ±1 dps typical, read as 2 σ).
    pub gyro_bias_sigma_rad_s: f64,
    /// Accelerometer turn-on bias, m/s^2, standard deviation per axis. Default 10 mg
    /// (datasheet zero-g level ±20 mg typical, read as 2 σ).
    pub accel_bias_sigma_mps2: f64,
    /// Gyroscope bias random walk, rad/s/√s. Default 5e-4 dps/√s (assumed; drifts
    /// ≈ 4 mdps per minute, below the datasheet's temperature drift).
    pub gyro_bias_walk_rad_s_sqrt_s: f64,
    /// Accelerometer bias random walk, m/s^2/√s. Default 1e-4 (assumed).
    pub accel_bias_walk_mps2_sqrt_s: f64,
    /// Jitter of the node's sample timestamps (interrupt latency), seconds, standard
    /// deviation. Default 20 µs.
    pub imu_timestamp_jitter_s: f64,

    // --- clocks -----------------------------------------------------------------
    /// Largest crystal error of a node's clocks, ppm; each node's MCU clock and
    /// DW1000 clock draw their own error uniformly in ±this. Default 20.
    pub clock_drift_ppm_max: f64,
    /// Node uptime at the start of the stream is drawn uniformly in this range,
    /// seconds (sets each node's clock offset). Default 5–600 s.
    pub uptime_at_start_s: (f64, f64),

    // --- UWB (DW1000, broadcast DS-TWR) ----------------------------------------------
    /// Ranging round period, seconds. Default 0.04 (25 Hz, paper §3.2.3).
    pub uwb_round_s: f64,
    /// Time between consecutive nodes' transmissions in a round, seconds. Default 2 ms.
    pub uwb_slot_s: f64,
    /// Range noise σ0 in line of sight, metres. Default 0.051 (paper Eq. 11).
    pub uwb_sigma_los_m: f64,
    /// Range noise σ1 when occluded, metres. Default 0.083 (paper Eq. 11).
    pub uwb_sigma_nlos_m: f64,
    /// Occluded fraction from which a link counts as occluded. Default 0.2 (Eq. 11).
    pub uwb_nlos_threshold: f64,
    /// Positive range bias of an occluded link per unit occluded fraction, metres: a
    /// link with fraction `c >= threshold` reads `c` × this too long. Default 0: the
    /// paper's measured model (Eq. 11) is zero-mean. [`NLOS_BIAS_VARIANT_M`] is the
    /// harsher variant the robustness rows and filter tests use.
    pub uwb_nlos_bias_per_fraction_m: f64,
    /// Probability that a node misses a frame on a line-of-sight link. Default 0.01.
    pub uwb_rx_loss_los: f64,
    /// Probability that a node misses a frame on an occluded link. Default 0.05.
    pub uwb_rx_loss_nlos: f64,
    /// Spacing of the points at which the line between two nodes is tested against
    /// the body, metres (at least 8 points per line). Default 0.02.
    pub occlusion_resolution_m: f64,
    /// Link-quality byte of a clear line of sight (mean). Default 230.
    pub link_quality_los: f64,
    /// Link-quality byte of a fully occluded link (mean); it falls linearly with the
    /// occluded fraction. Default 80.
    pub link_quality_occluded: f64,
    /// Noise on the link-quality byte, standard deviation. Default 8.
    pub link_quality_sigma: f64,
    /// What the nodes report. Default [`UwbOutput::Timestamps`].
    pub uwb_output: UwbOutput,

    // --- transport --------------------------------------------------------------
    /// Gateway or direct links. Default gateway through the pelvis node.
    pub transport: Transport,
    /// BLE connection interval, seconds; a notification waits for its link's next
    /// connection event. Default 15 ms (the shortest Apple allows; Web Bluetooth
    /// cannot set it).
    pub ble_connection_interval_s: f64,
    /// Fixed latency from connection event to the host's receive time, seconds.
    /// Default 2 ms.
    pub ble_host_latency_s: f64,
    /// Largest notification, bytes. Default 512 ([`uip_proto::MAX_PACKET_LEN`]).
    pub max_notification_len: usize,
    /// Interval of each node's [`uip_proto::Status`] packet, seconds. Default 1.
    pub status_interval_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            gravity_mps2: 9.81,
            accel_smoothing_frames: 4,
            mount_position_sigma_m: 0.01,
            mount_rotation_sigma_rad: 3.0 * DEG,
            calibration_prefix: Some(CalibrationPrefix::default()),
            imu_rate_hz: 100.0,
            accel_range: AccelRange::G16,
            gyro_range: GyroRange::Dps2000,
            gyro_noise_density_rad_s_sqrt_hz: 3.8e-3 * DEG,
            accel_noise_density_mps2_sqrt_hz: 90e-6 * G0,
            gyro_bias_sigma_rad_s: 0.5 * DEG,
            accel_bias_sigma_mps2: 10e-3 * G0,
            gyro_bias_walk_rad_s_sqrt_s: 5e-4 * DEG,
            accel_bias_walk_mps2_sqrt_s: 1e-4,
            imu_timestamp_jitter_s: 20e-6,
            clock_drift_ppm_max: 20.0,
            uptime_at_start_s: (5.0, 600.0),
            uwb_round_s: 0.04,
            uwb_slot_s: 0.002,
            uwb_sigma_los_m: 0.051,
            uwb_sigma_nlos_m: 0.083,
            uwb_nlos_threshold: 0.2,
            uwb_nlos_bias_per_fraction_m: 0.0,
            uwb_rx_loss_los: 0.01,
            uwb_rx_loss_nlos: 0.05,
            occlusion_resolution_m: 0.02,
            link_quality_los: 230.0,
            link_quality_occluded: 80.0,
            link_quality_sigma: 8.0,
            uwb_output: UwbOutput::Timestamps,
            transport: Transport::Gateway { node: SensorId::Pelvis },
            ble_connection_interval_s: 0.015,
            ble_host_latency_s: 0.002,
            max_notification_len: uip_proto::MAX_PACKET_LEN,
            status_interval_s: 1.0,
        }
    }
}

impl SimConfig {
    /// The default session with every random error off: exact mounts, no IMU noise,
    /// bias or timestamp jitter, perfect clocks, no UWB noise, bias or frame loss,
    /// constant link quality. Kept: kinematic smoothing, int16 quantisation and
    /// saturation, DW1000 tick rounding and 512-tick TX granularity, BLE timing, the
    /// calibration prefix. Random draws that are not errors (clock offsets, phases)
    /// still follow the seed.
    #[must_use]
    pub fn noise_free() -> Self {
        SimConfig {
            mount_position_sigma_m: 0.0,
            mount_rotation_sigma_rad: 0.0,
            gyro_noise_density_rad_s_sqrt_hz: 0.0,
            accel_noise_density_mps2_sqrt_hz: 0.0,
            gyro_bias_sigma_rad_s: 0.0,
            accel_bias_sigma_mps2: 0.0,
            gyro_bias_walk_rad_s_sqrt_s: 0.0,
            accel_bias_walk_mps2_sqrt_s: 0.0,
            imu_timestamp_jitter_s: 0.0,
            clock_drift_ppm_max: 0.0,
            uwb_sigma_los_m: 0.0,
            uwb_sigma_nlos_m: 0.0,
            uwb_nlos_bias_per_fraction_m: 0.0,
            uwb_rx_loss_los: 0.0,
            uwb_rx_loss_nlos: 0.0,
            link_quality_sigma: 0.0,
            ..SimConfig::default()
        }
    }

    /// Checks every field; the first bad one is reported.
    ///
    /// # Errors
    /// [`SimError::BadConfig`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field, reason| Err(SimError::BadConfig { field, reason });
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let prob = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !pos(self.gravity_mps2) {
            return bad("gravity_mps2", "must be finite and positive");
        }
        if self.accel_smoothing_frames == 0 || self.accel_smoothing_frames > 60 {
            return bad("accel_smoothing_frames", "must be 1..=60");
        }
        for (field, v) in [
            ("mount_position_sigma_m", self.mount_position_sigma_m),
            ("mount_rotation_sigma_rad", self.mount_rotation_sigma_rad),
            ("gyro_noise_density_rad_s_sqrt_hz", self.gyro_noise_density_rad_s_sqrt_hz),
            ("accel_noise_density_mps2_sqrt_hz", self.accel_noise_density_mps2_sqrt_hz),
            ("gyro_bias_sigma_rad_s", self.gyro_bias_sigma_rad_s),
            ("accel_bias_sigma_mps2", self.accel_bias_sigma_mps2),
            ("gyro_bias_walk_rad_s_sqrt_s", self.gyro_bias_walk_rad_s_sqrt_s),
            ("accel_bias_walk_mps2_sqrt_s", self.accel_bias_walk_mps2_sqrt_s),
            ("imu_timestamp_jitter_s", self.imu_timestamp_jitter_s),
            ("uwb_sigma_los_m", self.uwb_sigma_los_m),
            ("uwb_sigma_nlos_m", self.uwb_sigma_nlos_m),
            ("uwb_nlos_bias_per_fraction_m", self.uwb_nlos_bias_per_fraction_m),
            ("link_quality_sigma", self.link_quality_sigma),
            ("ble_host_latency_s", self.ble_host_latency_s),
        ] {
            if !nonneg(v) {
                return bad(field, "must be finite and >= 0");
            }
        }
        if self.mount_rotation_sigma_rad > 0.5 {
            return bad("mount_rotation_sigma_rad", "must be <= 0.5 rad (a small error)");
        }
        if self.mount_position_sigma_m > 0.1 {
            return bad("mount_position_sigma_m", "must be <= 0.1 m");
        }
        if let Some(p) = self.calibration_prefix {
            if !nonneg(p.still_s) || !nonneg(p.blend_s) || p.still_s + p.blend_s > 600.0 {
                return bad("calibration_prefix", "still_s and blend_s must be finite, >= 0, together <= 600 s");
            }
        }
        if !pos(self.imu_rate_hz) || self.imu_rate_hz > 1000.0 {
            return bad("imu_rate_hz", "must be in (0, 1000] Hz");
        }
        if self.imu_timestamp_jitter_s * 1e6 > 0.1 * 1e6 / self.imu_rate_hz {
            return bad("imu_timestamp_jitter_s", "must be below a tenth of the sample period");
        }
        if !(self.clock_drift_ppm_max.is_finite() && (0.0..=1000.0).contains(&self.clock_drift_ppm_max)) {
            return bad("clock_drift_ppm_max", "must be in [0, 1000] ppm");
        }
        let (u0, u1) = self.uptime_at_start_s;
        if !nonneg(u0) || !nonneg(u1) || u1 < u0 || u1 > 3.0e5 {
            return bad("uptime_at_start_s", "must be a range 0 <= min <= max <= 3e5 s");
        }
        if !pos(self.uwb_slot_s) || !pos(self.uwb_round_s) {
            return bad("uwb_round_s", "round and slot must be finite and positive");
        }
        if self.uwb_round_s < 7.0 * self.uwb_slot_s {
            return bad("uwb_round_s", "must leave room for six slots and the gateway's forwarding");
        }
        if self.uwb_round_s > 0.06 {
            return bad("uwb_round_s", "must be <= 60 ms (an IMU batch spans at most 65 ms)");
        }
        if self.imu_rate_hz * self.uwb_round_s > 16.0 {
            return bad("imu_rate_hz", "at most 16 samples per round fit one batch with margin");
        }
        if self.uwb_slot_s < 2e-4 {
            return bad("uwb_slot_s", "must be >= 200 µs (a DW1000 frame's air time)");
        }
        if !prob(self.uwb_nlos_threshold) {
            return bad("uwb_nlos_threshold", "must be in [0, 1]");
        }
        if !prob(self.uwb_rx_loss_los) {
            return bad("uwb_rx_loss_los", "must be a probability in [0, 1]");
        }
        if !prob(self.uwb_rx_loss_nlos) {
            return bad("uwb_rx_loss_nlos", "must be a probability in [0, 1]");
        }
        if !pos(self.occlusion_resolution_m) {
            return bad("occlusion_resolution_m", "must be finite and positive");
        }
        for (field, v) in [("link_quality_los", self.link_quality_los), ("link_quality_occluded", self.link_quality_occluded)] {
            if !(v.is_finite() && (1.0..=255.0).contains(&v)) {
                return bad(field, "must be in [1, 255]");
            }
        }
        if !pos(self.ble_connection_interval_s) || self.ble_connection_interval_s > 4.0 {
            return bad("ble_connection_interval_s", "must be in (0, 4] s");
        }
        if self.max_notification_len < 256 || self.max_notification_len > uip_proto::MAX_PACKET_LEN {
            return bad("max_notification_len", "must be in [256, 512] bytes (the largest packet plus a gateway header)");
        }
        if !pos(self.status_interval_s) {
            return bad("status_interval_s", "must be finite and positive");
        }
        Ok(())
    }
}
