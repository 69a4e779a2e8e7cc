//! The run folder: what is kept of every pour. One folder per pour under
//! the runs directory (`--runs-dir`; by default `POUR_RUNS_DIR`, else the
//! user's data directory, `~/.local/share/pour/runs` on Linux), holding
//! - `summary.json`: the `--json` object;
//! - `series.csv`: one row per controller status (every 10 ms of robot
//!   time): time, tilt, the levels by vision and the controller's own, the
//!   scale's volume and the stage;
//! - `levels.png`: the paper's Fig. 3(B) ([`crate::plot`]).
//!
//! Rows are kept in memory while the pour runs (a 480 s pour at 100 Hz is
//! 48,000 rows, under 3 MB) and written once it is over, so a slow disk
//! never delays the launcher's watch over the cell.

use crate::report::Summary;
use shared_types::{ControllerStatus, ScaleReading, Stage};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a run folder could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    #[error("no runs directory: set --runs-dir or POUR_RUNS_DIR (no home directory found)")]
    NoRunsDir,
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("summary.json: {0}")]
    Json(#[from] serde_json::Error),
    #[error("levels.png: {0}")]
    Plot(String),
}

/// The environment variable that moves the default runs directory (the
/// test suite points it at a scratch folder).
pub const RUNS_DIR_ENV: &str = "POUR_RUNS_DIR";

/// Where run folders go when `--runs-dir` is not given.
pub fn default_runs_dir() -> Result<PathBuf, RunFolderError> {
    if let Some(dir) = std::env::var_os(RUNS_DIR_ENV).filter(|d| !d.is_empty()) {
        return Ok(PathBuf::from(dir));
    }
    dirs::data_dir()
        .map(|d| d.join("pour").join("runs"))
        .ok_or(RunFolderError::NoRunsDir)
}

/// One row of `series.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Robot time, s.
    pub time_s: f64,
    pub tilt_deg: f64,
    pub tilt_goal_deg: f64,
    /// The last valid estimate's liquid level and foam top, % of height.
    pub liquid_pct_vision: f64,
    pub foam_pct_vision: f64,
    /// The controller's level at that tick (between frames), % of height.
    pub liquid_pct_controller: f64,
    /// The scale's volume (mass / density), ml; `None` before its first
    /// reading.
    pub volume_ml_scale: Option<f64>,
    /// The can model's outflow so far, ml.
    pub model_poured_ml: f64,
    pub stage: Stage,
}

/// The time series of one pour, as the launcher saw it.
#[derive(Debug, Default)]
pub struct Series {
    rows: Vec<Row>,
    volume_ml_scale: Option<f64>,
}

impl Series {
    /// The scale's newest reading (it goes into the next row).
    pub fn scale(&mut self, reading: &ScaleReading) {
        if reading.density_g_ml > 0.0 {
            self.volume_ml_scale =
                Some(f64::from(reading.mass_g) / f64::from(reading.density_g_ml));
        }
    }

    /// A row for controller status `s` (a status out of time order, from a
    /// controller that started again, is kept: the CSV says what came).
    pub fn status(&mut self, s: &ControllerStatus) {
        let Some(stage) = s.stage() else { return };
        self.rows.push(Row {
            time_s: s.time_ns as f64 * 1e-9,
            tilt_deg: f64::from(s.tilt_rad).to_degrees(),
            tilt_goal_deg: f64::from(s.tilt_goal_rad).to_degrees(),
            liquid_pct_vision: f64::from(s.liquid_level) * 100.0,
            foam_pct_vision: f64::from(s.foam_top_level) * 100.0,
            liquid_pct_controller: f64::from(s.liquid_level_now) * 100.0,
            volume_ml_scale: self.volume_ml_scale,
            model_poured_ml: f64::from(s.model_poured_ml),
            stage,
        });
    }

    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// `series.csv`'s text.
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "time_s,tilt_deg,tilt_goal_deg,liquid_pct_vision,foam_pct_vision,\
             liquid_pct_controller,volume_ml_scale,model_poured_ml,stage\n",
        );
        for r in &self.rows {
            out.push_str(&format!(
                "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{:.2},{}\n",
                r.time_s,
                r.tilt_deg,
                r.tilt_goal_deg,
                r.liquid_pct_vision,
                r.foam_pct_vision,
                r.liquid_pct_controller,
                r.volume_ml_scale
                    .map_or(String::new(), |v| format!("{v:.2}")),
                r.model_poured_ml,
                r.stage.name(),
            ));
        }
        out
    }
}

/// A new, empty folder for one pour under `runs_dir`, named by the UTC
/// time and the request (`20261216T205512Z-coke-cup-60-seed1`; `-2`, `-3`
/// appended when two pours start in the same second).
pub fn create(runs_dir: &Path, s: &Summary) -> Result<PathBuf, RunFolderError> {
    std::fs::create_dir_all(runs_dir).map_err(|source| RunFolderError::Io {
        path: runs_dir.to_path_buf(),
        source,
    })?;
    let stamp: String = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .chars()
        .filter(|c| !matches!(c, '-' | ':'))
        .collect();
    let base = format!(
        "{stamp}-{}-{}-{}-seed{}",
        s.drink, s.container, s.target_pct, s.seed
    );
    let mut k = 1;
    loop {
        let name = if k == 1 {
            base.clone()
        } else {
            format!("{base}-{k}")
        };
        let dir = runs_dir.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 1000 => k += 1,
            Err(source) => return Err(RunFolderError::Io { path: dir, source }),
        }
    }
}

/// Writes `summary.json`, `series.csv` and `levels.png` into `dir`.
pub fn write(dir: &Path, summary: &Summary, series: &Series) -> Result<(), RunFolderError> {
    let io = |path: PathBuf| move |source| RunFolderError::Io { path, source };
    let json = serde_json::to_string_pretty(summary)?;
    let path = dir.join("summary.json");
    std::fs::write(&path, json + "\n").map_err(io(path.clone()))?;
    let path = dir.join("series.csv");
    let mut file = std::fs::File::create(&path).map_err(io(path.clone()))?;
    file.write_all(series.csv().as_bytes())
        .map_err(io(path.clone()))?;
    let title = format!(
        "{} into the {}, target {} % (seed {}): {}",
        summary.drink, summary.container, summary.target_pct, summary.seed, summary.outcome
    );
    crate::plot::levels_png(
        &dir.join("levels.png"),
        &title,
        summary.target_pct,
        series.rows(),
    )
    .map_err(RunFolderError::Plot)
}
