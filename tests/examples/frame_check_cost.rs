//! `cargo run --release -p tests --example frame_check_cost [FRAMES]`: what
//! perception's camera check (`perception::frame_check`) costs per frame on
//! the sim's 640x480 renders of coke being poured, next to the estimator's
//! own time on the same frames. Best, median and worst over FRAMES (600)
//! frames (the best is the cost on a quiet core).

use perception::frame_check::fingerprint;
use perception::{Estimator, FrameCheck, Rgb8};
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, Bubbling, CameraConfig, Renderer, Scene};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let container = Container::load("cup").expect("cup").expect("a container");
    let drink = Drink::load("coke").expect("coke");
    let camera = CameraConfig::load("1").expect("camera 1");
    let mut renderer = Renderer::new(&camera, Some(&container_look(&container)), 1);
    let (w, h) = renderer.size();
    let mut pixels = vec![0u8; renderer.frame_bytes()];
    let mut check = FrameCheck::new();
    let mut estimator = Estimator::new();
    let (mut print_us, mut check_us, mut estimate_us) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..frames {
        // The level rises from empty to 60 % over the run.
        let level_m = 0.6 * container.inner_height_m() * k as f64 / frames as f64;
        let scene = Scene {
            container_present: true,
            liquid_top_m: level_m,
            foam_top_m: level_m,
            liquid_rgb: drink.colour,
            translucency: drink.translucency,
            foam_rgb: drink.foam_colour,
            stream: None,
            exposure_gain: 1.0,
            arm: None,
            bubbles: Bubbling::NONE,
        };
        renderer.render(&scene, &mut pixels);
        let image = Rgb8::new(w, h, &pixels).expect("size");
        let t = Instant::now();
        black_box(fingerprint(black_box(&pixels)));
        print_us.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let verdict = check.check(black_box(&image));
        check_us.push(t.elapsed().as_secs_f64() * 1e6);
        assert_eq!(
            verdict.fault, None,
            "frame {k} of a working camera: {verdict:?}"
        );
        let t = Instant::now();
        black_box(estimator.estimate(&image, k as u64, 0));
        estimate_us.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let report = |what: &str, mut us: Vec<f64>| {
        us.sort_by(f64::total_cmp);
        let best = us.first().copied().unwrap_or(0.0);
        let median = us.get(us.len() / 2).copied().unwrap_or(0.0);
        let worst = us.last().copied().unwrap_or(0.0);
        println!("{what:<34} best {best:7.1} us  median {median:7.1} us  worst {worst:8.1} us");
    };
    println!("{frames} frames of {w}x{h} RGB8 ({} bytes)", pixels.len());
    report("fingerprint (frozen check)", print_us);
    report("frame check (fingerprint + shares)", check_us);
    report("estimator", estimate_us);
}
