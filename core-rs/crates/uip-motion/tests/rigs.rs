//! Rigs known by their naming convention, and a user joint map.
//!
//! The real data: ReActIdle (Blender-style names, position channels on every joint,
//! metres, 24 fps), all 22 clips, checked as the known skeletons' walks are (bone
//! lengths constant, feet on the floor). The other conventions are tiny fixtures written
//! here from one ReActIdle clip: the same motion renamed the Mixamo / Unity / Unreal /
//! Rigify way (or anonymously, with a JSON map) and rescaled to another length unit. The
//! import must give the same motion back, since the mapping and the retargeting are the
//! same and the translation is scaled by leg length.

mod common;
use common::*;
use uip_body::Body;
use uip_motion::{import_bvh, import_bvh_mapped, JointMap, LengthUnit, Motion, MotionErrorKind, SkeletonKind};

const REACTIDLE: &str = "reactidle.tar.xz";

fn reactidle_clips() -> (tempfile::TempDir, Vec<std::path::PathBuf>) {
    let dir = extract(REACTIDLE, &["reactidle"]);
    let mut clips: Vec<_> = ["acted", "genuine"]
        .iter()
        .flat_map(|d| std::fs::read_dir(dir.path().join("reactidle").join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    clips.sort();
    (dir, clips)
}

#[test]
fn reactidle_imports_every_clip() {
    let body = Body::canonical().unwrap();
    let (_dir, clips) = reactidle_clips();
    assert_eq!(clips.len(), 22, "ReActIdle holds 22 clips");
    for path in &clips {
        let m = uip_motion::import_bvh_file(path).unwrap_or_else(|e| panic!("{e}"));
        let st = stance_heights(&foot_track(&body, &m));
        let within = st.iter().filter(|h| h.abs() < 0.03).count() as f64 / st.len().max(1) as f64;
        let bone = max_bone_length_error(&body, &m);
        let name = path.file_name().unwrap().to_string_lossy();
        println!(
            "{name}: {:?}, {} frames ({:.0} s) from {:.0} fps, unit {:?}, max bone-length error {bone:.1e} m, \
             stance samples {}, stance height p05/p50/p95 {:.3}/{:.3}/{:.3} m, within 3 cm {:.1} %, knee hinge {:.2}",
            m.info.skeleton, m.frames(), m.duration_s(), m.info.source_fps, m.info.unit, st.len(),
            quantile(st.clone(), 0.05), quantile(st.clone(), 0.5), quantile(st.clone(), 0.95), 100.0 * within,
            knee_hinge_fraction(&m)
        );
        assert_eq!(m.info.skeleton, SkeletonKind::Blender);
        assert_eq!(m.info.unit, Some(LengthUnit::Metre));
        assert_eq!(m.info.source_fps.round(), 24.0);
        let expect_frames = ((m.info.source_frames - 1) as f64 / m.info.source_fps * 60.0).floor() as usize + 1;
        assert!(m.frames().abs_diff(expect_frames) <= 1, "{name}: {} frames, expected {expect_frames}", m.frames());
        assert!(bone < 1e-9, "{name}: bone lengths vary by {bone} m");
        // Idle standing: the feet are down nearly all the time.
        assert!(st.len() as f64 > 0.5 * 2.0 * m.frames() as f64, "{name}: too few stance samples: {}", st.len());
        assert!(within >= 0.9, "{name}: only {:.1} % of stance samples within 3 cm of the floor", 100.0 * within);
    }
}

/// ReActIdle's joints under other rigs' names.
const RENAMES: &[(&str, [&str; 5])] = &[
    // source         Mixamo                   Unity            Unreal        Rigify (DEF bones)   anonymous
    ("pelvis", ["mixamorig:Hips", "Hips", "pelvis", "DEF-spine", "j00"]),
    ("spine", ["mixamorig:Spine", "Spine", "spine_01", "DEF-spine.001", "j01"]),
    ("spine.001", ["mixamorig:Spine1", "Chest", "spine_03", "DEF-spine.003", "j02"]),
    ("neck", ["mixamorig:Neck", "Neck", "neck_01", "DEF-spine.004", "j03"]),
    ("face", ["mixamorig:Head", "Head", "head", "DEF-spine.006", "j04"]),
    ("shoulder.L", ["mixamorig:LeftShoulder", "LeftShoulder", "clavicle_l", "DEF-shoulder.L", "j05"]),
    ("upper_arm.L", ["mixamorig:LeftArm", "LeftUpperArm", "upperarm_l", "DEF-upper_arm.L", "j06"]),
    ("forearm.L", ["mixamorig:LeftForeArm", "LeftLowerArm", "lowerarm_l", "DEF-forearm.L", "j07"]),
    ("shoulder.R", ["mixamorig:RightShoulder", "RightShoulder", "clavicle_r", "DEF-shoulder.R", "j08"]),
    ("upper_arm.R", ["mixamorig:RightArm", "RightUpperArm", "upperarm_r", "DEF-upper_arm.R", "j09"]),
    ("forearm.R", ["mixamorig:RightForeArm", "RightLowerArm", "lowerarm_r", "DEF-forearm.R", "j10"]),
    ("pelvis.L", ["HipHelperL", "HipHelperL", "ik_hip_l", "DEF-pelvis.L", "j11"]),
    ("pelvis.R", ["HipHelperR", "HipHelperR", "ik_hip_r", "DEF-pelvis.R", "j12"]),
    ("thigh.L", ["mixamorig:LeftUpLeg", "LeftUpperLeg", "thigh_l", "DEF-thigh.L", "j13"]),
    ("shin.L", ["mixamorig:LeftLeg", "LeftLowerLeg", "calf_l", "DEF-shin.L", "j14"]),
    ("foot.L", ["mixamorig:LeftFoot", "LeftFoot", "foot_l", "DEF-foot.L", "j15"]),
    ("thigh.R", ["mixamorig:RightUpLeg", "RightUpperLeg", "thigh_r", "DEF-thigh.R", "j16"]),
    ("shin.R", ["mixamorig:RightLeg", "RightLowerLeg", "calf_r", "DEF-shin.R", "j17"]),
    ("foot.R", ["mixamorig:RightFoot", "RightFoot", "foot_r", "DEF-foot.R", "j18"]),
];

/// `text` with its joints renamed (column `rig` of [`RENAMES`]; out of range: kept), every length times
/// `scale` (OFFSETs and position channels) and only the first `frames` frames.
fn rewrite_bvh(text: &str, rig: usize, scale: f64, frames: usize) -> String {
    let rename = |n: &str| RENAMES.iter().find(|r| r.0 == n).and_then(|r| r.1.get(rig)).map_or(n.to_string(), |r| r.to_string());
    let num = |v: &str| format!("{:.9}", v.parse::<f64>().unwrap() * scale);
    let mut out = String::new();
    let mut is_pos = Vec::new(); // per motion column: a position channel?
    let mut lines = text.lines();
    for line in lines.by_ref() {
        let w: Vec<&str> = line.split_whitespace().collect();
        let new = match w.first().copied() {
            Some("ROOT" | "JOINT") => format!("{} {}", w[0], rename(w[1])),
            Some("OFFSET") => format!("OFFSET {} {} {}", num(w[1]), num(w[2]), num(w[3])),
            Some("CHANNELS") => {
                is_pos.extend(w[2..].iter().map(|c| c.ends_with("position")));
                line.to_string()
            }
            _ => line.to_string(),
        };
        out.push_str(&new);
        out.push('\n');
        if w.first() == Some(&"MOTION") {
            break;
        }
    }
    let _declared = lines.next().unwrap();
    out.push_str(&format!("Frames: {frames}\n"));
    out.push_str(lines.next().unwrap());
    out.push('\n');
    for line in lines.filter(|l| !l.trim().is_empty()).take(frames) {
        let vals: Vec<String> =
            line.split_whitespace().zip(&is_pos).map(|(v, &p)| if p { num(v) } else { v.to_string() }).collect();
        out.push_str(&vals.join(" "));
        out.push('\n');
    }
    out
}

fn assert_same_motion(a: &Motion, b: &Motion) {
    assert_eq!(a.frames(), b.frames());
    for f in 0..a.frames() {
        for j in 0..uip_body::JOINT_COUNT {
            let (qa, qb) = (a.local_rotations[f][j], b.local_rotations[f][j]);
            assert!(qa.dot(qb).abs() > 1.0 - 1e-9, "frame {f} joint {j}: {qa} vs {qb}");
        }
        let d = (a.root_translation[f] - b.root_translation[f]).length();
        assert!(d < 1e-6, "frame {f}: root {} vs {} m", a.root_translation[f], b.root_translation[f]);
    }
}

fn fixture_source() -> String {
    let (_dir, clips) = reactidle_clips();
    std::fs::read_to_string(&clips[0]).unwrap()
}

#[test]
fn rig_conventions_and_units_import_to_the_same_motion() {
    let text = fixture_source();
    let frames = 240; // 10 s at 24 fps
    let reference = import_bvh(&rewrite_bvh(&text, usize::MAX, 1.0, frames), "metres.bvh").unwrap();
    assert_eq!(reference.info.skeleton, SkeletonKind::Blender);
    let cases = [
        (0, 100.0, SkeletonKind::Mixamo, LengthUnit::Centimetre),
        (1, 1.0, SkeletonKind::UnityHumanoid, LengthUnit::Metre),
        (2, 100.0, SkeletonKind::UnrealMannequin, LengthUnit::Centimetre),
        (3, 1.0 / 0.0254, SkeletonKind::Blender, LengthUnit::Inch),
    ];
    for (rig, scale, kind, unit) in cases {
        let fixture = rewrite_bvh(&text, rig, scale, frames);
        let m = import_bvh(&fixture, &format!("{kind:?}.bvh")).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        println!("{kind:?}: unit {:?}, translation scale {:.4}, {} frames", m.info.unit, m.info.translation_scale, m.frames());
        assert_eq!(m.info.skeleton, kind);
        assert_eq!(m.info.unit, Some(unit), "{kind:?}");
        assert_same_motion(&m, &reference);
    }
}

#[test]
fn a_json_joint_map_maps_any_rig() {
    let text = fixture_source();
    let fixture = rewrite_bvh(&text, 4, 1.0, 240);
    let reference = import_bvh(&rewrite_bvh(&text, usize::MAX, 1.0, 240), "reference.bvh").unwrap();
    // Unmappable by names: refused, the missing joints named.
    let e = import_bvh(&fixture, "anonymous.bvh").unwrap_err();
    let MotionErrorKind::UnknownSkeleton(msg) = &e.kind else { panic!("{e}") };
    println!("{e}");
    assert!(msg.contains("pelvis") && msg.contains("l_knee") && msg.contains("joint map"), "{msg}");
    let json = r#"{"joints": {"pelvis": "j00", "spine1": "j01", "spine3": "j02", "neck": "j03", "head": "j04",
        "l_collar": "j05", "l_shoulder": "j06", "l_elbow": "j07", "r_collar": "j08", "r_shoulder": "j09",
        "r_elbow": "j10", "l_hip": "j13", "l_knee": "j14", "l_ankle": "j15", "r_hip": "j16", "r_knee": "j17",
        "r_ankle": "j18"}, "rest": "zero_pose"}"#;
    let map = JointMap::from_json(json, "map.json").unwrap();
    let m = import_bvh_mapped(&fixture, "anonymous.bvh", Some(&map)).unwrap();
    assert_eq!(m.info.skeleton, SkeletonKind::JointMap);
    assert_same_motion(&m, &reference);
    // A map that lacks a required joint, names an unknown one or a joint the file lacks.
    let e = JointMap::from_json(&json.replace(r#""l_knee": "j14", "#, ""), "map.json").unwrap_err();
    assert!(e.to_string().contains("no source joint for l_knee"), "{e}");
    let e = JointMap::from_json(&json.replace("spine1", "spine9"), "map.json").unwrap_err();
    assert!(e.to_string().contains("\"spine9\" is not a canonical joint"), "{e}");
    let e = JointMap::from_json(&json.replace("\"j04\"", "\"j03\""), "map.json").unwrap_err();
    assert!(e.to_string().contains("mapped twice"), "{e}");
    let e = JointMap::from_json(&json.replace("zero_pose", "t_pose"), "map.json").unwrap_err();
    assert!(e.to_string().contains("rest"), "{e}");
    let other = JointMap::from_json(&json.replace("\"j18\"", "\"ankle_r\""), "map.json").unwrap();
    let e = import_bvh_mapped(&fixture, "anonymous.bvh", Some(&other)).unwrap_err();
    assert!(e.to_string().contains("ankle_r"), "{e}");
}

#[test]
fn a_rig_missing_a_leg_is_refused_naming_the_joints() {
    let text = fixture_source().replace("JOINT shin.L", "JOINT knee_thing.L");
    let e = import_bvh(&rewrite_bvh(&text, usize::MAX, 1.0, 48), "no-left-shin.bvh").unwrap_err();
    println!("{e}");
    let MotionErrorKind::UnknownSkeleton(msg) = &e.kind else { panic!("{e}") };
    assert!(msg.contains("Blender/Rigify rig") && msg.contains("l_knee"), "{msg}");
}
