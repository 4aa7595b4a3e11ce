//! Flat frame layout and stats JSON for the browser: the one place that turns
//! `uip_fusion::pipeline::Frame` into floats.

use serde_json::json;
use uip_fusion::features::MODEL_INPUT_LEN;
use uip_fusion::pipeline::Frame;
use uip_proto::{PAIR_COUNT, SENSOR_COUNT};

// STAND-IN for the core's layout definition (issue 15, the lead's `layout:` commit
// replaces this file's layout part); same JSON contract.

/// Frame fields in order: name, length, unit, doc.
const FIELDS: [(&str, usize, &str, &str); 9] = [
    ("time_s", 1, "s", "frame time, session clock"),
    ("model_input", MODEL_INPUT_LEN, "", "the pose model's input (model_input layout)"),
    ("ori_world_wxyz", 4 * SENSOR_COUNT, "quaternion w x y z", "sensor orientation in the world, per sensor"),
    ("acc_world_mps2", 3 * SENSOR_COUNT, "m/s^2", "gravity-free acceleration in the world, per sensor"),
    ("distance_m", PAIR_COUNT, "m", "filtered pair distance"),
    ("distance_var_m2", PAIR_COUNT, "m^2", "variance of distance_m"),
    ("distance_age_s", PAIR_COUNT, "s", "age of the newest range in distance_m"),
    ("raw_distance_m", PAIR_COUNT, "m", "latest raw range"),
    ("node_stale", SENSOR_COUNT, "", "1 where the node has gone quiet"),
];

/// Floats per frame.
pub const STRIDE: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < FIELDS.len() {
        n += FIELDS[i].1;
        i += 1;
    }
    n
};

const JOINTS: [&str; 24] = [
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle",
    "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder",
    "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_hand", "r_hand",
];
const SHORT: [&str; SENSOR_COUNT] = ["lw", "rw", "lk", "rk", "head", "pelvis"];

fn table(fields: &[(&str, usize, &str, &str)]) -> serde_json::Value {
    let mut at = 0;
    let mut out = Vec::new();
    for &(name, len, unit, doc) in fields {
        let mut f = json!({"name": name, "offset": at, "len": len});
        if !unit.is_empty() {
            f["unit"] = json!(unit);
        }
        if !doc.is_empty() {
            f["doc"] = json!(doc);
        }
        out.push(f);
        at += len;
    }
    json!({"stride": at, "fields": out})
}

pub fn layout_json() -> String {
    let short = |s: uip_proto::SensorId| SHORT[uip_proto::SensorId::ALL.iter().position(|x| *x == s).unwrap_or(0)];
    json!({
        "frame": table(&FIELDS),
        "model_input": table(&[
            ("acc_root_frame_mps2", 3 * SENSOR_COUNT, "m/s^2", ""),
            ("ori_root_frame_rowmajor3x3", 9 * SENSOR_COUNT, "", ""),
            ("dist_over_head_pelvis", PAIR_COUNT, "", ""),
        ]),
        "pose": table(&[
            ("pose_local_wxyz", 4 * JOINTS.len(), "quaternion w x y z per joint", ""),
            ("root_pos_m", 3, "m", ""),
            ("contact_prob", 2, "", ""),
        ]),
        "sensors": SHORT,
        "pairs": uip_proto::Pair::all().map(|p| [short(p.a()), short(p.b())]).collect::<Vec<_>>(),
        "joints": JOINTS,
    })
    .to_string()
}

pub fn write(f: &Frame, fallback_normaliser_m: f64, out: &mut Vec<f32>) {
    let start = out.len();
    // Time relative precision: f32 holds ms over hours only roughly; the worker uses it
    // for ordering and plots, the host clock stays f64 inside the pipeline.
    out.push(f.time_s as f32);
    out.extend_from_slice(&f.model_input(fallback_normaliser_m));
    for q in f.ori_world {
        out.extend([q.w, q.x, q.y, q.z].map(|v| v as f32));
    }
    for a in f.acc_world {
        out.extend(a.to_array().map(|v| v as f32));
    }
    out.extend(f.distance_m.map(|v| v as f32));
    out.extend(f.distance_var_m2.map(|v| v as f32));
    out.extend(f.distance_age_s.map(|v| v as f32));
    out.extend(f.raw_distance_m.map(|v| v as f32));
    out.extend(f.node_stale.map(|b| if b { 1.0 } else { 0.0 }));
    debug_assert_eq!(out.len() - start, STRIDE);
}
