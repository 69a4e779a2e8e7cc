//! The stages that watch perception with the can upright, one function
//! each: PrePour (is there a glass to pour into?) and Settling (has the
//! level in it settled?). Each returns the tilt goal it wants, rad.

use super::end_checks::settled_level;
use super::frames::FrameKind;
use super::stage::StageState;
use super::{Controller, MIN_SAMPLES_TO_STOP, STOPPED_RISE_RATE_PER_S, UPRIGHT_RAD};
use shared_types::{Outcome, NS_PER_MS};

/// A top-up's first tilt is this far under the tilt at which the model's
/// can flows again, rad (2 degrees): the pour law, not the initial move,
/// starts the flow.
pub(super) const TOP_UP_UNDER_FLOW_RAD: f64 = 0.034_906_585_039_886_59;

impl Controller {
    /// PrePour: upright until perception shows a transparent container with
    /// a valid level; `since_ns` is the request's tick.
    pub(super) fn pre_pour(&mut self, since_ns: u64, now: u64) -> f64 {
        let c = self.config;
        let timeout_ns = c.prepour_timeout_ms * NS_PER_MS;
        let kind = self.frames.newest_kind();
        if kind == FrameKind::Valid && self.frames.fresh(now, c.estimate_fresh_ms) {
            let Some(level) = self.frames.level(now) else {
                return UPRIGHT_RAD;
            };
            if level.liquid_level >= self.pour.target_level {
                return self.end_pour(self.pour.reached_outcome());
            }
            self.pour.start_tilting(now);
            self.state = StageState::InitialPour;
            return self.first_tilt_rad();
        }
        let last_heard = self.frames.newest_capture_ns().unwrap_or(0).max(since_ns);
        if now.saturating_sub(last_heard) > c.estimate_deadline_ms * NS_PER_MS {
            return self.end_pour(Outcome::PerceptionTimeout);
        }
        let run_done = |run: Option<u64>| {
            run.is_some_and(|s| now.saturating_sub(s.max(since_ns)) >= timeout_ns)
        };
        if kind == FrameKind::NoContainer && run_done(self.frames.absent_since_ns()) {
            self.end_pour(Outcome::NoContainer)
        } else if kind == FrameKind::Opaque && run_done(self.frames.opaque_since_ns()) {
            self.end_pour(Outcome::OpaqueContainer)
        } else if now.saturating_sub(since_ns) >= 2 * timeout_ns {
            // Frames that flicker between kinds, or never a valid level.
            let outcome = match kind {
                FrameKind::NoContainer => Outcome::NoContainer,
                FrameKind::Opaque => Outcome::OpaqueContainer,
                _ => Outcome::PerceptionTimeout,
            };
            self.end_pour(outcome)
        } else {
            UPRIGHT_RAD
        }
    }

    /// Settling: upright since `since_ns`; Finished with the level settled
    /// once it is, after `settle_min_ms`; without at `settle_max_ms` or
    /// when perception goes stale.
    pub(super) fn settling(&mut self, since_ns: u64, now: u64) -> f64 {
        let c = self.config;
        let upright_ns = now.saturating_sub(since_ns);
        if upright_ns >= c.settle_min_ms * NS_PER_MS && self.level_settled(now) {
            if let Some(goal) = self.second_look(now) {
                return goal;
            }
            self.state = StageState::Finished {
                level_settled: true,
            };
        } else if upright_ns >= c.settle_max_ms * NS_PER_MS || self.perception_stale(now) {
            self.state = StageState::Finished {
                level_settled: false,
            };
        }
        UPRIGHT_RAD
    }

    /// The second look, upright and settled, after a pour that ended as
    /// reached (or on levels refused, `end_checks::time_out`): a level
    /// more than `second_look_shortfall` under the target says the first
    /// look, while pouring, was wrong (a false read ended it). The pour
    /// tops up once: InitialPour to a little under the tilt at which the
    /// model's can, with what it still holds, flows again (at least the
    /// initial tilt), then the pour law as before, with every check of a
    /// pour. `Some` tilt goal when it starts.
    fn second_look(&mut self, now: u64) -> Option<f64> {
        let c = self.config;
        let reached = matches!(self.pour.outcome, Outcome::Done | Outcome::ContainerFull)
            || (self.pour.outcome == Outcome::PerceptionTimeout && self.pour.levels_refused);
        if !reached
            || self.pour.topped_up()
            || self.pour.hold_tilt_rad.is_some()
            || c.second_look_shortfall <= 0.0
        {
            return None;
        }
        let level = self.frames.level(now)?;
        if settled_level(&c, &level) >= self.pour.target_level - c.second_look_shortfall {
            return None;
        }
        let kept_ml = (self.can.fill_ml - self.frames.estimator().model_poured_ml()).max(0.0);
        let flows_at_rad = self.can.tilt_for_retained_ml(kept_ml);
        let tilt_rad =
            (flows_at_rad - TOP_UP_UNDER_FLOW_RAD).clamp(c.initial_tilt_rad, c.max_tilt_rad);
        self.pour.start_top_up(now, tilt_rad);
        self.state = StageState::InitialPour;
        Some(tilt_rad)
    }

    /// A fresh valid frame shows the head gone (foam top at most
    /// `settle_head_max` above the liquid) and the level steady (the rate
    /// of a stopped rise). Perception's foam-seen flag does not count: it
    /// stays set on a glass whose head has gone (pour-sim's twin), and
    /// SettleWait's test of a head gone ignores it too.
    fn level_settled(&self, now: u64) -> bool {
        let c = self.config;
        let seen_now = self.frames.newest_kind() == FrameKind::Valid
            && self.frames.fresh(now, c.estimate_fresh_ms);
        let Some(level) = self.frames.level(now).filter(|_| seen_now) else {
            return false;
        };
        level.samples >= MIN_SAMPLES_TO_STOP
            && level.foam_top_level - level.liquid_level <= c.settle_head_max
            && level.rate_per_s.abs() < STOPPED_RISE_RATE_PER_S
    }

    /// No valid estimate within `estimate_deadline_ms`.
    fn perception_stale(&self, now: u64) -> bool {
        self.frames
            .valid_age_ns(now)
            .is_none_or(|age| age > self.config.estimate_deadline_ms * NS_PER_MS)
    }
}
