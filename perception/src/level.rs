//! Liquid and foam levels inside a found container, by difference against
//! an empty-container reference.
//!
//! Seen from above the rim, a horizontal surface is an ellipse. The top of
//! what changed is the *back* of the topmost surface (foam top, or liquid
//! when there is no foam). Under foam, the liquid shows through the front
//! wall only, so the foam/liquid boundary is the *front* of the liquid
//! surface. `ContainerView::fraction_of_edge` turns either into a fraction
//! of the container's height.

use crate::container::Intrinsics;
use crate::{ContainerView, Rgb8};

/// A row changed when the 70th percentile over the centre band of the
/// summed absolute RGB difference exceeds this (sensor noise of 2 grey
/// levels gives about 7-10), or the frame's noise floor plus `NOISE_MARGIN`.
const CHANGED_SUM: f32 = 16.0;
const NOISE_MARGIN: f32 = 8.0;
/// Unchanged rows in a row that end the changed region.
const GAP_ROWS: usize = 12;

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
}

/// Per-row statistics, reused from frame to frame.
#[derive(Debug, Default)]
pub struct Scratch {
    band: Vec<f32>,
    band_ratio: Vec<f32>,
    band_chroma: Vec<f32>,
    change: Vec<f32>,
    ratio: Vec<f32>,
    foam: Vec<bool>,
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
        let mut above: Vec<f32> = change[floor_rows].to_vec();
        median(&mut above)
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
            let mut above: Vec<f32> = change[rows].to_vec();
            floor = median(&mut above);
        }
    }
    let plateau_rows = top..(top + 12).min(y_bottom);
    let plateau = if plateau_rows.is_empty() {
        change[top]
    } else {
        let mut inside: Vec<f32> = change[plateau_rows].to_vec();
        median(&mut inside)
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
    let (mut n, mut sy, mut sd, mut syy, mut syd) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let mut y = start;
    while y <= y_bottom && n < 24.0 && change[y] <= high {
        if change[y] >= low {
            let (yf, d) = (y as f32 + 0.5, change[y]);
            n += 1.0;
            sy += yf;
            sd += d;
            syy += yf * yf;
            syd += yf * d;
        }
        y += 1;
    }
    let denom = n * syy - sy * sy;
    if n >= 4.0 && denom.abs() > 1e-3 {
        let slope = (n * syd - sy * sd) / denom;
        if slope > 0.0 {
            let intercept = (sd - slope * sy) / n;
            let edge = -intercept / slope;
            return (
                edge.clamp(start as f32 - 24.0, start as f32 + 1.0),
                confidence,
                ramp_rows,
            );
        }
    }
    // A sharp edge (dark drink, foam): the first changed row's top, moved
    // by how far it changed.
    let first = change[start];
    let f = ((first - floor) / (plateau - floor).max(1.0)).clamp(0.0, 1.0);
    (start as f32 + 1.0 - f, confidence, ramp_rows)
}

fn percentile(values: &mut [f32], q: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((values.len() - 1) as f32 * q) as usize;
    values.select_nth_unstable_by(k, f32::total_cmp);
    values[k]
}

fn median(values: &mut [f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    values.select_nth_unstable_by(mid, f32::total_cmp);
    values[mid]
}

fn chroma(rgb: [f32; 3]) -> f32 {
    let max = rgb[0].max(rgb[1]).max(rgb[2]);
    let min = rgb[0].min(rgb[1]).min(rgb[2]);
    (max - min) / ((rgb[0] + rgb[1] + rgb[2]) / 3.0).max(1.0)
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
    for y in 0..h {
        if y < y_top || y > y_bottom {
            scratch.change.push(0.0);
            scratch.ratio.push(1.0);
            scratch.foam.push(false);
            continue;
        }
        scratch.band.clear();
        scratch.band_ratio.clear();
        scratch.band_chroma.clear();
        for x in x0..x1 {
            let f = frame.rgb(x, y);
            let r = reference.rgb(x, y);
            scratch
                .band
                .push((f[0] - r[0]).abs() + (f[1] - r[1]).abs() + (f[2] - r[2]).abs());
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
        // Foam is opaque and bright: brighter than what was behind it, or
        // as bright but with its own (cream) colour. Liquid darkens or tints.
        // A clear drink brightens a dark table by its tint (about 1.1), so
        // only a larger gain counts as foam.
        let foam =
            change > 2.0 * CHANGED_SUM && (ratio > 1.2 || (ratio > 0.9 && chroma_gain > 0.1));
        scratch.change.push(change);
        scratch.ratio.push(ratio);
        scratch.foam.push(foam);
    }
    // Walk up from the bottom front edge to the top of the changed region.
    // The noise floor from rows above the rim, where nothing is poured.
    let above_rim = (view.rim_row_px - view.rim_half_minor_px - 4.0).max(0.0) as usize;
    let floor_rows = above_rim.saturating_sub(20)..above_rim;
    scratch.band.clear();
    for y in floor_rows {
        scratch.band_ratio.clear();
        for x in x0..x1 {
            let f = frame.rgb(x, y);
            let r = reference.rgb(x, y);
            scratch
                .band_ratio
                .push((f[0] - r[0]).abs() + (f[1] - r[1]).abs() + (f[2] - r[2]).abs());
        }
        scratch.band.push(percentile(&mut scratch.band_ratio, 0.7));
    }
    let noise_floor = if scratch.band.is_empty() {
        0.0
    } else {
        median(&mut scratch.band)
    };
    let threshold = CHANGED_SUM.max(noise_floor + NOISE_MARGIN);
    let changed = |y: usize| scratch.change[y] > threshold;
    let start =
        ((view.bottom_row_px + view.bottom_half_minor_px - 2.0) as usize).clamp(y_top, y_bottom);
    // The lowest two changed rows in a row start the region; from there
    // up, a run of unchanged rows ends it (shorter gaps are a stretch of
    // background that refraction happens not to shift, or the stream).
    let mut y = start;
    while y > y_top && !(changed(y) && changed(y - 1)) {
        y -= 1;
    }
    let mut top = (y > y_top).then_some(y);
    let mut gap = 0;
    while top.is_some() && y > y_top {
        y -= 1;
        if changed(y) {
            top = Some(y);
            gap = 0;
        } else {
            gap += 1;
            if gap > GAP_ROWS {
                break;
            }
        }
    }
    let Some(top) = top else {
        return Levels {
            confidence: 0.8,
            ..Levels::default()
        };
    };
    let (top_edge, confidence, ramp_rows) = back_edge(&scratch.change, top, y_top, y_bottom);
    // Foam: a block of foam rows from the top down.
    // The first row or two may be the ramp at the foam's edge.
    let foam_start = (top..(top + 3).min(y_bottom))
        .find(|&y| scratch.foam[y])
        .unwrap_or(top);
    // Thin lines in the reference (the rim's highlight) break the foam's
    // rows for a row or two: bridge short gaps.
    const FOAM_GAP_ROWS: usize = 3;
    let mut foam_end = foam_start;
    let mut y = foam_start;
    while y <= y_bottom && y <= foam_end + FOAM_GAP_ROWS {
        if scratch.foam[y] {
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
        };
    }
    if foam_rows >= 2 && thin_foam {
        Levels {
            liquid: top_fraction,
            foam_top: top_fraction,
            foam_seen: true,
            confidence,
        }
    } else if foam_rows >= 2 && foam_end < y_bottom {
        let liquid = view
            .fraction_of_edge(foam_end as f32, false, camera)
            .clamp(0.0, top_fraction);
        Levels {
            liquid,
            foam_top: top_fraction,
            foam_seen: true,
            confidence,
        }
    } else if foam_rows >= 2 {
        // Foam all the way down: the liquid is hidden.
        Levels {
            liquid: 0.0,
            foam_top: top_fraction,
            foam_seen: true,
            confidence: confidence * 0.5,
        }
    } else {
        Levels {
            liquid: top_fraction,
            foam_top: top_fraction,
            foam_seen: false,
            confidence,
        }
    }
}
