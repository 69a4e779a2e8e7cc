//! `StageState`: the controller's stage with the timers and data that belong
//! to it alone. What outlives a stage belongs to the pour ([`super::pour`]).

use crate::pour_law::PourLaw;
use shared_types::Stage;

/// One variant per [`Stage`], in the same order; the module doc of
/// [`crate::controller`] says what each does and how it ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum StageState {
    Idle,
    /// Checking the container since the request, robot clock ns.
    PrePour {
        since_ns: u64,
    },
    InitialPour,
    /// The pour law, which carries the tilt goal from tick to tick.
    Pouring {
        law: PourLaw,
    },
    /// Holding since `since_ns`: the tilt goal held, rad, and when foam
    /// near the capacity last backed it off (`None`: not in this hold).
    HoldForFoam {
        since_ns: u64,
        goal_rad: f64,
        last_backoff_ns: Option<u64>,
    },
    /// Backed off at the target since `since_ns`, holding `goal_rad`.
    SettleWait {
        since_ns: u64,
        goal_rad: f64,
    },
    Returning,
    /// Upright since `since_ns`, robot clock ns.
    Settling {
        since_ns: u64,
    },
    /// `level_settled`: Settling ended on a settled level (the status's
    /// `FLAG_LEVEL_SETTLED`).
    Finished {
        level_settled: bool,
    },
    /// A calibration step held at its tilt; `still`: since when (robot
    /// clock ns) the level has not risen, and the level it is measured
    /// from (`None` before the first tick).
    CalibrationHold {
        still: Option<(u64, f64)>,
    },
}

impl StageState {
    /// The stage as published.
    pub(super) fn stage(self) -> Stage {
        match self {
            StageState::Idle => Stage::Idle,
            StageState::PrePour { .. } => Stage::PrePour,
            StageState::InitialPour => Stage::InitialPour,
            StageState::Pouring { .. } => Stage::Pouring,
            StageState::HoldForFoam { .. } => Stage::HoldForFoam,
            StageState::SettleWait { .. } => Stage::SettleWait,
            StageState::Returning => Stage::Returning,
            StageState::Settling { .. } => Stage::Settling,
            StageState::Finished { .. } => Stage::Finished,
            StageState::CalibrationHold { .. } => Stage::CalibrationHold,
        }
    }

    /// The stages in which the can is meant to pour (tilted past the lip, or
    /// held there): the safety rules on stale data apply.
    pub(super) fn pours(self) -> bool {
        matches!(
            self,
            StageState::InitialPour
                | StageState::Pouring { .. }
                | StageState::HoldForFoam { .. }
                | StageState::SettleWait { .. }
                | StageState::CalibrationHold { .. }
        )
    }

    /// Between a pour request and the decision to end it: an `Abort` returns
    /// the can upright.
    pub(super) fn aborts_to_returning(self) -> bool {
        matches!(self, StageState::PrePour { .. }) || self.pours()
    }

    /// No pour in progress: a new request starts.
    pub(super) fn takes_request(self) -> bool {
        matches!(self, StageState::Idle | StageState::Finished { .. })
    }
}
