//! How much brighter a frame is than the empty-container reference, where
//! nothing is poured: the background beside the container.
//!
//! The camera's auto-exposure and the room's light drift the whole frame
//! by a few percent between the reference and a pour frame: one gain,
//! measured beside the container ([`exposure_ratio`]). The arm's shadow,
//! which darkens part of the table and may fall behind the glass, is not
//! one gain for the frame: `level.rs` takes it out row by row, where a
//! row's change is a shadow's (darker, the same colour). Where it lies on
//! half the background beside the container, it is kept out of the gain.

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

/// The background beside the container is measured in this many patches:
/// left and right, upper and lower half.
const PATCHES: usize = 4;
/// A patch whose median lies this much under the second brightest's (a
/// share) is in a shadow: the arm's, on part of the background (camera
/// 2's bowl: the right's upper and the left's lower patch, which took the
/// median with them). A drift of the light or the exposure moves every
/// patch alike; noise moves a patch's median by a fraction of a percent.
const PATCHES_APART: f32 = 0.06;

/// How much brighter `frame` is than `reference` overall (the camera's
/// auto-exposure and the room's light drift): the median ratio of grey
/// levels over the background beside the container, where nothing is
/// poured. 1 when too little of it is seen. When a shadow (it only
/// darkens) lies on half the background or more, two patches or more
/// `PATCHES_APART` under the second brightest: that patch's median, so
/// that neither the shadow nor something bright in front of one patch (the
/// can's metal) sets the gain.
pub fn exposure_ratio(
    reference: &Rgb8,
    frame: &Rgb8,
    view: &ContainerView,
    ratios: &mut Vec<f32>,
) -> f32 {
    let h = frame.height;
    let y0 = (view.rim_row_px - view.rim_half_minor_px).max(0.0) as usize;
    let y1 = ((view.bottom_row_px + view.bottom_half_minor_px) as usize).min(h);
    // On the sampling's grid: the patches hold the pixels one median over
    // the whole background would.
    let y_half = y0 + y1.saturating_sub(y0) / 2 / BACKGROUND_STEP_PX * BACKGROUND_STEP_PX;
    let columns = side_columns(view, frame.width);
    ratios.clear();
    // The patches one after another in `ratios`: where each ends.
    let mut ends = [0; PATCHES];
    let mut patch = 0;
    for xs in &columns {
        for rows in [y0..y_half, y_half..y1] {
            for y in rows.step_by(BACKGROUND_STEP_PX) {
                for x in xs.clone().step_by(BACKGROUND_STEP_PX) {
                    if let Some(ratio) = grey_ratio(reference, frame, x, y) {
                        ratios.push(ratio);
                    }
                }
            }
            ends[patch] = ratios.len();
            patch += 1;
        }
    }
    if ratios.len() < EXPOSURE_MIN_PIXELS {
        return 1.0;
    }
    let mut medians = [0.0_f32; PATCHES];
    let mut seen = 0;
    let mut from = 0;
    for &end in &ends {
        if end - from >= EXPOSURE_MIN_PIXELS / PATCHES {
            medians[seen] = median(&mut ratios[from..end]);
            seen += 1;
        }
        from = end;
    }
    let medians = &mut medians[..seen];
    medians.sort_by(f32::total_cmp);
    // The second brightest patch: neither something bright in front of
    // one patch (the can's metal) nor a shadow over two moves it.
    let unshadowed = match medians {
        [.., second, _] => *second,
        _ => f32::NAN,
    };
    let shadowed = medians
        .iter()
        .filter(|&&m| m * (1.0 + PATCHES_APART) < unshadowed)
        .count();
    // A shadow over one patch moves the median of all of them little; over
    // half the background it moves it into the shadow.
    let gain = if shadowed >= PATCHES / 2 {
        unshadowed
    } else {
        median(ratios)
    };
    gain.clamp(EXPOSURE_RATIO_MIN, EXPOSURE_RATIO_MAX)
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

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 200;
    const H: usize = 120;

    /// A container between columns 60 and 140, rows 20 to 100.
    fn view() -> ContainerView {
        ContainerView {
            left_px: 60.0,
            right_px: 140.0,
            rim_row_px: 30.0,
            bottom_row_px: 90.0,
            rim_half_minor_px: 10.0,
            bottom_half_minor_px: 10.0,
            transparent: true,
            profile: None,
        }
    }

    /// The reference's grey 100 everywhere, the frame's `gain` times it but
    /// `shadow` times that where `shaded(x, y)`.
    fn gain_of(gain: f32, shadow: f32, shaded: impl Fn(usize, usize) -> bool) -> f32 {
        let reference = vec![100_u8; W * H * 3];
        let mut frame = vec![0_u8; W * H * 3];
        for y in 0..H {
            for x in 0..W {
                let light = if shaded(x, y) { gain * shadow } else { gain };
                let grey = (100.0 * light).round() as u8;
                frame[(y * W + x) * 3..(y * W + x) * 3 + 3].fill(grey);
            }
        }
        let (reference, frame) = (
            Rgb8::new(W, H, &reference).expect("sized"),
            Rgb8::new(W, H, &frame).expect("sized"),
        );
        exposure_ratio(&reference, &frame, &view(), &mut Vec::new())
    }

    /// A drift moves every patch alike: its gain. The arm's shadow over
    /// half the background (the right's upper and the left's lower patch,
    /// camera 2's bowl) does not pull the gain into it; over one patch the
    /// median of all of them stands, and it moves little.
    #[test]
    fn shadow_beside_the_container_is_not_the_exposure() {
        let near = |g: f32, want: f32| (g - want).abs() < 0.011;
        assert!(near(gain_of(0.96, 1.0, |_, _| false), 0.96));
        // A little over half, so that the median of all of them lies in it.
        let half = |x: usize, y: usize| (x > 100 && y < 60) || (x < 100 && y >= 56);
        let g = gain_of(0.96, 0.75, half);
        assert!(near(g, 0.96), "shadow over half: {g}");
        let one = |x: usize, y: usize| x > 100 && y < 60;
        let g = gain_of(0.96, 0.75, one);
        assert!(near(g, 0.96), "shadow over one patch: {g}");
        // The whole background in shadow is a darker frame: nothing tells
        // the two apart beside the container.
        assert!(near(gain_of(0.96, 0.75, |_, _| true), 0.72));
    }
}
