//! One still image, no reference: finds a glass standing before a plain
//! background and the liquid surface in it (`perception analyze`).
//!
//! The in-cell estimator measures against an empty-container frame taken
//! in pre-pour; a photograph has none. Here the background itself is the
//! reference: a plain wall and table are uniform along a row, so the
//! image's margins give, row by row, what is behind the glass.
//!
//! Steps, one function each:
//! 1. `Background`: per row, the margins' colour and spread.
//! 2. `Silhouette`: pixels that differ from their row's background, or
//!    carry a strong vertical edge (a glass wall).
//! 3. `find_vessel`: the two walls, from the silhouette's outline; the rim
//!    (where the walls start: the rim ellipse's centre row, where it
//!    meets the side outline); or the user's mask.
//! 4. `measure`: inside the walls, each row's colour against the
//!    background beside the glass at the same row. The rows under the rim
//!    are empty (unless the glass is full); the liquid is the block below
//!    that differs. A coloured drink's surface is the middle of the band
//!    where the difference climbs from empty to the liquid's body (the
//!    surface ellipse seen a little from above or below, and its
//!    meniscus); the floor is where the liquid's colour ends near the
//!    walls (where the floor's ellipse meets the side outline). A clear
//!    drink changes the background little: its surface is the first
//!    lasting change, its floor the top of the base, where the base's
//!    refraction changes everything; low confidence.
//!
//! Units: `_SUM` is a difference summed over the three channels (0-765);
//! `_SHARE` a fraction of what its line names (the image's width or
//! height, the vessel's width `W` or interior height `H`). The values were
//! chosen on geometry and the sensor, then checked on the nine photos of
//! `../shared/photos` (BENCHMARKS.md); none is fitted to one of them.

use crate::Rgb8;
use std::ops::Range;

// The background.

/// The margins that show the background: this share of the width in from
/// each side (clear of a panel's border) ...
pub(crate) const MARGIN_FROM_SHARE: f32 = 0.03;
/// ... to this share.
pub(crate) const MARGIN_TO_SHARE: f32 = 0.11;
/// A pixel differs from its row's background by at least this, summed
/// RGB: about 8 grey levels a channel, past JPEG noise.
pub(crate) const DIFFER_MIN_SUM: f32 = 24.0;
/// ... and by this many times the row's own spread in the margins.
const DIFFER_SPREADS: f32 = 4.0;
/// The spread is smoothed over this share of the height either side.
const SPREAD_SMOOTH_SHARE: f32 = 0.01;
/// A horizontal gradient over 2 px is a wall's edge above this many times
/// the image's median gradient (its noise) ...
const EDGE_NOISES: f32 = 5.0;
/// ... and never below this, grey levels.
const EDGE_MIN_GREY: f32 = 6.0;
/// Pixels this share of the width from each side are never silhouette: a
/// cut panel's border.
const BORDER_SHARE: f32 = 0.02;

// The vessel.

/// A row shows the vessel when its silhouette spans this share of the
/// width ...
const ROW_SPAN_MIN_SHARE: f32 = 0.1;
/// ... and at least this share of the rows do (a container smaller than
/// that in the image is not looked for).
const VESSEL_ROWS_MIN_SHARE: f32 = 0.1;
/// A row's outline belongs to a wall's line within this share of `W`.
const WALL_LINE_SHARE: f32 = 0.06;
/// A wall is present on a row with silhouette within this share of `W`
/// of its line (small: the rim's ellipse comes that near only close to
/// its centre row).
const WALL_NEAR_SHARE: f32 = 0.01;
/// The walls' rows may break for this share of the height (a faint wall
/// against a bright wall behind, a meniscus refracting it).
const WALL_GAP_SHARE: f32 = 0.05;
/// A strip beside a wall with silhouette on this share of it is not
/// background (a shadow, a caustic, another object).
const BESIDE_BUSY_SHARE: f32 = 0.25;
/// The rim's ellipse is looked for up to this share of `W` above the rim.
const RIM_ARC_SHARE: f32 = 0.4;
/// The liquid is looked for down to this share of `W` below the walls'
/// end (a rounded bottom's walls curve in above it).
const BELOW_WALLS_SHARE: f32 = 0.3;

// The rows inside.

/// The interior band: this share of the half width either side of the
/// centre (clear of the walls' refraction).
pub(crate) const BAND_SHARE: f32 = 0.6;
/// The side bands, where a flat floor's ellipse meets the outline: from
/// this share of the half width ...
const SIDE_FROM_SHARE: f32 = 0.65;
/// ... to this one.
const SIDE_TO_SHARE: f32 = 0.85;
/// The background beside the glass: from this share of `W` out of a wall
/// (clear of its refraction) ...
const BESIDE_FROM_SHARE: f32 = 0.04;
/// ... to this one.
const BESIDE_TO_SHARE: f32 = 0.15;
/// Rows taken as empty: from this share of `H` under the rim (clear of
/// its highlight) ...
pub(crate) const EMPTY_FROM_SHARE: f32 = 0.03;
/// ... to this share.
pub(crate) const EMPTY_TO_SHARE: f32 = 0.12;
/// The liquid's body is this high a percentile of the rows' differences.
const BODY_PERCENTILE: f32 = 0.9;
/// A coloured drink: its body differs from the empty rows by more than
/// this, summed RGB (about 20 grey levels a channel).
const COLOURED_MIN_SUM: f32 = 60.0;
/// The surface band starts where the difference has climbed this share
/// of the way from empty to the body ...
const BAND_START_SHARE: f32 = 0.25;
/// ... and ends where it stays above this share.
const BAND_END_SHARE: f32 = 0.75;
/// "Stays": for this share of `H` (at least 2 rows).
pub(crate) const STAYS_SHARE: f32 = 0.02;
/// A row is still liquid while its colour is nearer the liquid's than
/// this share of the way to the empty glass's.
const LIQUID_COLOUR_SHARE: f32 = 0.5;
/// A flat floor's front rises from the centre band to the side bands by
/// at most this share of the rim's half minor axis (a third of the
/// floor's own, which may be half again the rim's seen from above).
const FLAT_FLOOR_RISE_SHARE: f32 = 0.5;
/// The liquid's rows may break for this share of `H` (a bubble, a
/// highlight).
pub(crate) const LIQUID_GAP_SHARE: f32 = 0.01;
/// A clear drink's change: this many times the empty rows' spread ...
const CLEAR_CHANGE_SPREADS: f32 = 4.0;
/// ... and at least this, summed RGB.
const CLEAR_CHANGE_MIN_SUM: f32 = 12.0;
/// A clear drink's change lasts this share of `H` ...
const CLEAR_LASTS_SHARE: f32 = 0.04;
/// ... on at least this share of those rows.
const CLEAR_CHANGED_SHARE: f32 = 0.8;
/// A clear glass's base refracts the background by this share of the
/// way from the empty rows to the strongest change.
const BASE_CHANGE_SHARE: f32 = 0.5;
/// The inside of a glass differs from the background beside it by at most
/// this share of the background's brightness (the glass tints and shifts
/// it); an opaque body by more.
const TRANSPARENT_MAX_SHARE: f32 = 0.25;

// Confidence.

/// A coloured drink's body this far above the empty rows (summed RGB)
/// gives full confidence in its contrast.
const FULL_CONTRAST_SUM: f32 = 240.0;
/// The two sides' floors this far apart (share of `H`) give none.
const FLOORS_APART_SHARE: f32 = 0.1;
/// A clear drink's level is read from faint changes: at most this.
const CLEAR_CONFIDENCE: f32 = 0.35;
/// Below this the answer carries a `reason`.
pub const LOW_CONFIDENCE: f32 = 0.5;

/// The container's region, given by the user (`--container-mask`): per
/// row, the first and last container column (an outline filled).
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerMask {
    pub width: usize,
    pub height: usize,
    /// `None`: no container pixel on that row.
    pub rows: Vec<Option<(usize, usize)>>,
}

impl ContainerMask {
    /// A rectangle `[x0, y0, x1, y1]` (px, exclusive ends) in a
    /// `width` x `height` image.
    pub fn from_box(width: usize, height: usize, container_box: [usize; 4]) -> ContainerMask {
        let [x0, y0, x1, y1] = container_box;
        let rows = (0..height)
            .map(|y| (y >= y0 && y < y1 && x1 > x0).then_some((x0, x1.min(width) - 1)))
            .collect();
        ContainerMask {
            width,
            height,
            rows,
        }
    }

    /// First and last row, first and last column, or `None` when empty.
    pub(crate) fn bounds(&self) -> Option<(usize, usize, usize, usize)> {
        let first = self.rows.iter().position(Option::is_some)?;
        let last = self.rows.iter().rposition(Option::is_some)?;
        let spans = self.rows.iter().flatten();
        let left = spans.clone().map(|s| s.0).min()?;
        let right = spans.map(|s| s.1).max()?;
        Some((first, last, left, right))
    }
}

/// What was found in one image (`Default`: nothing, with no confidence).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Analysis {
    pub container_present: bool,
    pub container_transparent: bool,
    /// `[x0, y0, x1, y1]`, px.
    pub container_box: Option<[u32; 4]>,
    /// % of the container's interior height, bottom 0.
    pub liquid_level_pct: Option<f32>,
    /// % of the height; `None`: no foam seen (not looked for without a
    /// reference).
    pub foam_top_pct: Option<f32>,
    /// 0..1, ranked by hand (not a calibrated probability).
    pub confidence: f32,
    /// Why the confidence is low, or why nothing was measured.
    pub reason: Option<String>,
    /// The rows measured, px, for the overlay.
    pub rows: Option<VesselRows>,
}

/// The rows and columns a level was read from, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VesselRows {
    pub left_px: f32,
    pub right_px: f32,
    /// The rim ellipse's centre row.
    pub rim_px: f32,
    /// The liquid surface's centre row.
    pub surface_px: Option<f32>,
    /// The foam's top row, when a head was seen.
    pub foam_top_px: Option<f32>,
    /// The interior floor's row.
    pub floor_px: f32,
}

impl Analysis {
    pub(crate) fn nothing(confidence: f32, reason: &str) -> Analysis {
        Analysis {
            container_present: false,
            container_transparent: false,
            container_box: None,
            liquid_level_pct: None,
            foam_top_pct: None,
            confidence,
            reason: Some(reason.to_string()),
            rows: None,
        }
    }
}

/// The image smoothed (3x3 mean, against JPEG blocks and sensor noise),
/// as RGB floats.
pub(crate) struct Smoothed {
    pub(crate) width: usize,
    pub(crate) height: usize,
    rgb: Vec<[f32; 3]>,
}

impl Smoothed {
    pub(crate) fn of(image: &Rgb8) -> Smoothed {
        let (w, h) = (image.width, image.height);
        let mut rgb = vec![[0.0f32; 3]; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut sum = [0.0f32; 3];
                let mut n = 0.0;
                for yy in y.saturating_sub(1)..(y + 2).min(h) {
                    for xx in x.saturating_sub(1)..(x + 2).min(w) {
                        let p = image.rgb(xx, yy);
                        for c in 0..3 {
                            sum[c] += p[c];
                        }
                        n += 1.0;
                    }
                }
                rgb[y * w + x] = sum.map(|s| s / n);
            }
        }
        Smoothed {
            width: w,
            height: h,
            rgb,
        }
    }

    pub(crate) fn at(&self, x: usize, y: usize) -> [f32; 3] {
        self.rgb[y * self.width + x]
    }

    fn grey(&self, x: usize, y: usize) -> f32 {
        let [r, g, b] = self.at(x, y);
        (r + g + b) / 3.0
    }

    /// Per-channel median over `columns` of row `y`.
    fn row_median(
        &self,
        y: usize,
        columns: &[Range<usize>],
        scratch: &mut [Vec<f32>; 3],
    ) -> [f32; 3] {
        for s in scratch.iter_mut() {
            s.clear();
        }
        for xs in columns {
            for x in xs.clone() {
                let p = self.at(x, y);
                for c in 0..3 {
                    scratch[c].push(p[c]);
                }
            }
        }
        [0, 1, 2].map(|c| median(&mut scratch[c]))
    }
}

/// Median (the upper one of an even count); 0 for none.
pub(crate) fn median(values: &mut [f32]) -> f32 {
    percentile(values, 0.5)
}

/// The `share` percentile (0..1); 0 for none.
fn percentile(values: &mut [f32], share: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((values.len() - 1) as f32 * share).round() as usize;
    *values.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
}

pub(crate) fn l1(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs()
}

/// Each row's background: the margins' median colour, and how much a
/// pixel must differ from it to stand out.
struct Background {
    colour: Vec<[f32; 3]>,
    threshold_sum: Vec<f32>,
}

impl Background {
    fn of(image: &Smoothed) -> Background {
        let (w, h) = (image.width, image.height);
        let from = (MARGIN_FROM_SHARE * w as f32) as usize;
        let to = ((MARGIN_TO_SHARE * w as f32) as usize)
            .max(from + 2)
            .min(w / 2);
        let margins = [from..to, w - to..w - from];
        let mut scratch: [Vec<f32>; 3] = Default::default();
        let mut colour = Vec::with_capacity(h);
        let mut spread = Vec::with_capacity(h);
        let mut deviations = Vec::new();
        for y in 0..h {
            let c = image.row_median(y, &margins, &mut scratch);
            deviations.clear();
            for xs in &margins {
                deviations.extend(xs.clone().map(|x| l1(image.at(x, y), c)));
            }
            colour.push(c);
            spread.push(median(&mut deviations));
        }
        let reach = ((SPREAD_SMOOTH_SHARE * h as f32) as usize).max(1);
        let smoothed: Vec<f32> = (0..h)
            .map(|y| {
                let rows = y.saturating_sub(reach)..(y + reach + 1).min(h);
                let n = rows.len() as f32;
                spread[rows].iter().sum::<f32>() / n
            })
            .collect();
        let typical = median(&mut smoothed.clone());
        let threshold_sum = smoothed
            .iter()
            .map(|&s| (DIFFER_SPREADS * s.max(typical)).max(DIFFER_MIN_SUM))
            .collect();
        Background {
            colour,
            threshold_sum,
        }
    }
}

/// Pixels that stand out from their row's background or lie on a strong
/// vertical edge.
struct Silhouette {
    width: usize,
    height: usize,
    on: Vec<bool>,
}

impl Silhouette {
    fn of(image: &Smoothed, background: &Background) -> Silhouette {
        let (w, h) = (image.width, image.height);
        let mut gradients: Vec<f32> = Vec::with_capacity(w * h / 4);
        for y in (0..h).step_by(2) {
            for x in (1..w - 1).step_by(2) {
                gradients.push((image.grey(x + 1, y) - image.grey(x - 1, y)).abs());
            }
        }
        let noise = median(&mut gradients).max(1.0);
        let edge = (EDGE_NOISES * noise).max(EDGE_MIN_GREY);
        let border = ((BORDER_SHARE * w as f32) as usize).max(1);
        let mut on = vec![false; w * h];
        for y in 0..h {
            for x in border..w - border {
                let differs =
                    l1(image.at(x, y), background.colour[y]) > background.threshold_sum[y];
                let walls = (image.grey(x + 1, y) - image.grey(x - 1, y)).abs() > edge;
                on[y * w + x] = differs || walls;
            }
        }
        Silhouette {
            width: w,
            height: h,
            on,
        }
    }

    /// Two neighbouring silhouette pixels at `x` and `x + 1` (one alone
    /// is noise).
    fn pair(&self, x: usize, y: usize) -> bool {
        x + 1 < self.width && self.on[y * self.width + x] && self.on[y * self.width + x + 1]
    }

    /// First and last column of row `y`'s silhouette.
    fn outline(&self, y: usize) -> Option<(usize, usize)> {
        let left = (0..self.width).find(|&x| self.pair(x, y))?;
        let right = (0..self.width).rev().find(|&x| self.pair(x, y))? + 1;
        Some((left, right))
    }

    fn any_in(&self, y: usize, columns: Range<usize>) -> bool {
        columns.into_iter().any(|x| self.pair(x, y))
    }
}

/// A wall's line, `x = at_px + slope * y` (a wall leans in a pitched
/// camera's image and on a tapered glass).
#[derive(Debug, Clone, Copy)]
struct WallLine {
    at_px: f32,
    slope: f32,
}

impl WallLine {
    fn x(self, y: usize) -> f32 {
        self.at_px + self.slope * y as f32
    }

    /// Through the medians of the upper and the lower half of `points`
    /// (row, column): robust to a few rows of clutter.
    fn through(points: &[(usize, usize)]) -> Option<WallLine> {
        if points.len() < 4 {
            return None;
        }
        let half = points.len() / 2;
        let centre = |part: &[(usize, usize)]| {
            let mut ys: Vec<f32> = part.iter().map(|p| p.0 as f32).collect();
            let mut xs: Vec<f32> = part.iter().map(|p| p.1 as f32).collect();
            (median(&mut ys), median(&mut xs))
        };
        let (y0, x0) = centre(&points[..half]);
        let (y1, x1) = centre(&points[half..]);
        let slope = if y1 > y0 { (x1 - x0) / (y1 - y0) } else { 0.0 };
        Some(WallLine {
            at_px: x0 - slope * y0,
            slope,
        })
    }
}

/// The vessel's walls and rows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Vessel {
    pub(crate) left_px: f32,
    pub(crate) right_px: f32,
    /// Rim ellipse's centre row (the walls' top).
    pub(crate) rim_row: usize,
    /// The rim ellipse's top (the box's top).
    pub(crate) box_top: usize,
    /// Where the walls end.
    pub(crate) walls_bottom: usize,
    /// The last row of the vessel's body seen below the walls.
    pub(crate) body_end: usize,
    /// The last row a coloured liquid's colour is followed down to.
    pub(crate) search_end: usize,
}

impl Vessel {
    pub(crate) fn width_px(&self) -> f32 {
        self.right_px - self.left_px
    }
}

/// The longest run of `true` in `rows`, allowing gaps of `gap` rows.
pub(crate) fn longest_run(rows: &[bool], gap: usize) -> Option<(usize, usize)> {
    let (mut best, mut start, mut last, mut missed) = (None::<(usize, usize)>, None, 0, 0);
    for (y, &on) in rows.iter().enumerate() {
        if on {
            start.get_or_insert(y);
            last = y;
            missed = 0;
        } else if let Some(s) = start {
            missed += 1;
            if missed > gap {
                if best.is_none_or(|b| last - s > b.1 - b.0) {
                    best = Some((s, last));
                }
                start = None;
            }
        }
    }
    if let Some(s) = start {
        if best.is_none_or(|b| last - s > b.1 - b.0) {
            best = Some((s, last));
        }
    }
    best
}

/// The walls from the silhouette's outline, or why none were found.
fn find_vessel(silhouette: &Silhouette) -> Result<Vessel, &'static str> {
    let (w, h) = (silhouette.width, silhouette.height);
    let outlines: Vec<Option<(usize, usize)>> = (0..h)
        .map(|y| {
            silhouette
                .outline(y)
                .filter(|&(l, r)| (r - l) as f32 >= ROW_SPAN_MIN_SHARE * w as f32)
        })
        .collect();
    let mut lefts: Vec<f32> = outlines.iter().flatten().map(|o| o.0 as f32).collect();
    let mut rights: Vec<f32> = outlines.iter().flatten().map(|o| o.1 as f32).collect();
    if (lefts.len() as f32) < VESSEL_ROWS_MIN_SHARE * h as f32 {
        return Err("no container: nothing stands out from the background");
    }
    let (left, right) = (median(&mut lefts), median(&mut rights));
    let width = right - left;
    let on_line = |x: usize, at: f32| (x as f32 - at).abs() <= WALL_LINE_SHARE * width;
    let left_points: Vec<(usize, usize)> = (0..h)
        .filter_map(|y| outlines[y].filter(|o| on_line(o.0, left)).map(|o| (y, o.0)))
        .collect();
    let right_points: Vec<(usize, usize)> = (0..h)
        .filter_map(|y| {
            outlines[y]
                .filter(|o| on_line(o.1, right))
                .map(|o| (y, o.1))
        })
        .collect();
    let (Some(left_line), Some(right_line)) = (
        WallLine::through(&left_points),
        WallLine::through(&right_points),
    ) else {
        return Err("no container: no pair of walls");
    };
    let near = (WALL_NEAR_SHARE * width).max(2.0);
    // A wall stands before the background: a row whose strip beside the
    // wall is silhouette too is a shadow or a caustic on the table.
    let present = |line: WallLine, y: usize, outward: f32| {
        let x = line.x(y);
        let from = (x - near).max(0.0) as usize;
        let to = ((x + near) as usize + 1).min(w);
        let beside = outward * BESIDE_FROM_SHARE * width..outward * BESIDE_TO_SHARE * width;
        let (a, b) = if outward < 0.0 {
            (x + beside.end, x + beside.start)
        } else {
            (x + beside.start, x + beside.end)
        };
        let strip = (a.clamp(0.0, w as f32) as usize)..(b.clamp(0.0, w as f32) as usize);
        let busy = strip
            .clone()
            .filter(|&xx| silhouette.on[y * w + xx])
            .count() as f32
            >= BESIDE_BUSY_SHARE * strip.len().max(1) as f32;
        silhouette.any_in(y, from..to) && !busy
    };
    let rows: Vec<bool> = (0..h)
        .map(|y| present(left_line, y, -1.0) || present(right_line, y, 1.0))
        .collect();
    let gap = ((WALL_GAP_SHARE * h as f32) as usize).max(3);
    let Some((top, bottom)) = longest_run(&rows, gap) else {
        return Err("no container: no pair of walls");
    };
    if ((bottom - top) as f32) < VESSEL_ROWS_MIN_SHARE * h as f32 {
        return Err("no container: walls too short");
    }
    let (l, r) = (
        left_line.x(top).min(left_line.x(bottom)),
        right_line.x(top).max(right_line.x(bottom)),
    );
    let box_top = rim_arc_top(silhouette, l, r, top);
    Ok(Vessel {
        left_px: l,
        right_px: r,
        rim_row: top,
        box_top,
        walls_bottom: bottom,
        body_end: body_bottom(silhouette, l, r, bottom),
        search_end: ((bottom as f32 + BELOW_WALLS_SHARE * (r - l)) as usize).min(h - 1),
    })
}

/// The last row of the vessel's body below its walls' end (a rounded
/// bottom's walls curve in above it): rows with silhouette across the
/// walls' span and little beside them (a caustic or a shadow on the table
/// spreads past the walls).
fn body_bottom(silhouette: &Silhouette, left: f32, right: f32, walls_bottom: usize) -> usize {
    /// Silhouette on at least this share of the span between the walls ...
    const INSIDE_MIN_SHARE: f32 = 0.1;
    /// ... and on less than this share of the strips beside them.
    const BESIDE_MAX_SHARE: f32 = 0.1;
    let (w, h) = (silhouette.width, silhouette.height);
    let width = right - left;
    let span =
        |a: f32, b: f32| (a.clamp(0.0, w as f32) as usize)..(b.clamp(0.0, w as f32) as usize);
    let inside = span(left, right);
    let beside = [
        span(
            left - BESIDE_TO_SHARE * width,
            left - BESIDE_FROM_SHARE * width,
        ),
        span(
            right + BESIDE_FROM_SHARE * width,
            right + BESIDE_TO_SHARE * width,
        ),
    ];
    let share = |y: usize, xs: &Range<usize>| {
        xs.clone().filter(|&x| silhouette.on[y * w + x]).count() as f32 / xs.len().max(1) as f32
    };
    let lowest = ((walls_bottom as f32 + BELOW_WALLS_SHARE * width) as usize).min(h - 1);
    let gap = ((WALL_GAP_SHARE * h as f32) as usize).max(3);
    let (mut bottom, mut missed) = (walls_bottom, 0);
    for y in walls_bottom..=lowest {
        let body = share(y, &inside) >= INSIDE_MIN_SHARE
            && beside.iter().all(|b| share(y, b) < BESIDE_MAX_SHARE);
        if body {
            bottom = y;
            missed = 0;
        } else {
            missed += 1;
            if missed > gap {
                break;
            }
        }
    }
    bottom
}

/// The rim ellipse's top: the highest row above the rim, connected to it,
/// with silhouette in the middle half between the walls.
fn rim_arc_top(silhouette: &Silhouette, left: f32, right: f32, rim_row: usize) -> usize {
    let width = right - left;
    let middle = (left + 0.25 * width).max(0.0) as usize
        ..((right - 0.25 * width) as usize).min(silhouette.width);
    let highest = (rim_row as f32 - RIM_ARC_SHARE * width).max(0.0) as usize;
    let gap = ((WALL_GAP_SHARE * silhouette.height as f32) as usize).max(3);
    let (mut top, mut missed) = (rim_row, 0);
    for y in (highest..rim_row).rev() {
        if silhouette.any_in(y, middle.clone()) {
            top = y;
            missed = 0;
        } else {
            missed += 1;
            if missed > gap {
                break;
            }
        }
    }
    top
}

/// A drawn mask may be a little tight: the silhouette is kept this share
/// of the mask's width beyond it.
const MASK_SLACK_SHARE: f32 = 0.02;

/// The vessel inside the user's mask: the same walls and rim, from the
/// silhouette within the mask only (nothing beside the glass can be taken
/// for it); the mask's own edges when no walls are seen in it.
fn vessel_of_mask(silhouette: &Silhouette, mask: &ContainerMask) -> Result<Vessel, &'static str> {
    let Some((top, bottom, left, right)) = mask.bounds() else {
        return Err("the container mask has no container pixel");
    };
    let (w, h) = (silhouette.width, silhouette.height);
    let slack = (MASK_SLACK_SHARE * (right - left) as f32).ceil() as usize + 1;
    let mut inside = Silhouette {
        width: w,
        height: h,
        on: vec![false; w * h],
    };
    let first = top.saturating_sub(slack);
    let last = (bottom + slack).min(h - 1);
    for y in first..=last {
        let spans = mask.rows[y.clamp(top, bottom)..=y.clamp(top, bottom)]
            .iter()
            .flatten();
        for &(l, r) in spans {
            for x in l.saturating_sub(slack)..(r + slack + 1).min(w) {
                inside.on[y * w + x] = silhouette.on[y * w + x];
            }
        }
    }
    let boxed = Vessel {
        left_px: left as f32,
        right_px: right as f32 + 1.0,
        rim_row: top,
        box_top: top,
        walls_bottom: bottom.min(h - 1),
        body_end: bottom.min(h - 1),
        search_end: bottom.min(h - 1),
    };
    Ok(match find_vessel(&inside) {
        // The walls as found, kept within the mask.
        Ok(v) => Vessel {
            walls_bottom: v.walls_bottom.min(last),
            body_end: v.body_end.min(last),
            search_end: v.search_end.min(last),
            ..v
        },
        Err(_) => boxed,
    })
}

/// Per row of the vessel: the interior's colour and the background's
/// beside the glass.
struct Profiles {
    /// The centre band's colour, per image row.
    centre: Vec<[f32; 3]>,
    /// The side bands' colours (left, right).
    sides: [Vec<[f32; 3]>; 2],
    /// The centre band's difference from the background beside it.
    difference: Vec<f32>,
    /// The background's brightness (sum of channels).
    background_sum: Vec<f32>,
    /// The centre band is darker than the background beside it: a drink
    /// absorbs light, where a thick base or a caustic gathers it.
    darker: Vec<bool>,
}

fn profiles(image: &Smoothed, background: &Background, vessel: &Vessel) -> Profiles {
    let (w, h) = (image.width, image.height);
    let centre_px = 0.5 * (vessel.left_px + vessel.right_px);
    let half = 0.5 * vessel.width_px();
    let width = vessel.width_px();
    let columns = |from: f32, to: f32| {
        let a = (centre_px + from * half).clamp(0.0, w as f32) as usize;
        let b = (centre_px + to * half).clamp(0.0, w as f32) as usize;
        a..b.max(a + 1).min(w)
    };
    let band = [columns(-BAND_SHARE, BAND_SHARE)];
    let side_bands = [
        [columns(-SIDE_TO_SHARE, -SIDE_FROM_SHARE)],
        [columns(SIDE_FROM_SHARE, SIDE_TO_SHARE)],
    ];
    let out = |from: f32, to: f32| {
        (from.clamp(0.0, w as f32) as usize)..(to.clamp(0.0, w as f32) as usize)
    };
    let beside = [
        out(
            vessel.left_px - BESIDE_TO_SHARE * width,
            vessel.left_px - BESIDE_FROM_SHARE * width,
        ),
        out(
            vessel.right_px + BESIDE_FROM_SHARE * width,
            vessel.right_px + BESIDE_TO_SHARE * width,
        ),
    ];
    let beside_seen = beside.iter().any(|r| !r.is_empty());
    let mut scratch: [Vec<f32>; 3] = Default::default();
    let mut p = Profiles {
        centre: Vec::with_capacity(h),
        sides: [Vec::with_capacity(h), Vec::with_capacity(h)],
        difference: Vec::with_capacity(h),
        background_sum: Vec::with_capacity(h),
        darker: Vec::with_capacity(h),
    };
    for y in 0..h {
        let c = image.row_median(y, &band, &mut scratch);
        let b = if beside_seen {
            image.row_median(y, &beside, &mut scratch)
        } else {
            background.colour[y]
        };
        p.difference.push(l1(c, b));
        p.background_sum.push(b[0] + b[1] + b[2]);
        p.darker.push(c[0] + c[1] + c[2] < b[0] + b[1] + b[2]);
        p.centre.push(c);
        for (side, bands) in p.sides.iter_mut().zip(&side_bands) {
            side.push(image.row_median(y, bands, &mut scratch));
        }
    }
    p
}

/// What the rows inside show.
struct Reading {
    surface_px: Option<f32>,
    floor_px: f32,
    confidence: f32,
    reason: Option<&'static str>,
    /// Read from a coloured drink's own colour (its floor is where that
    /// colour ends), not from a clear one's faint refraction.
    coloured: bool,
}

/// Finds the surface and the floor in the vessel's rows.
fn measure(p: &Profiles, vessel: &Vessel) -> Result<Reading, &'static str> {
    let rim = vessel.rim_row;
    // Whether there is a coloured liquid, and a clear one's rows, within
    // the vessel's body; a coloured one's colour is followed further.
    let end = vessel.body_end.max(rim + 4);
    let colour_end = vessel.search_end.max(end);
    let height = (vessel.walls_bottom.max(rim + 4) - rim) as f32;
    let at = |share: f32| rim + (share * height) as usize;
    let empty = at(EMPTY_FROM_SHARE)..at(EMPTY_TO_SHARE).max(at(EMPTY_FROM_SHARE) + 2);
    if empty.end >= end {
        return Err("container too small to measure in");
    }
    let empty_sum = median(&mut p.difference[empty.clone()].to_vec());
    let mut absorbing: Vec<f32> = (empty.end..end)
        .filter(|&y| p.darker[y])
        .map(|y| p.difference[y])
        .collect();
    let body_sum = percentile(&mut absorbing, BODY_PERCENTILE);
    let stays = ((STAYS_SHARE * height) as usize).max(2);
    let first_contrast = body_sum - empty_sum;
    if first_contrast >= COLOURED_MIN_SUM {
        let gap = ((LIQUID_GAP_SHARE * height) as usize).max(2);
        // The body: the longest run of rows that absorb and differ by half
        // the contrast. Its colour, and its level of difference, are the
        // liquid's own (the percentile depends on how much of the window
        // the liquid fills).
        let half = empty_sum + 0.5 * first_contrast;
        let absorbs: Vec<bool> = (0..end)
            .map(|y| y >= empty.start && p.difference[y] >= half && p.darker[y])
            .collect();
        let Some((run_start, run_end)) = longest_run(&absorbs, gap) else {
            return Err("no liquid surface found");
        };
        let run = run_start..run_end + 1;
        let mut run_differences: Vec<f32> = p.difference[run.clone()].to_vec();
        let contrast = (median(&mut run_differences) - empty_sum).max(COLOURED_MIN_SUM);
        let low = empty_sum + BAND_START_SHARE * contrast;
        let empty_colour = median_colour(&p.centre[empty.clone()]);
        let liquid_colour = median_colour(&p.centre[run.clone()]);
        let colour_contrast = l1(liquid_colour, empty_colour).max(1.0);
        // The surface band ends where the centre's colour has become the
        // body's (nearer it than the band's end share of the way back to
        // the empty glass's) and stays so; it starts where the difference
        // first climbed a quarter of the way.
        let near_body = (1.0 - BAND_END_SHARE) * colour_contrast;
        let body = (run.start..run.end.saturating_sub(stays))
            .find(|&y| (y..y + stays).all(|y| l1(p.centre[y], liquid_colour) <= near_body))
            .unwrap_or(run.start);
        let mut band_start = body;
        while band_start > rim && p.difference[band_start - 1] >= low {
            band_start -= 1;
        }
        let surface = 0.5 * (band_start + body) as f32 + 0.5;
        // The longest run of the liquid's colour from its body down: its
        // end is where the liquid ends in that band.
        let liquid_ends = |rows: &[[f32; 3]]| {
            let liquid: Vec<bool> = (body..=colour_end)
                .map(|y| l1(rows[y], liquid_colour) <= LIQUID_COLOUR_SHARE * colour_contrast)
                .collect();
            longest_run(&liquid, gap).map(|(_, last)| (body + last) as f32 + 1.0)
        };
        let (Some(centre), Some(left), Some(right)) = (
            liquid_ends(&p.centre),
            liquid_ends(&p.sides[0]),
            liquid_ends(&p.sides[1]),
        ) else {
            return Err("the liquid's colour is not seen below its surface");
        };
        let sides = 0.5 * (left + right);
        // A flat floor's ellipse meets the outline at its centre row, which
        // the side bands see; from the centre to them its front rises by a
        // third of its half minor axis, no rounder than about the rim's.
        // A rounded bottom rises far more: its floor is its lowest point.
        let rim_half_minor = (vessel.rim_row - vessel.box_top) as f32;
        let flat = centre - sides <= FLAT_FLOOR_RISE_SHARE * rim_half_minor;
        let floor = if flat { sides } else { centre };
        // The sides must agree only where they set the floor (a flat one).
        let apart = if flat {
            (left - right).abs() / height
        } else {
            0.0
        };
        let confidence = (contrast / FULL_CONTRAST_SUM).min(1.0)
            * (1.0 - apart / FLOORS_APART_SHARE).clamp(0.0, 1.0);
        let reason = (confidence < LOW_CONFIDENCE).then_some(if apart > 0.5 * FLOORS_APART_SHARE {
            "the liquid ends on different rows at the two sides: floor uncertain"
        } else {
            "the liquid differs little from the empty glass"
        });
        return Ok(Reading {
            surface_px: Some(surface),
            floor_px: floor,
            confidence,
            reason,
            coloured: true,
        });
    }
    // A clear drink (or none): the base's refraction, then the first
    // lasting change above it.
    let spread = {
        let mut d: Vec<f32> = p.difference[empty.clone()]
            .iter()
            .map(|d| (d - empty_sum).abs())
            .collect();
        median(&mut d).max(1.0)
    };
    // The base lies at the walls' end or below it.
    let end = colour_end;
    let strongest = percentile(&mut p.difference[empty.end..end].to_vec(), 0.99);
    let base_sum = empty_sum + BASE_CHANGE_SHARE * (strongest - empty_sum);
    let floor = (empty.end..end.saturating_sub(stays))
        .find(|&y| p.difference[y..y + stays].iter().all(|&d| d >= base_sum))
        .unwrap_or(vessel.walls_bottom);
    let change = empty_sum + (CLEAR_CHANGE_SPREADS * spread).max(CLEAR_CHANGE_MIN_SUM);
    // A clear drink's change is near the noise: it must last longer than
    // a coloured one's, on most of its rows (a noise spike does not).
    let lasts = ((CLEAR_LASTS_SHARE * height) as usize).max(stays);
    let surface = (empty.end..floor.saturating_sub(lasts)).find(|&y| {
        let changed = p.difference[y..y + lasts]
            .iter()
            .filter(|&&d| d >= change)
            .count();
        p.difference[y] >= change && changed as f32 >= CLEAR_CHANGED_SHARE * lasts as f32
    });
    Ok(Reading {
        surface_px: surface.map(|s| s as f32 + 0.5),
        floor_px: floor as f32,
        confidence: CLEAR_CONFIDENCE,
        reason: Some(if surface.is_some() {
            "clear liquid: surface and floor read from faint refraction"
        } else {
            "no liquid seen (or a clear one that changes nothing)"
        }),
        coloured: false,
    })
}

fn median_colour(rows: &[[f32; 3]]) -> [f32; 3] {
    [0, 1, 2].map(|c| median(&mut rows.iter().map(|p| p[c]).collect::<Vec<_>>()))
}

/// The inside of the vessel's empty rows looks like the background beside
/// it.
fn looks_transparent(p: &Profiles, vessel: &Vessel) -> bool {
    let height = (vessel.walls_bottom.max(vessel.rim_row + 4) - vessel.rim_row) as f32;
    let from = vessel.rim_row + (EMPTY_FROM_SHARE * height) as usize;
    let to = (vessel.rim_row + (EMPTY_TO_SHARE * height) as usize).max(from + 1);
    let mut shares: Vec<f32> = (from..to.min(p.difference.len()))
        .map(|y| p.difference[y] / p.background_sum[y].max(1.0))
        .collect();
    median(&mut shares) <= TRANSPARENT_MAX_SHARE
}

/// Analyses one image; `mask`, when given, is the container's region.
pub fn analyze(image: &Rgb8, mask: Option<&ContainerMask>) -> Analysis {
    analyze_parts(image, mask).analysis
}

/// What `analyze` found, with what it was found in: the smoothed image,
/// the vessel (when one was found) and whether a coloured drink's own
/// colour gave the floor (`analyze_reference` measures on them).
pub(crate) struct Parts {
    pub(crate) analysis: Analysis,
    pub(crate) smoothed: Smoothed,
    pub(crate) vessel: Option<Vessel>,
    pub(crate) coloured: bool,
}

/// As [`analyze`], keeping the parts.
pub(crate) fn analyze_parts(image: &Rgb8, mask: Option<&ContainerMask>) -> Parts {
    let smoothed = Smoothed::of(image);
    let background = Background::of(&smoothed);
    let silhouette = Silhouette::of(&smoothed, &background);
    let vessel = match mask {
        Some(m) => vessel_of_mask(&silhouette, m),
        None => find_vessel(&silhouette),
    };
    let vessel = match vessel {
        Ok(v) => v,
        Err(why) => {
            return Parts {
                analysis: Analysis::nothing(0.6, why),
                smoothed,
                vessel: None,
                coloured: false,
            }
        }
    };
    let p = profiles(&smoothed, &background, &vessel);
    let mut out = Analysis {
        container_present: true,
        container_transparent: looks_transparent(&p, &vessel),
        container_box: None,
        liquid_level_pct: None,
        foam_top_pct: None,
        confidence: 0.0,
        reason: None,
        rows: None,
    };
    out.container_box = vessel.box_to(0.0);
    let mut coloured = false;
    if !out.container_transparent {
        out.confidence = 0.6;
        out.reason = Some("opaque container: its contents cannot be seen".into());
    } else {
        match measure(&p, &vessel) {
            Err(why) => {
                out.confidence = 0.2;
                out.reason = Some(why.into());
            }
            Ok(reading) => {
                coloured = reading.coloured;
                let rim = vessel.rim_row as f32;
                out.container_box = vessel.box_to(reading.floor_px);
                // No surface seen: empty (the reason says it may be a clear
                // drink that changes nothing).
                let surface = reading.surface_px.unwrap_or(reading.floor_px);
                out.liquid_level_pct = Some(vessel.level_pct(surface, reading.floor_px));
                out.confidence = reading.confidence;
                out.reason = reading.reason.map(str::to_string);
                out.rows = Some(VesselRows {
                    left_px: vessel.left_px,
                    right_px: vessel.right_px,
                    rim_px: rim,
                    surface_px: reading.surface_px,
                    foam_top_px: None,
                    floor_px: reading.floor_px,
                });
            }
        }
    }
    Parts {
        analysis: out,
        smoothed,
        vessel: Some(vessel),
        coloured,
    }
}

impl Vessel {
    /// The box from the rim ellipse's top to `bottom` (at least the walls'
    /// end), px.
    pub(crate) fn box_to(&self, bottom: f32) -> Option<[u32; 4]> {
        Some([
            self.left_px.max(0.0) as u32,
            self.box_top as u32,
            self.right_px.max(0.0) as u32,
            bottom.max(self.walls_bottom as f32) as u32,
        ])
    }

    /// A surface's level, % of the height from `floor_px` up to the rim.
    pub(crate) fn level_pct(&self, surface_px: f32, floor_px: f32) -> f32 {
        let rim = self.rim_row as f32;
        (100.0 * (floor_px - surface_px) / (floor_px - rim).max(1.0)).clamp(0.0, 100.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plain two-tone background (wall over table), `w` x `h`.
    fn background(w: usize, h: usize) -> Vec<u8> {
        let mut pixels = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            let c: [u8; 3] = if y < h * 2 / 3 {
                [200, 200, 196]
            } else {
                [150, 135, 120]
            };
            for _ in 0..w {
                pixels.extend_from_slice(&c);
            }
        }
        pixels
    }

    /// A glass drawn on it: dark walls from `rim` to `bottom`, a slightly
    /// dimmed inside, an orange liquid from `surface` down.
    fn glass(w: usize, h: usize, rim: usize, surface: usize, bottom: usize) -> Vec<u8> {
        let mut pixels = background(w, h);
        let (left, right) = (w / 3, 2 * w / 3);
        for y in rim..bottom {
            for x in left..=right {
                let i = (y * w + x) * 3;
                let wall = x <= left + 2 || x >= right - 2;
                let c = if wall {
                    [60, 60, 60]
                } else if y >= surface {
                    [190, 90, 20]
                } else {
                    [
                        pixels[i] - pixels[i] / 12,
                        pixels[i + 1] - pixels[i + 1] / 12,
                        pixels[i + 2] - pixels[i + 2] / 12,
                    ]
                };
                pixels[i..i + 3].copy_from_slice(&c);
            }
        }
        pixels
    }

    #[test]
    fn analyze_plain_background_no_container_works() {
        let (w, h) = (320, 240);
        let pixels = background(w, h);
        let image = Rgb8::new(w, h, &pixels).expect("sized");
        let a = analyze(&image, None);
        assert!(!a.container_present, "{a:?}");
        assert!(a.reason.is_some_and(|r| r.starts_with("no container")));
        assert_eq!(a.liquid_level_pct, None);
    }

    #[test]
    fn analyze_drawn_glass_level_works() {
        let (w, h) = (320, 240);
        let (rim, surface, bottom) = (40, 120, 200);
        let pixels = glass(w, h, rim, surface, bottom);
        let image = Rgb8::new(w, h, &pixels).expect("sized");
        let truth = 100.0 * (bottom - surface) as f32 / (bottom - rim) as f32;
        for mask in [
            None,
            Some(ContainerMask::from_box(
                w,
                h,
                [w / 3, rim, 2 * w / 3 + 1, bottom],
            )),
        ] {
            let a = analyze(&image, mask.as_ref());
            assert!(a.container_present && a.container_transparent, "{a:?}");
            let level = a.liquid_level_pct.expect("a level");
            assert!(
                (level - truth).abs() < 3.0,
                "level {level} truth {truth}: {a:?}"
            );
        }
    }
}
