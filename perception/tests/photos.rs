//! `perception analyze` on the real photographs of `../shared/photos`
//! (beside the workspace; not in the repository for their licences),
//! against the levels read by eye in its `truth.json`. Skips in one line
//! where the folder is absent (a fresh clone, CI).
//!
//! Tolerances, points of % of the container's height (the goals;
//! BENCHMARKS.md has the table):
//! - all nine, no mask and no reference: mean |error| <= 3, worst <= 6;
//!   the same with a mask drawn from `vessel_box`;
//! - the coloured drinks (`siv_*`: orange soda, cola, dark juice) alone
//!   the same (the clear water is the fragile part: its change is near
//!   the noise);
//! - without a mask, every glass is found, transparent, its box within
//!   0.8 intersection over union of `vessel_box`;
//! - any answer off by more than 6 points must say it is unsure:
//!   confidence under 0.5 and a reason.

use perception::analyze::LOW_CONFIDENCE;
use perception::photo_truth::{measure_all, summary, Measured};
use std::path::PathBuf;

const COLOURED_MEAN_PCT: f32 = 3.0;
const COLOURED_WORST_PCT: f32 = 6.0;
const ALL_MEAN_PCT: f32 = 3.0;
const ALL_WORST_PCT: f32 = 6.0;
/// Off by more than this, an answer must carry low confidence.
const UNSURE_BEYOND_PCT: f32 = 6.0;
/// The container found without a mask overlaps `vessel_box` by at least
/// this intersection over union (measured 0.88-0.98: the thick bases'
/// lower part, under a caustic, is not always in the box).
const BOX_MIN_IOU: f32 = 0.8;

/// Intersection over union of two `[x0, y0, x1, y1]` boxes.
fn iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let area = |r: [f32; 4]| (r[2] - r[0]) * (r[3] - r[1]);
    let inter = w * h;
    inter / (area(a) + area(b) - inter)
}

fn photos() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/photos");
    if dir.join("truth.json").is_file() {
        Some(dir)
    } else {
        println!("photos: {} not found, skipped", dir.display());
        None
    }
}

fn table(title: &str, measured: &[Measured]) {
    println!("{title}");
    for m in measured {
        println!(
            "  {:16} truth {:5.1} found {:>6} confidence {:.2} {}",
            m.truth.file,
            m.truth.level_pct,
            m.analysis
                .liquid_level_pct
                .map_or("-".into(), |l| format!("{l:.1}")),
            m.analysis.confidence,
            m.analysis.reason.as_deref().unwrap_or("")
        );
    }
}

fn check_unsure_when_off(measured: &[Measured]) {
    for m in measured {
        let off = m.error_pct().map_or(f32::INFINITY, f32::abs);
        if off > UNSURE_BEYOND_PCT {
            assert!(
                m.analysis.confidence < LOW_CONFIDENCE && m.analysis.reason.is_some(),
                "{}: off by {off:.1} points with confidence {:.2} and no doubt said",
                m.truth.file,
                m.analysis.confidence
            );
        }
    }
}

#[test]
fn analyze_real_photos_levels_works() {
    let Some(dir) = photos() else { return };
    for with_mask in [false, true] {
        let all = measure_all(&dir, with_mask).expect("the photos and truth.json read");
        assert_eq!(all.len(), 9, "nine photos in truth.json");
        table(if with_mask { "with mask" } else { "no mask" }, &all);
        let (mean, worst) = coloured_summary(&all);
        println!("coloured drinks: mean {mean:.1}, worst {worst:.1}");
        assert!(
            mean <= COLOURED_MEAN_PCT && worst <= COLOURED_WORST_PCT,
            "coloured drinks (mask {with_mask}): mean {mean:.1} (<= {COLOURED_MEAN_PCT}), worst {worst:.1} (<= {COLOURED_WORST_PCT})"
        );
        let (mean, worst) = summary(&all);
        println!("all nine: mean {mean:.1}, worst {worst:.1}");
        assert!(
            mean <= ALL_MEAN_PCT && worst <= ALL_WORST_PCT,
            "all nine (mask {with_mask}): mean {mean:.1} (<= {ALL_MEAN_PCT}), worst {worst:.1} (<= {ALL_WORST_PCT})"
        );
        check_unsure_when_off(&all);
        for m in all.iter().filter(|_| !with_mask) {
            let a = &m.analysis;
            assert!(
                a.container_present && a.container_transparent,
                "{}: {a:?}",
                m.truth.file
            );
            let found = a.container_box.expect("a box").map(|v| v as f32);
            let truth = m.truth.vessel_box.map(|v| v as f32);
            let overlap = iou(found, truth);
            assert!(
                overlap >= BOX_MIN_IOU,
                "{}: box {found:?} against {truth:?}: IoU {overlap:.2} (>= {BOX_MIN_IOU})",
                m.truth.file
            );
        }
    }
}

#[test]
fn analyze_background_crop_no_container_works() {
    let Some(dir) = photos() else { return };
    // The wall above the glass in a photo: real texture, no container.
    let image = perception::image_file::read_image(&dir.join("siv_A-A.jpg")).expect("read");
    let (w, rows) = (image.width, 60);
    let crop = &image.pixels[..w * rows * 3];
    let view = perception::Rgb8::new(w, rows, crop).expect("sized");
    let a = perception::analyze::analyze(&view, None);
    assert!(!a.container_present, "{a:?}");
    assert!(a.reason.is_some());
}

/// `--reference` on the photos, none of which has its empty glass: given
/// the photo itself or the photo with its glass painted over by the
/// background beside it, the container is still found (never "no
/// container seen"), every level is the one without the reference (never
/// worse), any answer far off says it is unsure, and given the photo
/// itself a coloured drink's answer says the reference is not empty.
#[test]
fn analyze_real_photos_reference_stand_ins_works() {
    use perception::photo_truth::{measure_all_against, StandIn};
    let Some(dir) = photos() else { return };
    let without = measure_all(&dir, false).expect("the photos read");
    for stand_in in [StandIn::Itself, StandIn::PaintedEmpty] {
        let all = measure_all_against(&dir, stand_in).expect("the photos read");
        table(&format!("--reference {stand_in:?}"), &all);
        for (m, alone) in all.iter().zip(&without) {
            let a = &m.analysis;
            assert!(
                a.container_present && a.container_transparent,
                "{}: {a:?}",
                m.truth.file
            );
            assert!(a.liquid_level_pct.is_some(), "{}: {a:?}", m.truth.file);
            // Never worse than without it: a level found without the
            // reference is kept.
            assert_eq!(
                a.liquid_level_pct, alone.analysis.liquid_level_pct,
                "{}: the level without the reference is kept",
                m.truth.file
            );
            if stand_in == StandIn::Itself && m.truth.file.starts_with("siv_") {
                assert!(
                    a.confidence < LOW_CONFIDENCE && a.reason.is_some(),
                    "{}: {a:?}",
                    m.truth.file
                );
            }
        }
        let (mean, worst) = coloured_summary(&all);
        assert!(
            mean <= COLOURED_MEAN_PCT && worst <= COLOURED_WORST_PCT,
            "{stand_in:?}: mean {mean:.1}, worst {worst:.1}"
        );
        check_unsure_when_off(&all);
    }
}

/// Mean and worst |error| over the coloured drinks (files `siv_*`), whose
/// level the photo test holds to the tighter tolerance.
fn coloured_summary(all: &[Measured]) -> (f32, f32) {
    let coloured: Vec<Measured> = all
        .iter()
        .filter(|m| m.truth.file.starts_with("siv_"))
        .cloned()
        .collect();
    summary(&coloured)
}
