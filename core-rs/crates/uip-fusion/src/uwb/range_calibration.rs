//! Range calibration (paper §3.2.3): one affine map raw → true range for all nodes.
//!
//! One map for all pairs works because the nodes apply their antenna delay on board
//! and share hardware: what remains is a common offset (residual antenna delay) and a
//! scale (clock and propagation-speed error). The pipeline applies the map of its
//! [`crate::pipeline::PipelineConfig`] (the identity unless one is given) before gating
//! and the pair filters.

/// Affine range calibration `true ≈ scale · raw + offset_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeCalibration {
    /// Dimensionless scale of raw ranges.
    pub scale: f64,
    /// Offset added after scaling, m (mostly residual antenna delay).
    pub offset_m: f64,
}

impl Default for RangeCalibration {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl RangeCalibration {
    /// No correction.
    pub const IDENTITY: RangeCalibration = RangeCalibration { scale: 1.0, offset_m: 0.0 };

    /// Calibrated range, m.
    #[must_use]
    pub fn apply(&self, raw_m: f64) -> f64 {
        self.scale * raw_m + self.offset_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn applies_scale_then_offset() {
        let c = RangeCalibration { scale: 1.01, offset_m: -0.05 };
        assert!((c.apply(2.0) - 1.97).abs() < 1e-12);
        assert_eq!(RangeCalibration::IDENTITY.apply(1.234), 1.234);
    }
}
