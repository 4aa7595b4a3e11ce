//! WebAssembly API of the UIP core, for the browser's pipeline worker.
//!
//! Thin by design: every function forwards to a core crate and turns its `Error` into a
//! JS `Error` whose message is the human text and whose `code` property is the stable
//! error code. Hot-path calls take and return typed arrays, batched, so there is no
//! per-sample JS<->wasm crossing.

use wasm_bindgen::prelude::*;

/// Protocol version spoken by this build (`uip_proto::VERSION`).
#[wasm_bindgen(js_name = protocolVersion)]
pub fn protocol_version() -> u8 {
    uip_proto::VERSION
}

/// Builds a JS `Error` with a `code` property.
pub(crate) fn js_error(code: &str, message: &str) -> JsValue {
    let err = js_sys_error(message);
    let _ = js_set(&err, "code", &JsValue::from_str(code));
    err
}

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_name = Error)]
    fn js_sys_error(message: &str) -> JsValue;
    #[wasm_bindgen(js_namespace = Reflect, js_name = set, catch)]
    fn js_set_raw(target: &JsValue, key: &JsValue, value: &JsValue) -> Result<bool, JsValue>;
}

fn js_set(target: &JsValue, key: &str, value: &JsValue) -> Result<bool, JsValue> {
    js_set_raw(target, &JsValue::from_str(key), value)
}

/// Decodes every packet of one notification (or any buffer of concatenated packets)
/// into plain objects (`uip_proto::view::PacketView` shape: the same JSON as the
/// protocol test vectors). For inspection and tests; the pipeline ingests bytes
/// directly. Throws on the first malformed packet, with `code` = `DecodeError::code`
/// and `packetsBefore` = how many packets decoded before it.
#[wasm_bindgen(js_name = decodePackets)]
pub fn decode_packets(bytes: &[u8]) -> Result<JsValue, JsValue> {
    let (packets, err) = uip_proto::view::decode_all(bytes);
    if let Some(e) = err {
        let js = js_error(e.code(), &e.to_string());
        let _ = js_set(&js, "packetsBefore", &JsValue::from(packets.len() as u32));
        return Err(js);
    }
    let ser = serde_wasm_bindgen::Serializer::json_compatible();
    serde::Serialize::serialize(&packets, &ser).map_err(|e| js_error("internal", &e.to_string()))
}

/// Every flat layout as JSON (`uip_fusion::layout::layout_json`): `frame` (one frame
/// of [`Pipeline::take_frames`]), `model_input` and `pose`, each `{stride, fields:
/// [{name, offset, len, shape, unit, doc}]}`, plus `sensors`, `pairs` and `joints`. The
/// TypeScript layout module is generated from it at build time.
#[wasm_bindgen(js_name = layoutJson)]
pub fn layout_json() -> String {
    uip_fusion::layout::layout_json()
}

/// The host fusion pipeline for the browser worker.
#[wasm_bindgen]
pub struct Pipeline {
    inner: uip_fusion::pipeline::Pipeline,
    out: Vec<f32>,
}

#[derive(serde::Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
struct PipelineConfigJson {
    model_rate_hz: Option<f64>,
    body_height_m: Option<f64>,
    max_wait_ms: Option<f64>,
    distance_filter: Option<DistanceFilterJson>,
}

/// Which filter fuses the ranges: the one the pose model was trained with (its sidecar's
/// `distance_filter`).
#[derive(serde::Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum DistanceFilterJson {
    /// One EKF per pair.
    Pairs,
    /// One EKF over the whole body (`PipelineConfig::body_filter`).
    Body,
}

#[wasm_bindgen]
impl Pipeline {
    /// `config_json`: `{"model_rate_hz": 60, "body_height_m": 1.75, "max_wait_ms": 100,
    /// "distance_filter": "pairs"}` (or `"body"`), every key optional. Throws on unknown keys
    /// or invalid values.
    #[wasm_bindgen(constructor)]
    pub fn new(config_json: &str) -> Result<Pipeline, JsValue> {
        let parsed: PipelineConfigJson = if config_json.trim().is_empty() {
            PipelineConfigJson::default()
        } else {
            serde_json::from_str(config_json).map_err(|e| js_error("config", &e.to_string()))?
        };
        let mut config = uip_fusion::pipeline::PipelineConfig::default();
        if let Some(v) = parsed.model_rate_hz {
            config.model_rate_hz = v;
        }
        if let Some(v) = parsed.body_height_m {
            config.body_height_m = v;
        }
        if let Some(v) = parsed.max_wait_ms {
            config.max_wait_s = v / 1000.0;
        }
        if let Some(DistanceFilterJson::Body) = parsed.distance_filter {
            config.body_filter = Some(uip_fusion::body_ekf::BodyEkfConfig::default());
        }
        let inner = uip_fusion::pipeline::Pipeline::new(config).map_err(|e| js_error("config", &e.to_string()))?;
        Ok(Pipeline { inner, out: Vec::new() })
    }

    /// Ingests one BLE notification received at `host_time_ms`. Never throws on bad
    /// data: malformed packets are counted in the stats by error code.
    pub fn push(&mut self, bytes: &[u8], host_time_ms: f64) {
        self.inner.push_bytes(bytes, host_time_ms / 1000.0);
    }

    /// Ingests many notifications at once: `bytes` concatenated, `lengths[i]` bytes
    /// each, received at `host_times_ms[i]` (replay and re-processing).
    #[wasm_bindgen(js_name = pushMany)]
    pub fn push_many(&mut self, bytes: &[u8], lengths: &[u32], host_times_ms: &[f64]) -> Result<(), JsValue> {
        if lengths.len() != host_times_ms.len() {
            return Err(js_error("arguments", "lengths and host_times_ms differ in length"));
        }
        let mut at = 0usize;
        for (&len, &t) in lengths.iter().zip(host_times_ms) {
            let end = at.checked_add(len as usize).filter(|&e| e <= bytes.len());
            let Some(end) = end else {
                return Err(js_error("arguments", "lengths exceed the byte buffer"));
            };
            self.inner.push_bytes(&bytes[at..end], t / 1000.0);
            self.inner.poll(t / 1000.0);
            self.collect();
            at = end;
        }
        Ok(())
    }

    /// Emits frames due by `host_time_ms`; returns how many frames are waiting in
    /// [`Pipeline::take_frames`].
    pub fn poll(&mut self, host_time_ms: f64) -> usize {
        self.inner.poll(host_time_ms / 1000.0);
        self.collect();
        self.out.len() / uip_fusion::layout::FRAME_STRIDE
    }

    fn collect(&mut self) {
        let normaliser = self.inner.distance_normaliser_m();
        for f in self.inner.take_frames() {
            // f32 for the worker: time loses sub-ms precision over hours, which only
            // ordering and plots see; the pipeline keeps its clock in f64.
            self.out.extend(uip_fusion::layout::frame_values(&f, normaliser).map(|v| v as f32));
        }
    }

    /// The frames emitted so far, concatenated (`layoutJson().frame.stride` floats each);
    /// clears them.
    #[wasm_bindgen(js_name = takeFrames)]
    pub fn take_frames(&mut self) -> Vec<f32> {
        std::mem::take(&mut self.out)
    }

    /// Node and pair health as JSON (shape: `uip_fusion::report::stats_json`).
    #[wasm_bindgen(js_name = statsJson)]
    pub fn stats_json(&self, host_time_ms: f64) -> String {
        uip_fusion::report::stats_json(&self.inner.stats(host_time_ms / 1000.0))
    }

    /// Runs a calibration step (`still`, `tpose`, `heading`) on the samples between the
    /// two host times. Returns JSON `{"ok": true, "step": ..}` or `{"ok": false, "step":
    /// .., "reason": "<what to do>"}`.
    pub fn calibrate(&mut self, step: &str, start_ms: f64, end_ms: f64) -> String {
        use uip_fusion::pipeline::CalibrationStep;
        let Some(s) = CalibrationStep::from_name(step) else {
            return serde_json::json!({"ok": false, "step": step, "reason": format!("unknown step {step:?}")}).to_string();
        };
        match self.inner.calibrate(s, start_ms / 1000.0, end_ms / 1000.0) {
            Ok(()) => serde_json::json!({"ok": true, "step": s.name()}).to_string(),
            Err(e) => serde_json::json!({"ok": false, "step": s.name(), "reason": e.to_string()}).to_string(),
        }
    }
}

/// The benchmark workload (`uip bench`'s), for timing the wasm build from JS: returns
/// `[bytes, lengths, hostTimesMs]` ready for [`Pipeline::push_many`].
#[wasm_bindgen(js_name = benchWorkload)]
pub fn bench_workload(seconds: f64) -> js_sys_array::Workload {
    let w = uip_fusion::bench::workload(seconds);
    js_sys_array::Workload::from(w)
}

/// Runs the benchmark over a workload with the distance filter `"pairs"` or `"body"` and
/// returns the number of frames (timed by the caller).
#[wasm_bindgen(js_name = benchRun)]
pub fn bench_run(workload: &js_sys_array::Workload, distance_filter: &str) -> Result<usize, JsError> {
    let body_filter = match distance_filter {
        "pairs" => None,
        "body" => Some(uip_fusion::body_ekf::BodyEkfConfig::default()),
        other => return Err(JsError::new(&format!("distance filter {other:?}: expected \"pairs\" or \"body\""))),
    };
    let config = uip_fusion::pipeline::PipelineConfig { body_filter, ..Default::default() };
    Ok(uip_fusion::bench::run(&workload.items, config))
}

mod js_sys_array {
    use wasm_bindgen::prelude::*;

    /// An opaque workload kept on the wasm side (so timing excludes JS copies).
    #[wasm_bindgen]
    pub struct Workload {
        pub(crate) items: Vec<uip_fusion::bench::Notification>,
    }

    #[wasm_bindgen]
    impl Workload {
        /// Number of notifications.
        #[wasm_bindgen(getter)]
        pub fn length(&self) -> usize {
            self.items.len()
        }

        /// All notification bytes concatenated (for `Pipeline.pushMany`).
        pub fn bytes(&self) -> Vec<u8> {
            self.items.iter().flat_map(|(_, b)| b.iter().copied()).collect()
        }

        /// Byte length of each notification.
        pub fn lengths(&self) -> Vec<u32> {
            self.items.iter().map(|(_, b)| b.len() as u32).collect()
        }

        /// Host receive time of each notification, ms.
        #[wasm_bindgen(js_name = hostTimesMs)]
        pub fn host_times_ms(&self) -> Vec<f64> {
            self.items.iter().map(|(t, _)| t * 1000.0).collect()
        }
    }

    impl From<Vec<uip_fusion::bench::Notification>> for Workload {
        fn from(items: Vec<uip_fusion::bench::Notification>) -> Self {
            Workload { items }
        }
    }
}

/// Encodes packets given as plain objects (the `decodePackets` shape) into one
/// notification's bytes: the Rust encoder, for tools and tests that build packets in JS.
#[wasm_bindgen(js_name = encodePackets)]
pub fn encode_packets(packets: JsValue) -> Result<Vec<u8>, JsValue> {
    let views: Vec<uip_proto::view::PacketView> =
        serde_wasm_bindgen::from_value(packets).map_err(|e| js_error("invalid", &e.to_string()))?;
    let mut out = Vec::new();
    for v in &views {
        out.extend(uip_proto::view::encode_view(v).map_err(|e| js_error("invalid", &e.to_string()))?);
    }
    Ok(out)
}

/// A parsed raw stream as four parallel arrays (one JS crossing per array, not per
/// record): the notifications' bytes concatenated, each one's length, arrival time (µs
/// after the recording started) and link (node id, 255 = gateway or unknown). Each getter
/// hands its array over once (moved, not copied: the wasm heap never shrinks, so the
/// reader must not hold a second copy of a big stream).
#[wasm_bindgen]
pub struct RawStreamRecords {
    length: usize,
    bytes: Vec<u8>,
    lengths: Vec<u32>,
    times_us: Vec<f64>,
    links: Vec<u8>,
}

#[wasm_bindgen]
impl RawStreamRecords {
    /// Number of notifications.
    #[wasm_bindgen(getter)]
    pub fn length(&self) -> usize {
        self.length
    }
    pub fn bytes(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.bytes)
    }
    pub fn lengths(&mut self) -> Vec<u32> {
        std::mem::take(&mut self.lengths)
    }
    #[wasm_bindgen(js_name = timesUs)]
    pub fn times_us(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.times_us)
    }
    pub fn links(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.links)
    }
}

/// Largest raw stream `parseRawStream` takes, bytes (`uip_proto::raw_stream::MAX_FILE_BYTES`),
/// so the worker can refuse a bigger one before copying it into wasm memory.
#[wasm_bindgen(js_name = rawStreamMaxBytes)]
pub fn raw_stream_max_bytes() -> usize {
    uip_proto::raw_stream::MAX_FILE_BYTES
}

/// Reads a raw stream file (`uip_proto::raw_stream::parse_packed`). Throws an `Error`
/// with `code` = `"raw_stream"` naming what is wrong and where; `allow_truncated` stops at
/// the last whole record instead of failing on a cut-short tail; more than
/// `max_records` notifications (when given) is an error.
#[wasm_bindgen(js_name = parseRawStream)]
pub fn parse_raw_stream(file: &[u8], allow_truncated: bool, max_records: Option<u32>) -> Result<RawStreamRecords, JsValue> {
    let max = max_records.map_or(usize::MAX, |m| m as usize);
    let p = uip_proto::raw_stream::parse_packed(file, allow_truncated, max).map_err(|e| js_error("raw_stream", &e.to_string()))?;
    let times_us = p.times_us.iter().map(|&t| t as f64).collect();
    drop(p.times_us);
    Ok(RawStreamRecords { length: p.lengths.len(), bytes: p.bytes, lengths: p.lengths, times_us, links: p.links })
}

/// Writes a raw stream file (`uip_proto::raw_stream::encode`) from the same four arrays
/// `parseRawStream` gives. Times are rounded to whole µs. Throws (`code` =
/// `"raw_stream"`) on times going back, a gap over 71 minutes or an empty or oversized
/// notification; (`"arguments"`) when the arrays disagree.
#[wasm_bindgen(js_name = encodeRawStream)]
pub fn encode_raw_stream(bytes: &[u8], lengths: &[u32], times_us: &[f64], links: &[u8]) -> Result<Vec<u8>, JsValue> {
    if lengths.len() != times_us.len() || lengths.len() != links.len() {
        return Err(js_error("arguments", "lengths, times_us and links differ in length"));
    }
    let mut records = Vec::with_capacity(lengths.len());
    let mut at = 0usize;
    for i in 0..lengths.len() {
        let end = at.checked_add(lengths[i] as usize).filter(|&e| e <= bytes.len());
        let Some(end) = end else {
            return Err(js_error("arguments", "lengths exceed the byte buffer"));
        };
        let t = times_us[i];
        if !(t.is_finite() && t >= 0.0) {
            return Err(js_error("raw_stream", &format!("raw stream: record {i} has time {t} µs")));
        }
        records.push(uip_proto::raw_stream::RawRecord { time_us: t.round() as u64, link: links[i], bytes: bytes[at..end].to_vec() });
        at = end;
    }
    if at != bytes.len() {
        return Err(js_error("arguments", "byte buffer longer than the lengths say"));
    }
    uip_proto::raw_stream::encode(&records).map_err(|e| js_error("raw_stream", &e.to_string()))
}
