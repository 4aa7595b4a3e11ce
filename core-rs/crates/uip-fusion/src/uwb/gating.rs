//! Plausibility gate on ranges (paper §3.2.4): before fusion, drop ranges that no
//! wearer of 1.5–2.0 m could produce, per pair and constant across subjects.
//!
//! Each pair's interval comes from a rigid-segment body model ([`anthropometry`],
//! Drillis & Contini ratios of height): the largest distance is the chain of segments
//! between the two mounts stretched out, scaled to the tallest body; the smallest is
//! the chain folded, scaled to the shortest body. Both are widened by a margin for
//! people whose proportions differ from the average and for ranging noise, so the gate
//! only removes gross errors (multipath, mismatched exchanges), never honest noise.
//! Ranges below zero are always rejected: no pair of mounts can overlap.

mod anthropometry;

use uip_proto::{Pair, PAIR_COUNT};

/// Relative widening of upper bounds: individual segment ratios differ from the
/// Drillis–Contini averages by several percent (and shoulders shrug).
pub const PROPORTION_MARGIN: f64 = 0.10;
/// Absolute widening of both bounds, m: 3σ of NLOS ranging noise (σ 0.083 m, paper
/// Eq. 11), so noisy but honest ranges near a bound pass.
pub const NOISE_MARGIN_M: f64 = 0.25;
/// Body heights the default gate admits, m (paper §3.2.4).
pub const DEFAULT_BODY_HEIGHTS_M: (f64, f64) = (1.5, 2.0);

/// Why a range was dropped.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateReject {
    /// The distance is NaN or infinite: a failed computation upstream.
    NotFinite,
    /// Shorter than the pair's mounts can come (or negative): usually a calibration
    /// offset gone wrong or a corrupted exchange.
    TooShort {
        /// Range given, m.
        distance_m: f64,
        /// Pair's lower bound, m.
        min_m: f64,
    },
    /// Longer than the pair's mounts can be apart on the tallest body: multipath
    /// (reflected path taken for the first path) or a corrupted exchange.
    TooLong {
        /// Range given, m.
        distance_m: f64,
        /// Pair's upper bound, m.
        max_m: f64,
    },
}

impl core::fmt::Display for GateReject {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::NotFinite => write!(f, "range is not a finite number"),
            Self::TooShort { distance_m, min_m } => write!(f, "range {distance_m:.3} m below the pair's {min_m:.3} m"),
            Self::TooLong { distance_m, max_m } => write!(f, "range {distance_m:.3} m above the pair's {max_m:.3} m"),
        }
    }
}

impl std::error::Error for GateReject {}

/// Why a gate could not be built.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GateConfigError {
    /// Heights not finite, not positive, or min above max.
    BadHeights,
}

impl core::fmt::Display for GateConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "body heights must be finite, positive and ordered")
    }
}

impl std::error::Error for GateConfigError {}

/// Per-pair plausible distance intervals, indexed by [`Pair::index`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlausibleRanges {
    bounds_m: [(f64, f64); PAIR_COUNT],
}

impl Default for PlausibleRanges {
    /// Intervals for body heights 1.5–2.0 m.
    fn default() -> Self {
        let (lo, hi) = DEFAULT_BODY_HEIGHTS_M;
        Self::for_body_heights(lo, hi).unwrap_or(PlausibleRanges { bounds_m: [(0.0, f64::INFINITY); PAIR_COUNT] })
    }
}

impl PlausibleRanges {
    /// Intervals for wearers from `min_height_m` to `max_height_m` tall.
    pub fn for_body_heights(min_height_m: f64, max_height_m: f64) -> Result<Self, GateConfigError> {
        let ok = min_height_m.is_finite() && max_height_m.is_finite() && min_height_m > 0.0 && min_height_m <= max_height_m;
        if !ok {
            return Err(GateConfigError::BadHeights);
        }
        let mut bounds_m = [(0.0, 0.0); PAIR_COUNT];
        for pair in Pair::all() {
            let (lo, hi) = anthropometry::distance_bounds(pair.a(), pair.b());
            let min_m = (lo * min_height_m - NOISE_MARGIN_M).max(0.0);
            let max_m = hi * max_height_m * (1.0 + PROPORTION_MARGIN) + NOISE_MARGIN_M;
            bounds_m[pair.index()] = (min_m, max_m);
        }
        Ok(PlausibleRanges { bounds_m })
    }

    /// `(min_m, max_m)` of a pair.
    #[must_use]
    pub fn for_pair(&self, pair: Pair) -> (f64, f64) {
        self.bounds_m[pair.index()]
    }

    /// Checks a distance of `pair`, m. Pass calibrated distances
    /// ([`super::RangeCalibration::apply`]): the bounds are true distances.
    pub fn check(&self, pair: Pair, distance_m: f64) -> Result<(), GateReject> {
        if !distance_m.is_finite() {
            return Err(GateReject::NotFinite);
        }
        let (min_m, max_m) = self.for_pair(pair);
        // A range below zero is never plausible, even where the folded bound is zero.
        if distance_m < min_m || distance_m < 0.0 {
            return Err(GateReject::TooShort { distance_m, min_m });
        }
        if distance_m > max_m {
            return Err(GateReject::TooLong { distance_m, max_m });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
