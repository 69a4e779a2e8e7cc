//! Perception's levels against the renderer's ground truth, over a sweep of
//! fill heights (25-80 % of the cup, the range the pour works in), for a
//! dark drink with and without foam and a clear one, as the sim's drink
//! files have them, seen by each of the three cameras, nominal and under
//! two perturbation seeds (pose, light level, noise). Between fill heights
//! the camera's clock runs on, so the auto-exposure drifts away from the
//! reference's; every other frame has the stream falling in front; the
//! can, gripper and forearm are in view (with their shadow and mirror
//! image) in every frame after the empty reference, the room's lamp
//! changes, and a carbonated drink bubbles.

use perception::{ContainerView, Estimator, Rgb8};
use sim::container::Container;
use sim::drink::Drink;
use sim::perturb::Perturbation;
use sim::render::{container_look, ArmPose, CameraConfig, ContainerLook, Renderer, Scene, Stream};

/// Perturbation seeds of the camera tried, 0 being nominal.
const CAMERA_SEEDS: [u64; 6] = [0, 1, 2, 3, 4, 5];
/// Frames between two fill heights (0.75 s at 60 Hz): the sweep spans 9 s,
/// longer than the drift's slowest period.
const FRAMES_BETWEEN: u64 = 45;

fn look(name: &str) -> ContainerLook {
    let container = Container::load(name).unwrap().unwrap();
    container_look(&container)
}

fn cup() -> ContainerLook {
    look("cup")
}

/// A stream from the can's lip, 15 cm up and 1 cm to the side, down to
/// `top_m`, on every other level `k`.
fn stream_on_odd(k: u64, top_m: f64) -> Option<Stream> {
    (k % 2 == 1).then_some(Stream {
        x_m: -0.01,
        y_m: 0.0,
        top_z_m: 0.15,
        bottom_z_m: top_m,
        width_m: 0.004,
    })
}

/// The can, gripper and forearm as the arm holds them at `tilt_deg`, at
/// the sim's pose for the wrist and its soda can: in view over the
/// container once the can has tipped past the carry.
fn arm_at(tilt_deg: f64) -> Option<ArmPose> {
    Some(ArmPose::nominal(tilt_deg.to_radians()))
}

/// Cameras the sweeps show the arm to. Camera 2 (40 cm in front, 22 cm
/// up) sees the can's end come down to the rim's back at the largest
/// tilts and the arm's shadow fall behind the glass:
/// `perception_arm_in_view_camera_2_works` sweeps it on its own.
const ARM_SEEN_BY: [&str; 2] = ["1", "3"];

/// A frame of the pour at level `k` of the sweep: the drink, the stream on
/// every other level, the arm (when `arm`) tipping further as the level
/// rises.
fn pouring(drink: &Drink, k: u64, liquid_m: f64, foam_m: f64, arm: bool) -> Scene {
    Scene {
        arm: if arm {
            arm_at(55.0 + 3.0 * k as f64)
        } else {
            None
        },
        ..Scene::of_drink(drink, liquid_m, foam_m, stream_on_odd(k, foam_m))
    }
}

/// Worst absolute errors of one sweep, fractions of the cup's height.
#[derive(Debug, Clone, Copy, Default)]
struct Worst {
    liquid: f32,
    foam: f32,
}

/// One camera, one drink, a foam layer of `foam_mm` on every level, in
/// the cup.
fn sweep(camera: &CameraConfig, drink: &Drink, foam_mm: f64) -> Worst {
    sweep_in(&cup(), 5..=16, camera, drink, foam_mm, false)
}

/// As [`sweep`], in `look`, at levels `twentieths` of its height.
fn sweep_in(
    look: &ContainerLook,
    twentieths: std::ops::RangeInclusive<u64>,
    camera: &CameraConfig,
    drink: &Drink,
    foam_mm: f64,
    arm_everywhere: bool,
) -> Worst {
    let height_m = look.container().inner_height_m();
    let mut renderer = Renderer::new(camera, Some(look), 3);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let mut estimator = Estimator::new();
    let (w, h) = renderer.size();
    for seq in 0..6 {
        renderer.render(&Scene::of_drink(drink, 0.0, 0.0, None), &mut frame);
        estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), seq, 0);
    }
    let mut worst = Worst::default();
    for k in twentieths {
        renderer.skip_frames(FRAMES_BETWEEN);
        let liquid_m = height_m * k as f64 / 20.0;
        let foam_m = (liquid_m + foam_mm / 1000.0).min(height_m);
        let arm = ARM_SEEN_BY.contains(&camera.name.as_str()) || arm_everywhere;
        let scene = pouring(drink, k, liquid_m, foam_m, arm);
        renderer.render(&scene, &mut frame);
        let truth = renderer.truth(&scene).unwrap();
        let e = estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), 10 + k, 0);
        assert!(
            e.level_valid(),
            "camera {} {}: no valid level at {k}: {e:?}",
            camera.name,
            drink.name
        );
        let liquid_error = (e.liquid_level - truth.liquid_level as f32).abs();
        let foam_error = (e.foam_top_level - truth.foam_top_level as f32).abs();
        if std::env::var_os("SWEEP_VERBOSE").is_some() {
            eprintln!(
                "camera {} {} gain {:.3}: truth {:.3}/{:.3} seen {:.3}/{:.3}",
                camera.name,
                drink.name,
                renderer.last_gain(),
                truth.liquid_level,
                truth.foam_top_level,
                e.liquid_level,
                e.foam_top_level
            );
        }
        worst.liquid = worst.liquid.max(liquid_error);
        worst.foam = worst.foam.max(foam_error);
    }
    worst
}

/// Every camera and seed; prints the worst errors per camera, returns the
/// worst over all.
fn all_cameras(drink: &str, foam_mm: f64) -> Worst {
    let drink = Drink::load(drink).unwrap();
    let mut overall = Worst::default();
    for &name in CameraConfig::list() {
        let mut per_camera = Worst::default();
        for seed in CAMERA_SEEDS {
            let camera = CameraConfig::load(name).unwrap().perturbed(seed);
            let worst = sweep(&camera, &drink, foam_mm);
            eprintln!(
                "camera {name} seed {seed} {} foam {foam_mm} mm: worst liquid {:.4} foam {:.4}",
                drink.name, worst.liquid, worst.foam
            );
            per_camera.liquid = per_camera.liquid.max(worst.liquid);
            per_camera.foam = per_camera.foam.max(worst.foam);
        }
        eprintln!(
            "camera {name} {} foam {foam_mm} mm: worst liquid {:.4} foam {:.4}",
            drink.name, per_camera.liquid, per_camera.foam
        );
        overall.liquid = overall.liquid.max(per_camera.liquid);
        overall.foam = overall.foam.max(per_camera.foam);
    }
    overall
}

#[test]
fn perception_coke_without_foam_works() {
    let worst = all_cameras("coke", 0.0);
    assert!(worst.liquid < 0.02, "worst liquid error {}", worst.liquid);
}

#[test]
fn perception_coke_with_foam_works() {
    let worst = all_cameras("coke", 8.0);
    assert!(worst.liquid < 0.025, "worst liquid error {}", worst.liquid);
    assert!(worst.foam < 0.02, "worst foam error {}", worst.foam);
}

/// Beer and MTN DEW: tinted, translucent drinks that brighten the table
/// with their own colour, which is not foam.
#[test]
fn perception_tinted_drinks_work() {
    for drink in ["beer", "mtn-dew"] {
        let worst = all_cameras(drink, 0.0);
        assert!(
            worst.liquid < 0.025,
            "{drink}: worst liquid error {}",
            worst.liquid
        );
    }
}

/// Beer under its white head.
#[test]
fn perception_beer_with_foam_works() {
    let worst = all_cameras("beer", 8.0);
    assert!(worst.liquid < 0.025, "worst liquid error {}", worst.liquid);
    assert!(worst.foam < 0.02, "worst foam error {}", worst.foam);
}

#[test]
fn perception_water_works() {
    let worst = all_cameras("water", 0.0);
    assert!(worst.liquid < 0.025, "worst liquid error {}", worst.liquid);
}

/// Container geometry found in the reference against the projection:
/// `cargo test -p tests --test perception_on_renders diagnose -- --ignored --nocapture`.
#[test]
#[ignore]
fn perception_diagnose_container() {
    let var = |k: &str, d: &str| std::env::var(k).unwrap_or_else(|_| d.to_owned());
    let look = look(&var("DIAG_CONTAINER", "cup"));
    let r_in = look.container().radius_m_at(0.0);
    let rim = look.container().inner_height_m();
    let r_rim = look.container().rim_radius_m();
    for &name in CameraConfig::list() {
        for seed in CAMERA_SEEDS {
            let camera = CameraConfig::load(name).unwrap().perturbed(seed);
            let mut renderer = Renderer::new(&camera, Some(&look), 3);
            let mut frame = vec![0u8; renderer.frame_bytes()];
            let (w, h) = renderer.size();
            let drink = Drink::load("coke").unwrap();
            let mut estimator = Estimator::new();
            for seq in 0..6 {
                renderer.render(&Scene::of_drink(&drink, 0.0, 0.0, None), &mut frame);
                estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), seq, 0);
            }
            let p = camera.pose.position_m;
            let n = p[0].hypot(p[1]);
            let (hx, hy) = (-p[0] / n, -p[1] / n);
            let row = |r: f64, z: f64| renderer.project([r * hx, r * hy, z]).unwrap().1;
            let side = |s: f64| {
                renderer
                    .project([
                        s * -hy * (r_in + 0.0015),
                        s * hx * (r_in + 0.0015),
                        rim / 2.0,
                    ])
                    .unwrap()
                    .0
            };
            eprintln!(
                "camera {name} seed {seed}: truth rim {:.1}..{:.1} bottom {:.1}..{:.1} walls {:.1} {:.1} exposure {:.3} noise {:.2}",
                row(r_rim + 0.0015, rim),
                row(-r_rim - 0.0015, rim),
                row(r_in + 0.0015, 0.0),
                row(-r_in - 0.0015, 0.0),
                side(1.0),
                side(-1.0),
                camera.light.exposure.nominal,
                camera.light.noise_grey.nominal,
            );
            match estimator.view() {
                Some(v) => eprintln!(
                    "    seen rim {:.1}..{:.1} bottom {:.1}..{:.1} walls {:.1} {:.1} transparent {} profile {:?}",
                    v.rim_row_px - v.rim_half_minor_px,
                    v.rim_row_px + v.rim_half_minor_px,
                    v.bottom_row_px - v.bottom_half_minor_px,
                    v.bottom_row_px + v.bottom_half_minor_px,
                    v.left_px,
                    v.right_px,
                    v.transparent,
                    v.profile
                ),
                None => eprintln!(
                    "    no container; walls {:?}",
                    perception::find_walls(
                        &Rgb8::new(w, h, &frame).unwrap(),
                        &mut Default::default()
                    )
                ),
            }
        }
    }
}

/// Level rows found against the truth, for `DIAG_CAMERA` (1), `DIAG_SEED`
/// (0) and `DIAG_DRINK` (coke), `DIAG_FOAM_MM` (0), `DIAG_PERTURB` (0), `DIAG_RENDER_SEED` (3):
/// `cargo test -p tests --test perception_on_renders diagnose_levels -- --ignored --nocapture`.
#[test]
#[ignore]
fn perception_diagnose_levels() {
    let var = |k: &str, d: &str| std::env::var(k).unwrap_or_else(|_| d.to_owned());
    let mut camera = CameraConfig::load(&var("DIAG_CAMERA", "1"))
        .unwrap()
        .perturbed(var("DIAG_SEED", "0").parse().unwrap());
    // DIAG_ROLL_DEG and DIAG_YAW_RAD turn the camera further.
    camera.pose.roll_deg += var("DIAG_ROLL_DEG", "0").parse::<f64>().unwrap();
    let yaw: f64 = var("DIAG_YAW_RAD", "0").parse().unwrap();
    let (p, a) = (camera.pose.position_m, camera.pose.look_at_m);
    let (dx, dy) = (a[0] - p[0], a[1] - p[1]);
    camera.pose.look_at_m[0] = p[0] + dx * yaw.cos() - dy * yaw.sin();
    camera.pose.look_at_m[1] = p[1] + dx * yaw.sin() + dy * yaw.cos();
    let drink = Drink::load(&var("DIAG_DRINK", "coke")).unwrap();
    let foam_mm: f64 = var("DIAG_FOAM_MM", "0").parse().unwrap();
    // DIAG_PERTURB=1: the container drawn from the seed's perturbation,
    // as render truth has it.
    let nominal = Container::load(&var("DIAG_CONTAINER", "cup"))
        .unwrap()
        .unwrap();
    let container = if var("DIAG_PERTURB", "0") == "1" {
        nominal.perturbed(&Perturbation::draw(var("DIAG_SEED", "0").parse().unwrap()))
    } else {
        nominal
    };
    let look = container_look(&container);
    let height_m = look.container().inner_height_m();
    // DIAG_RENDER_SEED: the renderer's noise and light (render truth uses
    // the perturbation seed).
    let render_seed = var("DIAG_RENDER_SEED", "3").parse().unwrap();
    let mut renderer = Renderer::new(&camera, Some(&look), render_seed);
    let (w, h) = renderer.size();
    let reference = empty_reference(&mut renderer, &drink);
    let reference = Rgb8::new(w, h, &reference).unwrap();
    let intrinsics = perception::Intrinsics::d435(w, h);
    let view =
        perception::find_container(&reference, &intrinsics, &mut Default::default()).unwrap();
    let pose = &camera.pose;
    let d = [0, 1, 2].map(|i| pose.look_at_m[i] - pose.position_m[i]);
    eprintln!(
        "view {view:?} pitch {:?} (true {:.4}, camera at {:?}, roll {:.2} deg, yaw {:.4})",
        view.pitch_rad(&intrinsics),
        (-d[2]).atan2(d[0].hypot(d[1])),
        pose.position_m,
        pose.roll_deg,
        d[0].atan2(d[1]),
    );
    let truth = OutlineRows::of(&renderer, &camera, &container);
    eprintln!(
        "truth rim {:.1}..{:.1} base {:.1}..{:.1} | view rim {:.1}..{:.1} base {:.1}..{:.1}",
        truth.rim.0,
        truth.rim.1,
        truth.base.0,
        truth.base.1,
        view.rim_row_px - view.rim_half_minor_px,
        view.rim_row_px + view.rim_half_minor_px,
        view.bottom_row_px - view.bottom_half_minor_px,
        view.bottom_row_px + view.bottom_half_minor_px,
    );
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let mut scratch = Default::default();
    for k in 3..=16u64 {
        renderer.skip_frames(FRAMES_BETWEEN);
        let liquid_m = height_m * k as f64 / 20.0;
        let foam_m = (liquid_m + foam_mm / 1000.0).min(height_m);
        let scene = Scene::of_drink(&drink, liquid_m, foam_m, stream_on_odd(k, foam_m));
        renderer.render(&scene, &mut frame);
        let truth = renderer.truth(&scene).unwrap();
        let levels = perception::measure_levels(
            &reference,
            &Rgb8::new(w, h, &frame).unwrap(),
            &view,
            &intrinsics,
            &mut scratch,
        );
        eprintln!(
            "k {k}: truth {:.3}/{:.3} back row {:.1} front {:.1} | seen {:.3}/{:.3} top edge {:.1} gain {:.3} (render {:.3}) | truth row as fraction {:.3} front {:.3}",
            truth.liquid_level,
            truth.foam_top_level,
            truth.foam_back_px.1,
            truth.liquid_front_px.1,
            levels.liquid,
            levels.foam_top,
            levels.top_edge_px,
            levels.gain,
            renderer.last_gain() / renderer.exposure_at(3),
            view.fraction_of_edge(truth.foam_back_px.1 as f32, true, &intrinsics),
            view.fraction_of_edge(truth.liquid_front_px.1 as f32, false, &intrinsics),
        );
    }
}

/// The empty container's reference, as the estimator makes it: the mean
/// of the first four of six empty frames.
fn empty_reference(renderer: &mut Renderer, drink: &Drink) -> Vec<u8> {
    let mut reference = vec![0u8; renderer.frame_bytes()];
    let mut sum = vec![0u32; renderer.frame_bytes()];
    for seq in 0..6 {
        renderer.render(&Scene::of_drink(drink, 0.0, 0.0, None), &mut reference);
        if seq < 4 {
            for (s, &p) in sum.iter_mut().zip(&reference) {
                *s += u32::from(p);
            }
        }
    }
    for (r, s) in reference.iter_mut().zip(&sum) {
        *r = ((s + 2) / 4) as u8;
    }
    reference
}

/// The rim's and the base's back and front rows on the centre column,
/// mid-wall (where the renderer draws their highlight and ring), px.
struct OutlineRows {
    rim: (f64, f64),
    base: (f64, f64),
}

impl OutlineRows {
    fn of(renderer: &Renderer, camera: &CameraConfig, container: &Container) -> OutlineRows {
        let p = camera.pose.position_m;
        let n = p[0].hypot(p[1]);
        let (hx, hy) = (-p[0] / n, -p[1] / n);
        let half_wall_m = 0.5 * container.wall_thickness_m();
        let row = |r: f64, z: f64| renderer.project([r * hx, r * hy, z]).unwrap().1;
        let r_rim = container.rim_radius_m() + half_wall_m;
        let r_base = container.radius_m_at(0.0) + half_wall_m;
        let z_rim = container.inner_height_m();
        OutlineRows {
            rim: (row(r_rim, z_rim), row(-r_rim, z_rim)),
            base: (row(r_base, 0.0), row(-r_base, 0.0)),
        }
    }
}

/// Camera `camera`'s empty reference of `container` under tuning seed
/// `seed` (camera and container perturbed by it): what `find_container`
/// finds there, and the truth's rim and base rows.
fn found_on_reference(
    camera: &str,
    container: &str,
    seed: u64,
) -> (Option<ContainerView>, OutlineRows) {
    let drink = Drink::load("water").unwrap();
    let camera = CameraConfig::load(camera).unwrap().perturbed(seed);
    let container = Container::load(container)
        .unwrap()
        .unwrap()
        .perturbed(&Perturbation::draw(seed));
    let look = container_look(&container);
    let mut renderer = Renderer::new(&camera, Some(&look), seed);
    let (w, h) = renderer.size();
    let reference = empty_reference(&mut renderer, &drink);
    let reference = Rgb8::new(w, h, &reference).unwrap();
    let intrinsics = perception::Intrinsics::d435(w, h);
    let view = perception::find_container(&reference, &intrinsics, &mut Default::default());
    (view, OutlineRows::of(&renderer, &camera, &container))
}

/// An ellipse's back and front rows from its centre row and half minor axis.
fn ellipse_rows(row_px: f32, half_minor_px: f32) -> (f64, f64) {
    (
        f64::from(row_px - half_minor_px),
        f64::from(row_px + half_minor_px),
    )
}

/// Both rows of `found` within a pixel of `truth`'s; `what` names them.
fn assert_within_a_pixel(what: &str, found: (f64, f64), truth: (f64, f64)) {
    assert!(
        (found.0 - truth.0).abs() < 1.0 && (found.1 - truth.1).abs() < 1.0,
        "{what} {found:?}, truth {truth:?}"
    );
}

/// Camera 2 sees the base's ring before its dark wood: on these tuning
/// seeds of the perturbed cup its front stands out by only 4-6 grey levels,
/// too faint for a line, and the base was once taken about where the walls
/// end (4-21 px too low a front). Found within a pixel of the truth.
#[test]
fn base_before_dark_wood_is_found_works() {
    for seed in [11, 14, 17, 22, 43, 48, 51] {
        let (view, truth) = found_on_reference("2", "cup", seed);
        let view = view.expect("a container");
        let found = ellipse_rows(view.bottom_row_px, view.bottom_half_minor_px);
        assert_within_a_pixel(&format!("seed {seed}: base"), found, truth.base);
    }
}

/// Camera 2's bowl, found on tuning seeds where each rule was needed: 10
/// (a grout line above the table in the bowl's wall columns), 19 (one that
/// starts a few rows down the image, "in view" before), 22 (the two walls'
/// lines end apart, and the base's faint front lies under their mean
/// end). The rim and the base within a pixel of the truth.
#[test]
fn bowl_before_dark_wood_is_found_works() {
    for seed in [10, 19, 22] {
        let (view, truth) = found_on_reference("2", "bowl", seed);
        let view = view.unwrap_or_else(|| panic!("seed {seed}: no bowl"));
        let rim = ellipse_rows(view.rim_row_px, view.rim_half_minor_px);
        let base = ellipse_rows(view.bottom_row_px, view.bottom_half_minor_px);
        assert_within_a_pixel(&format!("seed {seed}: rim"), rim, truth.rim);
        assert_within_a_pixel(&format!("seed {seed}: base"), base, truth.base);
    }
}

/// Camera 3, tuning seed 188: the cup's rim front lies on the line where
/// the wall meets the table and is not seen. The second, lower search for
/// a rim's front (for a bowl's walls, which start up the rim's arc) found a
/// line far under it there, and the pour ended `done` 11 % short while
/// vision read 38.7 % for 40. The cup is either not found (as before that
/// search) or found with its rim within a pixel of the truth.
#[test]
fn rim_front_on_the_table_line_is_not_taken_under_it_works() {
    let (view, truth) = found_on_reference("3", "cup", 188);
    if let Some(view) = view {
        let rim = ellipse_rows(view.rim_row_px, view.rim_half_minor_px);
        assert_within_a_pixel("rim", rim, truth.rim);
    }
}

/// The bowl seen by `camera` under each of `CAMERA_SEEDS`, coke at 15-60 %
/// of its height under a head of `foam_mm`: the worst liquid error under
/// `liquid_max`, the worst foam top's under `foam_max`.
fn bowl_holds(camera: &str, foam_mm: f64, liquid_max: f32, foam_max: f32) {
    let bowl = look("bowl");
    let drink = Drink::load("coke").unwrap();
    let mut worst = Worst::default();
    for seed in CAMERA_SEEDS {
        let config = CameraConfig::load(camera).unwrap().perturbed(seed);
        let w = sweep_in(&bowl, 3..=12, &config, &drink, foam_mm, false);
        eprintln!(
            "bowl camera {camera} seed {seed} foam {foam_mm} mm: worst liquid {:.4} foam {:.4}",
            w.liquid, w.foam
        );
        worst.liquid = worst.liquid.max(w.liquid);
        worst.foam = worst.foam.max(w.foam);
    }
    assert!(
        worst.liquid < liquid_max,
        "foam {foam_mm} mm: worst liquid error {}",
        worst.liquid
    );
    assert!(
        worst.foam < foam_max,
        "foam {foam_mm} mm: worst foam error {}",
        worst.foam
    );
}

/// The bowl seen from above by camera 2, nominal and under the
/// perturbation seeds, at 15-60 % of its height. Its short walls curve in
/// to the base, so their edges sweep across many columns: before the
/// wood, the tiles' grout lines above the table in the same columns were
/// the longest run there and left the image, and the rim's front lay
/// below the search under the walls' tops (the wall lines start up the
/// rim's arc). Before 2026-12-24 the bowl was never found here.
#[test]
fn perception_coke_in_bowl_camera_2_works() {
    for (foam_mm, liquid_max) in [(0.0, 0.015), (3.0, 0.05)] {
        // Under a head the liquid is read through the front wall, which
        // camera 2 sees only a few rows of: up to 0.046 off here, the
        // head's top 0.023 (both from this test's print, 2026-12-24).
        bowl_holds("2", foam_mm, liquid_max, 0.025);
    }
}

/// The bowl (coke 30-40 % is what the paper poured into it), seen by
/// camera 1, nominal and under the perturbation seeds, at 15-60 % of its
/// height, without foam and under a thin head. Under a head the liquid
/// shows through the front wall only, and at 15 % its front lies below the
/// base's front in the image (the rounded bottom widens faster than the
/// view descends): there it is read at the head block's end or the head's
/// top, never as the bottom (d976e2e read 0 on seed 2, which rt-control
/// refuses as a drop).
#[test]
fn perception_coke_in_bowl_works() {
    for (foam_mm, liquid_max) in [(0.0, 0.015), (3.0, 0.03)] {
        // Under the head the front edge is read on the centre band's
        // median, which follows the edge's ellipse up each side: up to
        // 0.029 off here (75f7893, before the edge was looked for on the
        // rows just above the base: 0.051). Read on the centre columns
        // alone (d976e2e) it was 0.016 from 20 %, but pours then ended over
        // their targets (BENCHMARKS.md, session 14).
        bowl_holds("1", foam_mm, liquid_max, 0.02);
    }
}

/// A frame or two without the container (noise, a hand) keeps the
/// reference: the level is valid again as soon as the cup shows. Gone for
/// longer, the cup is another scene and needs a new reference.
#[test]
fn perception_keeps_reference_over_a_missed_frame_works() {
    let look = cup();
    let drink = Drink::load("coke").unwrap();
    let camera = CameraConfig::load("1").unwrap();
    let mut renderer = Renderer::new(&camera, Some(&look), 3);
    let mut frame = vec![0u8; renderer.frame_bytes()];
    let (w, h) = renderer.size();
    let mut estimator = Estimator::new();
    let mut seq = 0;
    let mut show = |renderer: &mut Renderer, estimator: &mut Estimator, scene: &Scene| {
        renderer.render(scene, &mut frame);
        seq += 1;
        estimator.estimate(&Rgb8::new(w, h, &frame).unwrap(), seq, 0)
    };
    let level_m = 0.5 * look.container().inner_height_m();
    let filled = Scene::of_drink(&drink, level_m, level_m, None);
    let gone = Scene {
        container_present: false,
        ..filled
    };
    for _ in 0..6 {
        show(
            &mut renderer,
            &mut estimator,
            &Scene::of_drink(&drink, 0.0, 0.0, None),
        );
    }
    assert!(show(&mut renderer, &mut estimator, &filled).level_valid());
    for _ in 0..2 {
        let e = show(&mut renderer, &mut estimator, &gone);
        assert!(!e.container_present && !e.level_valid(), "{e:?}");
    }
    let back = show(&mut renderer, &mut estimator, &filled);
    assert!(back.level_valid(), "{back:?}");
    assert!((back.liquid_level - 0.5).abs() < 0.02, "{back:?}");
    for _ in 0..20 {
        show(&mut renderer, &mut estimator, &gone);
    }
    let after = show(&mut renderer, &mut estimator, &filled);
    assert!(after.container_present && !after.level_valid(), "{after:?}");
}

/// The camera check (`perception::frame_check`) never takes a working
/// camera for a faulty one: every container (and none), every drink, each
/// camera nominal and perturbed (light level, noise), filling up with the
/// stream in front, over consecutive frames. Prints the largest black and
/// saturated shares it saw, against the fault's `FAULT_SHARE_MIN`.
#[test]
fn frame_check_passes_working_camera_works() {
    use perception::frame_check::FAULT_SHARE_MIN;
    use perception::FrameCheck;
    let (mut black, mut saturated) = (0.0f32, 0.0f32);
    for &container in Container::list() {
        let look = Container::load(container)
            .unwrap()
            .map(|c| container_look(&c));
        let height_m = look
            .as_ref()
            .map_or(0.1, |l| l.container().inner_height_m());
        for &name in CameraConfig::list() {
            for seed in [0, 1, 2] {
                let camera = CameraConfig::load(name).unwrap().perturbed(seed);
                let mut renderer = Renderer::new(&camera, look.as_ref(), seed);
                let mut frame = vec![0u8; renderer.frame_bytes()];
                let (w, h) = renderer.size();
                for &drink in Drink::list() {
                    let drink = Drink::load(drink).unwrap();
                    let mut check = FrameCheck::new();
                    for k in 0..8u64 {
                        let liquid_m = height_m * 0.12 * k as f64;
                        let mut scene =
                            Scene::of_drink(&drink, liquid_m, liquid_m, stream_on_odd(k, liquid_m));
                        scene.container_present = look.is_some();
                        renderer.render(&scene, &mut frame);
                        let v = check.check(&Rgb8::new(w, h, &frame).unwrap());
                        assert_eq!(
                            v.fault, None,
                            "{container} {} camera {name} seed {seed} frame {k}: {v:?}",
                            drink.name
                        );
                        black = black.max(v.black_share);
                        saturated = saturated.max(v.saturated_share);
                    }
                }
            }
        }
    }
    eprintln!(
        "working camera: black share at most {:.4}, saturated at most {:.4} (a fault from {FAULT_SHARE_MIN})",
        black, saturated
    );
    assert!(black < FAULT_SHARE_MIN / 2.0 && saturated < FAULT_SHARE_MIN / 2.0);
}

/// The arm in camera 2's view, its shadow on the table behind the glass
/// (taken out row by row, `level.rs` `row_shadow`): coke within 2 % of the
/// height on every seed.
#[test]
fn perception_arm_in_view_camera_2_works() {
    let drink = Drink::load("coke").unwrap();
    for seed in CAMERA_SEEDS {
        let camera = CameraConfig::load("2").unwrap().perturbed(seed);
        let worst = sweep_in(&cup(), 5..=16, &camera, &drink, 0.0, true);
        assert!(
            worst.liquid < 0.02,
            "seed {seed}: worst liquid error {}",
            worst.liquid
        );
    }
}
