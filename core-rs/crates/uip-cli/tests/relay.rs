//! `uip relay` as a process: who may connect, what a bad message gets, and the OSC that
//! comes out of a good one (decoded with rosc here; the end-to-end browser test,
//! tests/browser/stream-out.test.mjs, receives with python-osc).

use std::io::{BufRead, BufReader};
use std::net::{TcpStream, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use glam::{DQuat, DVec3};
use rosc::{OscPacket, OscType};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};
use uip_body::Pose;
use uip_relay::frame::{encode_frames, PoseFrame};

const UIP: &str = env!("CARGO_BIN_EXE_uip");
const APP: &str = "http://127.0.0.1:5173";

struct Relay {
    child: Child,
    url: String,
    /// Kept open: the relay's stdout stays readable.
    _stdout: BufReader<std::process::ChildStdout>,
}

impl Drop for Relay {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn relay(vmc: u16, vrchat: u16) -> Relay {
    let mut child = Command::new(UIP)
        .args(["relay", "--listen", "127.0.0.1:0", "--vmc-target", &format!("127.0.0.1:{vmc}"), "--vrchat-target", &format!("127.0.0.1:{vrchat}")])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start uip relay");
    let mut line = String::new();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    stdout.read_line(&mut line).unwrap();
    let url = line.trim().strip_prefix("uip relay: listening on ").expect(&line).to_owned();
    Relay { child, url, _stdout: stdout }
}

fn connect(url: &str, origin: Option<&str>) -> Result<WebSocket<TcpStream>, tungstenite::Error> {
    let mut req = url.into_client_request().unwrap();
    if let Some(o) = origin {
        req.headers_mut().insert("origin", o.parse().unwrap());
    }
    let addr = url.strip_prefix("ws://").unwrap();
    let stream = TcpStream::connect(addr).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    tungstenite::client(req, stream).map(|(ws, _)| ws).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        tungstenite::HandshakeError::Interrupted(_) => panic!("interrupted handshake"),
    })
}

/// The next text message of type `kind`, as JSON.
fn next_of(ws: &mut WebSocket<TcpStream>, kind: &str) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if let Message::Text(t) = ws.read().expect("relay message") {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            if v["type"] == kind {
                return v;
            }
        }
    }
    panic!("no {kind} message within 5 s");
}

fn udp() -> (UdpSocket, u16) {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let port = s.local_addr().unwrap().port();
    (s, port)
}

fn bundle_of(socket: &UdpSocket) -> Vec<rosc::OscMessage> {
    let mut buf = [0u8; 65536];
    let n = socket.recv(&mut buf).expect("an OSC packet");
    match rosc::decoder::decode_udp(&buf[..n]).unwrap().1 {
        OscPacket::Bundle(b) => b.content.into_iter().map(|p| match p {
            OscPacket::Message(m) => m,
            OscPacket::Bundle(_) => panic!("nested bundle"),
        }).collect(),
        OscPacket::Message(_) => panic!("expected a bundle"),
    }
}

fn floats(args: &[OscType]) -> Vec<f32> {
    args.iter().filter_map(|a| if let OscType::Float(f) = a { Some(*f) } else { None }).collect()
}

#[test]
fn refuses_other_origins_and_pages_without_one() {
    let r = relay(9, 9);
    for origin in [Some("https://evil.example"), Some("http://127.0.0.1:5174"), None] {
        match connect(&r.url, origin) {
            Err(tungstenite::Error::Http(resp)) => assert_eq!(resp.status(), 403, "{origin:?}"),
            Err(e) => panic!("{origin:?}: unexpected error {e}"),
            Ok(_) => panic!("{origin:?} was let in"),
        }
    }
    // The app's origin still gets in after those.
    let mut ws = connect(&r.url, Some(APP)).expect("app origin accepted");
    assert_eq!(next_of(&mut ws, "hello")["relay"], "uip relay");
}

#[test]
fn malformed_messages_get_errors_and_good_frames_become_vmc_and_vrchat_osc() {
    let (vmc, vmc_port) = udp();
    let (vrc, vrc_port) = udp();
    let r = relay(vmc_port, vrc_port);
    let mut ws = connect(&r.url, Some(APP)).unwrap();
    let hello = next_of(&mut ws, "hello");
    assert_eq!(hello["targets"]["vmc"], format!("127.0.0.1:{vmc_port}"));

    let bad: Vec<Message> = vec![
        Message::binary(vec![0u8; 401]),
        Message::binary({
            let mut pose = Pose::rest(DVec3::ZERO);
            pose.root_translation_m.x = f64::NAN;
            encode_frames(&[PoseFrame { time_s: 0.0, pose }])
        }),
        Message::text("not json"),
        Message::text(r#"{"type":"config","vmc":true,"vrchat":true,"vrchat_head":false,"height_m":9}"#),
        Message::text(r#"{"type":"forward","to":"10.0.0.1:9000","bytes":"..."}"#),
    ];
    for m in bad {
        ws.send(m).unwrap();
        let e = next_of(&mut ws, "error");
        assert!(e["message"].as_str().unwrap().contains("refused"), "{e}");
    }
    ws.send(Message::text(r#"{"type":"config","vmc":true,"vrchat":true,"vrchat_head":true,"height_m":1.75}"#)).unwrap();
    let mut pose = Pose::rest(DVec3::new(0.1, 0.95, 0.3));
    pose.local_rotations[18] = DQuat::from_rotation_y(0.5); // left elbow
    ws.send(Message::binary(encode_frames(&[PoseFrame { time_s: 2.5, pose }]))).unwrap();

    let v = bundle_of(&vmc);
    let addrs: Vec<&str> = v.iter().map(|m| m.addr.as_str()).collect();
    assert_eq!(&addrs[..3], ["/VMC/Ext/OK", "/VMC/Ext/T", "/VMC/Ext/Root/Pos"]);
    assert_eq!(floats(&v[1].args), [2.5]);
    let bones: Vec<_> = v.iter().filter(|m| m.addr == "/VMC/Ext/Bone/Pos").collect();
    assert_eq!(bones.len(), 22);
    let hips = bones.iter().find(|m| m.args[0] == OscType::String("Hips".into())).unwrap();
    let h = floats(&hips.args);
    assert!((h[0] + 0.1).abs() < 1e-6 && (h[1] - 0.95).abs() < 1e-6 && (h[2] - 0.3).abs() < 1e-6, "{h:?}");
    let elbow = bones.iter().find(|m| m.args[0] == OscType::String("LeftLowerArm".into())).unwrap();
    let q = floats(&elbow.args);
    // Rotation about +y in the body's frame is about -y in Unity's: (x, -y, -z, w).
    assert!((q[4] + (0.25f32).sin()).abs() < 1e-6 && (q[6] - (0.25f32).cos()).abs() < 1e-6, "{q:?}");

    let t = bundle_of(&vrc);
    let names: Vec<&str> = t.iter().map(|m| m.addr.as_str()).collect();
    assert_eq!(names.len(), 18);
    assert!(names.contains(&"/tracking/trackers/8/rotation") && names.contains(&"/tracking/trackers/head/position"));
    let hip = floats(&t.iter().find(|m| m.addr == "/tracking/trackers/1/position").unwrap().args);
    assert!((hip[0] + 0.1).abs() < 1e-6 && (hip[1] - 0.95).abs() < 1e-6, "{hip:?}");

    // The relay is still up and counting.
    let s = loop {
        let s = next_of(&mut ws, "status");
        if s["frames_out"] == 1 {
            break s;
        }
    };
    assert_eq!(s["rejected"], 5);
}

#[test]
fn a_closed_receiver_port_is_reported_and_a_second_app_takes_over() {
    let (closed, port) = udp();
    drop(closed); // nothing listens there now
    let r = relay(port, port);
    let mut first = connect(&r.url, Some(APP)).unwrap();
    next_of(&mut first, "hello");
    for k in 0..30 {
        let frame = PoseFrame { time_s: f64::from(k) / 60.0, pose: Pose::rest(DVec3::ZERO) };
        first.send(Message::binary(encode_frames(&[frame]))).unwrap();
        std::thread::sleep(Duration::from_millis(16));
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let s = next_of(&mut first, "status");
        if s["outputs"][0]["receiver"] == "refused" {
            break;
        }
        assert!(Instant::now() < deadline, "closed port never reported: {s}");
    }
    let mut second = connect(&r.url, Some(APP)).unwrap();
    next_of(&mut second, "hello");
    let e = next_of(&mut first, "error");
    assert!(e["message"].as_str().unwrap().contains("took over"));
}
