//! One LevelEstimate per frame: container check, empty-container reference
//! and levels, with all buffers allocated once.

use crate::confidence;
use crate::container::{
    self, find_container_near, find_walls, find_walls_in, find_walls_near, ContainerView,
    Intrinsics, Walls,
};
use crate::level::{self, measure_levels};
use crate::Rgb8;
use shared_types::level::{LEVEL_MAX, LEVEL_MIN, LIQUID_LEVEL_MAX};
use shared_types::LevelEstimate;

/// Frames of a still, empty container averaged into the reference.
const REFERENCE_FRAMES: usize = 4;
/// A container that moved more than this is another scene: new reference.
const MOVED_PX: f32 = 4.0;
/// Frames in a row without the walls where they were before the container
/// counts as gone or moved (a sixth of a second at 60 Hz).
const MISSED_BEFORE_GONE: u32 = 10;
/// Walls not where they were are looked for within this of their old
/// columns, px (three times `MOVED_PX`, and 8 more): room to find them
/// well past `MOVED_PX`, where a move is told from noise.
const SEARCH_MARGIN_PX: f32 = 3.0 * MOVED_PX + 8.0;
/// Walls within this of the previous frame's stand still for the
/// reference, px: walls are found on whole columns, so one column of
/// jitter is still.
const STILL_PX: f32 = 1.5;

/// The columns where walls seen at `walls` are looked for again.
fn search_columns(walls: &Walls) -> std::ops::Range<usize> {
    let from = (walls.left_px - SEARCH_MARGIN_PX).max(0.0) as usize;
    let to = (walls.right_px + SEARCH_MARGIN_PX) as usize;
    from..to
}

/// Turns frames into estimates.
#[derive(Debug)]
pub struct Estimator {
    container_scratch: container::Scratch,
    level_scratch: level::Scratch,
    /// Sum of the frames gathered for the reference so far.
    gathering: Vec<u32>,
    gathered: usize,
    gathering_walls: Option<Walls>,
    /// Frames in a row in which the walls were not found where they were.
    missed: u32,
    reference: Vec<u8>,
    reference_size: (usize, usize),
    view: Option<ContainerView>,
    /// The walls as seen in the reference.
    walls: Option<Walls>,
    /// Camera intrinsics; `None`: a D435's nominal ones for the frame size.
    intrinsics: Option<Intrinsics>,
}

impl Default for Estimator {
    fn default() -> Self {
        Estimator::new()
    }
}

impl Estimator {
    /// An estimator that has no reference yet.
    pub fn new() -> Estimator {
        Estimator {
            container_scratch: container::Scratch::default(),
            level_scratch: level::Scratch::default(),
            gathering: Vec::new(),
            gathered: 0,
            gathering_walls: None,
            missed: 0,
            reference: Vec::new(),
            reference_size: (0, 0),
            view: None,
            walls: None,
            intrinsics: None,
        }
    }

    /// Uses these camera intrinsics instead of a D435's nominal ones.
    pub fn with_intrinsics(mut self, intrinsics: Intrinsics) -> Estimator {
        self.intrinsics = Some(intrinsics);
        self
    }

    /// The container as seen in the reference, once there is one.
    pub fn view(&self) -> Option<&ContainerView> {
        self.view.as_ref()
    }

    /// Forgets the reference (a new, empty container will be shown).
    pub fn reset(&mut self) {
        self.view = None;
        self.walls = None;
        self.gathered = 0;
        self.gathering_walls = None;
        self.missed = 0;
    }

    /// The estimate for one frame.
    pub fn estimate(
        &mut self,
        frame: &Rgb8,
        frame_seq: u64,
        capture_time_ns: u64,
    ) -> LevelEstimate {
        let mut out = LevelEstimate::empty(frame_seq, capture_time_ns);
        // Where the walls were, with room for them to move past MOVED_PX.
        let seen = match self.walls {
            Some(w) if container::walls_still_there(frame, &w, MOVED_PX) => Some(w),
            Some(w) => find_walls_in(frame, search_columns(&w), &mut self.container_scratch),
            // Gathering the reference: the container stands still where the
            // last frame showed it; a full search only when none did.
            None => match self.gathering_walls {
                Some(g) if self.gathered > 0 => {
                    find_walls_near(frame, search_columns(&g), &mut self.container_scratch)
                        .or_else(|| find_walls(frame, &mut self.container_scratch))
                }
                _ => find_walls(frame, &mut self.container_scratch),
            },
        };
        if self.view.is_some() && (frame.width, frame.height) != self.reference_size {
            self.reset();
        }
        // Not seen where the reference saw it: gone, moved, or only one
        // frame's noise or the stream breaking a wall's line (or making a
        // line of its own). Only a change that lasts counts.
        let as_before = match (seen, self.walls) {
            (Some(s), Some(w)) => w.same_place(&s, MOVED_PX),
            (None, Some(_)) => false,
            (_, None) => true,
        };
        if as_before {
            self.missed = 0;
        } else if self.missed < MISSED_BEFORE_GONE {
            // Not seen this frame (the controller times a lasting absence),
            // but the reference is kept for when it shows again.
            self.missed += 1;
            out.confidence = confidence::WALLS_MISSED;
            return out;
        } else {
            // A different container, placement, or none.
            self.reset();
        }
        let Some(seen) = seen else {
            out.confidence = confidence::NO_CONTAINER;
            return out;
        };
        out.container_present = true;
        let Some(view) = self.view else {
            self.gather(frame, &seen);
            out.container_transparent = self.view.is_some_and(|v| v.transparent);
            out.flags |= LevelEstimate::FLAG_NO_REFERENCE;
            out.confidence = confidence::GATHERING_REFERENCE;
            return out;
        };
        out.container_transparent = view.transparent;
        if !view.transparent {
            // The contents of an opaque container cannot be seen.
            out.confidence = confidence::OPAQUE;
            return out;
        }
        let Some(reference) = Rgb8::new(frame.width, frame.height, &self.reference) else {
            out.flags |= LevelEstimate::FLAG_NO_REFERENCE;
            return out;
        };
        let camera = self
            .intrinsics
            .unwrap_or_else(|| Intrinsics::d435(frame.width, frame.height));
        let levels = measure_levels(&reference, frame, &view, &camera, &mut self.level_scratch);
        out.flags |= LevelEstimate::FLAG_LEVEL_VALID;
        if levels.foam_seen {
            out.flags |= LevelEstimate::FLAG_FOAM_SEEN;
        }
        out.liquid_level = levels.liquid.clamp(LEVEL_MIN, LIQUID_LEVEL_MAX);
        out.foam_top_level = levels.foam_top.clamp(out.liquid_level, LEVEL_MAX);
        out.confidence = levels.confidence;
        out
    }

    /// Adds a frame to the reference when the container stands still.
    fn gather(&mut self, frame: &Rgb8, seen: &Walls) {
        let bytes = frame.width * frame.height * 3;
        let still = self
            .gathering_walls
            .is_some_and(|v| v.same_place(seen, STILL_PX));
        if !still || self.gathered == 0 {
            self.gathering.clear();
            self.gathering.resize(bytes, 0);
            self.gathered = 0;
            self.gathering_walls = Some(*seen);
        }
        for (sum, &p) in self.gathering.iter_mut().zip(&frame.pixels[..bytes]) {
            *sum += u32::from(p);
        }
        self.gathered += 1;
        if self.gathered < REFERENCE_FRAMES {
            return;
        }
        // `gathered` is `REFERENCE_FRAMES` here: a constant divisor, which
        // the compiler turns into a shift and vectorises.
        const N: u32 = REFERENCE_FRAMES as u32;
        self.reference.clear();
        self.reference
            .extend(self.gathering.iter().map(|&s| ((s + N / 2) / N) as u8));
        self.reference_size = (frame.width, frame.height);
        // The geometry from the averaged (less noisy) reference.
        let reference = Rgb8 {
            width: frame.width,
            height: frame.height,
            pixels: &self.reference,
        };
        let camera = self
            .intrinsics
            .unwrap_or_else(|| Intrinsics::d435(frame.width, frame.height));
        // Its walls are where the gathered frames showed them.
        let columns = search_columns(seen);
        self.view = find_container_near(&reference, &camera, columns, &mut self.container_scratch);
        self.walls = self.view.is_some().then_some(*seen);
        self.gathered = 0;
        self.gathering_walls = None;
    }
}
