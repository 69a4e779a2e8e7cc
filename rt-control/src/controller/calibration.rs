//! A calibration step (`RequestKind::CalibrationStep`, the paper's volume
//! calibration, run by `pour calibrate`): PrePour as for a pour, InitialPour
//! to the step's tilt instead of the initial tilt, then `CalibrationHold`
//! there until the level has not risen by `can_empty_min_rise` for
//! `can_empty_timeout_ms` (the outflow has stopped), then upright and
//! Settling, so the scale is read on a settled glass.
//!
//! The safety rules of a pour hold: the step's target is the capacity
//! limit (reaching it ends the step `ContainerFull`, never a wait for a
//! head), foam near the capacity ends it the same way, and the watchdogs
//! (container lost, perception deadline) run in every tilted stage.

use super::end_checks::LevelView;
use super::pour::Pour;
use super::stage::StageState;
use super::{Controller, UPRIGHT_RAD};
use shared_types::{Outcome, PourRequest, NS_PER_MS};

impl Controller {
    /// Starts a calibration step on `request`, or ends it `InvalidRequest`
    /// when its tilt is not one the controller would command.
    pub(super) fn start_calibration_step(&mut self, request: &PourRequest, now: u64) {
        self.pour = Pour::new(request.request_id);
        self.frames.new_pour();
        let tilt_rad = f64::from(request.hold_tilt_rad);
        if !(tilt_rad > 0.0 && tilt_rad <= self.config.max_tilt_rad) {
            self.end_pour(Outcome::InvalidRequest);
            return;
        }
        self.pour.hold_tilt_rad = Some(tilt_rad);
        self.pour.target_level = self.config.capacity_level - self.config.capacity_margin;
        self.pour.target_cut = true;
        self.state = StageState::PrePour { since_ns: now };
    }

    /// The tilt InitialPour goes to: the calibration step's, a top-up's,
    /// else the configured initial tilt.
    pub(super) fn first_tilt_rad(&self) -> f64 {
        self.pour
            .hold_tilt_rad
            .or(self.pour.top_up_tilt_rad)
            .unwrap_or(self.config.initial_tilt_rad)
    }

    /// The calibration step's tilt, unless foam near the capacity ends the
    /// step (after the level checks, in InitialPour and CalibrationHold).
    pub(super) fn calibration_tilt(&mut self, view: &LevelView) -> f64 {
        let c = self.config;
        if view.fresh && view.foam >= c.capacity_level - c.foam_capacity_margin {
            return self.end_pour(Outcome::ContainerFull);
        }
        self.first_tilt_rad()
    }

    /// CalibrationHold: at the step's tilt until the level stops rising,
    /// then `Done` (upright, Settling).
    pub(super) fn calibration_hold(&mut self, still: Option<(u64, f64)>, now: u64) -> f64 {
        let c = self.config;
        let Some(view) = self.watch(now) else {
            return UPRIGHT_RAD;
        };
        if let Some(goal) = self.level_checks(&view, now) {
            return goal;
        }
        let goal = self.calibration_tilt(&view);
        if self.pour.outcome != Outcome::Pending {
            return goal;
        }
        // The level at the newest frame, without the model's prediction:
        // the model's flow must not keep a stopped outflow going.
        let level = view.level.liquid_at_capture;
        let still = match still {
            Some((since, reference)) if level <= reference + c.can_empty_min_rise => {
                (since, reference)
            }
            _ => (now, level),
        };
        if now.saturating_sub(still.0) >= c.can_empty_timeout_ms * NS_PER_MS {
            return self.end_pour(Outcome::Done);
        }
        self.state = StageState::CalibrationHold { still: Some(still) };
        goal
    }
}
