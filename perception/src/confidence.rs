//! How `LevelEstimate::confidence` is built, in one place.
//!
//! Every frame gets an estimate. Where the levels are not measured,
//! [`crate::Estimator`] gives the confidence of the answer it gives instead:
//! - the walls not where the reference saw them, for a few frames
//!   (noise, the stream across a wall): [`WALLS_MISSED`];
//! - no container in view: [`NO_CONTAINER`];
//! - a container whose reference is still being gathered:
//!   [`GATHERING_REFERENCE`];
//! - an opaque container (its contents cannot be seen): [`OPAQUE`];
//! - a reference that does not fit the frame: 0 (`LevelEstimate::empty`).
//!
//! Where they are measured ([`crate::measure_levels`]):
//! - nothing changed against the reference (an empty container):
//!   [`NOTHING_CHANGED`];
//! - otherwise the contrast at the edge that set the top level,
//!   [`edge_contrast`], times [`DARK_FRONT_EDGE_SHARE`] when a dark drink's
//!   level is read from its front edge under a thin foam, or times
//!   [`LIQUID_HIDDEN_SHARE`] when foam fills the container to the base and
//!   the liquid level is a guess.
//!
//! The values rank these cases by hand; they are not calibrated
//! probabilities. Validation holds them to 0..1, and nothing downstream
//! reads them yet (rt-control decides on flags and freshness).

use crate::level::CLEAR_CHANGE_SUM;

/// Walls missed where the reference saw them, for fewer frames than the
/// estimator waits: most likely one frame's noise, the container still
/// there; the "nothing seen" answer is the least sure of all.
pub(crate) const WALLS_MISSED: f32 = 0.3;
/// No walls anywhere, after the container was gone long enough: a pair of
/// walls with a rim is hard to miss in a whole frame.
pub(crate) const NO_CONTAINER: f32 = 0.7;
/// A container seen, its empty reference not yet gathered: it is there,
/// but whether it is still empty is not checked.
pub(crate) const GATHERING_REFERENCE: f32 = 0.5;
/// An opaque container: its inside was checked against the background
/// beside it on the averaged reference.
pub(crate) const OPAQUE: f32 = 0.8;
/// Nothing changed against the reference: empty, unless a clear drink on a
/// plain background changed too little to be seen.
pub(crate) const NOTHING_CHANGED: f32 = 0.8;
/// A plateau this far above the noise floor, summed RGB grey levels (two
/// clear changes), gives full confidence in an edge.
pub(crate) const FULL_CONTRAST_SUM: f32 = 2.0 * CLEAR_CHANGE_SUM;
/// Share of the contrast kept when a dark drink's level is read from its
/// front edge (a step under thin foam): read less directly than a back
/// edge.
pub(crate) const DARK_FRONT_EDGE_SHARE: f32 = 0.7;
/// Share kept when foam reaches the base: the foam top is seen, the liquid
/// level (0) is not.
pub(crate) const LIQUID_HIDDEN_SHARE: f32 = 0.5;

/// 0..1: how clearly an edge stands out, from the change on the plateau
/// below it over the noise floor above it.
pub(crate) fn edge_contrast(plateau: f32, floor: f32) -> f32 {
    ((plateau - floor) / FULL_CONTRAST_SUM).clamp(0.0, 1.0)
}
