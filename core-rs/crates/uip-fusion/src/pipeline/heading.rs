//! Whether each node's heading can be trusted, and its re-estimation without a T-pose.
//!
//! VQF 6D observes tilt from gravity but heading only by integrating the gyro. A data gap
//! longer than [`super::MAX_BRIDGED_GAP_S`] leaves the rotation made meanwhile out of
//! the integral, and a reboot restarts the filter in an earth frame of its own: in both
//! cases the node's heading (its rotation about the vertical) is off by an unknown angle
//! that no later sample corrects. The node is then marked in every frame
//! (`Frame::heading_lost`) and in the stats until a T-pose or a re-estimation.
//!
//! Re-estimation. A body segment's heading relative to a reference segment (the pelvis;
//! the head for the pelvis itself) keeps the same mean over any stretch of one activity:
//! the knees and head face the way the pelvis faces, the forearms swing about a
//! horizontal axis. Each node keeps the circular mean of that relative heading over the
//! last [`REESTIMATE_WINDOW_S`] while its heading is trusted; after a loss the same mean
//! over as long of fresh data gives the unknown angle as the difference of the two,
//! applied only where it stands out from the spread of the two means. It assumes the wearer does the same kind of thing before and after the loss
//! (measured for walking in `docs/results/live-faults.md`); a new T-pose is always exact.
//!
//! Relative heading as a complex number: for `r = q_node · q_ref⁻¹` (world frame), the
//! twist of `r` about the vertical `u` has angle `2·atan2(r.v·u, r.w)`, and a yaw
//! correction `R_u(ψ)` on the node adds `ψ` to it exactly. Squaring `(r.w + i·r.v·u)`
//! gives that angle without the quaternion's sign ambiguity, weighted by how well the
//! twist is defined (it vanishes for a half turn about a horizontal axis).

use glam::{DQuat, DVec2, DVec3};
use uip_proto::SensorId;

use crate::frames::MODEL_UP;

/// Seconds of fresh data after a loss over which the relative heading is averaged
/// before the node's heading is re-estimated.
pub const REESTIMATE_WINDOW_S: f64 = 4.0;
/// Relative headings this far apart in time count as independent, s (about one gait
/// cycle): sets how many independent looks a window holds.
const DECORRELATION_S: f64 = 1.0;
/// A correction is applied only when it is this many standard errors from zero: a
/// smaller one cannot be told from the motion's own spread, and applying it would add
/// error to a heading that a short gap left nearly right.
const SIGNIFICANCE: f64 = 2.0;
/// Seconds of trusted data needed before a loss for a re-estimation.
const MIN_TRUSTED_S: f64 = 1.0;
/// The relative heading must be this consistent over the window (mean resultant length,
/// 0..1) to be used: a node turning freely against the pelvis has no stable mean.
const MIN_CONSISTENCY: f64 = 0.8;

/// Why a node's heading was lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeadingLoss {
    /// No samples for this long (node time, s): the rotation meanwhile is unknown.
    Gap {
        /// Length of the gap, s.
        seconds: f64,
    },
    /// The node rebooted: its filter restarted with a heading of its own.
    Reboot,
}

/// Whether a node's heading can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Heading {
    /// As calibrated (or never lost).
    #[default]
    Trusted,
    /// Off by an unknown angle since host time `since_s`.
    Lost {
        /// What caused it.
        cause: HeadingLoss,
        /// Host time of the loss, s.
        since_s: f64,
    },
    /// Re-estimated from the body after a loss, without a T-pose.
    Reestimated {
        /// What caused the loss.
        cause: HeadingLoss,
        /// Host time of the re-estimation, s.
        at_s: f64,
        /// The yaw correction applied, rad.
        correction_rad: f64,
        /// The node it was re-estimated against; `None` where every reference was lost
        /// too and this node (the pelvis) became the body's new heading reference.
        against: Option<SensorId>,
    },
}

impl Heading {
    /// True while the heading is off by an unknown angle.
    #[must_use]
    pub fn is_lost(&self) -> bool {
        matches!(self, Heading::Lost { .. })
    }

    /// Host time of the loss or the re-estimation, s (`None` while trusted).
    #[must_use]
    pub fn changed_at_s(&self) -> Option<f64> {
        match *self {
            Heading::Trusted => None,
            Heading::Lost { since_s: t, .. } | Heading::Reestimated { at_s: t, .. } => Some(t),
        }
    }
}

/// Sums of the squared relative twist over a stretch of frames.
#[derive(Debug, Clone, Copy, Default)]
struct TwistSum {
    sum: DVec2,
    /// Sum of the magnitudes: `|sum| / weight` is the mean resultant length.
    weight: f64,
    seconds: f64,
}

impl TwistSum {
    fn add(&mut self, z: DVec2, dt_s: f64) {
        self.sum += z;
        self.weight += z.length();
        self.seconds += dt_s;
    }

    fn merge(&mut self, other: &TwistSum) {
        self.sum += other.sum;
        self.weight += other.weight;
        self.seconds += other.seconds;
    }

    fn angle(&self) -> f64 {
        self.sum.y.atan2(self.sum.x)
    }

    fn resultant(&self) -> f64 {
        if self.weight > 0.0 { self.sum.length() / self.weight } else { 0.0 }
    }

    /// Variance of the window's mean angle, rad²: the circular variance (-2 ln R) over
    /// the window's independent looks.
    fn mean_variance(&self) -> f64 {
        -2.0 * self.resultant().clamp(1e-9, 1.0).ln() / (self.seconds / DECORRELATION_S).max(1.0)
    }
}

/// Length of one block of the trusted history, s.
const BLOCK_S: f64 = 0.5;

/// One node's heading state and the relative-heading windows that re-estimate it.
#[derive(Debug, Clone, Default)]
pub(super) struct HeadingTracker {
    pub(super) state: Heading,
    /// The last [`REESTIMATE_WINDOW_S`] of trusted frames, in blocks of [`BLOCK_S`]: a
    /// sliding window, so the pose held at calibration ages out of it.
    trusted: std::collections::VecDeque<TwistSum>,
    /// Frames since the loss.
    lost: TwistSum,
}

/// The reference segment whose heading another node's is compared with.
pub(super) fn reference_of(id: SensorId) -> SensorId {
    if id == SensorId::Pelvis { SensorId::Head } else { SensorId::Pelvis }
}

/// `(r.w + i·r.v·u)²` for `r = node · ref⁻¹`: see the module docs.
fn squared_twist(node: DQuat, reference: DQuat) -> DVec2 {
    let r = node * reference.conjugate();
    let (re, im) = (r.w, DVec3::new(r.x, r.y, r.z).dot(MODEL_UP));
    DVec2::new(re * re - im * im, 2.0 * re * im)
}

impl HeadingTracker {
    /// Marks the heading lost at host time `now_s` (a second loss keeps the first's time).
    pub(super) fn lose(&mut self, cause: HeadingLoss, now_s: f64) {
        let since_s = match self.state {
            Heading::Lost { since_s, .. } => since_s,
            _ => now_s,
        };
        self.state = Heading::Lost { cause, since_s };
        self.lost = TwistSum::default();
    }

    /// Trusted again (a T-pose or heading step); the trusted window starts over, since
    /// the calibration changes what "facing forward" is.
    pub(super) fn reset(&mut self) {
        *self = HeadingTracker::default();
    }

    fn trusted_window(&self) -> TwistSum {
        let mut w = TwistSum::default();
        self.trusted.iter().for_each(|b| w.merge(b));
        w
    }

    /// Takes one frame (`dt_s` after the previous) in which this node and its reference
    /// are both fresh, with the reference's heading trusted. Returns the yaw correction
    /// (rad, about the vertical, to apply to the node's earth heading) once a lost
    /// heading has been re-estimated.
    pub(super) fn observe(&mut self, node: DQuat, reference: DQuat, against: SensorId, dt_s: f64, now_s: f64) -> Option<f64> {
        let z = squared_twist(node, reference);
        let Heading::Lost { cause, .. } = self.state else {
            if self.trusted.back().is_none_or(|b| b.seconds >= BLOCK_S) {
                self.trusted.push_back(TwistSum::default());
                if self.trusted.len() as f64 * BLOCK_S > REESTIMATE_WINDOW_S + BLOCK_S {
                    self.trusted.pop_front();
                }
            }
            self.trusted.back_mut().unwrap_or_else(|| unreachable!()).add(z, dt_s);
            return None;
        };
        self.lost.add(z, dt_s);
        if self.lost.seconds < REESTIMATE_WINDOW_S {
            return None;
        }
        let before = self.trusted_window();
        if before.seconds < MIN_TRUSTED_S || self.lost.resultant() < MIN_CONSISTENCY {
            // Not observable from this window: start a new one.
            self.lost = TwistSum::default();
            return None;
        }
        let estimate = wrap_pi(before.angle() - self.lost.angle());
        let standard_error = (before.mean_variance() + self.lost.mean_variance()).sqrt();
        let correction = if estimate.abs() >= SIGNIFICANCE * standard_error { estimate } else { 0.0 };
        self.state = Heading::Reestimated { cause, at_s: now_s, correction_rad: correction, against: Some(against) };
        // The trusted window carries on from the corrected one.
        let corrected = TwistSum { sum: rotate(self.lost.sum, correction), ..self.lost };
        self.trusted = std::iter::once(corrected).collect();
        Some(correction)
    }

    /// Takes a fresh frame of a lost node with no usable reference: the node becomes the
    /// body's heading reference as it is (its heading error becomes the whole body's,
    /// which the pose does not see), and the others re-estimate against it. Only the
    /// pelvis does this, when the head is lost too.
    pub(super) fn reanchor(&mut self, now_s: f64) {
        let Heading::Lost { cause, .. } = self.state else { return };
        *self = HeadingTracker {
            state: Heading::Reestimated { cause, at_s: now_s, correction_rad: 0.0, against: None },
            ..HeadingTracker::default()
        };
    }
}

fn rotate(z: DVec2, angle: f64) -> DVec2 {
    let (s, c) = angle.sin_cos();
    DVec2::new(z.x * c - z.y * s, z.x * s + z.y * c)
}

fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_yaw_on_the_node_adds_to_the_relative_twist() {
        let reference = DQuat::from_euler(glam::EulerRot::YXZ, 0.3, 0.2, -0.1);
        let node = DQuat::from_euler(glam::EulerRot::YXZ, -0.7, 0.4, 0.3);
        let z0 = squared_twist(node, reference);
        let turned = squared_twist(DQuat::from_axis_angle(MODEL_UP, 0.5) * node, reference);
        let d = wrap_pi(turned.y.atan2(turned.x) - z0.y.atan2(z0.x));
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        // The quaternion's sign does not matter.
        assert!((squared_twist(-node, reference) - z0).length() < 1e-12);
    }

    #[test]
    fn a_lost_heading_is_recovered_from_a_steady_relative_heading() {
        let mut t = HeadingTracker::default();
        let dt = 1.0 / 60.0;
        let sway = |k: usize| DQuat::from_axis_angle(MODEL_UP, 0.15 * (k as f64 * 0.1).sin());
        let reference = |k: usize| DQuat::from_axis_angle(MODEL_UP, 0.01 * k as f64);
        // The node faces 0.4 rad left of the reference, swaying.
        let node = |k: usize, off: f64| DQuat::from_axis_angle(MODEL_UP, off) * sway(k) * DQuat::from_axis_angle(MODEL_UP, 0.4) * reference(k);
        let mut k = 0;
        for _ in 0..600 {
            assert_eq!(t.observe(node(k, 0.0), reference(k), SensorId::Pelvis, dt, k as f64 * dt), None);
            k += 1;
        }
        t.lose(HeadingLoss::Gap { seconds: 2.0 }, k as f64 * dt);
        // After the loss the node's heading is off by 1.1 rad.
        let mut got = None;
        for _ in 0..600 {
            if let Some(c) = t.observe(node(k, 1.1), reference(k), SensorId::Pelvis, dt, k as f64 * dt) {
                got = Some(c);
                break;
            }
            k += 1;
        }
        let c = got.expect("re-estimated");
        assert!((c + 1.1).abs() < 0.05, "correction {c}");
        assert!(matches!(t.state, Heading::Reestimated { .. }));
    }

    #[test]
    fn a_node_turning_freely_is_not_re_estimated() {
        let mut t = HeadingTracker::default();
        let dt = 1.0 / 60.0;
        for k in 0..600 {
            t.observe(DQuat::IDENTITY, DQuat::IDENTITY, SensorId::Pelvis, dt, k as f64 * dt);
        }
        t.lose(HeadingLoss::Reboot, 10.0);
        for k in 0..1200 {
            let spin = DQuat::from_axis_angle(MODEL_UP, k as f64 * 0.05);
            assert_eq!(t.observe(spin, DQuat::IDENTITY, SensorId::Pelvis, dt, 10.0 + k as f64 * dt), None);
        }
        assert!(t.state.is_lost());
    }
}
