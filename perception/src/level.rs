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
//! and a later frame, the room's light with it, and the arm's shadow
//! darkens part of the table: every frame is compared with the reference
//! scaled by the gain measured on the background beside the container,
//! row by row (`exposure.rs`), where nothing is ever poured.
//!
//! [`measure_levels`] runs in steps, one function each, top to bottom:
//! the exposure gain (`exposure.rs`), the `Window` searched, the
//! statistics of each of its rows (`measure_row`), the threshold of a
//! changed row from the noise above the rim (`changed_row_threshold`), the
//! top of the contents (`contents_top`), the back edge there (`back_edge`),
//! the block of foam below it (`foam_block`), what the rows show
//! (`what_is_seen`) and the levels of that (`levels_of`). How `confidence`
//! is built is in `confidence.rs`.
//!
//! Units: `_SUM` is a change summed over the three colour channels, grey
//! levels (0-765); `_GREY` a grey level (0-255); `_ROWS` a count of image
//! rows, `_PX` a distance in pixels; `_RATIO` a frame's brightness over the
//! reference's; `_SHARE` a fraction of what its line names. No real camera
//! frame has been measured yet: unless its line says otherwise, a value was
//! set against the renders of `tests/tests/perception_on_renders.rs` (three
//! cameras under perturbation, cola with and without foam, beer, MTN DEW,
//! water, the cup and the bowl, the stream in front).

use crate::confidence;
use crate::container::Intrinsics;
use crate::exposure::exposure_ratio;
use crate::{ContainerView, Rgb8};
use std::ops::Range;

/// Scale of a clear change: the 70th percentile over the centre band of
/// the summed absolute RGB difference (sensor noise of 2 grey levels gives
/// about 7-10).
pub(crate) const CLEAR_CHANGE_SUM: f32 = 16.0;
/// A row changed when that percentile exceeds this, or the frame's noise
/// floor plus `NOISE_MARGIN_SUM`: water on a plain table changes a row by
/// little more than the noise (its surface reflects a wall of much the same
/// colour), and four changed rows of six are needed to start the contents.
const CHANGED_ROW_MIN_SUM: f32 = 10.0;
/// A row changed when it stands this far above the frame's noise floor
/// (and above `CHANGED_ROW_MIN_SUM`).
const NOISE_MARGIN_SUM: f32 = 3.0;
/// The noise floor believed at most: sensor noise of 3 grey levels gives
/// about 12; more is something in the rows above the rim (the can held
/// over the container), not noise.
const NOISE_FLOOR_MAX_SUM: f32 = 16.0;
/// Changed rows in a row at the window's top that make an occluder coming
/// down from above (the can): the contents never start there.
const OCCLUDER_ROWS: usize = 3;
/// A pixel's channels saturate at the top of their 8 bits: the reference
/// scaled up by the exposure gain cannot show more.
const SATURATED_GREY: f32 = 255.0;

// The window searched.

/// Rows searched above the rim's back, px: a surface at the rim has its back
/// edge there, and its ramp's tail (or a head) above it.
const ABOVE_RIM_PX: f32 = 3.0;
/// Rows searched below the base's front, px: the plateau under a low level
/// reaches past it.
const BELOW_BASE_PX: f32 = 2.0;
/// A window of no more rows than this has no level to find (a container
/// too small or too far for the camera).
const MIN_WINDOW_ROWS: usize = 4;
/// Half width of the centre band, share of the silhouette's half width:
/// clear of the walls' refraction and highlights.
const BAND_HALF_WIDTH_SHARE: f32 = 0.45;
/// The contents' first row is looked for down to this far above the base's
/// front, px: a block of changed rows needs rows below its first.
const TOP_SEARCH_ABOVE_BASE_PX: f32 = 2.0;

// One row's statistics.

/// Percentile of a row's changes that measures it: a clear drink shows as
/// a refracted (shifted) background that differs at most, not all, pixels
/// of a row, while the stream covers too few of them to matter.
const CHANGE_PERCENTILE: f32 = 0.7;
/// A row whose median change exceeds `STRONG_CHANGE_SUM` changed at most of
/// its pixels (a dark drink, foam): the median measures it.
const STRONG_CHANGE_PERCENTILE: f32 = 0.5;
/// A strong change: four clear ones.
const STRONG_CHANGE_SUM: f32 = 4.0 * CLEAR_CHANGE_SUM;
/// Foam is opaque: it changes a row by more than a clear change.
const FOAM_MIN_CHANGE_SUM: f32 = 2.0 * CLEAR_CHANGE_SUM;
/// Foam is white or cream (a chroma of at most about 0.45); a tinted drink
/// seen through the wall (beer, MTN DEW) is far more saturated (0.8-1.1),
/// and a clear one keeps the colour of what is behind it: camera 2's wood
/// (0.6), which Sprite brightens by about 1.2 (it was taken for foam at 0.7).
const FOAM_CHROMA_MAX: f32 = 0.5;
/// Foam in the arm's shadow before a coloured background (camera 2's
/// wooden table) may be as dark as the table or darker, but it is still
/// cream or grey (chroma under `FOAM_CHROMA_MAX`: a beer head reads
/// 0.10-0.18, a coke head 0.41, the wood 0.6, a tinted drink before it
/// 1.0, coke itself 1.2) and took at least this much colour out of what
/// was behind it (the table's shadow takes none, a clear or tinted drink
/// adds some; a coke head before the wood takes 0.22) ...
const FOAM_LOST_CHROMA: f32 = 0.15;
/// ... and it is brighter than this over what was behind it: a full shadow
/// leaves 0.3-0.7 of the light, and foam is 1.4-2.1 times as bright as the
/// wood when lit (camera 2's tuning seed 18: a coke head in the shadow at
/// 0.78-0.96); coke before the wood reads 0.16-0.4.
const SHADED_FOAM_MIN_RATIO: f32 = 0.35;
/// Foam brightens what was behind it by more than this; a clear drink
/// brightens a dark table by its tint, by about 1.1.
const FOAM_BRIGHTER_RATIO: f32 = 1.2;
/// Or it is about as bright as what was behind it (above this: a cream
/// head before camera 3's white wall reads 0.89-0.98, and at 0.9 half its
/// rows failed, tuning seed 21) ...
const FOAM_AS_BRIGHT_RATIO: f32 = 0.85;
/// ... with its own colour: a chroma this much above the reference's
/// (cream before a white wall).
const FOAM_OWN_CHROMA: f32 = 0.1;

// The arm's shadow.

/// A piece of a row whose brightness over the reference's lies within this
/// may be in the arm's shadow. The lamp gives 0.3-0.7 of the light at the
/// container (the camera files' `[lamp] share`), so a full shadow leaves
/// 0.3-0.7 (0.25 leaves room for a darker table); a dark drink as dark
/// (coke reads 0.3-0.5 against the table) is told apart by its colour
/// (it browns the table by +0.3 in chroma), and the top is a clear step
/// past the exposure's drift.
const SHADOW_RATIO: Range<f32> = 0.25..0.97;
/// ... when its chroma changed by no more than this (a soda's tint or a
/// dark drink's brown changes it more).
const SHADOW_CHROMA_MAX: f32 = 0.06;
/// A piece from `SHADOW_RATIO`'s top to this is lit (the exposure's drift):
/// it keeps the frame's gain.
const SHADOW_LIT_RATIO: f32 = 1.03;
/// The arm mirrored in the glass's back wall brightens what is behind it
/// by up to this, in its colour.
const REFLECTION_MAX_RATIO: f32 = 1.12;
/// The band is cut in this many pieces, each with its own factor ...
const SHADOW_PIECES: usize = 5;
/// ... of at least this many pixels (a narrower band: no shadow taken out).
const SHADOW_PIECE_MIN_PX: usize = 6;
/// A piece with fewer columns clear of the stream than this is hidden by
/// it: it takes its neighbours' light.
const SHADOW_PIECE_SEEN_MIN_PX: usize = 3;

/// A block of at least this many faintly changed rows over a head is light
/// on the background, not contents (`below_faint_light`).
const FAINT_OVER_HEAD_MIN_ROWS: usize = 8;

// The stream across the band.

/// A column of a row above the rim is crossed by the stream when it changed
/// by more than this, summed RGB ...
const STREAM_CHANGE_SUM: f32 = CLEAR_CHANGE_SUM;
/// ... and more than this many times the row's median change.
const STREAM_OVER_MEDIAN: f32 = 3.0;
/// The stream's columns are widened by this on each side (it leans a
/// little in the image off the optical axis).
const STREAM_MARGIN_PX: usize = 2;
/// A run of crossed columns wider than this is no stream (a can's mouth
/// lets out one 4-8 px wide at the rim).
const STREAM_MAX_WIDTH_PX: usize = 12;

// The noise floor above the rim.

/// Rows of the noise floor end this far above the rim's back, px: clear
/// of the rim's highlight and a head above it.
const NOISE_GAP_ABOVE_RIM_PX: f32 = 4.0;
/// Rows the noise floor is the median of.
const NOISE_ROWS: usize = 20;

// The contents' top: the topmost block of changed rows.

/// A block is this many rows (off the rim's highlight) ...
const BLOCK_ROWS: usize = 6;
/// ... of which at least this many changed ...
const BLOCK_CHANGED_ROWS: usize = 4;
/// ... and its first this many all changed (one changed row is noise).
const BLOCK_LEADING_ROWS: usize = 2;
/// Rows whose centre lies within this of the rim's front, rows, show the
/// rim's highlight rather than what is behind it.
const RIM_HIGHLIGHT_HALF_ROWS: f32 = 1.5;

// The back edge of the topmost surface.

/// A row above the changed ones is the ramp's tail when it changed this
/// much more than the noise floor above it.
const TAIL_ABOVE_FLOOR_SUM: f32 = 4.0;
/// The noise floor above the changed rows ends this many rows above the
/// contents' top: clear of the ramp's faint first rows.
const FLOOR_GAP_ROWS: usize = 3;
/// Once a tail has been followed up, the floor is taken again, ending this
/// many rows above the tail's first row.
const FLOOR_GAP_ABOVE_TAIL_ROWS: usize = 2;
/// A noise floor needs this many rows; with fewer, `DEFAULT_FLOOR_SUM`.
const FLOOR_MIN_ROWS: usize = 3;
/// Noise floor taken when too few rows lie above the changed ones (a
/// surface near the rim).
const DEFAULT_FLOOR_SUM: f32 = 5.0;
/// Rows below the contents' top whose median is the plateau: the change
/// under the surface, past the ramp.
const PLATEAU_ROWS: usize = 12;
/// The ramp's rows reach this share of the way up to the plateau.
const RAMP_END_SHARE: f32 = 0.5;
/// The ramp's straight part starts at twice the tail's height above the
/// floor: well above the noise.
const FIT_LOW_ABOVE_FLOOR_SUM: f32 = 2.0 * TAIL_ABOVE_FLOOR_SUM;
/// ... and ends this share of the way up to the plateau: below its bend.
const FIT_HIGH_SHARE: f32 = 0.6;
/// A ramp is at most this many rows: no more are fitted, and the edge is
/// put no further above the first changed row.
const RAMP_MAX_ROWS: f32 = 24.0;
/// Fewer fitted rows than this make no line.
const FIT_MIN_ROWS: f32 = 4.0;
/// Rows so bunched that `n * syy - sy^2` is below this make no line.
const FIT_MIN_SPREAD: f32 = 1e-3;
/// A ramp climbs across its fitted rows by at least this share of the
/// span it was fitted in (low to high).
const RAMP_MIN_CLIMB_SHARE: f32 = 0.5;
/// The row above a sharp edge is crossed by it when it changed by more than
/// this share of the step ...
const PARTIAL_ROW_MIN_SHARE: f32 = 0.05;
/// ... and the first changed row by at least this share more than it.
const PARTIAL_STEP_MIN_SHARE: f32 = 0.1;
/// A sharp edge interpolated into the row above lies at most this many
/// rows above the first changed row's top.
const SHARP_EDGE_MAX_ABOVE_ROWS: f32 = 1.5;

// The foam block below the top.

/// The foam's first row is looked for among this many rows from the top
/// (the first rows may be the ramp at the foam's edge) ...
const FOAM_START_ROWS: usize = 5;
/// ... not counting rows of the arm's shadow over the table behind the
/// glass, their light under this (0.77-0.87 above a head, camera 2, tuning
/// seed 128: they started the contents a few rows above it); a liquid's
/// back edge ramping in is at times taken for a shadow of 0.96-0.98.
const SHADOW_OVER_BACKGROUND_LIGHT: f32 = 0.9;
/// Thin lines in the reference (the rim's highlight) break the foam's
/// rows for a row or two: gaps up to this are bridged.
const FOAM_GAP_ROWS: usize = 3;
/// The foam's own grey level is the median of up to this many foam rows ...
const FOAM_GREY_ROWS: usize = 8;
/// ... among this many from its first.
const FOAM_GREY_SPAN_ROWS: usize = 12;
/// A row of a block of foam has at least this fraction of the grey level
/// of the block's first rows.
const FOAM_SAME_GREY: f32 = 0.8;

// What the rows show.

/// A block of foam has at least this many rows (one row is the edge's).
const FOAM_MIN_ROWS: usize = 2;
/// Foam seen from above covers its surface's whole ellipse: a block
/// shorter than this many half minor axes (the full ellipse is 2) is thin,
/// half-transparent foam on the surface.
const THICK_FOAM_MIN_HALF_MINORS: f32 = 1.6;
/// A dark drink is told by the brightness ratio this many rows under the
/// contents' top, past the edge's own rows ...
const DARK_PROBE_ROWS: usize = 3;
/// ... below this: it darkens what is behind it (cola), where a clear or
/// tinted one passes most of its light.
const DARK_MAX_RATIO: f32 = 0.6;
/// The light the contents are seen in is the light this many rows above
/// their top (clear of the edge's own rows).
const LIGHT_PROBE_ABOVE_ROWS: usize = 2;
/// A dark drink's step (its front edge) rises over at most this many rows;
/// its back edge ramps over more.
const STEP_MAX_RAMP_ROWS: usize = 2;

// The liquid's front edge under foam.

/// Rows below the foam's end where the liquid's own brightness is read:
/// past the rows where the foam thins out.
const LIQUID_ROWS: Range<usize> = 4..16;
/// Fewer liquid rows than this (foam ends near the base): no edge to follow.
const LIQUID_MIN_ROWS: usize = 4;
/// The foam's brightness is the median of its last this many rows.
const FOAM_LAST_ROWS: usize = 16;
/// A step from foam to liquid smaller than this in brightness ratio has no
/// shape to follow (a clear drink's bright surface seen as foam).
const LIQUID_MIN_STEP_RATIO: f32 = 0.5;
/// The edge is where the picture has gone this share of the way from the
/// foam's brightness to the liquid's.
const LIQUID_REACHED_SHARE: f32 = 0.9;
/// The search for it starts this many rows above the foam's end (the
/// block's last rows may be thinning foam already).
const LIQUID_SEARCH_ABOVE_ROWS: usize = 2;
/// A row that reached the liquid's brightness is a mark in front of the
/// foam when foam shows again within this many rows below it (the
/// measuring cup's graduations are 1-2 rows thick).
const FOAM_RESUME_ROWS: usize = 3;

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

/// Buffers reused from frame to frame.
#[derive(Debug, Default)]
pub struct Scratch {
    /// Background brightness ratios, for the frame's one gain.
    gain: Vec<f32>,
    band: BandBuffers,
    rows: Rows,
}

/// Per pixel of one row of the centre band.
#[derive(Debug, Default)]
struct BandBuffers {
    change: Vec<f32>,
    ratio: Vec<f32>,
    chroma_gain: Vec<f32>,
    /// Any other per-pixel (or per-row) values a median is taken of.
    values: Vec<f32>,
    /// Per column of the band: the stream falls through it.
    stream: Vec<bool>,
    /// Per column of the band: rows above the rim the stream crossed it in.
    stream_rows: Vec<u16>,
}

/// What one row of the centre band shows against the reference.
#[derive(Debug, Clone, Copy)]
struct Row {
    /// How much it changed, summed RGB.
    change: f32,
    /// Its grey over the reference's (median).
    ratio: f32,
    /// It looks like foam.
    foam: bool,
    /// It looks like foam by its grey alone: it took the colour out of a
    /// coloured background. Foam in a shadow is that, however dark (down to
    /// `SHADED_FOAM_MIN_RATIO`).
    grey_foam: bool,
    /// Its grey level (median).
    grey: f32,
    /// The light on it over the frame's (the arm's shadow's mean factor
    /// where a shadow explained the row, else 1).
    light: f32,
    /// Its chroma less the reference's (median): light keeps the colour of
    /// what it falls on, a tinted drink changes it.
    chroma_gain: f32,
}

impl Row {
    /// A row outside the window: nothing changed.
    const UNCHANGED: Row = Row {
        change: 0.0,
        ratio: 1.0,
        foam: false,
        grey_foam: false,
        grey: 0.0,
        light: 1.0,
        chroma_gain: 0.0,
    };
}

/// Every row's statistics, indexed by image row.
#[derive(Debug, Default)]
struct Rows {
    change: Vec<f32>,
    ratio: Vec<f32>,
    foam: Vec<bool>,
    grey_foam: Vec<bool>,
    grey: Vec<f32>,
    light: Vec<f32>,
    chroma_gain: Vec<f32>,
}

impl Rows {
    fn clear(&mut self) {
        self.change.clear();
        self.ratio.clear();
        self.foam.clear();
        self.grey_foam.clear();
        self.grey.clear();
        self.light.clear();
        self.chroma_gain.clear();
    }

    fn push(&mut self, row: Row) {
        self.change.push(row.change);
        self.ratio.push(row.ratio);
        self.foam.push(row.foam);
        self.grey_foam.push(row.grey_foam);
        self.grey.push(row.grey);
        self.light.push(row.light);
        self.chroma_gain.push(row.chroma_gain);
    }

    /// The brightness ratio of row `y`, 1 (no change) outside the image.
    fn ratio_at(&self, y: usize) -> f32 {
        self.ratio.get(y).copied().unwrap_or(1.0)
    }

    /// The light on row `y` over the frame's, 1 outside the image.
    fn light_at(&self, y: usize) -> f32 {
        self.light.get(y).copied().unwrap_or(1.0)
    }
}

/// Where the levels are searched.
#[derive(Debug, Clone)]
struct Window {
    /// First and last row: from just above the rim's back to just below
    /// the base's front.
    y_top: usize,
    y_bottom: usize,
    /// The contents' top is looked for above this row.
    top_search_end: usize,
    /// The centre band's columns, clear of the walls; the median ignores
    /// the stream.
    band: Range<usize>,
}

impl Window {
    /// The window of `view` in a `frame`, or `None` when too few rows.
    fn of(view: &ContainerView, frame: &Rgb8) -> Option<Window> {
        let y_top = (view.rim_row_px - view.rim_half_minor_px - ABOVE_RIM_PX).max(1.0) as usize;
        let y_bottom = ((view.bottom_row_px + view.bottom_half_minor_px + BELOW_BASE_PX) as usize)
            .min(frame.height - 1);
        if y_bottom <= y_top + MIN_WINDOW_ROWS {
            return None;
        }
        let xc = view.centre_px();
        let a = view.half_width_px();
        let x0 = (xc - BAND_HALF_WIDTH_SHARE * a).max(0.0) as usize;
        let x1 = ((xc + BAND_HALF_WIDTH_SHARE * a) as usize).min(frame.width - 1);
        let top_search_end = ((view.bottom_row_px + view.bottom_half_minor_px
            - TOP_SEARCH_ABOVE_BASE_PX) as usize)
            .clamp(y_top, y_bottom);
        Some(Window {
            y_top,
            y_bottom,
            top_search_end,
            band: x0..x1,
        })
    }

    fn contains(&self, y: usize) -> bool {
        (self.y_top..=self.y_bottom).contains(&y)
    }
}

/// The near half of the rim's highlight: its rows show the highlight, in
/// front of whatever is behind.
#[derive(Debug, Clone, Copy)]
struct RimHighlight {
    front_px: f32,
}

impl RimHighlight {
    fn of(view: &ContainerView) -> RimHighlight {
        RimHighlight {
            front_px: view.rim_row_px + view.rim_half_minor_px,
        }
    }

    /// Row `y` (centre at `y + 0.5`) shows the highlight.
    fn covers(self, y: usize) -> bool {
        (y as f32 + 0.5 - self.front_px).abs() <= RIM_HIGHLIGHT_HALF_ROWS
    }
}

/// The back edge of the topmost surface.
#[derive(Debug, Clone, Copy)]
struct BackEdge {
    /// Continuous row, px.
    row_px: f32,
    /// The contrast there, 0..1 ([`confidence::edge_contrast`]).
    contrast: f32,
    /// Rows from the first faint change to half way up the plateau.
    ramp_rows: usize,
}

/// What was found from the contents' top down.
#[derive(Debug, Clone, Copy)]
struct Found {
    /// The contents' first row.
    top: usize,
    edge: BackEdge,
    foam: FoamBlock,
    /// The back edge's height, fraction of the container's (`>= 0`).
    top_fraction: f32,
}

/// Rows `start..end` of a block of foam (empty when there is none).
#[derive(Debug, Clone, Copy)]
struct FoamBlock {
    start: usize,
    end: usize,
}

impl FoamBlock {
    fn rows(self) -> usize {
        self.end - self.start
    }
}

/// What the rows below the contents' top show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    /// A liquid without foam: its back edge is the level.
    Liquid,
    /// Thin, half-transparent foam on the surface: its back edge is both
    /// levels.
    ThinFoam,
    /// A block of foam over liquid: the foam's back edge is its top, the
    /// liquid's front edge under it the liquid level.
    FoamOverLiquid,
    /// Foam down to the base: the liquid is hidden.
    FoamToBase,
    /// A dark drink's step, below a thin foam that looks like the
    /// background behind it: the step is the liquid's front edge.
    DarkFrontEdge,
}

/// Measures the levels in `frame` against the empty `reference`.
pub fn measure_levels(
    reference: &Rgb8,
    frame: &Rgb8,
    view: &ContainerView,
    camera: &Intrinsics,
    scratch: &mut Scratch,
) -> Levels {
    // Compare with the reference as the frame's light would show it.
    let gain = exposure_ratio(reference, frame, view, &mut scratch.gain);
    let Some(window) = Window::of(view, frame) else {
        return Levels::default();
    };
    mark_stream(
        reference,
        frame,
        gain,
        window.band.clone(),
        noise_floor_rows(view),
        &mut scratch.band,
    );
    measure_rows(reference, frame, gain, &window, scratch);
    let threshold = changed_row_threshold(
        reference,
        frame,
        gain,
        &window,
        noise_floor_rows(view),
        &mut scratch.band,
    );
    let rim = RimHighlight::of(view);
    let start = below_occluder(&scratch.rows.change, threshold, &window);
    let Some(top) = contents_top(&scratch.rows.change, threshold, &window, start, rim) else {
        return Levels {
            confidence: confidence::NOTHING_CHANGED,
            gain,
            ..Levels::default()
        };
    };
    let half_minor_at =
        |y: usize| surface_half_minor_px(view, view.fraction_of_edge(y as f32, true, camera));
    let top = below_faint_light(&scratch.rows, top, &window, rim, half_minor_at)
        .and_then(|head| contents_top(&scratch.rows.change, threshold, &window, head, rim))
        .unwrap_or(top);
    let edge = back_edge(&scratch.rows.change, top, window.y_top, window.y_bottom);
    let found = Found {
        top,
        edge,
        foam: foam_block(&scratch.rows, top, window.y_bottom, rim),
        top_fraction: view.fraction_of_edge(edge.row_px, true, camera).max(0.0),
    };
    let seen = what_is_seen(view, &scratch.rows, &found, &window);
    levels_of(seen, view, camera, &scratch.rows, &found, &window, gain)
}

/// Every row's statistics into `scratch.rows`: measured inside the window,
/// unchanged outside.
fn measure_rows(reference: &Rgb8, frame: &Rgb8, gain: f32, window: &Window, scratch: &mut Scratch) {
    scratch.rows.clear();
    for y in 0..frame.height {
        let row = if window.contains(y) {
            measure_row(
                reference,
                frame,
                gain,
                window.band.clone(),
                y,
                &mut scratch.band,
            )
        } else {
            Row::UNCHANGED
        };
        scratch.rows.push(row);
    }
}

/// The reference's colour at (x, y) as the frame's light there would show
/// it.
fn as_exposed(reference: &Rgb8, gain: f32, x: usize, y: usize) -> [f32; 3] {
    reference.rgb(x, y).map(|c| (c * gain).min(SATURATED_GREY))
}

/// One row of the centre band against the reference.
fn measure_row(
    reference: &Rgb8,
    frame: &Rgb8,
    gain: f32,
    band: Range<usize>,
    y: usize,
    buffers: &mut BandBuffers,
) -> Row {
    buffers.change.clear();
    buffers.ratio.clear();
    buffers.chroma_gain.clear();
    for x in band.clone() {
        let f = frame.rgb(x, y);
        let r = as_exposed(reference, gain, x, y);
        buffers.change.push(colour_change(f, r));
        buffers.ratio.push(grey_of(f) / grey_of(r).max(1.0));
        buffers.chroma_gain.push(chroma(f) - chroma(r));
    }
    let mut change = row_change(&mut buffers.change);
    // Medians: the stream in front of the foam must not outvote it.
    let mut ratio = median(&mut buffers.ratio);
    let chroma_gain = median(&mut buffers.chroma_gain);
    let mut light = 1.0;
    if let Some(shadow) = row_shadow(reference, frame, gain, band.clone(), y, buffers) {
        let in_shadow = row_change(band_change(
            reference,
            frame,
            &shadow,
            band.clone(),
            y,
            buffers,
        ));
        if in_shadow < change {
            change = in_shadow;
            light = shadow.mean_relative(gain);
            ratio /= light;
        }
    }
    let frame_chroma = median_over(
        &mut buffers.values,
        band.clone().map(|x| chroma(frame.rgb(x, y))),
    );
    let grey = median_over(&mut buffers.values, band.map(|x| frame.grey(x, y)));
    // Foam is opaque, white or cream, and bright: brighter than what was
    // behind it, or as bright but with its own (cream) colour, or, before a
    // coloured background whose colour it took out, however dark a shadow
    // makes it. Liquid darkens or tints.
    let opaque_cream = change > FOAM_MIN_CHANGE_SUM && frame_chroma < FOAM_CHROMA_MAX;
    let grey_foam =
        opaque_cream && ratio > SHADED_FOAM_MIN_RATIO && chroma_gain < -FOAM_LOST_CHROMA;
    let foam = grey_foam
        || (opaque_cream
            && (ratio > FOAM_BRIGHTER_RATIO
                || (ratio > FOAM_AS_BRIGHT_RATIO && chroma_gain > FOAM_OWN_CHROMA)));
    Row {
        change,
        ratio,
        foam,
        grey_foam,
        grey,
        light,
        chroma_gain,
    }
}

/// The change above which a row changed, from the noise floor in rows
/// above the rim, where nothing is poured.
fn changed_row_threshold(
    reference: &Rgb8,
    frame: &Rgb8,
    gain: f32,
    window: &Window,
    floor_rows: Range<usize>,
    buffers: &mut BandBuffers,
) -> f32 {
    buffers.values.clear();
    for y in floor_rows {
        let band = window.band.clone();
        let mut floor = percentile(
            unshaded_change(reference, frame, gain, band.clone(), y, buffers),
            CHANGE_PERCENTILE,
        );
        // The arm's shadow on the table above the rim is no noise.
        if let Some(shadow) = row_shadow(reference, frame, gain, band.clone(), y, buffers) {
            let in_shadow = band_change(reference, frame, &shadow, band, y, buffers);
            floor = floor.min(percentile(in_shadow, CHANGE_PERCENTILE));
        }
        buffers.values.push(floor);
    }
    let noise_floor = if buffers.values.is_empty() {
        0.0
    } else {
        median(&mut buffers.values).min(NOISE_FLOOR_MAX_SUM)
    };
    CHANGED_ROW_MIN_SUM.max(noise_floor + NOISE_MARGIN_SUM)
}

/// A row's change from its pixels' changes: the median where most of them
/// changed strongly (a dark drink, foam), else `CHANGE_PERCENTILE`.
fn row_change(changes: &mut [f32]) -> f32 {
    let strong = percentile(changes, STRONG_CHANGE_PERCENTILE);
    if strong > STRONG_CHANGE_SUM {
        strong
    } else {
        percentile(changes, CHANGE_PERCENTILE)
    }
}

/// Each pixel's change on row `y` of `band` against the reference in the
/// light `shadow` gives, in `buffers.change`.
fn band_change<'a>(
    reference: &Rgb8,
    frame: &Rgb8,
    shadow: &Shadow,
    band: Range<usize>,
    y: usize,
    buffers: &'a mut BandBuffers,
) -> &'a mut [f32] {
    buffers.change.clear();
    for x in band {
        let f = frame.rgb(x, y);
        let r = as_exposed(reference, shadow.gain_at(x), x, y);
        buffers.change.push(colour_change(f, r));
    }
    &mut buffers.change
}

/// [`band_change`] in the frame's one light, no shadow taken out.
fn unshaded_change<'a>(
    reference: &Rgb8,
    frame: &Rgb8,
    gain: f32,
    band: Range<usize>,
    y: usize,
    buffers: &'a mut BandBuffers,
) -> &'a mut [f32] {
    band_change(reference, frame, &Shadow::none(gain), band, y, buffers)
}

/// The light on one row: the frame's gain, times the arm's shadow's (or
/// reflection's) factor, measured on `SHADOW_PIECES` pieces of the band
/// and interpolated between their centres (a soft shadow's edge crossing
/// the band).
#[derive(Debug, Clone, Copy)]
struct Shadow {
    centre_px: [f32; SHADOW_PIECES],
    gain: [f32; SHADOW_PIECES],
}

impl Shadow {
    /// No shadow: the frame's gain everywhere.
    fn none(gain: f32) -> Shadow {
        Shadow {
            centre_px: std::array::from_fn(|k| k as f32),
            gain: [gain; SHADOW_PIECES],
        }
    }

    fn gain_at(&self, x: usize) -> f32 {
        let x = x as f32;
        let c = &self.centre_px;
        if x <= c[0] {
            return self.gain[0];
        }
        for k in 1..SHADOW_PIECES {
            if x <= c[k] {
                let t = (x - c[k - 1]) / (c[k] - c[k - 1]).max(1e-3);
                return self.gain[k - 1] + t * (self.gain[k] - self.gain[k - 1]);
            }
        }
        self.gain[SHADOW_PIECES - 1]
    }

    /// The mean factor over the band, relative to the frame's gain.
    fn mean_relative(&self, gain: f32) -> f32 {
        self.gain.iter().sum::<f32>() / SHADOW_PIECES as f32 / gain.max(1e-3)
    }
}

/// The arm's shadow (or its reflection in the glass) on row `y`: on each
/// piece of the band where the row is darker (or brighter) than the
/// reference by about one factor (the piece's median) and keeps its colour
/// (the room's light still falls in a shadow, the lamp's not). A dark drink
/// darkens far more and browns, a tinted one changes the colour, a clear
/// one shifts the background rather than dimming it, foam brightens more.
/// A piece that is none of this keeps the frame's gain; `None` when no
/// piece is in a shadow.
fn row_shadow(
    reference: &Rgb8,
    frame: &Rgb8,
    gain: f32,
    band: Range<usize>,
    y: usize,
    buffers: &mut BandBuffers,
) -> Option<Shadow> {
    let width = band.len() / SHADOW_PIECES;
    if width < SHADOW_PIECE_MIN_PX {
        return None;
    }
    let mut shadow = Shadow::none(gain);
    let mut shaded = [false; SHADOW_PIECES];
    let mut hidden = [false; SHADOW_PIECES];
    for k in 0..SHADOW_PIECES {
        let start = band.start + k * width;
        let end = if k + 1 == SHADOW_PIECES {
            band.end
        } else {
            start + width
        };
        buffers.ratio.clear();
        buffers.chroma_gain.clear();
        // The stream's columns say nothing of the light behind it.
        for x in
            (start..end).filter(|&x| !buffers.stream.get(x - band.start).copied().unwrap_or(false))
        {
            let f = frame.rgb(x, y);
            let r = as_exposed(reference, gain, x, y);
            buffers.ratio.push(grey_of(f) / grey_of(r).max(1.0));
            buffers.chroma_gain.push(chroma(f) - chroma(r));
        }
        shadow.centre_px[k] = (start + end) as f32 / 2.0;
        if buffers.ratio.len() < SHADOW_PIECE_SEEN_MIN_PX {
            hidden[k] = true;
            continue;
        }
        let factor = median(&mut buffers.ratio);
        let same_colour = median(&mut buffers.chroma_gain).abs() <= SHADOW_CHROMA_MAX;
        let lit = (SHADOW_RATIO.end..=SHADOW_LIT_RATIO).contains(&factor);
        if same_colour && !lit && (SHADOW_RATIO.start..=REFLECTION_MAX_RATIO).contains(&factor) {
            shadow.gain[k] = gain * factor;
            shaded[k] = true;
        }
    }
    // A piece the stream hides lies in the light of its neighbours.
    for k in (0..SHADOW_PIECES).filter(|&k| hidden[k]) {
        let left = k.checked_sub(1).filter(|&l| !hidden[l]);
        let right = Some(k + 1).filter(|&r| r < SHADOW_PIECES && !hidden[r]);
        shadow.gain[k] = match (left, right) {
            (Some(l), Some(r)) => (shadow.gain[l] + shadow.gain[r]) / 2.0,
            (Some(n), None) | (None, Some(n)) => shadow.gain[n],
            (None, None) => gain,
        };
    }
    shaded.contains(&true).then_some(shadow)
}

fn grey_of(rgb: [f32; 3]) -> f32 {
    (rgb[0] + rgb[1] + rgb[2]) / 3.0
}

/// The band's columns the stream falls through, into `buffers.stream`: in
/// the rows above the rim, where only the stream crosses the band, the
/// columns that changed far more than the row's median, in runs no wider
/// than a stream, widened by `STREAM_MARGIN_PX`.
fn mark_stream(
    reference: &Rgb8,
    frame: &Rgb8,
    gain: f32,
    band: Range<usize>,
    floor_rows: Range<usize>,
    buffers: &mut BandBuffers,
) {
    let width = band.len();
    buffers.stream.clear();
    buffers.stream.resize(width, false);
    buffers.stream_rows.clear();
    buffers.stream_rows.resize(width, 0);
    let rows = floor_rows.len();
    for y in floor_rows {
        unshaded_change(reference, frame, gain, band.clone(), y, buffers);
        let row_median = median_over(&mut buffers.ratio, buffers.change.iter().copied());
        let threshold = STREAM_CHANGE_SUM.max(STREAM_OVER_MEDIAN * row_median);
        for (count, &change) in buffers.stream_rows.iter_mut().zip(&buffers.change) {
            if change > threshold {
                *count += 1;
            }
        }
    }
    // Runs of crossed columns no wider than a stream; wider ones are the
    // can, the gripper or a shadow's edge.
    let crossed = |i: usize| rows > 0 && 2 * usize::from(buffers.stream_rows[i]) >= rows;
    let mut i = 0;
    while i < width {
        if !crossed(i) {
            i += 1;
            continue;
        }
        let run_start = i;
        while i < width && crossed(i) {
            i += 1;
        }
        if i - run_start <= STREAM_MAX_WIDTH_PX {
            let lo = run_start.saturating_sub(STREAM_MARGIN_PX);
            let hi = (i + STREAM_MARGIN_PX).min(width);
            buffers.stream[lo..hi].fill(true);
        }
    }
}

/// The rows above the rim the noise floor is measured on.
fn noise_floor_rows(view: &ContainerView) -> Range<usize> {
    let above_rim =
        (view.rim_row_px - view.rim_half_minor_px - NOISE_GAP_ABOVE_RIM_PX).max(0.0) as usize;
    above_rim.saturating_sub(NOISE_ROWS)..above_rim
}

/// Where the search for the contents starts: the window's top, or, when an
/// occluder comes down into the window from above (the can, the gripper,
/// held over the container), the first row below it. The contents never
/// reach the window's top (it lies above the rim), and an occluder is
/// seen from there down; the contents are the change below the gap under
/// it.
fn below_occluder(change: &[f32], threshold: f32, window: &Window) -> usize {
    let changed = |y: usize| change[y] > threshold;
    let top = window.y_top;
    if !(0..OCCLUDER_ROWS).all(|k| changed(top + k)) {
        return top;
    }
    (top..window.top_search_end)
        .find(|&y| !changed(y))
        .unwrap_or(top)
}

/// The first row of the contents, or `None` when nothing changed.
///
/// Nothing above the contents changes (the stream is too narrow to move
/// the band's percentile): the top of the contents is the topmost block of
/// changed rows. Below it, a clear drink may leave stretches that look like
/// the reference (a plain background seen through the liquid lens looks
/// much the same), so the block is not searched from the bottom up. Rows
/// on the rim's highlight are skipped, neither starting nor breaking a
/// block.
fn contents_top(
    change: &[f32],
    threshold: f32,
    window: &Window,
    start: usize,
    rim: RimHighlight,
) -> Option<usize> {
    let changed = |y: usize| change[y] > threshold;
    (start.max(window.y_top)..window.top_search_end.saturating_sub(1)).find(|&y| {
        let block = || {
            (y..=window.y_bottom)
                .filter(|&r| !rim.covers(r))
                .take(BLOCK_ROWS)
        };
        changed(y)
            && !rim.covers(y)
            && block().nth(BLOCK_LEADING_ROWS - 1).is_some_and(changed)
            && block().filter(|&r| changed(r)).count() >= BLOCK_CHANGED_ROWS
    })
}

/// The first row past a block of faint change from `top` down, when a head
/// starts within `FOAM_START_ROWS` of it: no drink shows a faint change
/// above its head (the head is on top), so such a block is light on what
/// is behind the glass.
///
/// A soft shadow's edge crossing the band curves between the pieces
/// `row_shadow` measures its light on, and leaves a change just over the
/// threshold in the rows it darkens; so does a shadow too faint to be
/// taken out. Those rows started the contents 15-20 % above the first head
/// (camera 3, tuning seeds 134, 136, 170), and rt-control, refusing the
/// jump, ran into its deadline. Light keeps the colour of what it falls
/// on: a faint row whose colour changed is a tinted drink, kept as
/// contents. A block of fewer than `FAINT_OVER_HEAD_MIN_ROWS` rows is
/// kept: it may be the head's own ramp.
fn below_faint_light(
    rows: &Rows,
    top: usize,
    window: &Window,
    rim: RimHighlight,
    half_minor_at: impl Fn(usize) -> f32,
) -> Option<usize> {
    let faint = |y: usize| {
        !rows.foam[y]
            && rows.change[y] < FOAM_MIN_CHANGE_SUM
            && rows.chroma_gain[y].abs() <= SHADOW_CHROMA_MAX
    };
    let end = (top..window.y_bottom).find(|&y| !faint(y))?;
    // A head by its own brightness or colour: a grey one (`grey_foam`)
    // may be a clear drink's ripples before camera 2's wood, their faint
    // rows above the back of its surface (tuning seed 123, water read
    // 1-2 % low, ended 2.4 % over).
    let head_follows = (end..(end + FOAM_START_ROWS).min(window.y_bottom))
        .any(|y| rows.foam[y] && !rows.grey_foam[y]);
    // And over its surface's whole ellipse, which then hides that
    // surface's back: over patches of head, the faint rows may be a clear
    // drink's surface behind them.
    let whole_surface = || {
        foam_block(rows, end, window.y_bottom, rim).rows() as f32
            >= THICK_FOAM_MIN_HALF_MINORS * half_minor_at(end)
    };
    (head_follows && end - top >= FAINT_OVER_HEAD_MIN_ROWS && whole_surface()).then_some(end)
}

/// The back edge of the topmost surface, whose first changed row is `top`.
///
/// Just below the back of a surface, rays cross only a sliver of liquid, so
/// the change ramps up from nothing as the path through the liquid grows
/// (slowly for a clear drink, fast for a dark one). The edge is where that
/// ramp, extended upward as a straight line, meets the noise floor; a
/// sharp edge (a dark drink, foam) is placed within its first row.
fn back_edge(change: &[f32], top: usize, y_top: usize, y_bottom: usize) -> BackEdge {
    let (start, floor) = ramp_tail(change, top, y_top);
    let plateau_rows = top..(top + PLATEAU_ROWS).min(y_bottom);
    let plateau = if plateau_rows.is_empty() {
        change[top]
    } else {
        median_of(&change[plateau_rows])
    };
    let contrast = confidence::edge_contrast(plateau, floor);
    let half_way = floor + RAMP_END_SHARE * (plateau - floor);
    let ramp_rows = (start..=y_bottom)
        .take_while(|&y| change[y] < half_way)
        .count();
    let row_px = ramp_fit_edge(change, start, y_bottom, floor, plateau)
        .unwrap_or_else(|| sharp_edge(change, start, y_top, floor, plateau));
    BackEdge {
        row_px,
        contrast,
        ramp_rows,
    }
}

/// The first row of the ramp's tail above the changed rows, and the noise
/// floor above it.
fn ramp_tail(change: &[f32], top: usize, y_top: usize) -> (usize, f32) {
    let floor_rows = y_top..top.saturating_sub(FLOOR_GAP_ROWS).max(y_top);
    let mut floor = if floor_rows.len() >= FLOOR_MIN_ROWS {
        median_of(&change[floor_rows])
    } else {
        DEFAULT_FLOOR_SUM
    };
    let mut start = top;
    while start > y_top && change[start - 1] > floor + TAIL_ABOVE_FLOOR_SUM {
        start -= 1;
    }
    // A tail followed up: the floor from above where it now starts.
    if start < top.saturating_sub(1) {
        let rows = y_top..start.saturating_sub(FLOOR_GAP_ABOVE_TAIL_ROWS).max(y_top);
        if rows.len() >= FLOOR_MIN_ROWS {
            floor = median_of(&change[rows]);
        }
    }
    (start, floor)
}

/// The edge where the ramp's straight part, well above the noise and below
/// the plateau's bend, extended upward, reaches no change at all (the noise
/// floor hides the first faint rows of a clear drink); `None` when the rows
/// from `start` down make no climbing ramp.
fn ramp_fit_edge(
    change: &[f32],
    start: usize,
    y_bottom: usize,
    floor: f32,
    plateau: f32,
) -> Option<f32> {
    let low = floor + FIT_LOW_ABOVE_FLOOR_SUM;
    let high = floor + FIT_HIGH_SHARE * (plateau - floor);
    // Rows relative to `start`, so that f32 sums keep their precision.
    let (mut n, mut sy, mut sd, mut syy, mut syd) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
    let (mut first_fit, mut last_fit) = (f32::MAX, 0.0f32);
    let mut y = start;
    while y <= y_bottom && n < RAMP_MAX_ROWS && change[y] <= high {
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
    if !(n >= FIT_MIN_ROWS && denom.abs() > FIT_MIN_SPREAD) {
        return None;
    }
    let slope = (n * syd - sy * sd) / denom;
    // A ramp climbs; a flat stretch after a step (a dark drink's surface
    // sheen, then its slow darkening) says nothing about where the edge is.
    let climbs = slope * (last_fit - first_fit + 1.0) >= RAMP_MIN_CLIMB_SHARE * (high - low);
    let intercept = (sd - slope * sy) / n;
    // Above the first changed row (at -0.5, the centre of the row above)
    // the ramp hides under the noise; a line that would stand clear of it
    // there fits a step and a slower rise after it (the stream's edge over
    // the surface), not a ramp.
    let hidden_above = intercept - 0.5 * slope <= floor + FIT_LOW_ABOVE_FLOOR_SUM;
    if !(slope > 0.0 && climbs && hidden_above) {
        return None;
    }
    let edge = start as f32 - intercept / slope;
    Some(edge.clamp(start as f32 - RAMP_MAX_ROWS, start as f32 + 1.0))
}

/// A sharp edge (dark drink, foam): the first changed row's top, moved by
/// how far it changed. When the row above changed part way (the edge
/// crosses it), the change is taken as linear between the two rows'
/// centres and the edge is where it reaches nothing.
fn sharp_edge(change: &[f32], start: usize, y_top: usize, floor: f32, plateau: f32) -> f32 {
    let share = |y: usize| ((change[y] - floor) / (plateau - floor).max(1.0)).clamp(0.0, 1.0);
    let f = share(start);
    let above = if start > y_top { share(start - 1) } else { 0.0 };
    if above > PARTIAL_ROW_MIN_SHARE && f > above + PARTIAL_STEP_MIN_SHARE {
        let edge = start as f32 - 0.5 - above / (f - above);
        return edge.clamp(start as f32 - SHARP_EDGE_MAX_ABOVE_ROWS, start as f32 + 1.0);
    }
    start as f32 + 1.0 - f
}

/// The block of foam rows from the contents' top down.
fn foam_block(rows: &Rows, top: usize, y_bottom: usize, rim: RimHighlight) -> FoamBlock {
    // Rows on the rim's highlight (foam near the rim) are not counted among
    // the first rows.
    let start = (top..y_bottom)
        .filter(|&y| !rim.covers(y) && !shadow_over_background(rows, y))
        .take(FOAM_START_ROWS)
        .find(|&y| rows.foam[y])
        .unwrap_or(top);
    // Foam is opaque and of one colour: whatever is behind it, its rows are
    // about as bright as one another. A row far darker than the foam's
    // first rows is a tinted drink below it, seen against a plain
    // background (which can look as foam by its colour alone).
    let foam_grey = {
        let mut greys = [0.0f32; FOAM_GREY_ROWS];
        let mut n = 0;
        for y in (start..(start + FOAM_GREY_SPAN_ROWS).min(y_bottom))
            .filter(|&y| rows.foam[y])
            .take(FOAM_GREY_ROWS)
        {
            greys[n] = rows.grey[y];
            n += 1;
        }
        median(&mut greys[..n])
    };
    // Foam in a shadow is darker than its lit part, but still grey.
    let same_foam = |y: usize| {
        rows.foam[y] && (rows.grey[y] >= FOAM_SAME_GREY * foam_grey || rows.grey_foam[y])
    };
    let mut end = start;
    let mut y = start;
    while y <= y_bottom && y <= end + FOAM_GAP_ROWS {
        if same_foam(y) {
            end = y + 1;
        }
        y += 1;
    }
    FoamBlock { start, end }
}

/// Row `y` is the arm's shadow over what is behind the glass, not contents:
/// its light is under the frame's, and what change is left once the shadow
/// is taken out is weak and not foam.
fn shadow_over_background(rows: &Rows, y: usize) -> bool {
    rows.light[y] < SHADOW_OVER_BACKGROUND_LIGHT
        && !rows.foam[y]
        && rows.change[y] < FOAM_MIN_CHANGE_SUM
}

/// Half the minor axis of a surface's ellipse at `fraction` of the
/// container's height, px: from the base's to the rim's.
fn surface_half_minor_px(view: &ContainerView, fraction: f32) -> f32 {
    view.bottom_half_minor_px
        + fraction.clamp(0.0, 1.0) * (view.rim_half_minor_px - view.bottom_half_minor_px)
}

/// Which of the cases of [`Seen`] the rows show.
fn what_is_seen(view: &ContainerView, rows: &Rows, found: &Found, window: &Window) -> Seen {
    let Found {
        top,
        edge,
        foam,
        top_fraction,
    } = *found;
    let foam_rows = foam.rows();
    // The surface's ellipse at the back edge's height.
    let half_minor = surface_half_minor_px(view, top_fraction);
    let thin_foam = (foam_rows as f32) < THICK_FOAM_MIN_HALF_MINORS * half_minor;
    // A dark drink's back edge ramps up over several rows (the path through
    // the liquid grows from nothing); a step is its front edge. Dark in
    // the light just above it: a clear drink in the arm's shadow is as dark
    // as the shadow, no darker.
    let light = rows.light_at(top.saturating_sub(LIGHT_PROBE_ABOVE_ROWS));
    let dark = rows.ratio_at(top + DARK_PROBE_ROWS) < DARK_MAX_RATIO * light;
    if foam_rows < FOAM_MIN_ROWS && dark && edge.ramp_rows <= STEP_MAX_RAMP_ROWS {
        Seen::DarkFrontEdge
    } else if foam_rows < FOAM_MIN_ROWS {
        Seen::Liquid
    } else if thin_foam {
        Seen::ThinFoam
    } else if foam.end < window.y_bottom {
        Seen::FoamOverLiquid
    } else {
        Seen::FoamToBase
    }
}

/// The levels of what is seen, and how sure of them (`confidence.rs`).
fn levels_of(
    seen: Seen,
    view: &ContainerView,
    camera: &Intrinsics,
    rows: &Rows,
    found: &Found,
    window: &Window,
    gain: f32,
) -> Levels {
    let Found {
        edge,
        foam,
        top_fraction,
        ..
    } = *found;
    let (liquid, foam_top, confidence) = match seen {
        Seen::Liquid | Seen::ThinFoam => (top_fraction, top_fraction, edge.contrast),
        Seen::FoamOverLiquid => {
            let front = liquid_front_edge(&rows.ratio, foam.start, foam.end, window.y_bottom);
            // Low in a bowl the liquid's front lies below the base's front
            // in the image and maps to the bottom: no row tells the level
            // there. The foam block's end still rises with it (it reads a
            // few % high); when it maps to the bottom too, the head is read
            // as a thin one, at its top. A level read as the bottom under a
            // head is refused by rt-control as a drop, and a few such
            // frames in a row end the pour at its deadline (MTN DEW's
            // calibration step at 70 degrees into the bowl did).
            let above_bottom =
                |row: f32| Some(view.fraction_of_edge(row, false, camera)).filter(|&f| f > 0.0);
            let liquid = above_bottom(front)
                .or_else(|| above_bottom(foam.end as f32))
                .unwrap_or(top_fraction)
                .min(top_fraction);
            (liquid, top_fraction, edge.contrast)
        }
        Seen::FoamToBase => (
            0.0,
            top_fraction,
            edge.contrast * confidence::LIQUID_HIDDEN_SHARE,
        ),
        Seen::DarkFrontEdge => {
            let liquid = view.fraction_of_edge(edge.row_px, false, camera).max(0.0);
            (
                liquid,
                liquid,
                edge.contrast * confidence::DARK_FRONT_EDGE_SHARE,
            )
        }
    };
    Levels {
        liquid,
        foam_top,
        foam_seen: seen != Seen::Liquid,
        confidence,
        top_edge_px: edge.row_px,
        gain,
    }
}

/// The front edge of the liquid under a block of foam rows, continuous
/// row, from the rows' brightness over the reference's (`ratio`): foam
/// brightens, liquid darkens or tints, and a mix of the two lies between.
/// Toward the edge the rays cross less and less foam before the liquid, so
/// the foam thins out over a few rows; the edge is where the picture has
/// nearly reached the liquid's own brightness, not where the foam starts
/// to fade. Low in a bowl the edge lies a few rows above the base's front,
/// too few for the liquid's rows: its brightness is then the row below the
/// foam furthest from the foam's.
fn liquid_front_edge(ratio: &[f32], foam_start: usize, foam_end: usize, y_bottom: usize) -> f32 {
    let below =
        (foam_end + LIQUID_ROWS.start).min(y_bottom)..(foam_end + LIQUID_ROWS.end).min(y_bottom);
    let foam = median_of(&ratio[foam_start.max(foam_end.saturating_sub(FOAM_LAST_ROWS))..foam_end]);
    let (liquid, search_end) = if below.len() >= LIQUID_MIN_ROWS {
        (median_of(&ratio[below.clone()]), below.end)
    } else {
        let Some(furthest) = ratio
            .get(foam_end..y_bottom)
            .unwrap_or(&[])
            .iter()
            .copied()
            .max_by(|a, b| (a - foam).abs().total_cmp(&(b - foam).abs()))
        else {
            return foam_end as f32;
        };
        (furthest, y_bottom)
    };
    if (liquid - foam).abs() < LIQUID_MIN_STEP_RATIO {
        return foam_end as f32;
    }
    let level = foam + LIQUID_REACHED_SHARE * (liquid - foam);
    let towards_liquid = (liquid - foam).signum();
    let reached = |y: usize| (ratio[y] - level) * towards_liquid >= 0.0;
    // A graduation printed on the front wall hides the foam behind it for
    // a row or two, as the liquid would; the foam shows again below it.
    let midway = 0.5 * (foam + liquid);
    let foam_resumes = |y: usize| {
        ratio
            .get(y + 1..(y + 1 + FOAM_RESUME_ROWS).min(y_bottom))
            .unwrap_or(&[])
            .iter()
            .any(|&r| (r - midway) * towards_liquid < 0.0)
    };
    let from = foam_end
        .saturating_sub(LIQUID_SEARCH_ABOVE_ROWS)
        .max(foam_start + 1);
    let Some(y) = (from..search_end).find(|&y| reached(y) && !foam_resumes(y)) else {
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

/// Most values [`median_of`] takes (a few hundred at most are passed).
const MEDIAN_MAX_VALUES: usize = 512;

/// Median of a few hundred values at most, sorted in a copy on the stack
/// (no allocation per frame).
fn median_of(values: &[f32]) -> f32 {
    let mut copy = [0.0f32; MEDIAN_MAX_VALUES];
    let n = values.len().min(copy.len());
    copy[..n].copy_from_slice(&values[..n]);
    median(&mut copy[..n])
}

/// Median of `from`, gathered in `buffer`.
fn median_over(buffer: &mut Vec<f32>, from: impl Iterator<Item = f32>) -> f32 {
    buffer.clear();
    buffer.extend(from);
    median(buffer)
}

pub(crate) fn median(values: &mut [f32]) -> f32 {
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

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 60;

    /// One row of wood-like texture, and the same row changed by `f`.
    fn rows(f: impl Fn(usize, [u8; 3]) -> [u8; 3]) -> (Vec<u8>, Vec<u8>) {
        let reference: Vec<[u8; 3]> = (0..W)
            .map(|x| {
                let t = (x as f32 * 0.7).sin() * 20.0;
                [(150.0 + t) as u8, (110.0 + t) as u8, (80.0 + t) as u8]
            })
            .collect();
        let frame: Vec<u8> = reference
            .iter()
            .enumerate()
            .flat_map(|(x, &p)| f(x, p))
            .collect();
        (reference.concat(), frame)
    }

    fn scaled(p: [u8; 3], g: f32) -> [u8; 3] {
        p.map(|c| (f32::from(c) * g).round() as u8)
    }

    /// The row's change without and with the shadow taken out, and
    /// whether one was found.
    fn changes(f: impl Fn(usize, [u8; 3]) -> [u8; 3]) -> (f32, f32, bool) {
        changes_with_stream(f, 0..0)
    }

    /// As [`changes`], with the columns `stream` (image columns) marked as
    /// the stream's.
    fn changes_with_stream(
        f: impl Fn(usize, [u8; 3]) -> [u8; 3],
        stream: Range<usize>,
    ) -> (f32, f32, bool) {
        // Three rows (an image is at least 3 x 3), the middle one measured.
        let (reference, frame) = rows(f);
        let (reference, frame) = (reference.repeat(3), frame.repeat(3));
        let reference = Rgb8::new(W, 3, &reference).unwrap();
        let frame = Rgb8::new(W, 3, &frame).unwrap();
        let mut buffers = BandBuffers::default();
        let band = 5..55;
        buffers.stream = band.clone().map(|x| stream.contains(&x)).collect();
        let plain = row_change(band_change(
            &reference,
            &frame,
            &Shadow::none(1.0),
            band.clone(),
            1,
            &mut buffers,
        ));
        match row_shadow(&reference, &frame, 1.0, band.clone(), 1, &mut buffers) {
            Some(shadow) => {
                let left = row_change(band_change(
                    &reference,
                    &frame,
                    &shadow,
                    band,
                    1,
                    &mut buffers,
                ));
                (plain, left, true)
            }
            None => (plain, plain, false),
        }
    }

    #[test]
    fn graduation_in_front_of_the_foam_is_not_the_liquid() {
        // Foam (2.0) to row 28, a graduation (1.0) over rows 24-25 hiding
        // it, the liquid (1.0) from row 28; the foam's block ends at 26.
        let ratio: Vec<f32> = (0..60)
            .map(|y| match y {
                24 | 25 => 1.0,
                10..=27 => 2.0,
                _ => 1.0,
            })
            .collect();
        let edge = liquid_front_edge(&ratio, 10, 26, 59);
        assert!((27.5..28.5).contains(&edge), "{edge}");
    }

    #[test]
    fn front_edge_just_above_the_base_is_found() {
        // Low in a bowl the liquid shows on two rows between the foam and
        // the base's ring (0.9), too few to read its brightness below them.
        let ratio: Vec<f32> = (0..60)
            .map(|y| match y {
                40 => 1.3,
                41 => 0.7,
                42 => 0.75,
                43 => 0.9,
                10..=39 => 2.0,
                _ => 1.0,
            })
            .collect();
        let edge = liquid_front_edge(&ratio, 10, 40, 44);
        assert!((41.0..41.5).contains(&edge), "{edge}");
    }

    #[test]
    fn shadow_edge_across_the_band_is_taken_out() {
        // Lit on the left, 0.6 on the right, a soft edge between.
        let (plain, left, found) = changes(|x, p| {
            let t = ((x as f32 - 25.0) / 10.0).clamp(0.0, 1.0);
            scaled(p, 1.0 - 0.4 * t)
        });
        assert!(found);
        assert!(plain > CHANGED_ROW_MIN_SUM, "{plain}");
        assert!(left < CHANGED_ROW_MIN_SUM, "{left}");
    }

    #[test]
    fn deep_shadow_is_taken_out() {
        // The lamp gives two thirds of the light: a third is left.
        let (plain, left, found) = changes(|_, p| scaled(p, 0.33));
        assert!(found);
        assert!(plain > STRONG_CHANGE_SUM, "{plain}");
        assert!(left < CHANGED_ROW_MIN_SUM, "{left}");
    }

    /// A pale stream across the middle piece of a half shadow: with its
    /// columns marked, the piece takes its neighbours' light.
    #[test]
    fn stream_in_a_shadow_is_taken_out() {
        let with_stream = |x: usize, p: [u8; 3]| {
            if (27..34).contains(&x) {
                [200, 200, 200]
            } else {
                scaled(p, 0.5)
            }
        };
        let (_, unmarked, _) = changes_with_stream(with_stream, 0..0);
        assert!(unmarked > CHANGED_ROW_MIN_SUM, "{unmarked}");
        let (_, left, found) = changes_with_stream(with_stream, 25..36);
        assert!(found);
        assert!(left < CHANGED_ROW_MIN_SUM, "{left}");
    }

    /// The stream is marked where it crosses the rows above the rim; a
    /// wide occluder (the can) is not.
    #[test]
    fn stream_columns_are_marked_and_a_can_is_not() {
        let marked = |object: Range<usize>| {
            let (reference, frame) = rows(|x, p| {
                if object.contains(&x) {
                    [230, 40, 30]
                } else {
                    p
                }
            });
            let (reference, frame) = (reference.repeat(6), frame.repeat(6));
            let reference = Rgb8::new(W, 6, &reference).unwrap();
            let frame = Rgb8::new(W, 6, &frame).unwrap();
            let mut buffers = BandBuffers::default();
            let band = 5..55;
            mark_stream(&reference, &frame, 1.0, band.clone(), 0..6, &mut buffers);
            band.filter(|x| buffers.stream[x - 5]).collect::<Vec<_>>()
        };
        assert_eq!(marked(30..35), (28..37).collect::<Vec<_>>());
        assert!(marked(20..45).is_empty());
    }

    #[test]
    fn dark_drink_is_no_shadow() {
        // Cola: a third of the light, and brown.
        let (plain, left, _) = changes(|_, p| [p[0] / 3, p[1] / 5, p[2] / 8]);
        assert!(plain > STRONG_CHANGE_SUM, "{plain}");
        assert_eq!(plain, left);
    }

    /// The middle row of `f` applied to the wood, as `measure_row` sees it.
    fn row_of(f: impl Fn(usize, [u8; 3]) -> [u8; 3]) -> Row {
        let (reference, frame) = rows(f);
        row_against(&reference, &frame)
    }

    /// One row of `frame` against one of `reference` (RGB, `W` wide),
    /// three rows high, as `measure_row` sees the middle one.
    fn row_against(reference: &[u8], frame: &[u8]) -> Row {
        let (reference, frame) = (reference.repeat(3), frame.repeat(3));
        let reference = Rgb8::new(W, 3, &reference).unwrap();
        let frame = Rgb8::new(W, 3, &frame).unwrap();
        let mut buffers = BandBuffers {
            stream: vec![false; 50],
            ..Default::default()
        };
        measure_row(&reference, &frame, 1.0, 5..55, 1, &mut buffers)
    }

    /// A row of a head: opaque, bright and cream.
    const HEAD_ROW: Row = Row {
        change: 150.0,
        ratio: 1.7,
        foam: true,
        grey: 130.0,
        ..Row::UNCHANGED
    };

    /// The arm's shadow over the table behind the glass, a few rows above a
    /// head (camera 2, tuning seed 128): the contents start in the shadow,
    /// and the head's first row lies past the rows the foam is looked for
    /// in. The shadow's rows are not counted: the block is the head's.
    #[test]
    fn shadow_above_a_head_does_not_hide_it() {
        let mut rows = Rows::default();
        let shadow = Row {
            change: 21.0,
            ratio: 0.91,
            light: 0.85,
            ..Row::UNCHANGED
        };
        let foam = HEAD_ROW;
        let coke = Row {
            change: 200.0,
            ratio: 0.2,
            grey: 15.0,
            ..Row::UNCHANGED
        };
        for y in 0..60 {
            rows.push(match y {
                0..10 => Row::UNCHANGED,
                10..16 => shadow,
                16..40 => foam,
                _ => coke,
            });
        }
        let rim = RimHighlight { front_px: 2.0 };
        let block = foam_block(&rows, 10, 59, rim);
        assert_eq!((block.start, block.end), (16, 40));
        // A faint shadow (0.96-0.98) is a liquid's edge as often: counted.
        for y in 10..16 {
            rows.light[y] = 0.97;
        }
        assert_eq!(foam_block(&rows, 10, 59, rim).rows(), 0);
    }

    /// Rows of faint change over a head (a soft shadow's residue, camera 3,
    /// tuning seeds 134 and 136) are not the contents' top: the head's first
    /// row is. A short faint block (a ramp), faint rows over no head (a
    /// clear drink) or over a grey "head" (its ripples before the wood), and
    /// faint rows that changed colour (a tinted drink) are kept.
    #[test]
    fn faint_rows_over_a_head_are_light_not_contents() {
        let faint = Row {
            change: 20.0,
            ratio: 0.95,
            light: 0.9,
            ..Row::UNCHANGED
        };
        let head_ramp = Row {
            change: 90.0,
            ratio: 1.2,
            ..Row::UNCHANGED
        };
        let foam = HEAD_ROW;
        let window = Window {
            y_top: 0,
            y_bottom: 79,
            top_search_end: 77,
            band: 0..50,
        };
        let rim = RimHighlight { front_px: 2.0 };
        let rows_of = |faint_rows: Range<usize>, below: Row| {
            let mut rows = Rows::default();
            for y in 0..80 {
                rows.push(match y {
                    y if faint_rows.contains(&y) => faint,
                    y if y < faint_rows.start => Row::UNCHANGED,
                    y if y == faint_rows.end => head_ramp,
                    _ => below,
                });
            }
            rows
        };
        // 30 faint rows, a ramp row, then the head.
        let rows = rows_of(10..40, foam);
        assert_eq!(
            below_faint_light(&rows, 10, &window, rim, |_| 10.0),
            Some(40)
        );
        // A block of 4 faint rows may be the head's ramp: kept.
        let rows = rows_of(36..40, foam);
        assert_eq!(below_faint_light(&rows, 36, &window, rim, |_| 10.0), None);
        // Faint rows over no head (water, then its base's strong change).
        let base = Row {
            change: 60.0,
            ratio: 0.9,
            ..Row::UNCHANGED
        };
        let rows = rows_of(10..40, base);
        assert_eq!(below_faint_light(&rows, 10, &window, rim, |_| 10.0), None);
        // Patches of head (a block shorter than its surface's ellipse) may
        // have a clear surface behind them: kept. The head's 39 rows hold
        // the whole ellipse of half minor axis 10, not of 30.
        let rows = rows_of(10..40, foam);
        assert_eq!(below_faint_light(&rows, 10, &window, rim, |_| 30.0), None);
        // A head grey only by the colour it took out of the table may be a
        // clear drink's ripples: kept.
        let mut rows = rows_of(10..40, foam);
        for y in 40..80 {
            rows.grey_foam[y] = true;
        }
        assert_eq!(below_faint_light(&rows, 10, &window, rim, |_| 10.0), None);
        // Faint rows that changed colour are a tinted drink: kept.
        let mut rows = rows_of(10..40, foam);
        for y in 10..40 {
            rows.chroma_gain[y] = 0.2;
        }
        assert_eq!(below_faint_light(&rows, 10, &window, rim, |_| 10.0), None);
    }

    /// A coke head before camera 3's white wall is cream and a little
    /// darker than the wall (0.89-0.98 of its grey, tuning seed 21): foam.
    /// Coke under it is not.
    #[test]
    fn cream_foam_a_little_darker_than_the_wall_is_foam() {
        let wall: Vec<u8> = (0..W)
            .flat_map(|x| {
                let t = ((x as f32 * 0.7).sin() * 4.0) as i32;
                [(188 + t) as u8, (187 + t) as u8, (184 + t) as u8]
            })
            .collect();
        let row_before_wall = |rgb: [u8; 3]| row_against(&wall, &rgb.repeat(W));
        // 0.88 of the wall's grey, chroma 0.41.
        let head = row_before_wall([196, 166, 128]);
        assert!(head.foam, "{head:?}");
        let coke = row_before_wall([60, 28, 12]);
        assert!(!coke.foam, "{coke:?}");
    }

    /// Foam in the arm's shadow before the wood is no brighter than the
    /// wood, or darker, but grey or cream: foam all the same. Tinted beer,
    /// coke, a clear drink and the wood's own shadow are not.
    #[test]
    fn foam_before_the_wood_is_told_by_its_grey() {
        // Camera 2's tuning seed 18: the shaded beer head reads grey 92 with
        // a chroma of 0.10 where the wood is 0.63 ...
        let shaded = row_of(|x, _| {
            let t = ((x as f32 * 1.3).sin() * 6.0) as i32;
            [(122 + t) as u8, (118 + t) as u8, (110 + t) as u8]
        });
        assert!(shaded.foam && shaded.grey_foam, "{shaded:?}");
        // ... and a coke head, cream, at 0.8 of the wood's grey.
        let shaded_cream = row_of(|x, _| {
            let t = ((x as f32 * 1.3).sin() * 6.0) as i32;
            [(108 + t) as u8, (90 + t) as u8, (71 + t) as u8]
        });
        assert!(
            shaded_cream.foam && shaded_cream.grey_foam,
            "{shaded_cream:?}"
        );
        let coke = row_of(|_, p| [p[0] / 5, p[1] / 7, p[2] / 10]);
        assert!(!coke.foam && !coke.grey_foam, "{coke:?}");
        let beer = row_of(|_, p| [p[0], (f32::from(p[1]) * 0.7) as u8, p[2] / 4]);
        assert!(!beer.foam && !beer.grey_foam, "{beer:?}");
        let wood_in_shadow = row_of(|_, p| scaled(p, 0.5));
        assert!(!wood_in_shadow.foam && !wood_in_shadow.grey_foam);
        let lit_foam = row_of(|_, _| [235, 232, 222]);
        assert!(lit_foam.foam, "{lit_foam:?}");
        // Sprite before the wood brightens it by about 1.2 and keeps its
        // colour: liquid, not foam.
        let sprite = row_of(|_, p| scaled(p, 1.25));
        assert!(!sprite.foam, "{sprite:?}");
    }

    #[test]
    fn tinted_drink_is_no_shadow() {
        // A yellow-green soda: darker in blue and red, the colour changed.
        let (plain, left, found) = changes(|_, p| scaled([p[0], p[1], p[2] / 3], 0.85));
        assert!(!found);
        assert_eq!(plain, left);
        assert!(plain > CHANGED_ROW_MIN_SUM);
    }
}
