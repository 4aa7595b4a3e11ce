//! `uip bench`: fusion throughput, native, in frames per second.
//!
//! Times [`uip_fusion::bench::run`] — decoding, six VQF filters and the distance filter
//! (15 pair EKFs or the body EKF) per 60 Hz frame — over a fixed workload; the wasm build
//! runs the same workload under Node (`scripts/bench.sh`), so the two figures compare
//! like with like.

use std::fmt;
use std::time::Instant;

/// Arguments of `uip bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Simulated seconds of six-node data per repetition.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Repetitions; the best is reported (least disturbed by other load).
    #[arg(long, default_value_t = 5)]
    pub repeat: u32,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// The pipeline's distance filter.
    #[arg(long, value_enum, default_value_t = DistanceFilter::Pairs)]
    pub distance_filter: DistanceFilter,
}

/// The distance filters a pipeline can run (`PipelineConfig::body_filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DistanceFilter {
    /// One EKF per node pair.
    Pairs,
    /// One EKF over the whole body.
    Body,
}

impl DistanceFilter {
    fn name(self) -> &'static str {
        match self {
            Self::Pairs => "pairs",
            Self::Body => "body",
        }
    }

    fn config(self) -> uip_fusion::pipeline::PipelineConfig {
        let body_filter = (self == Self::Body).then(uip_fusion::body_ekf::BodyEkfConfig::default);
        uip_fusion::pipeline::PipelineConfig { body_filter, ..Default::default() }
    }
}

/// Why `uip bench` failed.
#[derive(Debug)]
pub enum BenchError {
    /// Bad arguments.
    Args(&'static str),
    /// The pipeline produced no frames (a bug).
    NoFrames,
}

impl fmt::Display for BenchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Args(m) => write!(f, "{m}"),
            Self::NoFrames => write!(f, "the pipeline produced no frames"),
        }
    }
}

impl std::error::Error for BenchError {}

/// Runs the benchmark and prints the figures.
pub fn run(args: &BenchArgs) -> Result<(), BenchError> {
    if !(args.seconds.is_finite() && args.seconds >= 1.0) || args.repeat == 0 {
        return Err(BenchError::Args("--seconds must be >= 1 and --repeat >= 1"));
    }
    let workload = uip_fusion::bench::workload(args.seconds);
    let mut best = f64::INFINITY;
    let mut frames = 0;
    for _ in 0..args.repeat {
        let t0 = Instant::now();
        frames = uip_fusion::bench::run(&workload, args.distance_filter.config());
        best = best.min(t0.elapsed().as_secs_f64());
    }
    if frames == 0 {
        return Err(BenchError::NoFrames);
    }
    let fps = frames as f64 / best;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"target": "native", "distance_filter": args.distance_filter.name(), "frames": frames,
                               "seconds": best, "frames_per_s": fps, "notifications": workload.len(),
                               "realtime_factor": fps / 60.0})
        );
    } else {
        println!(
            "uip bench (native, {} filter): {frames} frames in {:.3} s = {fps:.0} frames/s ({:.0}x real time at 60 Hz)",
            args.distance_filter.name(),
            best,
            fps / 60.0
        );
    }
    Ok(())
}
