//! Python module `uip_core`: the Rust core on numpy arrays, for training and analysis.
//!
//! Thin by design: each function forwards to a core crate; core errors become
//! `ValueError` with the core's message.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Decodes one notification (concatenated packets) into a list of dicts, the same
/// shape as the protocol test vectors. Raises ValueError on the first malformed packet.
/// Every flat layout (`frame`, `model_input`, `pose`, with `sensors`, `pairs`,
/// `joints`) as a dict: the core's one definition, the same JSON the browser reads.
#[pyfunction]
fn layout(py: Python<'_>) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (uip_fusion::layout::layout_json(),))?.unbind())
}

#[pyfunction]
fn decode_packets(py: Python<'_>, data: &[u8]) -> PyResult<Py<PyAny>> {
    let (packets, err) = uip_proto::view::decode_all(data);
    if let Some(e) = err {
        return Err(PyValueError::new_err(format!("{} ({}) after {} packets", e, e.code(), packets.len())));
    }
    let text = serde_json::to_string(&packets).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let json = py.import("json")?;
    Ok(json.call_method1("loads", (text,))?.unbind())
}

/// Encodes packets given as dicts (the `decode_packets` shape) into one notification's
/// bytes, with the Rust encoder.
#[pyfunction]
fn encode_packets<'py>(py: Python<'py>, packets: Bound<'py, PyAny>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let text: String = py.import("json")?.call_method1("dumps", (packets,))?.extract()?;
    let views: Vec<uip_proto::view::PacketView> = serde_json::from_str(&text).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut out = Vec::new();
    for v in &views {
        out.extend(uip_proto::view::encode_view(v).map_err(|e| PyValueError::new_err(e.to_string()))?);
    }
    Ok(pyo3::types::PyBytes::new(py, &out))
}

/// Writes a raw stream file (docs/recording-format.md) from `records`: a list of
/// (host_time_s, link, bytes) with non-decreasing times; `link` 255 = gateway.
#[pyfunction]
fn encode_raw_stream<'py>(py: Python<'py>, records: Vec<(f64, u8, Vec<u8>)>) -> PyResult<Bound<'py, pyo3::types::PyBytes>> {
    let t0 = records.first().map_or(0.0, |r| r.0);
    let recs: Vec<uip_proto::raw_stream::RawRecord> = records
        .into_iter()
        .map(|(t, link, bytes)| uip_proto::raw_stream::RawRecord { time_us: ((t - t0) * 1e6).round().max(0.0) as u64, link, bytes })
        .collect();
    let file = uip_proto::raw_stream::encode(&recs).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(pyo3::types::PyBytes::new(py, &file))
}

/// Reads a raw stream file into a list of (host_time_s, link, bytes).
#[pyfunction]
#[pyo3(signature = (data, allow_truncated=false))]
fn parse_raw_stream(data: &[u8], allow_truncated: bool) -> PyResult<Vec<(f64, u8, Vec<u8>)>> {
    let recs = uip_proto::raw_stream::parse(data, allow_truncated).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(recs.into_iter().map(|r| (r.time_us as f64 * 1e-6, r.link, r.bytes)).collect())
}

/// 6D orientation (VQF, reference defaults) of N×3 `gyr` (rad/s) and `acc` (m/s^2)
/// sampled every `sample_period_s`; returns N×4 quaternions w, x, y, z.
#[pyfunction]
fn orient(
    py: Python<'_>,
    gyr: PyReadonlyArray2<'_, f64>,
    acc: PyReadonlyArray2<'_, f64>,
    sample_period_s: f64,
) -> PyResult<Py<PyArray2<f64>>> {
    let gyr = rows3(&gyr, "gyr")?;
    let acc = rows3(&acc, "acc")?;
    let quats = uip_fusion::orientation::orient_batch(&gyr, &acc, sample_period_s)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let n = quats.len();
    let flat: Vec<f64> = quats.into_iter().flatten().collect();
    let arr = Array2::from_shape_vec((n, 4), flat).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py).unbind())
}

fn rows3(a: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Vec<[f64; 3]>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!("{name} must be N×3, got N×{}", v.ncols())));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// The host fusion pipeline (the browser's, same code): packets in, 60 Hz frames out.
///
/// `Pipeline(body_height_m=1.75, model_rate_hz=60.0, max_wait_s=0.1)`; `push(bytes,
/// host_time_s)` per notification, `poll(host_time_s)`, `take_frames()` -> dict of
/// arrays, `calibrate(step, t0, t1)` raises ValueError with the reason,
/// `stats(host_time_s)` -> dict.
#[pyclass(unsendable)]
struct Pipeline {
    inner: uip_fusion::pipeline::Pipeline,
    frames: Vec<uip_fusion::pipeline::Frame>,
}

#[pymethods]
impl Pipeline {
    #[new]
    /// `distance_filter`: "pairs" (one EKF per pair) or "body" (one EKF over the whole
    /// body, `PipelineConfig::body_filter`).
    #[pyo3(signature = (body_height_m=1.75, model_rate_hz=60.0, max_wait_s=0.1, distance_filter="pairs"))]
    fn new(body_height_m: f64, model_rate_hz: f64, max_wait_s: f64, distance_filter: &str) -> PyResult<Self> {
        let body_filter = match distance_filter {
            "pairs" => None,
            "body" => Some(uip_fusion::body_ekf::BodyEkfConfig::default()),
            other => return Err(PyValueError::new_err(format!("distance_filter {other:?}: expected \"pairs\" or \"body\""))),
        };
        let config = uip_fusion::pipeline::PipelineConfig {
            body_height_m,
            model_rate_hz,
            max_wait_s,
            body_filter,
            ..Default::default()
        };
        let inner = uip_fusion::pipeline::Pipeline::new(config).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Pipeline { inner, frames: Vec::new() })
    }

    /// Ingests one notification; returns the decode error code of a malformed packet
    /// in it, or None (malformed packets are also counted in `stats`).
    fn push(&mut self, data: &[u8], host_time_s: f64) -> Option<&'static str> {
        self.inner.push_bytes(data, host_time_s).map(|e| e.code())
    }

    /// Emits frames due by `host_time_s`; returns how many are waiting.
    fn poll(&mut self, host_time_s: f64) -> usize {
        self.inner.poll(host_time_s);
        self.frames.extend(self.inner.take_frames());
        self.frames.len()
    }

    /// Frames emitted so far, one array per field of `uip_fusion::layout::FRAME_FIELDS`
    /// (the names and shapes of `layout()["frame"]`): float64 `(N, *shape)`, except
    /// `model_input` float32 (the model's dtype) and the per-sensor flags (`node_stale`,
    /// `node_heading_lost`) bool. Clears them.
    fn take_frames<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        use numpy::ndarray::{ArrayD, Axis, IxDyn};
        use uip_fusion::layout::{frame_values, FRAME_FIELDS, FRAME_STRIDE};
        let frames = std::mem::take(&mut self.frames);
        let n = frames.len();
        let normaliser = self.inner.distance_normaliser_m();
        let flat: Vec<f64> = frames.iter().flat_map(|f| frame_values(f, normaliser)).collect();
        let all = Array2::from_shape_vec((n, FRAME_STRIDE), flat).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = pyo3::types::PyDict::new(py);
        let mut at = 0;
        for f in FRAME_FIELDS {
            let mut shape = vec![n];
            shape.extend_from_slice(f.shape);
            let cols = all.slice_axis(Axis(1), (at..at + f.len).into());
            let values = ArrayD::from_shape_vec(IxDyn(&shape), cols.iter().copied().collect())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            match f.name {
                "model_input" => d.set_item(f.name, values.mapv(|v| v as f32).into_pyarray(py))?,
                "node_stale" | "node_heading_lost" => d.set_item(f.name, values.mapv(|v| v != 0.0).into_pyarray(py))?,
                _ => d.set_item(f.name, values.into_pyarray(py))?,
            }
            at += f.len;
        }
        Ok(d)
    }

    /// Runs a calibration step ("still", "tpose", "heading") on the samples between
    /// the host times; raises ValueError saying what to do when the step is rejected.
    fn calibrate(&mut self, step: &str, t0_s: f64, t1_s: f64) -> PyResult<()> {
        let s = uip_fusion::pipeline::CalibrationStep::from_name(step)
            .ok_or_else(|| PyValueError::new_err(format!("unknown calibration step {step:?}")))?;
        self.inner.calibrate(s, t0_s, t1_s).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Node and pair health (same keys as the browser's status panel).
    fn stats(&self, py: Python<'_>, host_time_s: f64) -> PyResult<Py<PyAny>> {
        let text = uip_fusion::report::stats_json(&self.inner.stats(host_time_s));
        Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
    }

    /// What every distance of `model_input` is divided by, m: the T-pose head–pelvis mount
    /// distance of the canonical body at `body_height_m`. Training divides its position
    /// targets by the same value, so inputs and targets share one unit.
    #[getter]
    fn distance_normaliser_m(&self) -> f64 {
        self.inner.distance_normaliser_m()
    }
}

/// A clip on the canonical body at 60 Hz (from `import_bvh`, `import_asf_amc`,
/// `import_smpl`). `local_rotations_wxyz` (N, 24, 4), `root_translation_m` (N, 3).
#[pyclass(frozen)]
struct Motion {
    inner: uip_motion::Motion,
}

fn motion_err(e: uip_motion::MotionError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

#[pymethods]
impl Motion {
    /// Frames (60 Hz).
    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames()
    }

    /// Where the clip came from.
    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }

    /// Recognised source skeleton.
    #[getter]
    fn skeleton(&self) -> String {
        self.inner.info.skeleton.label().to_string()
    }

    /// Local joint rotations, w x y z, (N, 24, 4).
    #[getter]
    fn local_rotations_wxyz<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let flat: Vec<f64> = self.inner.local_rotations.iter().flat_map(|f| f.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect::<Vec<_>>()).collect();
        numpy::ndarray::Array3::from_shape_vec((self.inner.frames(), 24, 4), flat)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Pelvis joint position, world (y up, floor at 0), (N, 3).
    #[getter]
    fn root_translation_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.inner.root_translation.iter().flat_map(|t| t.to_array()).collect();
        Array2::from_shape_vec((self.inner.frames(), 3), flat)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Mirror image (left/right swapped).
    fn mirrored(&self) -> Motion {
        Motion { inner: self.inner.mirrored() }
    }

    /// Played backwards (frame k becomes frame N-1-k).
    fn time_reversed(&self) -> Motion {
        Motion { inner: self.inner.time_reversed() }
    }

    /// Played `speed` times faster, resampled to 60 Hz.
    fn time_scaled(&self, speed: f64) -> PyResult<Motion> {
        if !(speed.is_finite() && (0.1..=10.0).contains(&speed)) {
            return Err(PyValueError::new_err(format!("speed {speed} outside 0.1..10")));
        }
        Ok(Motion { inner: self.inner.time_scaled(speed) })
    }

    /// Frames `start..stop` as a new clip.
    fn slice(&self, start: usize, stop: usize) -> PyResult<Motion> {
        let n = self.inner.frames();
        if start >= stop || stop > n {
            return Err(PyValueError::new_err(format!("slice {start}..{stop} outside 0..{n}")));
        }
        let mut inner = self.inner.clone();
        inner.local_rotations = inner.local_rotations[start..stop].to_vec();
        inner.root_translation = inner.root_translation[start..stop].to_vec();
        Ok(Motion { inner })
    }
}

/// Imports a BVH text onto the canonical body: a known skeleton or a rig named by the
/// Mixamo, Unity, Unreal or Blender/Rigify conventions, or any rig with `joint_map` (the
/// JSON text of a `uip_motion::JointMap`: canonical joint name -> source joint name).
#[pyfunction]
#[pyo3(signature = (text, source, joint_map=None))]
fn import_bvh(text: &str, source: &str, joint_map: Option<&str>) -> PyResult<Motion> {
    let map = joint_map.map(|j| uip_motion::JointMap::from_json(j, &format!("{source} (joint map)"))).transpose().map_err(motion_err)?;
    uip_motion::import_bvh_mapped(text, source, map.as_ref()).map(|inner| Motion { inner }).map_err(motion_err)
}

/// Imports a CMU ASF skeleton + AMC motion (120 fps unless given).
#[pyfunction]
#[pyo3(signature = (asf, asf_source, amc, amc_source, fps=uip_motion::CMU_AMC_FPS))]
fn import_asf_amc(asf: &str, asf_source: &str, amc: &str, amc_source: &str, fps: f64) -> PyResult<Motion> {
    uip_motion::import_asf_amc(asf, asf_source, amc, amc_source, fps).map(|inner| Motion { inner }).map_err(motion_err)
}

/// Imports AMASS-style SMPL parameters: `poses` (N, >=72) axis-angle, `trans` (N, 3),
/// `fps`; `z_up` for AMASS's z-up files; `leg_length_m` of the subject if known.
#[pyfunction]
#[pyo3(signature = (poses, trans, fps, source, z_up=true, leg_length_m=None))]
fn import_smpl(
    poses: PyReadonlyArray2<'_, f64>,
    trans: PyReadonlyArray2<'_, f64>,
    fps: f64,
    source: &str,
    z_up: bool,
    leg_length_m: Option<f64>,
) -> PyResult<Motion> {
    let p = poses.as_array();
    let t = trans.as_array();
    if t.ncols() != 3 || p.nrows() != t.nrows() {
        return Err(PyValueError::new_err(format!("{source}: poses {:?} and trans {:?} do not match", p.shape(), t.shape())));
    }
    let poses_flat: Vec<f64> = p.iter().copied().collect();
    let trans_flat: Vec<f64> = t.iter().copied().collect();
    let params = uip_motion::SmplParams {
        poses: &poses_flat,
        stride: p.ncols(),
        trans: &trans_flat,
        fps,
        up: if z_up { uip_motion::UpAxis::Z } else { uip_motion::UpAxis::Y },
        leg_length_m,
    };
    let body = uip_body::Body::canonical().map_err(|e| PyValueError::new_err(e.to_string()))?;
    uip_motion::import_smpl(&params, &body, source).map(|inner| Motion { inner }).map_err(motion_err)
}

fn body_at(height_m: f64) -> PyResult<uip_body::Body> {
    uip_body::Body::canonical()
        .and_then(|b| b.scaled_to_height(height_m))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Forward kinematics of a motion on the canonical body scaled to `height_m`: joint
/// positions (N, 24, 3), global joint rotations w x y z (N, 24, 4), sensor mount
/// positions (N, 6, 3) and sensor-to-world rotations (N, 6, 4), nominal mounts.
#[pyfunction]
fn forward_kinematics<'py>(py: Python<'py>, motion: &Motion, height_m: f64) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use numpy::ndarray::Array3;
    let body = body_at(height_m)?;
    let n = motion.inner.frames();
    let (mut jp, mut jr, mut sp, mut sr) = (Vec::with_capacity(n * 72), Vec::with_capacity(n * 96), Vec::with_capacity(n * 18), Vec::with_capacity(n * 24));
    for k in 0..n {
        let pose = motion.inner.pose(k).ok_or_else(|| PyValueError::new_err("frame out of range"))?;
        let g = body.forward_kinematics(&pose);
        for j in 0..24 {
            jp.extend(g.positions_m[j].to_array());
            let q = g.rotations[j];
            jr.extend([q.w, q.x, q.y, q.z]);
        }
        for s in body.sensor_poses(&g) {
            sp.extend(s.position_m.to_array());
            let q = s.sensor_to_world;
            sr.extend([q.w, q.x, q.y, q.z]);
        }
    }
    let err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
    let d = pyo3::types::PyDict::new(py);
    d.set_item("joint_pos_world", Array3::from_shape_vec((n, 24, 3), jp).map_err(err)?.into_pyarray(py))?;
    d.set_item("joint_rot_world_wxyz", Array3::from_shape_vec((n, 24, 4), jr).map_err(err)?.into_pyarray(py))?;
    d.set_item("sensor_pos_world", Array3::from_shape_vec((n, 6, 3), sp).map_err(err)?.into_pyarray(py))?;
    d.set_item("sensor_rot_world_wxyz", Array3::from_shape_vec((n, 6, 4), sr).map_err(err)?.into_pyarray(py))?;
    Ok(d)
}

/// Simulates what six real nodes would emit for `motion` worn by a person of
/// `height_m`: returns a dict with `notifications` (list of (host_time_s, bytes)),
/// `prefix_s` (calibration prefix length: still T-pose, then blend), `still_s`, and
/// truth per 60 Hz frame: `time_s` (F,), `clip_frame` (F,) (-1 in the prefix),
/// `distance_m` (F, 15), `occluded_fraction` (F, 15), `sensor_pos_world` (F, 6, 3),
/// `free_acc_world` (F, 6, 3). `uwb`: "timestamps" (default) or "distances";
/// `noise_free` turns every error source off. `tpose_heading_rad`: the T-pose's heading
/// about +y; the pipeline's world is the motion's turned by minus it.
#[pyfunction]
#[pyo3(signature = (motion, height_m, seed, uwb="timestamps", noise_free=false, prefix=true, uwb_noise_scale=1.0, uwb_nlos_bias_per_fraction_m=0.0))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    motion: &Motion,
    height_m: f64,
    seed: u64,
    uwb: &str,
    noise_free: bool,
    prefix: bool,
    uwb_noise_scale: f64,
    uwb_nlos_bias_per_fraction_m: f64,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use numpy::ndarray::{Array1, Array3};
    let body = body_at(height_m)?;
    let mut config = if noise_free { uip_sim::SimConfig::noise_free() } else { uip_sim::SimConfig::default() };
    config.uwb_output = match uwb {
        "timestamps" => uip_sim::UwbOutput::Timestamps,
        "distances" => uip_sim::UwbOutput::Distances,
        other => return Err(PyValueError::new_err(format!("uwb must be timestamps or distances, not {other:?}"))),
    };
    if !(uwb_noise_scale.is_finite() && uwb_noise_scale >= 0.0) {
        return Err(PyValueError::new_err("uwb_noise_scale must be >= 0"));
    }
    // Eq. 11's σ0 / σ1 scaled, as in the paper's Fig. 9 robustness sweep.
    config.uwb_sigma_los_m *= uwb_noise_scale;
    config.uwb_sigma_nlos_m *= uwb_noise_scale;
    // The NLOS-bias variant (a robustness row): Eq. 11 itself is zero-mean.
    if !(uwb_nlos_bias_per_fraction_m.is_finite() && uwb_nlos_bias_per_fraction_m >= 0.0) {
        return Err(PyValueError::new_err("uwb_nlos_bias_per_fraction_m must be >= 0"));
    }
    if !noise_free {
        config.uwb_nlos_bias_per_fraction_m = uwb_nlos_bias_per_fraction_m;
    }
    if prefix && config.calibration_prefix.is_none() {
        config.calibration_prefix = Some(uip_sim::CalibrationPrefix::default());
    } else if !prefix {
        config.calibration_prefix = None;
    }
    let poses: Vec<uip_body::Pose> = (0..motion.inner.frames()).filter_map(|k| motion.inner.pose(k)).collect();
    // The simulation holds no Python objects: release the GIL for it.
    let sim = py
        .detach(|| uip_sim::simulate(&body, &poses, motion.inner.fps as f64, &config, seed))
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", motion.inner.source)))?;
    let t = &sim.truth;
    let n = t.frames.len();
    let err = |e: numpy::ndarray::ShapeError| PyValueError::new_err(e.to_string());
    let d = pyo3::types::PyDict::new(py);
    let notes = pyo3::types::PyList::empty(py);
    for note in &sim.notifications {
        notes.append((note.host_time_s, pyo3::types::PyBytes::new(py, &note.bytes)))?;
    }
    let links = pyo3::types::PyList::empty(py);
    for note in &sim.notifications {
        links.append(if matches!(config.transport, uip_sim::Transport::Gateway { .. }) { 255u8 } else { note.link as u8 })?;
    }
    d.set_item("notifications", notes)?;
    d.set_item("links", links)?;
    d.set_item("prefix_s", t.prefix.duration_s)?;
    d.set_item("still_s", t.prefix.still_s)?;
    d.set_item("tpose_heading_rad", t.prefix.heading_rad)?;
    d.set_item("time_s", Array1::from_iter(t.frames.iter().map(|f| f.time_s)).into_pyarray(py))?;
    d.set_item("clip_frame", Array1::from_iter(t.frames.iter().map(|f| f.clip_frame.map_or(-1i64, |c| c as i64))).into_pyarray(py))?;
    let pairs = |g: &dyn Fn(&uip_sim::FrameTruth) -> [f64; 15]| Array2::from_shape_vec((n, 15), t.frames.iter().flat_map(g).collect::<Vec<f64>>());
    d.set_item("distance_m", pairs(&|f| f.distance_m).map_err(err)?.into_pyarray(py))?;
    d.set_item("occluded_fraction", pairs(&|f| f.occluded_fraction).map_err(err)?.into_pyarray(py))?;
    let vec6 = |g: &dyn Fn(&uip_sim::FrameTruth) -> [glam::DVec3; 6]| {
        Array3::from_shape_vec((n, 6, 3), t.frames.iter().flat_map(|f| g(f).into_iter().flat_map(|v| v.to_array())).collect::<Vec<f64>>())
    };
    d.set_item("sensor_pos_world", vec6(&|f| f.position_world_m).map_err(err)?.into_pyarray(py))?;
    d.set_item("free_acc_world", vec6(&|f| f.free_accel_world_mps2).map_err(err)?.into_pyarray(py))?;
    Ok(d)
}

#[pymodule]
fn uip_core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Pipeline>()?;
    m.add_class::<Motion>()?;
    m.add_function(wrap_pyfunction!(import_bvh, m)?)?;
    m.add_function(wrap_pyfunction!(import_asf_amc, m)?)?;
    m.add_function(wrap_pyfunction!(import_smpl, m)?)?;
    m.add_function(wrap_pyfunction!(forward_kinematics, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add("PROTOCOL_VERSION", uip_proto::VERSION)?;
    m.add("MODEL_INPUT_LEN", uip_fusion::features::MODEL_INPUT_LEN)?;
    m.add_function(wrap_pyfunction!(layout, m)?)?;
    m.add_function(wrap_pyfunction!(decode_packets, m)?)?;
    m.add_function(wrap_pyfunction!(encode_packets, m)?)?;
    m.add_function(wrap_pyfunction!(encode_raw_stream, m)?)?;
    m.add_function(wrap_pyfunction!(parse_raw_stream, m)?)?;
    m.add_function(wrap_pyfunction!(orient, m)?)?;
    Ok(())
}
