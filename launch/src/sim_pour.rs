//! `pour sim`: one simulated pour through the four processes, end to end.
//!
//! The launcher decides nothing from the simulator's truth: the pour's end
//! and its outcome come from rt-control's status, the glass check from
//! perception's estimates. The scale service (a sim-only referee) is read
//! for the report alone.

use crate::report::Summary;
use crate::run_folder::{self, Series};
use crate::supervisor::{binary_dir, describe, sibling, Cell};
use crate::words::catalogue::{Catalogue, ContainerInfo};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use shared_types::{
    ControllerStatus, Fault, FixedName, Instance, LevelEstimate, Outcome, PourRequest,
    ScaleReading, Schedule, Stage, Validate,
};
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Sim time after which a pour gives up (abort, can upright), s.
pub const MAX_SIM_S: f64 = shared_types::schedule::MAX_POUR_SIM_S;

/// What to pour, and how to run the cell.
#[derive(Debug, Clone)]
pub struct SimPour {
    pub drink: String,
    pub container: String,
    /// Target level, % of container height.
    pub target_pct: f64,
    pub seed: u64,
    pub realtime: bool,
    pub instance: String,
    /// Print progress lines on stderr.
    pub progress: bool,
    /// Give up after this much sim time, s.
    pub max_sim_s: f64,
    /// Least time the controller waits upright after the pour, for the
    /// liquid in flight to land and the head to settle, sim s (`None`: the
    /// controller's own default).
    pub settle_s: Option<f64>,
    /// Camera placement (a name from the camera data files).
    pub camera: String,
    /// Perturbation seed of the world (0: nominal).
    pub perturb: u64,
    /// Scripted changes of the scene (a scenario name).
    pub scenario: String,
    /// How long (sim s) to wait for the operator to place a glass.
    pub wait_for_glass_s: f64,
    /// Refuse to run without real-time priority and locked memory.
    pub require_rt: bool,
    /// A CPU-hogging process on every core for the whole run.
    pub hog: bool,
    /// The perception executable (`None`: the one next to `pour`).
    pub perception_bin: Option<std::path::PathBuf>,
    /// rt-control's configuration file (`None`: its defaults).
    pub controller_config: Option<std::path::PathBuf>,
    /// Where the pour's run folder goes (`None`: none is written).
    pub runs_dir: Option<std::path::PathBuf>,
    /// A folder perception saves its frames and estimates into.
    pub record: Option<std::path::PathBuf>,
    /// A calibration step at this tilt, degrees, instead of a pour to
    /// `target_pct` (`pour calibrate`).
    pub hold_tilt_deg: Option<f64>,
    /// Readings of the settled glass, [`READING_INTERVAL_NS`] apart (1 for
    /// a pour; the paper weighs each calibration step three times).
    pub scale_readings: usize,
    /// The volume calibration the report predicts with.
    pub calibration: CalibrationChoice,
    /// The measured glass (`pour calibrate-glass`) the report's volume by
    /// vision uses beside the catalogue's curve.
    pub glass: CalibrationChoice,
}

/// Which volume calibration (`pour calibrate`) or measured glass (`pour
/// calibrate-glass`) a pour's report uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CalibrationChoice {
    /// The saved one ([`crate::calibration::default_path`] of the drink,
    /// [`crate::glass::default_path`] of the container), if there is one.
    Saved,
    /// This file; one that cannot be read is said in one line.
    File(std::path::PathBuf),
    /// None.
    Off,
}

/// Robot time between two readings of the settled glass, ns (1 s).
pub const READING_INTERVAL_NS: u64 = 1_000_000_000;
/// Most readings of the settled glass a run takes.
pub const MAX_SCALE_READINGS: usize = 10;

/// Why no pour could run: the outcome `--json` names, and the error.
#[derive(Debug)]
pub struct Failure {
    /// `invalid_request` (bad input) or `start_failed`.
    pub outcome: &'static str,
    pub error: anyhow::Error,
}

impl Failure {
    /// The `--json` object for `request` when no pour could run, with the
    /// operator's one `line`.
    pub fn failed_run(&self, request: &SimPour, line: String) -> crate::report::FailedRun {
        crate::report::FailedRun {
            drink: request.drink.clone(),
            container: request.container.clone(),
            target_pct: request.target_pct,
            seed: request.seed,
            realtime: request.realtime,
            outcome: self.outcome.to_string(),
            error: line,
            fault: "none".to_string(),
            camera: request.camera.clone(),
        }
    }
}

/// How long the children get to connect to each other, wall time.
const STARTUP: Duration = Duration::from_secs(30);
/// After Ctrl-C, how long (wall) the can gets to come upright.
const ABORT_GRACE: Duration = Duration::from_secs(10);
/// A glass must be seen this long (sim ns) before the request goes again.
const GLASS_STEADY_NS: u64 = 1_000_000_000;
/// ... in at least this many estimates (a second at 60 Hz has 60).
const GLASS_STEADY_FRAMES: usize = 10;
/// Estimates the launcher keeps for the glass check.
const ESTIMATES_KEPT: usize = 512;
/// A can within this of vertical counts as upright, rad (1 degree).
const UPRIGHT_RAD: f64 = 0.017_453_292_519_943_295;

/// Checks what the launcher itself can check: the target and the names'
/// lengths. Drinks, containers, cameras and scenarios are checked by
/// pour-sim, which owns them ([`check_with_sim`]).
pub fn check_request(p: &SimPour) -> Result<()> {
    if !(p.target_pct > 0.0 && p.target_pct <= 100.0) {
        bail!(
            "target {} % is outside 0-100 (exclusive of 0)",
            p.target_pct
        );
    }
    if let Some(tilt_deg) = p.hold_tilt_deg {
        if !(tilt_deg.is_finite() && tilt_deg > 0.0 && tilt_deg < 180.0) {
            bail!("calibration tilt {tilt_deg} deg is outside 0-180 (exclusive)");
        }
    }
    if !(1..=MAX_SCALE_READINGS).contains(&p.scale_readings) {
        bail!(
            "{} scale readings asked for; 1 to {MAX_SCALE_READINGS}",
            p.scale_readings
        );
    }
    if let Some(settle_s) = p.settle_s {
        if !(settle_s.is_finite() && (0.0..=60.0).contains(&settle_s)) {
            bail!("--settle-s {settle_s} is outside 0-60 s");
        }
    }
    for name in [&p.drink, &p.container] {
        FixedName::new(name).ok_or_else(|| anyhow!("name '{name}' is too long"))?;
    }
    Ok(())
}

/// pour-sim's arguments for this pour.
fn sim_args(p: &SimPour) -> Vec<String> {
    let mut args: Vec<String> = [
        "--instance",
        &p.instance,
        "--drink",
        &p.drink,
        "--container",
        &p.container,
        "--camera",
        &p.camera,
        "--scenario",
        &p.scenario,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend([
        "--seed".into(),
        p.seed.to_string(),
        "--perturb".into(),
        p.perturb.to_string(),
    ]);
    if p.realtime {
        args.push("--realtime".into());
    }
    if p.require_rt {
        args.push("--require-rt".into());
    }
    args
}

/// Asks rt-control whether its configuration file is valid
/// (`--check-config`): a bad key comes back as rt-control's one line.
fn check_controller_config(control_bin: &Path, path: &Path) -> Result<()> {
    let output = Command::new(control_bin)
        .arg("--config")
        .arg(path)
        .arg("--check-config")
        .output()
        .with_context(|| format!("running {}", control_bin.display()))?;
    if output.status.success() {
        return Ok(());
    }
    let err = String::from_utf8_lossy(&output.stderr);
    let line = err.lines().next().unwrap_or("").trim();
    let line = line.strip_prefix("rt-control: ").unwrap_or(line);
    bail!("--controller-config {line}")
}

/// Asks pour-sim whether it can simulate this request (`--check`): an
/// unknown drink, container, camera or scenario comes back as pour-sim's
/// one line, which names the ones it knows.
pub fn check_with_sim(sim_bin: &Path, p: &SimPour) -> Result<()> {
    let output = Command::new(sim_bin)
        .args(sim_args(p))
        .arg("--check")
        .output()
        .with_context(|| format!("running {}", sim_bin.display()))?;
    if output.status.success() {
        return Ok(());
    }
    let err = String::from_utf8_lossy(&output.stderr);
    let line = err.lines().next().unwrap_or("").trim();
    let line = line.strip_prefix("pour-sim: ").unwrap_or(line);
    if line.is_empty() {
        bail!("pour-sim refused the request ({})", describe(output.status));
    }
    bail!("{line}")
}

/// What pour-sim's data files offer (`pour-sim --list`), as it prints it.
pub fn list() -> Result<String> {
    let sim_bin = sibling(&binary_dir(), "pour-sim")?;
    let output = Command::new(&sim_bin)
        .arg("--list")
        .output()
        .with_context(|| format!("running {}", sim_bin.display()))?;
    if !output.status.success() {
        bail!("pour-sim --list failed ({})", describe(output.status));
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// What pour-sim's data files offer, as one JSON object (`pour-sim --list
/// --json`: drinks, containers with their volume curves, cameras).
pub fn list_json() -> Result<String> {
    let sim_bin = sibling(&binary_dir(), "pour-sim")?;
    let output = Command::new(&sim_bin)
        .args(["--list", "--json"])
        .output()
        .with_context(|| format!("running {}", sim_bin.display()))?;
    if !output.status.success() {
        bail!(
            "pour-sim --list --json failed ({})",
            describe(output.status)
        );
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// Runs the pour and returns its summary (the outcome says how it ended,
/// `error` why when it was not `done`); `Failure` when no pour could run.
pub fn run(p: &SimPour) -> std::result::Result<Summary, Failure> {
    let started = Instant::now();
    let invalid = |error| Failure {
        outcome: "invalid_request",
        error,
    };
    let start_failed = |error| Failure {
        outcome: "start_failed",
        error,
    };
    check_request(p).map_err(invalid)?;
    let dir = binary_dir();
    let bins = (|| -> Result<_> {
        let sim_bin = sibling(&dir, "pour-sim")?;
        let perception_bin = match &p.perception_bin {
            Some(path) if path.is_file() => path.clone(),
            Some(path) => bail!("--perception {}: no such file", path.display()),
            None => sibling(&dir, "perception")?,
        };
        Ok((sim_bin, perception_bin, sibling(&dir, "rt-control")?))
    })()
    .map_err(start_failed)?;
    check_with_sim(&bins.0, p).map_err(invalid)?;
    // The container's volume curve, for the volume predicted by vision; a
    // catalogue that cannot be read costs that figure, said in one line.
    let container = match Catalogue::container_of(&bins.0, &p.container) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("pour: no volume curve for {}: {e}", p.container);
            None
        }
    };
    if let Some(path) = &p.controller_config {
        check_controller_config(&bins.2, path).map_err(invalid)?;
    }
    run_cell(p, started, &bins, container.as_ref()).map_err(start_failed)
}

/// The pour itself, once the request is checked: an `Err` only when the
/// cell could not be started or watched.
fn run_cell(
    p: &SimPour,
    started: Instant,
    (sim_bin, perception_bin, control_bin): &(
        std::path::PathBuf,
        std::path::PathBuf,
        std::path::PathBuf,
    ),
    container: Option<&ContainerInfo>,
) -> Result<Summary> {
    shared_types::services::quiet_iceoryx2_log();
    let instance = Instance::new(&p.instance).map_err(|e| anyhow!("--instance: {e}"))?;
    let node = instance
        .node("pour")
        .context("starting the launcher's iceoryx2 node")?;
    refuse_if_running(&instance)?;

    let requests = instance
        .pour_requests(&node)?
        .publisher_builder()
        .create()?;
    let status = instance
        .controller_status(&node)?
        .subscriber_builder()
        .create()?;
    let scale = instance
        .scale_readings(&node)?
        .subscriber_builder()
        .create()?;
    let estimates = instance
        .level_estimates(&node)?
        .subscriber_builder()
        .create()?;
    let schedules = instance.schedule(&node)?.subscriber_builder().create()?;

    let mut cell = Cell::default();
    let common = vec!["--instance".to_string(), p.instance.clone()];
    let mut control_args = common.clone();
    if p.require_rt {
        control_args.push("--require-rt".into());
    }
    if let Some(path) = &p.controller_config {
        control_args.extend(["--config".to_string(), path.display().to_string()]);
    }
    if let Some(settle_s) = p.settle_s {
        control_args.extend([
            "--settle-min-ms".to_string(),
            ((settle_s * 1000.0).round() as u64).to_string(),
        ]);
    }
    cell.spawn("rt-control", control_bin, &control_args)?;
    if p.hog {
        let pour_bin = sibling(&binary_dir(), "pour")?;
        for _ in 0..std::thread::available_parallelism().map_or(2, |n| n.get()) {
            cell.spawn("hog", &pour_bin, &["bench".into(), "hog".into()])?;
        }
    }
    // Perception measures with the focal length each frame reports, as a
    // RealSense reports its intrinsics; nothing else about the scene.
    let mut perception_args = common.clone();
    if let Some(dir) = &p.record {
        perception_args.extend(["--record".to_string(), dir.display().to_string()]);
    }
    cell.spawn("perception", perception_bin, &perception_args)?;

    let phase = |what: &str| {
        if std::env::var_os("POUR_TRACE").is_some() {
            eprintln!(
                "pour: {:7.3} s wall: {what}",
                started.elapsed().as_secs_f64()
            );
        }
    };
    // The request goes out before the robot's clock starts, so rt-control
    // reads it at tick 0 whatever the machine's speed: a lockstep run is the
    // same under its seed. (On a robot the clock runs already; nothing
    // depends on the order there.)
    let deadline = Instant::now() + STARTUP;
    let requests_topic = instance.pour_requests(&node)?;
    wait_until(&node, &mut cell, deadline, || {
        requests_topic.dynamic_config().number_of_subscribers() > 0
    })?;
    let mut request_id = 1;
    let name = |s: &str| FixedName::new(s).ok_or_else(|| anyhow!("name '{s}' is too long"));
    let request = match p.hold_tilt_deg {
        Some(tilt_deg) => PourRequest::calibration_step(
            request_id,
            tilt_deg.to_radians() as f32,
            name(&p.drink)?,
            name(&p.container)?,
        ),
        None => PourRequest::pour(
            request_id,
            (p.target_pct / 100.0) as f32,
            name(&p.drink)?,
            name(&p.container)?,
        ),
    };
    requests.send_copy(request)?;
    cell.spawn("pour-sim", sim_bin, &sim_args(p))?;
    let scale_topic = instance.scale_readings(&node)?;
    wait_until(&node, &mut cell, deadline, || {
        scale_topic.dynamic_config().number_of_publishers() > 0
    })?;
    phase("cell connected");
    // The pre-pour dialogue: a missing or opaque container ends the request
    // with NoContainer / OpaqueContainer; the operator is asked to fix it
    // and the request goes again once perception sees a glass.
    let mut waiting_for_glass: Option<(Outcome, u64)> = None;
    let mut died: Option<Death> = None;
    let mut recovery: Option<Recovery> = None;
    let mut gave_up_on_glass = false;

    let mut watch = Watch {
        readings_wanted: p.scale_readings,
        ..Watch::default()
    };
    let mut aborting: Option<Instant> = None;
    let mut signalled = false;
    let mut last_progress = Instant::now();
    let mut next_progress_s = 0.0;
    let interactive = std::io::stderr().is_terminal();
    let bar = (p.progress && interactive).then(|| progress_bar(p.target_pct));
    let mut series = Series::default();
    loop {
        let interrupted = node.wait(Duration::from_millis(2)).is_err();
        signalled |= interrupted;
        if interrupted && aborting.is_none() {
            eprintln!("pour: interrupted, bringing the can upright");
            requests.send_copy(PourRequest::abort(request_id))?;
            aborting = Some(Instant::now());
        }
        while let Some(s) = schedules.receive()? {
            if s.validate().is_ok() {
                watch.schedule = Some(*s);
            }
        }
        while let Some(s) = status.receive()? {
            if s.validate().is_ok() {
                series.status(&s);
                watch.clock_ns = watch.clock_ns.max(s.time_ns);
                watch.last_status_any = Some(*s);
                if s.request_id == request_id {
                    watch.status_seen(*s);
                }
            }
        }
        while let Some(r) = scale.receive()? {
            if r.validate().is_ok() {
                series.scale(&r);
                watch.scale_seen(*r);
            }
        }
        while let Some(e) = estimates.receive()? {
            if e.validate().is_ok() {
                watch.estimate_seen(*e);
            }
        }
        if let Some((name, st)) = cell.exited() {
            // rt-control says a stopped robot clock with its exit status.
            let robot_lost = name == "pour-sim"
                || (name == "rt-control"
                    && st.code() == Some(i32::from(shared_types::exit::ROBOT_LOST)));
            let death = Death {
                kind: if robot_lost {
                    DeathKind::RobotLost
                } else if name == "rt-control" {
                    DeathKind::RtControl
                } else {
                    DeathKind::Perception
                },
                name,
                how: describe(st),
            };
            phase(&format!("{name} exited ({})", death.how));
            if died.is_some() || robot_lost || name == "hog" {
                // A second death, or the robot gone: nothing left to
                // bring upright with.
                died = died.or(Some(death));
                break;
            }
            if name == "rt-control" {
                // The arm holds where it stopped (after its 20 lost
                // commands) and the can keeps pouring: a recovery
                // controller clears the reflex and brings it upright.
                request_id += 1;
                let mut args = control_args.clone();
                args.extend(["--recover".to_string(), request_id.to_string()]);
                cell.spawn("rt-control", control_bin, &args)?;
                recovery = Some(Recovery {
                    died_ns: watch.scale.map_or(watch.clock_ns, |r| r.time_ns),
                    volume_ml: watch.scale.map(|r| volume_ml(&r)),
                });
                watch.restart();
                aborting = Some(Instant::now());
            } else if aborting.is_none() {
                // The controller and the robot still run: bring the can
                // upright before stopping them.
                requests.send_copy(PourRequest::abort(request_id))?;
                aborting = Some(Instant::now());
            }
            died = Some(death);
        }
        let progress_due = if interactive {
            last_progress.elapsed() > Duration::from_millis(200)
        } else {
            watch.sim_time_s() >= next_progress_s
        };
        if p.progress && progress_due {
            last_progress = Instant::now();
            next_progress_s = watch.sim_time_s() + 1.0;
            match &bar {
                Some(bar) => watch.show_progress(bar),
                None => watch.print_progress(),
            }
        }
        let sim_s = watch.sim_time_s();
        if let Some(a) = aborting {
            // A recovery is over with the can upright (a reflex on its way
            // finishes the request too, and the recovery clears it).
            let over = watch
                .finished()
                .is_some_and(|s| recovery.is_none() || upright(&s));
            if over || a.elapsed() > ABORT_GRACE {
                break;
            }
            continue;
        }
        if let Some(finished) = watch.finished() {
            let fixable = matches!(
                finished.outcome(),
                Some(Outcome::NoContainer | Outcome::OpaqueContainer)
            );
            if !fixable || gave_up_on_glass {
                // The result is the scale at the controller's end, chosen by
                // robot time: the same under a seed.
                if watch.final_reading.is_some() && watch.readings.len() >= watch.readings_wanted {
                    break;
                }
            } else if waiting_for_glass.is_none() {
                let asked = finished.outcome().unwrap_or(Outcome::NoContainer);
                eprintln!(
                    "pour: {}",
                    if asked == Outcome::NoContainer {
                        "no container in view: please place a transparent cup under the can"
                    } else {
                        "the container is not transparent, its level cannot be seen: please use a glass"
                    }
                );
                waiting_for_glass = Some((asked, finished.time_ns));
            }
        }
        if let Some((asked, since_ns)) = waiting_for_glass {
            if watch.glass_seen_since(GLASS_STEADY_NS) {
                request_id += 1;
                requests.send_copy(PourRequest {
                    request_id,
                    ..request
                })?;
                watch.restart();
                waiting_for_glass = None;
            } else if watch.clock_ns.saturating_sub(since_ns) > (p.wait_for_glass_s * 1e9) as u64 {
                eprintln!(
                    "pour: gave up waiting for {} after {} s",
                    if asked == Outcome::NoContainer {
                        "a container"
                    } else {
                        "a glass"
                    },
                    p.wait_for_glass_s
                );
                gave_up_on_glass = true;
                waiting_for_glass = None;
            }
        }
        if sim_s > p.max_sim_s {
            eprintln!("pour: no end after {} s of sim time, aborting", p.max_sim_s);
            requests.send_copy(PourRequest::abort(request_id))?;
            aborting = Some(Instant::now());
        }
    }
    if let Some(bar) = &bar {
        bar.finish();
    }
    phase("pour over, stopping the cell");
    let killed = cell.stop(Duration::from_secs(3));
    if !killed.is_empty() {
        eprintln!(
            "pour: had to kill {} (no exit 3 s after SIGTERM)",
            killed.join(", ")
        );
    }
    phase("cell stopped");
    // The status at the end, as the controller first said it (the later
    // ones repeat it with newer estimates).
    let status = watch
        .finished()
        .or(watch.status)
        .or(watch.last_status_any)
        .ok_or_else(|| match &died {
            Some(d) => anyhow!("{} died ({}) before rt-control reported", d.name, d.how),
            None => anyhow!("rt-control never reported"),
        })?;
    let reading = watch
        .final_reading
        .or(watch.scale)
        .ok_or_else(|| anyhow!("pour-sim never reported the scale"))?;
    let can_upright =
        upright(&status) && died.as_ref().is_none_or(|d| d.kind != DeathKind::RobotLost);
    let controller_outcome = match (status.stage(), status.outcome()) {
        (Some(Stage::Finished), Some(o)) => o.name().to_string(),
        (Some(stage), _) if aborting.is_some() => {
            format!("aborted_in_{}", stage.name().replace('-', "_"))
        }
        (Some(stage), _) => format!("unfinished_{}", stage.name().replace('-', "_")),
        _ => "unknown".to_string(),
    };
    let controller_fault = status.fault().filter(|f| *f != Fault::None);
    // A process's death names the outcome; else the controller's.
    let outcome = died
        .as_ref()
        .map_or(controller_outcome.clone(), |d| d.kind.name().to_string());
    let fault = died.as_ref().map_or_else(
        || controller_fault.map_or("none", Fault::name).to_string(),
        |d| d.kind.name().to_string(),
    );
    let volume_ml = volume_ml(&reading);
    let recovered = recovery.filter(|_| status.stage() == Some(Stage::Finished));
    let error = if outcome == Outcome::Done.name() {
        None
    } else {
        Some(operator_line(
            died.as_ref(),
            controller_fault,
            status
                .outcome()
                .filter(|_| status.stage() == Some(Stage::Finished)),
            &controller_outcome,
            can_upright,
            recovered.and_then(|r| r.volume_ml).map(|v| volume_ml - v),
        ))
    };
    // No valid estimate ever: the controller reports its age as f32::MAX.
    let vision_seen = status.estimate_age_ms < f32::MAX;
    let mut summary = Summary {
        drink: p.drink.clone(),
        container: p.container.clone(),
        target_pct: p.target_pct,
        final_level_pct_vision: vision_seen
            .then(|| round(f64::from(status.liquid_level) * 100.0, 2)),
        final_level_pct_scale: round(reading.truth_scale_level * 100.0, 2),
        volume_ml_scale: round(volume_ml, 1),
        predicted_volume_ml: round(f64::from(status.poured_volume_ml), 1),
        spill_ml: round(f64::from(reading.truth_spill_ml), 2),
        dribble_ml: round(f64::from(reading.truth_dribble_ml), 2),
        foam_pct_end: round(
            f64::from(reading.truth_foam_top_level - reading.truth_level) * 100.0,
            2,
        ),
        pour_time_s: round(f64::from(status.pour_time_ms) / 1000.0, 3),
        wall_time_s: round(started.elapsed().as_secs_f64(), 2),
        sim_time_s: round(reading.time_ns as f64 * 1e-9, 3),
        max_tilt_deg: round(f64::from(status.max_tilt_rad).to_degrees(), 2),
        upright: can_upright,
        outcome,
        seed: p.seed,
        realtime: p.realtime,
        level_settled: status.stage() == Some(Stage::Finished) && status.level_settled(),
        frame_rate_hz: watch.schedule.map(|s| s.frame_rate_hz),
        perception_latency_ms: watch.schedule.map(|s| s.perception_latency_ns as f64 / 1e6),
        cycle_compute_p50_us: round(f64::from(status.timing.compute_p50_us), 2),
        cycle_compute_p99_us: round(f64::from(status.timing.compute_p99_us), 2),
        cycle_compute_max_us: round(f64::from(status.timing.compute_max_us), 2),
        tick_period_p99_us: round(f64::from(status.timing.period_p99_us), 1),
        tick_period_max_us: round(f64::from(status.timing.period_max_us), 1),
        estimate_age_p99_ms: round(f64::from(status.timing.estimate_age_p99_ms), 2),
        estimate_age_max_ms: round(f64::from(status.timing.estimate_age_max_ms), 2),
        deadline_misses: u64::from(status.timing.deadline_misses),
        rt_priority_granted: status.flags & ControllerStatus::FLAG_RT_PRIORITY != 0,
        memory_locked: status.flags & ControllerStatus::FLAG_MEMORY_LOCKED != 0,
        error,
        fault,
        fault_time_s: controller_fault.map(|_| round(status.fault_time_ns as f64 * 1e-9, 3)),
        end_decided_s: watch.decided_ns.map(|ns| round(ns as f64 * 1e-9, 3)),
        recovery_s: recovered
            .map(|r| round(status.time_ns.saturating_sub(r.died_ns) as f64 * 1e-9, 3)),
        recovery_poured_ml: recovered
            .and_then(|r| r.volume_ml)
            .map(|v| round(volume_ml - v, 1)),
        predicted_volume_ml_flow: round(f64::from(status.model_poured_ml), 1),
        predicted_volume_ml_vision: container
            .filter(|_| vision_seen)
            .map(|c| round(c.volume_ml_at(f64::from(status.liquid_level) * 100.0), 1)),
        run_dir: None,
        scale_readings_ml: watch
            .readings
            .iter()
            .map(|r| round(self::volume_ml(r), 1))
            .collect(),
        predicted_volume_ml_calibrated: None,
        calibration_file: None,
        predicted_volume_ml_calibrated_flow: None,
        topped_up: status.topped_up(),
        predicted_volume_ml_vision_glass: None,
        glass_file: None,
        camera: p.camera.clone(),
        interrupted: signalled,
        short_of_target_pct: None,
    };
    summary.short_of_target_pct = crate::report::short_of_target(
        &summary.outcome,
        summary.level_settled,
        summary.target_pct,
        summary.final_level_pct_vision,
    )
    .map(|short| round(short, 2));
    summary.glass_file = measured_glass(&p.glass, &p.container, p.perturb).map(|(glass, path)| {
        summary.predicted_volume_ml_vision_glass = summary
            .predicted_volume_ml_vision
            .map(|v| round(glass.volume_ml(v), 1));
        path.display().to_string()
    });
    let calibration = match &p.calibration {
        CalibrationChoice::File(path) => Some(path.clone()),
        CalibrationChoice::Saved => crate::calibration::default_path(&p.drink)
            .ok()
            .filter(|path| path.is_file()),
        CalibrationChoice::Off => None,
    };
    if let Some(path) = &calibration {
        // A calibration that cannot be read costs its figure, said in one
        // line; a pour outside its tilts has none.
        match crate::calibration::Calibration::load(path) {
            Ok(c) => {
                summary.predicted_volume_ml_calibrated =
                    c.volume_ml_at(summary.max_tilt_deg).map(|v| round(v, 1));
                // The can drains as the cell's rt-control's can model
                // does (`rt-control --limits`).
                let tilts: Vec<(f64, f64)> = series
                    .rows()
                    .iter()
                    .map(|r| (r.time_s, r.tilt_deg))
                    .collect();
                match Catalogue::limits_of(control_bin, p.controller_config.as_deref()) {
                    Ok(l) => {
                        let can = crate::calibration::CanModel {
                            fill_ml: l.can_fill_ml,
                            flow_start_tilt_deg: l.can_flow_start_tilt_deg,
                            drain_time_s: l.drain_time_ms as f64 * 1e-3,
                        };
                        summary.predicted_volume_ml_calibrated_flow =
                            Some(round(c.poured_ml_over(&tilts, &can), 1));
                    }
                    Err(e) => eprintln!("pour: no can model for the calibrated outflow: {e}"),
                }
                summary.calibration_file = Some(path.display().to_string());
            }
            Err(e) => eprintln!("pour: the volume calibration was not used: {e}"),
        }
    }
    if let Some(root) = &p.runs_dir {
        // The pour is over and the can upright: a folder that cannot be
        // written costs the record, not the result.
        let written = run_folder::create(root, &summary).and_then(|dir| {
            summary.run_dir = Some(dir.display().to_string());
            run_folder::write(&dir, &summary, &series).map(|()| dir)
        });
        if let Err(e) = written {
            summary.run_dir = None;
            eprintln!("pour: the run folder was not written: {e}");
        }
    }
    Ok(summary)
}

/// The measured glass `choice` names (or `container`'s saved one) and its
/// file, when it is the glass of a pour into `container` in world
/// `perturb`; one that cannot be read or is of another glass is said in
/// one line and costs its figure.
pub fn measured_glass(
    choice: &CalibrationChoice,
    container: &str,
    perturb: u64,
) -> Option<(crate::glass::Glass, std::path::PathBuf)> {
    let path = match choice {
        CalibrationChoice::File(path) => path.clone(),
        CalibrationChoice::Saved => crate::glass::default_path(container)
            .ok()
            .filter(|path| path.is_file())?,
        CalibrationChoice::Off => return None,
    };
    match crate::glass::Glass::load(&path) {
        Ok(glass) => match glass.mismatch(container, perturb) {
            None => Some((glass, path)),
            Some(why) => {
                eprintln!(
                    "pour: the measured glass {} was not used: {why}",
                    path.display()
                );
                None
            }
        },
        Err(e) => {
            eprintln!("pour: the measured glass was not used: {e}");
            None
        }
    }
}

/// The live bar on a terminal: the scale's level toward the target.
fn progress_bar(target_pct: f64) -> ProgressBar {
    let bar = ProgressBar::new(target_pct.round().max(1.0) as u64);
    // A template that does not parse is this file's bug: the default one
    // then, never a panic.
    if let Ok(style) = ProgressStyle::with_template("{bar:30.cyan/blue} {pos:>3}/{len} %  {msg}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// A child that exited before the pour was over.
#[derive(Debug)]
struct Death {
    name: &'static str,
    /// How it ended ("signal 9", "exit status 3").
    how: String,
    kind: DeathKind,
}

/// What a child's death means for the pour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DeathKind {
    /// Perception: the pour is aborted upright.
    Perception,
    /// rt-control: a recovery controller takes over.
    RtControl,
    /// pour-sim, or rt-control's own word that the robot's clock stopped.
    RobotLost,
}

impl DeathKind {
    /// The outcome and fault it stands for in `--json`.
    fn name(self) -> &'static str {
        match self {
            DeathKind::Perception => "perception_died",
            DeathKind::RtControl => "rt_control_died",
            DeathKind::RobotLost => "robot_lost",
        }
    }
}

/// rt-control died mid-pour; a recovery controller took over.
#[derive(Debug, Clone, Copy)]
struct Recovery {
    /// Robot clock at the death (the newest scale reading's), ns.
    died_ns: u64,
    /// The scale's volume then, ml.
    volume_ml: Option<f64>,
}

/// The scale's volume: mass / density (what a real scale gives), ml.
fn volume_ml(reading: &ScaleReading) -> f64 {
    f64::from(reading.mass_g) / f64::from(reading.density_g_ml)
}

/// The one line the operator gets when a pour did not end `done`.
fn operator_line(
    died: Option<&Death>,
    fault: Option<Fault>,
    finished_outcome: Option<Outcome>,
    controller_outcome: &str,
    can_upright: bool,
    recovery_poured_ml: Option<f64>,
) -> String {
    let can = if can_upright {
        "the can upright"
    } else {
        "the can NOT upright"
    };
    match (died, fault) {
        (Some(d), _) if d.kind == DeathKind::RobotLost => format!(
            "{} died ({}): the robot is lost; stopped rt-control and perception",
            if d.name == "pour-sim" {
                "pour-sim (the robot)"
            } else {
                "the robot's clock"
            },
            d.how
        ),
        (Some(d), _) if d.kind == DeathKind::RtControl => format!(
            "rt-control died ({}) mid-pour; a recovery controller took over{}, {can}",
            d.how,
            recovery_poured_ml.map_or(String::new(), |ml| format!(
                " ({ml:.1} ml poured meanwhile)"
            )),
        ),
        (Some(d), _) => format!(
            "{} died ({}); the pour was stopped ({controller_outcome}), {can}",
            d.name, d.how
        ),
        (None, Some(f)) => format!(
            "the pour was stopped ({controller_outcome}): {}; {can}",
            f.describe()
        ),
        (None, None) => match finished_outcome {
            Some(o) => format!(
                "the pour ended {controller_outcome}: {}; {can}",
                o.explain()
            ),
            None => format!("the pour ended {controller_outcome}, {can}"),
        },
    }
}

/// Waits (wall time, until `deadline`) for `ready`, while no child has
/// exited and no signal came.
fn wait_until(
    node: &Node<ipc::Service>,
    cell: &mut Cell,
    deadline: Instant,
    ready: impl Fn() -> bool,
) -> Result<()> {
    while !ready() {
        if let Some((name, st)) = cell.exited() {
            bail!("{name} exited during start-up ({})", describe(st));
        }
        if Instant::now() > deadline {
            bail!("the cell did not connect within {} s", STARTUP.as_secs());
        }
        if node.wait(Duration::from_millis(5)).is_err() {
            bail!("interrupted during start-up");
        }
    }
    Ok(())
}

fn round(value: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (value * k).round() / k
}

/// The can is upright by the robot's own measurement in `status`.
fn upright(status: &ControllerStatus) -> bool {
    f64::from(status.tilt_rad).abs() < UPRIGHT_RAD
}

/// Another live `pour` cell on the same instance would share its services.
fn refuse_if_running(instance: &Instance) -> Result<()> {
    // This user's private config, as every node of the cell uses: never
    // iceoryx2's own look-up of config files.
    let config = shared_types::shm_access::config()?;
    let ours = format!("@{}", instance.name());
    let mut live = Vec::new();
    let me = std::process::id();
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = state {
            if let Some(details) = view.details() {
                let name = details.name().as_str().to_string();
                let pid = view
                    .id()
                    .pid::<ipc::Service>()
                    .map_or(0, |p| p.value() as u32);
                if name.ends_with(&ours) && pid != me {
                    live.push(format!("{name} (pid {pid})"));
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    if live.is_empty() {
        Ok(())
    } else {
        bail!(
            "another pour cell is running on instance '{}': {}; stop it or use --instance",
            instance.name(),
            live.join(", ")
        )
    }
}

/// What the launcher has seen so far.
#[derive(Debug, Default)]
struct Watch {
    schedule: Option<Schedule>,
    /// The robot's clock as last reported by rt-control, ns.
    clock_ns: u64,
    status: Option<ControllerStatus>,
    /// The first status of the current request that said `Finished`.
    finished_status: Option<ControllerStatus>,
    /// The newest status of any request (a process that died before its
    /// request was taken up still leaves one).
    last_status_any: Option<ControllerStatus>,
    /// Robot clock at the first status of the current request with its
    /// outcome decided, ns.
    decided_ns: Option<u64>,
    scale: Option<ScaleReading>,
    /// Estimates by capture time, newest last (a few seconds' worth).
    estimates: std::collections::VecDeque<LevelEstimate>,
    /// The scale at (or just after) the controller's `Finished`.
    final_reading: Option<ScaleReading>,
    /// Scale readings that came in before the `Finished` status did (the
    /// two services are not ordered with each other).
    early_readings: std::collections::VecDeque<ScaleReading>,
    /// Readings of the settled glass wanted, and those taken: the first at
    /// or after the end, then one every `READING_INTERVAL_NS`.
    readings_wanted: usize,
    readings: Vec<ScaleReading>,
}

/// Scale readings kept while the controller's end is not yet known (a few
/// seconds at 100 Hz).
const READINGS_KEPT: usize = 512;

impl Watch {
    fn status_seen(&mut self, s: ControllerStatus) {
        self.status = Some(s);
        if s.stage() != Some(Stage::Finished) {
            // The controller took the request up again (a recovery
            // controller's abort after clearing a reflex): not over yet.
            self.finished_status = None;
            self.final_reading = None;
        }
        if s.outcome() == Some(Outcome::Pending) {
            // Undecided again: the controller tops up on its second look.
            self.decided_ns = None;
        } else if self.decided_ns.is_none() {
            self.decided_ns = Some(s.time_ns);
        }
        if self.finished_status.is_none() && s.stage() == Some(Stage::Finished) {
            self.finished_status = Some(s);
        }
        self.pick_final_reading();
    }

    /// A new request went out: forget how the last one ended.
    fn restart(&mut self) {
        self.status = None;
        self.decided_ns = None;
        self.finished_status = None;
        self.final_reading = None;
        self.readings.clear();
    }

    /// The controller's first `Finished` status (later ones repeat it every
    /// 10 ms), once it has come.
    fn finished(&self) -> Option<ControllerStatus> {
        self.finished_status
    }

    /// Perception has shown a present, transparent container in every
    /// estimate of the last `steady_ns` of robot time.
    fn glass_seen_since(&self, steady_ns: u64) -> bool {
        let Some(newest) = self.estimates.back() else {
            return false;
        };
        let from = newest.capture_time_ns.saturating_sub(steady_ns);
        let recent: Vec<_> = self
            .estimates
            .iter()
            .filter(|e| e.capture_time_ns >= from)
            .collect();
        recent.len() >= GLASS_STEADY_FRAMES
            && recent
                .iter()
                .all(|e| e.container_present && e.container_transparent)
            && self
                .estimates
                .front()
                .is_some_and(|e| e.capture_time_ns < from)
    }

    fn scale_seen(&mut self, r: ScaleReading) {
        self.scale = Some(r);
        if self.early_readings.len() >= READINGS_KEPT {
            self.early_readings.pop_front();
        }
        self.early_readings.push_back(r);
        self.pick_final_reading();
    }

    /// The first reading at or after the controller's end, and the
    /// readings of the settled glass after it.
    fn pick_final_reading(&mut self) {
        let Some(end_ns) = self.finished().map(|s| s.time_ns) else {
            return;
        };
        if self.final_reading.is_none() {
            self.final_reading = self
                .early_readings
                .iter()
                .find(|r| r.time_ns >= end_ns)
                .copied();
        }
        while self.readings.len() < self.readings_wanted {
            let due_ns = end_ns + self.readings.len() as u64 * READING_INTERVAL_NS;
            match self.early_readings.iter().find(|r| r.time_ns >= due_ns) {
                Some(r) => self.readings.push(*r),
                None => break,
            }
        }
    }

    fn estimate_seen(&mut self, e: LevelEstimate) {
        if self.estimates.len() >= ESTIMATES_KEPT {
            self.estimates.pop_front();
        }
        self.estimates.push_back(e);
    }

    fn sim_time_s(&self) -> f64 {
        self.clock_ns as f64 * 1e-9
    }

    /// The progress line for a terminal's bar.
    fn show_progress(&self, bar: &ProgressBar) {
        let Some(s) = self.status else { return };
        let stage = s.stage().map_or("?", Stage::name);
        let scale_pct = self.scale.map_or(0.0, |r| r.truth_scale_level * 100.0);
        bar.set_position(scale_pct.max(0.0).round() as u64);
        bar.set_message(format!(
            "t {:6.2} s  {:<13} tilt {:5.1} deg  level {:5.1} %  foam top {:5.1} %",
            self.sim_time_s(),
            stage,
            f64::from(s.tilt_rad).to_degrees(),
            f64::from(s.liquid_level) * 100.0,
            f64::from(s.foam_top_level) * 100.0,
        ));
    }

    /// One plain progress line (output that is not a terminal).
    fn print_progress(&self) {
        let Some(s) = self.status else { return };
        let stage = s.stage().map_or("?", Stage::name);
        let scale = self.scale.map_or(0.0, |r| r.truth_scale_level * 100.0);
        let line = format!(
            "t {:6.2} s  {:<13} tilt {:5.1} deg  level {:5.1} %  foam top {:5.1} %  scale {:5.1} %  spill {:4.1} ml",
            self.sim_time_s(),
            stage,
            f64::from(s.tilt_rad).to_degrees(),
            f64::from(s.liquid_level) * 100.0,
            f64::from(s.foam_top_level) * 100.0,
            scale,
            self.scale.map_or(0.0, |r| r.truth_spill_ml),
        );
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, "{line}");
        let _ = err.flush();
    }
}

/// True for the outcome that counts as a normal finish.
pub fn succeeded(summary: &Summary) -> bool {
    summary.outcome == Outcome::Done.name()
}
