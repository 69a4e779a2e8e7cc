//! ControllerStatus: what rt-control is doing, published at 100 Hz.

use iceoryx2::prelude::*;

/// Stage of the pour (the paper's Algorithm 1), in the order a pour
/// passes through them. rt-control's `controller` module documents what
/// each does and how it ends.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Upright, no request.
    Idle = 0,
    /// Waiting for perception to confirm a transparent container.
    PrePour = 1,
    /// Rotating to the fixed initial angle, past the dead zone.
    InitialPour = 2,
    /// Closed loop: the pour law from level error to tilt.
    Pouring = 3,
    /// The head at its hold level: the tilt stops rising until it sinks.
    HoldForFoam = 4,
    /// At the target with a head still seen: backed off, the outflow
    /// stopped, waiting to observe the level under it (the paper's
    /// wait-to-observe); then done, or one top-up.
    SettleWait = 5,
    /// Bringing the can upright.
    Returning = 6,
    /// Upright after a pour that put liquid in the glass: waiting for the
    /// liquid in flight to land and the head to settle, so that the final
    /// level is the settled one.
    Settling = 7,
    /// Over; `outcome` says how the pour ended, `FLAG_LEVEL_SETTLED`
    /// whether the final level had settled.
    Finished = 8,
    /// A calibration step (`RequestKind::CalibrationStep`): held at the
    /// step's tilt until the outflow has stopped.
    CalibrationHold = 9,
}

impl Stage {
    /// Every stage, in pour order (a calibration step's hold, which takes
    /// Pouring's place, last).
    pub const ALL: [Stage; 10] = [
        Stage::Idle,
        Stage::PrePour,
        Stage::InitialPour,
        Stage::Pouring,
        Stage::HoldForFoam,
        Stage::SettleWait,
        Stage::Returning,
        Stage::Settling,
        Stage::Finished,
        Stage::CalibrationHold,
    ];

    /// The stage for a raw value; `None` for one this layout does not define.
    pub fn from_u32(value: u32) -> Option<Stage> {
        Stage::ALL.get(value as usize).copied()
    }

    /// Lower-case name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Idle => "idle",
            Stage::PrePour => "pre-pour",
            Stage::InitialPour => "initial-pour",
            Stage::Pouring => "pouring",
            Stage::HoldForFoam => "hold-for-foam",
            Stage::SettleWait => "settle-wait",
            Stage::Returning => "returning",
            Stage::Settling => "settling",
            Stage::Finished => "finished",
            Stage::CalibrationHold => "calibration-hold",
        }
    }

    /// The can may be away from upright in this stage.
    pub fn tilting(self) -> bool {
        matches!(
            self,
            Stage::InitialPour
                | Stage::Pouring
                | Stage::HoldForFoam
                | Stage::SettleWait
                | Stage::Returning
                | Stage::CalibrationHold
        )
    }
}

/// How a pour ended (or `Pending` while it runs).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Pending = 0,
    /// The target level was reached.
    Done = 1,
    /// Stopped at the controller's own capacity limit, below the rim.
    ContainerFull = 2,
    /// The can ran dry before the target.
    CanEmpty = 3,
    /// Perception saw no container during the pre-pour checks.
    NoContainer = 4,
    /// The container is not transparent.
    OpaqueContainer = 5,
    /// No valid estimate within the deadline.
    PerceptionTimeout = 6,
    /// The request was malformed (target out of range, unknown kind).
    InvalidRequest = 7,
    /// The operator aborted.
    Aborted = 8,
    /// The robot (or sim) reported a fault.
    RobotFault = 9,
    /// The container disappeared during the pour.
    ContainerLost = 10,
    /// Perception's estimates could not be trusted (refused, from a second
    /// publisher, a flood): `fault` says which.
    PerceptionFault = 11,
    /// Perception reported a camera fault (frozen, black, saturated
    /// images): `fault` says which.
    CameraFault = 12,
    /// The robot's clock stopped mid-request (the robot or its link lost).
    RobotLost = 13,
    /// The head stayed above the hold level for `foam_hold_max_ms`: a
    /// foam that does not come down is not waited on for ever.
    FoamTimeout = 14,
}

impl Outcome {
    /// The outcome for a raw value; `None` for one this layout does not define.
    pub fn from_u32(value: u32) -> Option<Outcome> {
        Some(match value {
            0 => Outcome::Pending,
            1 => Outcome::Done,
            2 => Outcome::ContainerFull,
            3 => Outcome::CanEmpty,
            4 => Outcome::NoContainer,
            5 => Outcome::OpaqueContainer,
            6 => Outcome::PerceptionTimeout,
            7 => Outcome::InvalidRequest,
            8 => Outcome::Aborted,
            9 => Outcome::RobotFault,
            10 => Outcome::ContainerLost,
            11 => Outcome::PerceptionFault,
            12 => Outcome::CameraFault,
            13 => Outcome::RobotLost,
            14 => Outcome::FoamTimeout,
            _ => return None,
        })
    }

    /// The name used in reports and `--json` (`done` or a named failure).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Pending => "pending",
            Outcome::Done => "done",
            Outcome::ContainerFull => "container_full",
            Outcome::CanEmpty => "can_empty",
            Outcome::NoContainer => "no_container",
            Outcome::OpaqueContainer => "opaque_container",
            Outcome::PerceptionTimeout => "perception_timeout",
            Outcome::InvalidRequest => "invalid_request",
            Outcome::Aborted => "aborted",
            Outcome::RobotFault => "robot_fault",
            Outcome::ContainerLost => "container_lost",
            Outcome::PerceptionFault => "perception_fault",
            Outcome::CameraFault => "camera_fault",
            Outcome::RobotLost => "robot_lost",
            Outcome::FoamTimeout => "foam_timeout",
        }
    }

    /// What the outcome means, for the operator's one line.
    pub fn explain(self) -> &'static str {
        match self {
            Outcome::Pending => "not decided yet",
            Outcome::Done => "the target level was reached",
            Outcome::ContainerFull => "stopped at the controller's capacity limit, below the rim",
            Outcome::CanEmpty => "the can ran dry before the target",
            Outcome::NoContainer => "no container was seen under the can",
            Outcome::OpaqueContainer => {
                "the container is not transparent, its level cannot be seen"
            }
            Outcome::PerceptionTimeout => "no valid level estimate came within the deadline",
            Outcome::InvalidRequest => "the request was malformed",
            Outcome::Aborted => "the operator aborted",
            Outcome::RobotFault => "the robot reported a fault",
            Outcome::ContainerLost => "the container disappeared during the pour",
            Outcome::PerceptionFault => "perception's estimates could not be trusted",
            Outcome::CameraFault => "perception reported a camera fault",
            Outcome::RobotLost => "the robot's clock stopped",
            Outcome::FoamTimeout => {
                "the head did not come down within the controller's foam_hold_max_ms"
            }
        }
    }
}

/// rt-control's state, published every 10 ms of robot time.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ControllerStatus")]
pub struct ControllerStatus {
    pub layout_version: u32,
    /// A [`Stage`] as `u32`.
    pub stage: u32,
    /// The request this status is about (0: none yet).
    pub request_id: u64,
    /// Robot clock at this status, ns.
    pub time_ns: u64,
    /// An [`Outcome`] as `u32`.
    pub outcome: u32,
    /// Measured tilt of the can from vertical, rad.
    pub tilt_rad: f32,
    /// Tilt the shaper is heading for, rad.
    pub tilt_goal_rad: f32,
    /// Last level perception reported, fraction of container height.
    pub liquid_level: f32,
    /// Last foam top perception reported, fraction of container height.
    pub foam_top_level: f32,
    /// The controller's cylinder-model estimate of the volume poured so far
    /// (the paper's analytic model at the current tilt), ml.
    pub poured_volume_ml: f32,
    /// Age of the last valid level estimate on the robot clock, ms.
    pub estimate_age_ms: f32,
    /// Time since the pour started (first tilt), ms of robot time.
    pub pour_time_ms: f32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Largest measured tilt of this pour, rad.
    pub max_tilt_rad: f32,
    /// The first [`Fault`](crate::Fault) of this request as `u32` (0: none).
    pub fault: u32,
    /// The controller's level at this tick (its estimator's prediction
    /// between frames, the source it pours by), fraction of the height;
    /// the last valid estimate's before the first frame of a pour.
    pub liquid_level_now: f32,
    /// Robot clock when that fault was first seen, ns (0: none).
    pub fault_time_ns: u64,
    /// How the control process's cycle has kept time since it started.
    pub timing: CycleTiming,
    /// What left the can this pour by the controller's can model, its
    /// expected outflow integrated over the commanded tilt, ml: a
    /// prediction of the poured volume from what the robot knows.
    pub model_poured_ml: f32,
    pub reserved: u32,
}

/// The control cycle's timing since the process started, kept without
/// allocation and published with every status. Wall-clock figures of the
/// host; all zero until the first tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("pour::CycleTiming")]
pub struct CycleTiming {
    /// From the tick's state in hand to its command published (before the
    /// doorbell that wakes the robot), median, us.
    pub compute_p50_us: f32,
    /// ... 99th percentile, us.
    pub compute_p99_us: f32,
    /// ... largest, us.
    pub compute_max_us: f32,
    /// Between two ticks' states arriving, 99th percentile, us (1000 at
    /// the robot's rate; lockstep runs faster).
    pub period_p99_us: f32,
    /// ... largest, us.
    pub period_max_us: f32,
    /// Age of the estimate the controller used, on the robot clock, 99th
    /// percentile over ticks, ms (frame latency plus time since the frame).
    pub estimate_age_p99_ms: f32,
    /// ... largest, ms.
    pub estimate_age_max_ms: f32,
    /// Ticks whose command the robot did not get in time (the robot's own
    /// count of lost commands, summed).
    pub deadline_misses: u32,
}

impl ControllerStatus {
    /// `Finished` after `Settling` ended on a settled level (liquid in
    /// flight landed, no head left, the level steady), not on its deadline
    /// or on a fault: `liquid_level` is then the final level.
    pub const FLAG_LEVEL_SETTLED: u32 = 1 << 0;
    /// The capacity limit cut the requested target.
    pub const FLAG_TARGET_CUT: u32 = 1 << 1;
    /// The control thread runs under SCHED_FIFO.
    pub const FLAG_RT_PRIORITY: u32 = 1 << 2;
    /// The control process's memory is locked (no page faults in the cycle).
    pub const FLAG_MEMORY_LOCKED: u32 = 1 << 3;
    /// The pour topped up once on its second look upright (the level seen
    /// settled after it ended as reached was well under the target).
    pub const FLAG_TOPPED_UP: u32 = 1 << 4;
    /// Every flag this layout version defines.
    pub const FLAGS_KNOWN: u32 = 0b1_1111;

    /// The final level had settled when the pour finished.
    pub fn level_settled(&self) -> bool {
        self.flags & Self::FLAG_LEVEL_SETTLED != 0
    }

    /// The pour topped up on its second look upright.
    pub fn topped_up(&self) -> bool {
        self.flags & Self::FLAG_TOPPED_UP != 0
    }

    /// The stage; `None` for a value this layout does not define.
    pub fn stage(&self) -> Option<Stage> {
        Stage::from_u32(self.stage)
    }

    /// The outcome; `None` for a value this layout does not define.
    pub fn outcome(&self) -> Option<Outcome> {
        Outcome::from_u32(self.outcome)
    }

    /// The first fault of this request; `None` for a value this layout
    /// does not define.
    pub fn fault(&self) -> Option<crate::Fault> {
        crate::Fault::from_u32(self.fault)
    }
}
