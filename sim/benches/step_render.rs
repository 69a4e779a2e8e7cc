//! `cargo bench -p sim`: the cost of one second of sim time in pour-sim,
//! 1 kHz physics (`World::step`) plus the camera's frames (60 a second, on
//! the cell's schedule), on one core.
//!
//! A coke pour into the paper's cup, seen by each camera: the can tips to
//! 60 degrees over 2 s, holds, tips further, and comes back, so that frames
//! with a stream, a rising surface and foam are all timed. Prints the median
//! and 90th percentile of the wall time per sim second (the budget is
//! 100 ms).

use std::time::Instant;

use shared_types::schedule::DEFAULT_PERCEPTION_LATENCY_MS;
use shared_types::{Clock, Schedule};
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, scene_of, CameraConfig, Renderer};
use sim::world::{World, WorldConfig};

/// Sim seconds timed per camera.
const SECONDS: usize = 12;
/// Sim seconds run first and not timed (caches, page faults).
const WARM_UP: usize = 1;

/// The can's tilt at time `t_s`, rad: up to 60 degrees, a hold, up to 85,
/// and back upright.
fn tilt_at(t_s: f64) -> f64 {
    let deg = match t_s {
        t if t < 2.0 => 30.0 * t,
        t if t < 6.0 => 60.0,
        t if t < 8.0 => 60.0 + 12.5 * (t - 6.0),
        t if t < 10.0 => 85.0,
        t => (85.0 - 40.0 * (t - 10.0)).max(0.0),
    };
    deg.to_radians()
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k]
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument picks cameras.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let drink = Drink::load("coke").expect("coke is embedded");
    let container = Container::load("cup").expect("cup is embedded");
    let look = container.as_ref().map(container_look);
    for &name in CameraConfig::list() {
        if !filter.is_empty() && !filter.iter().any(|f| f == name) {
            continue;
        }
        let camera = CameraConfig::load(name).expect("embedded camera");
        // The cell's own schedule: frames at the camera file's rate.
        let schedule = Schedule::new(
            Clock::Lockstep,
            camera.image.frame_rate_hz,
            DEFAULT_PERCEPTION_LATENCY_MS,
        )
        .expect("the camera file's frame rate");
        let mut world =
            World::new(WorldConfig::new(drink.clone(), container.clone())).expect("world");
        let mut renderer = Renderer::new(&camera, look.as_ref(), 1);
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let mut per_second_ms = Vec::with_capacity(SECONDS);
        let mut render_ms = Vec::with_capacity(SECONDS);
        let mut tick = 0u64;
        let mut next_frame = 0u64;
        for second in 0..WARM_UP + SECONDS {
            let started = Instant::now();
            let mut rendering = 0.0;
            for _ in 0..1000 {
                let t_s = tick as f64 * 1e-3;
                world.step(1e-3, tilt_at(t_s));
                if tick >= schedule.frame_tick(next_frame) {
                    let r = Instant::now();
                    renderer.render(&scene_of(&world), &mut frame);
                    rendering += r.elapsed().as_secs_f64();
                    next_frame += 1;
                }
                tick += 1;
            }
            std::hint::black_box(&frame);
            if second >= WARM_UP {
                per_second_ms.push(started.elapsed().as_secs_f64() * 1e3);
                render_ms.push(rendering * 1e3);
            }
        }
        per_second_ms.sort_by(f64::total_cmp);
        render_ms.sort_by(f64::total_cmp);
        println!(
            "camera {name}: physics + 60 frames per sim second: median {:.1} ms, p90 {:.1} ms \
             (rendering alone: median {:.1} ms, p90 {:.1} ms) over {SECONDS} s",
            percentile(&per_second_ms, 0.5),
            percentile(&per_second_ms, 0.9),
            percentile(&render_ms, 0.5),
            percentile(&render_ms, 0.9),
        );
    }
}
