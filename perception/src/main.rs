//! `perception`: reads camera frames from shared memory, publishes one
//! LevelEstimate per frame. Started by `pour`; see `--help`.
//! `perception analyze IMAGE...` measures still images instead.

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
    /// Focal length of the camera in pixels of the frames it sends, instead
    /// of the one each frame reports (its calibration). Without it a frame
    /// that reports none is refused.
    #[arg(long)]
    focal_px: Option<f32>,
    /// The camera's frame service under the instance: pour-sim's camera by
    /// default; a camera driver (or a stand-in between the camera and
    /// perception) publishes under its own name.
    #[arg(long, value_name = "NAME", default_value = shared_types::services::CAMERA_FRAMES)]
    camera_service: String,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Container and levels in still images (PNG, JPEG), no cell needed.
    Analyze(perception::analyze_cmd::AnalyzeArgs),
}

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(Command::Analyze(analyze)) = &args.command {
        return match perception::analyze_cmd::run(analyze, &mut std::io::stdout().lock()) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::FAILURE,
            Err(e) => {
                eprintln!("perception analyze: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    match perception::node::run(&args.instance, &args.camera_service, args.focal_px) {
        Ok(perception::node::Ended::Stopped) => ExitCode::SUCCESS,
        Ok(perception::node::Ended::CameraLost) => {
            eprintln!(
                "perception: no camera frame for {} s: the camera (or the robot with it) is gone; stopping",
                perception::node::CAMERA_LOST.as_secs()
            );
            ExitCode::from(shared_types::exit::CAMERA_LOST)
        }
        Err(e) => {
            eprintln!("perception: {e:#}");
            ExitCode::FAILURE
        }
    }
}
