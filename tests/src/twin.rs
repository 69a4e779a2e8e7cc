//! The cell in one thread. Not the product path (that is four processes):
//! a diagnostic that shows every tick, for tuning and for finding out why a
//! pour went wrong. It keeps the cell's [`Schedule`] exactly as pour-sim
//! and rt-control do (the same frame ticks, the same moment each estimate
//! becomes usable, through rt-control's own [`PendingEstimates`]), so a
//! twin run and a four-process run of the same seed pour alike.

use perception::{Estimator, Intrinsics, Rgb8};
use rt_control::{
    q7_from_tilt, tilt_from_q7, Controller, ControllerConfig, Inputs, Outputs, PendingEstimates,
};
use shared_types::schedule::MAX_POUR_SIM_S;
use shared_types::{Clock, FixedName, LevelEstimate, PourRequest, Schedule, Stage};
use sim::arm::{Arm, POUR_JOINT};
use sim::container::Container;
use sim::drink::Drink;
use sim::perturb::Perturbation;
use sim::render::{container_look, scene_of, CameraConfig, Renderer};
use sim::world::{World, WorldConfig};

/// One sample of the trace, every 100 ms of sim time.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub time_s: f64,
    pub stage: Stage,
    pub tilt_deg: f64,
    pub vision_level: f32,
    pub vision_foam: f32,
    pub truth_level: f64,
    pub truth_foam: f64,
    pub outflow_ml_s: f64,
    pub spill_ml: f64,
}

/// How a twin run ended.
#[derive(Debug, Clone)]
pub struct TwinRun {
    pub outcome: String,
    /// The simulator's level when the controller finished (truth).
    pub final_level: f64,
    /// The controller's last valid estimate when it finished.
    pub final_vision: f32,
    pub spill_ml: f64,
    pub pour_time_s: f64,
    pub trace: Vec<Sample>,
}

/// Ticks between two trace samples (100 ms).
const TRACE_EVERY_TICKS: u64 = 100;

/// What an observer of [`run_observed`] sees at every tick, right after the
/// controller's step and before the world moves on: the controller's view
/// and the simulator's truth at the same instant.
pub struct TickView<'a> {
    /// Robot clock, ns.
    pub time_ns: u64,
    /// The estimate the controller was given at this tick (the newest
    /// usable one).
    pub estimate: Option<LevelEstimate>,
    /// The controller after its step.
    pub controller: &'a Controller,
    /// What it wrote.
    pub outputs: &'a Outputs,
    /// The simulated world at `time_ns` (truth).
    pub world: &'a World,
}

/// Runs one pour in-process, until the controller finishes or the
/// launcher's sim-time limit.
#[allow(clippy::too_many_arguments)]
pub fn run(
    drink: &str,
    container: &str,
    camera: &CameraConfig,
    target: f64,
    seed: u64,
    perturb: u64,
    config: ControllerConfig,
) -> TwinRun {
    run_observed(
        drink,
        container,
        camera,
        target,
        seed,
        perturb,
        config,
        |_| {},
    )
}

/// [`run`], showing every tick to `observe`.
#[allow(clippy::too_many_arguments)]
pub fn run_observed(
    drink: &str,
    container: &str,
    camera: &CameraConfig,
    target: f64,
    seed: u64,
    perturb: u64,
    config: ControllerConfig,
    mut observe: impl FnMut(&TickView),
) -> TwinRun {
    let drink = Drink::load(drink).expect("drink");
    let perturbation = Perturbation::draw(perturb);
    // As pour-sim draws them: the container and the camera under the same
    // seed as the world.
    let container = Container::load(container)
        .expect("container")
        .map(|c| c.perturbed(&perturbation));
    let mut wc = WorldConfig::new(drink, container.clone());
    wc.perturbation = perturbation;
    let mut world = World::new(wc).expect("world");
    let look = container.as_ref().map(container_look);
    let camera = camera.perturbed(perturb);
    let schedule = Schedule::new(
        Clock::Lockstep,
        camera.image.frame_rate_hz,
        camera.perception_latency_ms(),
    )
    .expect("the camera file's frame rate");
    let mut renderer = Renderer::new(&camera, look.as_ref(), seed);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let (w, h) = renderer.size();
    // As pour-sim's frame header reports them.
    let mut estimator = Estimator::new().with_intrinsics(Intrinsics {
        focal_px: camera.image.focal_px as f32,
        cx_px: w as f32 / 2.0,
        cy_px: h as f32 / 2.0,
    });
    let mut controller = Controller::new(config).expect("config");
    let mut outputs = Outputs::default();
    let mut arm = Arm::new();
    let mut pending = PendingEstimates::new();
    let mut latest = None;
    let mut trace = Vec::new();
    let mut next_frame = 0u64;
    let name = |s: &str| FixedName::new(s).expect("name");
    let last_tick = (MAX_POUR_SIM_S * 1e9) as u64 / schedule.tick_ns;
    for tick in 0..last_tick {
        let time_ns = schedule.time_ns(tick);
        if let Some(usable) = pending.take_usable(Some(&schedule), time_ns) {
            latest = Some(usable);
        }
        let request =
            (tick == 0).then(|| PourRequest::pour(1, target as f32, name("x"), name("y")));
        let inputs = Inputs {
            time_ns,
            tilt_rad: tilt_from_q7(arm.joint_positions_rad()[POUR_JOINT]),
            arm_faults: arm.fault_bits(),
            estimate: latest,
            request,
            refused_request: None,
            fault: None,
        };
        let stage_before = controller.stage();
        controller.step(&inputs, &mut outputs);
        if std::env::var_os("TWIN_STAGES").is_some() && controller.stage() != stage_before {
            eprintln!(
                "{:.3} s: {} -> {} fit {:?} latest {:?}",
                tick as f64 * 1e-3,
                stage_before.name(),
                controller.stage().name(),
                controller.level_fit(),
                latest.map(|e| (e.frame_seq, e.liquid_level))
            );
        }
        observe(&TickView {
            time_ns,
            estimate: latest,
            controller: &controller,
            outputs: &outputs,
            world: &world,
        });
        arm.command(q7_from_tilt(outputs.tilt_cmd_rad));
        world.step(1e-3, arm.tilt_rad());
        if tick >= schedule.frame_tick(next_frame) {
            renderer.render(&scene_of(&world), &mut frame);
            let e = estimator.estimate(
                &Rgb8::new(w, h, &frame).expect("frame"),
                next_frame,
                time_ns,
            );
            if let Some(dir) = std::env::var_os("TWIN_DUMP_JUMPS") {
                let previous = latest.map_or(e.liquid_level, |p| p.liquid_level);
                if (e.liquid_level - previous).abs() > 0.05 {
                    let path = std::path::Path::new(&dir).join(format!("frame-{next_frame}.rgb"));
                    let _ = std::fs::write(&path, &frame);
                    eprintln!(
                        "jump {previous} -> {} at frame {next_frame}: {}",
                        e.liquid_level,
                        path.display()
                    );
                }
            }
            pending.push(e);
            next_frame += 1;
        }
        if tick % TRACE_EVERY_TICKS == 0 {
            trace.push(Sample {
                time_s: tick as f64 * 1e-3,
                stage: controller.stage(),
                tilt_deg: arm.tilt_rad().to_degrees(),
                vision_level: latest.map_or(0.0, |e| e.liquid_level),
                vision_foam: latest.map_or(0.0, |e| e.foam_top_level),
                truth_level: world.level_fraction(),
                truth_foam: world.foam_top_fraction(),
                outflow_ml_s: world.outflow_ml_s(),
                spill_ml: world.spill_ml(),
            });
        }
        if controller.stage() == Stage::Finished {
            break;
        }
    }
    TwinRun {
        outcome: controller.outcome().name().to_string(),
        final_level: world.level_fraction(),
        final_vision: outputs.status.liquid_level,
        spill_ml: world.spill().missed_ml + world.spill().overflow_ml,
        pour_time_s: f64::from(outputs.status.pour_time_ms) / 1000.0,
        trace,
    }
}
