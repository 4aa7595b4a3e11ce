//! The fusion throughput benchmark, shared by `uip bench` (native) and the wasm build
//! (timed from JavaScript), so both measure exactly the same work.
//!
//! Workload: six nodes streaming 100 Hz IMU batches (4 samples per 40 ms round) and
//! 25 Hz node-solved ranges for all 15 pairs, in gateway frames, for a moving body
//! (each node on its own smooth rotation and a swaying distance). Running it exercises
//! the whole per-frame path: decoding, clock mapping, six VQF filters, interpolation,
//! the distance filter's predictions and range updates (15 pair EKFs or the body EKF, as
//! the config says), at 60 frames per simulated second.

use uip_proto::{
    encode, AccelRange, Body, Gateway, GyroRange, ImuBatch, ImuSample, LinkQuality, Packet, RangeEntry,
    SensorId, UwbDistances, MAX_PACKET_LEN,
};

use crate::pipeline::{Pipeline, PipelineConfig};

/// One notification of the workload: host receive time (s) and bytes.
pub type Notification = (f64, Vec<u8>);

/// Builds `seconds` of workload.
#[must_use]
pub fn workload(seconds: f64) -> Vec<Notification> {
    let rounds = (seconds / 0.04).ceil() as u32;
    let mut out = Vec::with_capacity(rounds as usize * 2);
    let mut seq = [0u16; 6];
    let mut gw_seq = 0u16;
    for r in 0..rounds {
        let mut inner: Vec<Vec<u8>> = Vec::new();
        for id in SensorId::ALL {
            let i = id.index();
            let t0_us = r * 40_000 + i as u32 * 17;
            let mut batch = ImuBatch::new(t0_us, AccelRange::G16, GyroRange::Dps2000);
            for k in 0..4u32 {
                let t = (r * 4 + k) as f64 * 0.01;
                let w = 1.0 + 0.3 * i as f64;
                // Physically consistent: each node turns about its vertical sensor z axis at
                // up to ±90 deg/s (gravity stays on z) while swaying ±0.3 m/s^2.
                let gyr = [(0.5 * w * t).sin() * 15.0, (0.3 * w * t).cos() * 10.0, (w * t).sin() * 1290.0];
                let acc = [(w * t).cos() * 60.0, (1.3 * w * t).sin() * 50.0, 2049.0 + (t * 3.0).sin() * 20.0];
                let _ = batch.push(ImuSample {
                    offset_10us: (k * 1000) as u16,
                    acc: acc.map(|v| v as i16),
                    gyr: gyr.map(|v| v as i16),
                });
            }
            inner.push(encode_vec(&Packet { node: id, seq: seq[i], body: Body::Imu(batch) }));
            let mut d = UwbDistances::new(r as u16);
            for peer in SensorId::ALL.into_iter().filter(|&p| p > id) {
                let base = 0.3 + 0.25 * (peer.index() - i) as f64;
                let dist = base + 0.05 * ((r as f64) * 0.1 + i as f64).sin();
                let _ = d.push(RangeEntry { peer, distance_mm: (dist * 1000.0) as u16, quality: LinkQuality(200) });
            }
            if !d.entries().is_empty() {
                inner.push(encode_vec(&Packet { node: id, seq: seq[i], body: Body::UwbDistances(d) }));
            }
            seq[i] = seq[i].wrapping_add(1);
        }
        // Split into gateway frames under the packet limit.
        let host_s = (r + 1) as f64 * 0.04 + 0.008;
        let mut chunk: Vec<u8> = Vec::new();
        let mut count = 0u8;
        for p in inner {
            if chunk.len() + p.len() + 16 > MAX_PACKET_LEN {
                out.push((host_s, gateway(r as u16, gw_seq, count, &chunk)));
                gw_seq = gw_seq.wrapping_add(1);
                chunk.clear();
                count = 0;
            }
            chunk.extend_from_slice(&p);
            count += 1;
        }
        if count > 0 {
            out.push((host_s, gateway(r as u16, gw_seq, count, &chunk)));
            gw_seq = gw_seq.wrapping_add(1);
        }
    }
    out
}

fn encode_vec(p: &Packet<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_PACKET_LEN];
    // Workload packets are built within limits; an encode failure is a bug here.
    let n = encode(p, &mut buf).unwrap_or_else(|e| panic!("bench workload packet: {e}"));
    buf.truncate(n);
    buf
}

fn gateway(round: u16, seq: u16, count: u8, inner: &[u8]) -> Vec<u8> {
    encode_vec(&Packet { node: SensorId::Pelvis, seq, body: Body::Gateway(Gateway::new(round, count, inner)) })
}

/// Runs a pipeline with `config` over the workload; returns the number of frames
/// produced (0 for a config the pipeline refuses).
#[must_use]
pub fn run(workload: &[Notification], config: PipelineConfig) -> usize {
    let Ok(mut pipeline) = Pipeline::new(config) else { return 0 };
    let mut frames = 0;
    for (t, bytes) in workload {
        pipeline.push_bytes(bytes, *t);
        pipeline.poll(*t);
        frames += pipeline.take_frames().len();
    }
    frames
}
