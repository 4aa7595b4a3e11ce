//! The relay itself: a WebSocket server on localhost that takes pose frames from the app
//! and sends them on as OSC over UDP.
//!
//! - Only pages from the allowed origins may connect (the browser sets `Origin`; a page
//!   elsewhere on the web cannot make the relay send anything).
//! - The UDP targets are the command line's, never the page's: a page picks the
//!   protocols and the body height, not where packets go.
//! - Only pose frames become packets ([`crate::frame`]); anything else gets an error
//!   message back and changes nothing.
//! - One app at a time: a new connection takes over and the older one is told why.
//! - Nothing blocks on a receiver: the UDP sockets are non-blocking, a failed send is
//!   counted, and the pacer drops frames it cannot get rid of.

use std::io;
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use rosc::OscPacket;
use serde::Deserialize;
use serde_json::json;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};
use uip_body::Body;

use crate::frame::{parse_frames, BYTES_PER_FRAME, MAX_FRAMES_PER_MESSAGE};
use crate::pacer::Pacer;
use crate::{vmc, vrchat};

/// What `uip relay` was started with.
#[derive(Debug, Clone)]
pub struct RelayConfig {
    /// WebSocket address to listen on (127.0.0.1 unless the user says otherwise).
    pub listen: SocketAddr,
    /// Page origins allowed to connect (`http://127.0.0.1:5173`, `https://…`).
    pub origins: Vec<String>,
    /// Where VMC bundles go (a Marionette: VSeeFace, Warudo, VNyan, VMC4B...).
    pub vmc_target: SocketAddr,
    /// Where VRChat tracker bundles go.
    pub vrchat_target: SocketAddr,
}

/// What the app chooses (a text message `{"type": "config", ...}`).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct StreamChoice {
    vmc: bool,
    vrchat: bool,
    /// Also send the head (VRChat's tracker-space alignment).
    vrchat_head: bool,
    /// The user's standing height, m: positions are scaled by it over the avatar's.
    height_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum Command {
    Config(StreamChoice),
}

/// Heights accepted from the app, m (the app's own body-height range).
const HEIGHT_RANGE_M: std::ops::RangeInclusive<f64> = 1.0..=2.5;
/// Largest WebSocket message taken: a full pose message, or a config text.
const MAX_MESSAGE_BYTES: usize = BYTES_PER_FRAME * MAX_FRAMES_PER_MESSAGE;
/// How often the app is told the figures.
const STATUS_EVERY: Duration = Duration::from_millis(250);
/// A target that refused a packet this recently is reported as having no receiver.
const REFUSED_FOR: Duration = Duration::from_millis(1500);
/// Longest wait for the app's next message (the pacer's time resolution).
const READ_TICK: Duration = Duration::from_millis(2);

/// Listens and serves until the process ends. `on_ready` gets the bound address (port 0
/// picks a free one).
pub fn serve(config: RelayConfig, on_ready: impl FnOnce(SocketAddr)) -> io::Result<()> {
    let listener = TcpListener::bind(config.listen)?;
    on_ready(listener.local_addr()?);
    let config = Arc::new(config);
    let generation = Arc::new(AtomicU64::new(0));
    let body = Arc::new(Body::canonical().map_err(|e| io::Error::other(e.to_string()))?);
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let (config, generation, body) = (config.clone(), generation.clone(), body.clone());
        thread::spawn(move || {
            let peer = stream.peer_addr().map_or_else(|_| "?".into(), |a| a.to_string());
            if let Err(e) = Connection::accept(stream, &config, &generation, &body).and_then(Connection::run) {
                eprintln!("uip relay: {peer}: {e}");
            }
        });
    }
    Ok(())
}

/// One UDP target.
struct Output {
    protocol: &'static str,
    target: SocketAddr,
    /// Connected, so that the kernel reports a closed port (ICMP) as a refused send.
    socket: UdpSocket,
    enabled: bool,
    sent: u64,
    failed: u64,
    last_refused: Option<Instant>,
    last_error: Option<String>,
}

impl Output {
    fn open(protocol: &'static str, target: SocketAddr) -> io::Result<Output> {
        let local: SocketAddr = if target.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().expect("literal");
        let socket = UdpSocket::bind(local)?;
        socket.connect(target)?;
        socket.set_nonblocking(true)?;
        Ok(Output { protocol, target, socket, enabled: false, sent: 0, failed: 0, last_refused: None, last_error: None })
    }

    fn send(&mut self, packet: &OscPacket) {
        let bytes = match rosc::encoder::encode(packet) {
            Ok(b) => b,
            Err(e) => {
                self.failed += 1;
                self.last_error = Some(format!("OSC encoding: {e}"));
                return;
            }
        };
        match self.socket.send(&bytes) {
            Ok(_) => self.sent += 1,
            Err(e) => {
                self.failed += 1;
                if e.kind() == io::ErrorKind::ConnectionRefused {
                    self.last_refused = Some(Instant::now());
                } else if e.kind() != io::ErrorKind::WouldBlock {
                    self.last_error = Some(e.to_string());
                }
            }
        }
    }

    fn status(&self) -> serde_json::Value {
        let refused = self.last_refused.is_some_and(|t| t.elapsed() < REFUSED_FOR);
        json!({
            "protocol": self.protocol,
            "target": self.target.to_string(),
            "enabled": self.enabled,
            "sent": self.sent,
            "failed": self.failed,
            "receiver": if !self.enabled { "off" } else if refused { "refused" } else { "sending" },
            "error": self.last_error,
        })
    }
}

struct Connection<'a> {
    ws: WebSocket<TcpStream>,
    generation: &'a AtomicU64,
    mine: u64,
    body: &'a Body,
    choice: StreamChoice,
    vmc: Output,
    vrchat: Output,
    pacer: Pacer,
    start: Instant,
    frames_in: u64,
    frames_out: u64,
    rejected: u64,
    /// Send times (relay clock, s) of the frames of the last two seconds.
    recent: std::collections::VecDeque<f64>,
}

impl<'a> Connection<'a> {
    fn accept(stream: TcpStream, config: &RelayConfig, generation: &'a AtomicU64, body: &'a Body) -> io::Result<Connection<'a>> {
        let check_origin = |req: &Request, resp: Response| -> Result<Response, ErrorResponse> {
            let origin = req.headers().get("origin").and_then(|o| o.to_str().ok());
            match origin {
                Some(o) if config.origins.iter().any(|allowed| allowed == o) => Ok(resp),
                _ => {
                    let shown = origin.unwrap_or("(none)");
                    eprintln!("uip relay: refused a connection from origin {shown} (allowed: {})", config.origins.join(", "));
                    let mut refusal = ErrorResponse::new(Some(format!("origin {shown} is not allowed; start `uip relay --origin {shown}` to allow it\n")));
                    *refusal.status_mut() = tungstenite::http::StatusCode::FORBIDDEN;
                    Err(refusal)
                }
            }
        };
        let ws_config = WebSocketConfig::default().max_message_size(Some(MAX_MESSAGE_BYTES)).max_frame_size(Some(MAX_MESSAGE_BYTES));
        let ws = tungstenite::accept_hdr_with_config(stream, check_origin, Some(ws_config)).map_err(|e| io::Error::other(format!("handshake: {e}")))?;
        ws.get_ref().set_read_timeout(Some(READ_TICK))?;
        ws.get_ref().set_nodelay(true)?;
        let mine = generation.fetch_add(1, Ordering::SeqCst) + 1;
        let default_height = body.height_m();
        Ok(Connection {
            ws,
            generation,
            mine,
            body,
            choice: StreamChoice { vmc: true, vrchat: false, vrchat_head: false, height_m: default_height },
            vmc: Output::open("vmc", config.vmc_target)?,
            vrchat: Output::open("vrchat", config.vrchat_target)?,
            pacer: Pacer::default(),
            start: Instant::now(),
            frames_in: 0,
            frames_out: 0,
            rejected: 0,
            recent: Default::default(),
        })
    }

    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn run(mut self) -> io::Result<()> {
        self.apply(self.choice);
        self.reply(json!({
            "type": "hello",
            "relay": "uip relay",
            "version": env!("CARGO_PKG_VERSION"),
            "targets": { "vmc": self.vmc.target.to_string(), "vrchat": self.vrchat.target.to_string() },
        }))?;
        let mut last_status = Instant::now();
        loop {
            if self.generation.load(Ordering::SeqCst) != self.mine {
                let _ = self.reply(json!({ "type": "error", "message": "another app connected to the relay and took over" }));
                let _ = self.ws.close(None);
                let _ = self.ws.flush();
                return Ok(());
            }
            match self.ws.read() {
                Ok(Message::Binary(bytes)) => self.take_frames(&bytes)?,
                Ok(Message::Text(text)) => self.take_command(text.as_str())?,
                Ok(Message::Close(_)) => return Ok(()),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => {}
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => return Ok(()),
                Err(e) => {
                    // Too large, or not WebSocket at all: say so and end this connection
                    // (the relay keeps serving others).
                    let _ = self.reply(json!({ "type": "error", "message": e.to_string() }));
                    return Err(io::Error::other(e.to_string()));
                }
            }
            let now = self.now_s();
            while let Some(frame) = self.pacer.pop_due(now) {
                if self.vmc.enabled {
                    self.vmc.send(&vmc::bundle(&frame, self.body, self.scale()));
                }
                if self.vrchat.enabled {
                    self.vrchat.send(&vrchat::bundle(&frame, self.body, self.scale(), self.choice.vrchat_head));
                }
                self.frames_out += 1;
                self.recent.push_back(now);
            }
            while self.recent.front().is_some_and(|&t| t < now - 2.0) {
                self.recent.pop_front();
            }
            if last_status.elapsed() >= STATUS_EVERY {
                last_status = Instant::now();
                self.send_status()?;
            }
        }
    }

    fn scale(&self) -> f64 {
        self.choice.height_m / self.body.height_m()
    }

    fn apply(&mut self, choice: StreamChoice) {
        self.choice = choice;
        self.vmc.enabled = choice.vmc;
        self.vrchat.enabled = choice.vrchat;
    }

    fn take_frames(&mut self, bytes: &[u8]) -> io::Result<()> {
        match parse_frames(bytes) {
            Ok(frames) => {
                let now = self.now_s();
                self.frames_in += frames.len() as u64;
                for f in frames {
                    self.pacer.push(f, now);
                }
                Ok(())
            }
            Err(e) => {
                self.rejected += 1;
                self.reply(json!({ "type": "error", "message": format!("pose frames refused: {e}") }))
            }
        }
    }

    fn take_command(&mut self, text: &str) -> io::Result<()> {
        match serde_json::from_str::<Command>(text) {
            Ok(Command::Config(c)) if HEIGHT_RANGE_M.contains(&c.height_m) => {
                self.apply(c);
                self.send_status()
            }
            Ok(Command::Config(c)) => {
                self.rejected += 1;
                self.reply(json!({ "type": "error", "message": format!("config refused: height_m {} is outside {:?} m", c.height_m, HEIGHT_RANGE_M) }))
            }
            Err(e) => {
                self.rejected += 1;
                self.reply(json!({ "type": "error", "message": format!("message refused (expected {{\"type\": \"config\", ...}} or binary pose frames): {e}") }))
            }
        }
    }

    fn send_status(&mut self) -> io::Result<()> {
        let window = self.now_s().min(2.0);
        let rate = if window > 0.0 { self.recent.len() as f64 / window } else { 0.0 };
        let status = json!({
            "type": "status",
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "rate_hz": rate,
            "queued": self.pacer.len(),
            "dropped": self.pacer.dropped,
            "rejected": self.rejected,
            "height_m": self.choice.height_m,
            "outputs": [self.vmc.status(), self.vrchat.status()],
        });
        self.reply(status)
    }

    fn reply(&mut self, value: serde_json::Value) -> io::Result<()> {
        self.ws.send(Message::text(value.to_string())).map_err(|e| io::Error::other(e.to_string()))
    }
}
