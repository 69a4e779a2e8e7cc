//! `pour sim`: one simulated pour through the four processes, end to end.

use crate::report::Summary;
use crate::supervisor::{binary_dir, describe, sibling, Cell};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shared_types::{
    ControllerStatus, FixedName, Instance, LevelEstimate, Outcome, PourRequest, ScaleReading,
    Stage, Validate,
};
use sim::container::Container;
use sim::drink::Drink;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Sim time after which a pour gives up (abort, can upright), s: a beer
/// under a long-lived head takes up to four minutes.
pub const MAX_SIM_S: f64 = 480.0;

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
    /// Wait this long in sim time after the can is upright, for the liquid
    /// in flight to land and the foam to settle, before reading the scale.
    pub settle_s: f64,
    /// Camera placement (a name from the camera data files).
    pub camera: String,
    /// Perturbation seed of the world (0: nominal).
    pub perturb: u64,
    /// Scripted changes of the scene (a scenario name).
    pub scenario: String,
    /// How long (sim s) to wait for the operator to place a glass.
    pub wait_for_glass_s: f64,
}

/// How long the children get to connect to each other, wall time.
const STARTUP: Duration = Duration::from_secs(30);
/// After Ctrl-C, how long (wall) the can gets to come upright.
const ABORT_GRACE: Duration = Duration::from_secs(10);
/// Foam thinner than this (fraction of container height) counts as settled.
const FOAM_SETTLED: f64 = 0.003;
/// A glass must be seen this long (sim ns) before the request goes again.
const GLASS_STEADY_NS: u64 = 1_000_000_000;
/// Estimates the launcher keeps for the final vision level.
const ESTIMATES_KEPT: usize = 512;
/// The final vision level is from a frame this much older than the final
/// scale reading (sim ns).
const VISION_MARGIN_NS: u64 = 100_000_000;
/// Longest wait for the foam after the can is upright, sim s.
const FOAM_WAIT_MAX_S: f64 = 60.0;

/// Checks the request against the data files; the error names what exists.
pub fn check_request(p: &SimPour) -> Result<(Drink, Option<Container>)> {
    let drink = Drink::load(&p.drink).map_err(|e| anyhow!("{e}"))?;
    let container = Container::load(&p.container).map_err(|e| anyhow!("{e}"))?;
    sim::camera::CameraConfig::load(&p.camera).map_err(|e| anyhow!("{e}"))?;
    sim::scenario::Scenario::parse(&p.scenario).map_err(|e| anyhow!("{e}"))?;
    if !(p.target_pct > 0.0 && p.target_pct <= 100.0) {
        bail!(
            "target {} % is outside 0-100 (exclusive of 0)",
            p.target_pct
        );
    }
    Ok((drink, container))
}

/// Runs the pour and returns its summary (the outcome says how it ended).
pub fn run(p: &SimPour) -> Result<Summary> {
    let started = Instant::now();
    let (_drink, container) = check_request(p)?;
    let dir = binary_dir();
    let sim_bin = sibling(&dir, "pour-sim")?;
    let perception_bin = sibling(&dir, "perception")?;
    let control_bin = sibling(&dir, "rt-control")?;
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
    let status_topic = instance.controller_status(&node)?;
    let status = status_topic.subscriber_builder().create()?;
    let scale = instance
        .scale_readings(&node)?
        .subscriber_builder()
        .create()?;
    let estimates = instance
        .level_estimates(&node)?
        .subscriber_builder()
        .create()?;

    let mut cell = Cell::default();
    let common = vec!["--instance".to_string(), p.instance.clone()];
    let mut sim_args = common.clone();
    sim_args.extend([
        "--drink".into(),
        p.drink.clone(),
        "--container".into(),
        p.container.clone(),
        "--seed".into(),
        p.seed.to_string(),
        "--camera".into(),
        p.camera.clone(),
        "--perturb".into(),
        p.perturb.to_string(),
        "--scenario".into(),
        p.scenario.clone(),
    ]);
    if p.realtime {
        sim_args.push("--realtime".into());
    }
    // Perception is told the camera's focal length, as a RealSense
    // reports its intrinsics; nothing else about the scene.
    let camera = sim::camera::CameraConfig::load(&p.camera).map_err(|e| anyhow!("{e}"))?;
    let mut perception_args = common.clone();
    perception_args.extend(["--focal-px".to_string(), camera.image.focal_px.to_string()]);
    cell.spawn("rt-control", &control_bin, &common)?;
    cell.spawn("perception", &perception_bin, &perception_args)?;
    cell.spawn("pour-sim", &sim_bin, &sim_args)?;

    // Barrier: rt-control listens for requests and pour-sim is publishing.
    let deadline = Instant::now() + STARTUP;
    let requests_topic = instance.pour_requests(&node)?;
    let scale_topic = instance.scale_readings(&node)?;
    while requests_topic.dynamic_config().number_of_subscribers() == 0
        || scale_topic.dynamic_config().number_of_publishers() == 0
    {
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
    let phase = |what: &str| {
        if std::env::var_os("POUR_TRACE").is_some() {
            eprintln!(
                "pour: {:7.3} s wall: {what}",
                started.elapsed().as_secs_f64()
            );
        }
    };
    phase("cell connected");
    let mut request_id = 1;
    let name = |s: &str| FixedName::new(s).ok_or_else(|| anyhow!("name '{s}' is too long"));
    let request = PourRequest::pour(
        request_id,
        (p.target_pct / 100.0) as f32,
        name(&p.drink)?,
        name(&p.container)?,
    );
    requests.send_copy(request)?;
    // The pre-pour dialogue: a missing or opaque container ends the request
    // with NoContainer / OpaqueContainer; the operator is asked to fix it
    // and the request goes again once perception sees a glass.
    let mut waiting_for_glass: Option<(Outcome, u64)> = None;
    let mut died: Option<(&'static str, String)> = None;
    let mut gave_up_on_glass = false;

    let mut watch = Watch::default();
    let mut aborting: Option<Instant> = None;
    let mut last_progress = Instant::now();
    let mut next_progress_s = 0.0;
    let interactive = std::io::stderr().is_terminal();
    loop {
        let interrupted = node.wait(Duration::from_millis(2)).is_err();
        if interrupted && aborting.is_none() {
            eprintln!("pour: interrupted, bringing the can upright");
            requests.send_copy(PourRequest::abort(request_id))?;
            aborting = Some(Instant::now());
        }
        while let Some(s) = status.receive()? {
            if s.validate().is_ok() && s.request_id == request_id {
                watch.status_seen(*s);
            }
        }
        while let Some(r) = scale.receive()? {
            if r.validate().is_ok() && watch.final_reading.is_none() {
                watch.scale_seen(*r);
                // The first reading that meets the end condition is the
                // result: chosen by sim time, so the same under a seed.
                let fixable = watch.status.is_some_and(|s| {
                    matches!(
                        s.outcome(),
                        Some(Outcome::NoContainer | Outcome::OpaqueContainer)
                    )
                });
                if let Some(done_s) = watch
                    .finished_at_s()
                    .filter(|_| !fixable || gave_up_on_glass)
                {
                    let waited = r.time_ns as f64 * 1e-9 - done_s;
                    let foam = f64::from(r.truth_foam_top_level - r.truth_level);
                    if waited >= p.settle_s && (foam < FOAM_SETTLED || waited >= FOAM_WAIT_MAX_S) {
                        watch.final_reading = Some(*r);
                    }
                }
            }
        }
        while let Some(e) = estimates.receive()? {
            if e.validate().is_ok() {
                watch.estimate_seen(*e);
            }
        }
        if died.is_none() {
            if let Some((name, st)) = cell.exited() {
                died = Some((name, describe(st)));
                if name == "perception" && aborting.is_none() {
                    // The controller and the robot still run: bring the can
                    // upright before stopping them.
                    requests.send_copy(PourRequest::abort(request_id))?;
                    aborting = Some(Instant::now());
                } else {
                    break;
                }
            }
        }
        let progress_due = if interactive {
            last_progress.elapsed() > Duration::from_millis(200)
        } else {
            watch.sim_time_s() >= next_progress_s
        };
        if p.progress && progress_due {
            last_progress = Instant::now();
            next_progress_s = watch.sim_time_s() + 1.0;
            watch.print_progress(interactive);
        }
        let sim_s = watch.sim_time_s();
        if let Some(a) = aborting {
            if watch.finished() || a.elapsed() > ABORT_GRACE {
                break;
            }
            continue;
        }
        if watch.final_reading.is_some() {
            break;
        }
        if let Some(s) = watch.status.filter(|s| s.stage() == Some(Stage::Finished)) {
            let fixable = matches!(
                s.outcome(),
                Some(Outcome::NoContainer | Outcome::OpaqueContainer)
            );
            if fixable && waiting_for_glass.is_none() && aborting.is_none() && !gave_up_on_glass {
                let asked = s.outcome().unwrap_or(Outcome::NoContainer);
                eprintln!(
                    "pour: {}",
                    if asked == Outcome::NoContainer {
                        "no container in view: please place a transparent cup under the can"
                    } else {
                        "the container is not transparent, its level cannot be seen: please use a glass"
                    }
                );
                waiting_for_glass = Some((asked, s.time_ns));
            }
        }
        if let Some((asked, since_ns)) = waiting_for_glass {
            let now_ns = watch.scale.map_or(0, |r| r.time_ns);
            if watch.glass_seen_since(GLASS_STEADY_NS) {
                request_id += 1;
                requests.send_copy(PourRequest {
                    request_id,
                    ..request
                })?;
                watch.restart();
                waiting_for_glass = None;
            } else if now_ns.saturating_sub(since_ns) > (p.wait_for_glass_s * 1e9) as u64 {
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
    if p.progress && interactive {
        eprintln!();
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
    if let Some((name, status)) = died {
        let upright = watch
            .scale
            .is_some_and(|r| f64::from(r.truth_tilt_rad).abs().to_degrees() < 1.0);
        bail!(
            "{name} died ({status}); stopped the others{}",
            if upright { ", the can upright" } else { "" }
        );
    }
    let status = watch
        .status
        .ok_or_else(|| anyhow!("rt-control never reported"))?;
    let reading = watch
        .final_reading
        .or(watch.scale)
        .ok_or_else(|| anyhow!("pour-sim never reported the scale"))?;
    let outcome = match (status.stage(), status.outcome()) {
        (Some(Stage::Finished), Some(o)) => o.name().to_string(),
        (Some(stage), _) if aborting.is_some() => {
            format!("aborted_in_{}", stage.name().replace('-', "_"))
        }
        (Some(stage), _) => format!("unfinished_{}", stage.name().replace('-', "_")),
        _ => "unknown".to_string(),
    };
    let volume_ml = f64::from(reading.mass_g) / f64::from(reading.density_g_ml);
    let level_pct = container
        .as_ref()
        .map_or(0.0, |c| c.level_fraction(volume_ml) * 100.0);
    Ok(Summary {
        drink: p.drink.clone(),
        container: p.container.clone(),
        target_pct: p.target_pct,
        final_level_pct_vision: watch.final_vision_pct(reading.time_ns),
        final_level_pct_scale: round(level_pct, 2),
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
        max_tilt_deg: round(watch.max_tilt_rad.to_degrees(), 2),
        upright: f64::from(reading.truth_tilt_rad).abs().to_degrees() < 1.0,
        outcome,
        seed: p.seed,
        realtime: p.realtime,
    })
}

fn round(value: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (value * k).round() / k
}

/// Another live `pour` cell on the same instance would share its services.
fn refuse_if_running(instance: &Instance) -> Result<()> {
    let config = iceoryx2::config::Config::global_config();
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
    status: Option<ControllerStatus>,
    scale: Option<ScaleReading>,
    /// Estimates by capture time, newest last (a few seconds' worth).
    estimates: std::collections::VecDeque<LevelEstimate>,
    finished_at_ns: Option<u64>,
    final_reading: Option<ScaleReading>,
    max_tilt_rad: f64,
}

impl Watch {
    fn status_seen(&mut self, s: ControllerStatus) {
        self.status = Some(s);
    }

    /// A new request went out: forget how the last one ended.
    fn restart(&mut self) {
        self.status = None;
        self.finished_at_ns = None;
    }

    /// Perception has shown a present, transparent container in every
    /// estimate of the last `steady_ns` of sim time.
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
        recent.len() >= 10
            && recent
                .iter()
                .all(|e| e.container_present && e.container_transparent)
            && self
                .estimates
                .front()
                .is_some_and(|e| e.capture_time_ns < from)
    }

    fn scale_seen(&mut self, r: ScaleReading) {
        self.max_tilt_rad = self.max_tilt_rad.max(f64::from(r.truth_tilt_rad));
        self.scale = Some(r);
        if self.finished_at_ns.is_none() && self.finished() {
            self.finished_at_ns = Some(r.time_ns);
        }
    }

    fn estimate_seen(&mut self, e: LevelEstimate) {
        if self.estimates.len() >= ESTIMATES_KEPT {
            self.estimates.pop_front();
        }
        self.estimates.push_back(e);
    }

    fn finished(&self) -> bool {
        self.status
            .is_some_and(|s| s.stage() == Some(Stage::Finished))
    }

    fn finished_at_s(&self) -> Option<f64> {
        self.finished_at_ns.map(|ns| ns as f64 * 1e-9)
    }

    fn sim_time_s(&self) -> f64 {
        self.scale.map_or(0.0, |r| r.time_ns as f64 * 1e-9)
    }

    /// The newest valid estimate captured at least `VISION_MARGIN_NS`
    /// before `time_ns`: in lockstep it has surely arrived by then.
    fn final_vision_pct(&self, time_ns: u64) -> Option<f64> {
        self.estimates
            .iter()
            .rev()
            .find(|e| e.level_valid() && e.capture_time_ns + VISION_MARGIN_NS <= time_ns)
            .map(|e| round(f64::from(e.liquid_level) * 100.0, 2))
    }

    fn print_progress(&self, interactive: bool) {
        let Some(s) = self.status else { return };
        let stage = s.stage().map_or("?", Stage::name);
        let scale = self.scale.map_or(0.0, |r| f64::from(r.truth_level) * 100.0);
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
        if interactive {
            let _ = write!(err, "\r{line}");
        } else {
            let _ = writeln!(err, "{line}");
        }
        let _ = err.flush();
    }
}

/// True for the outcome that counts as a normal finish.
pub fn succeeded(summary: &Summary) -> bool {
    summary.outcome == Outcome::Done.name()
}
