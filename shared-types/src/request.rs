//! PourRequest: what the launcher asks the controller to do.

use crate::FixedName;
use iceoryx2::prelude::*;

/// What a request asks for. Travels as a `u32` (an enum read from shared
/// memory with an unknown discriminant would be undefined behaviour).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestKind {
    /// Pour up to `target_level`.
    Pour = 1,
    /// Stop the pour that `request_id` names and bring the can upright.
    Abort = 2,
    /// One step of the paper's volume calibration: tilt to `hold_tilt_rad`
    /// and hold there until the outflow has stopped, then upright and let
    /// the level settle (`pour calibrate`). The capacity limit still holds.
    CalibrationStep = 3,
}

/// A request from the launcher (the operator) to rt-control.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::PourRequest")]
pub struct PourRequest {
    pub layout_version: u32,
    /// A [`RequestKind`] as `u32`; read it with [`PourRequest::kind`].
    pub kind: u32,
    /// Unique per request, > 0, increasing.
    pub request_id: u64,
    /// Target liquid level, fraction of container height, in (0, 1]
    /// (`Pour`; 0 for the other kinds).
    pub target_level: f32,
    /// Tilt to hold, rad from vertical (`CalibrationStep`; 0 for the other
    /// kinds).
    pub hold_tilt_rad: f32,
    /// Drink name, as in the drink data files (`coke`, `water`, ...).
    pub drink: FixedName,
    /// Container name, as in the container data files (`cup`, ...).
    pub container: FixedName,
}

impl PourRequest {
    /// A pour request.
    pub fn pour(
        request_id: u64,
        target_level: f32,
        drink: FixedName,
        container: FixedName,
    ) -> PourRequest {
        PourRequest {
            layout_version: crate::LAYOUT_VERSION,
            kind: RequestKind::Pour as u32,
            request_id,
            target_level,
            hold_tilt_rad: 0.0,
            drink,
            container,
        }
    }

    /// The request's kind; `None` for a value this layout does not define.
    pub fn kind(&self) -> Option<RequestKind> {
        match self.kind {
            1 => Some(RequestKind::Pour),
            2 => Some(RequestKind::Abort),
            3 => Some(RequestKind::CalibrationStep),
            _ => None,
        }
    }

    /// A calibration step: hold `hold_tilt_rad` until the outflow stops.
    pub fn calibration_step(
        request_id: u64,
        hold_tilt_rad: f32,
        drink: FixedName,
        container: FixedName,
    ) -> PourRequest {
        PourRequest {
            kind: RequestKind::CalibrationStep as u32,
            hold_tilt_rad,
            ..PourRequest::pour(request_id, 0.0, drink, container)
        }
    }

    /// An abort of request `request_id`.
    pub fn abort(request_id: u64) -> PourRequest {
        PourRequest {
            kind: RequestKind::Abort as u32,
            ..PourRequest::pour(request_id, 0.0, FixedName::EMPTY, FixedName::EMPTY)
        }
    }
}
