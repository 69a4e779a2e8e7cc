//! The inner shape of a container, and the map from image rows to heights
//! in it.
//!
//! A surface meets the container's *inner* wall, while the rim's highlight
//! and the base's ring lie on the middle of the glass: a surface's back
//! edge is seen half a wall nearer the camera's axis than the line through
//! the rim's back and the base's, and read on that line it reads low by
//! half the wall times the view's slope (about 0.5 % of a cup's height
//! from camera 1). In a bowl, moreover, the back of a surface lies further
//! away the higher it is. So the scene is rebuilt in the vertical plane
//! through the camera and the container's axis, in units of the camera's
//! horizontal distance from the axis:
//!
//! - the pitch makes the rim's highlight, a circle, as wide in the image as
//!   it is measured (a closed form for the widest point of a circle's image);
//! - the rim's and the base's back and front rows then give their radii and
//!   heights below the camera;
//! - the silhouette, row by row, gives the outer radius at heights in
//!   between, and at the rim half the wall.
//!
//! A container that does not widen much is taken as straight from the
//! base's inner radius to the rim's ([`Profile::straight`]). A surface's
//! back (or front) edge at a row is then the height `z` at which the ray
//! through that row meets the inner wall at radius `r(z)`.

use crate::container::Intrinsics;
use crate::root;
use crate::Rgb8;

/// Most radius samples kept (heights binned).
const SAMPLES: usize = 24;
/// A grey drop over 2 px larger than this is the silhouette's dark edge
/// (glass at grazing angles sends the background away).
const SILHOUETTE_DROP_GREY: f32 = 25.0;
/// Radii at the base and rim differing by more than this ratio make a bowl
/// (its silhouette's samples in between are kept); less, a straight wall.
pub const CURVED_RATIO: f32 = 1.15;

// The pitch from the rim's width.

/// The pitch is searched from this far above the pitch at which the rim's
/// back would sit on the horizon, rad: the camera sees the rim from above.
const HORIZON_MARGIN_RAD: f32 = 0.01;
/// Lowest pitch searched, rad (the camera 11 deg up) ...
const PITCH_MIN_RAD: f32 = -0.2;
/// ... and highest, rad (74 deg down, nearly from above).
const PITCH_MAX_RAD: f32 = 1.3;
/// Steps of the scan for the first sign change of the width's gap, rad
/// (0.6 deg).
const PITCH_STEP_RAD: f32 = 0.01;

// The radius from the silhouette.

/// Heights sampled, shares of the inner height: below this one the
/// silhouette is the outside of the bottom's curve ...
const SAMPLED_FROM_SHARE: f32 = 0.04;
/// ... and above this one the glass seen edge-on is too thin to darken it.
const SAMPLED_TO_SHARE: f32 = 0.92;
/// The outside radius at the rim is the straight-line trend of the upper
/// half's bins: those above this share of the height.
const TREND_FROM_SHARE: f32 = 0.45;
/// Fewer bins than this make no trend.
const TREND_MIN_BINS: f32 = 3.0;
/// Half the wall is at most this share of the rim's radius (the bowl's half
/// wall is 1.5 mm of 71 mm, 2 %).
const HALF_WALL_MAX_SHARE: f32 = 0.05;
/// Fixed-point iterations for the radius where a ray grazes the wall.
const GRAZE_ITERATIONS: usize = 6;
/// Largest radius taken, horizontal distances: the camera stands outside
/// the container (r < 1) and the iteration must keep `1 - r^2` away from 0.
const GRAZE_MAX_RADIUS: f32 = 0.9;

// A row's height.

/// A surface's height is searched from this share of the inner height
/// (below the bottom) ...
const SURFACE_LOWEST_SHARE: f32 = -0.3;
/// ... to this one (a head above the rim), beyond `LEVEL_MAX`.
const SURFACE_HIGHEST_SHARE: f32 = 1.5;

// The silhouette.

/// Rows of the silhouette sampled at most, from the rim down.
const SILHOUETTE_ROWS: usize = 256;
/// Its first row is this far below the rim's centre row, px: just below
/// the rim's ends, where the walls start.
const SILHOUETTE_BELOW_RIM_PX: f32 = 2.0;
/// The grey drop of `SILHOUETTE_DROP_GREY` is over this many pixels.
const DROP_SPAN_PX: usize = 2;
/// Each row's edge is looked for from this far outside the row above's,
/// px: the silhouette moves less than that between sampled rows.
const SILHOUETTE_TRACK_PX: f32 = 4.0;
/// A silhouette narrower than this is no longer the container's, px: the
/// tracking stops there.
const SILHOUETTE_MIN_WIDTH_PX: f32 = 8.0;

/// The rows and columns a profile is measured from, px.
#[derive(Debug, Clone, Copy)]
pub struct Outline {
    pub rim_back_px: f32,
    pub rim_front_px: f32,
    pub base_back_px: f32,
    pub base_front_px: f32,
    /// Outermost columns of the rim's highlight.
    pub rim_left_px: f32,
    pub rim_right_px: f32,
    /// Last row of the walls.
    pub walls_bottom_px: f32,
}

/// A container's inner profile as the camera sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    pub pitch_rad: f32,
    /// Camera height above the inner bottom, horizontal distances.
    camera_height: f32,
    /// Inner height (the rim), horizontal distances.
    height: f32,
    /// `(z, r)` of the inner wall, z increasing, horizontal distances.
    radius: [(f32, f32); SAMPLES],
    samples: usize,
}

/// Radius and height below the camera of a circle whose back and front
/// cross the centre column at depression tangents `t_back` and `t_front`.
fn circle(t_back: f32, t_front: f32) -> (f32, f32) {
    let sum = (t_back + t_front).max(1e-6);
    ((t_front - t_back) / sum, 2.0 * t_back * t_front / sum)
}

impl Profile {
    /// Measures the profile in an empty container's reference frame, or
    /// `None` when the rim's width fixes no pitch.
    pub fn measure(frame: &Rgb8, outline: &Outline, camera: &Intrinsics) -> Option<Profile> {
        let t = |row: f32, pitch: f32| camera.depression_rad(row, pitch).tan();
        let half_width_px = 0.5 * (outline.rim_right_px - outline.rim_left_px);
        // The image of a circle of radius r at distance 1 and depth v below
        // the camera is widest at f r / sqrt(A^2 - B^2), A = cos p + v sin p,
        // B = r cos p.
        let width_gap = |pitch: f32| {
            let (r, v) = circle(
                t(outline.rim_back_px, pitch),
                t(outline.rim_front_px, pitch),
            );
            let a = pitch.cos() + v * pitch.sin();
            let b = r * pitch.cos();
            camera.focal_px * r / (a * a - b * b).max(1e-9).sqrt() - half_width_px
        };
        // The rim's back lies below the horizon.
        let lowest =
            -((outline.rim_back_px - camera.cy_px) / camera.focal_px).atan() + HORIZON_MARGIN_RAD;
        // The first step over which the gap changes sign.
        let from = lowest.max(PITCH_MIN_RAD);
        let lo = (0..)
            .map(|i| from + i as f32 * PITCH_STEP_RAD)
            .take_while(|&p| p < PITCH_MAX_RAD)
            .find(|&p| width_gap(p).signum() != width_gap(p + PITCH_STEP_RAD).signum())?;
        let pitch = root::sign_change(width_gap, lo, lo + PITCH_STEP_RAD);
        let (rim_r, rim_v) = circle(
            t(outline.rim_back_px, pitch),
            t(outline.rim_front_px, pitch),
        );
        let (base_r, camera_height) = circle(
            t(outline.base_back_px, pitch),
            t(outline.base_front_px, pitch),
        );
        let height = camera_height - rim_v;
        if !(height > 0.0 && rim_r > 0.0 && base_r > 0.0) {
            return None;
        }
        let mut profile = Profile {
            pitch_rad: pitch,
            camera_height,
            height,
            radius: [(0.0, 0.0); SAMPLES],
            samples: 0,
        };
        profile.fill_radius(frame, outline, camera, rim_r, base_r);
        Some(profile)
    }

    /// Inner radii from the silhouette, binned by height. The rim's and
    /// base's highlights are drawn on the middle of the glass; the
    /// silhouette is its outside. Half the wall is the silhouette's radius,
    /// followed up to the rim, less the rim's; it is taken as the same all
    /// the way down. Right under the rim the glass seen edge-on is too thin
    /// to darken the silhouette, and near the base the silhouette is the
    /// outside of the bottom's curve, below the inner bottom: neither is
    /// sampled.
    fn fill_radius(
        &mut self,
        frame: &Rgb8,
        outline: &Outline,
        camera: &Intrinsics,
        rim_r: f32,
        base_r: f32,
    ) {
        let mut sums = [(0.0f32, 0.0f32, 0u32); SAMPLES];
        let bin_of = |z: f32| ((z / self.height) * SAMPLES as f32).floor() as isize;
        for (row, half_width_px) in silhouette(frame, outline).iter().flatten() {
            let Some((z, r)) = self.side_point(*row, *half_width_px, camera) else {
                continue;
            };
            let bin = bin_of(z);
            if z > SAMPLED_FROM_SHARE * self.height
                && z < SAMPLED_TO_SHARE * self.height
                && (0..SAMPLES as isize).contains(&bin)
            {
                let s = &mut sums[bin as usize];
                s.0 += z;
                s.1 += r;
                s.2 += 1;
            }
        }
        let bins = || {
            sums.iter()
                .filter(|s| s.2 > 0)
                .map(|s| (s.0 / s.2 as f32, s.1 / s.2 as f32))
        };
        // The upper half's straight-line trend, at the rim.
        let (mut n, mut sz, mut sr, mut szz, mut szr) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
        for (z, r) in bins().filter(|&(z, _)| z > TREND_FROM_SHARE * self.height) {
            let z = z / self.height;
            n += 1.0;
            sz += z;
            sr += r;
            szz += z * z;
            szr += z * r;
        }
        let denom = n * szz - sz * sz;
        let outside_at_rim = if n >= TREND_MIN_BINS && denom.abs() > 1e-9 {
            let slope = (n * szr - sz * sr) / denom;
            Some((sr - slope * sz) / n + slope)
        } else {
            None
        };
        let half_wall =
            outside_at_rim.map_or(0.0, |r| (r - rim_r).clamp(0.0, HALF_WALL_MAX_SHARE * rim_r));
        let mut k = 0;
        self.radius[k] = (0.0, base_r - half_wall);
        k += 1;
        for (z, r) in bins() {
            if k < SAMPLES - 1 {
                self.radius[k] = (z, r - 2.0 * half_wall);
                k += 1;
            }
        }
        self.radius[k] = (self.height, rim_r - half_wall);
        k += 1;
        self.samples = k;
    }

    /// Height and radius of the silhouette's point at `row`, seen
    /// `half_width_px` from the centre column: the ray grazes the wall
    /// where it passes closest to the axis, at forward distance 1 - r^2.
    fn side_point(&self, row: f32, half_width_px: f32, camera: &Intrinsics) -> Option<(f32, f32)> {
        let p = half_width_px / camera.focal_px;
        let dip = camera.depression_rad(row, self.pitch_rad);
        let (sin, cos) = self.pitch_rad.sin_cos();
        let mut r = 0.0f32;
        for _ in 0..GRAZE_ITERATIONS {
            let forward = 1.0 - r * r;
            let down = forward * dip.tan();
            let depth = forward * cos + down * sin;
            let lateral = p * depth;
            r = (lateral / (1.0 - r * r).max(0.1).sqrt()).clamp(0.0, GRAZE_MAX_RADIUS);
        }
        let down = (1.0 - r * r) * dip.tan();
        Some((self.camera_height - down, r)).filter(|_| r > 0.0)
    }

    /// Inner radius at height `z`, linear between samples.
    fn radius_at(&self, z: f32) -> f32 {
        let p = &self.radius[..self.samples];
        if z <= p[0].0 {
            return p[0].1;
        }
        for w in p.windows(2) {
            if z <= w[1].0 {
                let f = (z - w[0].0) / (w[1].0 - w[0].0).max(1e-9);
                return w[0].1 + f * (w[1].1 - w[0].1);
            }
        }
        p[p.len() - 1].1
    }

    /// The same container with straight walls from the base's inner radius
    /// to the rim's: what a cylinder or a cone is, without the silhouette's
    /// samples in between (they add only noise there).
    pub fn straight(&self) -> Profile {
        let p = &self.radius[..self.samples];
        let mut radius = [(0.0, 0.0); SAMPLES];
        radius[0] = p[0];
        radius[1] = p[p.len() - 1];
        Profile {
            radius,
            samples: 2,
            ..*self
        }
    }

    /// Ratio of the rim's radius to the base's.
    pub fn widening(&self) -> f32 {
        let p = &self.radius[..self.samples];
        p[p.len() - 1].1 / p[0].1.max(1e-6)
    }

    /// Fraction of the inner height of a surface whose back (`back`) or
    /// front edge is seen at row `edge_px`.
    pub fn fraction_of_edge(&self, edge_px: f32, back: bool, camera: &Intrinsics) -> f32 {
        let t = camera.depression_rad(edge_px, self.pitch_rad).tan();
        let sign = if back { 1.0 } else { -1.0 };
        // The ray's height at the wall falls as z rises; find where they meet.
        let gap = |z: f32| self.camera_height - z - t * (1.0 + sign * self.radius_at(z));
        let (lo, hi) = (
            SURFACE_LOWEST_SHARE * self.height,
            SURFACE_HIGHEST_SHARE * self.height,
        );
        if gap(lo) < 0.0 {
            return lo / self.height;
        }
        if gap(hi) > 0.0 {
            return hi / self.height;
        }
        root::sign_change(gap, lo, hi) / self.height
    }
}

/// Half widths of the outer silhouette, px, on rows from the rim down to
/// the walls' end: `(row centre, half width)`, tracked from the rim down
/// so that lines of the room beside the container are not taken for it.
fn silhouette(frame: &Rgb8, outline: &Outline) -> [Option<(f32, f32)>; SILHOUETTE_ROWS] {
    let mut out = [None; SILHOUETTE_ROWS];
    let centre = 0.5 * (outline.rim_left_px + outline.rim_right_px);
    let rim_row = 0.5 * (outline.rim_back_px + outline.rim_front_px);
    let first = (rim_row + SILHOUETTE_BELOW_RIM_PX).max(2.0) as usize;
    let last = (outline.base_front_px as usize).min(frame.height - 1);
    let step = ((last.saturating_sub(first)) / out.len()).max(1);
    let (mut left, mut right) = (
        outline.rim_left_px - SILHOUETTE_TRACK_PX,
        outline.rim_right_px + SILHOUETTE_TRACK_PX,
    );
    let mid = centre as usize;
    for (slot, y) in out.iter_mut().zip((first..last).step_by(step)) {
        let grey = |x: usize| frame.grey(x.min(frame.width - 1), y);
        let from = (left.max(DROP_SPAN_PX as f32)) as usize;
        let l = (from..mid).find(|&x| grey(x) < grey(x - DROP_SPAN_PX) - SILHOUETTE_DROP_GREY);
        let to = (right as usize).min(frame.width - (DROP_SPAN_PX + 1));
        let r = (mid..=to)
            .rev()
            .find(|&x| grey(x) < grey(x + DROP_SPAN_PX) - SILHOUETTE_DROP_GREY);
        let (Some(l), Some(r)) = (l, r) else {
            continue;
        };
        // The edge lies between the last background pixel and the first dark one.
        let (l, r) = (l as f32, r as f32 + 1.0);
        if r - l < SILHOUETTE_MIN_WIDTH_PX {
            break;
        }
        left = l - SILHOUETTE_TRACK_PX;
        right = r + SILHOUETTE_TRACK_PX;
        *slot = Some((y as f32 + 0.5, 0.5 * (r - l)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAMERA: Intrinsics = Intrinsics {
        focal_px: 615.0,
        cx_px: 320.0,
        cy_px: 240.0,
    };
    const PITCH_RAD: f32 = 0.6;
    /// Camera height above the inner bottom and the inner height, in
    /// horizontal distances from the camera to the axis.
    const CAMERA_HEIGHT: f32 = 1.2;
    const HEIGHT: f32 = 0.4;

    /// Row of the back point of a horizontal circle of radius `r` at
    /// height `z`.
    fn back_row(r: f32, z: f32) -> f32 {
        let depression = ((CAMERA_HEIGHT - z) / (1.0 + r)).atan();
        CAMERA.cy_px + CAMERA.focal_px * (depression - PITCH_RAD).tan()
    }

    fn profile(radius: &[(f32, f32)]) -> Profile {
        let mut samples = [(0.0, 0.0); SAMPLES];
        samples[..radius.len()].copy_from_slice(radius);
        Profile {
            pitch_rad: PITCH_RAD,
            camera_height: CAMERA_HEIGHT,
            height: HEIGHT,
            radius: samples,
            samples: radius.len(),
        }
    }

    #[test]
    fn surface_at_the_inner_wall_reads_its_height_in_a_straight_container() {
        // A cylinder of inner radius 0.1 whose silhouette's samples in
        // between came out noisy: the straight profile keeps the ends.
        let noisy = profile(&[(0.0, 0.1), (0.1, 0.09), (0.3, 0.095), (HEIGHT, 0.1)]);
        let straight = noisy.straight();
        for share in [0.1f32, 0.5, 0.9] {
            let row = back_row(0.1, share * HEIGHT);
            let read = straight.fraction_of_edge(row, true, &CAMERA);
            assert!((read - share).abs() < 1e-3, "{share}: read {read}");
        }
        // Taken on the middle of a 2 % wall (where the rim's highlight and
        // the base's ring are drawn), the same edge reads low by about
        // half the wall times the view's slope.
        let mid_wall = profile(&[(0.0, 0.102), (HEIGHT, 0.102)]);
        let read = mid_wall.fraction_of_edge(back_row(0.1, 0.5 * HEIGHT), true, &CAMERA);
        assert!(read < 0.5 - 2e-3, "mid wall read {read}");
    }
}
