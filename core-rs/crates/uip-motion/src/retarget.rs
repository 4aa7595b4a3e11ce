//! Retargeting a source clip onto the canonical body.
//!
//! 1. Find each source joint's frame in the source's own T-pose, `T_s` (source world):
//!    walk the source tree parents first from a reference pose (the zero pose, or for
//!    skeletons with baked pre-rotations the snapped mean pose, see `RestFrames`) and
//!    align each mapped joint as [`Align`] says: limbs are turned by the smallest
//!    rotation that lays their bone along the canonical rest bone (A-pose arms, splayed
//!    legs); torso, head, collars keep their reference frame; pelvis and spine3 take
//!    their yaw from their left and right children. The chain below a joint starts from
//!    its corrected frame.
//! 2. Per frame, canonical global rotation `G_c = W G_s T_s^-1 W^-1` (W: source world to
//!    canonical world; identity for the y-up BVH/ASF sources): the source's rotation away
//!    from its T-pose is the canonical rotation away from the canonical T-pose rest.
//!    Canonical joints without a source copy their parent. Local rotations follow.
//! 3. Root translation: the source pelvis joint's world position times canonical leg
//!    length / source leg length (hip-knee-ankle), so stride matches the body.
//! 4. Low-pass at 12 Hz, zero phase (`smooth`: mocap jitter, and the anti-alias filter
//!    the decimation to 60 Hz needs), resample to 60 Hz (slerp, linear), level the
//!    floor and put it under the feet ([`level_and_floor`]).
//!
//! Before all this, a leading reference pose is dropped ([`reference_lead_in`]): the
//! cgspeed CMU BVH releases start every clip with the rig's T-pose, which is no motion
//! and would make the first 60 Hz frame jump by metres per second.

use glam::{DMat3, DQuat, DVec3};
use uip_body::{Body, ContactKind, GlobalPose, Joint, Pose, JOINT_COUNT};

use crate::error::{MotionError, MotionErrorKind as K};
use crate::skeletons::{RestFrames, SkeletonMap};
use crate::source::SourceClip;
use crate::{LengthUnit, Motion, SourceInfo, MOTION_FPS};

/// Low percentile of the per-frame lowest sole point taken as the floor when no sole
/// point is ever still: robust to a few frames of foot-through-floor noise.
const FLOOR_PERCENTILE: f64 = 0.05;
/// A sole point slower than this (m/s, 3-D) is taken to stand on the floor.
const STILL_MPS: f64 = 0.15;
/// Fraction of frames with a still sole point needed to trust them for the floor.
const MIN_STILL_FRACTION: f64 = 0.1;

/// How a canonical joint's source frame is aligned to the canonical rest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Align {
    /// Two directions: left-right across the listed joint pairs (exact), and the
    /// reference pose's world up. Pelvis and spine3, whose two sides fix their yaw.
    Frame(&'static [(Joint, Joint)]),
    /// Keep the reference frame: torso, collars, head, feet, hands. These are upright in
    /// both rests; their rest bone directions differ by anatomy (where a rig puts its
    /// spine joints), not by pose, and turning them would bend the spine at rest.
    Keep,
    /// Turn the frame so its bone (towards the first usable listed joint, else its end
    /// site) lies along the canonical rest bone: limbs, whose rest poses differ between
    /// rigs (A-pose arms, splayed ASF legs, Bandai's folded zero pose).
    Bone(&'static [Joint]),
    /// [`Align::Bone`] for skeletons whose frames are snapped guesses, else
    /// [`Align::Keep`]: the ankle. A measured zero pose stands flat-footed, so its foot
    /// frame is right as it is; a snapped frame is only axis-aligned, and a rig's foot
    /// bone is not (it points down to the ball of the foot).
    BoneIfSnapped(&'static [Joint]),
}

fn alignment(j: Joint) -> Align {
    use Joint::*;
    match j {
        Pelvis => Align::Frame(&[(LHip, RHip)]),
        Spine3 => Align::Frame(&[(LCollar, RCollar), (LShoulder, RShoulder)]),
        LHip => Align::Bone(&[LKnee]),
        RHip => Align::Bone(&[RKnee]),
        LKnee => Align::Bone(&[LAnkle]),
        RKnee => Align::Bone(&[RAnkle]),
        LAnkle => Align::BoneIfSnapped(&[LFoot]),
        RAnkle => Align::BoneIfSnapped(&[RFoot]),
        LShoulder => Align::Bone(&[LElbow]),
        RShoulder => Align::Bone(&[RElbow]),
        LElbow => Align::Bone(&[LWrist, LHand]),
        RElbow => Align::Bone(&[RWrist, RHand]),
        LWrist => Align::Bone(&[LHand]),
        RWrist => Align::Bone(&[RHand]),
        _ => Align::Keep,
    }
}

struct Ctx<'a> {
    clip: &'a SourceClip,
    /// reference-pose local rotation per source joint
    s: Vec<DQuat>,
    /// source joint per canonical joint
    src: [Option<usize>; JOINT_COUNT],
    /// canonical rest positions
    pc: [DVec3; JOINT_COUNT],
    eps: f64,
}

impl Ctx<'_> {
    /// Position of source joint `d` in the frame of its ancestor `a`, reference pose.
    fn in_frame_of(&self, a: usize, d: usize) -> Option<DVec3> {
        let joints = &self.clip.skeleton.joints;
        let mut v = joints[d].offset;
        let mut n = joints[d].parent?;
        while n != a {
            v = joints[n].offset + self.s[n] * v;
            n = joints[n].parent?;
        }
        Some(v)
    }

    /// First canonical target among `cands` whose source vector from `a` is usable.
    fn direction(&self, a: usize, cands: &[Joint]) -> Option<(DVec3, Joint)> {
        cands.iter().find_map(|&c| {
            let d = self.src[c.index()]?;
            let v = self.in_frame_of(a, d)?;
            (v.length() > self.eps).then_some((v, c))
        })
    }

    /// Source joint of the first listed canonical joint that has one.
    fn dir_child(&self, cands: &[Joint]) -> Option<usize> {
        cands.iter().find_map(|c| self.src[c.index()])
    }

    fn pair(&self, a: usize, pairs: &[(Joint, Joint)]) -> Option<(DVec3, Joint, Joint)> {
        pairs.iter().find_map(|&(l, r)| {
            let vl = self.in_frame_of(a, self.src[l.index()]?)?;
            let vr = self.in_frame_of(a, self.src[r.index()]?)?;
            ((vl - vr).length() > self.eps).then_some((vl - vr, l, r))
        })
    }
}

/// For the upper limb joints: the hinge joint below, the joint after it, and the hinge
/// axis in the canonical T-pose (palms down: elbows bend the forearm forward about -y
/// on the left, +y on the right; knees bend the shank backward about +x).
fn hinge_of(j: Joint) -> Option<(Joint, Joint, DVec3)> {
    use Joint::*;
    match j {
        LShoulder => Some((LElbow, LWrist, -DVec3::Y)),
        RShoulder => Some((RElbow, RWrist, DVec3::Y)),
        LHip => Some((LKnee, LAnkle, DVec3::X)),
        RHip => Some((RKnee, RAnkle, DVec3::X)),
        _ => None,
    }
}

/// Smallest bend (degrees) of a hinge for a frame to tell its bend plane.
const HINGE_MIN_BEND_DEG: f64 = 20.0;

/// T-pose frame of a limb's upper segment from the bend plane of the hinge below it.
///
/// Over frames where the hinge (source joint `mid`) bends by more than
/// [`HINGE_MIN_BEND_DEG`], the lower segment's direction (`mid` to `tip`), seen in the
/// upper segment's frame, sweeps a plane whose normal is the hinge axis. The frame is the
/// one that lays the upper bone along `bone_c` and that axis along `hinge_c` (canonical,
/// in source world axes). `None` when fewer than 5 % of frames (and 10) bend, or the bend
/// direction is inconsistent (not a hinge).
fn hinge_twist(globals: &[(Vec<DQuat>, Vec<DVec3>)], upper: usize, mid: usize, tip: usize, bone_c: DVec3, hinge_c: DVec3) -> Option<DQuat> {
    let mut sum = DVec3::ZERO;
    let mut count = 0usize;
    let mut bone_sum = DVec3::ZERO;
    let min_sin = HINGE_MIN_BEND_DEG.to_radians().sin();
    for (g, p) in globals {
        let inv = g[upper].inverse();
        let (Some(u), Some(d)) = ((inv * (p[mid] - p[upper])).try_normalize(), (inv * (p[tip] - p[mid])).try_normalize()) else {
            continue;
        };
        bone_sum += u;
        let n = u.cross(d);
        if n.length() > min_sin && u.dot(d) < 0.999 {
            sum += n.normalize();
            count += 1;
        }
    }
    let n = globals.len();
    if count < 10 || (count as f64) < 0.05 * n as f64 || sum.length() < 0.5 * count as f64 {
        return None;
    }
    let t = frame(bone_c, hinge_c)? * frame(bone_sum, sum)?.inverse();
    Some(t)
}

/// Largest pitch/roll correction [`flat_foot`] applies, degrees.
const MAX_FLAT_FOOT_DEG: f64 = 35.0;
/// A joint within this many leg lengths of its lowest height over the clip is "down".
const DOWN_LEGS: f64 = 0.03;

/// Make the canonical foot flat when the source foot is down on the floor.
///
/// For skeletons whose foot frame is only a snapped guess (see `Align::BoneIfSnapped`)
/// the foot bone direction says little about how the foot sits on the floor: rigs put
/// their toe joint at different heights. But a foot whose ankle and toe joints are both
/// at their lowest (within [`DOWN_LEGS`] of their 5th-percentile height over the clip)
/// stands flat: standing, walking stance and the flat moment of a running stride alike.
/// Over those frames, average the world up direction as seen from the canonical foot's
/// rest frame (`t0 G_s^-1 up`) and turn `t0` so it becomes straight up. `None` (keep
/// `t0`) when fewer than 3 % of frames (and 5) qualify or the turn would exceed
/// [`MAX_FLAT_FOOT_DEG`] (a clip that never stands flat-footed).
fn flat_foot(globals: &[(Vec<DQuat>, Vec<DVec3>)], ankle: usize, toe: Option<usize>, t0: DQuat, up: DVec3, leg: f64) -> Option<DQuat> {
    let toe = toe?;
    let n = globals.len();
    let low = |j: usize| {
        let mut h: Vec<f64> = globals.iter().map(|g| g.1[j].dot(up)).collect();
        h.sort_by(f64::total_cmp);
        h[(h.len() - 1) / 20]
    };
    let (la, lt) = (low(ankle), low(toe));
    let tol = DOWN_LEGS * leg;
    let mut sum = DVec3::ZERO;
    let mut count = 0usize;
    for (g, p) in globals {
        if p[ankle].dot(up) < la + tol && p[toe].dot(up) < lt + tol {
            sum += t0 * (g[ankle].inverse() * up);
            count += 1;
        }
    }
    if count < 5 || (count as f64) < 0.03 * n as f64 {
        return None;
    }
    let c = arc(sum, up)?;
    (c.angle_between(DQuat::IDENTITY).to_degrees() <= MAX_FLAT_FOOT_DEG).then_some(c * t0)
}

/// Largest angle (rad) between a joint's first-frame rotation and its rest for the
/// first frame to count as the file's reference (zero-channel) pose: real captures never
/// hold every joint this exactly at the rig's zero.
const REFERENCE_POSE_TOLERANCE_RAD: f64 = 1e-6;
/// Time after a reference frame that is dropped with it, s. The cgspeed releases
/// smoothed their channels across the T-pose they prepended, so the next frames ease
/// from the T-pose into the motion and overshoot: over the 93 cgspeed clips of the
/// shared archive the median largest second difference of a channel is 16, 4, 7, 10, 7,
/// 3, 1.6, 2.2, 0.6 degrees at frames 1 to 9 (at 120 fps) and 0.3 to 0.7 afterwards.
/// 0.075 s drops frames 1 to 9 at 120 fps.
const REFERENCE_SETTLE_S: f64 = 0.075;

/// Canonical joints that a reference T-pose holds exactly at rest (cgspeed's: both arm
/// chains and the head; its legs and spine carry small fixed angles).
const REFERENCE_JOINTS: [Joint; 9] = [
    Joint::LCollar,
    Joint::RCollar,
    Joint::LShoulder,
    Joint::RShoulder,
    Joint::LElbow,
    Joint::RElbow,
    Joint::LWrist,
    Joint::RWrist,
    Joint::Head,
];

/// Number of leading frames of `clip` that are a reference pose rather than motion:
/// frame 0 when the source joints of both arms (collar to wrist) and the head sit
/// exactly at their rest rotations (the file's zero channels: the rig's T-pose), plus
/// the settling after it ([`REFERENCE_SETTLE_S`]). `src` maps canonical joints to
/// source joints. Kept when less than a second of motion would remain; 0 when frame 0
/// is a captured pose.
///
/// All 93 cgspeed "Daz-friendly" clips in the shared archive start this way; the CMU
/// 31-joint BVH, ASF/AMC and Bandai Namco files do not. On CMU 07_01 (a plain walk)
/// the T-pose frame swung the arms down within the first 17 ms of the 60 Hz clip:
/// 2700–3200 deg/s at the forearms (beyond a ±2000 dps gyroscope) and 130 m/s² at the
/// wrists, and the clip's wrist acceleration RMS (Eq. 10, n = 4) read 15 m/s², 9 without.
pub(crate) fn reference_lead_in(clip: &SourceClip, src: &[Option<usize>; JOINT_COUNT]) -> usize {
    let Some(first) = clip.local_rotations.first() else { return 0 };
    let at_rest = REFERENCE_JOINTS.iter().all(|j| {
        src[j.index()].is_some_and(|i| first[i].angle_between(clip.rest_local[i]) <= REFERENCE_POSE_TOLERANCE_RAD)
    });
    if !at_rest {
        return 0;
    }
    let lead = 1 + (REFERENCE_SETTLE_S * clip.fps).round() as usize;
    if clip.frames() >= lead + clip.fps.ceil() as usize { lead } else { 0 }
}

/// Largest angle of the zero pose's spine from up, and of its legs from down, for the
/// zero pose to count as a T- or A-pose (A-pose legs splay by ~10 deg).
const UPRIGHT_MAX_DEG: f64 = 30.0;

/// Whether the source's zero pose (zero channels, rest offsets) stands upright: pelvis
/// to chest within [`UPRIGHT_MAX_DEG`] of up and each hip to ankle as far from down.
/// A rig that bakes pre-rotations into its channels (Bandai Namco's folded zero pose)
/// does not.
fn zero_pose_upright(clip: &SourceClip, src: &[Option<usize>; JOINT_COUNT]) -> bool {
    let joints = &clip.skeleton.joints;
    let mut g = vec![DQuat::IDENTITY; joints.len()];
    let mut p = vec![DVec3::ZERO; joints.len()];
    for (i, j) in joints.iter().enumerate() {
        if let Some(par) = j.parent {
            p[i] = p[par] + g[par] * j.offset;
            g[i] = g[par] * clip.rest_local[i];
        } else {
            g[i] = clip.rest_local[i];
        }
    }
    let at = |j: Joint| src[j.index()].map(|i| p[i]);
    let within = |a: Option<DVec3>, b: Option<DVec3>, dir: DVec3| match (a, b) {
        (Some(a), Some(b)) => (b - a).try_normalize().is_some_and(|d| d.angle_between(dir).to_degrees() <= UPRIGHT_MAX_DEG),
        _ => false,
    };
    within(at(Joint::Pelvis), at(Joint::Spine3), DVec3::Y)
        && within(at(Joint::LHip), at(Joint::LAnkle), -DVec3::Y)
        && within(at(Joint::RHip), at(Joint::RAnkle), -DVec3::Y)
}

/// Rotation whose x axis is `x` and whose y axis is `y` made orthogonal to it.
fn frame(x: DVec3, y: DVec3) -> Option<DQuat> {
    let x = x.try_normalize()?;
    let z = x.cross(y).try_normalize()?;
    Some(DQuat::from_mat3(&DMat3::from_cols(x, z.cross(x), z)))
}

fn arc(from: DVec3, to: DVec3) -> Option<DQuat> {
    Some(DQuat::from_rotation_arc(from.try_normalize()?, to.try_normalize()?))
}

/// The 24 rotations that permute and flip the coordinate axes.
fn cube_rotations() -> Vec<DQuat> {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z, -DVec3::X, -DVec3::Y, -DVec3::Z];
    let mut out = Vec::with_capacity(24);
    for x in axes {
        for y in axes {
            if x.dot(y).abs() < 0.5 {
                out.push(DQuat::from_mat3(&DMat3::from_cols(x, y, x.cross(y))));
            }
        }
    }
    out
}

/// Mean of unit quaternions (sign-aligned sum), snapped to the nearest cube rotation.
fn snapped_mean(qs: impl Iterator<Item = DQuat>) -> DQuat {
    let mut acc = glam::DVec4::ZERO;
    let mut first: Option<DQuat> = None;
    for q in qs {
        let f = *first.get_or_insert(q);
        let q = if f.dot(q) < 0.0 { -q } else { q };
        acc += glam::DVec4::from(q);
    }
    let mean = acc.try_normalize().map_or(DQuat::IDENTITY, DQuat::from_vec4);
    cube_rotations().into_iter().max_by(|a, b| a.dot(mean).abs().total_cmp(&b.dot(mean).abs())).unwrap_or(DQuat::IDENTITY)
}

fn degenerate(clip: &SourceClip, m: String) -> MotionError {
    MotionError::new(&clip.source, None, K::Degenerate(m))
}

/// Source leg length (mean of both sides, hip-knee-ankle), source units.
fn leg_length(ctx: &Ctx<'_>) -> Option<f64> {
    let side = |h: Joint, k: Joint, a: Joint| -> Option<f64> {
        let (h, k, a) = (ctx.src[h.index()]?, ctx.src[k.index()]?, ctx.src[a.index()]?);
        Some(ctx.in_frame_of(h, k)?.length() + ctx.in_frame_of(k, a)?.length())
    };
    Some(0.5 * (side(Joint::LHip, Joint::LKnee, Joint::LAnkle)? + side(Joint::RHip, Joint::RKnee, Joint::RAnkle)?))
}

/// Retarget `clip` (on the skeleton `map` describes) onto `body`; `world` turns source
/// world coordinates into canonical (y-up) world coordinates.
pub(crate) fn retarget(clip: &SourceClip, map: &SkeletonMap, body: &Body, world: DQuat) -> Result<Motion, MotionError> {
    let n = clip.skeleton.joints.len();
    if clip.frames() == 0 {
        return Err(MotionError::new(&clip.source, None, K::NoMotion("0 frames".into())));
    }
    if !(clip.fps.is_finite() && clip.fps > 0.0) {
        return Err(MotionError::new(&clip.source, None, K::NoMotion(format!("frame rate {} Hz", clip.fps))));
    }
    let mut src = [None; JOINT_COUNT];
    let mut smpl_of = vec![None; n];
    for j in Joint::ALL {
        if let Some(name) = map.joints[j.index()].as_deref() {
            let i = clip.skeleton.find(name).ok_or_else(|| degenerate(clip, format!("joint {name} missing")))?;
            src[j.index()] = Some(i);
            smpl_of[i] = Some(j);
        }
    }
    let rest = match map.rest {
        RestFrames::Detect if zero_pose_upright(clip, &src) => RestFrames::ZeroPose,
        RestFrames::Detect => RestFrames::SnappedMean,
        r => r,
    };
    let s = match rest {
        RestFrames::ZeroPose | RestFrames::Detect => clip.rest_local.clone(),
        RestFrames::SnappedMean => (0..n)
            .map(|i| clip.rest_local[i] * snapped_mean(clip.local_rotations.iter().map(|f| clip.rest_local[i].inverse() * f[i])))
            .collect(),
    };
    let mut ctx = Ctx { clip, s, src, pc: body.rest_positions_m(), eps: 0.0 };
    let leg = leg_length(&ctx).filter(|l| *l > 0.0).ok_or_else(|| degenerate(clip, "legs have no length".into()))?;
    ctx.eps = 1e-3 * leg;
    let winv = world.inverse();
    let pc = ctx.pc;
    let canon = |a: Joint, b: Joint| winv * (pc[b.index()] - pc[a.index()]);

    // Source world rotations and positions of every frame after the reference lead-in
    // (used twice below: the T-pose frames and the per-frame retarget).
    let lead_in = reference_lead_in(clip, &src);
    let globals: Vec<(Vec<DQuat>, Vec<DVec3>)> = (lead_in..clip.frames()).map(|f| clip.global(f)).collect();

    // --- 1. source T-pose frames ---
    let mut r_ref = vec![DQuat::IDENTITY; n];
    let mut t_pose = vec![DQuat::IDENTITY; n];
    for i in 0..n {
        let parent = clip.skeleton.joints[i].parent.map_or(DQuat::IDENTITY, |p| r_ref[p]);
        r_ref[i] = parent * ctx.s[i];
        let Some(j) = smpl_of[i] else { continue };
        let t = match alignment(j) {
            Align::Frame(pairs) => {
                let (lat_s, l, r) = ctx.pair(i, pairs).ok_or_else(|| degenerate(clip, format!("{}: no left-right direction", j.name())))?;
                // world up of the reference pose, in this joint's frame
                let up_s = r_ref[i].inverse() * (winv * DVec3::Y);
                let target = frame(winv * (pc[l.index()] - pc[r.index()]), winv * DVec3::Y);
                match (target, frame(lat_s, up_s)) {
                    (Some(a), Some(b)) => a * b.inverse(),
                    _ => return Err(degenerate(clip, format!("{}: left-right direction is vertical", j.name()))),
                }
            }
            Align::Keep => r_ref[i],
            Align::BoneIfSnapped(_) if rest == RestFrames::ZeroPose => r_ref[i],
            Align::Bone(cands) | Align::BoneIfSnapped(cands) => {
                let dir = ctx.direction(i, cands).or_else(|| {
                    let e = clip.skeleton.joints[i].end_site?;
                    (e.length() > ctx.eps).then_some((e, *cands.first()?))
                });
                let t0 = match dir.and_then(|(v, c)| arc(r_ref[i] * v, canon(j, c))) {
                    Some(q) => q * r_ref[i],
                    None => r_ref[i],
                };
                if matches!(alignment(j), Align::BoneIfSnapped(_)) {
                    flat_foot(&globals, i, ctx.dir_child(cands), t0, winv * DVec3::Y, leg).unwrap_or(t0)
                } else if let Some((mid, tip, hinge)) = hinge_of(j) {
                    // The twist about a limb bone is the one thing a bone direction leaves
                    // open, and rigs disagree on it: snapped frames leave it to chance (an
                    // arm raised to wave snaps differently from one swinging at the side),
                    // CMU's rest humerus is turned 30 deg from palms-down. The elbow/knee
                    // bend plane pins it down.
                    let (m, t) = (ctx.src[mid.index()], ctx.src[tip.index()]);
                    m.zip(t)
                        .and_then(|(m, t)| hinge_twist(&globals, i, m, t, canon(j, mid), winv * hinge))
                        .unwrap_or(t0)
                } else {
                    t0
                }
            }
        };
        t_pose[i] = t;
        r_ref[i] = t;
    }
    let t_inv: Vec<DQuat> = t_pose.iter().map(|q| q.inverse()).collect();

    // --- 2./3. per source frame ---
    let k_trans = body.leg_length_m() / leg;
    let pelvis_src = src[0].ok_or_else(|| degenerate(clip, "no pelvis".into()))?;
    let mut locals = Vec::with_capacity(clip.frames());
    let mut roots = Vec::with_capacity(clip.frames());
    for (g, p) in &globals {
        let mut gc = [DQuat::IDENTITY; JOINT_COUNT];
        let mut lc = [DQuat::IDENTITY; JOINT_COUNT];
        for j in Joint::ALL {
            let parent = j.parent().map_or(DQuat::IDENTITY, |p| gc[p.index()]);
            gc[j.index()] = match src[j.index()] {
                Some(i) => (world * g[i] * t_inv[i] * winv).normalize(),
                None => parent,
            };
            lc[j.index()] = (parent.inverse() * gc[j.index()]).normalize();
        }
        locals.push(lc);
        roots.push(world * p[pelvis_src] * k_trans);
    }

    // --- 4. resample and floor ---
    crate::smooth::low_pass(&mut locals, &mut roots, clip.fps);
    let (mut local_rotations, mut root_translation) = resample(&locals, &roots, clip.fps);
    let ground = level_and_floor(body, &mut local_rotations, &mut root_translation);
    Ok(Motion {
        fps: MOTION_FPS,
        local_rotations,
        root_translation,
        source: clip.source.clone(),
        info: SourceInfo {
            skeleton: map.kind,
            source_fps: clip.fps,
            source_frames: clip.frames(),
            lead_in_frames: lead_in,
            unit: LengthUnit::detect(leg),
            translation_scale: k_trans,
            floor_shift_m: ground.shift_m,
            floor_tilt_deg: ground.tilt_deg,
        },
    })
}

/// Resample per-frame rotations (slerp) and translations (linear) from `fps` to 60 Hz,
/// covering the clip's duration (first to last frame).
pub(crate) fn resample(rot: &[[DQuat; JOINT_COUNT]], trans: &[DVec3], fps: f64) -> (Vec<[DQuat; JOINT_COUNT]>, Vec<DVec3>) {
    let n = rot.len();
    let duration = (n - 1) as f64 / fps;
    let m = (duration * f64::from(MOTION_FPS) + 1e-6).floor() as usize + 1;
    let mut out_r = Vec::with_capacity(m);
    let mut out_t = Vec::with_capacity(m);
    for k in 0..m {
        let u = k as f64 / f64::from(MOTION_FPS) * fps;
        let i = (u.floor() as usize).min(n - 1);
        let a = u - i as f64;
        if i + 1 >= n || a < 1e-9 {
            out_r.push(rot[i]);
            out_t.push(trans[i]);
            continue;
        }
        let mut q = [DQuat::IDENTITY; JOINT_COUNT];
        for j in 0..JOINT_COUNT {
            let (q0, mut q1) = (rot[i][j], rot[i + 1][j]);
            if q0.dot(q1) < 0.0 {
                q1 = -q1;
            }
            q[j] = q0.slerp(q1, a).normalize();
        }
        out_r.push(q);
        out_t.push(trans[i].lerp(trans[i + 1], a));
    }
    (out_r, out_t)
}

/// Largest floor tilt corrected, degrees: more is not a calibration error but a clip
/// on a slope or stairs, left as it is.
const MAX_TILT_DEG: f64 = 5.0;
/// Smallest horizontal spread (standard deviation, m) of foot contacts that makes a
/// plane fit meaningful; clips done on the spot keep their tilt.
const MIN_SPREAD_M: f64 = 0.3;
/// Regularisation of the floor-plane fit, metres (see [`fit_floor_normal`]).
const RIDGE_M: f64 = 0.1;

pub(crate) struct Ground {
    pub shift_m: f64,
    pub tilt_deg: f64,
}

/// Level the floor and put it at y = 0.
///
/// Some captures (CMU) have their floor a degree or two off the horizontal: the stance
/// foot climbs steadily over a walk. Fit a plane `y = a + b x + c z` to the lowest sole
/// point of each frame (three rounds, each refit on the lower half of residuals, so
/// swing and flight frames drop out); if it tilts by at most [`MAX_TILT_DEG`] and the
/// points spread enough, rotate the whole clip (root position and orientation) so the
/// plane is level. Then shift it so the floor ([`floor_height`]) is at y = 0.
pub(crate) fn level_and_floor(body: &Body, rot: &mut [[DQuat; JOINT_COUNT]], trans: &mut [DVec3]) -> Ground {
    let lows = lowest_points(body, rot, trans);
    let mut tilt_deg = 0.0;
    if let Some(n) = fit_floor_normal(&lows) {
        let t = n.angle_between(DVec3::Y).to_degrees();
        if t <= MAX_TILT_DEG {
            let r = DQuat::from_rotation_arc(n, DVec3::Y);
            for (q, p) in rot.iter_mut().zip(trans.iter_mut()) {
                q[0] = (r * q[0]).normalize();
                *p = r * *p;
            }
            tilt_deg = t;
        }
    }
    let floor = floor_height(body, rot, trans);
    trans.iter_mut().for_each(|p| p.y -= floor);
    Ground { shift_m: -floor, tilt_deg }
}

fn lowest_points(body: &Body, rot: &[[DQuat; JOINT_COUNT]], trans: &[DVec3]) -> Vec<DVec3> {
    rot.iter()
        .zip(trans)
        .filter_map(|(r, t)| {
            let g = body.forward_kinematics(&Pose { local_rotations: *r, root_translation_m: *t });
            floor_points(body, &g).min_by(|a, b| a.y.total_cmp(&b.y))
        })
        .collect()
}

/// Unit normal (y > 0) of the plane through the low points, or `None` when they do not
/// spread enough horizontally to define one.
fn fit_floor_normal(pts: &[DVec3]) -> Option<DVec3> {
    let mut keep: Vec<DVec3> = pts.to_vec();
    let mut coef = None;
    for _ in 0..3 {
        if keep.len() < 10 {
            return None;
        }
        let m = keep.len() as f64;
        let mean = keep.iter().copied().sum::<DVec3>() / m;
        let (mut sxx, mut sxz, mut szz, mut sxy, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for p in &keep {
            let d = *p - mean;
            sxx += d.x * d.x;
            sxz += d.x * d.z;
            szz += d.z * d.z;
            sxy += d.x * d.y;
            szy += d.z * d.y;
        }
        if (sxx + szz) / m < MIN_SPREAD_M * MIN_SPREAD_M {
            return None;
        }
        // Ridge term (as if the points spread 10 cm more in every direction): a straight
        // walk only defines the slope along its line; across it the slope stays 0.
        let lam = m * RIDGE_M * RIDGE_M;
        let (sxx, szz) = (sxx + lam, szz + lam);
        let det = sxx * szz - sxz * sxz;
        let (b, c) = ((sxy * szz - szy * sxz) / det, (szy * sxx - sxy * sxz) / det);
        let a = mean.y - b * mean.x - c * mean.z;
        coef = Some((a, b, c));
        let mut res: Vec<f64> = pts.iter().map(|p| p.y - (a + b * p.x + c * p.z)).collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let cut = sorted[sorted.len() / 2];
        keep = pts.iter().zip(res.drain(..)).filter(|(_, r)| *r <= cut).map(|(p, _)| *p).collect();
    }
    let (_, b, c) = coef?;
    DVec3::new(-b, 1.0, -c).try_normalize()
}

/// Heel and ball points of both soles (toe tips excluded: see `ContactKind::Toe`).
fn floor_points<'a>(body: &'a Body, g: &'a GlobalPose) -> impl Iterator<Item = DVec3> + 'a {
    body.contacts().iter().filter(|c| c.kind != ContactKind::Toe).map(|c| g.point(c.joint, c.position_m))
}

/// Height of the floor under the body.
///
/// A sole point standing on the floor does not move. So the floor is the median height
/// of heel and ball points that move slower than [`STILL_MPS`] (3-D speed), when at
/// least [`MIN_STILL_FRACTION`] of frames have one; otherwise (a clip without ground
/// contact at rest) the [`FLOOR_PERCENTILE`] of the per-frame lowest point. The median
/// splits the difference where a source's foot does not match its actor's: the CMU
/// "Daz-friendly" rig's rigid foot sets heels down at one height and pivots on its toe
/// 2 to 4 cm lower.
pub(crate) fn floor_height(body: &Body, rot: &[[DQuat; JOINT_COUNT]], trans: &[DVec3]) -> f64 {
    let pts: Vec<Vec<DVec3>> = rot
        .iter()
        .zip(trans)
        .map(|(r, t)| {
            let g = body.forward_kinematics(&Pose { local_rotations: *r, root_translation_m: *t });
            floor_points(body, &g).collect()
        })
        .collect();
    if pts.is_empty() {
        return 0.0;
    }
    let dt = 1.0 / f64::from(MOTION_FPS);
    let mut still = Vec::new();
    let mut still_frames = 0;
    for w in pts.windows(3) {
        let before = still.len();
        for ((a, now), b) in w[0].iter().zip(&w[1]).zip(&w[2]) {
            if (*b - *a).length() / (2.0 * dt) < STILL_MPS {
                still.push(now.y);
            }
        }
        still_frames += usize::from(still.len() > before);
    }
    let (mut v, q) = if still_frames as f64 >= MIN_STILL_FRACTION * pts.len() as f64 {
        (still, 0.5)
    } else {
        (pts.iter().map(|p| p.iter().map(|x| x.y).fold(f64::INFINITY, f64::min)).collect(), FLOOR_PERCENTILE)
    };
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}
