//! `cargo run -p tests --example twin -- DRINK CONTAINER TARGET [SEED] [PERTURB] [CAMERA]`:
//! one pour in-process, with its trace every 100 ms.

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let drink = args.get(1).map_or("coke", String::as_str);
    let container = args.get(2).map_or("cup", String::as_str);
    let target: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.6);
    let seed: u64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1);
    let perturb: u64 = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(0);
    let camera = sim::camera::CameraConfig::load(args.get(6).map_or("1", String::as_str))
        .expect("camera 1, 2 or 3");
    let run = tests::twin::run(
        drink,
        container,
        &camera,
        target,
        seed,
        perturb,
        rt_control::ControllerConfig::default(),
    );
    let every: usize = std::env::var("TWIN_EVERY")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    for s in run.trace.iter().step_by(every) {
        println!(
            "{:6.1} {:<13} tilt {:5.1} vision {:5.3}/{:5.3} truth {:5.3}/{:5.3} flow {:5.1} spill {:4.1}",
            s.time_s, s.stage.name(), s.tilt_deg, s.vision_level, s.vision_foam, s.truth_level, s.truth_foam, s.outflow_ml_s, s.spill_ml
        );
    }
    println!(
        "outcome {} final {:.4} vision {:.4} spill {:.2} ml pour {:.1} s",
        run.outcome, run.final_level, run.final_vision, run.spill_ml, run.pour_time_s
    );
}
