//! `uip relay`: streams the web app's pose frames to VMC and VRChat OSC receivers.
//!
//! The browser cannot send UDP; this small companion listens on a localhost WebSocket
//! for the app's **Stream out** panel and sends OSC (the relay itself is `uip_relay`).

use std::fmt;
use std::io::Write;
use std::net::SocketAddr;

use uip_relay::{vmc, vrchat, RelayConfig};

/// WebSocket port the app's Stream out panel connects to by default.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:39550";

/// Arguments of `uip relay`.
#[derive(Debug, clap::Args)]
pub struct RelayArgs {
    /// WebSocket address to listen on. Keep it on 127.0.0.1: the relay sends UDP for
    /// whoever connects from an allowed origin.
    #[arg(long, default_value = DEFAULT_LISTEN)]
    pub listen: SocketAddr,
    /// Page origin allowed to connect, repeatable (where the app is served from, e.g.
    /// https://you.github.io). The origins of `npm start` are always allowed.
    #[arg(long = "origin")]
    pub origins: Vec<String>,
    /// Where VMC protocol bundles go (a Marionette: VSeeFace, Warudo, VNyan, VMC4B).
    #[arg(long, default_value_t = SocketAddr::from(([127, 0, 0, 1], vmc::DEFAULT_PORT)))]
    pub vmc_target: SocketAddr,
    /// Where VRChat OSC tracker bundles go (VRChat's OSC input; a Quest's address when
    /// VRChat runs there).
    #[arg(long, default_value_t = SocketAddr::from(([127, 0, 0, 1], vrchat::DEFAULT_PORT)))]
    pub vrchat_target: SocketAddr,
}

/// The origins `npm start` serves the app from (scripts/start.sh, vite preview).
const LOCAL_ORIGINS: [&str; 2] = ["http://127.0.0.1:5173", "http://localhost:5173"];

/// Why `uip relay` stopped.
#[derive(Debug)]
pub enum RelayError {
    /// An `--origin` that is not `scheme://host[:port]`.
    BadOrigin(String),
    /// The listening socket or a UDP socket could not be opened.
    Io(std::io::Error),
}

impl fmt::Display for RelayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadOrigin(o) => write!(f, "--origin {o}: expected scheme://host[:port] with no path, e.g. https://you.github.io"),
            Self::Io(e) => write!(f, "{e}"),
        }
    }
}

/// Runs the relay until the process is stopped.
pub fn run(args: &RelayArgs) -> Result<(), RelayError> {
    for o in &args.origins {
        let host = o.strip_prefix("https://").or_else(|| o.strip_prefix("http://"));
        if host.is_none_or(|h| h.is_empty() || h.contains('/')) {
            return Err(RelayError::BadOrigin(o.clone()));
        }
    }
    let mut origins: Vec<String> = LOCAL_ORIGINS.iter().map(|s| (*s).to_owned()).collect();
    origins.extend(args.origins.iter().cloned());
    let config = RelayConfig { listen: args.listen, origins, vmc_target: args.vmc_target, vrchat_target: args.vrchat_target };
    let summary = format!("VMC -> {}, VRChat OSC -> {}; allowed origins: {}", config.vmc_target, config.vrchat_target, config.origins.join(", "));
    uip_relay::serve(config, |addr| {
        // The first line is the address (tests and scripts read it). A closed stdout
        // (the reader went away) must not stop the relay, so write errors are ignored.
        let mut out = std::io::stdout();
        let _ = writeln!(out, "uip relay: listening on ws://{addr}");
        let _ = writeln!(out, "uip relay: {summary}");
    })
    .map_err(RelayError::Io)
}
