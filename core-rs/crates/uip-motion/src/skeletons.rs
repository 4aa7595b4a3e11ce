//! Source skeletons: which source joint drives which canonical (SMPL) joint.
//!
//! Three ways a skeleton gets its map, tried in this order:
//!
//! 1. **Known skeletons** (CMU Daz, CMU 31-joint, CMU ASF, Bandai Namco): every name the
//!    map uses must be present, spelled exactly.
//! 2. **Rig families** (Mixamo, Unity humanoid, Unreal mannequin, Blender/Rigify): the
//!    naming conventions of the common rigging tools. Names are compared after
//!    [`normalise`] (case, `mixamorig:`-style namespaces, Rigify's `DEF-`), each canonical
//!    joint lists the names that rigs of the family use for it, and only the joints in
//!    [`REQUIRED`] must be found (a rig without hands or toes still maps).
//! 3. **A user map** ([`JointMap`], JSON): canonical joint name to source joint name.
//!
//! Anything else is [`crate::MotionErrorKind::UnknownSkeleton`] naming the closest map
//! and the joints it lacks: retargeting onto a guessed map would silently produce wrong
//! poses.
//!
//! The map assigns a source joint to a canonical joint when the source joint's frame is
//! the frame of the canonical joint's segment (the bone from that joint to its child):
//! e.g. CMU's `lwrist` (not `lradius`) drives the elbow, because CMU puts forearm
//! pronation on `lwrist`, and SMPL's elbow frame (the wrist node's orientation) includes
//! it. Canonical joints left `None` follow their parent (identity local rotation).

use uip_body::{Joint, JOINT_COUNT};

/// Which known skeleton a clip uses.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SkeletonKind {
    /// CMU mocap, cgspeed "Daz-friendly" BVH: 43 joints (`hip`, `abdomen`, `lShldr`...).
    CmuDaz,
    /// CMU mocap BVH with the CMU ASF bone names (31 joints, root `hip`).
    Cmu31,
    /// CMU original ASF/AMC (root `root`, 30 bones).
    CmuAsf,
    /// Bandai Namco Research Motion Dataset BVH (22 joints, `joint_Root`, `Hips`...).
    BandaiNamco,
    /// SMPL parameters (AMASS-style arrays): already on the canonical joints.
    Smpl,
    /// Mixamo rigs (`mixamorig:Hips`, `LeftArm`, `LeftUpLeg`...).
    Mixamo,
    /// Unity humanoid avatar bone names (`Hips`, `LeftUpperArm`, `LeftLowerLeg`...).
    UnityHumanoid,
    /// Unreal Engine mannequin (`pelvis`, `spine_01`, `upperarm_l`, `calf_l`...).
    UnrealMannequin,
    /// Blender / Rigify names (`pelvis` or `spine`, `spine.001`, `upper_arm.L`, `shin.R`...).
    Blender,
    /// Mapped by a user-supplied [`JointMap`].
    JointMap,
}

impl SkeletonKind {
    /// Human-readable name for reports.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            SkeletonKind::CmuDaz => "CMU Daz-friendly BVH (43 joints)",
            SkeletonKind::Cmu31 => "CMU-named BVH (31 joints)",
            SkeletonKind::CmuAsf => "CMU ASF/AMC (31 bones)",
            SkeletonKind::BandaiNamco => "Bandai Namco BVH (22 joints)",
            SkeletonKind::Smpl => "SMPL parameters",
            SkeletonKind::Mixamo => "Mixamo rig",
            SkeletonKind::UnityHumanoid => "Unity humanoid rig",
            SkeletonKind::UnrealMannequin => "Unreal mannequin rig",
            SkeletonKind::Blender => "Blender/Rigify rig",
            SkeletonKind::JointMap => "user joint map",
        }
    }
}

/// How to find a source joint's frame in the source's T-pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RestFrames {
    /// The file's zero pose is a T- or A-pose and joint frames are consistent along
    /// chains (CMU): start from the zero pose.
    ZeroPose,
    /// Joint frames have fixed "pre-rotations" baked into the channels (MotionBuilder
    /// exports such as Bandai Namco's): recover them as the clip's mean local rotation
    /// snapped to the nearest of the 24 axis-aligned rotations.
    SnappedMean,
    /// [`RestFrames::ZeroPose`] when the zero pose stands upright (spine up, legs down:
    /// a T- or A-pose), else [`RestFrames::SnappedMean`]: rigs found by their naming
    /// convention come from many exporters, some of which bake pre-rotations.
    Detect,
}

pub(crate) struct SkeletonMap {
    pub kind: SkeletonKind,
    /// Source joint name per canonical joint (index = `Joint::index`), as spelled in the file.
    pub joints: [Option<String>; JOINT_COUNT],
    pub rest: RestFrames,
}

/// Canonical joints every map must drive: the retargeter needs the legs (scale, floor),
/// the pelvis and chest frames and the arms down to the forearm (the wrist nodes sit on
/// it). The rest follow their parent when absent.
pub const REQUIRED: [Joint; 13] = [
    Joint::Pelvis,
    Joint::LHip,
    Joint::RHip,
    Joint::LKnee,
    Joint::RKnee,
    Joint::LAnkle,
    Joint::RAnkle,
    Joint::Spine3,
    Joint::Head,
    Joint::LShoulder,
    Joint::RShoulder,
    Joint::LElbow,
    Joint::RElbow,
];

macro_rules! map {
    ($($j:ident => $n:expr),* $(,)?) => {{
        let mut m: [Option<&'static str>; JOINT_COUNT] = [None; JOINT_COUNT];
        $( m[Joint::$j.index()] = Some($n); )*
        m
    }};
}

fn cmu31(root: &'static str) -> [Option<&'static str>; JOINT_COUNT] {
    map! {
        Pelvis => root, LHip => "lfemur", RHip => "rfemur", Spine1 => "lowerback",
        LKnee => "ltibia", RKnee => "rtibia", Spine2 => "upperback", LAnkle => "lfoot",
        RAnkle => "rfoot", Spine3 => "thorax", LFoot => "ltoes", RFoot => "rtoes",
        Neck => "lowerneck", LCollar => "lclavicle", RCollar => "rclavicle", Head => "head",
        LShoulder => "lhumerus", RShoulder => "rhumerus", LElbow => "lwrist", RElbow => "rwrist",
        LWrist => "lhand", RWrist => "rhand", LHand => "lfingers", RHand => "rfingers",
    }
}

fn owned(m: [Option<&'static str>; JOINT_COUNT]) -> [Option<String>; JOINT_COUNT] {
    m.map(|n| n.map(str::to_string))
}

struct KnownMap {
    kind: SkeletonKind,
    joints: [Option<&'static str>; JOINT_COUNT],
    rest: RestFrames,
}

fn known() -> Vec<KnownMap> {
    vec![
        KnownMap {
            kind: SkeletonKind::CmuDaz,
            // Daz has two spine joints below the neck; `chest` carries the collars as
            // SMPL's spine3 does, spine2 follows spine1.
            joints: map! {
                Pelvis => "hip", LHip => "lThigh", RHip => "rThigh", Spine1 => "abdomen",
                LKnee => "lShin", RKnee => "rShin", LAnkle => "lFoot", RAnkle => "rFoot",
                Spine3 => "chest", Neck => "neck", LCollar => "lCollar", RCollar => "rCollar",
                Head => "head", LShoulder => "lShldr", RShoulder => "rShldr",
                LElbow => "lForeArm", RElbow => "rForeArm", LWrist => "lHand", RWrist => "rHand",
                LHand => "lMid1", RHand => "rMid1",
            },
            rest: RestFrames::ZeroPose,
        },
        KnownMap { kind: SkeletonKind::Cmu31, joints: cmu31("hip"), rest: RestFrames::ZeroPose },
        KnownMap { kind: SkeletonKind::CmuAsf, joints: cmu31("root"), rest: RestFrames::ZeroPose },
        KnownMap {
            kind: SkeletonKind::BandaiNamco,
            joints: map! {
                Pelvis => "Hips", LHip => "UpperLeg_L", RHip => "UpperLeg_R", Spine1 => "Spine",
                LKnee => "LowerLeg_L", RKnee => "LowerLeg_R", LAnkle => "Foot_L", RAnkle => "Foot_R",
                Spine3 => "Chest", LFoot => "Toes_L", RFoot => "Toes_R", Neck => "Neck",
                LCollar => "Shoulder_L", RCollar => "Shoulder_R", Head => "Head",
                LShoulder => "UpperArm_L", RShoulder => "UpperArm_R", LElbow => "LowerArm_L",
                RElbow => "LowerArm_R", LWrist => "Hand_L", RWrist => "Hand_R",
            },
            rest: RestFrames::SnappedMean,
        },
    ]
}

/// Candidate names per canonical joint, in order of preference (after [`normalise`]).
type Candidates = [&'static [&'static str]; JOINT_COUNT];

macro_rules! family {
    ($($j:ident => [$($n:expr),* $(,)?]),* $(,)?) => {{
        let mut m: Candidates = [&[]; JOINT_COUNT];
        $( m[Joint::$j.index()] = &[$($n),*]; )*
        m
    }};
}

/// Naming conventions of the common rigging tools. A name may fit several joints of one
/// family (Blender's `spine` is the pelvis of a Rigify rig and the first spine joint of
/// rigs with their own `pelvis`); [`resolve`] gives each source joint to one canonical
/// joint only, required joints first.
fn families() -> Vec<(SkeletonKind, Candidates)> {
    vec![
        (
            SkeletonKind::Mixamo,
            family! {
                Pelvis => ["hips"], Spine1 => ["spine"], Spine2 => ["spine1"], Spine3 => ["spine2", "spine1"],
                Neck => ["neck"], Head => ["head"],
                LCollar => ["leftshoulder"], LShoulder => ["leftarm"], LElbow => ["leftforearm"],
                LWrist => ["lefthand"], LHand => ["lefthandmiddle1"],
                RCollar => ["rightshoulder"], RShoulder => ["rightarm"], RElbow => ["rightforearm"],
                RWrist => ["righthand"], RHand => ["righthandmiddle1"],
                LHip => ["leftupleg"], LKnee => ["leftleg"], LAnkle => ["leftfoot"], LFoot => ["lefttoebase"],
                RHip => ["rightupleg"], RKnee => ["rightleg"], RAnkle => ["rightfoot"], RFoot => ["righttoebase"],
            },
        ),
        (
            SkeletonKind::UnityHumanoid,
            family! {
                Pelvis => ["hips"], Spine1 => ["spine"], Spine2 => ["chest"], Spine3 => ["upperchest", "chest"],
                Neck => ["neck"], Head => ["head"],
                LCollar => ["leftshoulder"], LShoulder => ["leftupperarm"], LElbow => ["leftlowerarm"],
                LWrist => ["lefthand"], LHand => ["leftmiddleproximal"],
                RCollar => ["rightshoulder"], RShoulder => ["rightupperarm"], RElbow => ["rightlowerarm"],
                RWrist => ["righthand"], RHand => ["rightmiddleproximal"],
                LHip => ["leftupperleg"], LKnee => ["leftlowerleg"], LAnkle => ["leftfoot"], LFoot => ["lefttoes"],
                RHip => ["rightupperleg"], RKnee => ["rightlowerleg"], RAnkle => ["rightfoot"], RFoot => ["righttoes"],
            },
        ),
        (
            // UE4 has spine_01..03 with the clavicles on spine_03, UE5 spine_01..05 on spine_05.
            SkeletonKind::UnrealMannequin,
            family! {
                Pelvis => ["pelvis"], Spine1 => ["spine_01"], Spine2 => ["spine_03", "spine_02"],
                Spine3 => ["spine_05", "spine_03"], Neck => ["neck_01"], Head => ["head"],
                LCollar => ["clavicle_l"], LShoulder => ["upperarm_l"], LElbow => ["lowerarm_l"],
                LWrist => ["hand_l"], LHand => ["middle_01_l"],
                RCollar => ["clavicle_r"], RShoulder => ["upperarm_r"], RElbow => ["lowerarm_r"],
                RWrist => ["hand_r"], RHand => ["middle_01_r"],
                LHip => ["thigh_l"], LKnee => ["calf_l"], LAnkle => ["foot_l"], LFoot => ["ball_l"],
                RHip => ["thigh_r"], RKnee => ["calf_r"], RAnkle => ["foot_r"], RFoot => ["ball_r"],
            },
        ),
        (
            // Rigify: spine (hips), spine.001-.003 (chest), spine.004-.005 (neck), spine.006
            // (head). Simpler Blender rigs: their own pelvis, spine, spine.001 (chest), neck, head/face.
            SkeletonKind::Blender,
            family! {
                Pelvis => ["pelvis", "hips", "spine"], Spine1 => ["spine", "spine.001"], Spine2 => ["spine.002"],
                Spine3 => ["spine.003", "chest", "spine.001"], Neck => ["neck", "spine.004"],
                Head => ["head", "spine.006", "face"],
                LCollar => ["shoulder.l"], LShoulder => ["upper_arm.l"], LElbow => ["forearm.l"],
                LWrist => ["hand.l"], LHand => ["f_middle.01.l"],
                RCollar => ["shoulder.r"], RShoulder => ["upper_arm.r"], RElbow => ["forearm.r"],
                RWrist => ["hand.r"], RHand => ["f_middle.01.r"],
                LHip => ["thigh.l"], LKnee => ["shin.l"], LAnkle => ["foot.l"], LFoot => ["toe.l"],
                RHip => ["thigh.r"], RKnee => ["shin.r"], RAnkle => ["foot.r"], RFoot => ["toe.r"],
            },
        ),
    ]
}

/// A joint name as the families compare it: lower case, without a namespace
/// (`mixamorig:`, `mixamorig1:`, `Armature|`) or Rigify's deform prefix `DEF-`.
#[must_use]
pub fn normalise(name: &str) -> String {
    let bare = name.rsplit([':', '|']).next().unwrap_or(name).to_ascii_lowercase();
    match bare.strip_prefix("def-") {
        Some(rest) => rest.to_string(),
        None => bare,
    }
}

/// Each canonical joint's source joint under `cands`: required joints first, each takes
/// its first candidate present and not yet taken. Returns the map and the required
/// joints left without one.
fn resolve(names: &[&str], cands: &Candidates) -> ([Option<String>; JOINT_COUNT], Vec<Joint>) {
    let normalised: Vec<String> = names.iter().map(|n| normalise(n)).collect();
    let mut taken = vec![false; names.len()];
    let mut out: [Option<String>; JOINT_COUNT] = Default::default();
    let mut missing = Vec::new();
    let optional = Joint::ALL.into_iter().filter(|j| !REQUIRED.contains(j));
    for j in REQUIRED.into_iter().chain(optional) {
        let hit = cands[j.index()]
            .iter()
            .find_map(|c| normalised.iter().enumerate().position(|(i, n)| !taken[i] && n == c));
        match hit {
            Some(i) => {
                taken[i] = true;
                out[j.index()] = Some(names[i].to_string());
            }
            None if REQUIRED.contains(&j) => missing.push(j),
            None => {}
        }
    }
    (out, missing)
}

fn joint_list(joints: &[Joint]) -> String {
    joints.iter().map(|j| j.name()).collect::<Vec<_>>().join(", ")
}

/// The map for a skeleton with joints `names`: a known skeleton, else a rig family, else
/// a message naming the closest of them and the joints it misses.
pub(crate) fn identify(names: &[&str]) -> Result<SkeletonMap, String> {
    // closest: the largest fraction of its joints found
    let mut best: Option<(f64, &'static str, String)> = None;
    let mut consider = |found: usize, of: usize, label: &'static str, missing: String| {
        let f = found as f64 / of as f64;
        if best.as_ref().is_none_or(|b| f > b.0) {
            best = Some((f, label, missing));
        }
    };
    for m in known() {
        let missing: Vec<String> = Joint::ALL
            .into_iter()
            .filter_map(|j| m.joints[j.index()].filter(|n| !names.contains(n)).map(|n| format!("{} ({n:?})", j.name())))
            .collect();
        if missing.is_empty() {
            return Ok(SkeletonMap { kind: m.kind, joints: owned(m.joints), rest: m.rest });
        }
        let of = m.joints.iter().flatten().count();
        consider(of - missing.len(), of, m.kind.label(), format!("source joints for {}", missing.join(", ")));
    }
    for (kind, cands) in families() {
        let (joints, missing) = resolve(names, &cands);
        if missing.is_empty() {
            return Ok(SkeletonMap { kind, joints, rest: RestFrames::Detect });
        }
        consider(REQUIRED.len() - missing.len(), REQUIRED.len(), kind.label(), format!("a source joint for {}", joint_list(&missing)));
    }
    let head = format!("{} joints ({}...)", names.len(), names.iter().take(4).copied().collect::<Vec<_>>().join(", "));
    let hint = "a joint map (JSON, canonical joint -> source joint) maps any other rig";
    match best {
        Some((found, label, missing)) if found > 0.0 => {
            Err(format!("{head}; closest known skeleton is {label} but it lacks {missing}; {hint}"))
        }
        _ => Err(format!(
            "{head}; no joint name fits a known skeleton or the Mixamo, Unity, Unreal or Blender/Rigify conventions, \
             so there is no source joint for {}; {hint}",
            joint_list(&REQUIRED)
        )),
    }
}

/// A user-supplied joint map, for rigs no known skeleton or family covers.
///
/// JSON: `{"joints": {"pelvis": "Root", "l_hip": "LeftThigh", ...}, "rest": "detect"}`.
/// Keys of `joints` are canonical (SMPL) joint names (`uip_body::Joint::name`), values
/// the source joint names as spelled in the file; the joints of [`REQUIRED`] must be
/// there, the others follow their parent when left out. `rest` (optional): `"zero_pose"`
/// (the file's zero channels are a T- or A-pose), `"snapped_mean"` (exporters that bake
/// pre-rotations into the channels, as MotionBuilder does) or `"detect"` (the default:
/// the zero pose if it stands upright).
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    joints: [Option<String>; JOINT_COUNT],
    rest: RestFrames,
}

impl JointMap {
    /// Parse a joint map; `source` names the file in errors.
    ///
    /// # Errors
    /// [`crate::MotionErrorKind::Syntax`] for JSON that is not such a map: unknown
    /// canonical joints, required joints missing, a source joint used twice.
    pub fn from_json(text: &str, source: &str) -> Result<JointMap, crate::MotionError> {
        use crate::MotionErrorKind as K;
        let err = |m: String| crate::MotionError::new(source, None, K::Syntax(format!("joint map: {m}")));
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| err(e.to_string()))?;
        let obj = v.get("joints").and_then(|j| j.as_object()).ok_or_else(|| err("no \"joints\" object".into()))?;
        let mut joints: [Option<String>; JOINT_COUNT] = Default::default();
        for (canon, src) in obj {
            let j = Joint::from_name(canon).ok_or_else(|| {
                err(format!("{canon:?} is not a canonical joint (one of {})", joint_list(&Joint::ALL)))
            })?;
            let src = src.as_str().ok_or_else(|| err(format!("{canon}: the source joint must be a string")))?;
            if joints.iter().flatten().any(|s| s == src) {
                return Err(err(format!("source joint {src:?} is mapped twice")));
            }
            joints[j.index()] = Some(src.to_string());
        }
        let missing: Vec<Joint> = REQUIRED.into_iter().filter(|j| joints[j.index()].is_none()).collect();
        if !missing.is_empty() {
            return Err(err(format!("no source joint for {}", joint_list(&missing))));
        }
        let rest = match v.get("rest").map(|r| r.as_str()) {
            None | Some(Some("detect")) => RestFrames::Detect,
            Some(Some("zero_pose")) => RestFrames::ZeroPose,
            Some(Some("snapped_mean")) => RestFrames::SnappedMean,
            Some(other) => return Err(err(format!("rest {other:?} is not \"detect\", \"zero_pose\" or \"snapped_mean\""))),
        };
        Ok(JointMap { joints, rest })
    }

    /// The map for a clip with joints `names`.
    pub(crate) fn to_map(&self, names: &[&str]) -> Result<SkeletonMap, String> {
        let absent: Vec<&str> = self.joints.iter().flatten().map(String::as_str).filter(|n| !names.contains(n)).collect();
        if !absent.is_empty() {
            return Err(format!("the joint map names source joints the file lacks: {absent:?}"));
        }
        Ok(SkeletonMap { kind: SkeletonKind::JointMap, joints: self.joints.clone(), rest: self.rest })
    }
}
