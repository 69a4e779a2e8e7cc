//! `perception analyze` on pour-sim's renders, against the renderer's
//! truth: without a reference, and with the empty cup's frame as the
//! reference (`--reference`), both through the cell's estimator (what the
//! command runs first) and through the vessel `analyze` finds (what it
//! falls back to on a photograph, where the estimator sees no container).
//! The scenes are the cup, each camera at nominal pose, levels over the
//! pour's range, with and without a head.

use perception::analyze::{analyze, Analysis, ContainerMask};
use perception::analyze_reference::{analyze_against_reference, analyze_with_reference};
use perception::container::Intrinsics;
use perception::container::Scratch;
use perception::find_container;
use perception::Rgb8;
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, CameraConfig, Renderer, Scene};

/// Levels rendered, twentieths of the cup's height (30-80 %).
const LEVELS: [u64; 4] = [6, 9, 12, 16];

/// One render's answers, % of the height.
#[derive(Debug)]
struct Answers {
    truth_liquid_pct: f32,
    truth_foam_pct: f32,
    without: Analysis,
    with_cell: Analysis,
    against: Analysis,
    against_masked: Analysis,
}

/// Every camera, every level of `LEVELS`, `drink` under a head of `foam_mm`.
fn answers(drink: &str, foam_mm: f64) -> Vec<Answers> {
    let container = Container::load("cup").unwrap().unwrap();
    let look = container_look(&container);
    let height_m = container.inner_height_m();
    let drink = Drink::load(drink).unwrap();
    let mut out = Vec::new();
    for &name in CameraConfig::list() {
        let camera = CameraConfig::load(name).unwrap();
        let mut renderer = Renderer::new(&camera, Some(&look), 7);
        let (w, h) = renderer.size();
        let mut empty = vec![0u8; renderer.frame_bytes()];
        renderer.render(&Scene::of_drink(&drink, 0.0, 0.0, None), &mut empty);
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let view = find_container(
            &Rgb8::new(w, h, &empty).unwrap(),
            &Intrinsics::d435(w, h),
            &mut Scratch::default(),
        )
        .expect("the cup in the empty frame");
        let mask = ContainerMask::from_box(
            w,
            h,
            [
                view.left_px as usize,
                (view.rim_row_px - view.rim_half_minor_px) as usize,
                view.right_px as usize + 1,
                (view.bottom_row_px + view.bottom_half_minor_px) as usize + 1,
            ],
        );
        for k in LEVELS {
            let liquid_m = height_m * k as f64 / 20.0;
            let foam_m = (liquid_m + foam_mm / 1000.0).min(height_m);
            let scene = Scene::of_drink(&drink, liquid_m, foam_m, None);
            renderer.render(&scene, &mut frame);
            let truth = renderer.truth(&scene).unwrap();
            let image = Rgb8::new(w, h, &frame).unwrap();
            let reference = Rgb8::new(w, h, &empty).unwrap();
            let a = Answers {
                truth_liquid_pct: 100.0 * truth.liquid_level as f32,
                truth_foam_pct: 100.0 * truth.foam_top_level as f32,
                without: analyze(&image, None),
                with_cell: analyze_with_reference(&image, &reference, None, Intrinsics::d435(w, h)),
                against: analyze_against_reference(&image, &reference, None),
                against_masked: analyze_against_reference(&image, &reference, Some(&mask)),
            };
            eprintln!(
                "camera {name} {} k {k}: truth {:.1}/{:.1} without {:?}/{:?} ({:.2}) cell {:?}/{:?} ({:.2}) against {:?}/{:?} ({:.2} {:?}) masked {:?}/{:?} ({:.2} {:?})",
                drink.name,
                a.truth_liquid_pct,
                a.truth_foam_pct,
                a.without.liquid_level_pct,
                a.without.foam_top_pct,
                a.without.confidence,
                a.with_cell.liquid_level_pct,
                a.with_cell.foam_top_pct,
                a.with_cell.confidence,
                a.against.liquid_level_pct,
                a.against.foam_top_pct,
                a.against.confidence,
                a.against.reason,
                a.against_masked.liquid_level_pct,
                a.against_masked.foam_top_pct,
                a.against_masked.confidence,
                a.against_masked.reason,
            );
            out.push(a);
        }
    }
    out
}

/// Worst |error| of the liquid level against truth, points of %, over
/// `answers`, of the answer `pick` takes; a missing level counts as 100.
fn worst(answers: &[Answers], pick: impl Fn(&Answers) -> &Analysis) -> f32 {
    answers
        .iter()
        .map(|a| {
            pick(a)
                .liquid_level_pct
                .map_or(100.0, |l| (l - a.truth_liquid_pct).abs())
        })
        .fold(0.0, f32::max)
}

/// `--reference` on renders: the cell's estimator finds the cup, so the
/// answer is the cell's, within 3 points of the height (the cell's own
/// tolerance is 2.5, `perception_on_renders`; sprite, not in that test,
/// measures 2.5 here at 80 % on camera 2), for dark, tinted and clear
/// drinks, with and without a head; and, where `analyze` without the
/// reference found a level, never worse than it (within the head's
/// tolerance).
#[test]
fn analyze_reference_on_renders_works() {
    /// Points of %.
    const LIQUID_PCT: f32 = 3.0;
    const FOAM_PCT: f32 = 2.5;
    for (drink, foam_mm) in [
        ("coke", 0.0),
        ("coke", 8.0),
        ("beer", 8.0),
        ("mtn-dew", 0.0),
        ("sprite", 0.0),
        ("water", 0.0),
    ] {
        let all = answers(drink, foam_mm);
        let with = worst(&all, |a| &a.with_cell);
        let without = worst(&all, |a| &a.without);
        eprintln!(
            "{drink} foam {foam_mm} mm: worst |error| with the reference {with:.1}, without {without:.1}, the fallback alone {:.1}",
            worst(&all, |a| &a.against)
        );
        assert!(with <= LIQUID_PCT, "{drink}: worst {with:.1} points");
        for a in &all {
            let c = &a.with_cell;
            // Never worse than without it, where that found a level.
            if let (Some(w), Some(o)) = (c.liquid_level_pct, a.without.liquid_level_pct) {
                assert!(
                    (w - a.truth_liquid_pct).abs() <= (o - a.truth_liquid_pct).abs() + FOAM_PCT,
                    "{drink}: {w:.1} with, {o:.1} without, truth {:.1}",
                    a.truth_liquid_pct
                );
            }
            assert!(c.container_present && c.container_transparent, "{c:?}");
            let foam = c.foam_top_pct.unwrap_or(c.liquid_level_pct.unwrap_or(0.0));
            assert!(
                (foam - a.truth_foam_pct).abs() <= FOAM_PCT,
                "{drink}: foam {foam:.1} against {:.1}",
                a.truth_foam_pct
            );
        }
    }
}
