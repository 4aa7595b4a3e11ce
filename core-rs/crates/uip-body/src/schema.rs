//! body.json parsing and checking (the file format; see `docs/body-json.md` at the repository root).

use glam::{DQuat, DVec3};
use serde::Deserialize;

use crate::{segment, Body, BodyError, Capsule, Contact, ContactKind, Joint, SensorId, SensorMount, Side, JOINT_COUNT};

#[derive(Deserialize)]
struct File {
    reference_height_m: f64,
    joints: Vec<JointEntry>,
    sensors: Vec<SensorEntry>,
    capsules: Vec<CapsuleEntry>,
    contacts: Vec<ContactEntry>,
}

#[derive(Deserialize)]
struct JointEntry {
    name: String,
    parent: Option<String>,
    offset_m: [f64; 3],
}

#[derive(Deserialize)]
struct SensorEntry {
    sensor: String,
    joint: String,
    position_m: [f64; 3],
    rotation_xyzw: [f64; 4],
}

#[derive(Deserialize)]
struct CapsuleEntry {
    joint: String,
    a_m: [f64; 3],
    b_m: [f64; 3],
    radius_m: f64,
}

#[derive(Deserialize)]
struct ContactEntry {
    name: String,
    joint: String,
    position_m: [f64; 3],
}

fn vec(v: [f64; 3], what: &'static str) -> Result<DVec3, BodyError> {
    let d = DVec3::from_array(v);
    if d.is_finite() { Ok(d) } else { Err(BodyError::BadValue(what)) }
}

fn joint(name: &str) -> Result<Joint, BodyError> {
    Joint::from_name(name).ok_or_else(|| BodyError::UnknownJoint(name.to_string()))
}

pub(crate) fn parse(text: &str) -> Result<Body, BodyError> {
    let f: File = serde_json::from_str(text).map_err(|e| BodyError::Json(e.to_string()))?;
    if !(f.reference_height_m.is_finite() && f.reference_height_m > 0.0) {
        return Err(BodyError::BadValue("reference_height_m"));
    }
    let mut offsets = [DVec3::ZERO; JOINT_COUNT];
    for (i, expected) in Joint::ALL.into_iter().enumerate() {
        let e = f.joints.get(i).ok_or(BodyError::JointOrder {
            index: i,
            expected: expected.name(),
            found: "<missing>".into(),
        })?;
        if e.name != expected.name() {
            return Err(BodyError::JointOrder { index: i, expected: expected.name(), found: e.name.clone() });
        }
        if e.parent.as_deref() != expected.parent().map(Joint::name) {
            return Err(BodyError::WrongParent { joint: expected.name(), found: e.parent.clone() });
        }
        offsets[i] = vec(e.offset_m, "joints.offset_m")?;
    }
    if f.joints.len() != JOINT_COUNT {
        return Err(BodyError::JointOrder { index: JOINT_COUNT, expected: "<end>", found: f.joints[JOINT_COUNT].name.clone() });
    }
    if f.sensors.len() != SensorId::ALL.len() {
        return Err(BodyError::SensorOrder { index: f.sensors.len().min(SensorId::ALL.len()), found: "<count>".into() });
    }
    let mut mounts = Vec::with_capacity(SensorId::ALL.len());
    for (i, (s, e)) in SensorId::ALL.into_iter().zip(&f.sensors).enumerate() {
        if e.sensor != s.name() {
            return Err(BodyError::SensorOrder { index: i, found: e.sensor.clone() });
        }
        let j = joint(&e.joint)?;
        if j != segment(s) {
            return Err(BodyError::UnknownJoint(format!("{} (sensor {} must sit on {})", e.joint, s.name(), segment(s).name())));
        }
        let [x, y, z, w] = e.rotation_xyzw;
        let q = DQuat::from_xyzw(x, y, z, w);
        if !q.is_finite() || (q.length() - 1.0).abs() > 1e-6 {
            return Err(BodyError::BadValue("sensors.rotation_xyzw (must be a unit quaternion)"));
        }
        mounts.push(SensorMount { joint: j, position_m: vec(e.position_m, "sensors.position_m")?, sensor_to_segment: q.normalize() });
    }
    let capsules = f
        .capsules
        .iter()
        .map(|c| {
            if !(c.radius_m.is_finite() && c.radius_m > 0.0) {
                return Err(BodyError::BadValue("capsules.radius_m"));
            }
            Ok(Capsule { joint: joint(&c.joint)?, a_m: vec(c.a_m, "capsules.a_m")?, b_m: vec(c.b_m, "capsules.b_m")?, radius_m: c.radius_m })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let contacts = f
        .contacts
        .iter()
        .map(|c| {
            let (side, kind) = c.name.split_once('_').ok_or_else(|| BodyError::UnknownContact(c.name.clone()))?;
            let side = match side {
                "l" => Side::Left,
                "r" => Side::Right,
                _ => return Err(BodyError::UnknownContact(c.name.clone())),
            };
            let kind = match kind {
                "heel" => ContactKind::Heel,
                "ball" => ContactKind::Ball,
                "toe" => ContactKind::Toe,
                _ => return Err(BodyError::UnknownContact(c.name.clone())),
            };
            Ok(Contact { name: c.name.clone(), kind, side, joint: joint(&c.joint)?, position_m: vec(c.position_m, "contacts.position_m")? })
        })
        .collect::<Result<Vec<_>, BodyError>>()?;
    let mounts: [SensorMount; 6] = mounts.try_into().map_err(|_| BodyError::BadValue("sensors"))?;
    Ok(Body { height_m: f.reference_height_m, offsets_m: offsets, mounts, capsules, contacts })
}
