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
    /// Where frames come from: `iceoryx2` (pour-sim's or a camera driver's,
    /// on `--camera-service`), `dir:PATH` (a folder of numbered PNG or
    /// JPEG images, played at `--fps`; a recording's `camera.json` gives
    /// the intrinsics), or `v4l:DEVICE` (a V4L2 camera, 640x480, YUYV or
    /// RGB; cargo feature `v4l`). Estimates go out on the same service.
    #[arg(long, default_value = "iceoryx2", value_name = "SOURCE")]
    source: perception::source::SourceSpec,
    /// Frames a second a folder is played at (`--source dir:`); 0: as
    /// fast as perception runs.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Save every estimated frame and its estimate into this folder, for
    /// a folder replay (`--source dir:`).
    #[arg(long, value_name = "DIR")]
    record: Option<std::path::PathBuf>,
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
    match run(&args) {
        Ok(perception::node::Ended::Stopped | perception::node::Ended::SourceEnded) => {
            ExitCode::SUCCESS
        }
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

fn run(args: &Args) -> anyhow::Result<perception::node::Ended> {
    use perception::source::{DirSource, SourceSpec};
    let record = args.record.as_deref();
    match &args.source {
        SourceSpec::Iceoryx2 => {
            perception::node::run(&args.instance, &args.camera_service, args.focal_px, record)
        }
        SourceSpec::Dir(path) => {
            if !(args.fps.is_finite() && args.fps >= 0.0) {
                anyhow::bail!("--fps {}: not a rate (0 or more frames a second)", args.fps);
            }
            let mut source = DirSource::open(path)?;
            let fps = (args.fps > 0.0).then_some(args.fps);
            // A folder without camera.json reports no focal length: a
            // D435's for the frames' width unless --focal-px.
            let focal_px = args.focal_px;
            let what = format!("dir:{}", path.display());
            perception::node::run_source(&args.instance, &mut source, &what, fps, focal_px, record)
        }
        SourceSpec::V4l(path) => v4l_source(args, path, record),
    }
}

#[cfg(feature = "v4l")]
fn v4l_source(
    args: &Args,
    path: &std::path::Path,
    record: Option<&std::path::Path>,
) -> anyhow::Result<perception::node::Ended> {
    let mut source = perception::source::V4lSource::open(path)?;
    let what = format!("v4l:{}", path.display());
    perception::node::run_source(
        &args.instance,
        &mut source,
        &what,
        None,
        args.focal_px,
        record,
    )
}

#[cfg(not(feature = "v4l"))]
fn v4l_source(
    _args: &Args,
    path: &std::path::Path,
    _record: Option<&std::path::Path>,
) -> anyhow::Result<perception::node::Ended> {
    anyhow::bail!(
        "--source v4l:{}: this perception was built without the cargo feature `v4l`",
        path.display()
    )
}
