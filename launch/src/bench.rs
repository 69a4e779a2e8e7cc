//! `pour bench pours`: a population of simulated pours (drinks x
//! containers x cameras x targets x seeds), run one after another,
//! summarised as the table that goes into BENCHMARKS.md (done rate, mean
//! and worst level error, the error in ml and in % of the target volume,
//! spill and dribble apart, pour time) and the run's speed against real
//! time (median and p90). `--camera all` and `--container all` take every
//! camera and every transparent container pour-sim's data files offer.

use crate::report::Summary;
use crate::sim_pour::{self, SimPour};
use anyhow::{bail, Result};

/// What to run.
#[derive(Debug, Clone)]
pub struct Population {
    pub drinks: Vec<String>,
    pub containers: Vec<String>,
    pub targets_pct: Vec<f64>,
    pub seeds: Vec<u64>,
    /// Draw the world's parameters with the run's seed (`--perturb SEED`).
    pub perturb: bool,
    pub cameras: Vec<String>,
    /// rt-control's configuration for every run (`None`: its defaults).
    pub controller_config: Option<std::path::PathBuf>,
}

/// What pour-sim offers a population: its cameras and, for each
/// container, its volume curve (`[level %, ml]`) and whether a pour can
/// fill it (present and transparent).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Offer {
    pub cameras: Vec<String>,
    pub containers: Vec<OfferedContainer>,
}

/// One container of an [`Offer`].
#[derive(Debug, Clone, serde::Deserialize)]
pub struct OfferedContainer {
    pub name: String,
    pub present: bool,
    #[serde(default)]
    pub transparent: bool,
    #[serde(default)]
    pub volume_curve: Vec<[f64; 2]>,
}

impl Offer {
    /// Asks pour-sim (`pour-sim --list --json`).
    pub fn from_sim() -> Result<Offer> {
        Ok(serde_json::from_str(&sim_pour::list_json()?)?)
    }

    /// `names`, with `all` replaced by every camera.
    pub fn cameras(&self, names: &[String]) -> Vec<String> {
        expand(names, &self.cameras)
    }

    /// `names`, with `all` replaced by every container a pour can fill.
    pub fn containers(&self, names: &[String]) -> Vec<String> {
        let pourable: Vec<String> = self
            .containers
            .iter()
            .filter(|c| c.present && c.transparent)
            .map(|c| c.name.clone())
            .collect();
        expand(names, &pourable)
    }

    /// The nominal volume at `level_pct` of `container` (its curve,
    /// interpolated), ml; `None` for a container without one.
    pub fn volume_ml_at(&self, container: &str, level_pct: f64) -> Option<f64> {
        let curve = &self
            .containers
            .iter()
            .find(|c| c.name == container)?
            .volume_curve;
        let k = curve.partition_point(|p| p[0] < level_pct);
        match k {
            0 => curve.first().map(|p| p[1]),
            k if k >= curve.len() => curve.last().map(|p| p[1]),
            k => {
                let (a, b) = (curve[k - 1], curve[k]);
                Some(a[1] + (b[1] - a[1]) * (level_pct - a[0]) / (b[0] - a[0]).max(1e-9))
            }
        }
    }
}

/// `names` with each `all` replaced by `every`, duplicates dropped.
fn expand(names: &[String], every: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for name in names {
        let add: Vec<String> = if name == "all" {
            every.to_vec()
        } else {
            vec![name.clone()]
        };
        for n in add {
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    out
}

/// One row of the table: one drink and target over every seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    pub drink: String,
    pub container: String,
    pub camera: String,
    pub target_pct: f64,
    pub runs: usize,
    pub done: usize,
    /// The runs that did not succeed, counted by outcome (`perception_timeout`,
    /// `no_container`, ...), in the order first met.
    pub not_done: Vec<(String, usize)>,
    /// Runs within 2 % of the target by the scale, with no spill.
    pub within_2pct: usize,
    pub mean_abs_error_pct: f64,
    pub worst_abs_error_pct: f64,
    pub mean_pour_time_s: f64,
    pub max_spill_ml: f64,
    /// Level error in ml: the container's volume at the final level less
    /// at the target (each run's own container, under its perturbation).
    pub mean_abs_error_ml: f64,
    pub worst_abs_error_ml: f64,
    /// The same as a percentage of the target volume.
    pub mean_abs_error_pct_of_target: f64,
    pub worst_abs_error_pct_of_target: f64,
    /// Spill (overflow and missed) and dribble (down the can), apart.
    pub mean_spill_ml: f64,
    pub mean_dribble_ml: f64,
    pub max_dribble_ml: f64,
    pub max_pour_time_s: f64,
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
        glass: sim_pour::CalibrationChoice::Saved,
    }
}

/// Runs the population (`p`'s names already expanded, see [`Offer`]);
/// `each` sees every summary, with its camera, as it comes.
pub fn run(
    p: &Population,
    offer: &Offer,
    mut each: impl FnMut(&Summary, &str),
) -> Result<(Vec<Row>, Vec<f64>)> {
    let mut rows = Vec::new();
    let mut speed = Vec::new();
    for container in &p.containers {
        for camera in &p.cameras {
            for drink in &p.drinks {
                for &target in &p.targets_pct {
                    let mut summaries = Vec::new();
                    for &seed in &p.seeds {
                        let request = SimPour {
                            controller_config: p.controller_config.clone(),
                            ..request(
                                drink,
                                container,
                                target,
                                seed,
                                camera,
                                if p.perturb { seed } else { 0 },
                            )
                        };
                        let summary = sim_pour::run(&request).map_err(|f| f.error)?;
                        each(&summary, camera);
                        if summary.interrupted {
                            // Its aborted run would count as a failure.
                            bail!("interrupted: {} of the population's runs done", speed.len());
                        }
                        speed.push(summary.sim_time_s / summary.wall_time_s.max(1e-9));
                        summaries.push(summary);
                    }
                    rows.push(row(drink, container, camera, target, &summaries, offer));
                }
            }
        }
    }
    Ok((rows, speed))
}

/// A run's level error in ml and in % of the target volume. The
/// perturbed container is the nominal one scaled in radius and height, so
/// its volume at any level is the nominal curve's times one factor, which
/// the scale's volume at the final level gives.
fn volume_error(s: &Summary, offer: &Offer) -> Option<(f64, f64)> {
    let at_final = offer.volume_ml_at(&s.container, s.final_level_pct_scale)?;
    let at_target = offer.volume_ml_at(&s.container, s.target_pct)?;
    if at_target <= 0.0 {
        return None;
    }
    let scale = if at_final > 1.0 {
        s.volume_ml_scale / at_final
    } else {
        1.0
    };
    let error_ml = scale * (at_final - at_target);
    Some((
        error_ml.abs(),
        100.0 * (at_final - at_target).abs() / at_target,
    ))
}

fn row(
    drink: &str,
    container: &str,
    camera: &str,
    target: f64,
    runs: &[Summary],
    offer: &Offer,
) -> Row {
    let errors: Vec<f64> = runs
        .iter()
        .map(|s| (s.final_level_pct_scale - target).abs())
        .collect();
    let volume_errors: Vec<(f64, f64)> =
        runs.iter().filter_map(|s| volume_error(s, offer)).collect();
    let n = runs.len().max(1) as f64;
    let nv = volume_errors.len().max(1) as f64;
    Row {
        drink: drink.to_string(),
        container: container.to_string(),
        camera: camera.to_string(),
        target_pct: target,
        runs: runs.len(),
        done: runs.iter().filter(|s| sim_pour::succeeded(s)).count(),
        not_done: not_done(runs),
        within_2pct: runs
            .iter()
            .zip(&errors)
            .filter(|(s, e)| sim_pour::succeeded(s) && **e <= 2.0 && s.spill_ml == 0.0)
            .count(),
        mean_abs_error_pct: errors.iter().sum::<f64>() / n,
        worst_abs_error_pct: errors.iter().copied().fold(0.0, f64::max),
        mean_pour_time_s: runs.iter().map(|s| s.pour_time_s).sum::<f64>() / n,
        max_spill_ml: runs.iter().map(|s| s.spill_ml).fold(0.0, f64::max),
        mean_abs_error_ml: volume_errors.iter().map(|e| e.0).sum::<f64>() / nv,
        worst_abs_error_ml: volume_errors.iter().map(|e| e.0).fold(0.0, f64::max),
        mean_abs_error_pct_of_target: volume_errors.iter().map(|e| e.1).sum::<f64>() / nv,
        worst_abs_error_pct_of_target: volume_errors.iter().map(|e| e.1).fold(0.0, f64::max),
        mean_spill_ml: runs.iter().map(|s| s.spill_ml).sum::<f64>() / n,
        mean_dribble_ml: runs.iter().map(|s| s.dribble_ml).sum::<f64>() / n,
        max_dribble_ml: runs.iter().map(|s| s.dribble_ml).fold(0.0, f64::max),
        max_pour_time_s: runs.iter().map(|s| s.pour_time_s).fold(0.0, f64::max),
    }
}

/// The runs that did not succeed, counted by outcome.
fn not_done(runs: &[Summary]) -> Vec<(String, usize)> {
    count_outcomes(
        runs.iter()
            .filter(|s| !sim_pour::succeeded(s))
            .map(|s| s.outcome.as_str()),
    )
}

/// Each outcome with how often it came, in the order first met.
fn count_outcomes<'a>(outcomes: impl Iterator<Item = &'a str>) -> Vec<(String, usize)> {
    let mut counts: Vec<(String, usize)> = Vec::new();
    for outcome in outcomes {
        match counts.iter_mut().find(|(o, _)| o == outcome) {
            Some((_, n)) => *n += 1,
            None => counts.push((outcome.to_string(), 1)),
        }
    }
    counts
}

/// `perception_timeout 2, no_container 1`, or `-` when every run succeeded.
fn not_done_text(counts: &[(String, usize)]) -> String {
    if counts.is_empty() {
        return "-".to_string();
    }
    counts
        .iter()
        .map(|(outcome, n)| format!("{outcome} {n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The table, as Markdown.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "| drink | container | camera | target % | runs | done | not done | within 2 %, no spill | mean abs error % | worst abs error % | mean / worst error ml | mean / worst error % of target | mean pour time s | max pour time s | mean / max spill ml | mean / max dribble ml |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {:.0} | {} | {} | {} | {} | {:.2} | {:.2} | {:.1} / {:.1} | {:.2} / {:.2} | {:.1} | {:.1} | {:.1} / {:.1} | {:.1} / {:.1} |\n",
            r.drink,
            r.container,
            r.camera,
            r.target_pct,
            r.runs,
            r.done,
            not_done_text(&r.not_done),
            r.within_2pct,
            r.mean_abs_error_pct,
            r.worst_abs_error_pct,
            r.mean_abs_error_ml,
            r.worst_abs_error_ml,
            r.mean_abs_error_pct_of_target,
            r.worst_abs_error_pct_of_target,
            r.mean_pour_time_s,
            r.max_pour_time_s,
            r.mean_spill_ml,
            r.max_spill_ml,
            r.mean_dribble_ml,
            r.max_dribble_ml,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_done_counts_each_outcome_works() {
        let counts = count_outcomes(
            ["perception_timeout", "no_container", "perception_timeout"].into_iter(),
        );
        assert_eq!(
            counts,
            [
                ("perception_timeout".to_string(), 2),
                ("no_container".to_string(), 1)
            ]
        );
        assert_eq!(
            not_done_text(&counts),
            "perception_timeout 2, no_container 1"
        );
        assert_eq!(not_done_text(&[]), "-");
    }

    #[test]
    fn parse_seeds_works() {
        assert_eq!(parse_seeds("1-3").unwrap(), vec![1, 2, 3]);
        assert_eq!(parse_seeds("4,9").unwrap(), vec![4, 9]);
        assert!(parse_seeds("5-1").is_err());
        assert!(parse_seeds("x").is_err());
    }

    #[test]
    fn offer_expands_all_works() {
        let offer: Offer = serde_json::from_str(
            r#"{"cameras": ["1", "2", "3"], "containers": [
                {"name": "cup", "present": true, "transparent": true,
                 "volume_curve": [[0.0, 0.0], [50.0, 100.0], [100.0, 200.0]]},
                {"name": "mug", "present": true, "transparent": false},
                {"name": "none", "present": false}]}"#,
        )
        .unwrap();
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(offer.cameras(&names(&["all"])), names(&["1", "2", "3"]));
        assert_eq!(
            offer.cameras(&names(&["2", "all"])),
            names(&["2", "1", "3"])
        );
        assert_eq!(offer.containers(&names(&["all"])), names(&["cup"]));
        assert_eq!(offer.containers(&names(&["mug"])), names(&["mug"]));
        assert_eq!(offer.volume_ml_at("cup", 25.0), Some(50.0));
        assert_eq!(offer.volume_ml_at("cup", 100.0), Some(200.0));
        assert_eq!(offer.volume_ml_at("mug", 25.0), None);
    }

    #[test]
    fn percentile_works() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(percentile(&mut v, 0.5), 3.0);
        assert_eq!(percentile(&mut v, 1.0), 5.0);
    }
}
