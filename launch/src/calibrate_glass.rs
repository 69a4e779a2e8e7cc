//! `pour calibrate-glass`: measures the glass on the table. The cell pours
//! to a few levels (40 and 80 % of the height by default), each into the
//! empty glass through the same request path as any pour; once the level
//! has settled, the scale is read (three times, 1 s apart) beside the
//! level vision read. One factor on the catalogue's curve is fitted
//! ([`crate::glass`]), shown with its residuals and saved where `pour sim`
//! finds it. With `--typed` the readings come from the operator (a real
//! scale under the glass), in grams or ml.

use crate::calibrate::{density_of, typed_readings};
use crate::glass::{Glass, Weighed};
use crate::sim_pour::{self, CalibrationChoice, SimPour, MAX_SCALE_READINGS};
use crate::supervisor::{binary_dir, sibling};
use crate::words::Catalogue;
use serde::Serialize;
use std::io::BufRead;
use std::path::PathBuf;

/// The measurement as asked for.
#[derive(Debug, Clone)]
pub struct Protocol {
    /// The cell, the drink poured and the glass (its target is not used).
    pub cell: SimPour,
    /// Levels poured to, % of the height, in the order they are run.
    pub targets_pct: Vec<f64>,
    /// Scale readings a pour.
    pub readings: usize,
    /// The operator types the readings.
    pub typed: bool,
    /// Where the measured glass is saved.
    pub out: PathBuf,
}

/// One pour as it went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    pub target_pct: f64,
    pub outcome: String,
    /// The settled level vision read, % of the height.
    pub level_pct_vision: Option<f64>,
    /// The catalogue's volume at that level, ml.
    pub nominal_ml: Option<f64>,
    /// The readings the fit uses, ml (the scale service's, or typed).
    pub readings_ml: Vec<f64>,
    /// The scale service's own readings, ml.
    pub scale_readings_ml: Vec<f64>,
    pub pour_time_s: f64,
    pub spill_ml: f64,
    pub error: Option<String>,
}

/// What `pour calibrate-glass --json` prints: one object, also when it
/// fails.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `done` (fitted and saved), `invalid_request`, `start_failed`,
    /// `step_failed`, `fit_failed` or `save_failed`.
    pub outcome: String,
    pub drink: String,
    pub container: String,
    pub error: Option<String>,
    pub file: Option<String>,
    pub steps: Vec<Step>,
    pub glass: Option<Glass>,
}

impl Report {
    fn failed(mut self, outcome: &str, error: String) -> Report {
        self.outcome = outcome.into();
        self.error = Some(error);
        self
    }

    /// Exit status: 0 saved, 1 a pour or the fit failed, 2 nothing ran.
    pub fn exit_status(&self) -> u8 {
        crate::calibrate::exit_status_of(&self.outcome)
    }
}

/// Highest level poured to by default, % of the height.
pub const HIGHEST_TARGET_PCT: f64 = 80.0;
/// Share of one can a pour to a measuring level may take (what stays in
/// the can at the largest tilt, and the dribble, are the rest).
pub const CAN_SHARE: f64 = 0.85;

/// The levels poured to when none are asked: half and all of the most one
/// can fills `container` to (at most [`HIGHEST_TARGET_PCT`]), by the
/// cell's catalogue and its controller's can.
pub fn default_targets_pct(
    container: &str,
    controller_config: Option<&std::path::Path>,
) -> Result<Vec<f64>, String> {
    let dir = binary_dir();
    let sim_bin = sibling(&dir, "pour-sim").map_err(|e| format!("{e:#}"))?;
    let control_bin = sibling(&dir, "rt-control").map_err(|e| format!("{e:#}"))?;
    let info = Catalogue::container_of(&sim_bin, container)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("no glass named {container} in the cell's catalogue"))?;
    let limits =
        Catalogue::limits_of(&control_bin, controller_config).map_err(|e| e.to_string())?;
    let most_pct = info
        .level_pct_at(CAN_SHARE * limits.can_fill_ml)
        .min(HIGHEST_TARGET_PCT)
        .floor();
    if most_pct < 20.0 {
        return Err(format!(
            "one can fills the {container} to only {most_pct:.0} % of its height: too little to measure it by"
        ));
    }
    Ok(vec![(most_pct / 2.0).round(), most_pct])
}

/// Checks what can be checked before the first pour.
pub fn check(p: &Protocol) -> Result<(), String> {
    if p.targets_pct.is_empty() {
        return Err("--targets: at least one level to pour to".into());
    }
    if let Some(bad) = p
        .targets_pct
        .iter()
        .find(|t| !(t.is_finite() && **t >= 10.0 && **t <= 90.0))
    {
        // Below 10 % a level is a few pixels; above 90 % is the
        // controller's capacity margin.
        return Err(format!(
            "--targets {bad}: levels from 10 to 90 % of the height"
        ));
    }
    if !(1..=MAX_SCALE_READINGS).contains(&p.readings) {
        return Err(format!(
            "--readings {}: 1 to {MAX_SCALE_READINGS}",
            p.readings
        ));
    }
    Ok(())
}

/// Runs the pours and the fit; `input` gives the typed readings,
/// `progress` says each pour on stderr.
pub fn run(p: &Protocol, input: &mut impl BufRead, progress: bool) -> Report {
    let mut report = Report {
        outcome: "done".into(),
        drink: p.cell.drink.clone(),
        container: p.cell.container.clone(),
        error: None,
        file: None,
        steps: Vec::new(),
        glass: None,
    };
    if let Err(e) = check(p) {
        return report.failed("invalid_request", e);
    }
    let density_g_ml = if p.typed {
        match density_of(&p.cell.drink) {
            Ok(d) => Some(d),
            Err(e) => return report.failed("start_failed", e),
        }
    } else {
        None
    };
    let mut weighed = Vec::new();
    for (k, &target_pct) in p.targets_pct.iter().enumerate() {
        if progress {
            eprintln!(
                "pour calibrate-glass: pour {} of {}: {} to {target_pct} % of the {}",
                k + 1,
                p.targets_pct.len(),
                p.cell.drink,
                p.cell.container
            );
        }
        let pour = SimPour {
            target_pct,
            scale_readings: p.readings,
            calibration: CalibrationChoice::Off,
            glass: CalibrationChoice::Off,
            progress: false,
            ..p.cell.clone()
        };
        let summary = match sim_pour::run(&pour) {
            Ok(s) => s,
            Err(f) => {
                let outcome = f.outcome;
                return report.failed(outcome, format!("pour to {target_pct} %: {:#}", f.error));
            }
        };
        let mut step = Step {
            target_pct,
            outcome: summary.outcome.clone(),
            level_pct_vision: summary.final_level_pct_vision,
            nominal_ml: summary.predicted_volume_ml_vision,
            readings_ml: summary.scale_readings_ml.clone(),
            scale_readings_ml: summary.scale_readings_ml.clone(),
            pour_time_s: summary.pour_time_s,
            spill_ml: summary.spill_ml,
            error: summary.error.clone(),
        };
        // A pour that did not end settled, or left no level seen, says
        // nothing of the glass.
        let seen = step.level_pct_vision.zip(step.nominal_ml);
        let why = if !sim_pour::succeeded(&summary) {
            let hint = if summary.outcome == "can_empty" {
                "; one can does not fill this glass that far: ask lower --targets"
            } else {
                ""
            };
            Some(format!(
                "{}{hint}",
                summary
                    .error
                    .clone()
                    .unwrap_or_else(|| format!("it ended {}", summary.outcome))
            ))
        } else if !summary.level_settled {
            Some("the level had not settled".to_string())
        } else if summary.spill_ml > 0.0 {
            Some(format!(
                "{:.1} ml spilled beside the glass",
                summary.spill_ml
            ))
        } else if seen.is_none() {
            Some("vision read no level".to_string())
        } else {
            None
        };
        if let Some(why) = why {
            report.steps.push(step);
            return report.failed("step_failed", format!("the pour to {target_pct} %: {why}"));
        }
        if let Some(density) = density_g_ml {
            match typed_readings(input, &format!("{target_pct} %"), p.readings, density) {
                Ok(r) => step.readings_ml = r,
                Err(e) => {
                    report.steps.push(step);
                    return report.failed("step_failed", e);
                }
            }
        }
        if let Some((level_pct, nominal_ml)) = seen {
            if progress {
                eprintln!(
                    "pour calibrate-glass: {target_pct} %: vision read {level_pct:.2} % ({nominal_ml:.1} ml by the catalogue), the scale {}",
                    step.readings_ml
                        .iter()
                        .map(|r| format!("{r:.1} ml"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            weighed.push(Weighed {
                target_pct,
                level_pct,
                nominal_ml,
                readings_ml: step.readings_ml.clone(),
            });
        }
        report.steps.push(step);
    }
    let source = if density_g_ml.is_some() {
        format!(
            "readings typed in, pour-sim perturbation {}, seed {}",
            p.cell.perturb, p.cell.seed
        )
    } else {
        format!(
            "pour-sim, seed {}, perturbation {}, {}",
            p.cell.seed, p.cell.perturb, p.cell.drink
        )
    };
    // Every pour runs in pour-sim: the glass is the one its perturbation
    // seed drew.
    let glass = match Glass::fit(
        &p.cell.container,
        &source,
        Some(p.cell.perturb),
        &p.cell.camera,
        &weighed,
    ) {
        Ok(g) => g,
        Err(e) => return report.failed("fit_failed", e.to_string()),
    };
    if let Err(e) = glass.save(&p.out) {
        report.glass = Some(glass);
        return report.failed("save_failed", e.to_string());
    }
    report.file = Some(p.out.display().to_string());
    report.glass = Some(glass);
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn protocol(targets_pct: Vec<f64>, readings: usize) -> Protocol {
        Protocol {
            cell: crate::bench::request("water", "cup", 50.0, 1, "1", 0),
            targets_pct,
            readings,
            typed: false,
            out: PathBuf::from("unused.toml"),
        }
    }

    #[test]
    fn check_refuses_bad_targets_fails() {
        assert!(check(&protocol(vec![40.0, 80.0], 3)).is_ok());
        for bad in [vec![], vec![5.0], vec![40.0, 95.0], vec![f64::NAN]] {
            assert!(check(&protocol(bad.clone(), 3)).is_err(), "{bad:?}");
        }
        assert!(check(&protocol(vec![40.0], 0)).is_err());
        assert!(check(&protocol(vec![40.0], MAX_SCALE_READINGS + 1)).is_err());
    }

    #[test]
    fn bad_protocol_runs_nothing_works() {
        let report = run(&protocol(vec![], 3), &mut std::io::Cursor::new(""), false);
        assert_eq!(report.outcome, "invalid_request");
        assert_eq!(report.exit_status(), 2);
        assert!(report.steps.is_empty() && report.glass.is_none());
    }
}
