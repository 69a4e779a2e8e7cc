//! The checks that end a pour in every pouring stage (module doc of
//! [`crate::controller`]): container lost, perception deadline, target
//! reached (or the wait for a head first), can empty. Each check that ends
//! the pour returns the can upright through `end_pour`.

use super::frames::FrameKind;
use super::stage::StageState;
use super::{Controller, MIN_SAMPLES_TO_STOP, STOPPED_RISE_RATE_PER_S};
use crate::config::ControllerConfig;
use crate::level_estimator::LevelNow;
use shared_types::{Outcome, NS_PER_MS};

/// Within this of the largest tilt counts as "at the largest tilt", rad
/// (1 degree).
const AT_MAX_TILT_RAD: f64 = 0.017_453_292_519_943_295;

/// The levels at this tick, as the pouring stages decide on them.
#[derive(Debug, Clone, Copy)]
pub(super) struct LevelView {
    /// The levels from the level source, at this tick.
    pub level: LevelNow,
    /// The newest valid estimate is fresh: the tilt may rise on it.
    pub fresh: bool,
    /// Liquid level predicted at this tick, fraction of container height.
    pub liquid: f64,
    /// Foam top predicted at this tick, never below the liquid.
    pub foam: f64,
    /// Where the liquid will stand once the head has come down.
    pub settled: f64,
    /// A head is seen: tall, or too thin to see the liquid under it.
    pub head_seen: bool,
    /// The head is all but gone and the liquid's read has stopped moving.
    pub foam_gone: bool,
}

impl Controller {
    /// The watchdogs that need no level: the container missing for
    /// `container_lost_ms` ends the pour with `ContainerLost`, no valid
    /// estimate for `estimate_deadline_ms` with `PerceptionTimeout`. `None`
    /// when one of them ended it; else the levels at this tick.
    pub(super) fn watch(&mut self, now: u64) -> Option<LevelView> {
        let c = self.config;
        if self
            .frames
            .absent_since_ns()
            .is_some_and(|s| now.saturating_sub(s) > c.container_lost_ms * NS_PER_MS)
        {
            self.end_pour(Outcome::ContainerLost);
            return None;
        }
        let (Some(age_ns), Some(level)) = (self.frames.valid_age_ns(now), self.frames.level(now))
        else {
            self.time_out(now);
            return None;
        };
        if age_ns > c.estimate_deadline_ms * NS_PER_MS {
            self.time_out(now);
            return None;
        }
        let liquid = level.liquid_level;
        let foam = level.foam_top_level;
        let head_seen = foam - liquid > c.head_seen || self.frames.thin_head_seen();
        // Even a low head can bias the liquid read under it (the read then
        // sinks as the head does): the wait ends when the head is all but
        // gone and the liquid's read has stopped moving.
        let foam_gone =
            foam - liquid <= 0.25 * c.head_seen && level.rate_per_s.abs() < STOPPED_RISE_RATE_PER_S;
        Some(LevelView {
            level,
            fresh: self.frames.fresh(now, c.estimate_fresh_ms),
            liquid,
            foam,
            settled: settled_level(&c, &level),
            head_seen,
            foam_gone,
        })
    }

    /// No valid estimate within the deadline: `PerceptionTimeout`. When
    /// valid levels kept coming and the level source refused them (a level
    /// that drops under a false high read, which while pouring is a misread
    /// however often it repeats), perception is alive: the pour settles
    /// upright and takes its second look (`upright::second_look`), where
    /// a level seen without a stream or the arm in view decides.
    fn time_out(&mut self, now: u64) {
        let deadline_ns = self.config.estimate_deadline_ms * NS_PER_MS;
        self.pour.levels_refused = self.config.second_look_shortfall > 0.0
            && self.frames.newest_kind() == FrameKind::Valid
            && self
                .frames
                .newest_capture_ns()
                .is_some_and(|t| now.saturating_sub(t) <= deadline_ns);
        self.end_pour(Outcome::PerceptionTimeout);
    }

    /// The checks on the level, in InitialPour, Pouring and HoldForFoam (and
    /// a top-up's first tick): the target reached, the can empty. `Some`
    /// goal when one of them ended the pour or started SettleWait.
    pub(super) fn level_checks(&mut self, view: &LevelView, now: u64) -> Option<f64> {
        if let Some(goal) = self.at_target(view, now) {
            return Some(goal);
        }
        if self.can_empty(now, view.level.liquid_at_capture) {
            return Some(self.end_pour(Outcome::CanEmpty));
        }
        None
    }

    /// The predicted settled level + rate * lookahead at the target: done,
    /// or first, once per pour, SettleWait while a head is seen.
    fn at_target(&mut self, view: &LevelView, now: u64) -> Option<f64> {
        let c = self.config;
        let lookahead_s = c.stop_lookahead_ms as f64 * 1e-3;
        // Levels on one or two frames (just after a restart) do not end a
        // pour.
        let reached = view.level.samples >= MIN_SAMPLES_TO_STOP
            && view.settled
                + view
                    .level
                    .rate_per_s
                    .clamp(0.0, c.estimator.rise_rate_max_per_s)
                    * lookahead_s
                >= self.pour.target_level;
        if !reached {
            return None;
        }
        // A calibration step's target is the capacity limit: reaching it
        // ends the step at once, head or not.
        let wait_for_head = view.fresh
            && view.head_seen
            && !self.pour.waited_for_head
            && c.foam_settle_wait_ms > 0
            && self.pour.hold_tilt_rad.is_none();
        if wait_for_head {
            self.pour.waited_for_head = true;
            let goal_rad = c.pour_min_tilt_rad.min(self.shaper.position_rad());
            self.state = StageState::SettleWait {
                since_ns: now,
                goal_rad,
            };
            return Some(goal_rad);
        }
        Some(self.end_pour(self.pour.reached_outcome()))
    }

    /// At the largest tilt (in Pouring or HoldForFoam) with no rise of
    /// `can_empty_min_rise` for `can_empty_timeout_ms`.
    fn can_empty(&mut self, now: u64, level: f64) -> bool {
        let c = self.config;
        let at_max = matches!(
            self.state,
            StageState::Pouring { .. } | StageState::HoldForFoam { .. }
        ) && self.shaper.position_rad() >= c.max_tilt_rad - AT_MAX_TILT_RAD;
        if !at_max {
            self.pour.at_max_since = None;
            return false;
        }
        match self.pour.at_max_since {
            Some((_, reference)) if level > reference + c.can_empty_min_rise => {
                self.pour.at_max_since = Some((now, level));
                false
            }
            Some((since, _)) => now.saturating_sub(since) >= c.can_empty_timeout_ms * NS_PER_MS,
            None => {
                self.pour.at_max_since = Some((now, level));
                false
            }
        }
    }
}

/// Where the liquid will stand once the head has come down: the liquid
/// plus the share of the foam above it that is liquid.
pub(super) fn settled_level(c: &ControllerConfig, level: &LevelNow) -> f64 {
    let head = (level.foam_top_level - level.liquid_level).max(0.0);
    level.liquid_level + c.foam_liquid_fraction * head
}
