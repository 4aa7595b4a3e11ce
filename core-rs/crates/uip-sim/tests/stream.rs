//! The emitted stream: wire validity, transport modes, timing, status, calibration
//! prefix, determinism and input errors.

mod support;

use glam::{DQuat, DVec3};
use support::*;
use uip_body::Pose;
use uip_proto::{Body as PacketBody, PacketIter, PacketKind, SensorId, MAX_PACKET_LEN};
use uip_sim::{simulate, CalibrationPrefix, SimConfig, SimError, Transport, UwbOutput};

#[test]
fn every_notification_decodes_in_every_mode() {
    let b = body();
    let poses = walk_and_turn(&b, 3.0, 60.0);
    for transport in [Transport::Gateway { node: SensorId::Pelvis }, Transport::Gateway { node: SensorId::Head }, Transport::Direct] {
        for output in [UwbOutput::Timestamps, UwbOutput::Distances] {
            let mut c = SimConfig::default();
            c.transport = transport;
            c.uwb_output = output;
            let sim = simulate(&b, &poses, 60.0, &c, 9).unwrap();
            assert!(!sim.notifications.is_empty());
            let dec = decode_sim(&sim);
            for n in &sim.notifications {
                assert!(n.bytes.len() <= MAX_PACKET_LEN, "{} B notification", n.bytes.len());
                assert!(n.host_time_s.is_finite());
                if let Transport::Gateway { node } = transport {
                    assert_eq!(n.link, node);
                }
            }
            assert!(sim.notifications.windows(2).all(|w| w[0].host_time_s <= w[1].host_time_s), "host order");
            match transport {
                Transport::Gateway { .. } => assert!(dec.gateway_frames > 0 && dec.gateway_frames == sim.notifications.len()),
                Transport::Direct => assert_eq!(dec.gateway_frames, 0),
            }
            match output {
                UwbOutput::Timestamps => assert!(!dec.timestamps.is_empty() && dec.distances.is_empty()),
                UwbOutput::Distances => assert!(!dec.distances.is_empty() && dec.timestamps.is_empty()),
            }
            println!("{transport:?} {output:?}: {} notifications, {} packets, {} gateway frames", sim.notifications.len(), dec.packets, dec.gateway_frames);
        }
    }
}

#[test]
fn gateway_frames_are_split_and_carry_every_node() {
    let b = body();
    let poses = walk_and_turn(&b, 4.0, 60.0);
    let mut c = SimConfig::noise_free();
    c.calibration_prefix = None;
    let sim = simulate(&b, &poses, 60.0, &c, 21).unwrap();
    let dec = decode_sim(&sim);
    // Six IMU batches and six reports (~820 B) per round cannot fit one 512 B frame
    // (the first round, with nothing heard yet, can).
    let rounds = dec.timestamps.len() / 6;
    assert!(dec.gateway_frames + 1 >= 2 * rounds, "{} frames for {rounds} rounds", dec.gateway_frames);
    // Without loss every sample of every node arrives through the gateway, in order.
    for id in SensorId::ALL {
        let got: Vec<u32> = dec.imu[id.index()].iter().map(|s| s.node_time_us).collect();
        let want: Vec<u32> = sim.truth.imu[id.index()].iter().map(|s| s.node_time_us).collect();
        assert_eq!(got, want, "{id:?}");
    }
    // Gateway frames name the round of their content, one round after another.
    let mut last: Option<u16> = None;
    for n in &sim.notifications {
        for p in PacketIter::new(&n.bytes) {
            let PacketBody::Gateway(g) = p.unwrap().body else { panic!("gateway mode sends gateway frames") };
            if let Some(l) = last {
                assert!(g.round == l || g.round == l.wrapping_add(1));
            }
            last = Some(g.round);
            for inner in g.packets() {
                if let PacketBody::UwbTimestamps(t) = inner.body {
                    assert_eq!(t.round, g.round);
                }
            }
        }
    }
}

#[test]
fn gateway_loses_frames_it_did_not_hear() {
    let b = body();
    let (poses, fps) = still_long(hands_behind_back(&b), 60.0);
    let mut c = plain(SimConfig::default());
    c.transport = Transport::Gateway { node: SensorId::Pelvis };
    c.uwb_rx_loss_los = 0.05;
    c.uwb_rx_loss_nlos = 0.2;
    let sim = simulate(&b, &poses, fps, &c, 4).unwrap();
    let dec = decode_sim(&sim);
    let pelvis = SensorId::Pelvis.index();
    for id in SensorId::ALL {
        let sent = sim.truth.imu[id.index()].len() as f64;
        let got = dec.imu[id.index()].len() as f64;
        if id.index() == pelvis {
            assert_eq!(got, sent, "the gateway's own samples are never lost");
        } else {
            let lost = 1.0 - got / sent;
            assert!(lost > 0.02 && lost < 0.3, "{id:?}: {lost:.3} of samples lost");
        }
    }
}

#[test]
fn direct_mode_sequence_numbers_count_per_node_and_kind() {
    let b = body();
    let poses = walk_and_turn(&b, 5.0, 60.0);
    let sim = simulate(&b, &poses, 60.0, &plain(SimConfig::default()), 8).unwrap();
    let mut last: std::collections::HashMap<(SensorId, u8), u16> = Default::default();
    let mut imu_batch_sizes = std::collections::BTreeMap::<usize, usize>::new();
    for n in &sim.notifications {
        let mut prev_kind = 0u8;
        for p in PacketIter::new(&n.bytes) {
            let p = p.unwrap();
            assert_eq!(p.node, n.link, "direct links carry their own node's packets");
            let kind = p.body.kind() as u8;
            assert!(kind >= prev_kind, "IMU, then UWB, then status within a notification");
            prev_kind = kind;
            if let Some(prev) = last.insert((p.node, kind), p.seq) {
                assert_eq!(p.seq, prev.wrapping_add(1), "{:?} {:?}", p.node, p.body.kind());
            }
            if let PacketBody::Imu(batch) = p.body {
                *imu_batch_sizes.entry(batch.samples().len()).or_default() += 1;
            }
        }
    }
    println!("IMU batch sizes: {imu_batch_sizes:?}");
    let total: usize = imu_batch_sizes.values().sum();
    assert!(imu_batch_sizes[&4] as f64 > 0.9 * total as f64, "4 samples per 40 ms round");
    assert!(last.contains_key(&(SensorId::Head, PacketKind::Status as u8)));
}

#[test]
fn status_once_a_second_per_node_on_the_node_clock() {
    let b = body();
    let (poses, fps) = still_long(t_pose(&b), 30.0);
    let sim = simulate(&b, &poses, fps, &plain(SimConfig::default()), 12).unwrap();
    let dec = decode_sim(&sim);
    for id in SensorId::ALL {
        let st: Vec<_> = dec.status.iter().filter(|s| s.0 == id).map(|s| s.2).collect();
        assert!((29..=31).contains(&st.len()), "{id:?}: {} status packets in 30 s", st.len());
        for w in st.windows(2) {
            let gap = w[1].uptime_ms.wrapping_sub(w[0].uptime_ms);
            assert!((960..=1040).contains(&gap), "{id:?}: status {gap} ms apart");
        }
        let s = st[0];
        assert!((3300..=4200).contains(&s.battery_mv) && s.battery_percent <= 100);
        assert!((2000..=4000).contains(&s.temperature_centi_c));
        let start = sim.truth.nodes[id.index()].clocks.uptime_at_start_s;
        assert!((s.uptime_ms as f64 / 1000.0 - start).abs() < 1.1, "uptime follows the node clock");
    }
}

#[test]
fn imu_timestamps_run_on_the_drifting_node_clock() {
    let b = body();
    let (poses, fps) = still_long(t_pose(&b), 20.0);
    let sim = simulate(&b, &poses, fps, &plain(SimConfig::default()), 13).unwrap();
    for id in SensorId::ALL {
        let s = &sim.truth.imu[id.index()];
        // Least-squares slope of node time (µs, unwrapped from the first) on true time.
        let t0 = s[0].node_time_us;
        let xs: Vec<f64> = s.iter().map(|x| x.time_s).collect();
        let ys: Vec<f64> = s.iter().map(|x| x.node_time_us.wrapping_sub(t0) as f64 * 1e-6).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / xs.len() as f64, ys.iter().sum::<f64>() / ys.len() as f64);
        let slope = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>() / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
        let ppm = (slope - 1.0) * 1e6;
        let want = sim.truth.nodes[id.index()].clocks.mcu_ppm;
        assert!((ppm - want).abs() < 0.5, "{id:?}: measured {ppm:.2} ppm, drawn {want:.2}");
        assert!(want.abs() <= 20.0);
        // Jitter: residuals of a few tens of µs.
        let resid: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| (y - my - slope * (x - mx)) * 1e6).collect();
        let (_, sd) = mean_std(&resid);
        assert!((10.0..40.0).contains(&sd), "{id:?}: timestamp jitter {sd:.1} µs");
    }
}

#[test]
fn calibration_prefix_stands_still_then_blends_into_the_clip() {
    let b = body();
    let fps = 60.0;
    let mut poses = walk_and_turn(&b, 3.0, fps);
    // Start the clip turned away and moved off the origin.
    for p in &mut poses {
        p.local_rotations[0] = DQuat::from_rotation_y(1.0) * p.local_rotations[0];
        p.root_translation_m += DVec3::new(2.0, 0.0, -1.0);
    }
    let mut c = SimConfig::noise_free();
    c.calibration_prefix = Some(CalibrationPrefix { still_s: 3.0, blend_s: 1.0 });
    let sim = simulate(&b, &poses, fps, &c, 5).unwrap();
    let pre = sim.truth.prefix;
    assert_eq!(pre.frames, 240);
    assert!((pre.duration_s - 4.0).abs() < 1e-9 && (pre.still_s - 3.0).abs() < 1e-9);
    assert_eq!(sim.truth.frames.len(), 240 + poses.len());
    assert_eq!(sim.truth.frames[239].clip_frame, None);
    assert_eq!(sim.truth.frames[240].clip_frame, Some(0));
    // Still: no rotation, no acceleration, in every sample of the still window (less
    // the reach of the spline and the Eq. 10 filter into the blend).
    let reach = (c.accel_smoothing_frames + 2) as f64 / fps;
    for id in SensorId::ALL {
        for s in sim.truth.imu[id.index()].iter().filter(|s| s.time_s < pre.still_s - reach) {
            assert!(s.angular_rate_sensor_rad_s.length() < 1e-9, "{id:?} at {}", s.time_s);
            assert!((s.specific_force_sensor_mps2.length() - 9.81).abs() < 1e-9);
        }
        // The blend is smooth: no spikes beyond what the clip itself has.
        let peak = |from: f64, to: f64| {
            sim.truth.imu[id.index()].iter().filter(|s| s.time_s >= from && s.time_s < to).map(|s| (s.specific_force_sensor_mps2.length() - 9.81).abs()).fold(0.0, f64::max)
        };
        let blend = peak(pre.still_s, pre.duration_s);
        let clip = peak(pre.duration_s, sim.truth.duration_s);
        assert!(blend < clip.max(2.0) * 1.5, "{id:?}: blend peak {blend:.2} vs clip {clip:.2} m/s²");
    }
    // The still pose is the T-pose facing the clip's heading, standing on the floor,
    // half the blend's travel behind the clip's first root position.
    let v0 = (poses[1].root_translation_m - poses[0].root_translation_m) * fps;
    let behind = DVec3::new(v0.x, 0.0, v0.z) * 0.5;
    let g = b.forward_kinematics(&{
        let mut t = Pose::rest(DVec3::new(poses[0].root_translation_m.x - behind.x, b.rest_offset_m(uip_body::Joint::Pelvis).y, poses[0].root_translation_m.z - behind.z));
        t.local_rotations[0] = DQuat::from_rotation_y(1.0);
        t
    });
    for id in SensorId::ALL {
        let want = b.sensor_pose(&g, id);
        let f = &sim.truth.frames[30];
        assert!(f.sensor_to_world[id.index()].angle_between(want.sensor_to_world) < 1e-6, "{id:?}");
        assert!((f.position_world_m[id.index()] - want.position_m).length() < 1e-6, "{id:?}");
    }
    // The blend arrives with the clip's velocity: no step at the join. Mount velocities
    // over the frame intervals either side of it differ by one frame's acceleration
    // (a plain ease would go from 0 to the clip's 1.9 m/s in one frame).
    let k = pre.frames;
    for id in SensorId::ALL {
        let p = |i: usize| sim.truth.frames[i].position_world_m[id.index()];
        let (before, after) = ((p(k) - p(k - 1)) * fps, (p(k + 1) - p(k)) * fps);
        assert!((after - before).length() < 0.25, "{id:?}: {before} m/s before the join, {after} after");
    }
    // The clip part matches the clip's own poses.
    let g = b.forward_kinematics(&poses[60]);
    let f = &sim.truth.frames[300];
    for id in SensorId::ALL {
        let want = b.sensor_pose(&g, id);
        assert!(f.sensor_to_world[id.index()].angle_between(want.sensor_to_world) < 0.01);
    }
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let b = body();
    let poses = walk_and_turn(&b, 3.0, 60.0);
    let c = SimConfig::default();
    let a = simulate(&b, &poses, 60.0, &c, 42).unwrap();
    let again = simulate(&b, &poses, 60.0, &c, 42).unwrap();
    assert_eq!(a.notifications, again.notifications);
    assert_eq!(a.truth, again.truth);
    let other = simulate(&b, &poses, 60.0, &c, 43).unwrap();
    assert_ne!(a.notifications, other.notifications);
    // Changing the UWB loss does not change the IMU noise (independent streams).
    let mut c2 = c.clone();
    c2.uwb_rx_loss_los = 0.3;
    let lossy = simulate(&b, &poses, 60.0, &c2, 42).unwrap();
    assert_eq!(a.truth.imu, lossy.truth.imu);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let b = body();
    let good = still(t_pose(&b), 1.0, 60.0);
    let c = SimConfig::default();
    assert_eq!(simulate(&b, &[], 60.0, &c, 0).unwrap_err(), SimError::EmptyMotion);
    for fps in [0.0, -60.0, f64::NAN, f64::INFINITY, 1e9] {
        assert!(matches!(simulate(&b, &good, fps, &c, 0), Err(SimError::BadFrameRate(_))), "fps {fps}");
    }
    let mut nan = good.clone();
    nan[17].local_rotations[5] = DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    assert_eq!(simulate(&b, &nan, 60.0, &c, 0).unwrap_err(), SimError::BadPose { frame: 17, what: "a joint rotation is not finite" });
    let mut zero = good.clone();
    zero[3].local_rotations[0] = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    assert!(matches!(simulate(&b, &zero, 60.0, &c, 0), Err(SimError::BadPose { frame: 3, .. })));
    let mut far = good.clone();
    far[0].root_translation_m.y = f64::INFINITY;
    assert!(matches!(simulate(&b, &far, 60.0, &c, 0), Err(SimError::BadPose { frame: 0, .. })));
    // One frame is a still pose: fine with the prefix, too short without.
    assert!(simulate(&b, &good[..1], 60.0, &c, 0).is_ok());
    assert!(matches!(simulate(&b, &good[..1], 60.0, &plain(c.clone()), 0), Err(SimError::TooShort { .. })));
    assert!(matches!(simulate(&b, &good[..2], 1.0 / 4000.0, &plain(c.clone()), 0), Err(SimError::TooLong { .. })));
    let mut bad = c.clone();
    bad.uwb_rx_loss_nlos = 1.5;
    assert!(matches!(simulate(&b, &good, 60.0, &bad, 0), Err(SimError::BadConfig { field: "uwb_rx_loss_nlos", .. })));
    let mut bad = c.clone();
    bad.imu_rate_hz = f64::NAN;
    assert!(matches!(simulate(&b, &good, 60.0, &bad, 0), Err(SimError::BadConfig { field: "imu_rate_hz", .. })));
    let mut bad = c;
    bad.accel_smoothing_frames = 0;
    let e = simulate(&b, &good, 60.0, &bad, 0).unwrap_err();
    assert!(e.to_string().contains("accel_smoothing_frames"), "{e}");
}

