//! `rt-control`: the 1 kHz pour controller process. Started by `pour`; see
//! `--help`.

mod cycle;

use clap::Parser;
use rt_control::ControllerConfig;
use std::process::ExitCode;

/// The pour controller: state machine, PID, shaper and watchdogs, ticked by
/// the robot (or pour-sim) every 1 ms.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Shared-memory namespace of the pour cell.
    #[arg(long, default_value = "pour")]
    instance: String,
    /// Controller configuration (TOML; missing keys take their defaults).
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Least time upright after a pour before the final level, ms, instead
    /// of the configuration's `settle_min_ms`.
    #[arg(long)]
    settle_min_ms: Option<u64>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let config = match &args.config {
        None => ControllerConfig::default(),
        Some(path) => {
            let loaded = std::fs::read_to_string(path)
                .map_err(|e| e.to_string())
                .and_then(|text| ControllerConfig::from_toml_str(&text).map_err(|e| e.to_string()));
            match loaded {
                Ok(config) => config,
                Err(e) => {
                    eprintln!("rt-control: {}: {e}", path.display());
                    return ExitCode::FAILURE;
                }
            }
        }
    };
    let config = ControllerConfig {
        settle_min_ms: args.settle_min_ms.unwrap_or(config.settle_min_ms),
        ..config
    };
    if let Err(e) = config.validate() {
        eprintln!("rt-control: {e}");
        return ExitCode::FAILURE;
    }
    match cycle::run(&args.instance, config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rt-control: {e:#}");
            ExitCode::FAILURE
        }
    }
}
