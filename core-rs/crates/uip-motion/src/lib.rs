//! Motion import onto the canonical body.
//!
//! Every clip the project trains or evaluates on goes through here, whatever its source
//! format, so the training pipeline (through `uip-py`), the sensor simulator and the
//! browser (through `uip-wasm`) see the same poses:
//!
//! - BVH ([`import_bvh`]): CMU "Daz-friendly" (43 joints, 120 fps), CMU-named 31-joint,
//!   Bandai Namco (22 joints, centimetres, 30 fps), and any rig named as Mixamo, Unity,
//!   Unreal or Blender/Rigify name theirs, in any length unit, position channels on any
//!   joint; other rigs through a user [`JointMap`] ([`import_bvh_mapped`]);
//! - CMU ASF/AMC ([`import_asf_amc`], 120 fps);
//! - SMPL parameter arrays, AMASS-style ([`import_smpl`]; reading `.npz` is the
//!   caller's business).
//!
//! Output is a [`Motion`]: 60 Hz local joint rotations of the 24 canonical joints
//! (`uip-body` conventions: y up, T-pose rest, rest global frames identity, the same as
//! SMPL's) plus the pelvis's world position, scaled to the canonical body's legs and
//! with the floor at y = 0. See `retarget` for the method.
//!
//! Bad input is an error naming the file (and line for text) and the reason; a skeleton
//! that no map fits is rejected with the joints it lacks, never retargeted by guesswork.
//!
//! [`quality::stance_stats`] measures how well the feet meet the floor; the binary
//! `motion-import-report` imports every clip of the shared archives and writes
//! `docs/results/motion-import.md` (counts, failures, clips whose feet float or sink).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod asf;
mod augment;
mod bvh;
mod error;
pub mod quality;
mod retarget;
mod skeletons;
mod smooth;
mod smpl;
mod source;

use std::path::Path;

pub use asf::{parse_asf_amc, CMU_AMC_FPS};
pub use bvh::parse_bvh;
pub use error::{MotionError, MotionErrorKind};
use glam::{DQuat, DVec3};
pub use skeletons::{normalise as normalise_joint_name, JointMap, SkeletonKind, REQUIRED as REQUIRED_JOINTS};
pub use smpl::{import_smpl, SmplParams, UpAxis};
pub use source::{SourceClip, SourceJoint, SourceSkeleton};
use uip_body::{Body, Pose, JOINT_COUNT};

/// Frame rate of every imported [`Motion`] (the model's rate), Hz.
pub const MOTION_FPS: u32 = 60;

/// A clip on the canonical body.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Frames per second: always [`MOTION_FPS`].
    pub fps: u32,
    /// Per frame, rotation of each canonical joint relative to its parent from the
    /// T-pose rest (index = `uip_body::Joint::index`); the pelvis entry is global.
    pub local_rotations: Vec<[DQuat; JOINT_COUNT]>,
    /// Per frame, world position of the pelvis joint, metres, y up, floor at y = 0.
    pub root_translation: Vec<DVec3>,
    /// Where the clip came from (path or caller-given name).
    pub source: String,
    /// What the importer found out about the source.
    pub info: SourceInfo,
}

impl Motion {
    /// Number of frames.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.local_rotations.len()
    }

    /// Duration from first to last frame, seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.frames().saturating_sub(1) as f64 / f64::from(self.fps)
    }

    /// Pose at `frame`, for `uip_body::Body::forward_kinematics`.
    #[must_use]
    pub fn pose(&self, frame: usize) -> Option<Pose> {
        Some(Pose { local_rotations: *self.local_rotations.get(frame)?, root_translation_m: *self.root_translation.get(frame)? })
    }
}

/// Facts about an imported clip's source.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceInfo {
    /// Skeleton the clip was recognised as.
    pub skeleton: SkeletonKind,
    /// Frame rate of the source, Hz.
    pub source_fps: f64,
    /// Number of source frames.
    pub source_frames: usize,
    /// Leading source frames dropped as a reference pose and its filter transient, not
    /// motion (see `retarget::reference_lead_in`); 0 for most sources.
    pub lead_in_frames: usize,
    /// Length unit guessed from the source's leg length (`None`: no unit gives a
    /// plausible adult leg). Informational: translation is scaled by leg ratio anyway.
    pub unit: Option<LengthUnit>,
    /// Factor applied to source root translation (canonical leg / source leg).
    pub translation_scale: f64,
    /// Vertical shift applied to put the floor at y = 0, metres.
    pub floor_shift_m: f64,
    /// Tilt of the captured floor that was levelled, degrees (0: none found or needed).
    pub floor_tilt_deg: f64,
}

/// Length units found in mocap files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    /// Metres.
    Metre,
    /// Centimetres (Bandai Namco, CMU Daz-friendly BVH).
    Centimetre,
    /// Inches.
    Inch,
    /// CMU ASF length unit: inches / 0.45 (`:units length 0.45`).
    CmuAsf,
}

impl LengthUnit {
    /// Metres per unit.
    #[must_use]
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Centimetre => 0.01,
            LengthUnit::Inch => 0.0254,
            LengthUnit::CmuAsf => 0.0254 / 0.45,
        }
    }

    /// The unit in which a hip-knee-ankle length of `leg` is an adult leg
    /// (0.55 to 1.1 m); the plausible ranges of the four units do not overlap.
    #[must_use]
    pub fn detect(leg: f64) -> Option<LengthUnit> {
        [LengthUnit::Metre, LengthUnit::Centimetre, LengthUnit::Inch, LengthUnit::CmuAsf]
            .into_iter()
            .find(|u| (0.55..=1.1).contains(&(leg * u.metres())))
    }
}

/// Retarget with `joint_map` when given, else with the map the joint names identify.
fn retarget_mapped(clip: &SourceClip, joint_map: Option<&JointMap>, body: &Body) -> Result<Motion, MotionError> {
    let names: Vec<&str> = clip.skeleton.joints.iter().map(|j| j.name.as_str()).collect();
    let map = match joint_map {
        Some(m) => m.to_map(&names),
        None => skeletons::identify(&names),
    }
    .map_err(|m| MotionError::new(&clip.source, None, MotionErrorKind::UnknownSkeleton(m)))?;
    retarget::retarget(clip, &map, body, DQuat::IDENTITY)
}

fn canonical(source: &str) -> Result<Body, MotionError> {
    Body::canonical().map_err(|e| MotionError::new(source, None, MotionErrorKind::Degenerate(e.to_string())))
}

/// Import a BVH text (`source` names it in errors) onto the canonical body, its
/// skeleton recognised by its joint names (known skeletons and rig families, see
/// `skeletons`).
///
/// # Errors
/// Parse errors with their line, [`MotionErrorKind::UnknownSkeleton`] (naming the
/// missing joints) for skeletons no map fits.
pub fn import_bvh(text: &str, source: &str) -> Result<Motion, MotionError> {
    import_bvh_mapped(text, source, None)
}

/// [`import_bvh`] with a user joint map (`None`: recognise the skeleton by its names).
///
/// # Errors
/// As [`import_bvh`]; with a map, [`MotionErrorKind::UnknownSkeleton`] when the file
/// lacks a joint the map names.
pub fn import_bvh_mapped(text: &str, source: &str, joint_map: Option<&JointMap>) -> Result<Motion, MotionError> {
    let clip = parse_bvh(text, source)?;
    retarget_mapped(&clip, joint_map, &canonical(source)?)
}

/// Import a BVH file.
///
/// # Errors
/// As [`import_bvh`], plus [`MotionErrorKind::Io`].
pub fn import_bvh_file(path: &Path) -> Result<Motion, MotionError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MotionError::new(&name, None, MotionErrorKind::Io(e.to_string())))?;
    import_bvh(&text, &name)
}

/// Import a CMU ASF skeleton and one AMC motion (at `fps`, normally [`CMU_AMC_FPS`]:
/// AMC files carry no rate) onto the canonical body. `asf_source`/`amc_source` name the
/// files in errors.
///
/// # Errors
/// Parse errors with file and line; unknown skeleton.
pub fn import_asf_amc(asf: &str, asf_source: &str, amc: &str, amc_source: &str, fps: f64) -> Result<Motion, MotionError> {
    let clip = parse_asf_amc(asf, asf_source, amc, amc_source, fps)?;
    retarget_mapped(&clip, None, &canonical(amc_source)?)
}

/// Retarget an already parsed clip onto `body` (e.g. a body scaled to a user's height).
///
/// # Errors
/// Unknown skeleton, degenerate rest skeleton, no frames.
pub fn retarget(clip: &SourceClip, body: &Body) -> Result<Motion, MotionError> {
    retarget_mapped(clip, None, body)
}
