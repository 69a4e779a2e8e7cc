//! Perception's levels against the renderer's ground truth, over a sweep of
//! fill heights (25-80 % of the cup, the range the pour works in), for a
//! dark drink with and without foam and a clear one.

use perception::{Estimator, Rgb8};
use sim::render::{CameraConfig, ContainerLook, Renderer, Scene};

const CUP_HEIGHT_M: f64 = 0.0917;

fn cup() -> ContainerLook {
    ContainerLook {
        profile_m: vec![(0.0, 0.035), (CUP_HEIGHT_M, 0.035)],
        wall_m: 0.002,
        transparent: true,
        body_rgb: [0; 3],
    }
}

fn scene(liquid_m: f64, foam_m: f64, rgb: [u8; 3], translucency: f64, foam_rgb: [u8; 3]) -> Scene {
    Scene {
        container_present: true,
        liquid_top_m: liquid_m,
        foam_top_m: foam_m,
        liquid_rgb: rgb,
        translucency,
        foam_rgb,
        stream: None,
        exposure_gain: 1.0,
    }
}

/// Worst absolute error in liquid and foam fraction over the sweep.
fn sweep(rgb: [u8; 3], translucency: f64, foam_rgb: [u8; 3], foam_mm: f64) -> (f32, f32) {
    let mut renderer = Renderer::new(&CameraConfig::default(), Some(&cup()), 3);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let mut estimator = Estimator::new();
    let (w, h) = renderer.size();
    for seq in 0..6 {
        renderer.render(&scene(0.0, 0.0, rgb, translucency, foam_rgb), &mut frame);
        estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), seq, 0);
    }
    let (mut worst_liquid, mut worst_foam) = (0.0f32, 0.0f32);
    for k in 5..=16 {
        let liquid_m = CUP_HEIGHT_M * k as f64 / 20.0;
        let foam_m = (liquid_m + foam_mm / 1000.0).min(CUP_HEIGHT_M);
        renderer.render(
            &scene(liquid_m, foam_m, rgb, translucency, foam_rgb),
            &mut frame,
        );
        let e = estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), 10 + k, 0);
        assert!(e.level_valid(), "no valid level at {k}: {e:?}");
        let truth = (liquid_m / CUP_HEIGHT_M) as f32;
        let truth_foam = (foam_m / CUP_HEIGHT_M) as f32;
        eprintln!(
            "truth {truth:.3} liquid {:.3} foam truth {truth_foam:.3} seen {:.3}",
            e.liquid_level, e.foam_top_level
        );
        worst_liquid = worst_liquid.max((e.liquid_level - truth).abs());
        worst_foam = worst_foam.max((e.foam_top_level - truth_foam).abs());
    }
    (worst_liquid, worst_foam)
}

#[test]
fn perception_coke_without_foam_works() {
    let (liquid, _) = sweep([60, 25, 15], 0.05, [215, 195, 160], 0.0);
    assert!(liquid < 0.02, "worst liquid error {liquid}");
}

#[test]
fn perception_coke_with_foam_works() {
    let (liquid, foam) = sweep([60, 25, 15], 0.05, [215, 195, 160], 8.0);
    assert!(liquid < 0.025, "worst liquid error {liquid}");
    assert!(foam < 0.02, "worst foam error {foam}");
}

#[test]
fn perception_water_works() {
    // Water as the sim's data has it: nearly clear, seen by refraction.
    let (liquid, _) = sweep([232, 240, 244], 0.97, [250, 250, 250], 0.0);
    assert!(liquid < 0.025, "worst liquid error {liquid}");
}
