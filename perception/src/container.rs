//! Finds a cylindrical or bowl-shaped container standing on the table, from
//! its silhouette: glass walls are vertical lines of strong horizontal
//! gradient; where they end are the centre rows of the rim and bottom
//! ellipses; the rim's highlight and the base's dark ring give how flat
//! those ellipses are (the camera looks down on them).
//!
//! The room has vertical lines too (a tiled backsplash's grout, a stream
//! from above): the walls are the widest pair of edge runs that start and
//! end on the same rows, with the rim's ellipse centred on their tops.

use crate::profile::{Outline, Profile, CURVED_RATIO};
use crate::root;
use crate::Rgb8;

/// A horizontal gradient above this (grey levels over 2 px) is an edge, not
/// sensor noise (about 4 sigma of a D435's noise).
const EDGE_GREY: f32 = 12.0;
/// `EDGE_GREY` over the summed channels (three times it), for integer
/// sums.
const EDGE_SUM: i32 = 3 * EDGE_GREY as i32;
/// A wall is a column with an edge on at least this many rows.
const WALL_MIN_ROWS: u32 = 25;
/// Rows sampled for the wall search: every other one (a wall spans a
/// hundred rows or more).
const ROW_STEP: usize = 2;
/// Narrowest container we look for, px.
const MIN_WIDTH_PX: usize = 20;
/// Shortest container we look for (walls, rim to base), px: half the
/// narrowest one's width.
const MIN_HEIGHT_PX: f32 = MIN_WIDTH_PX as f32 * 0.5;
/// A wall line ending this near the image's top or bottom leaves the
/// image, px: part of the room or a stream from above. The tiles' grout
/// lines behind camera 2's table start a few rows down the image, not on
/// its first (chosen, not swept).
const IMAGE_BORDER_PX: f32 = 6.0;
/// Two walls' ends are on the same row within this, px, plus a share of
/// the walls' length ...
const ENDS_APART_PX: f32 = 4.0;
/// ... this share for the tops, which meet the rim ...
const TOPS_APART_SHARE: f32 = 0.06;
/// ... and this one for the bottoms, which fade out with the base's curve
/// (a bowl's), the noise, and what is inside.
const BOTTOMS_APART_SHARE: f32 = 0.15;

// The rim's and the base's ellipses.

/// The rim's crossings of the centre column are looked for from this share
/// of the walls' half width above the walls' tops ...
const RIM_SEARCH_ABOVE_SHARE: f32 = 0.7;
/// ... to this share below (a rim's half minor axis over its half width is
/// the sine of the angle the camera looks down onto it: 0.6 at 37 deg).
const RIM_SEARCH_BELOW_SHARE: f32 = 0.6;
/// The rim's centre lies within its half minor axis plus this of the
/// walls' tops, px: the silhouette ends at the rim's widest.
const RIM_CENTRE_SLACK_PX: f32 = 4.0;
/// Share of the walls' length whose top may be lost against a background
/// as bright as the body (a white mug before a white wall): the rim may sit
/// that much above the lines' start.
const LOST_TOP_SHARE: f32 = 0.25;
/// The base's crossings are looked for from this share of the walls' half
/// width above the walls' end (a bowl's walls fade out above its base) ...
const BASE_SEARCH_ABOVE_SHARE: f32 = 0.9;
/// ... to this share below it.
const BASE_SEARCH_BELOW_SHARE: f32 = 0.5;

// The camera.

/// A D435 colour stream's focal length at 640x480, px (its factory
/// calibration reports fx = fy of 605-620 px; sim/data/cameras uses 615).
const D435_FOCAL_PX: f32 = 615.0;
/// The image width `D435_FOCAL_PX` is for, px.
const D435_WIDTH_PX: f32 = 640.0;
/// The pitch from the ellipses is searched from this far above the pitch
/// at which the rim's back would sit on the horizon, rad: the ratios'
/// pole lies there.
const HORIZON_MARGIN_RAD: f32 = 1e-3;
/// Lowest pitch searched, rad (the camera 11 deg up) ...
const PITCH_MIN_RAD: f32 = -0.2;
/// ... highest, rad (69 deg down, nearly from above).
const PITCH_MAX_RAD: f32 = 1.2;

/// Where the container is in the image, px (continuous coordinates: the
/// centre of pixel row `i` is at `i + 0.5`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContainerView {
    /// Outer left and right silhouette columns.
    pub left_px: f32,
    pub right_px: f32,
    /// Centre row of the rim ellipse and of the inner-bottom ellipse.
    pub rim_row_px: f32,
    pub bottom_row_px: f32,
    /// Half minor axis of the rim and bottom ellipses.
    pub rim_half_minor_px: f32,
    pub bottom_half_minor_px: f32,
    /// The background is seen through it.
    pub transparent: bool,
    /// The container's inner shape (straight, or a bowl's widening), or
    /// `None` when the rim's width fixed no pitch: then rows map to heights
    /// on the line through the rim's and the base's ellipses.
    pub profile: Option<Profile>,
}

impl ContainerView {
    /// Centre column.
    pub fn centre_px(&self) -> f32 {
        0.5 * (self.left_px + self.right_px)
    }

    /// Half width of the silhouette.
    pub fn half_width_px(&self) -> f32 {
        0.5 * (self.right_px - self.left_px)
    }

    /// Fraction of the container height of an edge seen at row `edge_px`,
    /// from its back (`back = true`: the far side of a horizontal circle)
    /// or its front.
    ///
    /// Through the container's inner profile when it was measured
    /// (`profile.rs`). Else the back points of the rim, of the bottom and of
    /// a surface are taken on one vertical line of the wall. Its image is a
    /// perspective (not linear) map of height, fixed by the camera's pitch;
    /// the pitch is the one at which rim and bottom ellipses belong to
    /// circles of the same radius. Without a pitch, rows are taken as
    /// linear in height.
    pub fn fraction_of_edge(&self, edge_px: f32, back: bool, camera: &Intrinsics) -> f32 {
        if let Some(profile) = &self.profile {
            return profile.fraction_of_edge(edge_px, back, camera);
        }
        let sign = if back { -1.0 } else { 1.0 };
        let rim = self.rim_row_px + sign * self.rim_half_minor_px;
        let bottom = self.bottom_row_px + sign * self.bottom_half_minor_px;
        match self.pitch_rad(camera) {
            Some(pitch) => {
                let t = |row: f32| camera.depression_rad(row, pitch).tan();
                (t(bottom) - t(edge_px)) / (t(bottom) - t(rim))
            }
            None => (bottom - edge_px) / (bottom - rim),
        }
    }

    /// The camera's pitch below the horizontal, rad, or `None` when the
    /// ellipses do not fix it.
    pub fn pitch_rad(&self, camera: &Intrinsics) -> Option<f32> {
        if let Some(profile) = &self.profile {
            return Some(profile.pitch_rad);
        }
        let ratio = |centre: f32, half: f32, pitch: f32| {
            let back = camera.depression_rad(centre - half, pitch).tan();
            let front = camera.depression_rad(centre + half, pitch).tan();
            (front - back) / (front + back)
        };
        let gap = |pitch: f32| {
            ratio(self.rim_row_px, self.rim_half_minor_px, pitch)
                - ratio(self.bottom_row_px, self.bottom_half_minor_px, pitch)
        };
        // The camera sees the rim from above: the back of the rim lies below
        // the horizon. Pitches under that make the ratios pass through a
        // pole, where the gap changes sign without a root.
        let rim_back = self.rim_row_px - self.rim_half_minor_px;
        let above_rim = -((rim_back - camera.cy_px) / camera.focal_px).atan() + HORIZON_MARGIN_RAD;
        let (lo, hi) = (above_rim.max(PITCH_MIN_RAD), PITCH_MAX_RAD);
        if gap(lo).signum() == gap(hi).signum() {
            return None;
        }
        Some(root::sign_change(gap, lo, hi))
    }

    /// Same place within `tolerance_px` (the container did not move).
    pub fn same_place(&self, other: &ContainerView, tolerance_px: f32) -> bool {
        (self.left_px - other.left_px).abs() <= tolerance_px
            && (self.right_px - other.right_px).abs() <= tolerance_px
            && (self.rim_row_px - other.rim_row_px).abs() <= tolerance_px
            && (self.bottom_row_px - other.bottom_row_px).abs() <= tolerance_px
    }
}

/// The camera's intrinsics, px (a RealSense reports them; a D435 colour
/// stream at 640x480 has a focal length of about 615 px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub focal_px: f32,
    pub cx_px: f32,
    pub cy_px: f32,
}

impl Intrinsics {
    /// A D435 colour stream's nominal intrinsics for a `width` x `height` image.
    pub fn d435(width: usize, height: usize) -> Intrinsics {
        Intrinsics {
            focal_px: D435_FOCAL_PX * width as f32 / D435_WIDTH_PX,
            cx_px: width as f32 / 2.0,
            cy_px: height as f32 / 2.0,
        }
    }

    /// Angle below the horizontal of the ray through row `row_px`, for a
    /// camera pitched down by `pitch_rad`.
    pub fn depression_rad(&self, row_px: f32, pitch_rad: f32) -> f32 {
        pitch_rad + ((row_px - self.cy_px) / self.focal_px).atan()
    }
}

/// Buffers reused from frame to frame.
#[derive(Debug, Default)]
pub struct Scratch {
    column_edges: Vec<u32>,
    rows: Vec<bool>,
    runs: Vec<WallRun>,
}

/// Adjacent columns of vertical edges, and the rows they span.
#[derive(Debug, Clone, Copy)]
struct WallRun {
    start: usize,
    end: usize,
    top: f32,
    bottom: f32,
}

/// The two walls of a container: cheap enough for every frame, and not
/// disturbed by what is inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Walls {
    /// Outer left and right silhouette columns, px.
    pub left_px: f32,
    pub right_px: f32,
    /// Top and bottom ends of the wall lines, px.
    pub top_px: f32,
    pub bottom_px: f32,
    /// Inner ends of the wall lines' columns, px: a wall that curves in
    /// toward its base (a bowl's) sweeps from its outer column at the rim
    /// to about here; a straight one is a few columns wide.
    pub inner_left_px: f32,
    pub inner_right_px: f32,
    /// How far apart the two wall lines' ends are, px: a bowl's curved
    /// wall fades out toward its base, one side's sooner.
    pub bottoms_apart_px: f32,
}

impl Walls {
    /// The base's width over the rim's, about: a bowl's base is much
    /// narrower than its rim. The container is round: the wall that sweeps
    /// further across its columns shows its curve better (the other's edge
    /// may fade first).
    pub fn narrowing(&self) -> f32 {
        let width = self.right_px - self.left_px;
        let sweep = (self.inner_left_px - self.left_px).max(self.right_px - self.inner_right_px);
        ((width - 2.0 * sweep) / width).clamp(0.0, 1.0)
    }

    /// Same place within `tolerance_px`.
    pub fn same_place(&self, other: &Walls, tolerance_px: f32) -> bool {
        (self.left_px - other.left_px).abs() <= tolerance_px
            && (self.right_px - other.right_px).abs() <= tolerance_px
    }
}

/// Finds the walls, or `None` when no pair of walls with a rim between
/// their tops is seen.
pub fn find_walls(frame: &Rgb8, scratch: &mut Scratch) -> Option<Walls> {
    search_walls(frame, 0..frame.width, true, scratch)
}

/// Finds the walls between `columns` only (where they were last seen:
/// a frame's check then costs a fraction of a full search). The rim is not
/// looked for: the contents may outshine its highlight (a meniscus, foam),
/// and lines of the room far from the container are outside `columns`.
pub fn find_walls_in(
    frame: &Rgb8,
    columns: std::ops::Range<usize>,
    scratch: &mut Scratch,
) -> Option<Walls> {
    search_walls(frame, columns, false, scratch)
}

/// Finds the walls, with a rim between their tops, between `columns`
/// only: where a full search found them a frame ago (the reference's
/// frames, gathered while the container stands still). The same search as
/// [`find_walls`]; only the room's lines far from the container are not
/// looked at.
pub fn find_walls_near(
    frame: &Rgb8,
    columns: std::ops::Range<usize>,
    scratch: &mut Scratch,
) -> Option<Walls> {
    search_walls(frame, columns, true, scratch)
}

/// Whether the walls of a known container are still where they were: an
/// edge on most rows of the upper half of each wall line (the part between
/// the rim and the contents' highest reach, which what is poured in does not
/// change), within `tolerance_px` of its column.
pub fn walls_still_there(frame: &Rgb8, walls: &Walls, tolerance_px: f32) -> bool {
    /// Share of the wall line checked, from its top (the upper half).
    const CHECKED_SHARE: f32 = 0.5;
    /// Fewer rows than this to check: too short a wall to tell.
    const MIN_ROWS: usize = 4;
    /// Share of the checked rows that must show the edge ("most rows").
    const EDGE_ROWS_SHARE: f32 = 0.6;
    /// The search reaches this many columns further inward than outward:
    /// the silhouette's column is the wall's outer side.
    const INWARD_PX: usize = 4;
    let (w, h) = (frame.width, frame.height);
    let top = (walls.top_px.max(1.0)) as usize;
    let half = (walls.top_px + CHECKED_SHARE * (walls.bottom_px - walls.top_px)) as usize;
    let rows = top..half.min(h - 1);
    if rows.len() < MIN_ROWS {
        return false;
    }
    // One more column: the gradient spans a pixel either side.
    let reach = tolerance_px.ceil() as usize + 1;
    let has_edges = |column: f32, inward: bool| {
        let c = column.max(0.0) as usize;
        let (from, to) = if inward {
            (c.saturating_sub(reach), c + reach + INWARD_PX)
        } else {
            (c.saturating_sub(reach + INWARD_PX), c + reach)
        };
        let (from, to) = (from.max(1), to.min(w - 1));
        let on = rows
            .clone()
            .filter(|&y| {
                (from..to).any(|x| (frame.grey(x + 1, y) - frame.grey(x - 1, y)).abs() > EDGE_GREY)
            })
            .count();
        on as f32 >= EDGE_ROWS_SHARE * rows.len() as f32
    };
    has_edges(walls.left_px, true) && has_edges(walls.right_px, false)
}

fn search_walls(
    frame: &Rgb8,
    columns: std::ops::Range<usize>,
    need_rim: bool,
    scratch: &mut Scratch,
) -> Option<Walls> {
    let (w, h) = (frame.width, frame.height);
    let x_from = columns.start.max(1);
    let x_to = columns.end.min(w - 1);
    if x_to <= x_from + 2 {
        return None;
    }
    scratch.column_edges.clear();
    scratch.column_edges.resize(w, 0);
    for y in (0..h).step_by(ROW_STEP) {
        let row = &frame.pixels[y * w * 3..(y + 1) * w * 3];
        // Summed channels, integers: three times the grey, compared with
        // three times the threshold (the same test, without a division).
        let grey = |x: usize| {
            let i = x * 3;
            i32::from(row[i]) + i32::from(row[i + 1]) + i32::from(row[i + 2])
        };
        // A wall's line leans a little (vertical lines converge in a
        // pitched camera's image): an edge counts for its column and both
        // neighbours, once per row.
        let mut counted_to = 0;
        let (mut prev, mut here) = (grey(x_from - 1), grey(x_from));
        for x in x_from..x_to {
            let next = grey(x + 1);
            if (next - prev).abs() > EDGE_SUM {
                for c in (x - 1).max(counted_to)..(x + 2).min(w) {
                    scratch.column_edges[c] += 1;
                }
                counted_to = (x + 2).min(w);
            }
            prev = here;
            here = next;
        }
    }
    let edges = std::mem::take(&mut scratch.column_edges);
    let is_wall = |x: usize| edges[x] as usize * ROW_STEP >= WALL_MIN_ROWS as usize;
    // Every run of edge columns is a candidate: the container's two walls,
    // but also the stream inside it, or a tiled wall's grout lines behind.
    let mut runs = std::mem::take(&mut scratch.runs);
    runs.clear();
    let mut x = x_from;
    while x < x_to {
        if !is_wall(x) {
            x += 1;
            continue;
        }
        let start = x;
        /// A curved wall (a bowl's) leaves its edge in one column for a
        /// few rows only: columns up to this far apart belong to one run.
        const GAP_COLUMNS: usize = 3;
        loop {
            while x < x_to && is_wall(x) {
                x += 1;
            }
            match (x..(x + GAP_COLUMNS + 1).min(x_to)).find(|&g| is_wall(g)) {
                Some(g) => x = g,
                None => break,
            }
        }
        if let Some((top, bottom)) = wall_extent(frame, start..x, scratch) {
            runs.push(WallRun {
                start,
                end: x,
                top,
                bottom,
            });
        }
    }
    // The widest pair that starts and ends on the same rows (both walls run
    // from the rim down to the base) with a rim between their tops: two
    // grout lines of a backsplash start and end together too, but no rim
    // ellipse is centred on their tops.
    let mut best: Option<Walls> = None;
    for (i, a) in runs.iter().enumerate() {
        for b in &runs[i + 1..] {
            if b.end < a.start + MIN_WIDTH_PX {
                continue;
            }
            let length = (a.bottom - a.top).max(b.bottom - b.top);
            // The walls' tops meet the rim; where their edges fade out at
            // the base depends on its curve (a bowl's) and the noise, and
            // once it holds something, on what is inside: a known
            // container's walls (`!need_rim`) are matched by their tops.
            let tolerance = ENDS_APART_PX + TOPS_APART_SHARE * length;
            let base_tolerance = ENDS_APART_PX + BOTTOMS_APART_SHARE * length;
            // One wall's upper part may be lost against a background as
            // bright as the body (the lit side of a white mug before a white
            // wall): with a rim to check against, the higher top counts.
            let bottoms_apart = (a.bottom - b.bottom).abs() > base_tolerance;
            let tops_apart = (a.top - b.top).abs() > tolerance;
            if (tops_apart && !need_rim) || (need_rim && bottoms_apart) {
                continue;
            }
            let walls = Walls {
                left_px: a.start as f32,
                right_px: b.end as f32,
                top_px: if tops_apart {
                    a.top.min(b.top)
                } else {
                    0.5 * (a.top + b.top)
                },
                bottom_px: 0.5 * (a.bottom + b.bottom),
                inner_left_px: a.end as f32,
                inner_right_px: b.start as f32,
                bottoms_apart_px: (a.bottom - b.bottom).abs(),
            };
            let wider =
                best.is_none_or(|w| walls.right_px - walls.left_px > w.right_px - w.left_px);
            if wider
                && walls.bottom_px > walls.top_px + MIN_HEIGHT_PX
                && (!need_rim || rim_between(frame, &walls).is_some())
            {
                best = Some(walls);
            }
        }
    }
    scratch.runs = runs;
    scratch.column_edges = edges;
    best
}

/// The rim's back and front crossings of the centre column between
/// `walls`, when an ellipse of highlight is centred on the walls' tops
/// (where the silhouette ends, at the rim's widest).
fn rim_between(frame: &Rgb8, walls: &Walls) -> Option<(f32, f32)> {
    let centre = 0.5 * (walls.left_px + walls.right_px);
    let half_width = 0.5 * (walls.right_px - walls.left_px);
    let top = walls.top_px;
    // The walls' upper part may be lost against a background as bright as
    // the body (a white mug before a white wall): the rim may then sit
    // above where their lines start, never below.
    let lost = LOST_TOP_SHARE * (walls.bottom_px - walls.top_px);
    let centred_rim = |to: f32| {
        let (back, front) = ellipse_crossings(
            frame,
            centre,
            top - RIM_SEARCH_ABOVE_SHARE * half_width,
            to,
            true,
        )?;
        let (middle, half_minor) = (0.5 * (back + front), 0.5 * (front - back));
        (middle - top <= half_minor + RIM_CENTRE_SLACK_PX
            && top - middle <= half_minor + RIM_CENTRE_SLACK_PX + lost)
            .then_some((back, front))
    };
    // Down to where the front of a rim centred on the walls' tops can be
    // (camera 2 sees the walls' lines start above the rim's widest) ...
    centred_rim(top + RIM_SEARCH_BELOW_SHARE * half_width + RIM_CENTRE_SLACK_PX).or_else(|| {
        // ... or, only when that finds none, of a rim whose centre lies a
        // half minor axis under them: a bowl's curved side, seen from
        // above, keeps its wall columns' edges up the rim's arc, so its
        // walls' lines start that much above the rim's widest. Not below
        // the walls' end, and only a rim whose front is as bright a line as
        // its back: camera 3 sees a cup's rim front on the line where the
        // wall meets the table, and that window then holds a faint line far
        // under it.
        centred_rim(
            (top + 2.0 * RIM_SEARCH_BELOW_SHARE * half_width + RIM_CENTRE_SLACK_PX)
                .min(walls.bottom_px),
        )
        .filter(|&(back, front)| one_rims_crossings(frame, centre, back, front))
    })
}

/// Whether the crossings `back` and `front` of the centre column at
/// `centre_x` are one rim's: its highlight is one ring, so its front stands
/// out at least `FRONT_SHARE` as much as its back (camera 2's bowl: about
/// as much). Camera 3 sees a cup's rim front on the line where the wall
/// meets the table, hidden; the strongest other bright line under it stands
/// out a small share as much.
fn one_rims_crossings(frame: &Rgb8, centre_x: f32, back: f32, front: f32) -> bool {
    /// The front's least share of the back's ridge.
    const FRONT_SHARE: f32 = 0.5;
    let column = CentreColumn::new(frame, centre_x, true);
    // The crossing's row and its neighbours (`at` is sub-pixel).
    let ridge = |at: f32| {
        let y = at as usize;
        column
            .ridge(y - 1)
            .max(column.ridge(y))
            .max(column.ridge(y + 1))
    };
    ridge(front) >= FRONT_SHARE * ridge(back)
}

/// Finds the container and its ellipses, or `None`. Needs the rim's
/// highlight and the base's ring to be visible: run it on an empty
/// container (the reference).
pub fn find_container(
    frame: &Rgb8,
    camera: &Intrinsics,
    scratch: &mut Scratch,
) -> Option<ContainerView> {
    find_container_near(frame, camera, 0..frame.width, scratch)
}

/// As [`find_container`], its walls looked for between `columns` only
/// (where the reference's frames showed them).
pub fn find_container_near(
    frame: &Rgb8,
    camera: &Intrinsics,
    columns: std::ops::Range<usize>,
    scratch: &mut Scratch,
) -> Option<ContainerView> {
    let walls = find_walls_near(frame, columns, scratch)?;
    let bottom = walls.bottom_px;
    let (left, right) = (walls.left_px, walls.right_px);
    let centre = 0.5 * (left + right);
    let half_width = 0.5 * (right - left);
    // The rim's highlight and the base's dark ring cross the centre column
    // twice each: at the back and at the front of their ellipses.
    let (rim_back, rim_front) = rim_between(frame, &walls)?;
    let (rim_row, rim_b) = (0.5 * (rim_back + rim_front), 0.5 * (rim_front - rim_back));
    // The base lies under the rim: its back crosses the centre column at
    // least a container's least height under the rim's back (a wide bowl's
    // search window would otherwise reach up to the rim's own lines).
    let base_from = (bottom - BASE_SEARCH_ABOVE_SHARE * half_width).max(rim_back + MIN_HEIGHT_PX);
    let base_to = bottom + BASE_SEARCH_BELOW_SHARE * half_width;
    let Some((bottom_back, bottom_front)) =
        base_crossings(frame, centre, half_width, base_from, base_to)
            .or_else(|| base_behind_rim(frame, centre, rim_front, bottom, base_to))
            .or_else(|| base_from_one_line(frame, centre, (base_from, base_to), &walls, rim_b))
    else {
        return opaque_without_base(frame, &walls, rim_row, rim_b);
    };
    let (bottom_row, bottom_b) = (
        0.5 * (bottom_back + bottom_front),
        0.5 * (bottom_front - bottom_back),
    );
    if bottom_row < rim_row + MIN_HEIGHT_PX {
        return None;
    }
    let mut view = ContainerView {
        left_px: left,
        right_px: right,
        rim_row_px: rim_row,
        bottom_row_px: bottom_row,
        rim_half_minor_px: rim_b,
        bottom_half_minor_px: bottom_b,
        transparent: false,
        profile: None,
    };
    if let Some((rim_left, rim_right)) = rim_sides(frame, &view) {
        let outline = Outline {
            rim_back_px: rim_back,
            rim_front_px: rim_front,
            base_back_px: bottom_back,
            base_front_px: bottom_front,
            rim_left_px: rim_left,
            rim_right_px: rim_right,
            walls_bottom_px: walls.bottom_px,
        };
        view.profile = Profile::measure(frame, &outline, camera).map(|p| {
            if p.widening() > CURVED_RATIO {
                p
            } else {
                p.straight()
            }
        });
    }
    view.transparent = looks_transparent(frame, &view);
    Some(view)
}

/// A container whose base is not seen: an opaque body (a mug) hides it.
/// Its bottom is taken where the walls end, as far under the rim's ellipse
/// as the rim's own half minor axis. `None` when the inside looks like the
/// background after all: a glass whose base was missed has nothing to
/// measure against.
fn opaque_without_base(
    frame: &Rgb8,
    walls: &Walls,
    rim_row_px: f32,
    rim_half_minor_px: f32,
) -> Option<ContainerView> {
    let view = ContainerView {
        left_px: walls.left_px,
        right_px: walls.right_px,
        rim_row_px,
        bottom_row_px: walls.bottom_px - rim_half_minor_px,
        rim_half_minor_px,
        bottom_half_minor_px: rim_half_minor_px,
        transparent: false,
        profile: None,
    };
    if view.bottom_row_px < rim_row_px + MIN_HEIGHT_PX {
        return None;
    }
    (!looks_transparent(frame, &view)).then_some(view)
}

/// Outermost columns of the rim's highlight, near the walls' tops, to
/// sub-pixel precision: where its ellipse is widest.
fn rim_sides(frame: &Rgb8, view: &ContainerView) -> Option<(f32, f32)> {
    /// A highlight stands out this much from both sides, grey levels.
    const MIN_RIDGE_GREY: f32 = 15.0;
    /// ... from the pixels this far either side, px.
    const RIDGE_REACH_PX: usize = 2;
    /// Rows searched above the rim's centre row, where its ellipse is
    /// widest, px ...
    const ROWS_ABOVE_PX: f32 = 6.0;
    /// ... and below it, px.
    const ROWS_BELOW_PX: f32 = 7.0;
    /// Columns searched inward from each wall, share of the width ...
    const INWARD_SHARE: f32 = 0.1;
    /// ... and outward, px.
    const OUTWARD_PX: usize = 4;
    /// Columns kept from the image's sides: a ridge's sub-pixel peak reads
    /// one column beyond its reach.
    const EDGE_COLUMNS: usize = RIDGE_REACH_PX + 1;
    let width = view.right_px - view.left_px;
    let rows = (view.rim_row_px - ROWS_ABOVE_PX).max(2.0) as usize
        ..((view.rim_row_px + ROWS_BELOW_PX) as usize).min(frame.height - 2);
    let ridge = |x: usize, y: usize| {
        let here = frame.grey(x, y);
        (here - frame.grey(x - RIDGE_REACH_PX, y)).min(here - frame.grey(x + RIDGE_REACH_PX, y))
    };
    // The strongest ridge of each row within `columns`, outermost over rows.
    let side = |columns: std::ops::Range<usize>, outward: f32| {
        let mut best: Option<f32> = None;
        for y in rows.clone() {
            let peak = columns
                .clone()
                .map(|x| (x, ridge(x, y)))
                .filter(|&(_, r)| r > MIN_RIDGE_GREY)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((x, _)) = peak {
                let at = x as f32 + 0.5 + subpixel(ridge(x - 1, y), ridge(x, y), ridge(x + 1, y));
                if best.is_none_or(|b| (at - b) * outward > 0.0) {
                    best = Some(at);
                }
            }
        }
        best
    };
    let left = view.left_px as usize;
    let right = view.right_px as usize;
    let reach = (INWARD_SHARE * width) as usize;
    let left_side = side(
        left.saturating_sub(OUTWARD_PX).max(EDGE_COLUMNS)..left + reach,
        -1.0,
    )?;
    let right_side = side(
        right.saturating_sub(reach)..(right + OUTWARD_PX).min(frame.width - EDGE_COLUMNS),
        1.0,
    )?;
    Some((left_side, right_side))
}

/// First and last row (continuous) of the longest run of edge rows in the
/// wall's columns that stays in view, allowing gaps of a few rows.
fn wall_extent(
    frame: &Rgb8,
    columns: std::ops::Range<usize>,
    scratch: &mut Scratch,
) -> Option<(f32, f32)> {
    let (w, h) = (frame.width, frame.height);
    scratch.rows.clear();
    scratch.rows.resize(h, false);
    let sum = |x: usize, y: usize| {
        let i = (y * w + x) * 3;
        let p = &frame.pixels[i..i + 3];
        i32::from(p[0]) + i32::from(p[1]) + i32::from(p[2])
    };
    let xs = columns.start.max(1)..columns.end.min(w.saturating_sub(1));
    for y in 0..h {
        scratch.rows[y] = xs
            .clone()
            .any(|x| (sum(x + 1, y) - sum(x - 1, y)).abs() > EDGE_SUM);
    }
    /// Gaps of up to this many rows without an edge do not end a run.
    const GAP_ROWS: usize = 3;
    // A run that leaves the image at the top or the bottom is part of the
    // room (or a stream from above), not a container standing in full view:
    // the longest run of the others counts, so a tiled wall's grout line
    // above the table in the same columns as a short wall (a bowl's, seen
    // from above) does not hide it.
    let in_view = |(first, last): (usize, usize)| {
        first as f32 >= IMAGE_BORDER_PX && last as f32 + 1.0 <= h as f32 - IMAGE_BORDER_PX
    };
    let mut best = (0, 0);
    let mut keep = |run: (usize, usize)| {
        if in_view(run) && run.1 - run.0 > best.1 - best.0 {
            best = run;
        }
    };
    let (mut start, mut last_on, mut gap) = (None, 0, 0);
    for y in 0..h {
        if scratch.rows[y] {
            if start.is_none() {
                start = Some(y);
            }
            last_on = y;
            gap = 0;
        } else if let Some(s) = start {
            gap += 1;
            if gap > GAP_ROWS {
                keep((s, last_on));
                start = None;
            }
        }
    }
    if let Some(s) = start {
        keep((s, last_on));
    }
    (best.1 > best.0 + WALL_MIN_ROWS as usize / 2).then_some((best.0 as f32, best.1 as f32 + 1.0))
}

/// The centre column's grey is the mean of this many columns either side
/// as well: less noise.
const LINE_HALF_COLUMNS: usize = 2;
/// A line is compared with the rows this far above and below it (a line
/// stands out from both, a step from one only).
const LINE_REACH_ROWS: usize = 3;
/// A line stands out this much from both sides, grey levels.
const LINE_MIN_RIDGE_GREY: f32 = 6.0;
/// A faint line, the partner of a line seen: a base's ring before camera
/// 2's dark wood stands out by 4.0-5.9 (tuning seeds 11-53 of the perturbed
/// cup); the wood's grain and the noise there stay under 2.5.
const FAINT_LINE_MIN_RIDGE_GREY: f32 = 3.0;

/// The centre column of a frame as thin bright (`bright`) or dark lines
/// crossing it are measured: [`ellipse_crossings`], [`strongest_dark_line`].
#[derive(Clone, Copy)]
struct CentreColumn<'a, 'p> {
    frame: &'a Rgb8<'p>,
    x0: usize,
    x1: usize,
    bright: bool,
    /// A line stands out at least this much, grey levels.
    min_ridge_grey: f32,
}

impl<'a, 'p> CentreColumn<'a, 'p> {
    fn new(frame: &'a Rgb8<'p>, centre_x: f32, bright: bool) -> CentreColumn<'a, 'p> {
        let xc = centre_x as usize;
        CentreColumn {
            frame,
            x0: xc.saturating_sub(LINE_HALF_COLUMNS),
            x1: (xc + LINE_HALF_COLUMNS).min(frame.width - 1),
            bright,
            min_ridge_grey: LINE_MIN_RIDGE_GREY,
        }
    }

    /// The same column, taking lines down to [`FAINT_LINE_MIN_RIDGE_GREY`].
    fn faint(self) -> CentreColumn<'a, 'p> {
        CentreColumn {
            min_ridge_grey: FAINT_LINE_MIN_RIDGE_GREY,
            ..self
        }
    }

    fn profile(&self, y: usize) -> f32 {
        (self.x0..=self.x1)
            .map(|x| self.frame.grey(x, y))
            .sum::<f32>()
            / (self.x1 - self.x0 + 1) as f32
    }

    /// How far row `y` stands out from both sides: a line does, a step (the
    /// table's edge against the wall behind) only from one.
    fn ridge(&self, y: usize) -> f32 {
        let sign = if self.bright { 1.0 } else { -1.0 };
        let (above, here, below) = (
            self.profile(y - LINE_REACH_ROWS),
            self.profile(y),
            self.profile(y + LINE_REACH_ROWS),
        );
        (sign * (here - above)).min(sign * (here - below))
    }

    /// The rows searched between `from` and `to`: a peak's neighbours are
    /// ridges too, so rows a reach and one more away must be in the image.
    fn rows(&self, from: f32, to: f32) -> (usize, usize) {
        let y0 = (from.max((LINE_REACH_ROWS + 1) as f32)) as usize;
        let y1 = (to.max(0.0) as usize).min(self.frame.height.saturating_sub(LINE_REACH_ROWS + 2));
        (y0, y1)
    }

    /// The strongest ridge of rows `y0..y1` that is a local peak, at least
    /// `apart` rows from `skip` when given.
    fn peak(&self, (y0, y1): (usize, usize), skip: Option<(usize, usize)>) -> Option<usize> {
        (y0..y1)
            .filter(|&y| skip.is_none_or(|(s, apart)| y.abs_diff(s) >= apart))
            .filter_map(|y| self.line(y).map(|r| (y, r)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(y, _)| y)
    }

    /// Row `y`'s ridge when a line crosses there: a local peak over the
    /// column's least ridge. `y` must lie in [`Self::rows`].
    fn line(&self, y: usize) -> Option<f32> {
        let r = self.ridge(y);
        (r > self.min_ridge_grey && r >= self.ridge(y - 1) && r >= self.ridge(y + 1)).then_some(r)
    }

    /// The `count` strongest local-peak ridges of rows `y0..y1`, strongest
    /// first.
    fn peaks(&self, (y0, y1): (usize, usize), count: usize) -> Vec<(usize, f32)> {
        let mut found: Vec<(usize, f32)> = (y0..y1)
            .filter_map(|y| self.line(y).map(|r| (y, r)))
            .collect();
        found.sort_by(|a, b| b.1.total_cmp(&a.1));
        found.truncate(count);
        found
    }

    /// Row `y`'s line to sub-pixel precision.
    fn at(&self, y: usize) -> f32 {
        y as f32 + 0.5 + subpixel(self.ridge(y - 1), self.ridge(y), self.ridge(y + 1))
    }
}

/// An ellipse's two crossings of the centre column lie at least this many
/// rows apart (one line is one crossing).
const CROSSINGS_MIN_APART_ROWS: usize = 4;

/// Rows where a thin bright (`bright`) or dark line crosses the centre
/// column twice between rows `from` and `to`: the two strongest ridges at
/// least a few rows apart, top first, to sub-pixel precision.
fn ellipse_crossings(
    frame: &Rgb8,
    centre_x: f32,
    from: f32,
    to: f32,
    bright: bool,
) -> Option<(f32, f32)> {
    strongest_crossings(&CentreColumn::new(frame, centre_x, bright), from, to)
}

/// [`ellipse_crossings`] on a column already made.
fn strongest_crossings(column: &CentreColumn, from: f32, to: f32) -> Option<(f32, f32)> {
    /// Fewer rows than this to search hold no two crossings.
    const MIN_SPAN_ROWS: usize = 6;
    let rows = column.rows(from, to);
    if rows.1 <= rows.0 + MIN_SPAN_ROWS {
        return None;
    }
    let first = column.peak(rows, None)?;
    let second = column.peak(rows, Some((first, CROSSINGS_MIN_APART_ROWS)))?;
    Some((column.at(first.min(second)), column.at(first.max(second))))
}

/// The base's two crossings of the centre column: the strongest pair of
/// dark lines there ([`ellipse_crossings`]), unless the ring does not go on
/// around the base and another pair's does. A measuring cup's graduations
/// face the camera: their marks cross the centre column as darker lines
/// than the base's ring seen through the glass, but end within a few mm of
/// it, where the ring runs on ([`ring_goes_on`]). A pair whose ring shows
/// its back and front off the centre is taken before one that shows its
/// front only; when no pair's ring is seen at all, the strongest pair
/// stands, as before.
fn base_crossings(
    frame: &Rgb8,
    centre_x: f32,
    half_width_px: f32,
    from: f32,
    to: f32,
) -> Option<(f32, f32)> {
    /// The strongest lines tried in pairs.
    const CANDIDATES: usize = 6;
    let column = CentreColumn::new(frame, centre_x, false);
    let strongest = strongest_crossings(&column, from, to)?;
    let lines = column.peaks(column.rows(from, to), CANDIDATES);
    let mut pairs: Vec<((usize, f32), (usize, f32))> = lines
        .iter()
        .enumerate()
        .flat_map(|(k, &a)| lines[k + 1..].iter().map(move |&b| (a, b)))
        .filter(|(a, b)| a.0.abs_diff(b.0) >= CROSSINGS_MIN_APART_ROWS)
        .collect();
    pairs.sort_by(|p, q| (q.0 .1 + q.1 .1).total_cmp(&(p.0 .1 + p.1 .1)));
    let pairs: Vec<(f32, f32)> = pairs
        .into_iter()
        .map(|(a, b)| (column.at(a.0.min(b.0)), column.at(a.0.max(b.0))))
        .collect();
    for seen in [RingSeen::BackAndFront, RingSeen::Front] {
        let goes_on = |pair: (f32, f32)| ring_goes_on(frame, centre_x, half_width_px, pair, seen);
        if goes_on(strongest) {
            return Some(strongest);
        }
        if let Some(&pair) = pairs.iter().find(|&&pair| goes_on(pair)) {
            return Some(pair);
        }
    }
    Some(strongest)
}

/// What of a base's ring must show off the centre column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RingSeen {
    BackAndFront,
    /// The front only: it is seen against the table in front, while the
    /// back is seen through the glass, often too faintly (camera 2's dark
    /// table).
    Front,
}

/// Whether the ellipse through the centre column's crossings `back` and
/// `front` goes on half way out to the walls, on both sides: its front
/// there a dark line under its centre row (and with `BackAndFront` its
/// back one as far above it), no farther from it than at the centre (an
/// ellipse narrows toward its ends; by how much depends on how wide the
/// base is against the walls' span, which a tapered glass makes narrower),
/// as far on one side as on the other.
fn ring_goes_on(
    frame: &Rgb8,
    centre_x: f32,
    half_width_px: f32,
    (back, front): (f32, f32),
    seen: RingSeen,
) -> bool {
    /// Half way to the walls: inside a tapered glass's base, clear of a
    /// graduation mark's end.
    const OUT_SHARE: f32 = 0.5;
    /// There the ring stands at least this share of its centre height from
    /// its centre row: half way out on a base as narrow as 0.6 of the
    /// walls' span.
    const MIN_HEIGHT_SHARE: f32 = 0.55;
    /// Distances from the centre row agree within this, px: a line's back
    /// and front on one side, and the two sides.
    const AGREE_PX: f32 = 3.0;
    /// Rows searched past the centre's crossings, px.
    const SLACK_PX: f32 = 2.0;
    let row = 0.5 * (back + front);
    let half_minor = 0.5 * (front - back);
    let dx = OUT_SHARE * half_width_px;
    let near = MIN_HEIGHT_SHARE * half_minor..=half_minor + SLACK_PX;
    // The ring's distances from the centre row on one side's column.
    let distances = |x: f32| -> Vec<f32> {
        let column = CentreColumn::new(frame, x, false);
        let (y0, y1) = column.rows(back - SLACK_PX, front + SLACK_PX + 1.0);
        let lines: Vec<f32> = (y0..y1)
            .filter(|&y| column.line(y).is_some())
            .map(|y| column.at(y))
            .collect();
        let fronts = lines.iter().map(|&y| y - row).filter(|d| near.contains(d));
        match seen {
            RingSeen::Front => fronts.collect(),
            RingSeen::BackAndFront => fronts
                .filter(|&d| {
                    lines
                        .iter()
                        .any(|&y| near.contains(&(row - y)) && (row - y - d).abs() <= AGREE_PX)
                })
                .collect(),
        }
    };
    let (left, right) = (distances(centre_x - dx), distances(centre_x + dx));
    left.iter()
        .any(|a| right.iter().any(|b| (a - b).abs() <= AGREE_PX))
}

/// The base's half minor axis over the rim's, at most: camera 2 (22 cm up,
/// 40 cm away) sees the cup's base about 1.7 times as round.
const BASE_MAX_TO_RIM: f32 = 2.2;

/// The base's crossings of the centre column when only one of them is a
/// line, the strongest dark line between `from` and `to`:
/// - its partner too faint for a line (the ring's front before camera 2's
///   dark wood): the strongest faint line at least a few rows from it,
///   when their ellipse lies above where the walls end (the glass's bottom
///   is below the inner base);
/// - else its partner not seen at all (the back, seen through the glass
///   against a dark table): a cylinder's walls end at the base ellipse's
///   widest row (`walls.bottom_px`), so the partner lies as far on the
///   other side.
///
/// `None` unless the ellipse is as round as a base under that rim can be
/// ([`round_as_a_base`]); with a faint partner, a base
/// [`Walls::narrowing`] times as wide as the rim (its walls curve in: a
/// bowl's) is as round with a half minor axis that many times smaller.
fn base_from_one_line(
    frame: &Rgb8,
    centre_x: f32,
    (from, to): (f32, f32),
    walls: &Walls,
    rim_half_minor_px: f32,
) -> Option<(f32, f32)> {
    /// The ellipse's widest row may lie this far under the walls' end, px
    /// (the walls' end is found to a pixel or two) ...
    const BELOW_WALLS_END_PX: f32 = 2.0;
    // ... and down to the lower of the two lines' ends: the walls' end is
    // their mean, and a bowl's curved wall fades out toward its base, one
    // side sooner.
    let below_walls_end_px = BELOW_WALLS_END_PX + 0.5 * walls.bottoms_apart_px;
    let walls_end_px = walls.bottom_px;
    let narrowing = walls.narrowing();
    let column = CentreColumn::new(frame, centre_x, false);
    let rows = column.rows(from, to);
    if rows.1 <= rows.0 + 1 {
        return None;
    }
    let seen = column.peak(rows, None)?;
    let with_faint_partner = column
        .faint()
        .peak(rows, Some((seen, CROSSINGS_MIN_APART_ROWS)))
        .map(|partner| (column.at(seen.min(partner)), column.at(seen.max(partner))))
        .filter(|&(back, front)| {
            let half_minor = 0.5 * (front - back);
            round_as_a_base(half_minor / narrowing, rim_half_minor_px)
                && back + half_minor <= walls_end_px + below_walls_end_px
        });
    with_faint_partner.or_else(|| {
        let half_minor = (walls_end_px - column.at(seen)).abs();
        round_as_a_base(half_minor, rim_half_minor_px)
            .then_some((walls_end_px - half_minor, walls_end_px + half_minor))
    })
}

/// A base ellipse of `half_minor_px` under a rim of `rim_half_minor_px`
/// is as round as a base can be: flatter than the rim's is not, and more
/// than `BASE_MAX_TO_RIM` times as round is a line of the table.
fn round_as_a_base(half_minor_px: f32, rim_half_minor_px: f32) -> bool {
    (rim_half_minor_px..=BASE_MAX_TO_RIM * rim_half_minor_px).contains(&half_minor_px)
}

/// The base's crossings of the centre column when its back is hidden: a
/// wide, shallow container (a bowl) seen from a little above shows the
/// back of its base's ring just under the rim's front, where the rim's
/// highlight covers it. Then only the ring's front is seen, the one dark
/// line from below the rim's front to `to`; its back is taken at the rim's
/// front (the highlight is about 3 px wide, so it is off by less than 2 px,
/// and the base's row by half that). `None` when no such line is seen.
fn base_behind_rim(
    frame: &Rgb8,
    centre_x: f32,
    rim_front_px: f32,
    walls_end_px: f32,
    to: f32,
) -> Option<(f32, f32)> {
    /// The front crossing lies at least this far under the rim's front, px:
    /// a base that is seen at all is a ring, not a line.
    const MIN_BELOW_RIM_PX: f32 = 8.0;
    /// The hidden back lies within this of the rim's front, px: the dark
    /// line must not show just under the highlight (then it is not hidden,
    /// and the two-crossing search did not find the base for another reason).
    const HIDDEN_WITHIN_PX: f32 = 4.0;
    let crossings = ellipse_crossings(frame, centre_x, rim_front_px - HIDDEN_WITHIN_PX, to, false);
    if crossings.is_some() {
        // Two lines after all, one just at the rim: not a hidden back.
        return None;
    }
    /// Walls seen this far below the line, px, reach past it.
    const WALLS_PAST_PX: f32 = 2.0;
    let front = strongest_dark_line(frame, centre_x, rim_front_px + MIN_BELOW_RIM_PX, to)?;
    // The walls end at the base ellipse's widest row, above its front: a
    // line above the walls' end is no front (a cup's base whose back was
    // too faint to see, seen through the glass against a dark table).
    if walls_end_px > front + WALLS_PAST_PX {
        return None;
    }
    Some((rim_front_px, front))
}

/// Row (continuous) of the strongest thin dark line crossing the centre
/// column between rows `from` and `to`, as [`ellipse_crossings`] measures
/// a line, or `None`.
fn strongest_dark_line(frame: &Rgb8, centre_x: f32, from: f32, to: f32) -> Option<f32> {
    let column = CentreColumn::new(frame, centre_x, false);
    let rows = column.rows(from, to);
    if rows.1 <= rows.0 + 1 {
        return None;
    }
    column.peak(rows, None).map(|y| column.at(y))
}

/// Peak offset of a parabola through three samples, in (-0.5, 0.5).
fn subpixel(before: f32, at: f32, after: f32) -> f32 {
    let denom = before - 2.0 * at + after;
    if denom.abs() < 1e-6 {
        0.0
    } else {
        (0.5 * (before - after) / denom).clamp(-0.5, 0.5)
    }
}

/// A glass shows the background through it: its inside looks like the
/// table and wall beside it. An opaque body does not.
///
/// Rows are taken from the rim's back down to the base's back: through a
/// wide bowl seen from above, the inside of the rim's ellipse is all the
/// camera sees of what is behind; rows on the rim's near highlight are
/// skipped.
fn looks_transparent(frame: &Rgb8, view: &ContainerView) -> bool {
    /// Rows start and end this far inside the rim's and the base's backs,
    /// px: clear of their highlight and ring.
    const INSIDE_ROWS_PX: f32 = 3.0;
    /// The inside is the middle of the silhouette, its half width over this
    /// either side of the centre: clear of the walls' refraction.
    const INSIDE_HALF_WIDTH_DIVISOR: f32 = 3.0;
    /// The outside starts this far from each wall, px ...
    const OUTSIDE_NEAR_PX: usize = 6;
    /// ... and ends this far.
    const OUTSIDE_FAR_PX: usize = 16;
    /// Every other row: enough for a mean.
    const ROW_STEP: usize = 2;
    /// Rows within this of the rim's front show its near highlight, px.
    const RIM_FRONT_PX: f32 = 3.0;
    /// An outside this dark gives no ratio, grey levels.
    const OUTSIDE_MIN_GREY: f32 = 1.0;
    /// A glass's inside differs from its outside by at most this share on
    /// average (refraction shifts the background, the glass tints it); an
    /// opaque body's differs by more.
    const MAX_DIFFERENCE_SHARE: f32 = 0.25;
    let rim_front = view.rim_row_px + view.rim_half_minor_px;
    let y0 = (view.rim_row_px - view.rim_half_minor_px + INSIDE_ROWS_PX).max(0.0) as usize;
    let y1 = (view.bottom_row_px - view.bottom_half_minor_px - INSIDE_ROWS_PX).max(0.0) as usize;
    let xc = view.centre_px();
    let a = view.half_width_px();
    let inner = (
        (xc - a / INSIDE_HALF_WIDTH_DIVISOR) as usize,
        (xc + a / INSIDE_HALF_WIDTH_DIVISOR) as usize,
    );
    let left_out = (view.left_px as usize).saturating_sub(OUTSIDE_FAR_PX)
        ..(view.left_px as usize).saturating_sub(OUTSIDE_NEAR_PX);
    let right_out = (view.right_px as usize + OUTSIDE_NEAR_PX).min(frame.width - 1)
        ..(view.right_px as usize + OUTSIDE_FAR_PX).min(frame.width - 1);
    let (mut diff, mut rows) = (0.0, 0);
    for y in (y0..y1.min(frame.height))
        .step_by(ROW_STEP)
        .filter(|&y| (y as f32 + 0.5 - rim_front).abs() > RIM_FRONT_PX)
    {
        let mean = |xs: std::ops::Range<usize>| {
            let n = xs.len().max(1) as f32;
            xs.map(|x| frame.grey(x, y)).sum::<f32>() / n
        };
        let inside = mean(inner.0..inner.1);
        let outside = 0.5 * (mean(left_out.clone()) + mean(right_out.clone()));
        if outside > OUTSIDE_MIN_GREY {
            diff += (inside - outside).abs() / outside;
            rows += 1;
        }
    }
    rows > 0 && diff / rows as f32 <= MAX_DIFFERENCE_SHARE
}
