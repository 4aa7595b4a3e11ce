//! The one definition of every flat float layout that crosses a language boundary: the
//! pipeline's frame (wasm to the browser worker, `uip-py` to training), the model's input
//! inside it, and the pose the model appends. `uip-wasm` and `uip-py` emit
//! [`layout_json`] unchanged; the TypeScript types are generated from it at build time
//! and the pose model's sidecar is checked against it at load, so a length changed here
//! fails a build or a test, never the live app.
//!
//! Quaternions are `w x y z` everywhere (the research convention, and the ONNX model's).

use crate::features::{ACC_OFFSET, DIST_OFFSET, MODEL_INPUT_LEN, ORI_OFFSET};
use crate::pipeline::Frame;
use uip_body::{Joint, JOINT_COUNT};
use uip_proto::{Pair, SensorId, PAIR_COUNT, SENSOR_COUNT};

/// One named run of floats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Name, identical in every language and file.
    pub name: &'static str,
    /// Floats.
    pub len: usize,
    /// Unit and component order.
    pub unit: &'static str,
    /// What it holds.
    pub doc: &'static str,
    /// Shape of one frame's values (product = `len`), e.g. `[6, 4]` for a quaternion
    /// per sensor; `uip-py` returns the field as an `(N, *shape)` array.
    pub shape: &'static [usize],
}

const fn field(name: &'static str, shape: &'static [usize], unit: &'static str, doc: &'static str) -> Field {
    let mut len = 1;
    let mut i = 0;
    while i < shape.len() {
        len *= shape[i];
        i += 1;
    }
    Field { name, len, unit, doc, shape }
}

/// Sum of the fields' lengths, at compile time.
const fn stride(fields: &[Field]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < fields.len() {
        n += fields[i].len;
        i += 1;
    }
    n
}

/// Offset of field `name` in `fields`, at compile time (panics, so fails the build, when
/// absent).
const fn offset_of(fields: &[Field], name: &str) -> usize {
    let mut at = 0;
    let mut i = 0;
    while i < fields.len() {
        if const_str_eq(fields[i].name, name) {
            return at;
        }
        at += fields[i].len;
        i += 1;
    }
    panic!("no such layout field");
}

const fn const_str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// One pipeline frame, in order. Sensors in [`SensorId::ALL`] order, pairs in
/// [`Pair::index`] order.
pub const FRAME_FIELDS: [Field; 10] = [
    field("time_s", &[], "s", "host time of the frame (f32: for ordering and plots)"),
    field("model_input", &[MODEL_INPUT_LEN], "see model_input", "the pose model's input for this frame"),
    field("ori_world_wxyz", &[SENSOR_COUNT, 4], "quaternion w x y z, per sensor", "segment orientation, model world (y up)"),
    field("acc_world_mps2", &[SENSOR_COUNT, 3], "m/s^2 x y z, per sensor", "free acceleration, model world"),
    field("distance_m", &[PAIR_COUNT], "m, per pair", "filtered distance (NaN until the pair's filter has started)"),
    field("distance_var_m2", &[PAIR_COUNT], "m^2, per pair", "variance of the filtered distance"),
    field("distance_age_s", &[PAIR_COUNT], "s, per pair", "time since the pair's last accepted range (infinite if none)"),
    field("raw_distance_m", &[PAIR_COUNT], "m, per pair", "latest calibrated raw range (NaN if none)"),
    field("node_stale", &[SENSOR_COUNT], "0 or 1, per sensor", "1: the node had no fresh data for this frame"),
    field(
        "node_heading_lost",
        &[SENSOR_COUNT],
        "0 or 1, per sensor",
        "1: the node's heading is off by an unknown angle since a data gap or a reboot",
    ),
];

/// Floats per pipeline frame.
pub const FRAME_STRIDE: usize = stride(&FRAME_FIELDS);

/// The model's input, in order (see [`crate::features`] for the definitions).
pub const MODEL_INPUT_FIELDS: [Field; 3] = [
    field(
        "acc_root_frame_mps2",
        &[SENSOR_COUNT, 3],
        "m/s^2 x y z, per sensor",
        "leaves R_root^T (a_i - a_root), pelvis R_root^T a_root",
    ),
    field(
        "ori_root_frame_rowmajor3x3",
        &[SENSOR_COUNT, 9],
        "row-major 3x3, per sensor",
        "leaves R_root^T R_i, pelvis R_root (global)",
    ),
    field(
        "dist_over_head_pelvis",
        &[PAIR_COUNT],
        "ratio, per pair",
        "pair distance divided by the head-pelvis distance (NaN: not measured)",
    ),
];

/// What the pose model appends to a frame, in order: the ONNX model's output names.
pub const POSE_FIELDS: [Field; 3] = [
    field(
        "pose_local_wxyz",
        &[JOINT_COUNT, 4],
        "quaternion w x y z, per SMPL-24 joint",
        "local rotations relative to the T-pose rest; the root's is the pelvis orientation in the world (y up)",
    ),
    field("root_pos_m", &[3], "m x y z", "pelvis position, world (y up), 0 at the model's first frame"),
    field("contact_prob", &[2], "probability, left and right foot", "foot contact"),
];

/// Floats the pose adds per frame.
pub const POSE_STRIDE: usize = stride(&POSE_FIELDS);

// The definitions above and the ones they summarise cannot drift apart.
const _: () = assert!(stride(&MODEL_INPUT_FIELDS) == MODEL_INPUT_LEN);
const _: () = assert!(offset_of(&MODEL_INPUT_FIELDS, "acc_root_frame_mps2") == ACC_OFFSET);
const _: () = assert!(offset_of(&MODEL_INPUT_FIELDS, "ori_root_frame_rowmajor3x3") == ORI_OFFSET);
const _: () = assert!(offset_of(&MODEL_INPUT_FIELDS, "dist_over_head_pelvis") == DIST_OFFSET);


/// One frame's values in [`FRAME_FIELDS`] order: the only place that flattens a
/// [`Frame`], for wasm (as f32) and Python alike. The per-sensor flags are 1.0 or 0.0.
#[must_use]
pub fn frame_values(frame: &Frame, normaliser_m: f64) -> [f64; FRAME_STRIDE] {
    let mut out = [0.0; FRAME_STRIDE];
    let mut at = 0;
    let mut put = |vals: &mut dyn Iterator<Item = f64>| {
        for v in vals {
            out[at] = v;
            at += 1;
        }
    };
    put(&mut core::iter::once(frame.time_s));
    put(&mut frame.model_input(normaliser_m).into_iter().map(f64::from));
    put(&mut frame.ori_world.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
    put(&mut frame.acc_world.iter().flat_map(|a| a.to_array()));
    put(&mut frame.distance_m.into_iter());
    put(&mut frame.distance_var_m2.into_iter());
    put(&mut frame.distance_age_s.into_iter());
    put(&mut frame.raw_distance_m.into_iter());
    put(&mut frame.node_stale.into_iter().map(|b| if b { 1.0 } else { 0.0 }));
    put(&mut frame.heading_lost.into_iter().map(|b| if b { 1.0 } else { 0.0 }));
    debug_assert_eq!(at, FRAME_STRIDE);
    out
}

fn block_json(fields: &[Field]) -> serde_json::Value {
    let mut at = 0;
    let list: Vec<_> = fields
        .iter()
        .map(|f| {
            let v = serde_json::json!({"name": f.name, "offset": at, "len": f.len, "shape": f.shape, "unit": f.unit, "doc": f.doc});
            at += f.len;
            v
        })
        .collect();
    serde_json::json!({"stride": at, "fields": list})
}

/// Every layout as JSON: `{frame, model_input, pose}` (each `{stride, fields: [{name,
/// offset, len, unit, doc}]}`), plus the `sensors`, `pairs` (sensor names) and SMPL
/// `joints` orders they index.
#[must_use]
pub fn layout_json() -> String {
    serde_json::json!({
        "frame": block_json(&FRAME_FIELDS),
        "model_input": block_json(&MODEL_INPUT_FIELDS),
        "pose": block_json(&POSE_FIELDS),
        "sensors": SensorId::ALL.map(|s| s.name()),
        "pairs": Pair::all().map(|p| [p.a().name(), p.b().name()]).collect::<Vec<_>>(),
        "joints": Joint::ALL.map(|j| j.name()),
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_offset(name: &str) -> usize {
        offset_of(&FRAME_FIELDS, name)
    }

    #[test]
    fn json_offsets_are_running_sums() {
        let v: serde_json::Value = serde_json::from_str(&layout_json()).unwrap();
        for block in ["frame", "model_input", "pose"] {
            let mut at = 0;
            for f in v[block]["fields"].as_array().unwrap() {
                assert_eq!(f["offset"].as_u64().unwrap() as usize, at, "{block}.{}", f["name"]);
                at += f["len"].as_u64().unwrap() as usize;
            }
            assert_eq!(v[block]["stride"].as_u64().unwrap() as usize, at);
        }
        assert_eq!(v["frame"]["stride"].as_u64().unwrap() as usize, FRAME_STRIDE);
        assert_eq!(v["pairs"].as_array().unwrap().len(), PAIR_COUNT);
        assert_eq!(v["joints"][0], "pelvis");
    }

    #[test]
    fn frame_values_follow_the_field_order() {
        use glam::{DQuat, DVec3};
        let q = DQuat::from_xyzw(0.1, 0.2, 0.3, 0.9).normalize();
        let frame = Frame {
            time_s: 12.5,
            ori_world: [q; SENSOR_COUNT],
            acc_world: [DVec3::new(1.0, 2.0, 3.0); SENSOR_COUNT],
            distance_m: [0.5; PAIR_COUNT],
            distance_var_m2: [0.25; PAIR_COUNT],
            distance_age_s: [0.125; PAIR_COUNT],
            raw_distance_m: [0.75; PAIR_COUNT],
            node_stale: [true; SENSOR_COUNT],
            heading_lost: core::array::from_fn(|i| i == SENSOR_COUNT - 1),
        };
        let v = frame_values(&frame, 0.6);
        assert_eq!(v[frame_offset("time_s")], 12.5);
        let o = frame_offset("ori_world_wxyz");
        assert_eq!(&v[o..o + 4], &[q.w, q.x, q.y, q.z], "w first");
        assert_eq!(v[frame_offset("acc_world_mps2") + 2], 3.0);
        assert_eq!(v[frame_offset("distance_m")], 0.5);
        assert_eq!(v[frame_offset("distance_var_m2")], 0.25);
        assert_eq!(v[frame_offset("distance_age_s")], 0.125);
        assert_eq!(v[frame_offset("raw_distance_m")], 0.75);
        assert_eq!(v[frame_offset("node_stale")], 1.0);
        let h = frame_offset("node_heading_lost");
        assert_eq!(&v[h..h + SENSOR_COUNT], &[0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let m = frame_offset("model_input");
        let input = frame.model_input(0.6);
        assert_eq!(v[m + DIST_OFFSET], f64::from(input[DIST_OFFSET]));
    }

    #[test]
    fn frame_offsets() {
        assert_eq!(frame_offset("time_s"), 0);
        assert_eq!(frame_offset("model_input"), 1);
        assert_eq!(frame_offset("ori_world_wxyz"), 1 + MODEL_INPUT_LEN);
    }
}
