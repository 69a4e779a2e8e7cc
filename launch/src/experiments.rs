//! `pour experiments`: the paper's Tables I-IV re-run in pour-sim, the same
//! targets, drinks, containers and camera placements, N trials a row on
//! evaluation seeds (1000 and up: nothing was tuned on them; each trial
//! draws its world with its seed as perturbation seed), written in the
//! paper's columns beside the paper's own numbers
//! (`../shared/paper-notes.md`), plus what the paper does not report:
//! spill, dribble, overflow and the worst trial.

use crate::bench;
use crate::report::Summary;
use crate::sim_pour;
use anyhow::{bail, Result};
use serde::Serialize;

/// The first evaluation seed; by default trial k runs on `FIRST_SEED + k`.
pub const FIRST_SEED: u64 = 1000;

/// What `pour experiments` runs besides the rows.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Trials a row.
    pub trials: usize,
    /// Trial k runs on seed `first_seed + k` (at least [`FIRST_SEED`]).
    pub first_seed: u64,
    /// rt-control's configuration (`None`: its defaults).
    pub controller_config: Option<std::path::PathBuf>,
    /// Measure each trial's glass first ([`measured_glass`]), saved in and
    /// reused from this folder.
    pub glass_dir: Option<std::path::PathBuf>,
}

/// One row of the paper's tables: what it asked and what it got (Final and
/// sigma in % of the container's height; P.V. predicted volume, F.V. the
/// weighed volume, ml; sigma of F.V., ml; time, s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    pub table: &'static str,
    pub drink: &'static str,
    pub container: &'static str,
    pub camera: &'static str,
    pub target_pct: f64,
    pub final_pct: f64,
    pub sigma_pct: f64,
    pub predicted_ml: f64,
    pub weighed_ml: f64,
    pub sigma_ml: f64,
    pub time_s: f64,
}

/// The paper's rows, from `../shared/paper-notes.md` ("Results").
pub fn paper_rows() -> Vec<PaperRow> {
    let row = |table, drink, container, camera, target_pct, n: [f64; 6]| PaperRow {
        table,
        drink,
        container,
        camera,
        target_pct,
        final_pct: n[0],
        sigma_pct: n[1],
        predicted_ml: n[2],
        weighed_ml: n[3],
        sigma_ml: n[4],
        time_s: n[5],
    };
    let t1 = |target, n| row("I: Coke, cup, camera 1", "coke", "cup", "1", target, n);
    let t2 = "II: other drinks, cup, camera 1";
    let t3 = "III: other containers, Coke, camera 1";
    let t4 = "IV: camera placements 2 and 3, Coke, cup";
    vec![
        t1(30.0, [30.82, 1.38, 90.4, 84.0, 7.27, 54.17]),
        t1(40.0, [40.30, 0.74, 128.0, 124.0, 8.64, 37.04]),
        t1(50.0, [50.68, 0.58, 168.9, 172.8, 9.43, 35.02]),
        t1(60.0, [59.48, 1.09, 203.7, 196.8, 4.35, 26.44]),
        t1(70.0, [70.82, 0.78, 244.9, 240.0, 6.29, 26.19]),
        t1(80.0, [80.78, 0.64, 285.4, 283.8, 4.66, 26.96]),
        t1(90.0, [89.62, 0.53, 316.4, 318.4, 1.36, 36.0]),
        row(
            t2,
            "mtn-dew",
            "cup",
            "1",
            40.0,
            [40.6, 0.22, 128.7, 134.9, 4.03, 33.79],
        ),
        row(
            t2,
            "mtn-dew",
            "cup",
            "1",
            60.0,
            [60.8, 0.22, 211.0, 211.8, 0.00, 24.98],
        ),
        row(
            t2,
            "mtn-dew",
            "cup",
            "1",
            80.0,
            [79.9, 0.48, 287.0, 285.8, 1.41, 22.14],
        ),
        row(
            t2,
            "sprite",
            "cup",
            "1",
            40.0,
            [40.4, 0.24, 135.0, 134.6, 0.82, 37.5],
        ),
        row(
            t2,
            "sprite",
            "cup",
            "1",
            60.0,
            [60.7, 0.40, 213.7, 211.9, 0.47, 32.7],
        ),
        row(
            t2,
            "sprite",
            "cup",
            "1",
            80.0,
            [80.3, 0.17, 294.7, 286.4, 3.77, 41.0],
        ),
        row(
            t2,
            "water",
            "cup",
            "1",
            40.0,
            [39.9, 0.14, 131.0, 131.1, 4.97, 31.23],
        ),
        row(
            t2,
            "water",
            "cup",
            "1",
            60.0,
            [60.3, 0.16, 217.0, 214.1, 3.74, 23.27],
        ),
        row(
            t2,
            "water",
            "cup",
            "1",
            80.0,
            [80.2, 0.17, 295.3, 292.4, 0.47, 17.46],
        ),
        row(
            t3,
            "coke",
            "measuring-cup",
            "1",
            40.0,
            [41.5, 0.61, 129.0, 128.7, 2.16, 38.67],
        ),
        row(
            t3,
            "coke",
            "measuring-cup",
            "1",
            60.0,
            [60.2, 0.37, 193.7, 193.1, 4.71, 33.05],
        ),
        row(
            t3,
            "coke",
            "measuring-cup",
            "1",
            80.0,
            [80.7, 0.22, 273.7, 260.7, 1.89, 32.17],
        ),
        row(
            t3,
            "coke",
            "bowl",
            "1",
            30.0,
            [29.7, 0.29, 134.3, 137.9, 8.18, 52.3],
        ),
        row(
            t3,
            "coke",
            "bowl",
            "1",
            35.0,
            [35.2, 0.29, 210.7, 210.4, 13.47, 76.2],
        ),
        row(
            t3,
            "coke",
            "bowl",
            "1",
            40.0,
            [39.9, 0.047, 274.3, 267.8, 2.05, 99.1],
        ),
        row(
            t4,
            "coke",
            "cup",
            "2",
            40.0,
            [40.5, 0.50, 129.3, 126.9, 3.09, 34.6],
        ),
        row(
            t4,
            "coke",
            "cup",
            "2",
            60.0,
            [60.6, 0.59, 212.3, 207.5, 2.49, 35.2],
        ),
        row(
            t4,
            "coke",
            "cup",
            "2",
            80.0,
            [80.9, 0.29, 285.7, 278.1, 3.40, 34.6],
        ),
        row(
            t4,
            "coke",
            "cup",
            "3",
            40.0,
            [40.4, 0.66, 127.3, 128.1, 1.25, 50.4],
        ),
        row(
            t4,
            "coke",
            "cup",
            "3",
            60.0,
            [60.2, 0.21, 210.3, 206.0, 2.49, 30.3],
        ),
        row(
            t4,
            "coke",
            "cup",
            "3",
            80.0,
            [80.5, 0.59, 295.7, 278.3, 8.06, 30.6],
        ),
    ]
}

/// One row re-run: the same columns from N trials, and what the paper
/// lacks.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub paper: PaperRow,
    pub trials: usize,
    pub done: usize,
    /// Final level by the scale, mean and sigma, % of the height.
    pub final_pct: f64,
    pub sigma_pct: f64,
    /// The volume predicted by vision through the container's curve, mean
    /// over the trials in which vision saw a level, ml (0 when none did).
    pub predicted_ml: f64,
    /// The trials `predicted_ml` is the mean of: a trial with no level by
    /// vision has no prediction, and none is put in its place.
    pub predicted_trials: usize,
    /// The scale's volume, mean and sigma, ml.
    pub weighed_ml: f64,
    pub sigma_ml: f64,
    /// Pour time (first tilt to upright), mean, s.
    pub time_s: f64,
    /// Largest spill and dribble of a trial, ml.
    pub max_spill_ml: f64,
    pub max_dribble_ml: f64,
    /// Trials that spilled over or beside the container.
    pub overflowed: usize,
    /// The trial furthest from the target: |final - target|, % of height.
    pub worst_abs_error_pct: f64,
    /// Predicted minus weighed volume over the trials, ml, for each
    /// predictor: vision through the container's curve, the can model's
    /// outflow, the cylinder at the largest tilt (the paper's).
    pub volume_error_vision: ErrorStats,
    pub volume_error_flow: ErrorStats,
    pub volume_error_cylinder: ErrorStats,
    /// ... and the paper's empirical model (`pour calibrate`) at the
    /// largest tilt, in the trials that had a calibration.
    pub volume_error_calibrated: ErrorStats,
    /// ... and the can model's outflow with the calibration's equilibrium.
    pub volume_error_calibrated_flow: ErrorStats,
    pub seeds: Vec<u64>,
    /// ... and vision through the trial's glass as measured (`--measure-glass`).
    pub volume_error_vision_glass: ErrorStats,
}

/// Mean, sigma and the largest magnitude of a set of errors (sign kept).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    pub mean: f64,
    pub sigma: f64,
    pub worst: f64,
    /// Trials that had this predictor.
    pub n: usize,
}

impl ErrorStats {
    pub fn of(errors: &[f64]) -> ErrorStats {
        let (mean, sigma) = mean_sd(errors);
        ErrorStats {
            mean,
            sigma,
            worst: errors
                .iter()
                .copied()
                .fold(0.0, |w, e| if e.abs() > w.abs() { e } else { w }),
            n: errors.len(),
        }
    }
}

fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Runs `o.trials` pours for each of `rows` as `o` says; `each` sees every
/// summary.
pub fn run(
    rows: &[PaperRow],
    o: &Options,
    mut each: impl FnMut(&PaperRow, &Summary),
) -> Result<Vec<Row>> {
    let mut out = Vec::new();
    let mut unmeasured: Vec<(&str, &str, u64)> = Vec::new();
    for paper in rows {
        let seeds: Vec<u64> = (0..o.trials as u64).map(|k| o.first_seed + k).collect();
        let mut runs = Vec::new();
        for &seed in &seeds {
            let mut request = sim_pour::SimPour {
                controller_config: o.controller_config.clone(),
                ..bench::request(
                    paper.drink,
                    paper.container,
                    paper.target_pct,
                    seed,
                    paper.camera,
                    seed,
                )
            };
            if let Some(dir) = &o.glass_dir {
                // A glass that could not be measured is not tried again
                // for the next row: its trials have no such prediction.
                let key = (paper.container, paper.camera, seed);
                request.glass = if unmeasured.contains(&key) {
                    sim_pour::CalibrationChoice::Off
                } else {
                    match measured_glass(dir, &request) {
                        Ok(path) => sim_pour::CalibrationChoice::File(path),
                        Err(e) => {
                            eprintln!(
                                "pour experiments: the {} of seed {seed} on camera {} was not measured: {e}",
                                paper.container, paper.camera
                            );
                            unmeasured.push(key);
                            sim_pour::CalibrationChoice::Off
                        }
                    }
                };
            }
            let summary = sim_pour::run(&request).map_err(|f| f.error)?;
            each(paper, &summary);
            if summary.interrupted {
                // Its aborted trial would count in the row.
                bail!(
                    "interrupted in {} at {} %, seed {seed}",
                    paper.table,
                    paper.target_pct
                );
            }
            runs.push(summary);
        }
        let finals: Vec<f64> = runs.iter().map(|s| s.final_level_pct_scale).collect();
        let volumes: Vec<f64> = runs.iter().map(|s| s.volume_ml_scale).collect();
        let predicted: Vec<f64> = runs
            .iter()
            .filter_map(|s| s.predicted_volume_ml_vision)
            .collect();
        let times: Vec<f64> = runs.iter().map(|s| s.pour_time_s).collect();
        let error_of = |predicted: &dyn Fn(&Summary) -> Option<f64>| {
            let errors: Vec<f64> = runs
                .iter()
                .filter_map(|s| predicted(s).map(|p| p - s.volume_ml_scale))
                .collect();
            ErrorStats::of(&errors)
        };
        let (final_pct, sigma_pct) = mean_sd(&finals);
        let (weighed_ml, sigma_ml) = mean_sd(&volumes);
        out.push(Row {
            paper: *paper,
            trials: runs.len(),
            done: runs.iter().filter(|s| sim_pour::succeeded(s)).count(),
            final_pct,
            sigma_pct,
            predicted_ml: mean_sd(&predicted).0,
            predicted_trials: predicted.len(),
            weighed_ml,
            sigma_ml,
            time_s: mean_sd(&times).0,
            max_spill_ml: runs.iter().map(|s| s.spill_ml).fold(0.0, f64::max),
            max_dribble_ml: runs.iter().map(|s| s.dribble_ml).fold(0.0, f64::max),
            overflowed: runs.iter().filter(|s| s.spill_ml > 0.0).count(),
            worst_abs_error_pct: finals
                .iter()
                .map(|f| (f - paper.target_pct).abs())
                .fold(0.0, f64::max),
            volume_error_vision: error_of(&|s| s.predicted_volume_ml_vision),
            volume_error_flow: error_of(&|s| Some(s.predicted_volume_ml_flow)),
            volume_error_cylinder: error_of(&|s| Some(s.predicted_volume_ml)),
            volume_error_calibrated: error_of(&|s| s.predicted_volume_ml_calibrated),
            volume_error_calibrated_flow: error_of(&|s| s.predicted_volume_ml_calibrated_flow),
            seeds,
            volume_error_vision_glass: error_of(&|s| s.predicted_volume_ml_vision_glass),
        });
    }
    Ok(out)
}

/// The glass of `trial` (its container, camera and perturbation seed)
/// measured as `pour calibrate-glass` does (water, its default levels), saved
/// in `dir` and reused from there when it was measured before.
pub fn measured_glass(
    dir: &std::path::Path,
    trial: &sim_pour::SimPour,
) -> Result<std::path::PathBuf, String> {
    let out = dir.join(format!(
        "glass-{}-camera-{}-perturb-{}.toml",
        trial.container, trial.camera, trial.perturb
    ));
    if crate::glass::Glass::load(&out)
        .is_ok_and(|g| g.mismatch(&trial.container, trial.perturb).is_none())
    {
        return Ok(out);
    }
    let targets_pct = crate::calibrate_glass::default_targets_pct(
        &trial.container,
        trial.controller_config.as_deref(),
    )?;
    let protocol = crate::calibrate_glass::Protocol {
        cell: sim_pour::SimPour {
            drink: "water".into(),
            ..trial.clone()
        },
        targets_pct,
        readings: 1,
        typed: false,
        out: out.clone(),
    };
    let report = crate::calibrate_glass::run(&protocol, &mut std::io::empty(), false);
    match report.error {
        None => Ok(out),
        Some(e) => Err(e),
    }
}

/// The volume predictors' errors (predicted minus the scale, ml), one line
/// per row: mean, sigma and worst for each.
pub fn predictors_markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| drink | container | camera | target | vision+curve mean | sigma | worst | can model outflow mean | sigma | worst | cylinder at max tilt mean | sigma | worst | calibration at max tilt mean | sigma | worst | can model outflow, calibrated, mean | sigma | worst | vision+measured glass mean | sigma | worst |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let cells = |e: &ErrorStats| {
        if e.n == 0 {
            "- | - | -".to_string()
        } else {
            format!("{:+.1} | {:.1} | {:+.1}", e.mean, e.sigma, e.worst)
        }
    };
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.0} | {} | {} | {} | {} | {} | {} |\n",
            r.paper.drink,
            r.paper.container,
            r.paper.camera,
            r.paper.target_pct,
            cells(&r.volume_error_vision),
            cells(&r.volume_error_flow),
            cells(&r.volume_error_cylinder),
            cells(&r.volume_error_calibrated),
            cells(&r.volume_error_calibrated_flow),
            cells(&r.volume_error_vision_glass),
        ));
    }
    let all = |pick: fn(&Row) -> &ErrorStats| {
        // Pooled over rows: each row's mean and worst, weighted by trials.
        let n: usize = rows.iter().map(|r| pick(r).n).sum();
        let mean = rows
            .iter()
            .map(|r| pick(r).mean * pick(r).n as f64)
            .sum::<f64>()
            / n.max(1) as f64;
        let worst =
            rows.iter()
                .map(|r| pick(r).worst)
                .fold(0.0, |w: f64, e| if e.abs() > w.abs() { e } else { w });
        format!("mean {mean:+.1} ml, worst {worst:+.1} ml over {n} trials")
    };
    out.push_str(&format!(
        "\nAll rows: vision+curve {}; can model outflow {}; cylinder at max tilt {}; calibration at max tilt {}; can model outflow, calibrated, {}; vision+measured glass {}.\n",
        all(|r| &r.volume_error_vision),
        all(|r| &r.volume_error_flow),
        all(|r| &r.volume_error_cylinder),
        all(|r| &r.volume_error_calibrated),
        all(|r| &r.volume_error_calibrated_flow),
        all(|r| &r.volume_error_vision_glass),
    ));
    out
}

/// The tables, in the paper's columns, ours then the paper's, then the
/// extra columns.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::new();
    let mut table = "";
    for r in rows {
        if r.paper.table != table {
            table = r.paper.table;
            out.push_str(&format!(
                "\n### Table {table}\n\n\
                 | drink | container | camera | target | final | sigma | P.V. ml | F.V. ml | sigma ml | time s \
                 | paper final | paper sigma | paper P.V. | paper F.V. | paper sigma ml | paper time s \
                 | done | spill ml (max) | dribble ml (max) | overflow | worst error % |\n\
                 |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
            ));
        }
        let p = &r.paper;
        // A mean over fewer trials than the row ran says so.
        let predicted = match r.predicted_trials {
            0 => "-".to_string(),
            n if n == r.trials => format!("{:.1}", r.predicted_ml),
            n => format!("{:.1} ({n} of {})", r.predicted_ml, r.trials),
        };
        out.push_str(&format!(
            "| {} | {} | {} | {:.0} | {:.2} | {:.2} | {} | {:.1} | {:.2} | {:.1} \
             | {:.2} | {:.2} | {:.1} | {:.1} | {:.2} | {:.1} \
             | {}/{} | {:.1} | {:.2} | {} | {:.2} |\n",
            p.drink,
            p.container,
            p.camera,
            p.target_pct,
            r.final_pct,
            r.sigma_pct,
            predicted,
            r.weighed_ml,
            r.sigma_ml,
            r.time_s,
            p.final_pct,
            p.sigma_pct,
            p.predicted_ml,
            p.weighed_ml,
            p.sigma_ml,
            p.time_s,
            r.done,
            r.trials,
            r.max_spill_ml,
            r.max_dribble_ml,
            r.overflowed,
            r.worst_abs_error_pct,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_rows_cover_the_four_tables_works() {
        let rows = paper_rows();
        assert_eq!(rows.len(), 28);
        for table in ["I:", "II:", "III:", "IV:"] {
            assert!(rows.iter().any(|r| r.table.starts_with(table)), "{table}");
        }
        // Spot checks against paper-notes.md.
        let coke_60 = rows
            .iter()
            .find(|r| {
                r.drink == "coke" && r.container == "cup" && r.camera == "1" && r.target_pct == 60.0
            })
            .unwrap();
        assert_eq!(
            (coke_60.final_pct, coke_60.weighed_ml, coke_60.time_s),
            (59.48, 196.8, 26.44)
        );
        let bowl_40 = rows
            .iter()
            .find(|r| r.container == "bowl" && r.target_pct == 40.0)
            .unwrap();
        assert_eq!(bowl_40.sigma_pct, 0.047);
    }

    #[test]
    fn mean_sd_works() {
        assert_eq!(mean_sd(&[1.0, 3.0]), (2.0, 1.0));
        assert_eq!(mean_sd(&[]), (0.0, 0.0));
    }
}
