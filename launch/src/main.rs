//! `pour`: the only command a user runs. See `pour --help`.

use clap::{Parser, Subcommand, ValueEnum};
use launch::sim_pour::{self, SimPour};
use launch::words::{Catalogue, Defaults};
use launch::words_pour::{self, Interpreter, Turn};
use std::process::ExitCode;

/// Examples at the end of `pour --help`.
const EXAMPLES: &str = "\
Requests in words (poured in pour-sim, with the same flags and --json as `pour sim`):
  pour \"half a glass of coke\"
  pour \"fill it to 70 percent\" --drink water
  pour \"200 ml of sprite\" --json
  pour \"a little water in the bowl\"
  pour \"top it up\" --drink beer
  pour                      (a conversation: asks what is unclear, relays the
                             pre-pour checks, \"again\" after fixing them, \"quit\")
Volumes (ml, l, fl oz, cups) become levels through the container's volume curve;
levels are % of the container's height. Ambiguous words get one question, too
much gets the most the container takes, nonsense a refusal.
With POUR_LLM_BASE_URL and POUR_LLM_MODEL set (POUR_LLM_API_KEY if the server
needs one), --interpreter llm asks that OpenAI-compatible server instead.";

/// Vision-guided precision pouring for a Franka Emika Panda.
#[derive(Debug, Parser)]
#[command(version, about, after_help = EXAMPLES, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// What to pour, in words ("half a glass of coke"); none: a
    /// conversation on the terminal (or one request a line from a pipe).
    #[arg(value_name = "REQUEST", allow_hyphen_values = true)]
    request: Option<String>,
    #[command(flatten)]
    words: WordsArgs,
}

/// Who reads the words.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum InterpreterKind {
    /// The embedded parser: deterministic, no network.
    Words,
    /// An OpenAI-compatible chat-completions server (POUR_LLM_BASE_URL,
    /// POUR_LLM_MODEL, POUR_LLM_API_KEY, POUR_LLM_TIMEOUT_S).
    Llm,
}

#[derive(Debug, clap::Args)]
struct WordsArgs {
    /// The drink when the words name none (default: ask).
    #[arg(long)]
    drink: Option<String>,
    /// The container under the can when the words name none.
    #[arg(long, default_value = "cup")]
    container: String,
    /// Who reads the words.
    #[arg(long, value_enum, default_value_t = InterpreterKind::Words)]
    interpreter: InterpreterKind,
    #[command(flatten)]
    cell: CellArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pour in simulation: starts pour-sim, perception and rt-control,
    /// sends the request, waits for the end and reports.
    Sim(SimArgs),
    /// Benchmarks and experiments (figures for BENCHMARKS.md).
    #[command(subcommand)]
    Bench(BenchCommand),
    /// The paper's Tables I-IV re-run in pour-sim: the same targets,
    /// drinks, containers and camera placements, N trials a row on
    /// evaluation seeds (1000, 1001, ...), as Markdown tables in the
    /// paper's columns beside its numbers, plus spill, dribble, overflow
    /// and the worst trial.
    Experiments(ExperimentsArgs),
    /// The paper's volume calibration: for each tilt a full can is held
    /// there until the outflow stops, the head settles, the scale is read
    /// (three times, 1 s apart); a cubic in the tilt is fitted, shown with
    /// its residuals and saved where `pour sim` uses it (the report's
    /// `predicted_volume_ml_calibrated`). In pour-sim, or with --typed the
    /// operator types the readings of a real scale.
    Calibrate(CalibrateArgs),
    /// Measures the glass on the table: pours to a few levels, each into
    /// the empty glass, and weighs each settled level (three readings, 1 s
    /// apart) beside the level vision read; fits the one factor by which
    /// this glass holds more or less than the catalogue's kind, shows it
    /// with its residuals and saves it where `pour sim` uses it (the
    /// report's `predicted_volume_ml_vision_glass`). In pour-sim the glass
    /// is the one --perturb drew; with --typed the operator types the
    /// readings of a real scale.
    CalibrateGlass(CalibrateGlassArgs),
}

#[derive(Debug, clap::Args)]
struct CalibrateGlassArgs {
    /// The kind of glass (its catalogue entry, see pour sim --list).
    #[arg(long, default_value = "cup")]
    container: String,
    /// Drink poured (the glass's volume does not depend on it; water
    /// leaves no head to wait for).
    #[arg(long, default_value = "water")]
    drink: String,
    /// Levels poured to, % of the height, comma separated (10-90);
    /// default: half and all of what one can fills the glass to, at most
    /// 80 % (40 and 80 in the cup).
    #[arg(long, value_delimiter = ',')]
    targets: Option<Vec<f64>>,
    /// Scale readings a pour, 1 s apart.
    #[arg(long, default_value_t = 3)]
    readings: usize,
    /// The operator types each reading (grams, or ml with "ml") on the
    /// terminal or a pipe, instead of the scale service.
    #[arg(long)]
    typed: bool,
    /// Where to save it; default: $POUR_CALIBRATION_DIR/glass-CONTAINER.toml,
    /// else ~/.local/share/pour/calibration/glass-CONTAINER.toml, where
    /// pour sim looks.
    #[arg(long, value_name = "PATH")]
    out: Option<std::path::PathBuf>,
    #[command(flatten)]
    cell: CellArgs,
}

#[derive(Debug, clap::Args)]
struct CalibrateArgs {
    /// Drink in the can.
    #[arg(long, default_value = "coke")]
    drink: String,
    /// Container the steps pour into: it must hold a whole can below the
    /// controller's capacity limit (the bowl does, the cup does not).
    #[arg(long, default_value = "bowl")]
    container: String,
    /// Tilts, degrees from vertical, comma separated (the paper's 50 to
    /// 100 in 5-degree steps); at least four distinct.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "50,55,60,65,70,75,80,85,90,95,100"
    )]
    angles_deg: Vec<f64>,
    /// Scale readings a step, 1 s apart.
    #[arg(long, default_value_t = 3)]
    readings: usize,
    /// The operator types each reading (grams, or ml with "ml") on the
    /// terminal or a pipe, instead of the scale service.
    #[arg(long)]
    typed: bool,
    /// Where to save it; default: $POUR_CALIBRATION_DIR/DRINK.toml, else
    /// ~/.local/share/pour/calibration/DRINK.toml, where pour sim looks.
    #[arg(long, value_name = "PATH")]
    out: Option<std::path::PathBuf>,
    #[command(flatten)]
    cell: CellArgs,
}

#[derive(Debug, clap::Args)]
struct ExperimentsArgs {
    /// Trials per row (the paper ran 5).
    #[arg(long, default_value_t = 5)]
    trials: usize,
    /// Trial k runs on seed FIRST_SEED + k (evaluation seeds: 1000 and up;
    /// fresh ones for figures nobody has looked at).
    #[arg(long, default_value_t = launch::experiments::FIRST_SEED)]
    first_seed: u64,
    /// Only the rows whose table, drink, container or camera contains this
    /// (e.g. "IV:", "sprite", "bowl").
    #[arg(long)]
    only: Option<String>,
    /// One JSON object per row instead of the tables.
    #[arg(long)]
    json: bool,
    /// rt-control's configuration for every trial (TOML, as `pour sim
    /// --controller-config`).
    #[arg(long)]
    controller_config: Option<std::path::PathBuf>,
    /// Measure each trial's glass first (`pour calibrate-glass` through the
    /// row's camera, water to its default levels: 40 and 80 % in the cup),
    /// saved in and reused from DIR; the predictor table then has
    /// vision+measured glass.
    #[arg(long, value_name = "DIR")]
    measure_glass: Option<std::path::PathBuf>,
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// A population of simulated pours: every drink x target x seed, one
    /// after another; prints a Markdown table of level errors and pour
    /// times, and the run speed against real time.
    Pours(PoursArgs),
    /// rt-control ticked in real time by this process playing the robot
    /// (1 ms deadlines on CLOCK_MONOTONIC, a toy glass and camera), pouring
    /// again and again: rt-control's cycle compute time, the clock's
    /// wake-up jitter, the round trip and deadline misses.
    Rt(RtArgs),
    /// Burns one core until stopped (what `bench rt --hog` runs per core).
    #[command(hide = true)]
    Hog,
    /// One-way latency between two processes: a LevelEstimate and a
    /// 640x480 camera frame over iceoryx2 against a Unix socket, blocking
    /// and polling, in the same run.
    Ipc(IpcArgs),
}

#[derive(Debug, clap::Args)]
struct RtArgs {
    /// Robot time to run, s (at wall-clock rate).
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Run a CPU-hogging process on every core meanwhile.
    #[arg(long)]
    hog: bool,
    /// SCHED_FIFO priority of this process's clock thread (0: normal
    /// scheduling); rt-control asks for 80.
    #[arg(long, default_value_t = 70)]
    clock_priority: i32,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct IpcArgs {
    /// Counted samples per path (after a warm-up).
    #[arg(long, default_value_t = launch::bench_ipc::DEFAULT_SAMPLES)]
    samples: usize,
    /// Estimates a second on each path (the paths take turns).
    #[arg(long, default_value_t = launch::bench_ipc::DEFAULT_RATE_HZ)]
    rate_hz: f64,
    /// Frames a second on each path (the paths take turns).
    #[arg(long, default_value_t = launch::bench_ipc::DEFAULT_FRAME_RATE_HZ)]
    frame_rate_hz: f64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Run as the sender of the `pour bench ipc` with this process id.
    #[arg(long, hide = true)]
    peer_of: Option<u32>,
}

#[derive(Debug, clap::Args)]
struct PoursArgs {
    /// Drinks, comma separated.
    #[arg(long, default_value = "coke,water", value_delimiter = ',')]
    drinks: Vec<String>,
    /// Containers, comma separated; `all`: every transparent one.
    #[arg(long, default_value = "cup", value_delimiter = ',')]
    container: Vec<String>,
    /// Targets, % of the container's height, comma separated.
    #[arg(long, default_value = "40,60,80", value_delimiter = ',')]
    targets: Vec<f64>,
    /// Seeds: a range `1-5` or a list `1,3`.
    #[arg(long, default_value = "1-5")]
    seeds: String,
    /// Also draw the world's parameters from their ranges with each seed.
    #[arg(long)]
    perturb: bool,
    /// Camera placements, comma separated (see pour sim --list); `all`:
    /// every one.
    #[arg(long, default_value = "1", value_delimiter = ',')]
    camera: Vec<String>,
    /// Print every run's JSON summary too.
    #[arg(long)]
    each: bool,
    /// rt-control's configuration for every run (TOML, as `pour sim
    /// --controller-config`), e.g. `second_look_shortfall = 0` for a
    /// baseline without the second look.
    #[arg(long)]
    controller_config: Option<std::path::PathBuf>,
}

#[derive(Debug, clap::Args)]
struct SimArgs {
    /// Drink in the can (see --list).
    #[arg(long, default_value = "coke")]
    drink: String,
    /// Container to pour into (see --list).
    #[arg(long, default_value = "cup")]
    container: String,
    /// Target level, % of the container's height (0-100).
    #[arg(long, default_value_t = 60.0)]
    target: f64,
    /// Show what the simulator's data files offer (drinks, containers,
    /// cameras, scenarios) and exit.
    #[arg(long)]
    list: bool,
    #[command(flatten)]
    cell: CellArgs,
}

/// How the cell runs a pour: the same for `pour sim` and words.
#[derive(Debug, clap::Args)]
struct CellArgs {
    /// Seed of the simulation; the same seed gives the same result.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of the report.
    #[arg(long)]
    json: bool,
    /// Run at wall-clock rate instead of lockstep (as fast as possible).
    #[arg(long)]
    realtime: bool,
    /// Shared-memory namespace; two cells need different ones.
    #[arg(long, default_value = "pour")]
    instance: String,
    /// Give up (abort, can upright) after this much sim time, s (a beer
    /// under a long-lived head takes up to four minutes).
    #[arg(long, default_value_t = sim_pour::MAX_SIM_S)]
    max_sim_s: f64,
    /// Least sim time the controller waits after the can is upright, for
    /// the liquid in flight to land and the head to settle, before the
    /// final level (0-60 s; default: the controller's, 3 s).
    #[arg(long)]
    settle_s: Option<f64>,
    /// Draw every physical parameter of the world from its range with this
    /// seed (0: nominal values).
    #[arg(long, default_value_t = 0)]
    perturb: u64,
    /// Camera placement, after the paper's locations 1-3 (see --list).
    #[arg(long, default_value = "1")]
    camera: String,
    /// Scripted changes of the scene: plain, no-cup-then-cup,
    /// mug-then-glass, cup-removed, can-nearly-empty (see --list).
    #[arg(long, default_value = "plain")]
    scenario: String,
    /// How long (sim s) to wait for a glass when there is none or it is
    /// opaque, before giving up.
    #[arg(long, default_value_t = 30.0)]
    wait_for_glass_s: f64,
    /// Refuse to run when the host refuses real-time priority or locked
    /// memory to rt-control (and to pour-sim with --realtime); by default
    /// they warn once and run.
    #[arg(long)]
    require_rt: bool,
    /// Run a CPU-hogging process on every core for the whole run (a
    /// stress test of the real-time set-up, with --realtime).
    #[arg(long)]
    hog: bool,
    /// Run this perception executable instead of the one next to `pour`
    /// (another build, e.g. for a GPU, or a stand-in that speaks the same
    /// services); it gets `--instance NAME`.
    #[arg(long, value_name = "PATH")]
    perception: Option<std::path::PathBuf>,
    /// rt-control's configuration (TOML, the keys of
    /// `rt_control::ControllerConfig`; missing keys take their defaults),
    /// e.g. `foam_hold_max_ms = 120000`. rt-control refuses a key out of
    /// range at start, naming it.
    #[arg(long, value_name = "PATH")]
    controller_config: Option<std::path::PathBuf>,
    /// Where the pour's run folder goes (summary.json, series.csv,
    /// levels.png); default: $POUR_RUNS_DIR, else the user's data
    /// directory (~/.local/share/pour/runs).
    #[arg(long, value_name = "DIR")]
    runs_dir: Option<std::path::PathBuf>,
    /// Keep no run folder.
    #[arg(long, conflicts_with = "runs_dir")]
    no_run_folder: bool,
    /// Save every camera frame perception estimated, with its estimate,
    /// into this folder (`perception --source dir:DIR` replays it).
    #[arg(long, value_name = "DIR")]
    record: Option<std::path::PathBuf>,
    /// The volume calibration the report predicts with (a file from `pour
    /// calibrate`); default: the drink's saved one, if any, in
    /// $POUR_CALIBRATION_DIR, else ~/.local/share/pour/calibration.
    #[arg(long, value_name = "PATH")]
    calibration: Option<std::path::PathBuf>,
    /// Use no volume calibration.
    #[arg(long, conflicts_with = "calibration")]
    no_calibration: bool,
    /// The measured glass the report's volume by vision uses (a file from
    /// `pour calibrate-glass`); default: the container's saved one, if
    /// any, beside the calibrations. One of another glass is not used.
    #[arg(long, value_name = "PATH")]
    glass: Option<std::path::PathBuf>,
    /// Use no measured glass.
    #[arg(long, conflicts_with = "glass")]
    no_glass: bool,
}

impl CellArgs {
    /// The pour of `drink` into `container` to `target_pct`, run as these
    /// flags say.
    fn sim_pour(self, drink: String, container: String, target_pct: f64) -> SimPour {
        SimPour {
            drink,
            container,
            target_pct,
            seed: self.seed,
            realtime: self.realtime,
            instance: self.instance,
            progress: !self.json,
            max_sim_s: self.max_sim_s,
            settle_s: self.settle_s,
            camera: self.camera,
            perturb: self.perturb,
            scenario: self.scenario,
            wait_for_glass_s: self.wait_for_glass_s,
            require_rt: self.require_rt,
            hog: self.hog,
            perception_bin: self.perception,
            controller_config: self.controller_config,
            runs_dir: if self.no_run_folder {
                None
            } else {
                match self
                    .runs_dir
                    .map_or_else(launch::run_folder::default_runs_dir, Ok)
                {
                    Ok(dir) => Some(dir),
                    Err(e) => {
                        eprintln!("pour: {e}; this pour keeps no run folder");
                        None
                    }
                }
            },
            record: self.record,
            hold_tilt_deg: None,
            scale_readings: 1,
            calibration: match (self.calibration, self.no_calibration) {
                (_, true) => sim_pour::CalibrationChoice::Off,
                (Some(path), false) => sim_pour::CalibrationChoice::File(path),
                (None, false) => sim_pour::CalibrationChoice::Saved,
            },
            glass: match (self.glass, self.no_glass) {
                (_, true) => sim_pour::CalibrationChoice::Off,
                (Some(path), false) => sim_pour::CalibrationChoice::File(path),
                (None, false) => sim_pour::CalibrationChoice::Saved,
            },
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let Some(command) = cli.command else {
        return words(cli.request.as_deref().unwrap_or(""), cli.words);
    };
    match command {
        Command::Sim(args) => sim(args),
        Command::Bench(BenchCommand::Pours(args)) => bench_pours(args),
        Command::Bench(BenchCommand::Ipc(args)) => launch::bench_ipc::cli(
            launch::bench_ipc::Config {
                samples: args.samples,
                rate_hz: args.rate_hz,
                frame_rate_hz: args.frame_rate_hz,
            },
            args.json,
            args.peer_of,
        ),
        Command::Bench(BenchCommand::Rt(args)) => bench_rt(args),
        Command::Bench(BenchCommand::Hog) => launch::bench_rt::hog(),
        Command::Experiments(args) => experiments(args),
        Command::Calibrate(args) => calibrate(args),
        Command::CalibrateGlass(args) => calibrate_glass(args),
    }
}

fn calibrate_glass(args: CalibrateGlassArgs) -> ExitCode {
    let json = args.cell.json;
    let out = match args
        .out
        .map_or_else(|| launch::glass::default_path(&args.container), Ok)
    {
        Ok(path) => path,
        Err(e) => {
            eprintln!("pour: {e}");
            return ExitCode::from(2);
        }
    };
    let targets_pct = match args.targets.map_or_else(
        || {
            launch::calibrate_glass::default_targets_pct(
                &args.container,
                args.cell.controller_config.as_deref(),
            )
        },
        Ok,
    ) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("pour: {e}");
            return ExitCode::from(2);
        }
    };
    let protocol = launch::calibrate_glass::Protocol {
        cell: args.cell.sim_pour(args.drink, args.container, 50.0),
        targets_pct,
        readings: args.readings,
        typed: args.typed,
        out,
    };
    let report = launch::calibrate_glass::run(&protocol, &mut std::io::stdin().lock(), !json);
    print_saved(
        json,
        &report,
        report.glass.as_ref().map(|g| g.text()),
        (&report.error, &report.file),
        &format!("this {}", report.container),
        report.exit_status(),
    )
}

/// A calibration's end (`pour calibrate`, `pour calibrate-glass`): its
/// JSON object, or its text; then its error, or where it was saved and
/// what `pour sim` uses it for; the exit status it says.
fn print_saved(
    json: bool,
    report: &impl serde::Serialize,
    text: Option<String>,
    (error, file): (&Option<String>, &Option<String>),
    used_for: &str,
    status: u8,
) -> ExitCode {
    if json {
        if !print_json(report) {
            return ExitCode::FAILURE;
        }
    } else if let Some(text) = text {
        println!("{text}");
    }
    match (error, file) {
        (Some(e), _) => eprintln!("pour: {e}"),
        (None, Some(file)) if !json => println!("saved to {file}; pour sim uses it for {used_for}"),
        _ => {}
    }
    ExitCode::from(status)
}

fn calibrate(args: CalibrateArgs) -> ExitCode {
    let json = args.cell.json;
    let out = match args
        .out
        .map_or_else(|| launch::calibration::default_path(&args.drink), Ok)
    {
        Ok(path) => path,
        Err(e) => {
            eprintln!("pour: {e}");
            return ExitCode::from(2);
        }
    };
    let protocol = launch::calibrate::Protocol {
        cell: args.cell.sim_pour(args.drink, args.container, 50.0),
        angles_deg: args.angles_deg,
        readings: args.readings,
        typed: args.typed,
        out,
    };
    let report = launch::calibrate::run(&protocol, &mut std::io::stdin().lock(), !json);
    print_saved(
        json,
        &report,
        report.calibration.as_ref().map(|c| c.text()),
        (&report.error, &report.file),
        &report.drink,
        report.exit_status(),
    )
}

fn experiments(args: ExperimentsArgs) -> ExitCode {
    if args.trials == 0 {
        eprintln!("pour: --trials 0: at least one trial a row");
        return ExitCode::from(2);
    }
    let rows: Vec<_> = launch::experiments::paper_rows()
        .into_iter()
        .filter(|r| {
            args.only.as_deref().is_none_or(|text| {
                [r.table, r.drink, r.container, r.camera]
                    .iter()
                    .any(|field| field.contains(text))
            })
        })
        .collect();
    if rows.is_empty() {
        eprintln!(
            "pour: --only {}: no row of the paper's tables matches",
            args.only.unwrap_or_default()
        );
        return ExitCode::from(2);
    }
    if args.first_seed < launch::experiments::FIRST_SEED {
        eprintln!(
            "pour: --first-seed {}: the experiments run on evaluation seeds, {} and up (below are the tuning seeds)",
            args.first_seed,
            launch::experiments::FIRST_SEED
        );
        return ExitCode::from(2);
    }
    let options = launch::experiments::Options {
        trials: args.trials,
        first_seed: args.first_seed,
        controller_config: args.controller_config,
        glass_dir: args.measure_glass,
    };
    let result = launch::experiments::run(&rows, &options, |paper, s| {
        eprintln!(
            "{} {} camera {} {:.0} % seed {}: {} {:.2} % in {:.1} s",
            paper.drink,
            paper.container,
            paper.camera,
            paper.target_pct,
            s.seed,
            s.outcome,
            s.final_level_pct_scale,
            s.pour_time_s
        );
    });
    match result {
        Ok(rows) if args.json => {
            for row in &rows {
                if !print_json(row) {
                    return ExitCode::FAILURE;
                }
            }
            ExitCode::SUCCESS
        }
        Ok(rows) => {
            print!("{}", launch::experiments::markdown(&rows));
            println!("\n### Volume predictors: predicted minus the scale, ml\n");
            print!("{}", launch::experiments::predictors_markdown(&rows));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pour: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn bench_rt(args: RtArgs) -> ExitCode {
    let bench = launch::bench_rt::RtBench {
        seconds: args.seconds,
        hog: args.hog,
        clock_priority: args.clock_priority,
    };
    match launch::bench_rt::run(&bench) {
        Ok(f) => {
            if args.json {
                match serde_json::to_string(&f) {
                    Ok(text) => println!("{text}"),
                    Err(e) => {
                        eprintln!("pour: cannot write JSON: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            } else {
                println!(
                    "{} s real time{}, {} ticks, {} pours\n\
                     rt-control cycle compute  p50 {:.2} us  p99 {:.2} us  max {:.2} us ({})\n\
                     clock wake-up jitter      p50 {:.2} us  p99 {:.2} us  p99.9 {:.2} us  max {:.2} us ({})\n\
                     round trip to command     p50 {:.2} us  p99 {:.2} us  p99.9 {:.2} us  max {:.2} us\n\
                     deadline misses           {}",
                    f.seconds,
                    if f.hog { " with a hog on every core" } else { "" },
                    f.ticks,
                    f.pours_finished,
                    f.cycle_compute_p50_us,
                    f.cycle_compute_p99_us,
                    f.cycle_compute_max_us,
                    if f.rt_priority_granted { "SCHED_FIFO" } else { "normal scheduling" },
                    f.wakeup_jitter_p50_us,
                    f.wakeup_jitter_p99_us,
                    f.wakeup_jitter_p999_us,
                    f.wakeup_jitter_max_us,
                    if f.clock_rt_priority_granted { "SCHED_FIFO" } else { "normal scheduling" },
                    f.round_trip_p50_us,
                    f.round_trip_p99_us,
                    f.round_trip_p999_us,
                    f.round_trip_max_us,
                    f.deadline_misses,
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pour: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn sim(args: SimArgs) -> ExitCode {
    if args.list {
        return match sim_pour::list() {
            Ok(text) => {
                print!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("pour: {e:#}");
                ExitCode::from(2)
            }
        };
    }
    let json = args.cell.json;
    let request = args.cell.sim_pour(args.drink, args.container, args.target);
    // One JSON object per run, whatever happened; the operator's line on
    // stderr. Exit 0: done; 1: the pour ended otherwise; 2: no pour ran.
    match sim_pour::run(&request) {
        Ok(summary) => {
            if let Some(line) = summary.operator_line() {
                eprintln!("pour: {line}");
            }
            let printed = if json {
                print_json(&summary)
            } else {
                println!("{}", summary.text());
                true
            };
            if sim_pour::succeeded(&summary) && printed {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(failure) => {
            let line = format!("{:#}", failure.error);
            eprintln!("pour: {line}");
            if json {
                print_json(&failure.failed_run(&request, line));
            }
            ExitCode::from(2)
        }
    }
}

/// The catalogue with each container that has a measured glass of this
/// cell (`pour calibrate-glass`) holding what that glass holds: "200 ml"
/// becomes this glass's level. A `--glass` file is only for its kind.
fn with_measured_glass(mut catalogue: Catalogue, cell: &SimPour) -> Catalogue {
    let kinds: Vec<String> = match &cell.glass {
        sim_pour::CalibrationChoice::Off => Vec::new(),
        sim_pour::CalibrationChoice::File(path) => match launch::glass::Glass::load(path) {
            Ok(glass) => vec![glass.container],
            Err(e) => {
                eprintln!("pour: the measured glass was not used: {e}");
                Vec::new()
            }
        },
        sim_pour::CalibrationChoice::Saved => catalogue
            .containers
            .iter()
            .filter(|c| c.present)
            .map(|c| c.name.clone())
            .collect(),
    };
    for c in catalogue
        .containers
        .iter_mut()
        .filter(|c| kinds.contains(&c.name))
    {
        if let Some((glass, _)) = sim_pour::measured_glass(&cell.glass, &c.name, cell.perturb) {
            *c = c.scaled(glass.volume_factor);
        }
    }
    catalogue
}

/// `pour "words"`, or the conversation when there are none. Exit 0: done
/// (or the conversation ended); 1: the pour ended otherwise; 2: no pour
/// ran (refused, a question left open, a cell that would not start).
fn words(text: &str, args: WordsArgs) -> ExitCode {
    let json = args.cell.json;
    let catalogue = match Catalogue::from_cell(
        &launch::supervisor::binary_dir(),
        args.cell.controller_config.as_deref(),
    ) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("pour: cannot read what the cell offers: {e}");
            return ExitCode::from(2);
        }
    };
    let mut interpreter = match args.interpreter {
        InterpreterKind::Words => Interpreter::Words,
        InterpreterKind::Llm => match launch::llm::LlmConfig::from_env() {
            Ok(Some(config)) => {
                Interpreter::Llm(Box::new(launch::llm::LlmInterpreter::new(config)))
            }
            Ok(None) => {
                eprintln!("pour: --interpreter llm: no LLM configured (set POUR_LLM_BASE_URL and POUR_LLM_MODEL)");
                return ExitCode::from(2);
            }
            Err(e) => {
                eprintln!("pour: {e}");
                return ExitCode::from(2);
            }
        },
    };
    let defaults = Defaults {
        drink: args.drink,
        container: args.container.clone(),
    };
    // The target is the words'; drink and container are placeholders.
    let cell = args.cell.sim_pour(String::new(), args.container, 0.0);
    let catalogue = with_measured_glass(catalogue, &cell);
    let text = text.trim();
    if text.is_empty() {
        // A terminal: a conversation; a pipe: one request a line, the
        // same loop without the prompt.
        let stdin = std::io::stdin();
        words_pour::converse(
            &mut stdin.lock(),
            &mut interpreter,
            &catalogue,
            &defaults,
            &cell,
            json,
        );
        return ExitCode::SUCCESS;
    }
    match words_pour::request(
        text,
        None,
        &mut interpreter,
        &catalogue,
        &defaults,
        &cell,
        json,
    ) {
        Turn::Poured(poured) if poured.done => ExitCode::SUCCESS,
        Turn::Poured(_) => ExitCode::FAILURE,
        Turn::NotRun | Turn::Asked(_) | Turn::Refused => ExitCode::from(2),
    }
}

/// Prints `value` as one JSON line; false (and one line on stderr) if it
/// cannot be written.
fn print_json(value: &impl serde::Serialize) -> bool {
    match serde_json::to_string(value) {
        Ok(text) => {
            println!("{text}");
            true
        }
        Err(e) => {
            eprintln!("pour: cannot write JSON: {e}");
            false
        }
    }
}

fn bench_pours(args: PoursArgs) -> ExitCode {
    let seeds = match launch::bench::parse_seeds(&args.seeds) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("pour: --seeds {}: {e}", args.seeds);
            return ExitCode::from(2);
        }
    };
    let offer = match launch::bench::Offer::from_sim() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("pour: {e:#}");
            return ExitCode::from(2);
        }
    };
    let population = launch::bench::Population {
        drinks: args.drinks,
        containers: offer.containers(&args.container),
        targets_pct: args.targets,
        seeds,
        perturb: args.perturb,
        cameras: offer.cameras(&args.camera),
        controller_config: args.controller_config,
    };
    let each = args.each;
    let result = launch::bench::run(&population, &offer, |s, camera| {
        if each {
            if let Ok(text) = serde_json::to_string(s) {
                println!("{text}");
            }
        } else {
            eprintln!(
                "{} {} camera {camera} {:.0} % seed {}: {} {:.2} % in {:.1} s",
                s.drink,
                s.container,
                s.target_pct,
                s.seed,
                s.outcome,
                s.final_level_pct_scale,
                s.pour_time_s
            );
        }
    });
    match result {
        Ok((rows, mut speed)) => {
            print!("{}", launch::bench::markdown(&rows));
            let p50 = launch::bench::percentile(&mut speed, 0.5);
            let p10 = launch::bench::percentile(&mut speed, 0.1);
            println!(
                "\nrun speed (sim time / wall time): median {p50:.1}x, p10 {p10:.1}x over {} runs",
                speed.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pour: {e:#}");
            ExitCode::from(2)
        }
    }
}
