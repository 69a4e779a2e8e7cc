//! How much brighter a frame is than the empty-container reference, where
//! nothing is poured: the background beside the container.
//!
//! The camera's auto-exposure and the room's light drift the whole frame
//! by a few percent between the reference and a pour frame: one gain,
//! measured beside the container ([`exposure_ratio`]). The arm's shadow,
//! which darkens part of the table and may fall behind the glass, is not
//! one gain for the frame: `level.rs` takes it out row by row, where a
//! row's change is a shadow's (darker, the same colour).

use crate::level::median;
use crate::{ContainerView, Rgb8};
use std::ops::Range;

/// Background columns start this far out from each wall, px: clear of the
/// glass's refraction and of the stream, which falls inside.
const BACKGROUND_NEAR_PX: usize = 6;
/// ... and end this far out, px: the background right beside the container.
const BACKGROUND_FAR_PX: usize = 24;
/// Every other row and column for the frame's one gain: plenty of pixels
/// for a median, at a quarter of the reads.
const BACKGROUND_STEP_PX: usize = 2;
/// Reference grey levels a ratio is taken on: darker ones are mostly
/// noise, brighter ones may be clipped.
const EXPOSURE_GREY: Range<f32> = 16.0..240.0;
/// Fewer usable background pixels than this: too little seen, gain 1.
const EXPOSURE_MIN_PIXELS: usize = 32;
/// Lowest gain believed: far beyond the camera's drift (a few %) and the
/// room's light (0.88-1.10 in sim/data/cameras), it only caps a background
/// that itself changed (a hand beside the container).
const EXPOSURE_RATIO_MIN: f32 = 0.5;
/// Highest gain believed, as `EXPOSURE_RATIO_MIN`.
const EXPOSURE_RATIO_MAX: f32 = 2.0;

/// How much brighter `frame` is than `reference` overall (the camera's
/// auto-exposure and the room's light drift): the median ratio of grey
/// levels over the background beside the container, where nothing is
/// poured. 1 when too little of it is seen.
pub fn exposure_ratio(
    reference: &Rgb8,
    frame: &Rgb8,
    view: &ContainerView,
    ratios: &mut Vec<f32>,
) -> f32 {
    let h = frame.height;
    let y0 = (view.rim_row_px - view.rim_half_minor_px).max(0.0) as usize;
    let y1 = ((view.bottom_row_px + view.bottom_half_minor_px) as usize).min(h);
    let columns = side_columns(view, frame.width);
    ratios.clear();
    for y in (y0..y1).step_by(BACKGROUND_STEP_PX) {
        for xs in &columns {
            for x in xs.clone().step_by(BACKGROUND_STEP_PX) {
                if let Some(ratio) = grey_ratio(reference, frame, x, y) {
                    ratios.push(ratio);
                }
            }
        }
    }
    if ratios.len() < EXPOSURE_MIN_PIXELS {
        return 1.0;
    }
    median(ratios).clamp(EXPOSURE_RATIO_MIN, EXPOSURE_RATIO_MAX)
}

/// The background's columns left and right of the container, clear of the
/// glass's refraction and of the stream, which falls inside.
fn side_columns(view: &ContainerView, width: usize) -> [Range<usize>; 2] {
    let left = view.left_px.max(0.0) as usize;
    let right = view.right_px.max(0.0) as usize;
    [
        left.saturating_sub(BACKGROUND_FAR_PX)..left.saturating_sub(BACKGROUND_NEAR_PX),
        (right + BACKGROUND_NEAR_PX).min(width)..(right + BACKGROUND_FAR_PX).min(width),
    ]
}

/// The frame's grey over the reference's at (x, y), where the reference is
/// neither too dark nor clipped.
fn grey_ratio(reference: &Rgb8, frame: &Rgb8, x: usize, y: usize) -> Option<f32> {
    let r = reference.grey(x, y);
    EXPOSURE_GREY.contains(&r).then(|| frame.grey(x, y) / r)
}
