//! `uip`: host tools of the Ultra Inertial Poser pipeline (offline tools and the live relay).
//!
//! Thin dispatcher: each subcommand lives in its own module of the `uip_cli` library.

use std::fmt::Display;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use uip_cli::{bench, broad, orient, relay};

#[derive(Debug, Parser)]
#[command(name = "uip", version, about = "Ultra Inertial Poser host tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the 6D orientation filter (VQF) over gyr/acc in an .npz; write `quat`.
    Orient(orient::OrientArgs),
    /// Orientation error of the 6D filter on every BROAD trial in a directory.
    Broad(broad::BroadArgs),
    /// Fusion throughput (6 nodes + 15 pair filters per frame), native, frames/s.
    Bench(bench::BenchArgs),
    /// Stream the web app's pose frames live as VMC protocol and VRChat OSC (UDP).
    Relay(relay::RelayArgs),
}

/// Prints a subcommand's error as `uip <cmd>: error: ...` and maps it to exit code 1.
fn finish<E: Display>(command: &str, result: Result<(), E>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("uip {command}: error: {err}");
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Orient(args) => finish("orient", orient::run(&args)),
        Command::Broad(args) => finish("broad", broad::run(&args)),
        Command::Bench(args) => finish("bench", bench::run(&args)),
        Command::Relay(args) => finish("relay", relay::run(&args)),
    }
}
