//! `ControllerConfig`: every gain, limit and timeout of the controller,
//! parsed once (TOML, serde) and validated before the 1 kHz loop starts.
//!
//! Angles are tilt from vertical (0 = upright), levels fractions of the
//! container height, durations milliseconds of robot time.

use crate::can_model::CanModel;
use crate::joint::{
    Q7_ACCELERATION_LIMIT_RAD_S2, Q7_JERK_LIMIT_RAD_S3, Q7_MAX_RAD, Q7_VELOCITY_LIMIT_RAD_S,
    UPRIGHT_Q7_RAD,
};
use crate::level_estimator::EstimatorConfig;
use crate::shaper::ShaperLimits;
use serde::{Deserialize, Serialize};

/// Most of a joint limit the shaper may use: libfranka's own rate limiter
/// and the robot's reflexes must never have to act on a setpoint.
const JOINT_LIMIT_SHARE: f64 = 0.9;
/// Joint 7 range kept free beyond the largest tilt, rad (about 3 degrees):
/// tracking error and the return motion must not touch the joint's stop.
const Q7_STOP_MARGIN_RAD: f64 = 0.05;

/// Controller parameters. Missing keys take their defaults; unknown keys are
/// an error (a misspelt gain must not silently fall back).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Tilt of the initial pour, rad (55 deg, the paper: past the ~29 deg
    /// dead zone of a full can, it delivers ~100 ml at once).
    pub initial_tilt_rad: f64,
    /// Largest tilt ever commanded, rad (115 deg: a can is empty by then;
    /// upright is q7 = pi/4, so this is q7 = 2.79 rad, inside the 2.90 stop).
    pub max_tilt_rad: f64,
    /// Smallest tilt the PID may ask for while pouring, rad (45 deg, initial
    /// tilt - 10 deg: low enough to stop the flow, without a full return).
    pub pour_min_tilt_rad: f64,
    /// The pour law is a PID in cascade form (see `pour_law`): the level
    /// error asks for a level rate, and the tilt goal moves until the
    /// measured rate matches it. Asked-for rate per unit level error, 1/s
    /// (1.2: 10 % short of the target asks for 12 %/s, so the last 5 %
    /// come in at the minimum rate).
    pub approach_gain_per_s: f64,
    /// Slowest level rate asked for while pouring, fraction of container
    /// height per s (0.03: ~10 ml/s into the paper's cup; slower, the stream
    /// clings to the can and dribbles outside the cup).
    pub rate_min_per_s: f64,
    /// Fastest level rate asked for, fraction per s (0.12: ~40 ml/s, below a
    /// can's glugging limit, and slow enough for a 60 Hz camera to follow).
    pub rate_max_per_s: f64,
    /// Tilt goal speed per unit of rate error, rad (2.0: 1 %/s short moves
    /// the goal 1.1 deg/s; the plant's gain is ~0.5 per rad, so the loop
    /// crosses over near 1 rad/s, well below the ~0.5 s of loop delay).
    pub tilt_rate_gain_rad: f64,
    /// Fastest the tilt goal may move under the pour law, rad/s (0.35).
    pub tilt_goal_speed_max_rad_s: f64,
    /// Stop when the predicted level plus rate * this reaches the target, ms
    /// (150 ms: a can's flow stops within a few degrees of the return, about
    /// 0.1 s at the shaper's limits, and liquid in flight from lip to cup
    /// lands ~0.15 s after the stop, while the level's rate lags the
    /// falling flow at the end; measured on pour-sim, see BENCHMARKS.md; the
    /// perception latency is already undone by predicting the level at the
    /// present tick).
    pub stop_lookahead_ms: u64,
    /// The controller's own capacity limit, fraction of container height
    /// (0.92: a rim margin for foam and slosh), never exceeded whatever the
    /// requested target.
    pub capacity_level: f64,
    /// A target at or above the capacity aims this much below it, fraction
    /// (0.01: the paper's final-level spread is ~1 %, so the limit holds).
    pub capacity_margin: f64,
    /// An estimate younger than this is fresh; older, the tilt goal may only
    /// hold or decrease, ms (80: a 30 Hz frame period, 33 ms, plus up to
    /// ~45 ms of perception latency).
    pub estimate_fresh_ms: u64,
    /// An estimate older than this ends the pour (PerceptionTimeout) and
    /// brings the can upright, ms (150: several lost frames at 30-60 Hz).
    pub estimate_deadline_ms: u64,
    /// No container (or an opaque one) seen consistently this long before
    /// the pour ends it with NoContainer (OpaqueContainer), ms (1500: rides
    /// over a hand passing by, short enough for a dialogue).
    pub prepour_timeout_ms: u64,
    /// At the largest tilt with no level rise this long: CanEmpty, ms (3000:
    /// the last drips of a can take a couple of seconds).
    pub can_empty_timeout_ms: u64,
    /// A rise smaller than this is no rise for CanEmpty, fraction (0.005:
    /// above perception noise, below a drip stream's few seconds).
    pub can_empty_min_rise: f64,
    /// Container not seen for longer than this during a pour: ContainerLost,
    /// ms (100: six frames at 60 Hz, before the 150 ms perception deadline).
    pub container_lost_ms: u64,
    /// Back-off of the tilt when foam nears the capacity while holding, rad
    /// (3 deg: below the largest tilt reached, a can stops pouring).
    pub foam_backoff_rad: f64,
    /// Foam top within this of the capacity triggers a back-off, fraction
    /// (0.03: foam keeps rising for a moment after the flow stops).
    pub foam_capacity_margin: f64,
    /// Foam must fall this far below the target to resume pouring, fraction
    /// (0.01: hysteresis against toggling on perception noise), or halfway
    /// to the liquid where that is nearer (foam never falls below it).
    pub foam_resume_hysteresis: f64,
    /// Least time between two foam back-offs, ms (500: lets the foam answer
    /// the previous one).
    pub foam_backoff_interval_ms: u64,
    /// How far the foam top may stand above the target before the pour holds
    /// for it, fraction (1.0: up to `capacity_level - foam_capacity_margin`).
    /// The paper holds at the target itself (0.0) because its segmentation
    /// cannot see the liquid under a head. Perception here reads the
    /// liquid's front edge under the foam and the pour ends on the settled
    /// level (see `foam_liquid_fraction`), so a head only has to fit in the
    /// glass; waiting for a beer's head to sink under the target took minutes.
    pub foam_headroom: f64,
    /// Longest one HoldForFoam may last, ms (300000: a lager's head at the
    /// hold level comes down with a time constant of 40-300 s, so minutes
    /// are normal; a head that has not come down in five is a foam (or a
    /// reading of one) that will not, and the pour ends `FoamTimeout`
    /// with the can upright, before the launcher's 480 s cap).
    pub foam_hold_max_ms: u64,
    /// At the target with a head still seen (taller than `head_seen`), the
    /// can backs off to `pour_min_tilt_rad` (the outflow stops) and waits
    /// this long at most for the head to come down, then finishes or tops
    /// up on what it sees, ms (8000: a soda's head, 2-4 s of time constant,
    /// is down to a tenth; a beer's is not, and its settled level counts).
    /// The paper's wait-to-observe: under a thin head the liquid's edge is
    /// hard to see, and a bowl's shallow level needs it. 0: no wait.
    pub foam_settle_wait_ms: u64,
    /// A head taller than this is seen, fraction (0.01: below it the liquid
    /// under it reads within the 2 % a pour is allowed).
    pub head_seen: f64,
    /// Share of a head's height that is liquid and comes down as the foam
    /// collapses (0.1: wet soda and beer foam hold 5-15 %). The scale
    /// weighs it already: the pour ends when the liquid plus this share of
    /// the foam above it reaches the target, not the liquid alone (under
    /// a long-lived head the difference is a few % of the glass).
    pub foam_liquid_fraction: f64,
    /// Upright after a pour (Settling), the least time before the level may
    /// count as settled, ms (3000: the liquid in flight from the lip and the
    /// drips off the can land within it; the launcher waited 3 s).
    pub settle_min_ms: u64,
    /// Longest Settling, ms (60000: the launcher's old cap; a beer's head
    /// can stand for minutes, and the pour must end): the pour then
    /// finishes without `FLAG_LEVEL_SETTLED`.
    pub settle_max_ms: u64,
    /// A head no taller than this is gone for Settling, fraction (0.0025:
    /// a quarter of `head_seen`, as in the wait to observe; under a pixel
    /// row, ~0.3 % of a cup).
    pub settle_head_max: f64,
    /// Upright and settled after a pour that ended on the target reached
    /// (or timed out on valid levels refused as drops), a level this far
    /// under the target is a second look that disagrees with the first:
    /// the pour tops up once, fraction (0.03). Perception sees the glass
    /// best upright, with no stream, can or arm shadow in view; a false
    /// read while pouring (camera 2's arm shadow) ends a pour as reached at
    /// a tenth of its target, and the settled read after it is right to a
    /// percent (BENCHMARKS.md, "A second look upright"). A pour that lands
    /// normally is within 1-1.5 % of its target upright, so 3 % is twice
    /// that. 0: never top up (and a timeout ends as before).
    pub second_look_shortfall: f64,
    /// Shaper velocity limit, rad/s (1.2: 46 % of joint 7's 2.61; 55 deg in
    /// about a second, gentle on the liquid in the can).
    pub velocity_limit_rad_s: f64,
    /// Shaper acceleration limit, rad/s^2 (6: 30 % of joint 7's 20; no
    /// slosh out of the can when the tilt starts or stops).
    pub acceleration_limit_rad_s2: f64,
    /// Shaper jerk limit, rad/s^3 (300: 3 % of joint 7's 10000; 20 ms
    /// acceleration ramps, smooth enough for a position-controlled wrist).
    pub jerk_limit_rad_s3: f64,
    /// Length of the level filter's least-squares window, ms (300: ~18
    /// frames at 60 Hz, averages the noise while following the flow).
    pub filter_window_ms: u64,
    /// Period of the status message, ms of robot time (10: 100 Hz).
    pub status_period_ms: u64,
    /// Which levels the pour law and the end checks act on (both are kept
    /// up to date every tick; see `LevelSource`).
    pub level_source: LevelSource,
    /// The level estimator's figures (`[estimator]`).
    pub estimator: EstimatorConfig,
    /// The source can, for the poured-volume estimate and the estimator's
    /// expected flow.
    pub can: CanModel,
}

/// Where the controller's levels between frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LevelSource {
    /// The Kalman filter with the can model's flow as input, fused at each
    /// frame's capture time (`level_estimator`).
    Estimator,
    /// The least-squares line over the last `filter_window_ms` of frames,
    /// extrapolated (`level_filter`).
    Fit,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            initial_tilt_rad: 55f64.to_radians(),
            max_tilt_rad: 115f64.to_radians(),
            pour_min_tilt_rad: 45f64.to_radians(),
            approach_gain_per_s: 1.2,
            rate_min_per_s: 0.03,
            rate_max_per_s: 0.12,
            tilt_rate_gain_rad: 2.0,
            tilt_goal_speed_max_rad_s: 0.35,
            stop_lookahead_ms: 150,
            capacity_level: 0.92,
            capacity_margin: 0.01,
            estimate_fresh_ms: 80,
            estimate_deadline_ms: 150,
            prepour_timeout_ms: 1500,
            can_empty_timeout_ms: 3000,
            can_empty_min_rise: 0.005,
            container_lost_ms: 100,
            foam_backoff_rad: 3f64.to_radians(),
            foam_capacity_margin: 0.03,
            foam_resume_hysteresis: 0.01,
            foam_backoff_interval_ms: 500,
            foam_headroom: 1.0,
            foam_hold_max_ms: 300_000,
            foam_settle_wait_ms: 8000,
            head_seen: 0.01,
            foam_liquid_fraction: 0.1,
            settle_min_ms: 3000,
            settle_max_ms: 60_000,
            settle_head_max: 0.0025,
            second_look_shortfall: 0.03,
            velocity_limit_rad_s: 1.2,
            acceleration_limit_rad_s2: 6.0,
            jerk_limit_rad_s3: 300.0,
            filter_window_ms: 300,
            status_period_ms: 10,
            level_source: LevelSource::Estimator,
            estimator: EstimatorConfig::default(),
            can: CanModel::SODA_355_ML,
        }
    }
}

/// Why a configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A value lies outside its allowed range (or is not a number).
    #[error("{key} = {value} is outside the allowed range [{min}, {max}]")]
    OutOfRange {
        key: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// Two values are in the wrong order.
    #[error("{key} = {value} must be less than {other} = {other_value}")]
    NotLess {
        key: &'static str,
        value: f64,
        other: &'static str,
        other_value: f64,
    },
}

/// Why a configuration file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The text is not TOML of this shape.
    #[error("controller config: {0}")]
    Parse(#[from] toml::de::Error),
    /// A value is out of range.
    #[error("controller config: {0}")]
    Invalid(#[from] ConfigError),
}

fn check(key: &'static str, value: f64, min: f64, max: f64) -> Result<(), ConfigError> {
    // Written so that NaN fails.
    if value >= min && value <= max {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key,
            value,
            min,
            max,
        })
    }
}

fn check_ms(key: &'static str, value: u64, min: u64, max: u64) -> Result<(), ConfigError> {
    check(key, value as f64, min as f64, max as f64)
}

fn less(
    key: &'static str,
    value: f64,
    other: &'static str,
    other_value: f64,
) -> Result<(), ConfigError> {
    if value < other_value {
        Ok(())
    } else {
        Err(ConfigError::NotLess {
            key,
            value,
            other,
            other_value,
        })
    }
}

impl ControllerConfig {
    /// Parses TOML (missing keys default) and validates it.
    pub fn from_toml_str(text: &str) -> Result<ControllerConfig, LoadError> {
        let config: ControllerConfig = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// `Ok` when every value is in range and consistent with the others;
    /// the error names the first key that is not.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let deg = f64::to_radians;
        let max_tilt_allowed = Q7_MAX_RAD - Q7_STOP_MARGIN_RAD - UPRIGHT_Q7_RAD;
        check(
            "initial_tilt_rad",
            self.initial_tilt_rad,
            deg(30.0),
            deg(80.0),
        )?;
        check(
            "max_tilt_rad",
            self.max_tilt_rad,
            deg(60.0),
            max_tilt_allowed,
        )?;
        check(
            "pour_min_tilt_rad",
            self.pour_min_tilt_rad,
            deg(20.0),
            deg(80.0),
        )?;
        less(
            "pour_min_tilt_rad",
            self.pour_min_tilt_rad,
            "initial_tilt_rad",
            self.initial_tilt_rad,
        )?;
        less(
            "initial_tilt_rad",
            self.initial_tilt_rad,
            "max_tilt_rad",
            self.max_tilt_rad,
        )?;
        check("approach_gain_per_s", self.approach_gain_per_s, 0.01, 20.0)?;
        check("rate_min_per_s", self.rate_min_per_s, 0.0, 1.0)?;
        check("rate_max_per_s", self.rate_max_per_s, 0.001, 1.0)?;
        less(
            "rate_min_per_s",
            self.rate_min_per_s,
            "rate_max_per_s",
            self.rate_max_per_s,
        )?;
        check("tilt_rate_gain_rad", self.tilt_rate_gain_rad, 0.0, 50.0)?;
        check(
            "tilt_goal_speed_max_rad_s",
            self.tilt_goal_speed_max_rad_s,
            0.01,
            2.0,
        )?;
        check_ms("stop_lookahead_ms", self.stop_lookahead_ms, 0, 3000)?;
        check("capacity_level", self.capacity_level, 0.1, 1.0)?;
        check("capacity_margin", self.capacity_margin, 0.0, 0.1)?;
        check_ms("estimate_fresh_ms", self.estimate_fresh_ms, 5, 1000)?;
        check_ms("estimate_deadline_ms", self.estimate_deadline_ms, 10, 2000)?;
        less(
            "estimate_fresh_ms",
            self.estimate_fresh_ms as f64,
            "estimate_deadline_ms",
            self.estimate_deadline_ms as f64,
        )?;
        check_ms("prepour_timeout_ms", self.prepour_timeout_ms, 100, 30_000)?;
        check_ms(
            "can_empty_timeout_ms",
            self.can_empty_timeout_ms,
            500,
            60_000,
        )?;
        check("can_empty_min_rise", self.can_empty_min_rise, 0.0, 0.1)?;
        check_ms("container_lost_ms", self.container_lost_ms, 0, 2000)?;
        check("foam_backoff_rad", self.foam_backoff_rad, 0.0, deg(20.0))?;
        check("foam_capacity_margin", self.foam_capacity_margin, 0.0, 0.2)?;
        check(
            "foam_resume_hysteresis",
            self.foam_resume_hysteresis,
            0.0,
            0.1,
        )?;
        check_ms(
            "foam_backoff_interval_ms",
            self.foam_backoff_interval_ms,
            0,
            10_000,
        )?;
        check("foam_headroom", self.foam_headroom, 0.0, 1.0)?;
        check_ms("foam_hold_max_ms", self.foam_hold_max_ms, 1000, 400_000)?;
        check_ms("foam_settle_wait_ms", self.foam_settle_wait_ms, 0, 120_000)?;
        check("head_seen", self.head_seen, 0.0, 0.2)?;
        check("foam_liquid_fraction", self.foam_liquid_fraction, 0.0, 0.5)?;
        check_ms("settle_min_ms", self.settle_min_ms, 0, 60_000)?;
        check_ms("settle_max_ms", self.settle_max_ms, 100, 600_000)?;
        less(
            "settle_min_ms",
            self.settle_min_ms as f64,
            "settle_max_ms",
            self.settle_max_ms as f64,
        )?;
        check("settle_head_max", self.settle_head_max, 0.0, 0.1)?;
        check(
            "second_look_shortfall",
            self.second_look_shortfall,
            0.0,
            0.5,
        )?;
        check(
            "velocity_limit_rad_s",
            self.velocity_limit_rad_s,
            0.01,
            JOINT_LIMIT_SHARE * Q7_VELOCITY_LIMIT_RAD_S,
        )?;
        check(
            "acceleration_limit_rad_s2",
            self.acceleration_limit_rad_s2,
            0.1,
            JOINT_LIMIT_SHARE * Q7_ACCELERATION_LIMIT_RAD_S2,
        )?;
        check(
            "jerk_limit_rad_s3",
            self.jerk_limit_rad_s3,
            1.0,
            JOINT_LIMIT_SHARE * Q7_JERK_LIMIT_RAD_S3,
        )?;
        check_ms("filter_window_ms", self.filter_window_ms, 20, 1000)?;
        check_ms("status_period_ms", self.status_period_ms, 1, 1000)?;
        let e = &self.estimator;
        check_ms("estimator.drain_time_ms", e.drain_time_ms, 50, 20_000)?;
        // The fall and the deadline must fit in the estimator's history.
        check_ms("estimator.fall_time_ms", e.fall_time_ms, 0, 300)?;
        check("estimator.liquid_noise", e.liquid_noise, 1e-5, 0.1)?;
        check("estimator.foam_noise", e.foam_noise, 1e-5, 0.1)?;
        check("estimator.noise_max", e.noise_max, 0.0, 0.1)?;
        check(
            "estimator.restart_confidence_min",
            e.restart_confidence_min,
            0.0,
            1.0,
        )?;
        check_ms("estimator.unsure_alive_ms", e.unsure_alive_ms, 0, 2000)?;
        check(
            "estimator.liquid_rate_noise",
            e.liquid_rate_noise,
            1e-5,
            1.0,
        )?;
        check("estimator.foam_rate_noise", e.foam_rate_noise, 1e-5, 1.0)?;
        check(
            "estimator.liquid_rate_noise_still",
            e.liquid_rate_noise_still,
            1e-5,
            1.0,
        )?;
        check(
            "estimator.foam_rate_noise_still",
            e.foam_rate_noise_still,
            1e-5,
            1.0,
        )?;
        check_ms("estimator.gain_memory_ms", e.gain_memory_ms, 100, 60_000)?;
        check(
            "estimator.rise_rate_max_per_s",
            e.rise_rate_max_per_s,
            0.05,
            5.0,
        )?;
        less(
            "rate_max_per_s",
            self.rate_max_per_s,
            "estimator.rise_rate_max_per_s",
            e.rise_rate_max_per_s,
        )?;
        check("can.radius_mm", self.can.radius_mm, 10.0, 100.0)?;
        check("can.height_mm", self.can.height_mm, 20.0, 400.0)?;
        check("can.fill_ml", self.can.fill_ml, 0.0, self.can.capacity_ml())
    }

    /// The shaper's limits.
    pub fn shaper_limits(&self) -> ShaperLimits {
        ShaperLimits {
            velocity_rad_s: self.velocity_limit_rad_s,
            acceleration_rad_s2: self.acceleration_limit_rad_s2,
            jerk_rad_s3: self.jerk_limit_rad_s3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_default_is_valid_works() {
        assert_eq!(ControllerConfig::default().validate(), Ok(()));
    }

    #[test]
    fn config_partial_toml_works() {
        let c = ControllerConfig::from_toml_str(
            "approach_gain_per_s = 0.8\n[can]\nradius_mm = 33.0\nheight_mm = 122.0\nfill_ml = 300.0\n",
        )
        .unwrap();
        assert_eq!(c.approach_gain_per_s, 0.8);
        assert_eq!(c.can.fill_ml, 300.0);
        assert_eq!(c.max_tilt_rad, ControllerConfig::default().max_tilt_rad);
    }

    #[test]
    fn config_out_of_range_names_key_fails() {
        let c = ControllerConfig {
            jerk_limit_rad_s3: 20_000.0,
            ..ControllerConfig::default()
        };
        match c.validate() {
            Err(ConfigError::OutOfRange { key, max, .. }) => {
                assert_eq!(key, "jerk_limit_rad_s3");
                assert_eq!(max, 9000.0);
            }
            other => panic!("{other:?}"),
        }
        let c = ControllerConfig {
            approach_gain_per_s: f64::NAN,
            ..ControllerConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(ConfigError::OutOfRange {
                key: "approach_gain_per_s",
                ..
            })
        ));
        let text = c.validate().unwrap_err().to_string();
        assert!(text.contains("approach_gain_per_s"), "{text}");
    }

    #[test]
    fn config_max_tilt_past_joint_stop_fails() {
        let c = ControllerConfig {
            max_tilt_rad: 125f64.to_radians(),
            ..ControllerConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(ConfigError::OutOfRange {
                key: "max_tilt_rad",
                ..
            })
        ));
    }

    #[test]
    fn config_order_fails() {
        let c = ControllerConfig {
            estimate_fresh_ms: 200,
            ..ControllerConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(ConfigError::NotLess {
                key: "estimate_fresh_ms",
                ..
            })
        ));
    }

    #[test]
    fn config_settle_keys_toml_works() {
        let c = ControllerConfig::from_toml_str(
            "settle_min_ms = 1000\nsettle_max_ms = 20000\nsettle_head_max = 0.01\n",
        )
        .unwrap();
        assert_eq!(c.settle_min_ms, 1000);
        assert_eq!(c.settle_max_ms, 20_000);
        assert_eq!(c.settle_head_max, 0.01);
        let d = ControllerConfig::default();
        assert_eq!(
            (d.settle_min_ms, d.settle_max_ms, d.settle_head_max),
            (3000, 60_000, 0.0025)
        );
    }

    #[test]
    fn config_settle_keys_out_of_range_fails() {
        for (text, bad_key) in [
            ("settle_min_ms = 70000", "settle_min_ms"),
            ("settle_max_ms = 50", "settle_max_ms"),
            ("settle_max_ms = 700000", "settle_max_ms"),
            ("settle_head_max = 0.2", "settle_head_max"),
            ("settle_head_max = -0.01", "settle_head_max"),
            ("foam_hold_max_ms = 500", "foam_hold_max_ms"),
            ("foam_hold_max_ms = 500000", "foam_hold_max_ms"),
        ] {
            match ControllerConfig::from_toml_str(text) {
                Err(LoadError::Invalid(ConfigError::OutOfRange { key, .. })) => {
                    assert_eq!(key, bad_key, "{text}")
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        let c = ControllerConfig {
            settle_min_ms: 5000,
            settle_max_ms: 4000,
            ..ControllerConfig::default()
        };
        let error = c.validate().unwrap_err();
        assert!(matches!(
            error,
            ConfigError::NotLess {
                key: "settle_min_ms",
                other: "settle_max_ms",
                ..
            }
        ));
        assert!(error.to_string().contains("settle_min_ms"), "{error}");
    }

    #[test]
    fn config_level_source_and_estimator_keys_toml_works() {
        let d = ControllerConfig::default();
        assert_eq!(d.level_source, LevelSource::Estimator);
        let c = ControllerConfig::from_toml_str(
            "level_source = \"fit\"\n[estimator]\nfall_time_ms = 120\nliquid_noise = 0.002\n",
        )
        .unwrap();
        assert_eq!(c.level_source, LevelSource::Fit);
        assert_eq!(c.estimator.fall_time_ms, 120);
        assert_eq!(c.estimator.liquid_noise, 0.002);
        assert_eq!(c.estimator.drain_time_ms, d.estimator.drain_time_ms);
    }

    #[test]
    fn config_estimator_out_of_range_fails() {
        for (text, bad_key) in [
            ("[estimator]\nfall_time_ms = 400", "estimator.fall_time_ms"),
            ("[estimator]\nliquid_noise = 0.0", "estimator.liquid_noise"),
            ("[estimator]\ndrain_time_ms = 10", "estimator.drain_time_ms"),
            (
                "[estimator]\nrestart_confidence_min = 1.5",
                "estimator.restart_confidence_min",
            ),
            (
                "[estimator]\nunsure_alive_ms = 5000",
                "estimator.unsure_alive_ms",
            ),
        ] {
            match ControllerConfig::from_toml_str(text) {
                Err(LoadError::Invalid(ConfigError::OutOfRange { key, .. })) => {
                    assert_eq!(key, bad_key, "{text}")
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        assert!(matches!(
            ControllerConfig::from_toml_str("level_source = \"guess\""),
            Err(LoadError::Parse(_))
        ));
    }

    #[test]
    fn config_unknown_key_fails() {
        assert!(matches!(
            ControllerConfig::from_toml_str("kp = 1.0"),
            Err(LoadError::Parse(_))
        ));
        assert!(matches!(
            ControllerConfig::from_toml_str("capacity_level = 1.5"),
            Err(LoadError::Invalid(ConfigError::OutOfRange {
                key: "capacity_level",
                ..
            }))
        ));
    }
}
