//! Tests of the canonical body: data sanity, FK, scaling, sensors and occlusion.

use glam::{DQuat, DVec3, EulerRot};
use uip_body::{segment, Body, BodyError, Joint, Pose, SensorId, BODY_JSON};

const TOL: f64 = 1e-9;

fn body() -> Body {
    Body::canonical().expect("compiled-in body.json parses")
}

/// Deterministic pseudo-random pose (xorshift), so failures reproduce.
fn random_pose(seed: u64) -> Pose {
    let mut s = seed.max(1);
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % 10_000) as f64 / 10_000.0 * 2.0 - 1.0
    };
    let mut p = Pose::rest(DVec3::new(next(), 1.0 + next() * 0.2, next()));
    for q in &mut p.local_rotations {
        *q = DQuat::from_euler(EulerRot::YXZ, next() * 3.0, next() * 1.5, next() * 3.0);
    }
    p
}

#[test]
fn tree_matches_smpl_reference() {
    // reference.md parents
    let parents = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21];
    for j in Joint::ALL {
        assert_eq!(j.parent().map_or(-1, |p| p.index() as i32), parents[j.index()], "{j:?}");
        assert_eq!(Joint::from_name(j.name()), Some(j));
    }
}

#[test]
fn rest_pose_is_a_standing_t_pose_on_the_floor() {
    let b = body();
    assert!((b.height_m() - 1.75).abs() < TOL);
    let p = b.rest_positions_m();
    // Feet on the floor: sole contacts at y = 0 (within 1 cm of the mesh's lowest point).
    let g = b.forward_kinematics(&Pose::rest(b.rest_offset_m(Joint::Pelvis)));
    let soles = b.contact_points_m(&g);
    assert_eq!(soles.len(), 6);
    for s in &soles {
        assert!(s.y.abs() < 0.011, "sole point {s} not on the floor");
    }
    // Left is +x, faces +z (toes ahead of ankles), head above pelvis.
    assert!(p[Joint::LHip.index()].x > 0.05 && p[Joint::RHip.index()].x < -0.05);
    assert!(p[Joint::LFoot.index()].z > p[Joint::LAnkle.index()].z + 0.05);
    assert!(p[Joint::Head.index()].y > p[Joint::Pelvis.index()].y + 0.5);
    // T-pose: both arms horizontal within 1 cm from shoulder to hand.
    for (sh, hand) in [(Joint::LShoulder, Joint::LHand), (Joint::RShoulder, Joint::RHand)] {
        let d = p[hand.index()] - p[sh.index()];
        assert!(d.y.abs() < 0.01 && d.z.abs() < 0.01, "{sh:?}->{hand:?} not horizontal: {d}");
        assert!(d.x.abs() > 0.45, "arm span {d}");
    }
    // Left/right mirror symmetry of the skeleton.
    for (l, r) in [(Joint::LKnee, Joint::RKnee), (Joint::LWrist, Joint::RWrist), (Joint::LFoot, Joint::RFoot)] {
        let (pl, pr) = (p[l.index()], p[r.index()]);
        assert!((pl - DVec3::new(-pr.x, pr.y, pr.z)).length() < 1e-6, "{l:?} vs {r:?}");
    }
}

#[test]
fn fk_keeps_bone_lengths_and_matches_rest_for_zero_pose() {
    let b = body();
    let rest = b.rest_positions_m();
    for seed in 1..50 {
        let pose = random_pose(seed);
        let g = b.forward_kinematics(&pose);
        assert!((g.position(Joint::Pelvis) - pose.root_translation_m).length() < TOL);
        for j in Joint::ALL.into_iter().skip(1) {
            let p = j.parent().unwrap();
            let len = (g.position(j) - g.position(p)).length();
            assert!((len - b.bone_length_m(j)).abs() < 1e-9, "{j:?}");
            assert!((len - (rest[j.index()] - rest[p.index()]).length()).abs() < 1e-9);
        }
    }
}

#[test]
fn fk_composes_rotations_down_the_chain() {
    // Bend the left elbow 90 deg about +y (T-pose forearm along +x -> along -z).
    let b = body();
    let mut pose = Pose::rest(b.rest_offset_m(Joint::Pelvis));
    pose.local_rotations[Joint::LElbow.index()] = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
    let g = b.forward_kinematics(&pose);
    let fore = g.position(Joint::LWrist) - g.position(Joint::LElbow);
    let rest_fore = b.rest_offset_m(Joint::LWrist);
    assert!((fore - DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2) * rest_fore).length() < TOL);
    assert!(fore.z < -0.2, "forearm should point to -z, got {fore}");
    // The hand follows the wrist rigidly.
    assert!((g.rotation(Joint::LHand).angle_between(g.rotation(Joint::LElbow))).abs() < 1e-9);
}

#[test]
fn scaling_scales_everything_linearly() {
    let b = body();
    let s = b.scaled_to_height(1.5).unwrap();
    let k = 1.5 / b.height_m();
    assert!((s.leg_length_m() - k * b.leg_length_m()).abs() < TOL);
    for (pa, pb) in s.rest_positions_m().iter().zip(b.rest_positions_m()) {
        assert!((*pa - pb * k).length() < 1e-9);
    }
    for sensor in SensorId::ALL {
        assert!((s.mount(sensor).position_m - b.mount(sensor).position_m * k).length() < TOL);
    }
    assert!(matches!(b.scaled_to_height(0.0), Err(BodyError::BadHeight(_))));
    assert!(matches!(b.scaled_to_height(f64::NAN), Err(BodyError::BadHeight(_))));
}

#[test]
fn sensor_mounts_sit_on_the_skin_where_the_paper_puts_them() {
    let b = body();
    let g = b.forward_kinematics(&Pose::rest(b.rest_offset_m(Joint::Pelvis)));
    let p = |s| b.sensor_pose(&g, s).position_m;
    let j = |j: Joint| g.position(j);
    // Wrists: on the forearm, within 5 cm of the wrist joint, on the back (+y, palm down).
    for (s, e, w) in [(SensorId::LeftWrist, Joint::LElbow, Joint::LWrist), (SensorId::RightWrist, Joint::RElbow, Joint::RWrist)] {
        assert_eq!(b.mount(s).joint, e);
        assert!((p(s) - j(w)).length() < 0.05, "{s:?}");
        assert!(p(s).y > j(w).y);
        // sensor z (out of the skin) points up
        assert!((b.sensor_pose(&g, s).sensor_to_world * DVec3::Z).y > 0.7);
    }
    // Knees: in front of the shank, below the knee.
    for (s, k) in [(SensorId::LeftKnee, Joint::LKnee), (SensorId::RightKnee, Joint::RKnee)] {
        assert!(p(s).y < j(k).y - 0.03 && p(s).y > j(k).y - 0.12, "{s:?}");
        assert!(p(s).z > j(k).z);
        assert!((b.sensor_pose(&g, s).sensor_to_world * DVec3::Z).z > 0.7);
    }
    assert!(p(SensorId::Head).z < j(Joint::Head).z - 0.03, "head mount at the back");
    assert!(p(SensorId::Pelvis).z < j(Joint::Pelvis).z - 0.05, "pelvis mount on the lower back");
    // Left sensors on the left (+x).
    assert!(p(SensorId::LeftWrist).x > 0.5 && p(SensorId::RightWrist).x < -0.5);
}

#[test]
fn sensor_poses_follow_their_segment_rigidly() {
    let b = body();
    let rest = b.forward_kinematics(&Pose::rest(b.rest_offset_m(Joint::Pelvis)));
    for seed in 1..20 {
        let g = b.forward_kinematics(&random_pose(seed));
        for s in SensorId::ALL {
            let seg = segment(s);
            let sp = b.sensor_pose(&g, s);
            // distance from the segment joint is preserved
            let d0 = (b.sensor_pose(&rest, s).position_m - rest.position(seg)).length();
            assert!(((sp.position_m - g.position(seg)).length() - d0).abs() < 1e-9);
            // orientation relative to the segment is the mount rotation
            let rel = g.rotation(seg).inverse() * sp.sensor_to_world;
            assert!(rel.angle_between(b.mount(s).sensor_to_segment) < 1e-9);
        }
    }
}

#[test]
fn occlusion_inside_outside_and_rigid_invariance() {
    let b = body();
    let rest = b.forward_kinematics(&Pose::rest(b.rest_offset_m(Joint::Pelvis)));
    // A line far in front of the body is not occluded.
    let f = b.occluded_fraction(&rest, DVec3::new(-1.0, 1.0, 1.0), DVec3::new(1.0, 1.0, 1.0), 64);
    assert_eq!(f, 0.0);
    // A line through the chest front to back, starting and ending 20 cm off the body:
    // the torso is about 20-30 cm deep, so about half of the 60 cm line is inside.
    let chest = rest.position(Joint::Spine3);
    let f = b.occluded_fraction(&rest, chest + DVec3::new(0.0, 0.0, 0.3), chest - DVec3::new(0.0, 0.0, 0.3), 120);
    assert!((0.25..0.6).contains(&f), "chest fraction {f}");
    // Pelvis node (back) to left wrist node in T-pose: the line leaves the back, so little occlusion.
    // Head (back of head) to left knee (front of shank): crosses the trunk.
    let through = b.occluded_fraction_between(&rest, SensorId::Head, SensorId::LeftKnee, 100);
    assert!(through > 0.2, "head->knee through the trunk: {through}");
    let free = b.occluded_fraction_between(&rest, SensorId::LeftWrist, SensorId::LeftKnee, 100);
    assert!(free < 0.2, "left wrist -> left knee beside the body: {free}");
    // For the record: all 15 node pairs at rest.
    for (i, &s1) in SensorId::ALL.iter().enumerate() {
        for &s2 in &SensorId::ALL[i + 1..] {
            let d = (b.sensor_pose(&rest, s1).position_m - b.sensor_pose(&rest, s2).position_m).length();
            println!("rest {:>11} - {:<11} {d:.3} m  occluded {:.2}", s1.name(), s2.name(), b.occluded_fraction_between(&rest, s1, s2, 100));
        }
    }
    // Rigid motion of the whole body does not change occlusion.
    let mut moved = Pose::rest(DVec3::new(3.0, 1.2, -2.0));
    moved.local_rotations[0] = DQuat::from_rotation_y(1.1) * DQuat::from_rotation_x(0.3);
    let g = b.forward_kinematics(&moved);
    for (s1, s2) in [(SensorId::Head, SensorId::LeftKnee), (SensorId::LeftWrist, SensorId::RightWrist), (SensorId::Pelvis, SensorId::RightKnee)] {
        let a = b.occluded_fraction_between(&rest, s1, s2, 97);
        let c = b.occluded_fraction_between(&g, s1, s2, 97);
        assert!((a - c).abs() < 0.011, "{s1:?}-{s2:?}: {a} vs {c}");
    }
}

#[test]
fn bad_body_json_is_rejected_with_a_reason() {
    let broken = BODY_JSON.replacen("\"name\": \"l_hip\"", "\"name\": \"left_hip\"", 1);
    assert!(matches!(Body::from_json(&broken), Err(BodyError::JointOrder { index: 1, .. })));
    let e = Body::from_json("{ \"joints\": [").unwrap_err();
    assert!(matches!(e, BodyError::Json(ref m) if m.contains("line")), "{e}");
    let nan = BODY_JSON.replacen("\"reference_height_m\": 1.75", "\"reference_height_m\": -1", 1);
    assert!(matches!(Body::from_json(&nan), Err(BodyError::BadValue(_))));
}
