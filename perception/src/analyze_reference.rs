//! One still image against the same view with the container empty
//! (`perception analyze IMAGE --reference EMPTY`).
//!
//! Two ways, the cell's first:
//! 1. The cell's estimator (`Estimator`) on the reference, then on the
//!    image. Its container search needs the rim's highlight and the
//!    base's ring as the cell's camera sees them; where it finds the
//!    container (pour-sim's frames, a cell camera), its levels are the
//!    cell's own.
//! 2. Otherwise (a photograph: the estimator sees no container), the
//!    vessel as `analyze` finds it (in the image, else in the empty
//!    reference; or the user's mask) and, inside it, each row's change
//!    from the reference, pixel by pixel. The rows under the rim are empty
//!    in both: their change is the noise. The contents are the block of
//!    rows below that changed; the liquid surface is where the change has
//!    climbed half way to the block's; a head is the block's top rows
//!    when they are lighter than the reference above rows that are darker
//!    (a drink absorbs, foam scatters light back). The floor is
//!    `analyze`'s when a coloured drink's own colour gave it (the colour
//!    shows through a thick base, which the change would count), else
//!    where the change ends (a clear drink: the base below it looks as it
//!    did).
//!
//! The reference only ever adds: a level `analyze` found without it is
//! kept, and the reference confirms it (a better confidence) or doubts it
//! (a lower one, with the reason); its own level is given where `analyze`
//! saw none; a head is added. When it is not the same view (the background
//! beside the glass changed), or it shows the same contents as the image,
//! the answer is `analyze`'s without it, and the reason says why.

use crate::analyze::{
    analyze_parts, l1, longest_run, median, Analysis, ContainerMask, Parts, Smoothed, Vessel,
    VesselRows, BAND_SHARE, DIFFER_MIN_SUM, EMPTY_FROM_SHARE, EMPTY_TO_SHARE, LIQUID_GAP_SHARE,
    LOW_CONFIDENCE, MARGIN_FROM_SHARE, MARGIN_TO_SHARE, STAYS_SHARE,
};
use crate::container::Intrinsics;
use crate::{ContainerView, Estimator, Rgb8};
use shared_types::LevelEstimate;

/// Frames of the reference fed to the in-cell estimator: the number it
/// averages before it has a reference.
const REFERENCE_FEEDS: usize = 4;
/// The background beside the glass differs from the reference's by more
/// than this, summed RGB (median over the margins): another view, or
/// other light (twice a pixel's "stands out" difference: past JPEG noise
/// and a small exposure step).
const VIEW_CHANGED_SUM: f32 = 2.0 * DIFFER_MIN_SUM;
/// The glass's walls in the image and in the reference within this share
/// of its width: the same glass in the same place (a real reference of the
/// same view puts them within a pixel or two; another glass, or the camera
/// moved, further).
const SAME_PLACE_SHARE: f32 = 0.01;
/// A row changed: its change exceeds the empty rows' by this many times
/// their spread ...
const CHANGE_SPREADS: f32 = 4.0;
/// ... and by at least this, summed RGB (4 grey levels a channel).
const CHANGE_MIN_SUM: f32 = 12.0;
/// The surface is where the change has climbed this share of the way from
/// the empty rows' to the contents' (the middle of the surface ellipse's
/// band, the convention of `analyze` and the photos' truth).
const SURFACE_CHANGE_SHARE: f32 = 0.5;
/// Contents whose change is this many times the noise margin above the
/// empty rows' give full confidence in the reading.
const FULL_CHANGE_MARGINS: f32 = 4.0;
/// The reference's surface and `analyze`'s agree within this share of the
/// height: both are kept as one reading, at the better confidence.
const AGREE_SHARE: f32 = 0.05;
/// Confidence when the image matches the empty reference and `analyze`
/// saw nothing either: an empty glass (or a clear drink that changes
/// nothing, which the reference would show).
const EMPTY_CONFIDENCE: f32 = 0.6;
/// A clear drink's level, or one seen only against the reference: at
/// most this (the change's rows were checked on renders, never against a
/// real photo's empty glass).
const CLEAR_AGAINST_CONFIDENCE: f32 = 0.45;
/// At most this when the image matches the reference but `analyze` sees
/// a surface without it: the reference may not be empty.
const CONTRADICTED_CONFIDENCE: f32 = 0.3;

/// The image against the reference: the cell's estimator where it finds
/// the container, the vessel's rows against the reference otherwise.
/// `camera` is for the estimator's perspective.
pub fn analyze_with_reference(
    image: &Rgb8,
    reference: &Rgb8,
    mask: Option<&ContainerMask>,
    camera: Intrinsics,
) -> Analysis {
    if let Some(cell) = cell_estimate(image, reference, mask, camera) {
        return cell;
    }
    analyze_against_reference(image, reference, mask)
}

/// The cell's estimator on the reference and the image, when it finds the
/// container (inside the mask, when there is one).
fn cell_estimate(
    image: &Rgb8,
    reference: &Rgb8,
    mask: Option<&ContainerMask>,
    camera: Intrinsics,
) -> Option<Analysis> {
    let mut estimator = Estimator::new().with_intrinsics(camera);
    for seq in 0..REFERENCE_FEEDS as u64 {
        estimator.estimate(reference, seq, 0);
    }
    let estimate = estimator.estimate(image, REFERENCE_FEEDS as u64, 0);
    let view = *estimator.view()?;
    let in_mask = mask.is_none_or(|m| {
        m.bounds().is_some_and(|(top, bottom, left, right)| {
            let (x, y) = (
                view.centre_px(),
                0.5 * (view.rim_row_px + view.bottom_row_px),
            );
            (left as f32..=right as f32 + 1.0).contains(&x)
                && (top as f32..=bottom as f32 + 1.0).contains(&y)
        })
    });
    (estimate.container_present && in_mask).then(|| of_estimate(&estimate, &view))
}

/// The in-cell estimator's answer in `analyze`'s terms.
fn of_estimate(estimate: &LevelEstimate, view: &ContainerView) -> Analysis {
    let valid = estimate.level_valid();
    let reason = if !estimate.container_transparent {
        Some("opaque container: its contents cannot be seen")
    } else if estimate.confidence < LOW_CONFIDENCE {
        Some("a faint change against the reference")
    } else {
        None
    };
    // The estimator's levels are along the wall's back line; the overlay
    // draws the rows at the ellipses' centres, linear in between.
    let row_of = |level: f32| view.bottom_row_px - level * (view.bottom_row_px - view.rim_row_px);
    let foam_seen = valid && estimate.foam_seen();
    Analysis {
        container_present: estimate.container_present,
        container_transparent: estimate.container_transparent,
        container_box: Some([
            view.left_px.max(0.0) as u32,
            (view.rim_row_px - view.rim_half_minor_px).max(0.0) as u32,
            view.right_px.max(0.0) as u32,
            (view.bottom_row_px + view.bottom_half_minor_px).max(0.0) as u32,
        ]),
        liquid_level_pct: valid.then_some(100.0 * estimate.liquid_level),
        foam_top_pct: foam_seen.then_some(100.0 * estimate.foam_top_level),
        confidence: estimate.confidence,
        reason: reason.map(str::to_string),
        rows: Some(VesselRows {
            left_px: view.left_px,
            right_px: view.right_px,
            rim_px: view.rim_row_px,
            surface_px: valid.then(|| row_of(estimate.liquid_level)),
            foam_top_px: foam_seen.then(|| row_of(estimate.foam_top_level)),
            floor_px: view.bottom_row_px,
        }),
    }
}

/// The vessel as `analyze` finds it, its rows measured against the
/// reference (the second way of the module's doc), whatever the cell's
/// estimator would say.
pub fn analyze_against_reference(
    image: &Rgb8,
    reference: &Rgb8,
    mask: Option<&ContainerMask>,
) -> Analysis {
    let parts = analyze_parts(image, mask);
    let Some(reference_smoothed) = same_size(image, reference).then(|| Smoothed::of(reference))
    else {
        let mut alone = parts.analysis;
        alone.reason = Some("the reference is not of the image's size: measured without it".into());
        alone.confidence = alone.confidence.min(LOW_CONFIDENCE - 0.01);
        return alone;
    };
    // The glass may stand out better with liquid in it; else the empty one.
    // (`Some`: found in the reference, whose inside says whether it is
    // transparent.)
    let in_reference = analyze_parts(reference, mask).vessel;
    // Both show a glass, in other places: another glass or another view.
    let moved = match (parts.vessel, in_reference) {
        (Some(a), Some(b)) => !same_place(&a, &b),
        _ => false,
    };
    let (vessel, found_in_reference) = match parts.vessel {
        Some(v) => (v, None),
        None => match in_reference {
            Some(v) => (
                v,
                Some(
                    analyze_parts(reference, mask)
                        .analysis
                        .container_transparent,
                ),
            ),
            None => {
                let mut none = parts.analysis;
                none.reason =
                    Some("no container: nothing stands out in the image or the reference".into());
                return none;
            }
        },
    };
    let mut without = parts.analysis.clone();
    if let Some(transparent) = found_in_reference {
        without.container_present = true;
        without.container_transparent = transparent;
        without.container_box = vessel.box_to(0.0);
    }
    if moved || view_changed(&parts.smoothed, &reference_smoothed) {
        without.reason = Some(
            "the reference is not the same view (the background or the glass moved): measured \
             without it"
                .into(),
        );
        without.confidence = without.confidence.min(LOW_CONFIDENCE - 0.01);
        return without;
    }
    if !without.container_transparent {
        return without;
    }
    let change = RowChanges::of(&parts.smoothed, &reference_smoothed, &vessel);
    combine(&parts, without, &vessel, change.read(&vessel))
}

/// The glass in the image and in the reference stand in one place: their
/// walls within `SAME_PLACE_SHARE` of the width (at least 2 px).
fn same_place(a: &Vessel, b: &Vessel) -> bool {
    let tolerance = (SAME_PLACE_SHARE * a.width_px()).max(2.0);
    (a.left_px - b.left_px).abs() <= tolerance && (a.right_px - b.right_px).abs() <= tolerance
}

fn same_size(image: &Rgb8, reference: &Rgb8) -> bool {
    (image.width, image.height) == (reference.width, reference.height)
}

/// Whether the background (the image's margins, where no container is
/// looked for) differs from the reference's: another view or other light.
fn view_changed(image: &Smoothed, reference: &Smoothed) -> bool {
    let w = image.width;
    let from = (MARGIN_FROM_SHARE * w as f32) as usize;
    let to = ((MARGIN_TO_SHARE * w as f32) as usize)
        .max(from + 2)
        .min(w / 2);
    let mut differences = Vec::new();
    for y in (0..image.height).step_by(2) {
        for x in (from..to).chain(w - to..w - from) {
            differences.push(l1(image.at(x, y), reference.at(x, y)));
        }
    }
    median(&mut differences) > VIEW_CHANGED_SUM
}

/// Per row of the vessel, the centre band's change from the reference.
struct RowChanges {
    /// Median over the band of each pixel's difference, summed RGB.
    change_sum: Vec<f32>,
    /// The band is lighter than in the reference (median).
    lighter: Vec<bool>,
}

impl RowChanges {
    fn of(image: &Smoothed, reference: &Smoothed, vessel: &Vessel) -> RowChanges {
        let (w, h) = (image.width, image.height);
        let centre = 0.5 * (vessel.left_px + vessel.right_px);
        let half = 0.5 * vessel.width_px();
        let a = (centre - BAND_SHARE * half).clamp(0.0, w as f32) as usize;
        let b = ((centre + BAND_SHARE * half).clamp(0.0, w as f32) as usize)
            .max(a + 1)
            .min(w);
        let mut change_sum = vec![0.0; h];
        let mut lighter = vec![false; h];
        let (mut differences, mut brighter) = (Vec::new(), Vec::new());
        for y in vessel.rim_row..=vessel.search_end.min(h - 1) {
            differences.clear();
            brighter.clear();
            for x in a..b {
                let (p, q) = (image.at(x, y), reference.at(x, y));
                differences.push(l1(p, q));
                brighter.push(p[0] + p[1] + p[2] - (q[0] + q[1] + q[2]));
            }
            change_sum[y] = median(&mut differences);
            lighter[y] = median(&mut brighter) > 0.0;
        }
        RowChanges {
            change_sum,
            lighter,
        }
    }

    /// The contents' rows, or `None` when nothing changed.
    fn read(&self, vessel: &Vessel) -> Option<Change> {
        let rim = vessel.rim_row;
        let height = (vessel.walls_bottom.max(rim + 4) - rim) as f32;
        let at = |share: f32| rim + (share * height) as usize;
        let empty = at(EMPTY_FROM_SHARE)..at(EMPTY_TO_SHARE).max(at(EMPTY_FROM_SHARE) + 2);
        let end = vessel.search_end.min(self.change_sum.len() - 1);
        if empty.end + 2 >= end {
            return None;
        }
        let noise = median(&mut self.change_sum[empty.clone()].to_vec());
        let spread = median(
            &mut self.change_sum[empty.clone()]
                .iter()
                .map(|c| (c - noise).abs())
                .collect::<Vec<_>>(),
        )
        .max(1.0);
        let margin = (CHANGE_SPREADS * spread).max(CHANGE_MIN_SUM);
        let changed: Vec<bool> = (0..=end)
            .map(|y| y >= empty.end && self.change_sum[y] >= noise + margin)
            .collect();
        let stays = ((STAYS_SHARE * height) as usize).max(2);
        let gap = ((LIQUID_GAP_SHARE * height) as usize).max(2);
        let (top, bottom) = longest_run(&changed, gap)?;
        if bottom - top + 1 < stays {
            return None;
        }
        let body = median(&mut self.change_sum[top..=bottom].to_vec());
        let half_way = noise + SURFACE_CHANGE_SHARE * (body - noise);
        // The surface: where the change first climbs half way, at the
        // block's top (the block starts where it passed the noise margin).
        let crossing = |from: usize| {
            (from..=bottom)
                .find(|&y| self.change_sum[y] >= half_way)
                .unwrap_or(from) as f32
                + 0.5
        };
        let top_px = crossing(top);
        // A head: lighter rows at the top over a lasting block of darker
        // ones (the liquid under it).
        let darker_from = (top..=bottom.saturating_sub(stays)).find(|&y| {
            (y..y + stays).all(|y| !self.lighter[y] && self.change_sum[y] >= noise + margin)
        });
        let foam_rows = darker_from.filter(|&d| {
            d >= top + stays
                && top_px + stays as f32 <= d as f32
                && (top..d).filter(|&y| self.lighter[y]).count() * 2 >= d - top
        });
        let (surface_px, foam_top_px) = match foam_rows {
            Some(d) => (d as f32 + 0.5, Some(top_px)),
            None => (top_px, None),
        };
        Some(Change {
            surface_px,
            foam_top_px,
            end_px: bottom as f32 + 1.0,
            confidence: ((body - noise) / margin / FULL_CHANGE_MARGINS).min(1.0),
        })
    }
}

/// What changed from the reference, px.
#[derive(Debug, Clone, Copy)]
struct Change {
    /// The liquid's surface.
    surface_px: f32,
    /// A head's top, when one was seen.
    foam_top_px: Option<f32>,
    /// Where the change ends.
    end_px: f32,
    /// 0..1: how far the contents' change stands above the noise.
    confidence: f32,
}

/// The reading against the reference together with the one without it.
fn combine(parts: &Parts, without: Analysis, vessel: &Vessel, change: Option<Change>) -> Analysis {
    let rim = vessel.rim_row as f32;
    let Some(change) = change else {
        // Without the reference a surface was seen: the reference holds
        // the same contents (it is not empty), or a clear drink's faint
        // change was noise; either way the level is read without it.
        if without.rows.is_some_and(|r| r.surface_px.is_some()) {
            return Analysis {
                confidence: CONTRADICTED_CONFIDENCE.min(without.confidence),
                reason: Some(
                    "the image does not differ from the reference, yet a liquid is seen in \
                     it: the reference may not be empty (the level is read without it)"
                        .into(),
                ),
                ..without
            };
        }
        let floor = without
            .rows
            .map_or(vessel.walls_bottom as f32, |r| r.floor_px);
        return Analysis {
            liquid_level_pct: Some(0.0),
            foam_top_pct: None,
            confidence: EMPTY_CONFIDENCE,
            reason: Some("the image does not differ from the empty reference: empty".into()),
            container_box: vessel.box_to(floor),
            rows: Some(VesselRows {
                left_px: vessel.left_px,
                right_px: vessel.right_px,
                rim_px: rim,
                surface_px: None,
                foam_top_px: None,
                floor_px: floor,
            }),
            ..without
        };
    };
    // A coloured drink's floor is where its colour ends; a clear one's
    // where it stops changing the view.
    let floor = match without.rows {
        Some(r) if parts.coloured => r.floor_px,
        _ => change.end_px,
    };
    let level = vessel.level_pct(change.surface_px, floor);
    let agrees = without
        .liquid_level_pct
        .is_some_and(|l| (l - level).abs() <= 100.0 * AGREE_SHARE);
    // A surface seen without the reference keeps its level: no photo has
    // its empty glass, so the change's rows were checked on renders only,
    // and an empty reference that is not quite the image's view moves the
    // change's start, not a drink's colour or a meniscus. The reference
    // confirms the level (a better confidence) or, where the two
    // disagree, doubts it. Where nothing was seen without it, the change
    // gives the level (a clear drink the background barely shows).
    if without.rows.is_some_and(|r| r.surface_px.is_some()) {
        let foam_top_pct = change.foam_top_px.map(|f| vessel.level_pct(f, floor));
        let cap = if parts.coloured {
            1.0
        } else {
            CLEAR_AGAINST_CONFIDENCE
        };
        return if agrees {
            Analysis {
                confidence: change.confidence.min(cap).max(without.confidence),
                foam_top_pct,
                ..without
            }
        } else {
            Analysis {
                confidence: without.confidence.min(LOW_CONFIDENCE - 0.01),
                reason: Some(
                    "the level against the reference differs from the one without it (kept)".into(),
                ),
                foam_top_pct,
                ..without
            }
        };
    }
    // Nothing seen without the reference: the change's level, never above
    // the cap (checked on renders only).
    let confidence = change.confidence.min(CLEAR_AGAINST_CONFIDENCE);
    let reason = Some(if change.confidence < LOW_CONFIDENCE {
        "a faint change against the reference"
    } else {
        "a level read from the change against the reference alone"
    });
    Analysis {
        liquid_level_pct: Some(level),
        foam_top_pct: change.foam_top_px.map(|f| vessel.level_pct(f, floor)),
        confidence,
        reason: reason.map(str::to_string),
        container_box: vessel.box_to(floor),
        rows: Some(VesselRows {
            left_px: vessel.left_px,
            right_px: vessel.right_px,
            rim_px: rim,
            surface_px: Some(change.surface_px),
            foam_top_px: change.foam_top_px,
            floor_px: floor,
        }),
        ..without
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plain wall over a table, `w` x `h`, with a glass's dark walls from
    /// `rim` to `bottom` and, from `surface` down (when given), an orange
    /// liquid; `light` is added to every pixel (another exposure).
    fn scene(w: usize, h: usize, surface: Option<usize>, light: u8) -> Vec<u8> {
        scene_at(w, h, surface, light, 0)
    }

    /// As [`scene`], the glass `shift` px to the right.
    fn scene_at(w: usize, h: usize, surface: Option<usize>, light: u8, shift: usize) -> Vec<u8> {
        let (rim, bottom) = (40, 200);
        let (left, right) = (w / 3 + shift, 2 * w / 3 + shift);
        let mut pixels = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let back: [u8; 3] = if y < h * 2 / 3 {
                    [200, 200, 196]
                } else {
                    [150, 135, 120]
                };
                let inside = (rim..bottom).contains(&y) && (left..=right).contains(&x);
                let wall = inside && (x <= left + 2 || x >= right - 2);
                let c = if wall {
                    [60, 60, 60]
                } else if inside && surface.is_some_and(|s| y >= s) {
                    [190, 90, 20]
                } else if inside {
                    back.map(|v| v - v / 12)
                } else {
                    back
                };
                pixels.extend(c.map(|v| v.saturating_add(light)));
            }
        }
        pixels
    }

    const W: usize = 320;
    const H: usize = 240;

    fn against(image: &[u8], reference: &[u8]) -> Analysis {
        let image = Rgb8::new(W, H, image).expect("sized");
        let reference = Rgb8::new(W, H, reference).expect("sized");
        analyze_with_reference(&image, &reference, None, Intrinsics::d435(W, H))
    }

    #[test]
    fn reference_drawn_glass_confirms_level_works() {
        let empty = scene(W, H, None, 0);
        let full = scene(W, H, Some(120), 0);
        let alone = crate::analyze::analyze(&Rgb8::new(W, H, &full).expect("sized"), None);
        let a = against(&full, &empty);
        assert!(a.container_present && a.container_transparent, "{a:?}");
        assert_eq!(a.liquid_level_pct, alone.liquid_level_pct, "{a:?}");
        assert!(a.confidence >= alone.confidence, "{a:?} against {alone:?}");
        let level = a.liquid_level_pct.expect("a level");
        assert!((level - 50.0).abs() < 3.0, "{a:?}");
    }

    #[test]
    fn reference_same_as_empty_image_works() {
        let empty = scene(W, H, None, 0);
        let a = against(&empty, &empty);
        assert!(a.container_present, "{a:?}");
        assert_eq!(a.liquid_level_pct, Some(0.0), "{a:?}");
        assert!(a.reason.is_some_and(|r| r.contains("empty reference")));
    }

    #[test]
    fn reference_not_empty_doubted_works() {
        let full = scene(W, H, Some(120), 0);
        let a = against(&full, &full);
        assert!(
            a.container_present && a.confidence < LOW_CONFIDENCE,
            "{a:?}"
        );
        assert!(a.reason.is_some_and(|r| r.contains("may not be empty")));
    }

    #[test]
    fn reference_other_view_left_out_fails() {
        let brighter = scene(W, H, None, 40);
        let full = scene(W, H, Some(120), 0);
        let a = against(&full, &brighter);
        assert!(a.confidence < LOW_CONFIDENCE, "{a:?}");
        assert!(a.reason.is_some_and(|r| r.contains("not the same view")));
    }

    #[test]
    fn reference_glass_moved_left_out_fails() {
        let elsewhere = scene_at(W, H, None, 0, 20);
        let full = scene(W, H, Some(120), 0);
        let a = against(&full, &elsewhere);
        assert!(a.confidence < LOW_CONFIDENCE, "{a:?}");
        assert!(a.reason.is_some_and(|r| r.contains("not the same view")));
    }
}
