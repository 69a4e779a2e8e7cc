//! The pour's result: printed for a person, or as one JSON object. The
//! JSON fields are an interface scripts depend on: add fields, never rename
//! or drop one. Figures marked referee come from the simulator's truth
//! (the scale service) and exist only in simulation.

use serde::Serialize;

/// What `pour sim` reports at the end. Levels are % of container height.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub drink: String,
    pub container: String,
    pub target_pct: f64,
    /// Liquid level perception saw at the end: the controller's last
    /// valid estimate when it finished (after the level settled).
    pub final_level_pct_vision: Option<f64>,
    /// Level from the scale's mass through the container's volume curve
    /// (the simulator's referee).
    pub final_level_pct_scale: f64,
    /// Volume from the scale: mass / density (what a real scale gives).
    pub volume_ml_scale: f64,
    /// The paper's analytic cylinder model at the final tilt (rt-control's).
    pub predicted_volume_ml: f64,
    /// Liquid that overflowed or missed the container (the simulator's
    /// referee).
    pub spill_ml: f64,
    /// Liquid that clung to the can and ran down its outside (referee).
    pub dribble_ml: f64,
    /// Foam left on top at the end, % of container height (referee).
    pub foam_pct_end: f64,
    /// Robot (sim) time from the first tilt to upright again.
    pub pour_time_s: f64,
    /// Wall-clock time of the whole run, start-up included.
    pub wall_time_s: f64,
    /// Sim time the run covered.
    pub sim_time_s: f64,
    /// Largest tilt of the pour, degrees.
    pub max_tilt_deg: f64,
    /// The can ended upright (tilt below 1 degree).
    pub upright: bool,
    /// `done` or a named failure.
    pub outcome: String,
    pub seed: u64,
    pub realtime: bool,
    /// The controller finished on a settled level (liquid in flight
    /// landed, no head left), not on its settle deadline or a fault.
    pub level_settled: bool,
    /// Camera frames per second in the cell's schedule (`None`: the cell
    /// published no schedule).
    pub frame_rate_hz: Option<f64>,
    /// From exposure to estimate in the cell's schedule, ms.
    pub perception_latency_ms: Option<f64>,
    /// rt-control's cycle: from a tick's state to its command, us
    /// (median, 99th percentile, largest) over the whole run.
    pub cycle_compute_p50_us: f64,
    pub cycle_compute_p99_us: f64,
    pub cycle_compute_max_us: f64,
    /// Between two ticks reaching rt-control, us (1000 at the robot's
    /// rate; lockstep runs faster).
    pub tick_period_p99_us: f64,
    pub tick_period_max_us: f64,
    /// Age of the estimate the controller used, robot clock, ms.
    pub estimate_age_p99_ms: f64,
    pub estimate_age_max_ms: f64,
    /// Ticks the robot got no command for in time.
    pub deadline_misses: u64,
    /// rt-control ran under SCHED_FIFO.
    pub rt_priority_granted: bool,
    /// rt-control's memory was locked.
    pub memory_locked: bool,
    /// The one line the operator got when the pour did not end `done`
    /// (`None` when it did).
    pub error: Option<String>,
    /// The first fault of the pour: the controller's (`estimate_not_finite`,
    /// `camera_frozen`, ...), a process's death seen by the launcher
    /// (`perception_died`, `rt_control_died`, `robot_lost`), or `none`.
    pub fault: String,
    /// Robot clock when the controller saw that fault, s (`None`: no
    /// controller fault).
    pub fault_time_s: Option<f64>,
    /// Robot clock when the controller decided how the pour ends (the
    /// reaction to a fault), s.
    pub end_decided_s: Option<f64>,
    /// rt-control died: robot time from its death to the can upright under
    /// the recovery controller, s.
    pub recovery_s: Option<f64>,
    /// ... and what the scale gained meanwhile (the overpour the recovery
    /// path allowed), ml.
    pub recovery_poured_ml: Option<f64>,
    /// The can model's outflow integrated over the commanded tilt
    /// (rt-control's `model_poured_ml`), ml: a prediction of the volume
    /// from the tilt history, beside the cylinder model's.
    pub predicted_volume_ml_flow: f64,
    /// The final level by vision through the container's volume curve
    /// (the cell's catalogue, `pour-sim --list --json`), ml; `None` when
    /// vision saw no level or the container has no curve.
    pub predicted_volume_ml_vision: Option<f64>,
    /// The pour's run folder (summary, time series, plot); `None` when
    /// none was written.
    pub run_dir: Option<String>,
    /// The scale's readings of the settled glass, ml, 1 s of robot time
    /// apart from the controller's end (one for a pour, three for a
    /// calibration step).
    pub scale_readings_ml: Vec<f64>,
    /// The paper's empirical model (`pour calibrate`) at the largest tilt,
    /// ml; `None` without a calibration or outside its tilts.
    pub predicted_volume_ml_calibrated: Option<f64>,
    /// The calibration file that gave it.
    pub calibration_file: Option<String>,
    /// The can model's outflow over the pour's tilt history with the
    /// calibration's equilibrium in place of the cylinder's, ml; `None`
    /// without a calibration.
    pub predicted_volume_ml_calibrated_flow: Option<f64>,
    /// The controller topped up once on its second look upright: the level
    /// it saw settled after the pour ended as reached was well under the
    /// target (a false read had ended it).
    pub topped_up: bool,
    /// The final level by vision through this glass as measured (`pour
    /// calibrate-glass`: the catalogue's curve times its factor), ml;
    /// `None` without a measured glass of this pour or a level seen.
    pub predicted_volume_ml_vision_glass: Option<f64>,
    /// The measured glass's file.
    pub glass_file: Option<String>,
    /// The camera placement that watched the pour (a name from the camera
    /// data files, `pour sim --list`).
    pub camera: String,
    /// A signal (Ctrl-C, SIGTERM) stopped the pour: the can was brought
    /// upright and it ended `aborted`. A population of runs stops there.
    pub interrupted: bool,
    /// The pour ended `done` on a settled level that vision sees at least
    /// [`SHORT_OF_TARGET_PCT`] under the target (a false read ended it,
    /// and the second look's one top-up, where it ran, did not make it
    /// up): by how much, % of the height. `None` otherwise. Said, not
    /// hidden behind `done`.
    pub short_of_target_pct: Option<f64>,
}

/// A `done` pour whose settled level by vision is this far under its
/// target, % of the height, ended short: issue 8's worst error a pour may
/// have.
pub const SHORT_OF_TARGET_PCT: f64 = 2.0;

/// How far under `target_pct` a pour that ended `outcome` on the settled
/// level `vision_pct` (by vision) stopped, when it is [`SHORT_OF_TARGET_PCT`]
/// or more; `None` for any other outcome, an unsettled or unseen level.
pub fn short_of_target(
    outcome: &str,
    level_settled: bool,
    target_pct: f64,
    vision_pct: Option<f64>,
) -> Option<f64> {
    let short = target_pct - vision_pct?;
    (outcome == "done" && level_settled && short >= SHORT_OF_TARGET_PCT).then_some(short)
}

/// What `pour sim --json` prints when no pour could run (bad input, a
/// process that would not start): the request, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedRun {
    pub drink: String,
    pub container: String,
    pub target_pct: f64,
    pub seed: u64,
    pub realtime: bool,
    /// `invalid_request` (bad input) or `start_failed`.
    pub outcome: String,
    /// The one line the operator got.
    pub error: String,
    pub fault: String,
    /// The camera placement asked for.
    pub camera: String,
}

impl Summary {
    /// The one line for the operator's stderr: why the pour did not end
    /// `done`, or that it ended `done` short of its target; `None` when it
    /// reached it.
    pub fn operator_line(&self) -> Option<String> {
        self.error.clone().or_else(|| {
            self.short_of_target_pct.map(|short| {
                format!(
                    "the pour ended done but {short:.1} % of the height short of its target by vision"
                )
            })
        })
    }

    /// The report for a person, a line per figure.
    pub fn text(&self) -> String {
        let settled = format!(
            "{}{}",
            if self.level_settled {
                "yes: liquid in flight landed, no head left"
            } else {
                "no: the controller finished before the level settled"
            },
            if self.topped_up {
                " (after one top-up: the first settled level was well under the target)"
            } else {
                ""
            }
        );
        let vision = self
            .final_level_pct_vision
            .map_or("none".to_string(), |v| format!("{v:.1} %"));
        let outcome = match self.short_of_target_pct {
            Some(short) => format!(
                "{} but SHORT: the settled level by vision is {short:.1} % of the height under the target",
                self.outcome
            ),
            None => self.outcome.clone(),
        };
        format!(
            "outcome            {}\n\
             target             {:.1} % of the {}\n\
             final level        {} by vision, {:.1} % by the scale\n\
             volume             {:.1} ml by the scale; predicted {} by vision and the container's curve, {} by vision and the measured glass, {:.1} ml by the can model's outflow, {:.1} ml by the cylinder at the largest tilt, {} by the calibration at the largest tilt, {} by the can model's outflow with the calibration\n\
             spill (sim truth)  {:.1} ml over or beside the container, {:.1} ml dribbled down the can\n\
             pour time          {:.1} s (sim), run took {:.1} s wall for {:.1} s sim\n\
             can                {} (max tilt {:.1} deg)\n\
             settled            {}\n\
             control cycle      {:.1} / {:.1} / {:.1} us (p50 / p99 / max), {} deadline misses, {}\n\
             estimate age       {:.1} ms p99, {:.1} ms max at use\n\
             seed               {}",
            outcome,
            self.target_pct,
            self.container,
            vision,
            self.final_level_pct_scale,
            self.volume_ml_scale,
            self.predicted_volume_ml_vision
                .map_or("(none)".to_string(), |v| format!("{v:.1} ml")),
            match (self.predicted_volume_ml_vision_glass, &self.glass_file) {
                (Some(v), _) => format!("{v:.1} ml"),
                (None, Some(_)) => "(none: no level seen)".to_string(),
                (None, None) => format!(
                    "(none: no measured glass, see pour calibrate-glass --container {})",
                    self.container
                ),
            },
            self.predicted_volume_ml_flow,
            self.predicted_volume_ml,
            match (self.predicted_volume_ml_calibrated, &self.calibration_file) {
                (Some(v), _) => format!("{v:.1} ml"),
                (None, Some(_)) => "(none: the largest tilt is outside it)".to_string(),
                (None, None) => format!("(none: no calibration, see pour calibrate --drink {})", self.drink),
            },
            self.predicted_volume_ml_calibrated_flow
                .map_or("(none)".to_string(), |v| format!("{v:.1} ml")),
            self.spill_ml,
            self.dribble_ml,
            self.pour_time_s,
            self.wall_time_s,
            self.sim_time_s,
            if self.upright { "upright" } else { "NOT upright" },
            self.max_tilt_deg,
            settled,
            self.cycle_compute_p50_us,
            self.cycle_compute_p99_us,
            self.cycle_compute_max_us,
            self.deadline_misses,
            if self.rt_priority_granted {
                "SCHED_FIFO"
            } else {
                "normal scheduling (real-time priority refused)"
            },
            self.estimate_age_p99_ms,
            self.estimate_age_max_ms,
            self.seed,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only a `done` pour on a settled, seen level at least
    /// `SHORT_OF_TARGET_PCT` under its target is short.
    #[test]
    fn short_of_target_works() {
        // Camera 2's bowl, tuning seed 109: done at 18.1 % for 40 %.
        let short = short_of_target("done", true, 40.0, Some(18.07));
        assert!(short.is_some_and(|s| (s - 21.93).abs() < 1e-9), "{short:?}");
        assert_eq!(
            short_of_target("done", true, 40.0, Some(40.0 - SHORT_OF_TARGET_PCT)),
            Some(2.0)
        );
        // Within the goal, or over it.
        assert_eq!(short_of_target("done", true, 40.0, Some(38.5)), None);
        assert_eq!(short_of_target("done", true, 40.0, Some(45.0)), None);
        // Not settled, not seen, or ended otherwise: the outcome says it.
        assert_eq!(short_of_target("done", false, 40.0, Some(18.0)), None);
        assert_eq!(short_of_target("done", true, 40.0, None), None);
        assert_eq!(
            short_of_target("perception_timeout", true, 40.0, Some(18.0)),
            None
        );
    }
}
