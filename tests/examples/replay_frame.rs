//! `cargo run -p tests --example replay_frame -- FRAME.rgb [SEED]`: runs
//! perception on a dumped 640x480 RGB frame of the cup (the reference is the
//! empty cup rendered with the same seed). For diagnosis.

use perception::{Estimator, Rgb8};
use sim::container::Container;
use sim::render::{container_look, Bubbling, CameraConfig, Renderer, Scene};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let frame = std::fs::read(&args[1]).expect("frame file");
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let cup = Container::load("cup").expect("cup").expect("a container");
    let mut renderer = Renderer::new(&CameraConfig::default(), Some(&container_look(&cup)), seed);
    let mut empty = vec![0u8; renderer.frame_bytes()];
    let scene = Scene {
        container_present: true,
        liquid_top_m: 0.0,
        foam_top_m: 0.0,
        liquid_rgb: [0; 3],
        translucency: 1.0,
        foam_rgb: [0; 3],
        stream: None,
        exposure_gain: 1.0,
        arm: None,
        bubbles: Bubbling::NONE,
    };
    let mut estimator = Estimator::new();
    for seq in 0..5 {
        renderer.render(&scene, &mut empty);
        estimator.estimate(&Rgb8::new(640, 480, &empty).expect("size"), seq, 0);
    }
    let e = estimator.estimate(&Rgb8::new(640, 480, &frame).expect("size"), 10, 0);
    println!("{e:?}");
}
