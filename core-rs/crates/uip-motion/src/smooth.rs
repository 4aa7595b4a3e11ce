//! Zero-phase low-pass of a clip at its source rate, before resampling to 60 Hz.
//!
//! Optical mocap carries millimetres of marker jitter: CMU's cgspeed BVH at 120 fps has
//! 0.5–1 mm of root position noise and a few tenths of a degree on every joint, which
//! the second difference turns into tens of m/s² and the simulated gyroscope reads as
//! angular rate noise (measurements in `ARCHITECTURE.md` of `uip-fusion`). Human
//! movement has little above 10 Hz, and decimating 120 fps to 60 fps without a filter
//! folds the 30–60 Hz noise into the band. Each joint's local rotation and the root
//! translation therefore go through a second-order Butterworth low-pass run forwards
//! and backwards (no phase lag; fourth-order roll-off, −6 dB at the cutoff).

use glam::{DQuat, DVec3, DVec4};
use uip_body::JOINT_COUNT;

/// Cutoff of the motion low-pass, Hz. Winter (Biomechanics and Motor Control of Human
/// Movement) finds about 6 Hz by residual analysis for walking marker data, higher for
/// faster movement; 12 Hz keeps fast strikes and heel strikes (measured on CMU and
/// Bandai walks: the Eq. 10 accelerations the simulator uses change by < 3 %, the
/// unsmoothed second difference drops by half, stance feet stand stiller) while
/// removing the 15–60 Hz jitter.
pub const MOTION_CUTOFF_HZ: f64 = 12.0;

/// Second-order Butterworth low-pass coefficients `(b, a)` (bilinear transform,
/// prewarped) for cutoff `fc` at sample rate `fs`, or `None` when `fc` is not below
/// Nyquist (nothing to remove).
fn butterworth2(fc: f64, fs: f64) -> Option<([f64; 3], [f64; 2])> {
    if !(fc > 0.0 && fc < 0.5 * fs) {
        return None;
    }
    let w = (core::f64::consts::PI * fc / fs).tan();
    let k = core::f64::consts::SQRT_2;
    let norm = 1.0 + k * w + w * w;
    let b0 = w * w / norm;
    Some(([b0, 2.0 * b0, b0], [2.0 * (w * w - 1.0) / norm, (1.0 - k * w + w * w) / norm]))
}

/// One pass of the biquad over `x`, started in steady state at `x[0]`.
fn pass<T>(x: &[T], b: [f64; 3], a: [f64; 2]) -> Vec<T>
where
    T: Copy + core::ops::Add<Output = T> + core::ops::Sub<Output = T> + core::ops::Mul<f64, Output = T>,
{
    let mut out = Vec::with_capacity(x.len());
    let (mut x1, mut x2) = (x[0], x[0]);
    let (mut y1, mut y2) = (x[0], x[0]);
    for &v in x {
        let y = v * b[0] + x1 * b[1] + x2 * b[2] - y1 * a[0] - y2 * a[1];
        out.push(y);
        (x2, x1, y2, y1) = (x1, v, y1, y);
    }
    out
}

/// Forward-backward filter of `x` with odd (point-reflected) padding at both ends, so
/// a clip's first and last frames keep their values and slopes.
fn filtfilt<T>(x: &[T], b: [f64; 3], a: [f64; 2], pad: usize) -> Vec<T>
where
    T: Copy + core::ops::Add<Output = T> + core::ops::Sub<Output = T> + core::ops::Mul<f64, Output = T>,
{
    let n = x.len();
    let pad = pad.min(n.saturating_sub(1));
    if pad == 0 {
        return x.to_vec();
    }
    let (first, last) = (x[0], x[n - 1]);
    let mut ext = Vec::with_capacity(n + 2 * pad);
    ext.extend((1..=pad).rev().map(|k| first * 2.0 - x[k]));
    ext.extend_from_slice(x);
    ext.extend((1..=pad).map(|k| last * 2.0 - x[n - 1 - k]));
    let mut y = pass(&ext, b, a);
    y.reverse();
    let mut y = pass(&y, b, a);
    y.reverse();
    y[pad..pad + n].to_vec()
}

#[derive(Clone, Copy)]
struct V4(DVec4);
impl core::ops::Add for V4 {
    type Output = V4;
    fn add(self, o: V4) -> V4 {
        V4(self.0 + o.0)
    }
}
impl core::ops::Sub for V4 {
    type Output = V4;
    fn sub(self, o: V4) -> V4 {
        V4(self.0 - o.0)
    }
}
impl core::ops::Mul<f64> for V4 {
    type Output = V4;
    fn mul(self, k: f64) -> V4 {
        V4(self.0 * k)
    }
}

/// Low-passes every joint's local rotation and the root translation of a clip sampled
/// at `fps` with [`MOTION_CUTOFF_HZ`] (in place). Rotations are filtered as
/// sign-continuous quaternions and renormalised: exact to second order for the small
/// frame-to-frame turns of mocap (a few degrees).
pub(crate) fn low_pass(rot: &mut [[DQuat; JOINT_COUNT]], trans: &mut [DVec3], fps: f64) {
    let Some((b, a)) = butterworth2(MOTION_CUTOFF_HZ, fps) else { return };
    if rot.len() < 3 {
        return;
    }
    // Pad by about three time constants of the filter.
    let pad = ((3.0 * fps / MOTION_CUTOFF_HZ).ceil() as usize).max(6);
    for j in 0..JOINT_COUNT {
        let mut q: Vec<V4> = Vec::with_capacity(rot.len());
        for f in rot.iter() {
            let v = DVec4::from(f[j]);
            let v = match q.last() {
                Some(prev) if prev.0.dot(v) < 0.0 => -v,
                _ => v,
            };
            q.push(V4(v));
        }
        for (f, v) in rot.iter_mut().zip(filtfilt(&q, b, a, pad)) {
            f[j] = v.0.try_normalize().map_or(f[j], DQuat::from_vec4);
        }
    }
    let t = filtfilt(trans, b, a, pad);
    trans.copy_from_slice(&t);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_slow_motion_and_removes_jitter() {
        let fs = 120.0;
        let (b, a) = butterworth2(MOTION_CUTOFF_HZ, fs).unwrap();
        let tone = |f: f64| -> Vec<f64> { (0..1200).map(|k| (2.0 * core::f64::consts::PI * f * k as f64 / fs).sin()).collect() };
        let gain = |f: f64| {
            let y = filtfilt(&tone(f), b, a, 40);
            let mid = &y[300..900];
            (mid.iter().map(|v| v * v).sum::<f64>() / mid.len() as f64 * 2.0).sqrt()
        };
        assert!((gain(2.0) - 1.0).abs() < 0.01, "2 Hz gain {}", gain(2.0));
        assert!((gain(MOTION_CUTOFF_HZ) - 0.5).abs() < 0.02, "cutoff gain {}", gain(MOTION_CUTOFF_HZ));
        assert!(gain(40.0) < 0.01, "40 Hz gain {}", gain(40.0));
        // A straight line (constant velocity) passes untouched, ends included.
        let line: Vec<f64> = (0..50).map(|k| 0.3 + 0.01 * k as f64).collect();
        for (x, y) in line.iter().zip(filtfilt(&line, b, a, 30)) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
    }
}
