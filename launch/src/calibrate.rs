//! `pour calibrate`: the paper's volume calibration protocol. For each tilt
//! (50 to 100 degrees in 5-degree steps by default) a full can is held at
//! that tilt until the outflow stops (rt-control's `CalibrationStep`), the
//! can comes upright, the head settles, and the scale is read three times,
//! 1 s apart; a cubic is fitted to the means ([`crate::calibration`]),
//! shown with its residuals and saved where `pour sim` finds it.
//!
//! Every step is one run of the cell, with a fresh full can and an empty
//! container, through the same request path as a pour. With `--typed` the
//! readings come from the operator (a real scale next to the robot), in
//! grams or ml, instead of the scale service.

use crate::calibration::{Calibration, MIN_ANGLES};
use crate::sim_pour::{self, CalibrationChoice, SimPour, MAX_SCALE_READINGS};
use crate::supervisor::{binary_dir, sibling};
use crate::words::Catalogue;
use serde::Serialize;
use std::io::{BufRead, Write};
use std::path::PathBuf;

/// The protocol as asked for.
#[derive(Debug, Clone)]
pub struct Protocol {
    /// The cell and the drink and container (its target is not used).
    pub cell: SimPour,
    /// Tilts, degrees from vertical, in the order they are run.
    pub angles_deg: Vec<f64>,
    /// Scale readings a step.
    pub readings: usize,
    /// The operator types the readings.
    pub typed: bool,
    /// Where the calibration is saved.
    pub out: PathBuf,
}

/// One step as it went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Step {
    pub angle_deg: f64,
    /// The step's outcome (`done`: the outflow stopped and the glass
    /// settled).
    pub outcome: String,
    /// The readings the fit uses, ml (the scale service's, or typed).
    pub readings_ml: Vec<f64>,
    /// The scale service's own readings, ml (in pour-sim, also when the
    /// readings were typed).
    pub scale_readings_ml: Vec<f64>,
    pub pour_time_s: f64,
    pub spill_ml: f64,
    pub dribble_ml: f64,
    pub error: Option<String>,
}

/// What `pour calibrate --json` prints: one object, also when it fails.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `done` (fitted and saved), `invalid_request`, `start_failed`,
    /// `step_failed`, `fit_failed` or `save_failed`.
    pub outcome: String,
    pub drink: String,
    pub container: String,
    pub error: Option<String>,
    /// The file the calibration was saved to.
    pub file: Option<String>,
    pub steps: Vec<Step>,
    pub calibration: Option<Calibration>,
}

impl Report {
    fn new(p: &Protocol) -> Report {
        Report {
            outcome: "done".into(),
            drink: p.cell.drink.clone(),
            container: p.cell.container.clone(),
            error: None,
            file: None,
            steps: Vec::new(),
            calibration: None,
        }
    }

    fn failed(mut self, outcome: &str, error: String) -> Report {
        self.outcome = outcome.into();
        self.error = Some(error);
        self
    }

    /// Exit status: 0 saved, 1 a step or the fit failed, 2 nothing ran.
    pub fn exit_status(&self) -> u8 {
        exit_status_of(&self.outcome)
    }
}

/// A calibration's exit status by its outcome (`pour calibrate`, `pour
/// calibrate-glass`): 0 saved, 1 a step or the fit failed, 2 nothing ran.
pub fn exit_status_of(outcome: &str) -> u8 {
    match outcome {
        "done" => 0,
        "invalid_request" | "start_failed" => 2,
        _ => 1,
    }
}

/// Checks what can be checked before the first step.
pub fn check(p: &Protocol) -> Result<(), String> {
    if let Some(bad) = p
        .angles_deg
        .iter()
        .find(|a| !(a.is_finite() && **a > 0.0 && **a < 180.0))
    {
        return Err(format!("tilt {bad} deg is outside 0-180 (exclusive)"));
    }
    let mut distinct = p.angles_deg.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    if distinct.len() < MIN_ANGLES {
        return Err(format!(
            "a cubic needs at least {MIN_ANGLES} distinct tilts, got {}",
            distinct.len()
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

/// Runs the protocol; `input` gives the typed readings, `progress` says
/// each step on stderr.
pub fn run(p: &Protocol, input: &mut impl BufRead, progress: bool) -> Report {
    let report = Report::new(p);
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
    run_steps(p, report, input, progress, density_g_ml)
}

fn run_steps(
    p: &Protocol,
    mut report: Report,
    input: &mut impl BufRead,
    progress: bool,
    density_g_ml: Option<f64>,
) -> Report {
    for (k, &angle_deg) in p.angles_deg.iter().enumerate() {
        let step = SimPour {
            hold_tilt_deg: Some(angle_deg),
            scale_readings: p.readings,
            calibration: CalibrationChoice::Off,
            glass: CalibrationChoice::Off,
            progress: false,
            ..p.cell.clone()
        };
        if progress {
            eprintln!(
                "pour calibrate: step {} of {}: {angle_deg} deg, a full can held until the outflow stops",
                k + 1,
                p.angles_deg.len()
            );
        }
        let summary = match sim_pour::run(&step) {
            Ok(s) => s,
            Err(f) => {
                let outcome = f.outcome;
                return report.failed(outcome, format!("step at {angle_deg} deg: {:#}", f.error));
            }
        };
        let mut done = Step {
            angle_deg,
            outcome: summary.outcome.clone(),
            readings_ml: summary.scale_readings_ml.clone(),
            scale_readings_ml: summary.scale_readings_ml.clone(),
            pour_time_s: summary.pour_time_s,
            spill_ml: summary.spill_ml,
            dribble_ml: summary.dribble_ml,
            error: summary.error.clone(),
        };
        if !sim_pour::succeeded(&summary) {
            let why = summary
                .error
                .clone()
                .unwrap_or_else(|| summary.outcome.clone());
            let hint = if summary.outcome == "container_full" {
                "; the container filled before the outflow stopped: use a larger one (--container bowl)"
            } else {
                ""
            };
            report.steps.push(done);
            return report.failed(
                "step_failed",
                format!(
                    "step at {angle_deg} deg ended {}: {why}{hint}",
                    summary.outcome
                ),
            );
        }
        if let Some(density) = density_g_ml {
            match typed_readings(input, &format!("{angle_deg} deg"), p.readings, density) {
                Ok(r) => done.readings_ml = r,
                Err(e) => {
                    report.steps.push(done);
                    return report.failed("step_failed", e);
                }
            }
        }
        if progress {
            let shown: Vec<String> = done.readings_ml.iter().map(|r| format!("{r:.1}")).collect();
            eprintln!(
                "pour calibrate: {angle_deg} deg poured {} ml in {:.1} s",
                shown.join(", "),
                done.pour_time_s
            );
        }
        report.steps.push(done);
    }
    let measured: Vec<(f64, Vec<f64>)> = report
        .steps
        .iter()
        .map(|s| (s.angle_deg, s.readings_ml.clone()))
        .collect();
    let source = if density_g_ml.is_some() {
        "readings typed in".to_string()
    } else {
        format!(
            "pour-sim, seed {}, perturbation {}, camera {}",
            p.cell.seed, p.cell.perturb, p.cell.camera
        )
    };
    let calibration = match Calibration::fit(&p.cell.drink, &p.cell.container, &source, &measured) {
        Ok(c) => c,
        Err(e) => return report.failed("fit_failed", e.to_string()),
    };
    if let Err(e) = calibration.save(&p.out) {
        report.calibration = Some(calibration);
        return report.failed("save_failed", e.to_string());
    }
    report.file = Some(p.out.display().to_string());
    report.calibration = Some(calibration);
    report
}

/// The drink's nominal density from the cell's catalogue, g/ml.
pub(crate) fn density_of(drink: &str) -> Result<f64, String> {
    let sim_bin = sibling(&binary_dir(), "pour-sim").map_err(|e| format!("{e:#}"))?;
    Catalogue::drink_density_of(&sim_bin, drink)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("no density known for {drink}: readings in grams cannot become ml"))
}

/// Asks for `count` readings of the step `step` names ("50 deg"): grams
/// (the default unit) or ml, one a line; a line that is no reading is
/// asked again, the end of the input ends the protocol.
pub(crate) fn typed_readings(
    input: &mut impl BufRead,
    step: &str,
    count: usize,
    density_g_ml: f64,
) -> Result<Vec<f64>, String> {
    let mut readings = Vec::with_capacity(count);
    while readings.len() < count {
        eprint!(
            "pour calibrate: {step}, scale reading {} of {count} (g, or ml with \"ml\"): ",
            readings.len() + 1
        );
        let _ = std::io::stderr().flush();
        let mut line = String::new();
        match input.read_line(&mut line) {
            Ok(0) => return Err(format!("the input ended before the readings of {step}")),
            Ok(_) => {}
            Err(e) => return Err(format!("reading the input: {e}")),
        }
        match parse_reading(&line, density_g_ml) {
            Ok(ml) => readings.push(ml),
            Err(why) => eprintln!("pour calibrate: {why}; again"),
        }
    }
    Ok(readings)
}

/// One typed reading to ml: `212.4`, `212.4 g` or `204 ml`.
pub fn parse_reading(line: &str, density_g_ml: f64) -> Result<f64, String> {
    let text = line.trim().to_ascii_lowercase();
    let (number, per_ml) = if let Some(n) = text.strip_suffix("ml") {
        (n, 1.0)
    } else if let Some(n) = text.strip_suffix('g') {
        (n, density_g_ml)
    } else {
        (text.as_str(), density_g_ml)
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{}' is not a reading", line.trim()))?;
    if !(value.is_finite() && (0.0..=5000.0).contains(&value)) {
        return Err(format!("{value} is not a reading between 0 and 5000"));
    }
    Ok(value / per_ml)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_reading_units_works() {
        assert_eq!(parse_reading("208.4\n", 1.042), Ok(208.4 / 1.042));
        assert_eq!(parse_reading(" 208.4 g", 1.042), Ok(208.4 / 1.042));
        assert_eq!(parse_reading("200 ML", 1.042), Ok(200.0));
    }

    #[test]
    fn parse_reading_nonsense_fails() {
        for bad in ["", "lots", "-3", "1e9", "NaN", "12 oz"] {
            assert!(parse_reading(bad, 1.0).is_err(), "{bad}");
        }
    }

    #[test]
    fn typed_readings_ask_again_and_end_works() {
        let mut input = std::io::Cursor::new("12\nnope\n13 ml\n");
        assert_eq!(
            typed_readings(&mut input, "50 deg", 2, 2.0),
            Ok(vec![6.0, 13.0])
        );
        let mut short = std::io::Cursor::new("12\n");
        assert!(typed_readings(&mut short, "50 deg", 2, 1.0).is_err());
    }
}
