//! Perception's per-frame cost on one core: the fault check and the
//! classical estimator (`perception::pipeline::FramePipeline`, what the
//! process runs on every frame), over pour frames of every drink and
//! camera: a pour's levels rendered by pour-sim's renderer (reference
//! frames of the empty cup, then the level rising 25-80 % with the stream
//! falling in and, for the drinks that make one, a head), 640x480.
//!
//! `cargo bench -p tests --bench estimate`; with `POUR_BENCH_FRAMES=DIR`
//! also over a recording (`pour sim --record DIR`). Prints a Markdown table
//! of p50 / p99 / max per drink and camera, and over all: wall time, and
//! the thread's CPU time (the same without the shared machine's other
//! processes taking the core away).

use perception::container::Intrinsics;
use perception::pipeline::FramePipeline;
use perception::source::{DirSource, FrameSource};
use perception::Rgb8;
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, CameraConfig, Renderer, Scene, Stream};
use std::time::Instant;

/// Frames of the empty cup first (the estimator gathers its reference).
const REFERENCE_FRAMES: u64 = 6;
/// Levels of the sweep, twentieths of the cup's height (25-80 %).
const LEVELS: std::ops::RangeInclusive<u64> = 5..=16;
/// Frames rendered at each level (the stream on every other one).
const FRAMES_PER_LEVEL: u64 = 8;
/// A head on the drinks that foam, m.
const FOAM_M: f64 = 0.008;

fn pin_to_one_core() {
    // One core, as the goal states it; the other is left to the rest of
    // the machine (the bench does not measure contention).
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes
    // within it; sched_setaffinity reads it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(0, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            eprintln!("estimate bench: not pinned to one core (sched_setaffinity failed)");
        }
    }
}

/// This thread's CPU time, us: the estimator's own cost, without the
/// time the shared machine's other processes took the core away.
fn thread_cpu_us() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 * 1e6 + t.tv_nsec as f64 / 1e3
}

/// Wall and CPU time of one estimate, us.
#[derive(Debug, Clone, Copy)]
struct Cost {
    wall_us: f64,
    cpu_us: f64,
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, Cost) {
    let (cpu, wall) = (thread_cpu_us(), Instant::now());
    let out = f();
    let cost = Cost {
        wall_us: wall.elapsed().as_secs_f64() * 1e6,
        cpu_us: thread_cpu_us() - cpu,
    };
    (out, cost)
}

/// "p50 / p99 / max" of wall and of CPU time, ms, as table cells.
fn cells(costs: &[Cost]) -> String {
    let mut wall: Vec<f64> = costs.iter().map(|c| c.wall_us).collect();
    let mut cpu: Vec<f64> = costs.iter().map(|c| c.cpu_us).collect();
    let (a, b, c) = percentiles(&mut wall);
    let (d, e, f) = percentiles(&mut cpu);
    format!("{a:.2} | {b:.2} | {c:.2} | {d:.2} | {e:.2} | {f:.2}")
}

/// p50, p99, max of `us`, ms.
fn percentiles(us: &mut [f64]) -> (f64, f64, f64) {
    us.sort_by(f64::total_cmp);
    let at = |q: f64| us[((us.len() - 1) as f64 * q).round() as usize] / 1000.0;
    (at(0.5), at(0.99), at(1.0))
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        // `cargo test --benches` asks what there is: nothing to list.
        return;
    }
    pin_to_one_core();
    let container = Container::load("cup")
        .expect("the cup's data file")
        .expect("the cup is a container");
    let look = container_look(&container);
    let height_m = container.inner_height_m();
    let mut all_us = Vec::new();
    // The frames after the reference: what a pour's frames cost once the
    // empty cup has been measured.
    let mut pouring_us = Vec::new();
    println!("| drink | camera | frames | wall p50 ms | p99 | max | CPU p50 ms | p99 | max |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for &drink_name in Drink::list() {
        let drink = Drink::load(drink_name).expect("the drink's data file");
        let foams = drink.foam_per_ml.nominal > 0.0;
        for &camera_name in CameraConfig::list() {
            let camera = CameraConfig::load(camera_name).expect("the camera's data file");
            let mut renderer = Renderer::new(&camera, Some(&look), 1);
            let (w, h) = renderer.size();
            let mut frame = vec![0u8; renderer.frame_bytes()];
            let mut pipeline = FramePipeline::new(None);
            let intrinsics = Intrinsics::d435(w, h);
            let mut us = Vec::new();
            let mut seq = 0u64;
            let mut run = |scene: &Scene, renderer: &mut Renderer, us: &mut Vec<Cost>| {
                renderer.render(scene, &mut frame);
                let image = Rgb8::new(w, h, &frame).expect("a whole frame");
                let (estimate, cost) = timed(|| pipeline.estimate(&image, seq, 0, intrinsics));
                us.push(cost);
                std::hint::black_box(estimate).expect("a focal length");
                seq += 1;
            };
            let empty = Scene::of_drink(&drink, 0.0, 0.0, None);
            for _ in 0..REFERENCE_FRAMES {
                run(&empty, &mut renderer, &mut us);
            }
            for k in LEVELS {
                let liquid_m = height_m * k as f64 / 20.0;
                let foam_m = if foams {
                    (liquid_m + FOAM_M).min(height_m)
                } else {
                    liquid_m
                };
                for f in 0..FRAMES_PER_LEVEL {
                    let stream = (f % 2 == 1).then_some(Stream {
                        x_m: -0.01,
                        y_m: 0.0,
                        top_z_m: 0.15,
                        bottom_z_m: foam_m,
                        width_m: 0.004,
                    });
                    run(
                        &Scene::of_drink(&drink, liquid_m, foam_m, stream),
                        &mut renderer,
                        &mut us,
                    );
                }
            }
            all_us.extend_from_slice(&us);
            pouring_us.extend_from_slice(&us[REFERENCE_FRAMES as usize..]);
            println!(
                "| {drink_name} | {camera_name} | {} | {} |",
                us.len(),
                cells(&us)
            );
        }
    }
    println!("| all | all | {} | {} |", all_us.len(), cells(&all_us));
    println!(
        "| all, after the reference | all | {} | {} |",
        pouring_us.len(),
        cells(&pouring_us)
    );
    if let Some(dir) = std::env::var_os("POUR_BENCH_FRAMES") {
        let dir = std::path::PathBuf::from(dir);
        let mut source = DirSource::open(&dir).expect("POUR_BENCH_FRAMES: a recording");
        let mut pipeline = FramePipeline::new(None);
        let mut us = Vec::new();
        while let Some(frame) = source.next_frame().expect("a frame") {
            let image = frame.image.view();
            let (estimate, cost) =
                timed(|| pipeline.estimate(&image, frame.seq, 0, frame.intrinsics));
            us.push(cost);
            std::hint::black_box(estimate).expect("camera.json gives the focal length");
        }
        println!(
            "| recording {} | | {} | {} |",
            dir.display(),
            us.len(),
            cells(&us)
        );
    }
}
