//! `pour-sim`: the simulated arm, camera and kitchen scale of a pour cell.
//! Started by `pour sim`; see `--help`.

use clap::Parser;
use shared_types::realtime::RealtimeRequest;
use shared_types::{Clock, Schedule};
use sim::cell::{self, CellConfig};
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
    /// In real time, the clock thread's SCHED_FIFO priority (1-99; 0:
    /// normal scheduling); below rt-control's, which must answer it.
    #[arg(long, default_value_t = 70)]
    rt_priority: i32,
    /// In real time, refuse to run without real-time priority and locked
    /// memory (by default: one warning, then run).
    #[arg(long)]
    require_rt: bool,
    /// From a frame's exposure until its estimate is published, ms (in real
    /// time: until the frame reaches perception, whose own time adds to it).
    /// By default the camera file's: 25 ms nominal, drawn from its range
    /// (15-60 ms) under --perturb.
    #[arg(long, alias = "camera-latency-ms")]
    perception_latency_ms: Option<u64>,
    /// Camera placement (the paper's locations 1-3; see --list).
    #[arg(long, default_value = "1")]
    camera: String,
    /// Scripted changes of the scene (see --list).
    #[arg(long, default_value = "plain")]
    scenario: String,
    /// Check the request against the data files (one line naming what is
    /// known when a name is not), then exit without simulating.
    #[arg(long)]
    check: bool,
    /// List drinks, containers, cameras and scenarios, then exit.
    #[arg(long)]
    list: bool,
    /// With --list: one JSON object instead, each container with its
    /// capacity and volume curve (what `pour "200 ml of coke"` converts
    /// volumes to levels with).
    #[arg(long, requires = "list")]
    json: bool,
}

/// Exit status for a request the data files cannot serve (an unknown
/// name, a bad data file): the launcher relays the one line and stops.
const EXIT_BAD_REQUEST: u8 = 2;

fn main() -> ExitCode {
    let args = Args::parse();
    if args.list && args.json {
        return match catalogue_json() {
            Ok(text) => {
                println!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("pour-sim: {e:#}");
                ExitCode::from(EXIT_BAD_REQUEST)
            }
        };
    }
    if args.list {
        println!("drinks:     {}", Drink::list().join(", "));
        println!("containers: {}", Container::list().join(", "));
        println!("cameras:    {}", CameraConfig::list().join(", "));
        for (_, name, what) in sim::scenario::SCENARIOS {
            println!("scenario    {name}: {what}");
        }
        return ExitCode::SUCCESS;
    }
    let check_only = args.check;
    let config = match cell_config(args) {
        Ok(config) => config,
        Err(e) => {
            eprintln!("pour-sim: {e:#}");
            return ExitCode::from(EXIT_BAD_REQUEST);
        }
    };
    if check_only {
        return ExitCode::SUCCESS;
    }
    match cell::run(&config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pour-sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Points of each container's volume curve: every 1 % of the height (a
/// piecewise-linear curve through them is within 0.1 ml of the profile's).
const CURVE_STEPS: usize = 100;

/// What the data files offer, as one JSON object: the names, each drink's
/// nominal density, and for each
/// container whether it is there and transparent, its capacity at the rim
/// and its volume against level (% of the inner height), as a cell's
/// catalogue of measured glasses would give it.
fn catalogue_json() -> anyhow::Result<String> {
    let mut containers = Vec::new();
    for name in Container::list() {
        let entry = match Container::load(name)? {
            None => serde_json::json!({ "name": name, "present": false }),
            Some(c) => {
                let height_m = c.inner_height_m();
                let curve: Vec<[f64; 2]> = (0..=CURVE_STEPS)
                    .map(|k| {
                        let level_pct = 100.0 * k as f64 / CURVE_STEPS as f64;
                        let volume_ml = c.volume_ml_at_height(height_m * level_pct / 100.0);
                        [level_pct, (volume_ml * 100.0).round() / 100.0]
                    })
                    .collect();
                serde_json::json!({
                    "name": name,
                    "present": true,
                    "transparent": c.transparent(),
                    "inner_height_mm": height_m * 1000.0,
                    "capacity_ml": (c.capacity_ml() * 100.0).round() / 100.0,
                    "volume_curve": curve,
                })
            }
        };
        containers.push(entry);
    }
    let scenarios: Vec<_> = sim::scenario::SCENARIOS
        .iter()
        .map(|(_, name, what)| serde_json::json!({ "name": name, "what": what }))
        .collect();
    // Nominal densities: what a cell knows of its drinks, to turn a
    // scale's grams into ml (`pour calibrate --typed`).
    let mut densities = serde_json::Map::new();
    for name in Drink::list() {
        densities.insert(
            name.to_string(),
            serde_json::json!(Drink::load(name)?.density_g_ml.nominal),
        );
    }
    let value = serde_json::json!({
        "drinks": Drink::list(),
        "drink_densities_g_ml": densities,
        "containers": containers,
        "cameras": CameraConfig::list(),
        "scenarios": scenarios,
    });
    Ok(serde_json::to_string(&value)?)
}

/// The cell the arguments ask for, every name checked against the data files.
fn cell_config(args: Args) -> anyhow::Result<CellConfig> {
    let camera = CameraConfig::load(&args.camera)?.perturbed(args.perturb);
    let clock = if args.realtime {
        Clock::Realtime
    } else {
        Clock::Lockstep
    };
    let schedule = Schedule::new(
        clock,
        camera.image.frame_rate_hz,
        args.perception_latency_ms
            .unwrap_or_else(|| camera.perception_latency_ms()),
    )?;
    let perturbation = Perturbation::draw(args.perturb);
    Ok(CellConfig {
        instance: args.instance,
        drink: Drink::load(&args.drink)?,
        container: Container::load(&args.container)?.map(|c| c.perturbed(&perturbation)),
        camera,
        perturbation,
        seed: args.seed,
        schedule,
        scenario: sim::scenario::Scenario::parse(&args.scenario)?,
        realtime: RealtimeRequest {
            fifo_priority: (args.rt_priority != 0).then_some(args.rt_priority),
            cpu: None,
            require: args.require_rt,
        },
    })
}
