//! `perception`: reads camera frames from shared memory, publishes one
//! LevelEstimate per frame. Started by `pour`; see `--help`.

use clap::Parser;
use std::process::ExitCode;

/// Container, liquid and foam levels from camera frames, one estimate per
/// frame (classical backend).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Shared-memory namespace of the pour cell (`pour/<instance>/...`).
    #[arg(long, default_value = "pour")]
    instance: String,
    /// Focal length of the camera in pixels of the frames it sends (a D435
    /// colour stream at 640x480: about 615). The principal point is taken
    /// at the image centre.
    #[arg(long, default_value_t = 615.0)]
    focal_px: f32,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match perception::node::run(&args.instance, args.focal_px) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("perception: {e:#}");
            ExitCode::FAILURE
        }
    }
}
