//! `rt-control`: the 1 kHz pour controller process. Started by `pour`; see
//! `--help`.

mod cycle;

use clap::Parser;
use rt_control::ControllerConfig;
use shared_types::realtime::RealtimeRequest;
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
    /// SCHED_FIFO priority of the control loop (1-99; 0: normal
    /// scheduling). Above pour-sim's (70), which plays the robot's clock.
    #[arg(long, default_value_t = 80)]
    rt_priority: i32,
    /// Pin the control loop to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Refuse to run when the host refuses real-time priority or locked
    /// memory (by default: one warning, then run, as libfranka's
    /// `RealtimeConfig::Ignore`).
    #[arg(long)]
    require_rt: bool,
    /// Take over an arm whose controller died mid-pour: clear its reflex
    /// (the robot's error recovery), bring the can upright and report that
    /// under this request id; then wait for requests as usual.
    #[arg(long, value_name = "REQUEST_ID")]
    recover: Option<u64>,
    /// Check the configuration (`--config`, `--settle-min-ms`) and exit:
    /// 0 when it is valid, else 1 and one line naming the first bad key.
    #[arg(long)]
    check_config: bool,
    /// Print the limits a request is held to (capacity level and margin,
    /// the can's fill) and the can model (where a full can starts to pour,
    /// its drain time) as one JSON object, then exit: what `pour` tells
    /// the operator before it asks for more than the controller gives, and
    /// what its calibrated volume prediction drains as.
    #[arg(long)]
    limits: bool,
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
    if args.check_config {
        return ExitCode::SUCCESS;
    }
    if args.limits {
        let limits = serde_json::json!({
            "capacity_level": config.capacity_level,
            "capacity_margin": config.capacity_margin,
            "can_fill_ml": config.can.fill_ml,
            "can_flow_start_tilt_deg": config.can.flow_start_tilt_rad().to_degrees(),
            "drain_time_ms": config.estimator.drain_time_ms,
        });
        println!("{limits}");
        return ExitCode::SUCCESS;
    }
    let realtime = RealtimeRequest {
        fifo_priority: (args.rt_priority != 0).then_some(args.rt_priority),
        cpu: args.cpu,
        require: args.require_rt,
    };
    if args.recover == Some(0) {
        eprintln!("rt-control: --recover 0: a request id is never 0");
        return ExitCode::FAILURE;
    }
    let takeover = cycle::Takeover {
        recover_request_id: args.recover,
    };
    match cycle::run(&args.instance, config, &realtime, takeover) {
        Ok(cycle::Ended::Stopped) => ExitCode::SUCCESS,
        Ok(cycle::Ended::RobotLost { silent_ms }) => {
            eprintln!(
                "rt-control: the robot's clock stopped mid-pour (no tick for {silent_ms} ms); nothing left to command, stopping"
            );
            ExitCode::from(shared_types::exit::ROBOT_LOST)
        }
        Err(e) => {
            eprintln!("rt-control: {e:#}");
            ExitCode::FAILURE
        }
    }
}
