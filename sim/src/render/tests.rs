//! The renderer against the physics it draws: where the surface shows,
//! what the glass, the exposure, the stream and the marks do to the image.

use super::contents::fast_exp;
use super::geometry::normalize;
use super::glass::through_shell;
use super::*;
use crate::container::Container;

/// The paper's cup: a clear cylinder, 35 mm inner radius, 91.7 mm high.
fn cup_container() -> Container {
    match Container::load("cup") {
        Ok(Some(cup)) => cup,
        other => panic!("the embedded cup: {other:?}"),
    }
}

fn cup() -> ContainerLook {
    container_look(&cup_container())
}

fn coke(liquid_m: f64, foam_m: f64) -> Scene {
    Scene {
        container_present: true,
        liquid_top_m: liquid_m,
        foam_top_m: foam_m,
        liquid_rgb: [45, 20, 10],
        translucency: 0.05,
        foam_rgb: [205, 175, 135],
        stream: None,
        exposure_gain: 1.0,
        arm: None,
        bubbles: Bubbling::NONE,
    }
}

fn water(liquid_m: f64) -> Scene {
    Scene {
        liquid_rgb: [232, 240, 244],
        translucency: 0.97,
        foam_rgb: [250, 250, 250],
        ..coke(liquid_m, liquid_m)
    }
}

fn cameras() -> impl Iterator<Item = CameraConfig> {
    CameraConfig::list()
        .iter()
        .flat_map(|n| [0, 1, 2].map(|seed| CameraConfig::load(n).unwrap().perturbed(seed)))
}

/// Rows (top first) of the centre column where the mask says `seen`.
fn column_rows(mask: &[u8], width: usize, column: usize, seen: Seen) -> Vec<usize> {
    (0..mask.len() / width)
        .filter(|&v| mask[v * width + column] == seen as u8)
        .collect()
}

#[test]
fn render_fast_exp_is_close_works() {
    for k in -400..=100 {
        let x = k as f32 * 0.1;
        let (fast, exact) = (fast_exp(x), x.exp());
        assert!(
            (fast - exact).abs() <= 3e-4 * exact,
            "{x}: {fast} vs {exact}"
        );
    }
}

#[test]
fn render_liquid_darkens_below_surface_works() {
    let config = CameraConfig::default().noiseless();
    let mut renderer = Renderer::new(&config, Some(&cup()), 1);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    renderer.render(&coke(0.045, 0.045), &mut frame);
    let grey = |p: [f64; 3]| {
        let (u, v) = renderer.project(p).unwrap();
        let i = (v as usize * 640 + u as usize) * 3;
        u32::from(frame[i]) + u32::from(frame[i + 1]) + u32::from(frame[i + 2])
    };
    // Front wall, below and above the surface.
    let below = grey([0.0, -0.036, 0.02]);
    let above = grey([0.0, -0.036, 0.07]);
    assert!(below + 150 < above, "below {below} above {above}");
}

/// How far the foam's uneven top may lie from its back edge,
/// px: the spread of `surface::foam_top_m` projected at the back.
fn foam_spread_px(renderer: &Renderer, scene: &Scene) -> f64 {
    let (liquid, foam) = (scene.liquid_top_m as f32, scene.foam_top_m as f32);
    if foam <= liquid {
        return 0.0;
    }
    let spread_m = f64::from(super::surface::foam_top_m(foam, liquid, 1.0) - foam);
    let r = cup_container().radius_m_at(scene.foam_top_m);
    // The back of the circle, straight behind the axis from the camera.
    let lower = renderer.project([0.0, r, scene.foam_top_m - spread_m]);
    let upper = renderer.project([0.0, r, scene.foam_top_m + spread_m]);
    match (lower, upper) {
        (Some(a), Some(b)) => 0.5 * (a.1 - b.1).abs(),
        _ => f64::INFINITY,
    }
}

#[test]
fn render_mask_surface_where_physics_says_works() {
    // The mask comes from tracing every pixel's ray; the truth from
    // projecting the surface's circle. They must agree on every camera.
    let height_m = cup_container().inner_height_m();
    for camera in cameras() {
        let mut renderer = Renderer::new(&camera, Some(&cup()), 2);
        let (w, h) = renderer.size();
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let mut mask = vec![0u8; w * h];
        for k in 4..=18 {
            let liquid = height_m * f64::from(k) / 20.0;
            let foam = (liquid + 0.008).min(height_m);
            for scene in [coke(liquid, liquid), coke(liquid, foam)] {
                renderer.render_with_mask(&scene, &mut frame, &mut mask);
                let truth = renderer.truth(&scene).unwrap();
                assert!((truth.liquid_level - liquid / height_m).abs() < 1e-12);
                let name = &camera.name;
                // The first row of `seen` on the column of `point`,
                // against the point's row (a pixel's centre is less than
                // a pixel past the edge; a rolled camera tilts the edge
                // across the column by a little more).
                let check = |seen: Seen, point: (f64, f64), what: &str| {
                    let rows = column_rows(&mask, w, point.0 as usize, seen);
                    let top = rows.first().map_or(f64::NAN, |&r| r as f64 + 0.5);
                    assert!(
                        (top - point.1).abs() <= 1.05,
                        "camera {name} at {k}: {what} from row {top}, truth {truth:?}"
                    );
                };
                if scene.foam_top_m > liquid {
                    // Foam from the back of its top (uneven by up to its
                    // spread each way) down to where the front wall meets
                    // the liquid surface.
                    let spread_px = foam_spread_px(&renderer, &scene);
                    let rows = column_rows(&mask, w, truth.foam_back_px.0 as usize, Seen::Foam);
                    let top = rows.first().map_or(f64::NAN, |&r| r as f64 + 0.5);
                    assert!(
                        (top - truth.foam_back_px.1).abs() <= 1.05 + spread_px,
                        "camera {name} at {k}: foam from row {top}, spread {spread_px} px, truth {truth:?}"
                    );
                    check(Seen::Liquid, truth.liquid_front_px, "liquid under foam");
                } else {
                    let column = truth.liquid_back_px.0 as usize;
                    assert!(column_rows(&mask, w, column, Seen::Foam).is_empty());
                    check(Seen::Liquid, truth.liquid_back_px, "liquid");
                }
            }
        }
    }
}

#[test]
fn render_pixels_change_at_surface_works() {
    // The image itself, not the mask: on the centre column a dark drink
    // changes the picture from the back of its surface down, and a
    // foam top from the back of the foam's circle.
    let height_m = cup_container().inner_height_m();
    for camera in cameras() {
        let camera = camera.noiseless();
        let mut renderer = Renderer::new(&camera, Some(&cup()), 2);
        let (w, h) = renderer.size();
        let mut empty = vec![0u8; renderer.frame_bytes()];
        let mut frame = vec![0u8; renderer.frame_bytes()];
        renderer.render(&coke(0.0, 0.0), &mut empty);
        for k in [5, 10, 16] {
            let liquid = height_m * f64::from(k) / 20.0;
            for scene in [coke(liquid, liquid), coke(liquid, liquid + 0.01)] {
                renderer.render(&scene, &mut frame);
                let truth = renderer.truth(&scene).unwrap();
                let (u, edge) = truth.foam_back_px;
                let u = u as usize;
                let changed = (0..h)
                    .find(|&v| {
                        let i = (v * w + u) * 3;
                        (0..3)
                            .map(|c| (i32::from(frame[i + c]) - i32::from(empty[i + c])).abs())
                            .sum::<i32>()
                            > 12
                    })
                    .unwrap();
                let spread_px = foam_spread_px(&renderer, &scene);
                assert!(
                    (changed as f64 + 0.5 - edge).abs() <= 2.0 + spread_px,
                    "camera {}: changed from row {changed}, back edge {edge}, spread {spread_px} px",
                    camera.name
                );
            }
        }
    }
}

#[test]
fn render_exposure_drifts_slowly_under_seed_works() {
    let camera = CameraConfig::default();
    let light = &camera.light;
    let a = Renderer::new(&camera, Some(&cup()), 7);
    let b = Renderer::new(&camera, Some(&cup()), 7);
    let c = Renderer::new(&camera, Some(&cup()), 8);
    let gains: Vec<f64> = (0..1200).map(|f| a.exposure_at(f)).collect();
    let lo = gains.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = gains.iter().copied().fold(0.0, f64::max);
    let bound = light.exposure.nominal * light.drift.nominal;
    assert!(lo >= light.exposure.nominal - bound - 1e-9);
    assert!(hi <= light.exposure.nominal + bound + 1e-9);
    // Several percent over 20 s, in small steps.
    assert!(hi - lo > 0.02, "drift only {lo}..{hi}");
    let step = gains
        .windows(2)
        .map(|g| (g[1] - g[0]).abs())
        .fold(0.0, f64::max);
    assert!(step < 0.002, "a frame-to-frame step of {step}");
    assert_eq!(a.exposure_at(300), b.exposure_at(300));
    assert_ne!(a.exposure_at(300), c.exposure_at(300));
}

#[test]
fn render_still_scene_never_repeats_a_frame_works() {
    // The offset drawn again is moved on, any other kept as drawn.
    assert_eq!(sensor::noise_offset(17, Some(17)), 18);
    assert_eq!(
        sensor::noise_offset(sensor::NOISE_OFFSETS - 1, Some(sensor::NOISE_OFFSETS - 1)),
        0
    );
    assert_eq!(sensor::noise_offset(17, Some(16)), 17);
    assert_eq!(sensor::noise_offset(17, None), 17);
    // A still scene at a steady exposure: only the sensor's noise changes,
    // and it changes every frame (perception takes a repeat for a frozen
    // camera).
    let camera = CameraConfig::default();
    let mut renderer = Renderer::new(&camera, Some(&cup()), 3);
    let mut previous = vec![0u8; renderer.frame_bytes()];
    let mut frame = vec![0u8; renderer.frame_bytes()];
    renderer.render(&coke(0.04, 0.04), &mut previous);
    for k in 0..40 {
        renderer.render(&coke(0.04, 0.04), &mut frame);
        assert_ne!(frame, previous, "frame {k} repeats the one before");
        std::mem::swap(&mut frame, &mut previous);
    }
}

#[test]
fn render_exposure_scales_the_frame_works() {
    let camera = CameraConfig::default().noiseless();
    let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
    let mut one = vec![0u8; renderer.frame_bytes()];
    let mut brighter = vec![0u8; renderer.frame_bytes()];
    renderer.render(&coke(0.04, 0.04), &mut one);
    let scene = Scene {
        exposure_gain: 1.1,
        ..coke(0.04, 0.04)
    };
    renderer.render(&scene, &mut brighter);
    let mean = |f: &[u8]| f.iter().map(|&b| f64::from(b)).sum::<f64>() / f.len() as f64;
    let ratio = mean(&brighter) / mean(&one);
    assert!((ratio - 1.1).abs() < 0.01, "ratio {ratio}");
}

#[test]
fn render_glass_shifts_background_near_walls_works() {
    let cup = cup_container();
    let o = [0.0, -0.30, 0.05];
    let shift_at = |x_m: f64| {
        let d = normalize([x_m, 0.30, 0.0]);
        let (p, e) = through_shell(&cup, o, d).unwrap();
        // Where the straight and the refracted ray meet the wall plane.
        let wall = 0.45;
        let straight = o[0] + (wall - o[1]) / d[1] * d[0];
        let bent = p[0] + (wall - p[1]) / e[1] * e[0];
        (bent - straight).abs()
    };
    // Straight through the middle; a few mm across the middle of the
    // cup (a thin shell is a weak diverging lens); more and more toward
    // the walls, where the rays cross the glass at grazing angles.
    assert!(shift_at(0.0) < 1e-9);
    assert!(shift_at(0.01) < 0.005, "{}", shift_at(0.01));
    let offsets = [0.005, 0.01, 0.02, 0.03, 0.0335];
    let shifts = offsets.map(shift_at);
    assert!(shifts.windows(2).all(|s| s[0] < s[1]), "{shifts:?}");
    assert!(
        (0.02..0.15).contains(&shifts[4]),
        "near the wall the background moves by {} m",
        shifts[4]
    );
}

#[test]
fn render_stream_hides_cup_with_soft_edges_works() {
    let camera = CameraConfig::default().noiseless();
    let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
    let (w, h) = renderer.size();
    let mut plain = vec![0u8; renderer.frame_bytes()];
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let mut mask = vec![0u8; w * h];
    let still = coke(0.03, 0.03);
    renderer.render(&still, &mut plain);
    let pouring = Scene {
        stream: Some(Stream {
            x_m: 0.0,
            y_m: 0.0,
            top_z_m: 0.15,
            bottom_z_m: 0.03,
            width_m: 0.006,
        }),
        ..still
    };
    renderer.render_with_mask(&pouring, &mut frame, &mut mask);
    // Half way down, inside the cup: the stream covers a few pixels.
    let (u, v) = renderer.project([0.0, 0.0, 0.07]).unwrap();
    let v = v as usize;
    let row: Vec<i32> = (0..w)
        .map(|x| {
            let i = (v * w + x) * 3;
            (0..3)
                .map(|c| (i32::from(frame[i + c]) - i32::from(plain[i + c])).abs())
                .sum()
        })
        .collect();
    let streamed = (0..w)
        .filter(|&x| mask[v * w + x] == Seen::Stream as u8)
        .count();
    assert!((3..30).contains(&streamed), "{streamed} stream pixels");
    assert_eq!(mask[v * w + u as usize], Seen::Stream as u8);
    let full = row.iter().copied().max().unwrap();
    let partial = row
        .iter()
        .filter(|&&d| d > full / 8 && d < full * 3 / 4)
        .count();
    assert!(partial >= 2, "hard edges: {row:?}");
}

#[test]
fn render_container_taken_away_shows_table_works() {
    let camera = CameraConfig::default().noiseless();
    let mut with = Renderer::new(&camera, Some(&cup()), 1);
    let mut without = Renderer::new(&camera, None, 1);
    let mut a = vec![0u8; with.frame_bytes()];
    let mut b = vec![0u8; with.frame_bytes()];
    let gone = Scene {
        container_present: false,
        ..coke(0.04, 0.04)
    };
    with.render(&gone, &mut a);
    without.render(&gone, &mut b);
    assert!(a == b);
    assert!(with.truth(&gone).is_none());
}

#[test]
fn render_graduations_printed_where_projected_works() {
    let camera = CameraConfig::default().noiseless();
    let plain = cup();
    // The same cup with marks at the volumes that fill it to 3 and 6 cm.
    let cup = cup_container();
    let marks_ml = [0.03, 0.06].map(|z_m| cup.volume_ml_at_height(z_m));
    let marked = Container::new(
        "marked cup",
        &[[0.0, 35.0], [91.7, 35.0]],
        1.5,
        3.0,
        true,
        cup.tint_rgb(),
        &marks_ml,
    )
    .map(|marked| container_look(&marked))
    .unwrap();
    let p = camera.pose.position_m;
    let toward = p[1].atan2(p[0]);
    let mut frame = vec![0u8; Renderer::new(&camera, None, 1).frame_bytes()];
    let mut redness_at = |look: &ContainerLook, z_m: f64| {
        let mut renderer = Renderer::new(&camera, Some(look), 1);
        renderer.render(&coke(0.0, 0.0), &mut frame);
        // The middle of the short mark.
        let phi = toward + look.container().graduation_azimuth_rad() + 0.125;
        let body = look.container();
        let r = body.radius_m_at(z_m) + body.wall_thickness_m();
        let (u, v) = renderer
            .project([r * phi.cos(), r * phi.sin(), z_m])
            .unwrap();
        let (w, _) = renderer.size();
        let i = (v as usize * w + u as usize) * 3;
        i32::from(frame[i]) - i32::from(frame[i + 1])
    };
    let marks_z_m = marked.graduations_z_m();
    assert!(
        marks_z_m.len() == 2
            && (marks_z_m[0] - 0.03).abs() < 1e-9
            && (marks_z_m[1] - 0.06).abs() < 1e-9,
        "marks at {marks_z_m:?}"
    );
    for &z_m in marks_z_m {
        let (with, without) = (redness_at(&marked, z_m), redness_at(&plain, z_m));
        assert!(with > 50 && without < 30, "z {z_m}: {with} vs {without}");
    }
}

/// Writes stills of every camera to `$RENDER_DUMP_DIR` to look at:
/// `RENDER_DUMP_DIR=/tmp cargo test -p sim render_stills -- --ignored`.
#[test]
#[ignore]
fn render_stills_dump() {
    let dir = std::env::var_os("RENDER_DUMP_DIR")
        .map_or_else(std::env::temp_dir, std::path::PathBuf::from);
    for name in CameraConfig::list() {
        let camera = CameraConfig::load(name).unwrap();
        let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
        let (w, h) = renderer.size();
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let pouring = Some(Stream {
            x_m: -0.01,
            y_m: 0.0,
            top_z_m: 0.15,
            bottom_z_m: 0.05,
            width_m: 0.005,
        });
        let scenes = [
            ("empty", coke(0.0, 0.0)),
            (
                "coke",
                Scene {
                    stream: pouring,
                    ..coke(0.045, 0.053)
                },
            ),
            ("water", water(0.055)),
        ];
        for (what, scene) in scenes {
            renderer.render(&scene, &mut frame);
            let path = dir.join(format!("camera-{name}-{what}.png"));
            image::save_buffer(
                &path,
                &frame,
                w as u32,
                h as u32,
                image::ExtendedColorType::Rgb8,
            )
            .unwrap();
        }
    }
}

#[test]
fn render_arm_enters_as_the_pour_starts_works() {
    // Upright, the arm waits out of every camera's view; tipped to pour it
    // is seen; and the carry ends before a full can pours, so the physics'
    // fixed pivot is right whenever liquid leaves the lip.
    let drink = crate::drink::Drink::load("coke").unwrap();
    let mut world =
        crate::world::World::new(crate::world::WorldConfig::new(drink, Some(cup_container())))
            .unwrap();
    for k in 0..=2000 {
        world.step(1e-3, CARRY_END_TILT_RAD * f64::from(k) / 2000.0);
        assert!(
            world.outflow_ml_s() == 0.0,
            "pours at {} rad",
            world.tilt_rad()
        );
    }
    for camera in cameras() {
        let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
        let (w, h) = renderer.size();
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let mut mask = vec![0u8; w * h];
        let arm_pixels = |renderer: &mut Renderer, frame: &mut [u8], mask: &mut [u8], tilt: f64| {
            let mut scene = scene_of(&world);
            if let Some(arm) = scene.arm.as_mut() {
                arm.tilt_rad = tilt;
            }
            renderer.render_with_mask(&scene, frame, mask);
            mask.iter().filter(|&&m| m == Seen::Arm as u8).count()
        };
        let upright = arm_pixels(&mut renderer, &mut frame, &mut mask, 0.0);
        let pouring = arm_pixels(&mut renderer, &mut frame, &mut mask, 70f64.to_radians());
        assert_eq!(upright, 0, "camera {}", camera.name);
        assert!(
            pouring > 2000,
            "camera {}: {pouring} px of arm",
            camera.name
        );
    }
}
