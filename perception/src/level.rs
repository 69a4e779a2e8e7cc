//! Liquid and foam levels inside a found container, by difference against
//! an empty-container reference.
//!
//! Seen from above the rim, a horizontal surface is an ellipse. The top of
//! what changed is the *back* of the topmost surface (foam top, or liquid
//! when there is no foam). Under foam, the liquid shows through the front
//! wall only, so the foam/liquid boundary is the *front* of the liquid
//! surface. `ContainerView::fraction_of_edge` turns either into a fraction
//! of the container's height.
//!
//! The camera's auto-exposure drifts by a few percent between the reference
//! and a later frame, and the room's light with it: every frame is compared
//! with the reference scaled by the gain measured on the background beside
//! the container ([`exposure_ratio`]), where nothing is ever poured.

use crate::container::Intrinsics;
use crate::{ContainerView, Rgb8};

/// Scale of a clear change: the 70th percentile over the centre band of
/// the summed absolute RGB difference (sensor noise of 2 grey levels gives
/// about 7-10).
const CHANGED_SUM: f32 = 16.0;
/// A row changed when that percentile exceeds this, or the frame's noise
/// floor plus `NOISE_MARGIN`: water on a plain table changes a row by
/// little more than the noise (its surface reflects a wall of much the same
/// colour), and four changed rows of six are needed to start the contents.
const CHANGED_MIN: f32 = 10.0;
const NOISE_MARGIN: f32 = 3.0;
/// Foam is white or cream (a chroma of at most about 0.45); a tinted drink
/// seen through the wall (beer, MTN DEW) is far more saturated (0.8-1.1).
const FOAM_CHROMA_MAX: f32 = 0.7;
/// A row of a block of foam has at least this fraction of the grey level
/// of the block's first rows.
const FOAM_SAME_GREY: f32 = 0.8;

/// What one frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Levels {
    /// Liquid level, fraction of container height.
    pub liquid: f32,
    /// Foam top, fraction of container height (`>= liquid`).
    pub foam_top: f32,
    /// Foam was seen above the liquid.
    pub foam_seen: bool,
    /// 0..1, from the contrast at the edge that set the level.
    pub confidence: f32,
    /// Row of the topmost surface's back edge on the centre column, px
    /// (0 when nothing was found).
    pub top_edge_px: f32,
    /// Exposure of the frame over the reference's.
    pub gain: f32,
}

/// Per-row statistics, reused from frame to frame.
#[derive(Debug, Default)]
pub struct Scratch {
    gain: Vec<f32>,
    band: Vec<f32>,
    band_ratio: Vec<f32>,
    band_chroma: Vec<f32>,
    change: Vec<f32>,
    ratio: Vec<f32>,
    foam: Vec<bool>,
    grey: Vec<f32>,
}

impl Scratch {
    fn ratio_at(&self, y: usize) -> f32 {
        self.ratio.get(y).copied().unwrap_or(1.0)
    }
}

/// The back edge of the topmost surface, continuous row, and a confidence.
///
/// Just below the back of a surface, rays cross only a sliver of liquid, so
/// the change ramps up from nothing as the path through the liquid grows
/// (slowly for a clear drink, fast for a dark one). The edge is where that
/// ramp, extended upward as a straight line, meets the noise floor.
fn back_edge(change: &[f32], top: usize, y_top: usize, y_bottom: usize) -> (f32, f32, usize) {
    // The ramp's tail above the changed region, and the noise floor above it.
    const TAIL_ABOVE_FLOOR: f32 = 4.0;
    let floor_rows = y_top..top.saturating_sub(3).max(y_top);
    let mut floor = if floor_rows.len() >= 3 {
        median_of(&change[floor_rows])
    } else {
        5.0
    };
    let mut start = top;
    while start > y_top && change[start - 1] > floor + TAIL_ABOVE_FLOOR {
        start -= 1;
    }
    if start < top.saturating_sub(1) {
        let rows = y_top..start.saturating_sub(2).max(y_top);
        if rows.len() >= 3 {
            floor = median_of(&change[rows]);
        }
    }
    let plateau_rows = top..(top + 12).min(y_bottom);
    let plateau = if plateau_rows.is_empty() {
        change[top]
    } else {
        median_of(&change[plateau_rows])
    };
    let confidence = ((plateau - floor) / (2.0 * CHANGED_SUM)).clamp(0.0, 1.0);
    // Rows from the first faint change to half way up the plateau.
    let half_way = floor + 0.5 * (plateau - floor);
    let ramp_rows = (start..=y_bottom)
        .take_while(|&y| change[y] < half_way)
        .count();
    // The straight part of the ramp, well above the noise and below the
    // plateau's bend, extended to no change at all (the noise floor hides
    // the first faint rows of a clear drink).
    let low = floor + 2.0 * TAIL_ABOVE_FLOOR;
    let high = floor + 0.6 * (plateau - floor);
    // Rows relative to `start`, so that f32 sums keep their precision.
    let (mut n, mut sy, mut sd, mut syy, mut syd) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let (mut first_fit, mut last_fit) = (f32::MAX, 0.0f32);
    let mut y = start;
    while y <= y_bottom && n < 24.0 && change[y] <= high {
        if change[y] >= low {
            let (yf, d) = ((y - start) as f32 + 0.5, change[y]);
            n += 1.0;
            sy += yf;
            sd += d;
            syy += yf * yf;
            syd += yf * d;
            first_fit = first_fit.min(yf);
            last_fit = last_fit.max(yf);
        }
        y += 1;
    }
    let denom = n * syy - sy * sy;
    if n >= 4.0 && denom.abs() > 1e-3 {
        let slope = (n * syd - sy * sd) / denom;
        // A ramp climbs; a flat stretch after a step (a dark drink's
        // surface sheen, then its slow darkening) says nothing about
        // where the edge is.
        let climbs = slope * (last_fit - first_fit + 1.0) >= 0.5 * (high - low);
        let intercept = (sd - slope * sy) / n;
        // Above the first changed row the ramp hides under the noise; a
        // line that would stand clear of it there fits a step and a slower
        // rise after it (the stream's edge over the surface), not a ramp.
        let hidden_above = intercept - 0.5 * slope <= floor + 2.0 * TAIL_ABOVE_FLOOR;
        if slope > 0.0 && climbs && hidden_above {
            let edge = start as f32 - intercept / slope;
            return (
                edge.clamp(start as f32 - 24.0, start as f32 + 1.0),
                confidence,
                ramp_rows,
            );
        }
    }
    // A sharp edge (dark drink, foam): the first changed row's top, moved
    // by how far it changed. When the row above changed part way (the edge
    // crosses it), the change is taken as linear between the two rows'
    // centres and the edge is where it reaches nothing.
    let share = |y: usize| ((change[y] - floor) / (plateau - floor).max(1.0)).clamp(0.0, 1.0);
    let f = share(start);
    let above = if start > y_top { share(start - 1) } else { 0.0 };
    if above > 0.05 && f > above + 0.1 {
        let edge = start as f32 - 0.5 - above / (f - above);
        return (
            edge.clamp(start as f32 - 1.5, start as f32 + 1.0),
            confidence,
            ramp_rows,
        );
    }
    (start as f32 + 1.0 - f, confidence, ramp_rows)
}

/// The front edge of the liquid under a block of foam rows, continuous
/// row, from the rows' brightness over the reference's (`ratio`): foam
/// brightens, liquid darkens or tints, and a mix of the two lies between.
/// Toward the edge the rays cross less and less foam before the liquid, so
/// the foam thins out over a few rows; the edge is where the picture has
/// nearly reached the liquid's own brightness, not where the foam starts
/// to fade.
fn liquid_front_edge(ratio: &[f32], foam_start: usize, foam_end: usize, y_bottom: usize) -> f32 {
    const LIQUID_ROWS: std::ops::Range<usize> = 4..16;
    const REACHED: f32 = 0.9;
    let middle = |rows: std::ops::Range<usize>| {
        let mut values = [0.0f32; 16];
        let n = rows.len().min(16);
        for (v, &c) in values.iter_mut().zip(&ratio[rows]) {
            *v = c;
        }
        median(&mut values[..n])
    };
    let below =
        (foam_end + LIQUID_ROWS.start).min(y_bottom)..(foam_end + LIQUID_ROWS.end).min(y_bottom);
    if below.len() < 4 {
        return foam_end as f32;
    }
    let search_end = below.end;
    let foam = middle(foam_start.max(foam_end.saturating_sub(16))..foam_end);
    let liquid = middle(below);
    // Only a clear step from foam to liquid has a shape to follow (a clear
    // drink's bright surface seen as foam does not).
    if (liquid - foam).abs() < 0.5 {
        return foam_end as f32;
    }
    let level = foam + REACHED * (liquid - foam);
    let reached = |y: usize| (ratio[y] - level) * (liquid - foam).signum() >= 0.0;
    let from = foam_end.saturating_sub(2).max(foam_start + 1);
    let Some(y) = (from..search_end).find(|&y| reached(y)) else {
        return foam_end as f32;
    };
    // Between the centres of rows y - 1 and y.
    let (a, b) = (ratio[y - 1], ratio[y]);
    let f = if (b - a).abs() > 1e-4 {
        ((level - a) / (b - a)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    y as f32 - 0.5 + f
}

fn percentile(values: &mut [f32], q: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((values.len() - 1) as f32 * q) as usize;
    values.select_nth_unstable_by(k, f32::total_cmp);
    values[k]
}

/// Median of a few hundred values at most, sorted in a copy on the stack
/// (no allocation per frame).
fn median_of(values: &[f32]) -> f32 {
    let mut copy = [0.0f32; 512];
    let n = values.len().min(copy.len());
    copy[..n].copy_from_slice(&values[..n]);
    median(&mut copy[..n])
}

fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    values.select_nth_unstable_by(mid, f32::total_cmp);
    values[mid]
}

/// How far a pixel is from the reference's: the summed absolute RGB
/// difference.
fn colour_change(frame: [f32; 3], reference: [f32; 3]) -> f32 {
    (frame[0] - reference[0]).abs()
        + (frame[1] - reference[1]).abs()
        + (frame[2] - reference[2]).abs()
}

fn chroma(rgb: [f32; 3]) -> f32 {
    let max = rgb[0].max(rgb[1]).max(rgb[2]);
    let min = rgb[0].min(rgb[1]).min(rgb[2]);
    (max - min) / ((rgb[0] + rgb[1] + rgb[2]) / 3.0).max(1.0)
}

/// How much brighter `frame` is than `reference` overall (the camera's
/// auto-exposure and the room's light drift): the median ratio of grey
/// levels over the background beside the container, where nothing is
/// poured. 1 when too little of it is seen.
pub fn exposure_ratio(
    reference: &Rgb8,
    frame: &Rgb8,
    view: &ContainerView,
    scratch: &mut Scratch,
) -> f32 {
    let h = frame.height;
    let y0 = (view.rim_row_px - view.rim_half_minor_px).max(0.0) as usize;
    let y1 = ((view.bottom_row_px + view.bottom_half_minor_px) as usize).min(h);
    // Clear of the glass's refraction and of the stream, which falls inside.
    let left = view.left_px as usize;
    let right = view.right_px as usize;
    let columns = [
        left.saturating_sub(24)..left.saturating_sub(6),
        (right + 6).min(frame.width)..(right + 24).min(frame.width),
    ];
    scratch.gain.clear();
    for y in (y0..y1).step_by(2) {
        for xs in &columns {
            for x in xs.clone().step_by(2) {
                let r = reference.grey(x, y);
                if (16.0..240.0).contains(&r) {
                    scratch.gain.push(frame.grey(x, y) / r);
                }
            }
        }
    }
    if scratch.gain.len() < 32 {
        return 1.0;
    }
    let gain = median(&mut scratch.gain);
    gain.clamp(0.5, 2.0)
}

/// Measures the levels in `frame` against the empty `reference`.
pub fn measure_levels(
    reference: &Rgb8,
    frame: &Rgb8,
    view: &ContainerView,
    camera: &Intrinsics,
    scratch: &mut Scratch,
) -> Levels {
    let h = frame.height;
    // Compare with the reference as the frame's exposure would show it.
    let gain = exposure_ratio(reference, frame, view, scratch);
    let seen = |x: usize, y: usize| reference.rgb(x, y).map(|c| (c * gain).min(255.0));
    let y_top = (view.rim_row_px - view.rim_half_minor_px - 3.0).max(1.0) as usize;
    let y_bottom = ((view.bottom_row_px + view.bottom_half_minor_px + 2.0) as usize).min(h - 1);
    if y_bottom <= y_top + 4 {
        return Levels::default();
    }
    // The centre band, clear of the walls; the median ignores the stream.
    let xc = view.centre_px();
    let a = view.half_width_px();
    let x0 = (xc - 0.45 * a).max(0.0) as usize;
    let x1 = ((xc + 0.45 * a) as usize).min(frame.width - 1);
    scratch.change.clear();
    scratch.ratio.clear();
    scratch.foam.clear();
    scratch.grey.clear();
    for y in 0..h {
        if y < y_top || y > y_bottom {
            scratch.change.push(0.0);
            scratch.ratio.push(1.0);
            scratch.foam.push(false);
            scratch.grey.push(0.0);
            continue;
        }
        scratch.band.clear();
        scratch.band_ratio.clear();
        scratch.band_chroma.clear();
        for x in x0..x1 {
            let f = frame.rgb(x, y);
            let r = seen(x, y);
            scratch.band.push(colour_change(f, r));
            let fg = (f[0] + f[1] + f[2]) / 3.0;
            let rg = (r[0] + r[1] + r[2]) / 3.0;
            scratch.band_ratio.push(fg / rg.max(1.0));
            scratch.band_chroma.push(chroma(f) - chroma(r));
        }
        // The 70th percentile: a clear drink shows as a refracted (shifted)
        // background that differs at most, not all, pixels of a row, while
        // the stream covers too few of them to matter.
        let strong = percentile(&mut scratch.band, 0.5);
        let change = if strong > 4.0 * CHANGED_SUM {
            strong
        } else {
            percentile(&mut scratch.band, 0.7)
        };
        // Medians: the stream in front of the foam must not outvote it.
        let ratio = median(&mut scratch.band_ratio);
        let chroma_gain = median(&mut scratch.band_chroma);
        scratch.band_ratio.clear();
        scratch
            .band_ratio
            .extend((x0..x1).map(|x| chroma(frame.rgb(x, y))));
        let frame_chroma = median(&mut scratch.band_ratio);
        scratch.band_ratio.clear();
        scratch
            .band_ratio
            .extend((x0..x1).map(|x| frame.grey(x, y)));
        let grey = median(&mut scratch.band_ratio);
        // Foam is opaque and bright: brighter than what was behind it, or
        // as bright but with its own (cream) colour. Liquid darkens or tints.
        // A clear drink brightens a dark table by its tint (about 1.1), so
        // only a larger gain counts as foam.
        let foam = change > 2.0 * CHANGED_SUM
            && frame_chroma < FOAM_CHROMA_MAX
            && (ratio > 1.2 || (ratio > 0.9 && chroma_gain > 0.1));
        scratch.change.push(change);
        scratch.ratio.push(ratio);
        scratch.foam.push(foam);
        scratch.grey.push(grey);
    }
    // The threshold for a changed row, from the noise floor in rows above
    // the rim, where nothing is poured.
    let above_rim = (view.rim_row_px - view.rim_half_minor_px - 4.0).max(0.0) as usize;
    let floor_rows = above_rim.saturating_sub(20)..above_rim;
    scratch.band.clear();
    for y in floor_rows {
        scratch.band_ratio.clear();
        for x in x0..x1 {
            let f = frame.rgb(x, y);
            let r = seen(x, y);
            scratch.band_ratio.push(colour_change(f, r));
        }
        scratch.band.push(percentile(&mut scratch.band_ratio, 0.7));
    }
    let noise_floor = if scratch.band.is_empty() {
        0.0
    } else {
        median(&mut scratch.band)
    };
    let threshold = CHANGED_MIN.max(noise_floor + NOISE_MARGIN);
    let changed = |y: usize| scratch.change[y] > threshold;
    let start =
        ((view.bottom_row_px + view.bottom_half_minor_px - 2.0) as usize).clamp(y_top, y_bottom);
    // Nothing above the contents changes (the stream is too narrow to move
    // the band's percentile): the top of the contents is the topmost block
    // of changed rows. Below it, a clear drink may leave stretches that look
    // like the reference (a plain background seen through the liquid lens
    // looks much the same), so the block is not searched from the bottom up.
    // Rows on the near half of the rim's highlight show the highlight, in
    // front of whatever is behind: they are skipped, neither starting nor
    // breaking a block. A block starts with two changed rows.
    const BLOCK_ROWS: usize = 6;
    const BLOCK_CHANGED: usize = 4;
    let rim_front = view.rim_row_px + view.rim_half_minor_px;
    let on_rim = |y: usize| (y as f32 + 0.5 - rim_front).abs() <= 1.5;
    let top = (y_top..start.saturating_sub(1)).find(|&y| {
        let block = || (y..=y_bottom).filter(|&r| !on_rim(r)).take(BLOCK_ROWS);
        changed(y)
            && !on_rim(y)
            && block().nth(1).is_some_and(changed)
            && block().filter(|&r| changed(r)).count() >= BLOCK_CHANGED
    });
    let Some(top) = top else {
        return Levels {
            confidence: 0.8,
            gain,
            ..Levels::default()
        };
    };
    let (top_edge, confidence, ramp_rows) = back_edge(&scratch.change, top, y_top, y_bottom);
    // Foam: a block of foam rows from the top down.
    // The first rows may be the ramp at the foam's edge; rows on the
    // rim's highlight (foam near the rim) are not counted among them.
    let foam_start = (top..y_bottom)
        .filter(|&y| !on_rim(y))
        .take(5)
        .find(|&y| scratch.foam[y])
        .unwrap_or(top);
    // Thin lines in the reference (the rim's highlight) break the foam's
    // rows for a row or two: bridge short gaps.
    const FOAM_GAP_ROWS: usize = 3;
    // Foam is opaque and of one colour: whatever is behind it, its rows are
    // about as bright as one another. A row far darker than the foam's
    // first rows is a tinted drink below it, seen against a plain
    // background (which can look as foam by its colour alone).
    let foam_grey = {
        let mut rows = [0.0f32; 8];
        let mut n = 0;
        for y in (foam_start..(foam_start + 12).min(y_bottom))
            .filter(|&y| scratch.foam[y])
            .take(8)
        {
            rows[n] = scratch.grey[y];
            n += 1;
        }
        median(&mut rows[..n])
    };
    let same_foam = |y: usize| scratch.foam[y] && scratch.grey[y] >= FOAM_SAME_GREY * foam_grey;
    let mut foam_end = foam_start;
    let mut y = foam_start;
    while y <= y_bottom && y <= foam_end + FOAM_GAP_ROWS {
        if same_foam(y) {
            foam_end = y + 1;
        }
        y += 1;
    }
    let foam_end = foam_end.max(foam_start);
    let foam_rows = foam_end - foam_start;
    let top_fraction = view.fraction_of_edge(top_edge, true, camera).max(0.0);

    // Seen from above, foam covers the whole surface ellipse: from the back
    // of its top to the front of the liquid is at least the ellipse's minor
    // axis. A shorter block is thin, half-transparent foam on the surface.
    let half_minor = view.bottom_half_minor_px
        + top_fraction.min(1.0) * (view.rim_half_minor_px - view.bottom_half_minor_px);
    let thin_foam = (foam_rows as f32) < 1.6 * half_minor;
    // A dark drink's back edge ramps up over several rows (the path through
    // the liquid grows from nothing); a step is its front edge, seen below
    // a thin foam that looks like the background behind it.
    let dark = scratch.ratio_at(top + 3) < 0.6;
    if foam_rows < 2 && dark && ramp_rows <= 2 {
        let liquid = view.fraction_of_edge(top_edge, false, camera).max(0.0);
        return Levels {
            liquid,
            foam_top: liquid,
            foam_seen: true,
            confidence: confidence * 0.7,
            top_edge_px: top_edge,
            gain,
        };
    }
    if foam_rows >= 2 && thin_foam {
        Levels {
            liquid: top_fraction,
            foam_top: top_fraction,
            foam_seen: true,
            confidence,
            top_edge_px: top_edge,
            gain,
        }
    } else if foam_rows >= 2 && foam_end < y_bottom {
        let edge = liquid_front_edge(&scratch.ratio, foam_start, foam_end, y_bottom);
        let liquid = view
            .fraction_of_edge(edge, false, camera)
            .clamp(0.0, top_fraction);
        Levels {
            liquid,
            foam_top: top_fraction,
            foam_seen: true,
            confidence,
            top_edge_px: top_edge,
            gain,
        }
    } else if foam_rows >= 2 {
        // Foam all the way down: the liquid is hidden.
        Levels {
            liquid: 0.0,
            foam_top: top_fraction,
            foam_seen: true,
            confidence: confidence * 0.5,
            top_edge_px: top_edge,
            gain,
        }
    } else {
        Levels {
            liquid: top_fraction,
            foam_top: top_fraction,
            foam_seen: false,
            confidence,
            top_edge_px: top_edge,
            gain,
        }
    }
}
