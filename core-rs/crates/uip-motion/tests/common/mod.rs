//! Test helpers: real clips extracted at test time from ../shared/data/mocap (never
//! committed), and measurements on imported motions.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use uip_body::{Body, ContactKind, Joint, Side};
use uip_motion::Motion;

/// `$UIP_SHARED/data/mocap` (what the test scripts export), else `<repo>/../shared/data/mocap`.
pub fn mocap_dir() -> PathBuf {
    match std::env::var_os("UIP_SHARED") {
        Some(s) => PathBuf::from(s).join("data/mocap"),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../../shared/data/mocap"),
    }
}

/// Extract `members` of `archive` (a .tar.xz in the mocap folder) into a fresh temp dir
/// with the system `tar` (xz support), returning the dir (deleted on drop).
pub fn extract(archive: &str, members: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = mocap_dir().join(archive);
    assert!(path.exists(), "mocap archive missing: {}", path.display());
    let out = Command::new("tar")
        .arg("-xJf")
        .arg(&path)
        .arg("-C")
        .arg(dir.path())
        .args(members)
        .output()
        .expect("run tar");
    assert!(out.status.success(), "tar failed: {}", String::from_utf8_lossy(&out.stderr));
    dir
}

/// Per frame, per foot (left, right): lowest heel/ball point height and its speed (3-D).
pub struct FootTrack {
    pub height_m: Vec<[f64; 2]>,
    pub speed_mps: Vec<[f64; 2]>,
}

pub fn foot_track(body: &Body, m: &Motion) -> FootTrack {
    let mut low = Vec::with_capacity(m.frames());
    for f in 0..m.frames() {
        let g = body.forward_kinematics(&m.pose(f).unwrap());
        let pts = body.contact_points_m(&g);
        let mut side = [(f64::INFINITY, DVec3::ZERO); 2];
        for (c, p) in body.contacts().iter().zip(pts) {
            if c.kind == ContactKind::Toe {
                continue;
            }
            let s = usize::from(c.side == Side::Right);
            if p.y < side[s].0 {
                side[s] = (p.y, p);
            }
        }
        low.push(side);
    }
    let dt = 1.0 / f64::from(m.fps);
    let mut speed = vec![[0.0; 2]; low.len()];
    for f in 1..low.len().saturating_sub(1) {
        for s in 0..2 {
            let d = low[f + 1][s].1 - low[f - 1][s].1;
            speed[f][s] = d.length() / (2.0 * dt);
        }
    }
    FootTrack { height_m: low.iter().map(|l| [l[0].0, l[1].0]).collect(), speed_mps: speed }
}

/// Stance: a foot whose lowest point moves slower than this (3-D; a foot in the air
/// at the top of a jump is slow horizontally but not vertically).
pub const STANCE_SPEED_MPS: f64 = 0.2;

/// Heights (m) of the lowest sole point of each foot during stance frames.
pub fn stance_heights(t: &FootTrack) -> Vec<f64> {
    let mut h = Vec::new();
    for f in 1..t.height_m.len().saturating_sub(1) {
        for s in 0..2 {
            if t.speed_mps[f][s] < STANCE_SPEED_MPS {
                h.push(t.height_m[f][s]);
            }
        }
    }
    h
}

/// Mean horizontal root speed, m/s.
pub fn mean_root_speed(m: &Motion) -> f64 {
    let r = &m.root_translation;
    let mut d = 0.0;
    for w in r.windows(2) {
        let v = w[1] - w[0];
        d += DVec3::new(v.x, 0.0, v.z).length();
    }
    d / m.duration_s().max(1e-9)
}

pub fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Largest deviation over frames of any bone length from the body's rest length, m.
pub fn max_bone_length_error(body: &Body, m: &Motion) -> f64 {
    let mut worst: f64 = 0.0;
    for f in 0..m.frames() {
        let g = body.forward_kinematics(&m.pose(f).unwrap());
        for j in Joint::ALL.into_iter().skip(1) {
            let p = j.parent().unwrap();
            let l = (g.position(j) - g.position(p)).length();
            worst = worst.max((l - body.bone_length_m(j)).abs());
        }
    }
    worst
}

/// Fraction of frames where the knee's local rotation (angle > 20 deg) turns about an
/// axis within 30 deg of the canonical lateral axis (+-x): a hinge, as a knee must be.
/// A wrong rest alignment (twist) shows up as knee bends about the wrong axis.
pub fn knee_hinge_fraction(m: &Motion) -> f64 {
    let mut n = 0;
    let mut ok = 0;
    for f in 0..m.frames() {
        for j in [Joint::LKnee, Joint::RKnee] {
            let (axis, angle) = m.local_rotations[f][j.index()].to_axis_angle();
            if angle.to_degrees() > 20.0 && angle.to_degrees() < 340.0 {
                n += 1;
                if axis.x.abs() > 30f64.to_radians().cos() {
                    ok += 1;
                }
            }
        }
    }
    if n == 0 { f64::NAN } else { ok as f64 / n as f64 }
}

/// Fraction of frames with the elbow bent by more than 25 deg in which the forearm lies
/// in the upper arm's x-z plane (within 30 deg): the elbow is a hinge about the upper
/// arm's y axis (T-pose, palms down), whatever the forearm's own twist. A wrong twist of
/// the upper arm frame shows up as forearms bending in the wrong plane.
pub fn elbow_hinge_fraction(m: &Motion) -> f64 {
    let (mut n, mut ok) = (0, 0);
    for f in 0..m.frames() {
        for (j, sx) in [(Joint::LElbow, 1.0), (Joint::RElbow, -1.0)] {
            let d = m.local_rotations[f][j.index()] * DVec3::new(sx, 0.0, 0.0);
            if (d.x * sx).clamp(-1.0, 1.0).acos().to_degrees() > 25.0 {
                n += 1;
                if d.y.abs() < 30f64.to_radians().sin() * (1.0 - d.x * d.x).sqrt() {
                    ok += 1;
                }
            }
        }
    }
    if n == 0 { f64::NAN } else { ok as f64 / n as f64 }
}

/// Largest frame-to-frame angular rate of any joint's global orientation, deg/s: a
/// jump between frames (a reference pose left in, a bad retarget) shows up here.
pub fn max_joint_rate_dps(body: &Body, m: &Motion) -> f64 {
    let mut worst: f64 = 0.0;
    let mut prev = None;
    for f in 0..m.frames() {
        let g = body.forward_kinematics(&m.pose(f).unwrap());
        if let Some(p) = &prev {
            for j in Joint::ALL {
                let a: &uip_body::GlobalPose = p;
                worst = worst.max(a.rotation(j).angle_between(g.rotation(j)).to_degrees() * f64::from(m.fps));
            }
        }
        prev = Some(g);
    }
    worst
}
