//! `perception`: finds the container in a camera frame and measures the
//! liquid and foam levels in it, one `LevelEstimate` per frame.
//!
//! Classical backend: the container from its glass walls and rim, the
//! contents by difference against an empty-container reference taken in
//! pre-pour (as the paper's pre-pour check allows). Before the estimator,
//! every frame is checked for a camera fault (frozen, black, saturated).
//!
//! Never depends on `sim` or `rt-control`: it meets them only through
//! shared memory.

pub mod analyze;
pub mod analyze_cmd;
pub mod analyze_reference;
mod confidence;
pub mod container;
pub mod estimator;
pub mod exposure;
pub mod frame;
pub mod frame_check;
pub mod image_file;
pub mod level;
pub mod node;
pub mod overlay;
pub mod photo_truth;
pub mod pipeline;
pub mod profile;
pub mod record;
mod root;
pub mod source;

pub use container::{find_container, find_walls, ContainerView, Intrinsics};
pub use estimator::Estimator;
pub use frame::Rgb8;
pub use frame_check::FrameCheck;
pub use level::{measure_levels, Levels};
