//! `pour bench pours`: a population of simulated pours (drinks x targets x
//! seeds), run one after another, summarised as the table that goes into
//! BENCHMARKS.md (mean and worst level error, pour time, failures) and the
//! run's speed against real time (median and p90).

use crate::report::Summary;
use crate::sim_pour::{self, SimPour};
use anyhow::{bail, Result};

/// What to run.
#[derive(Debug, Clone)]
pub struct Population {
    pub drinks: Vec<String>,
    pub container: String,
    pub targets_pct: Vec<f64>,
    pub seeds: Vec<u64>,
    /// Draw the world's parameters with the run's seed (`--perturb SEED`).
    pub perturb: bool,
    pub camera: Option<String>,
}

/// One row of the table: one drink and target over every seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    pub drink: String,
    pub container: String,
    pub target_pct: f64,
    pub runs: usize,
    pub done: usize,
    /// Runs within 2 % of the target by the scale, with no spill.
    pub within_2pct: usize,
    pub mean_abs_error_pct: f64,
    pub worst_abs_error_pct: f64,
    pub mean_pour_time_s: f64,
    pub max_spill_ml: f64,
}

/// Parses `1-5` or `1,3,7`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    if let Some((a, b)) = text.split_once('-') {
        let (a, b): (u64, u64) = (a.trim().parse()?, b.trim().parse()?);
        if a > b {
            bail!("seed range {text} runs backwards");
        }
        return Ok((a..=b).collect());
    }
    text.split(',').map(|s| Ok(s.trim().parse()?)).collect()
}

/// Percentile `q` (0..1) of `values` (sorted here).
pub fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let k = ((values.len() - 1) as f64 * q).round() as usize;
    values[k]
}

/// One lockstep pour of a population: no progress, no run folder, on an
/// instance of this process's own.
pub fn request(
    drink: &str,
    container: &str,
    target_pct: f64,
    seed: u64,
    camera: &str,
    perturb: u64,
) -> SimPour {
    SimPour {
        drink: drink.to_string(),
        container: container.to_string(),
        target_pct,
        seed,
        realtime: false,
        instance: format!("bench-{}", std::process::id()),
        progress: false,
        max_sim_s: sim_pour::MAX_SIM_S,
        settle_s: None,
        camera: camera.to_string(),
        perturb,
        scenario: "plain".into(),
        wait_for_glass_s: 10.0,
        require_rt: false,
        hog: false,
        perception_bin: None,
        controller_config: None,
        runs_dir: None,
        record: None,
        hold_tilt_deg: None,
        scale_readings: 1,
        calibration: sim_pour::CalibrationChoice::Saved,
    }
}

/// Runs the population; `each` sees every summary as it comes.
pub fn run(p: &Population, mut each: impl FnMut(&Summary)) -> Result<(Vec<Row>, Vec<f64>)> {
    let mut rows = Vec::new();
    let mut speed = Vec::new();
    for drink in &p.drinks {
        for &target in &p.targets_pct {
            let mut summaries = Vec::new();
            for &seed in &p.seeds {
                let request = request(
                    drink,
                    &p.container,
                    target,
                    seed,
                    p.camera.as_deref().unwrap_or("1"),
                    if p.perturb { seed } else { 0 },
                );
                let summary = sim_pour::run(&request).map_err(|f| f.error)?;
                speed.push(summary.sim_time_s / summary.wall_time_s.max(1e-9));
                each(&summary);
                summaries.push(summary);
            }
            rows.push(row(drink, &p.container, target, &summaries));
        }
    }
    Ok((rows, speed))
}

fn row(drink: &str, container: &str, target: f64, runs: &[Summary]) -> Row {
    let errors: Vec<f64> = runs
        .iter()
        .map(|s| (s.final_level_pct_scale - target).abs())
        .collect();
    let n = runs.len().max(1) as f64;
    Row {
        drink: drink.to_string(),
        container: container.to_string(),
        target_pct: target,
        runs: runs.len(),
        done: runs.iter().filter(|s| sim_pour::succeeded(s)).count(),
        within_2pct: runs
            .iter()
            .zip(&errors)
            .filter(|(s, e)| sim_pour::succeeded(s) && **e <= 2.0 && s.spill_ml == 0.0)
            .count(),
        mean_abs_error_pct: errors.iter().sum::<f64>() / n,
        worst_abs_error_pct: errors.iter().copied().fold(0.0, f64::max),
        mean_pour_time_s: runs.iter().map(|s| s.pour_time_s).sum::<f64>() / n,
        max_spill_ml: runs.iter().map(|s| s.spill_ml).fold(0.0, f64::max),
    }
}

/// The table, as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| drink | container | target % | runs | done | within 2 %, no spill | mean abs error % | worst abs error % | mean pour time s | max spill ml |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {:.0} | {} | {} | {} | {:.2} | {:.2} | {:.1} | {:.1} |\n",
            r.drink,
            r.container,
            r.target_pct,
            r.runs,
            r.done,
            r.within_2pct,
            r.mean_abs_error_pct,
            r.worst_abs_error_pct,
            r.mean_pour_time_s,
            r.max_spill_ml
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_seeds_works() {
        assert_eq!(parse_seeds("1-3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("4,9").unwrap(), vec![4, 9]);
        assert!(parse_seeds("5-1").is_err());
        assert!(parse_seeds("x").is_err());
    }

    #[test]
    fn percentile_works() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(percentile(&mut v, 0.5), 3.0);
        assert_eq!(percentile(&mut v, 1.0), 5.0);
    }
}
