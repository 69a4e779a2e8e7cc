//! The cell in one thread. Not the product path (that is four processes):
//! a diagnostic that shows every tick, for tuning and for finding out why a
//! pour went wrong.

use perception::{Estimator, Rgb8};
use rt_control::{q7_from_tilt, Controller, ControllerConfig, Inputs, Outputs};
use shared_types::{FixedName, LevelEstimate, PourRequest, Stage};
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
    pub final_level: f64,
    pub final_vision: f32,
    pub spill_ml: f64,
    pub pour_time_s: f64,
    pub trace: Vec<Sample>,
}

/// Runs one pour in-process.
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
    let drink = Drink::load(drink).expect("drink");
    let container = Container::load(container).expect("container");
    let mut wc = WorldConfig::new(drink, container.clone());
    wc.perturbation = Perturbation::draw(perturb);
    let mut world = World::new(wc).expect("world");
    let look = container.as_ref().map(container_look);
    let camera = camera.perturbed(perturb);
    let mut renderer = Renderer::new(&camera, look.as_ref(), seed);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let (w, h) = renderer.size();
    let mut estimator = Estimator::new().with_intrinsics(perception::Intrinsics {
        focal_px: camera.image.focal_px as f32,
        cx_px: w as f32 / 2.0,
        cy_px: h as f32 / 2.0,
    });
    let mut controller = Controller::new(config).expect("config");
    let mut outputs = Outputs::default();
    let mut arm = Arm::new();
    let mut pending: std::collections::VecDeque<(u64, LevelEstimate)> = Default::default();
    let mut latest = None;
    let mut trace = Vec::new();
    let mut next_frame = 0u64;
    let mut finished_at = None;
    let latency_ticks = 25;
    let name = |s: &str| FixedName::new(s).expect("name");
    for tick in 0..240_000u64 {
        let time_ns = tick * 1_000_000;
        while pending.front().is_some_and(|(t, _)| *t <= tick) {
            latest = pending.pop_front().map(|(_, e)| e);
        }
        let request =
            (tick == 1).then(|| PourRequest::pour(1, target as f32, name("x"), name("y")));
        let inputs = Inputs {
            time_ns,
            tilt_rad: arm.tilt_rad(),
            arm_faults: arm.fault_bits(),
            estimate: latest,
            request,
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
        arm.command(q7_from_tilt(outputs.tilt_cmd_rad));
        let _ = POUR_JOINT;
        world.step(1e-3, arm.tilt_rad());
        if tick >= (next_frame as f64 * 1000.0 / 60.0).round() as u64 {
            renderer.render(&scene_of(&world), &mut frame);
            let e = estimator.estimate(
                &Rgb8::new(w, h, &frame).expect("frame"),
                next_frame,
                time_ns,
            );
            if let Some(dir) = std::env::var_os("TWIN_DUMP_JUMPS") {
                let previous = pending
                    .back()
                    .map_or(e.liquid_level, |(_, p)| p.liquid_level);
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
            pending.push_back((tick + latency_ticks, e));
            next_frame += 1;
        }
        if tick % 100 == 0 {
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
        if controller.stage() == Stage::Finished && finished_at.is_none() {
            finished_at = Some(tick);
        }
        if finished_at.is_some_and(|t| {
            tick > t + 3000 && world.foam_top_fraction() - world.level_fraction() < 0.003
        }) {
            break;
        }
    }
    TwinRun {
        outcome: controller.outcome().name().to_string(),
        final_level: world.level_fraction(),
        final_vision: latest.map_or(0.0, |e| e.liquid_level),
        spill_ml: world.spill().missed_ml + world.spill().overflow_ml,
        pour_time_s: f64::from(outputs.status.pour_time_ms) / 1000.0,
        trace,
    }
}
