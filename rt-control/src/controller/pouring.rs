//! The pouring stages, one function each: InitialPour, Pouring,
//! HoldForFoam and SettleWait. Each runs the end checks
//! ([`super::end_checks`]) first and returns the tilt goal it wants, rad.

use super::end_checks::LevelView;
use super::stage::StageState;
use super::{Controller, STOPPED_RISE_RATE_PER_S, UPRIGHT_RAD};
use crate::pour_law::PourLaw;
use shared_types::{Outcome, NS_PER_MS};

/// A settled level this close under the target (fraction of container
/// height) is the target reached: where a hold or the wait for a head ends.
const HOLD_DONE_TOLERANCE: f64 = 0.004;

impl Controller {
    /// InitialPour: the fixed initial tilt, past the dead zone (a top-up's
    /// own, `first_tilt_rad`); the shaper settling there starts Pouring
    /// (`after_motion`).
    pub(super) fn initial_pour(&mut self, now: u64) -> f64 {
        let Some(view) = self.watch(now) else {
            return UPRIGHT_RAD;
        };
        if let Some(goal) = self.level_checks(&view, now) {
            return goal;
        }
        if self.pour.hold_tilt_rad.is_some() {
            return self.calibration_tilt(&view);
        }
        if let Some(goal) = self.hold_when_foam_high(&view, now) {
            return goal;
        }
        self.first_tilt_rad()
    }

    /// Pouring: the pour law.
    pub(super) fn pouring(&mut self, law: PourLaw, now: u64, dt_s: f64) -> f64 {
        let Some(view) = self.watch(now) else {
            return UPRIGHT_RAD;
        };
        self.pour_by_law(law, &view, now, dt_s)
    }

    /// Pouring after the watchdogs (also the first tick of a top-up).
    fn pour_by_law(&mut self, law: PourLaw, view: &LevelView, now: u64, dt_s: f64) -> f64 {
        if let Some(goal) = self.level_checks(view, now) {
            return goal;
        }
        if let Some(goal) = self.hold_when_foam_high(view, now) {
            return goal;
        }
        self.advance_law(law, view, dt_s)
    }

    /// The foam top at the hold level: HoldForFoam, the tilt held where the
    /// shaper can stop.
    fn hold_when_foam_high(&mut self, view: &LevelView, now: u64) -> Option<f64> {
        if !(view.fresh && view.foam >= self.foam_hold_level()) {
            return None;
        }
        let goal_rad = self.shaper.stopping_position_rad().min(self.goal_rad);
        self.state = StageState::HoldForFoam {
            since_ns: now,
            goal_rad,
            last_backoff_ns: None,
        };
        Some(goal_rad)
    }

    /// HoldForFoam: the tilt never rises; foam near the capacity backs it
    /// off; foam below the hold level resumes Pouring.
    pub(super) fn hold_for_foam(
        &mut self,
        since_ns: u64,
        mut goal_rad: f64,
        mut last_backoff_ns: Option<u64>,
        now: u64,
        dt_s: f64,
    ) -> f64 {
        let c = self.config;
        let Some(view) = self.watch(now) else {
            return UPRIGHT_RAD;
        };
        if let Some(goal) = self.level_checks(&view, now) {
            return goal;
        }
        // The liquid at the target within the paper's accuracy, its rise
        // stopped: done, rather than hold for a head that drains for
        // minutes (beer) to let a last few ml through.
        if view.fresh
            && view.settled >= self.pour.target_level - HOLD_DONE_TOLERANCE
            && view.level.rate_per_s.abs() < STOPPED_RISE_RATE_PER_S
        {
            return self.end_pour(self.pour.reached_outcome());
        }
        if now.saturating_sub(since_ns) >= c.foam_hold_max_ms * NS_PER_MS {
            return self.end_pour(Outcome::FoamTimeout);
        }
        let backoff_due = last_backoff_ns
            .is_none_or(|t| now.saturating_sub(t) >= c.foam_backoff_interval_ms * NS_PER_MS);
        if view.fresh
            && view.foam >= c.capacity_level - c.foam_capacity_margin
            && self.shaper.is_settled()
            && backoff_due
        {
            goal_rad = (goal_rad - c.foam_backoff_rad).max(c.pour_min_tilt_rad);
            last_backoff_ns = Some(now);
        }
        // The foam top never falls below the liquid: with the liquid within
        // twice the hysteresis of the target, the foam has to fall only
        // halfway to it, or a can that has stopped pouring at the held tilt
        // would hold forever.
        let hold_level = self.foam_hold_level();
        let hysteresis = c
            .foam_resume_hysteresis
            .min(0.5 * (hold_level - view.liquid))
            .max(0.0);
        if view.fresh && view.foam < hold_level - hysteresis {
            let law = PourLaw::new(goal_rad);
            self.state = StageState::Pouring { law };
            return self.advance_law(law, &view, dt_s);
        }
        self.state = StageState::HoldForFoam {
            since_ns,
            goal_rad,
            last_backoff_ns,
        };
        goal_rad
    }

    /// SettleWait: backed off at the target, the outflow stopped; once the
    /// head is gone or the wait is over, done, or one top-up (Pouring from
    /// this tick on).
    pub(super) fn settle_wait(&mut self, since_ns: u64, goal_rad: f64, now: u64, dt_s: f64) -> f64 {
        let c = self.config;
        let Some(view) = self.watch(now) else {
            return UPRIGHT_RAD;
        };
        let waited = now.saturating_sub(since_ns) >= c.foam_settle_wait_ms * NS_PER_MS;
        if !(view.fresh && (view.foam_gone || waited)) {
            return goal_rad;
        }
        if view.settled >= self.pour.target_level - HOLD_DONE_TOLERANCE {
            return self.end_pour(self.pour.reached_outcome());
        }
        let law = PourLaw::new(self.shaper.position_rad());
        self.state = StageState::Pouring { law };
        self.pour_by_law(law, &view, now, dt_s)
    }

    /// The foam top at which a pour holds: the target plus the headroom a
    /// head may use, at most where foam near the capacity backs the can
    /// off, never below the target.
    fn foam_hold_level(&self) -> f64 {
        let c = self.config;
        (self.pour.target_level + c.foam_headroom)
            .min(c.capacity_level - c.foam_capacity_margin)
            .max(self.pour.target_level)
    }

    /// One tick of the pour law (a PID in cascade form, see `pour_law`):
    /// the settled level toward the target and the foam top toward the hold
    /// level, whichever is ahead. The stage is Pouring.
    fn advance_law(&mut self, mut law: PourLaw, view: &LevelView, dt_s: f64) -> f64 {
        let c = self.config;
        let liquid = PourLaw::shortfall_per_s(
            &c,
            self.pour.target_level - view.settled,
            view.level.rate_per_s,
        );
        let head = PourLaw::shortfall_per_s(
            &c,
            self.foam_hold_level() - view.foam,
            view.level.foam_rate_per_s,
        );
        let goal_rad = law.advance(&c, liquid.min(head), view.fresh, dt_s);
        self.state = StageState::Pouring { law };
        goal_rad
    }
}
