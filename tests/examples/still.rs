//! `cargo run --release -p tests --example still -- CONTAINER DRINK LEVEL_FRACTION OUT.png`:
//! renders the container filled to a level (from the sim's data files) to a
//! PNG and prints what perception reads in it. For looking at the camera.

use perception::{Estimator, Rgb8};
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, Bubbling, CameraConfig, Renderer, Scene};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let container = Container::load(args.get(1).map_or("cup", String::as_str))
        .expect("container")
        .expect("not none");
    let drink = Drink::load(args.get(2).map_or("coke", String::as_str)).expect("drink");
    let level: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let out = args.get(4).map_or("still.png", String::as_str);
    // STILL_CAMERA (1) and STILL_SEED (0, nominal) pick the camera.
    let camera_name = std::env::var("STILL_CAMERA").unwrap_or_else(|_| "1".to_owned());
    let camera_seed: u64 = std::env::var("STILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let camera = CameraConfig::load(&camera_name)
        .expect("camera")
        .perturbed(camera_seed);
    let mut renderer = Renderer::new(
        &camera,
        Some(&container_look(&container)),
        std::env::var("STILL_NOISE_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1),
    );
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let (w, h) = renderer.size();
    let mut scene = Scene {
        container_present: true,
        liquid_top_m: 0.0,
        foam_top_m: 0.0,
        liquid_rgb: drink.colour,
        translucency: drink.translucency,
        foam_rgb: drink.foam_colour,
        stream: None,
        exposure_gain: 1.0,
        arm: None,
        bubbles: Bubbling::NONE,
    };
    let mut estimator = Estimator::new();
    for seq in 0..5 {
        renderer.render(&scene, &mut frame);
        estimator.estimate(&Rgb8::new(w, h, &frame).expect("size"), seq, 0);
    }
    println!("view {:?}", estimator.view());
    scene.liquid_top_m = level * container.inner_height_m();
    scene.foam_top_m = scene.liquid_top_m;
    renderer.render(&scene, &mut frame);
    let e = estimator.estimate(&Rgb8::new(w, h, &frame).expect("size"), 10, 0);
    println!(
        "truth {level:.3} seen {:.3} foam {:.3} valid {} transparent {} foam seen {}",
        e.liquid_level,
        e.foam_top_level,
        e.level_valid(),
        e.container_transparent,
        e.foam_seen()
    );
    image::save_buffer(
        out,
        &frame,
        w as u32,
        h as u32,
        image::ExtendedColorType::Rgb8,
    )
    .expect("png");
}
