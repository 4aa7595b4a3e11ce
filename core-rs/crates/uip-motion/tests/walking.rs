//! One real walking clip of each supported skeleton, imported from the shared archives:
//! bone lengths constant, feet on the floor in stance, knees bend as hinges, plausible
//! walking speed, 60 Hz output.

mod common;
use common::*;
use uip_body::Body;
use uip_motion::{Motion, SkeletonKind, MOTION_FPS};

/// Measurements asserted for every walking clip (printed for the record).
fn check_walk(body: &Body, m: &Motion, kind: SkeletonKind, speed_range: (f64, f64)) {
    let t = foot_track(body, m);
    let st = stance_heights(&t);
    let within = st.iter().filter(|h| h.abs() < 0.03).count() as f64 / st.len().max(1) as f64;
    let speed = mean_root_speed(m);
    let bone = max_bone_length_error(body, m);
    let hinge = knee_hinge_fraction(m);
    let elbow = elbow_hinge_fraction(m);
    let rate = max_joint_rate_dps(body, m);
    println!(
        "{}: {:?}, {} frames at {} Hz ({:.1} s), speed {speed:.2} m/s, max bone-length error {bone:.1e} m, \
         stance samples {}, stance height p05/p50/p95 {:.3}/{:.3}/{:.3} m, within 3 cm {:.1} %, knee hinge {:.2}, elbow hinge {elbow:.2}, floor tilt {:.2} deg, fastest joint {rate:.0} deg/s",
        m.source, m.info.skeleton, m.frames(), m.fps, m.duration_s(), st.len(),
        quantile(st.clone(), 0.05), quantile(st.clone(), 0.5), quantile(st.clone(), 0.95), 100.0 * within, hinge, m.info.floor_tilt_deg
    );
    assert_eq!(m.info.skeleton, kind);
    assert_eq!(m.fps, MOTION_FPS);
    let expect_frames = ((m.info.source_frames - m.info.lead_in_frames - 1) as f64 / m.info.source_fps * 60.0).floor() as usize + 1;
    assert!(m.frames().abs_diff(expect_frames) <= 1, "{} frames, expected {expect_frames}", m.frames());
    assert!(bone < 1e-9, "bone lengths vary by {bone} m");
    assert!(st.len() as f64 > 0.2 * 2.0 * m.frames() as f64 * 0.5, "too few stance samples: {}", st.len());
    assert!(within >= 0.9, "only {:.1} % of stance samples within 3 cm of the floor", 100.0 * within);
    assert!(hinge >= 0.9, "knees bend about the lateral axis in only {:.0} % of bent frames", 100.0 * hinge);
    assert!(elbow.is_nan() || elbow >= 0.9, "elbows bend in the hinge plane in only {:.0} % of bent frames", 100.0 * elbow);
    assert!((speed_range.0..speed_range.1).contains(&speed), "mean root speed {speed} m/s");
    // Walking turns no segment faster than a few hundred deg/s (CMU 07_01 with its
    // reference T-pose left in: 3200 deg/s in the first frame).
    assert!(rate < 1500.0, "a joint turns at {rate:.0} deg/s between two frames");
}

#[test]
fn bandai_namco_wave_bends_elbow_as_a_hinge() {
    // Regression: with the arm raised most of the clip, the snapped mean pose of the
    // upper arm used to pick a frame twisted by 90 deg, so the forearm bent sideways.
    let body = Body::canonical().unwrap();
    let clip = "bandai-namco/dataset-2/dataset-2_wave-left-hand_normal_001.bvh";
    let dir = extract("bandai-namco.tar.xz", &[clip]);
    let m = uip_motion::import_bvh_file(&dir.path().join(clip)).unwrap();
    let elbow = elbow_hinge_fraction(&m);
    let knee = knee_hinge_fraction(&m);
    let st = stance_heights(&foot_track(&body, &m));
    let within = st.iter().filter(|h| h.abs() < 0.03).count() as f64 / st.len().max(1) as f64;
    println!("{clip}: elbow hinge {elbow:.2}, knee hinge {knee:.2}, stance within 3 cm {:.1} %", 100.0 * within);
    assert!(elbow >= 0.9, "{elbow}");
    assert!(within >= 0.9, "{within}");
    // The waving forearm points up, palm forward: back of the left hand (wrist +y) faces back.
    let mid = m.frames() / 2;
    let g = body.forward_kinematics(&m.pose(mid).unwrap());
    let fore = g.position(uip_body::Joint::LWrist) - g.position(uip_body::Joint::LElbow);
    println!("mid-clip left forearm {fore:.2}, back of hand {:.2}", g.rotation(uip_body::Joint::LWrist) * glam::DVec3::Y);
}

#[test]
fn cmu_daz_bvh_walk() {
    let body = Body::canonical().unwrap();
    let clip = "cmu-bvh/subjects/07/07_01.bvh";
    let dir = extract("cmu-bvh.tar.xz", &[clip]);
    let m = uip_motion::import_bvh_file(&dir.path().join(clip)).unwrap();
    assert_eq!(m.info.source_fps.round(), 120.0);
    // cgspeed's prepended T-pose and the 0.075 s it takes to settle are not motion.
    assert_eq!(m.info.lead_in_frames, 10);
    check_walk(&body, &m, SkeletonKind::CmuDaz, (0.8, 2.0));
}

#[test]
fn cmu_31_joint_bvh_subject_16() {
    // Subject 16's two clips in the archive are jumps on the spot, not walks (mean root
    // speed ~0); the floor and bone checks still apply, the speed range is widened.
    let body = Body::canonical().unwrap();
    let clip = "cmu-bvh/subjects/16/16_02.bvh";
    let dir = extract("cmu-bvh.tar.xz", &[clip]);
    let m = uip_motion::import_bvh_file(&dir.path().join(clip)).unwrap();
    assert_eq!(m.info.source_fps.round(), 30.0);
    assert_eq!(m.info.unit, Some(uip_motion::LengthUnit::CmuAsf));
    check_walk(&body, &m, SkeletonKind::Cmu31, (0.0, 2.0));
}

#[test]
fn bandai_namco_bvh_walk() {
    let body = Body::canonical().unwrap();
    // dataset-2 is the training split; dataset-1 (test split) is left alone here.
    let clip = "bandai-namco/dataset-2/dataset-2_walk_normal_001.bvh";
    let dir = extract("bandai-namco.tar.xz", &[clip]);
    let m = uip_motion::import_bvh_file(&dir.path().join(clip)).unwrap();
    assert_eq!(m.info.source_fps.round(), 30.0);
    assert_eq!(m.info.unit, Some(uip_motion::LengthUnit::Centimetre));
    check_walk(&body, &m, SkeletonKind::BandaiNamco, (0.8, 2.0));
}

#[test]
fn cmu_asf_amc_walk() {
    let body = Body::canonical().unwrap();
    let (asf, amc) = ("cmu-asfamc/subjects/02/02.asf", "cmu-asfamc/subjects/02/02_01.amc");
    let dir = extract("cmu-asfamc.tar.xz", &[asf, amc]);
    let read = |p: &str| std::fs::read_to_string(dir.path().join(p)).unwrap();
    let m = uip_motion::import_asf_amc(&read(asf), asf, &read(amc), amc, uip_motion::CMU_AMC_FPS).unwrap();
    check_walk(&body, &m, SkeletonKind::CmuAsf, (0.8, 2.0));
}
