//! `pour-sim`: the simulated arm, camera and kitchen scale of a pour cell.
//! Started by `pour sim`; see `--help`.

use clap::Parser;
use sim::cell::{self, CellConfig, Clock};
use sim::container::Container;
use sim::drink::Drink;
use sim::perturb::Perturbation;
use sim::render::CameraConfig;
use std::process::ExitCode;

/// Simulated Panda pour joint, 355 ml can, target container, camera and
/// scale. It is the robot clock of the cell (1 kHz).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Shared-memory namespace of the pour cell.
    #[arg(long, default_value = "pour")]
    instance: String,
    /// Drink in the can.
    #[arg(long, default_value = "coke")]
    drink: String,
    /// Container under the can.
    #[arg(long, default_value = "cup")]
    container: String,
    /// Seed of the camera noise (and of everything random).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Draw every physical parameter from its range with this seed (0: nominal).
    #[arg(long, default_value_t = 0)]
    perturb: u64,
    /// Run at wall-clock rate instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// From exposure to the frame reaching perception, ms.
    #[arg(long, default_value_t = 25)]
    camera_latency_ms: u64,
    /// Camera placement (the paper's locations 1-3; see --list).
    #[arg(long, default_value = "1")]
    camera: String,
    /// Scripted changes of the scene (see --list).
    #[arg(long, default_value = "plain")]
    scenario: String,
    /// List drinks, containers and scenarios, then exit.
    #[arg(long)]
    list: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.list {
        println!("drinks:     {}", Drink::list().join(", "));
        println!("containers: {}", Container::list().join(", "));
        println!("cameras:    {}", CameraConfig::list().join(", "));
        for (_, name, what) in sim::scenario::SCENARIOS {
            println!("scenario    {name}: {what}");
        }
        return ExitCode::SUCCESS;
    }
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pour-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    let config = CellConfig {
        instance: args.instance,
        drink: Drink::load(&args.drink)?,
        container: Container::load(&args.container)?,
        camera: CameraConfig::load(&args.camera)?.perturbed(args.perturb),
        perturbation: Perturbation::draw(args.perturb),
        seed: args.seed,
        clock: if args.realtime {
            Clock::Realtime
        } else {
            Clock::Lockstep
        },
        frame_period_ms: 1000.0 / 60.0,
        camera_latency_ms: args.camera_latency_ms,
        scenario: sim::scenario::Scenario::parse(&args.scenario)?,
    };
    cell::run(&config)
}
