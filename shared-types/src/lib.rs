//! `shared-types`: the contracts between the pour processes.
//!
//! Owns every message that crosses a process boundary (each `#[repr(C)]`,
//! `ZeroCopySend`, with a stable `type_name` and a layout version), the
//! service names and their QoS (one `open_*` function per service, called by
//! both ends), the validation of every received sample, and the cell's
//! schedule (ticks, frames, latency, clock), and who may touch the shared
//! memory (`shm_access`).
//!
//! Depends on nothing of this workspace; everything else may depend on it.

pub mod arm;
pub mod fault;
pub mod frame;
pub mod level;
pub mod name;
pub mod realtime;
pub mod request;
pub mod scale;
pub mod schedule;
pub mod services;
pub mod shm_access;
pub mod status;
pub mod validate;

pub use arm::{ArmCommand, ArmState, JOINT_COUNT, POUR_JOINT};
pub use fault::Fault;
pub use frame::{CameraFrame, FrameHeader, FRAME_MAX_BYTES, FRAME_MAX_HEIGHT, FRAME_MAX_WIDTH};
pub use level::LevelEstimate;
pub use name::FixedName;
pub use request::{PourRequest, RequestKind};
pub use scale::ScaleReading;
pub use schedule::{Clock, Schedule, ScheduleError};
pub use services::{Instance, ServiceError};
pub use status::{ControllerStatus, CycleTiming, Outcome, Stage};
pub use validate::{InvalidSample, SequenceCheck, Validate};

/// Layout version of every message in this crate. Bump it whenever a field
/// changes so that a process built from older sources is refused, not misread.
pub const LAYOUT_VERSION: u32 = 7;

/// Exit statuses a cell process uses to say why it stopped by itself, so
/// that whoever supervises it can tell a lost robot from a crash.
pub mod exit {
    /// rt-control: the robot's clock stopped mid-request.
    pub const ROBOT_LOST: u8 = 3;
    /// perception: no camera frame for its camera-lost time.
    pub const CAMERA_LOST: u8 = 3;
}

/// Nanoseconds per millisecond, for the robot clock (`*_time_ns` fields).
pub const NS_PER_MS: u64 = 1_000_000;

#[cfg(test)]
mod layout_tests {
    //! Size and alignment of every message: a change here is a layout change
    //! and needs a new `LAYOUT_VERSION`.
    use super::*;
    use std::mem::{align_of, size_of};

    #[test]
    fn message_sizes_and_alignment_work() {
        assert_eq!(
            (size_of::<LevelEstimate>(), align_of::<LevelEstimate>()),
            (48, 8)
        );
        assert_eq!(
            (size_of::<PourRequest>(), align_of::<PourRequest>()),
            (88, 8)
        );
        assert_eq!(
            (
                size_of::<ControllerStatus>(),
                align_of::<ControllerStatus>()
            ),
            (120, 8)
        );
        assert_eq!((size_of::<ArmState>(), align_of::<ArmState>()), (200, 8));
        assert_eq!((size_of::<ArmCommand>(), align_of::<ArmCommand>()), (72, 8));
        assert_eq!(
            (size_of::<ScaleReading>(), align_of::<ScaleReading>()),
            (72, 8)
        );
        assert_eq!(size_of::<CameraFrame>(), 40 + FRAME_MAX_BYTES);
        assert_eq!(size_of::<FixedName>(), 32);
        assert_eq!(size_of::<CycleTiming>(), 32);
        assert_eq!((size_of::<Schedule>(), align_of::<Schedule>()), (32, 8));
    }

    #[test]
    fn type_names_are_stable_works() {
        use iceoryx2::prelude::ZeroCopySend;
        // SAFETY: type_name only returns the static name.
        unsafe {
            assert_eq!(LevelEstimate::type_name(), "pour::LevelEstimate");
            assert_eq!(CameraFrame::type_name(), "pour::CameraFrame");
            assert_eq!(ArmCommand::type_name(), "pour::ArmCommand");
        }
    }
}
