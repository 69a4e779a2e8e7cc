//! The intra-pour law: a PID from level error to tilt, in cascade form.
//!
//! A can is not a valve: the tilt that gives a flow rises as the can
//! empties, so a fixed map from level error to tilt either crawls (and the
//! slow stream dribbles down the can) or overshoots. Here the level error
//! asks for a level rate, bounded below (no crawling) and above (no
//! dumping), and the tilt goal moves at a speed proportional to the rate
//! error. Unrolled, that is a PID on the level error: the tilt's integral of
//! the rate error is a proportional term on the level, and the integral of
//! the asked-for rate is the integral term; the bounds are its anti-windup.
//!
//! Under a head, the foam top has a limit of its own (where the pour must
//! hold for it) and rises faster than the liquid: each level asks for its
//! rate, and the one furthest ahead of what it asked for sets the goal's
//! speed (the smaller shortfall), so the foam top slows toward its limit
//! as the liquid does toward the target.

use crate::ControllerConfig;

/// State of the law between ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PourLaw {
    goal_rad: f64,
}

impl PourLaw {
    /// The law starting from tilt `goal_rad` (where the initial pour ended).
    pub fn new(goal_rad: f64) -> PourLaw {
        PourLaw { goal_rad }
    }

    /// The current tilt goal, rad.
    pub fn goal_rad(&self) -> f64 {
        self.goal_rad
    }

    /// The level rate the law asks for at a level error, fraction/s.
    pub fn asked_rate_per_s(config: &ControllerConfig, error: f64) -> f64 {
        (config.approach_gain_per_s * error).clamp(config.rate_min_per_s, config.rate_max_per_s)
    }

    /// How much faster than measured a level should rise, fraction/s: the
    /// rate asked for at `error` (goal - level) less the measured
    /// `rate_per_s`.
    pub fn shortfall_per_s(config: &ControllerConfig, error: f64, rate_per_s: f64) -> f64 {
        Self::asked_rate_per_s(config, error) - rate_per_s
    }

    /// Advances the goal by `dt_s` given the level error (target - level,
    /// fraction) and the measured level rate (fraction/s). On stale data
    /// (`fresh` false) the goal holds: it never moves toward pouring then.
    pub fn update(
        &mut self,
        config: &ControllerConfig,
        error: f64,
        rate_per_s: f64,
        fresh: bool,
        dt_s: f64,
    ) -> f64 {
        let shortfall = Self::shortfall_per_s(config, error, rate_per_s);
        self.advance(config, shortfall, fresh, dt_s)
    }

    /// Advances the goal by `dt_s` for a rate shortfall (fraction/s; the
    /// smallest over the levels that must each approach their own limit,
    /// see [`PourLaw::shortfall_per_s`]). On stale data the goal holds.
    pub fn advance(
        &mut self,
        config: &ControllerConfig,
        shortfall_per_s: f64,
        fresh: bool,
        dt_s: f64,
    ) -> f64 {
        if fresh {
            let speed = (config.tilt_rate_gain_rad * shortfall_per_s).clamp(
                -config.tilt_goal_speed_max_rad_s,
                config.tilt_goal_speed_max_rad_s,
            );
            self.goal_rad =
                (self.goal_rad + speed * dt_s).clamp(config.pour_min_tilt_rad, config.max_tilt_rad);
        }
        self.goal_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pour_law_rate_bounds_work() {
        let c = ControllerConfig::default();
        assert_eq!(PourLaw::asked_rate_per_s(&c, 0.5), c.rate_max_per_s);
        assert_eq!(PourLaw::asked_rate_per_s(&c, 0.001), c.rate_min_per_s);
    }

    #[test]
    fn pour_law_tilts_further_when_too_slow_works() {
        let c = ControllerConfig::default();
        let mut law = PourLaw::new(c.initial_tilt_rad);
        let goal = law.update(&c, 0.3, 0.0, true, 0.1);
        assert!(goal > c.initial_tilt_rad);
        let mut law = PourLaw::new(c.initial_tilt_rad);
        let goal = law.update(&c, 0.3, 0.5, true, 0.1);
        assert!(goal < c.initial_tilt_rad);
    }

    #[test]
    fn pour_law_stale_data_holds_works() {
        let c = ControllerConfig::default();
        let mut law = PourLaw::new(1.0);
        assert_eq!(law.update(&c, 0.3, 0.0, false, 0.1), 1.0);
    }
}
