//! The pipeline end to end on wire-format packets: frame timing, lost / duplicated /
//! corrupt packets, a node that vanishes, calibration steps and their rejections.

use glam::{DQuat, DVec3};
use uip_fusion::frames::EARTH_TO_MODEL_WORLD;
use uip_fusion::pipeline::{CalibrationError, CalibrationStep, Frame, Pipeline, PipelineConfig};
use uip_proto::{
    encode, AccelRange, Body, GyroRange, ImuBatch, ImuSample, LinkQuality, Packet, RangeEntry, SensorId,
    UwbDistances, MAX_PACKET_LEN,
};

const G: f64 = 9.81;

fn encode_vec(p: &Packet<'_>) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_PACKET_LEN];
    let n = encode(p, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

/// A node held still at `sensor_to_earth`, with an optional angular rate (rad/s,
/// sensor frame) to make it "move" and a gyro bias.
#[derive(Clone, Copy)]
struct StillNode {
    sensor_to_earth: DQuat,
    gyr_rad_s: DVec3,
}

/// One 40 ms round of IMU batches (4 samples per node) starting at sample `k0`.
fn imu_round(nodes: &[StillNode; 6], round: u32, clock_offset_us: [u32; 6]) -> Vec<Vec<u8>> {
    let acc_lsb = AccelRange::G16.mps2_per_lsb();
    let gyr_lsb = GyroRange::Dps2000.rad_s_per_lsb();
    SensorId::ALL
        .iter()
        .map(|&id| {
            let n = nodes[id.index()];
            let t0 = clock_offset_us[id.index()].wrapping_add(round * 40_000);
            let mut b = ImuBatch::new(t0, AccelRange::G16, GyroRange::Dps2000);
            for k in 0..4u16 {
                // Specific force of a still sensor: gravity reaction, up in earth = +z.
                let f = n.sensor_to_earth.conjugate() * DVec3::new(0.0, 0.0, G);
                let g = n.gyr_rad_s;
                b.push(ImuSample {
                    offset_10us: k * 1000,
                    acc: [f.x, f.y, f.z].map(|v| (v / acc_lsb).round() as i16),
                    gyr: [g.x, g.y, g.z].map(|v| (v / gyr_lsb).round() as i16),
                })
                .unwrap();
            }
            encode_vec(&Packet { node: id, seq: round as u16, body: Body::Imu(b) })
        })
        .collect()
}

fn ranges(round: u32, distance_m: f64) -> Vec<Vec<u8>> {
    SensorId::ALL
        .iter()
        .filter_map(|&id| {
            let mut d = UwbDistances::new(round as u16);
            for peer in SensorId::ALL.into_iter().filter(|&p| p > id) {
                d.push(RangeEntry { peer, distance_mm: (distance_m * 1000.0) as u16, quality: LinkQuality(220) }).unwrap();
            }
            (!d.entries().is_empty()).then(|| encode_vec(&Packet { node: id, seq: round as u16, body: Body::UwbDistances(d) }))
        })
        .collect()
}

/// Sensor-to-earth orientation of a node whose segment is in the T-pose, given the
/// canonical mount and the node's own (arbitrary) 6D heading.
fn tpose_orientation(id: SensorId, own_heading_rad: f64) -> DQuat {
    let body = uip_body::Body::canonical().unwrap();
    let mount = body.mount(id).sensor_to_segment;
    // Segment = world identity: E2W · H · q · inv(M) = I  =>  q = inv(H) · inv(E2W) · M.
    let h = DQuat::from_rotation_z(own_heading_rad);
    (h.conjugate() * EARTH_TO_MODEL_WORLD.conjugate() * mount).normalize()
}

fn tpose_nodes() -> [StillNode; 6] {
    SensorId::ALL.map(|id| StillNode { sensor_to_earth: tpose_orientation(id, 0.7 * id.index() as f64 - 1.0), gyr_rad_s: DVec3::ZERO })
}

/// Streams `seconds` of the given nodes, one notification per node per round plus the
/// ranges, 8 ms link delay. `drop(round, node)` removes a node's IMU packet.
fn stream(p: &mut Pipeline, nodes: &[StillNode; 6], rounds: std::ops::Range<u32>, drop: impl Fn(u32, usize) -> bool) -> Vec<Frame> {
    let offsets = [1_000, 5_000_000, 77, 4_000_000_000, 123_456, 9_999];
    let mut frames = Vec::new();
    for r in rounds {
        let host = 100.0 + (r + 1) as f64 * 0.04 + 0.008;
        for (i, bytes) in imu_round(nodes, r, offsets).into_iter().enumerate() {
            if !drop(r, i) {
                p.push_bytes(&bytes, host);
            }
        }
        for bytes in ranges(r, 0.8) {
            p.push_bytes(&bytes, host);
        }
        p.poll(host);
        frames.extend(p.take_frames());
    }
    frames
}

#[test]
fn emits_frames_at_the_model_rate() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let frames = stream(&mut p, &tpose_nodes(), 0..250, |_, _| false).len(); // 10 s
    // 10 s at 60 Hz, minus the start-up and the final wait.
    assert!((590..=601).contains(&frames), "{frames} frames");
    let s = p.stats(110.0);
    for n in &s.nodes {
        assert_eq!(n.imu_packets, 250, "{:?}", n.id);
        assert_eq!(n.imu_lost, 0);
        let rate = n.imu_rate_hz.unwrap();
        assert!((rate - 100.0).abs() < 1.0, "{:?} rate {rate}", n.id);
    }
    for pair in &s.pairs {
        assert!(pair.counters.accepted > 200, "{:?}", pair);
        assert!((pair.distance_m.unwrap() - 0.8).abs() < 0.05, "{:?}", pair);
    }
}

#[test]
fn vanished_node_degrades_gracefully_and_recovers() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let head = SensorId::Head.index();
    // The head node is gone from 4 s to 6 s.
    let mut stale_frames = 0;
    let mut total = 0;
    for r in 0..250u32 {
        let host = 100.0 + (r + 1) as f64 * 0.04 + 0.008;
        let gone = (100..150).contains(&r);
        for (i, bytes) in imu_round(&tpose_nodes(), r, [0; 6]).into_iter().enumerate() {
            if !(gone && i == head) {
                p.push_bytes(&bytes, host);
            }
        }
        p.poll(host);
        for f in p.take_frames() {
            total += 1;
            if f.node_stale[head] {
                stale_frames += 1;
                assert!(f.node_stale.iter().filter(|&&s| s).count() == 1, "only the head is stale");
            }
            assert!(f.model_input(0.6).iter().all(|v| v.is_finite()) || f.distance_m.iter().any(|d| d.is_nan()));
        }
    }
    // Frames kept flowing through the outage: 10 s minus start-up.
    assert!(total >= 590, "{total} frames");
    // About 2 s of frames had the head held and flagged.
    assert!((100..=130).contains(&stale_frames), "{stale_frames} stale frames");
    assert_eq!(p.stats(110.0).nodes[head].imu_lost, 50);
}

#[test]
fn the_frame_clock_stops_when_every_node_is_gone() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let nodes = tpose_nodes();
    let before = stream(&mut p, &nodes, 0..100, |_, _| false); // 4 s of data, the last packet at host 104.008
    let last_data = before.last().unwrap().time_s;
    // Every node gone: 5 s of polls, no packets.
    let mut after = Vec::new();
    for k in 1..=500 {
        p.poll(104.008 + k as f64 * 0.01);
        after.extend(p.take_frames());
    }
    assert!(after.iter().all(|f| f.time_s <= 104.008), "no frame past the last data: {:?}", after.last().map(|f| f.time_s));
    assert!(after.len() <= 8, "{} frames made after the nodes vanished", after.len());
    // Data again: frames resume from it.
    let again = stream(&mut p, &nodes, 250..300, |_, _| false);
    assert!(again.len() > 100 && again[0].time_s > 109.0, "{} frames from {}", again.len(), again[0].time_s);
    assert!(last_data < again[0].time_s);
}

#[test]
fn a_host_clock_jump_is_skipped_not_filled() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let nodes = tpose_nodes();
    let before = stream(&mut p, &nodes, 0..100, |_, _| false).len();
    // The host clock jumps ahead an hour (a laptop waking) while the nodes keep sending:
    // their samples now arrive an hour later on the host line.
    let mut frames = 0;
    for r in 100..200u32 {
        let host = 3600.0 + 100.0 + (r + 1) as f64 * 0.04 + 0.008;
        for bytes in imu_round(&nodes, r, [1_000, 5_000_000, 77, 4_000_000_000, 123_456, 9_999]) {
            p.push_bytes(&bytes, host);
        }
        frames += p.poll(host);
        p.take_frames();
    }
    // Without skipping, the first poll after the jump alone would emit 216,000 frames.
    assert!(frames < 2 * 60 * 4 + 200, "{frames} frames over 4 s after the jump ({before} before)");
    assert!(p.stats(3704.0).dropped.frames_skipped > 200_000, "{:?}", p.stats(3704.0).dropped);
}

#[test]
fn corrupt_duplicate_and_reordered_packets_are_counted() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let nodes = tpose_nodes();
    let a = imu_round(&nodes, 0, [0; 6]);
    let b = imu_round(&nodes, 1, [0; 6]);
    let c = imu_round(&nodes, 2, [0; 6]);
    p.push_bytes(&a[0], 1.0);
    p.push_bytes(&c[0], 1.1); // b missing for now
    p.push_bytes(&b[0], 1.12); // late
    p.push_bytes(&c[0], 1.13); // duplicate
    let mut bad = c[1].clone();
    bad[20] ^= 0x10;
    assert_eq!(p.push_bytes(&bad, 1.14).map(|e| e.code()), Some("bad_crc"));
    assert_eq!(p.push_bytes(&c[1][..10], 1.15).map(|e| e.code()), Some("truncated"));
    p.push_bytes(&[], 1.16);
    p.push_bytes(&[0xff; 40], 1.17);
    let s = p.stats(1.2);
    let lw = &s.nodes[0];
    assert_eq!((lw.imu_packets, lw.imu_lost, lw.reordered, lw.duplicates), (3, 0, 1, 1));
    let errors: std::collections::HashMap<_, _> = s.decode_errors.iter().cloned().collect();
    assert_eq!(errors.get("bad_crc"), Some(&1));
    assert_eq!(errors.get("truncated"), Some(&1));
    assert_eq!(errors.get("bad_magic"), Some(&1));
    // NaN host time is ignored, not propagated.
    p.push_bytes(&c[2], f64::NAN);
    p.poll(f64::NAN);
}

#[test]
fn calibration_steps_accept_good_input_and_reject_bad_with_reasons() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut nodes = tpose_nodes();
    // Give the right wrist a 1.5 deg/s gyro bias: the still step must measure it.
    nodes[1].gyr_rad_s = DVec3::new(0.0, 1.5f64.to_radians(), 0.0);
    stream(&mut p, &nodes, 0..100, |_, _| false); // 4 s
    let (t0, t1) = (100.0 + 1.0, 100.0 + 3.5);
    p.calibrate(CalibrationStep::Still, t0, t1).unwrap();
    let bias = p.calibration(SensorId::RightWrist).offsets.gyr_bias_rad_s;
    assert!((bias.y.to_degrees() - 1.5).abs() < 0.1, "bias {bias}");

    // T-pose with each node's own heading: after the step every segment reads the
    // world T-pose (identity), whatever the node's heading was.
    stream(&mut p, &nodes, 100..200, |_, _| false);
    p.calibrate(CalibrationStep::TPose, 100.0 + 5.0, 100.0 + 7.5).unwrap();
    let frames = stream(&mut p, &nodes, 200..220, |_, _| false);
    let f = frames.last().expect("frames");
    for (i, q) in f.ori_world.iter().enumerate() {
        assert!(q.angle_between(DQuat::IDENTITY).to_degrees() < 1.0, "sensor {i}: {q}");
    }

    // A T-pose with the left arm hanging down is rejected, naming the node.
    let mut fresh = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut arm_down = tpose_nodes();
    let body = uip_body::Body::canonical().unwrap();
    let mount = body.mount(uip_proto::SensorId::LeftWrist).sensor_to_segment;
    // Forearm rotated 80 deg about the world z axis (arm down at the side).
    let seg = DQuat::from_rotation_z(-80f64.to_radians());
    arm_down[0].sensor_to_earth = (EARTH_TO_MODEL_WORLD.conjugate() * seg * mount).normalize();
    stream(&mut fresh, &arm_down, 0..100, |_, _| false);
    match fresh.calibrate(CalibrationStep::TPose, 101.0, 103.5) {
        Err(CalibrationError::NotInTPose { node, off_by_deg }) => {
            assert_eq!(node, SensorId::LeftWrist);
            assert!(off_by_deg > 60.0, "{off_by_deg}");
        }
        other => panic!("expected NotInTPose, got {other:?}"),
    }

    // Moving during a step is rejected with the node named.
    let mut moving = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut wobbly = tpose_nodes();
    wobbly[3].gyr_rad_s = DVec3::new(0.0, 0.0, 0.0);
    stream(&mut moving, &wobbly, 0..50, |_, _| false);
    wobbly[3].gyr_rad_s = DVec3::new(0.8, 0.0, 0.0); // right knee turning at 46 deg/s
    stream(&mut moving, &wobbly, 50..100, |_, _| false);
    match moving.calibrate(CalibrationStep::Still, 102.5, 103.9) {
        Err(CalibrationError::Moved { node, .. }) => assert_eq!(node, SensorId::RightKnee),
        other => panic!("expected Moved, got {other:?}"),
    }
    // And a window with no data names the missing node.
    match moving.calibrate(CalibrationStep::Still, 500.0, 502.0) {
        Err(CalibrationError::NoData(_)) => {}
        other => panic!("expected NoData, got {other:?}"),
    }
}

#[test]
fn a_lost_imu_batch_is_bridged_not_skipped() {
    // The left wrist turns steadily at 100 deg/s about the vertical (gravity stays put
    // in its frame, so the samples are consistent). Losing one 40 ms batch must not cost
    // the 4 deg turned meanwhile.
    let mut nodes = tpose_nodes();
    let up_in_sensor = nodes[0].sensor_to_earth.conjugate() * DVec3::Z;
    nodes[0].gyr_rad_s = up_in_sensor * 100f64.to_radians();
    let run = |drop_round: Option<u32>| {
        let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
        let frames = stream(&mut p, &nodes, 0..60, |r, i| i == 0 && Some(r) == drop_round);
        (frames.last().unwrap().ori_world[0], p.stats(103.0).nodes[0].clone())
    };
    let (complete, _) = run(None);
    let (bridged, stats) = run(Some(30));
    assert_eq!(stats.imu_lost, 1);
    assert_eq!(stats.imu_bridged, 4);
    let err = complete.angle_between(bridged).to_degrees();
    assert!(err < 0.05, "orientation after a bridged gap differs by {err} deg");
}
