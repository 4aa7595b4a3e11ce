//! The gate against posed skeletons: forward kinematics over the same segment model,
//! with T-pose, crouch and random joint angles, for 1.5 m, 1.75 m and 2.0 m wearers.

use super::anthropometry::point::*;
use super::*;
use glam::{DQuat, DVec3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use uip_proto::SensorId;

/// Joint rotations, each relative to its parent body; the pelvis stays fixed.
#[derive(Clone, Copy)]
struct Pose {
    trunk: DQuat,
    head: DQuat,
    shoulder: [DQuat; 2],
    elbow: [DQuat; 2],
    hip: [DQuat; 2],
    knee: [DQuat; 2],
}

impl Pose {
    const T_POSE: Pose = Pose {
        trunk: DQuat::IDENTITY,
        head: DQuat::IDENTITY,
        shoulder: [DQuat::IDENTITY; 2],
        elbow: [DQuat::IDENTITY; 2],
        hip: [DQuat::IDENTITY; 2],
        knee: [DQuat::IDENTITY; 2],
    };

    /// Deep crouch: hips flexed 115°, knees 130°, trunk leaning 40° forward, head down
    /// 30°, arms reaching forward with elbows bent 60°.
    fn crouch() -> Pose {
        let deg = f64::to_radians;
        Pose {
            trunk: DQuat::from_rotation_y(deg(40.0)),
            head: DQuat::from_rotation_y(deg(30.0)),
            shoulder: [DQuat::from_rotation_z(deg(-90.0)), DQuat::from_rotation_z(deg(90.0))],
            elbow: [DQuat::from_rotation_z(deg(-60.0)), DQuat::from_rotation_z(deg(60.0))],
            hip: [DQuat::from_rotation_y(deg(-115.0)); 2],
            knee: [DQuat::from_rotation_y(deg(130.0)); 2],
        }
    }

    fn random(rng: &mut StdRng) -> Pose {
        let mut rot = |max_deg: f64| {
            let axis = DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
                .try_normalize()
                .unwrap_or(DVec3::X);
            DQuat::from_axis_angle(axis, rng.random_range(0.0..max_deg.to_radians()))
        };
        Pose {
            trunk: rot(60.0),
            head: rot(60.0),
            shoulder: [rot(170.0), rot(170.0)],
            elbow: [rot(150.0), rot(150.0)],
            hip: [rot(120.0), rot(120.0)],
            knee: [rot(150.0), rot(150.0)],
        }
    }

    /// Mount positions, m, for a wearer `height_m` tall.
    fn mounts(&self, height_m: f64) -> [DVec3; 6] {
        let about = |pivot: DVec3, rot: DQuat, p: DVec3| pivot + rot * (p - pivot);
        let trunk = |p: DVec3| about(LUMBAR, self.trunk, p);
        let neck = trunk(NECK);
        let head = neck + self.trunk * self.head * (HEAD_MOUNT - NECK);
        let arm = |side: usize, shoulder: DVec3, elbow: DVec3, wrist: DVec3| {
            let s = trunk(shoulder);
            let r_upper = self.trunk * self.shoulder[side];
            let e = s + r_upper * (elbow - shoulder);
            e + r_upper * self.elbow[side] * (wrist - elbow)
        };
        let leg = |side: usize, hip: DVec3, knee: DVec3, mount: DVec3| {
            let k = hip + self.hip[side] * (knee - hip);
            k + self.hip[side] * self.knee[side] * (mount - knee)
        };
        let mut m = [DVec3::ZERO; 6];
        m[SensorId::LeftWrist.index()] = arm(0, SHOULDER_L, ELBOW_L, WRIST_MOUNT_L);
        m[SensorId::RightWrist.index()] = arm(1, SHOULDER_R, ELBOW_R, WRIST_MOUNT_R);
        m[SensorId::LeftKnee.index()] = leg(0, HIP_L, KNEE_L, KNEE_MOUNT_L);
        m[SensorId::RightKnee.index()] = leg(1, HIP_R, KNEE_R, KNEE_MOUNT_R);
        m[SensorId::Head.index()] = head;
        m[SensorId::Pelvis.index()] = PELVIS_MOUNT;
        m.map(|p| p * height_m)
    }
}

fn assert_pose_passes(gate: &PlausibleRanges, pose: &Pose, height_m: f64, what: &str) {
    let m = pose.mounts(height_m);
    for pair in Pair::all() {
        let d = m[pair.a().index()].distance(m[pair.b().index()]);
        assert_eq!(gate.check(pair, d), Ok(()), "{what}, {height_m} m, {pair:?}: {d:.3} m not in {:?}", gate.for_pair(pair));
    }
}

#[test]
fn t_pose_and_crouch_of_short_and_tall_wearers_pass() {
    let gate = PlausibleRanges::default();
    for height in [1.5, 2.0] {
        assert_pose_passes(&gate, &Pose::T_POSE, height, "T-pose");
        assert_pose_passes(&gate, &Pose::crouch(), height, "crouch");
    }
}

#[test]
fn random_poses_pass() {
    let gate = PlausibleRanges::default();
    let mut rng = StdRng::seed_from_u64(4);
    for _ in 0..2000 {
        let height = rng.random_range(1.5..=2.0);
        assert_pose_passes(&gate, &Pose::random(&mut rng), height, "random pose");
    }
}

#[test]
fn gross_and_negative_ranges_are_rejected() {
    let gate = PlausibleRanges::default();
    for pair in Pair::all() {
        assert!(matches!(gate.check(pair, 5.0), Err(GateReject::TooLong { .. })), "{pair:?}");
        assert!(matches!(gate.check(pair, -0.05), Err(GateReject::TooShort { .. })), "{pair:?}");
        assert_eq!(gate.check(pair, f64::NAN), Err(GateReject::NotFinite));
        assert_eq!(gate.check(pair, f64::INFINITY), Err(GateReject::NotFinite));
    }
}

#[test]
fn intervals_are_tight_enough_to_matter() {
    let gate = PlausibleRanges::default();
    let wrists = Pair::new(SensorId::LeftWrist, SensorId::RightWrist).unwrap();
    let (_, max) = gate.for_pair(wrists);
    // Wrist to wrist of a 2 m wearer with margins: about 2.3 m, well below multipath.
    assert!(max > 1.85 && max < 2.5, "{max}");
    // Lower back to knee cannot fold to zero: the thigh is in between.
    let pk = Pair::new(SensorId::LeftKnee, SensorId::Pelvis).unwrap();
    let (min, max) = gate.for_pair(pk);
    assert!(min >= 0.0 && max < 1.3, "{min} {max}");
    let knees = Pair::new(SensorId::LeftKnee, SensorId::RightKnee).unwrap();
    assert!(gate.for_pair(knees).1 < gate.for_pair(wrists).1);
    // Taller wearers only widen the intervals.
    let tall = PlausibleRanges::for_body_heights(1.5, 2.2).unwrap();
    for pair in Pair::all() {
        assert!(tall.for_pair(pair).1 > gate.for_pair(pair).1);
    }
    assert_eq!(PlausibleRanges::for_body_heights(2.0, 1.5), Err(GateConfigError::BadHeights));
    assert_eq!(PlausibleRanges::for_body_heights(f64::NAN, 1.5), Err(GateConfigError::BadHeights));
}
