//! The paper's empirical volume model: the volume a pour delivers as a
//! cubic in its largest tilt, `f(theta) = c0 + c1 theta + c2 theta^2 +
//! c3 theta^3` (theta in degrees), fitted by least squares to calibration
//! steps (`pour calibrate`), saved as TOML and read back to predict a
//! pour's volume from its largest tilt (`predicted_volume_ml_calibrated`).
//!
//! Each step is a full can held at one tilt until the outflow stops,
//! weighed once the head has gone: the volume that tilt delivers when the
//! can is given all the time it needs. A dynamic pour returns before that,
//! so the calibration at a pour's largest tilt is an upper bound, as the
//! cylinder model is (BENCHMARKS.md, "The paper's experiments").
//!
//! What the calibration measures is the can's equilibrium at each tilt,
//! the one thing the controller's can model takes from the cylinder. Put
//! in its place, the can model's outflow integrated over the pour's tilt
//! history ([`Calibration::poured_ml_over`]) predicts a dynamic pour.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Environment variable naming the folder calibrations are saved in.
pub const CALIBRATION_DIR_ENV: &str = "POUR_CALIBRATION_DIR";

/// Fewest distinct tilts a cubic is fitted to (four coefficients).
pub const MIN_ANGLES: usize = 4;

/// Why a calibration could not be fitted, saved or read.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("a cubic needs at least {MIN_ANGLES} distinct tilts, got {0}")]
    TooFewAngles(usize),
    #[error("tilt {angle_deg} deg has no scale reading")]
    NoReadings { angle_deg: f64 },
    #[error("a tilt or a reading is not a finite number")]
    NotFinite,
    #[error("the least-squares fit failed: {0}")]
    Fit(&'static str),
    #[error("no data directory for calibrations; set {CALIBRATION_DIR_ENV}")]
    NoDir,
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: String,
        source: toml::de::Error,
    },
    #[error("{path}: {why}")]
    Invalid { path: String, why: String },
    #[error("no weighed pour to measure the glass with")]
    NoGlassPours,
    #[error("the pour to {target_pct} % has no scale reading")]
    NoGlassReadings { target_pct: f64 },
    #[error("cannot write the calibration as TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
}

/// One calibration step as measured and as fitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Tilt the can was held at, degrees from vertical.
    pub angle_deg: f64,
    /// The scale's readings of the settled glass, ml (mass / density).
    pub readings_ml: Vec<f64>,
    /// Their mean, ml: what the fit sees.
    pub mean_ml: f64,
    /// The cubic at this tilt, ml.
    pub fit_ml: f64,
    /// `mean_ml - fit_ml`.
    pub residual_ml: f64,
}

/// A fitted calibration: what `pour calibrate` saves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub drink: String,
    /// The container the steps poured into.
    pub container: String,
    /// Where the readings came from: pour-sim and its seeds, or typed in.
    pub source: String,
    /// When it was made, Unix time, s.
    pub created_unix_s: u64,
    /// `[c0, c1, c2, c3]`: `f(theta_deg)`, ml.
    pub coefficients_ml: [f64; 4],
    /// The tilts it was fitted over, degrees: outside them it predicts
    /// nothing.
    pub angle_range_deg: [f64; 2],
    /// Root mean square and largest absolute residual, ml.
    pub rms_residual_ml: f64,
    pub max_residual_ml: f64,
    pub points: Vec<Point>,
}

impl Calibration {
    /// Fits the cubic to `steps` (a tilt in degrees and its readings, ml).
    pub fn fit(
        drink: &str,
        container: &str,
        source: &str,
        steps: &[(f64, Vec<f64>)],
    ) -> Result<Calibration, CalibrationError> {
        let mut means = Vec::with_capacity(steps.len());
        for (angle_deg, readings) in steps {
            if readings.is_empty() {
                return Err(CalibrationError::NoReadings {
                    angle_deg: *angle_deg,
                });
            }
            if !angle_deg.is_finite() || readings.iter().any(|r| !r.is_finite()) {
                return Err(CalibrationError::NotFinite);
            }
            means.push((
                *angle_deg,
                readings.iter().sum::<f64>() / readings.len() as f64,
            ));
        }
        let coefficients_ml = fit_cubic(&means)?;
        let points: Vec<Point> = steps
            .iter()
            .zip(&means)
            .map(|((angle_deg, readings), (_, mean_ml))| {
                let fit_ml = cubic(&coefficients_ml, *angle_deg);
                Point {
                    angle_deg: *angle_deg,
                    readings_ml: readings.clone(),
                    mean_ml: *mean_ml,
                    fit_ml,
                    residual_ml: mean_ml - fit_ml,
                }
            })
            .collect();
        let n = points.len() as f64;
        let rms_residual_ml =
            (points.iter().map(|p| p.residual_ml.powi(2)).sum::<f64>() / n).sqrt();
        let max_residual_ml = points
            .iter()
            .map(|p| p.residual_ml.abs())
            .fold(0.0, f64::max);
        let lo = means.iter().map(|m| m.0).fold(f64::INFINITY, f64::min);
        let hi = means.iter().map(|m| m.0).fold(f64::NEG_INFINITY, f64::max);
        Ok(Calibration {
            drink: drink.to_string(),
            container: container.to_string(),
            source: source.to_string(),
            created_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            coefficients_ml,
            angle_range_deg: [lo, hi],
            rms_residual_ml,
            max_residual_ml,
            points,
        })
    }

    /// The volume a pour whose largest tilt was `angle_deg` delivers by
    /// this calibration, ml; `None` outside the tilts it was fitted over
    /// (a cubic says nothing there).
    pub fn volume_ml_at(&self, angle_deg: f64) -> Option<f64> {
        let [lo, hi] = self.angle_range_deg;
        (angle_deg.is_finite() && (lo..=hi).contains(&angle_deg))
            .then(|| cubic(&self.coefficients_ml, angle_deg))
    }

    /// What a can held long enough at `angle_deg` has poured, ml: the
    /// cubic inside the calibrated tilts (never below 0); beyond the
    /// largest, the largest's; below the smallest, a straight line down to
    /// `flow_start_deg`, where a full can starts to pour.
    pub fn equilibrium_poured_ml(&self, angle_deg: f64, flow_start_deg: f64) -> f64 {
        let [lo, hi] = self.angle_range_deg;
        let at = |a: f64| cubic(&self.coefficients_ml, a).max(0.0);
        if angle_deg >= hi {
            at(hi)
        } else if angle_deg >= lo {
            at(angle_deg)
        } else if angle_deg <= flow_start_deg || lo <= flow_start_deg {
            0.0
        } else {
            at(lo) * (angle_deg - flow_start_deg) / (lo - flow_start_deg)
        }
    }

    /// The can model's outflow over a pour, ml: `tilts` is the tilt
    /// history (time s, tilt degrees, in time order); what stands above
    /// the calibrated equilibrium drains with `drain_time_s`, from a full
    /// can (rt-control's `ExpectedFlow`, with the calibration in place of
    /// the cylinder; `can` from `rt-control --limits`).
    pub fn poured_ml_over(&self, tilts: &[(f64, f64)], can: &CanModel) -> f64 {
        let mut content_ml = can.fill_ml;
        for pair in tilts.windows(2) {
            let [(t0, _), (t1, tilt_deg)] = [pair[0], pair[1]];
            let dt_s = t1 - t0;
            if !(dt_s.is_finite() && dt_s > 0.0 && tilt_deg.is_finite()) {
                continue;
            }
            let retained_ml =
                can.fill_ml - self.equilibrium_poured_ml(tilt_deg, can.flow_start_tilt_deg);
            let excess_ml = (content_ml - retained_ml).max(0.0);
            content_ml -= excess_ml * (1.0 - (-dt_s / can.drain_time_s.max(1e-3)).exp());
        }
        can.fill_ml - content_ml
    }

    /// Reads a saved calibration, checked.
    pub fn load(path: &Path) -> Result<Calibration, CalibrationError> {
        let c: Calibration = read_toml(path)?;
        let [lo, hi] = c.angle_range_deg;
        let finite = c.coefficients_ml.iter().all(|v| v.is_finite());
        if !(finite && lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(CalibrationError::Invalid {
                path: path.display().to_string(),
                why: "coefficients or tilt range not finite, or the range is empty".into(),
            });
        }
        Ok(c)
    }

    /// Writes it to `path` (its folder made if need be).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        write_toml(
            path,
            "# pour calibrate: the volume a pour delivers against its largest tilt,\n\
             # f(theta_deg) = c0 + c1 theta + c2 theta^2 + c3 theta^3 ml.\n",
            self,
        )
    }

    /// The report for a person: a line per step, then the fit.
    pub fn text(&self) -> String {
        let mut out = format!(
            "calibration of {} poured into the {} ({})\n\
             angle deg   readings ml                 mean ml   fit ml   residual ml\n",
            self.drink, self.container, self.source
        );
        for p in &self.points {
            let readings: Vec<String> = p.readings_ml.iter().map(|r| format!("{r:.1}")).collect();
            out.push_str(&format!(
                "{:9.1}   {:<26}  {:7.1}  {:7.1}  {:+8.2}\n",
                p.angle_deg,
                readings.join(", "),
                p.mean_ml,
                p.fit_ml,
                p.residual_ml
            ));
        }
        let [c0, c1, c2, c3] = self.coefficients_ml;
        out.push_str(&format!(
            "f(theta) = {c0:.4} + {c1:.6} theta + {c2:.8} theta^2 + {c3:.10} theta^3 ml, \
             theta {:.0}-{:.0} deg\n\
             residuals: rms {:.2} ml, largest {:.2} ml",
            self.angle_range_deg[0],
            self.angle_range_deg[1],
            self.rms_residual_ml,
            self.max_residual_ml
        ));
        out
    }
}

/// Where `drink`'s calibration is saved by default: `$POUR_CALIBRATION_DIR`,
/// else the user's data directory (`~/.local/share/pour/calibration`).
pub fn default_path(drink: &str) -> Result<PathBuf, CalibrationError> {
    Ok(calibration_dir()?.join(format!("{drink}.toml")))
}

/// Reads a TOML file saved by [`write_toml`] (a calibration, a measured
/// glass), errors naming the file.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
) -> Result<T, CalibrationError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
        path: shown.clone(),
        source,
    })?;
    toml::from_str(&text).map_err(|source| CalibrationError::Parse {
        path: shown,
        source,
    })
}

/// Writes `value` to `path` as TOML under the comment lines `header`, its
/// folder made if need be.
pub(crate) fn write_toml<T: Serialize>(
    path: &Path,
    header: &str,
    value: &T,
) -> Result<(), CalibrationError> {
    let io = |source| CalibrationError::Io {
        path: path.display().to_string(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, format!("{header}{}", toml::to_string(value)?)).map_err(io)
}

/// The folder calibrations (and measured glasses) are saved in:
/// `$POUR_CALIBRATION_DIR`, else `~/.local/share/pour/calibration`.
pub fn calibration_dir() -> Result<PathBuf, CalibrationError> {
    match std::env::var_os(CALIBRATION_DIR_ENV).filter(|d| !d.is_empty()) {
        Some(dir) => Ok(PathBuf::from(dir)),
        None => dirs::data_dir()
            .map(|d| d.join("pour").join("calibration"))
            .ok_or(CalibrationError::NoDir),
    }
}

/// What the controller's can model says of the can a pour starts with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanModel {
    /// Full, ml.
    pub fill_ml: f64,
    /// The tilt at which a full can starts to pour, degrees.
    pub flow_start_tilt_deg: f64,
    /// The time constant the excess over the equilibrium drains with, s.
    pub drain_time_s: f64,
}

/// `BINOMIAL[k][j]`: k choose j, for the expansion of a cubic.
const BINOMIAL: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0],
    [1.0, 3.0, 3.0, 1.0],
];

/// `c0 + c1 x + c2 x^2 + c3 x^3`.
fn cubic(c: &[f64; 4], x: f64) -> f64 {
    c[0] + x * (c[1] + x * (c[2] + x * c[3]))
}

/// Least-squares cubic through `(x, y)` points. Solved in the centred and
/// scaled variable (the raw powers of 50-100 degrees differ by 10^6, which
/// costs the normal equations their precision), then expanded back into
/// the powers of `x` the paper writes.
fn fit_cubic(points: &[(f64, f64)]) -> Result<[f64; 4], CalibrationError> {
    let mut xs: Vec<f64> = points.iter().map(|p| p.0).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    if xs.len() < MIN_ANGLES {
        return Err(CalibrationError::TooFewAngles(xs.len()));
    }
    let lo = xs[0];
    let hi = xs[xs.len() - 1];
    let centre = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo);
    let a = DMatrix::from_fn(points.len(), 4, |row, col| {
        ((points[row].0 - centre) / half).powi(col as i32)
    });
    let b = DVector::from_iterator(points.len(), points.iter().map(|p| p.1));
    let t = a
        .svd(true, true)
        .solve(&b, 1e-12)
        .map_err(CalibrationError::Fit)?;
    // y = sum_k t_k ((x - m) / h)^k, expanded by the binomial theorem.
    let mut c = [0.0; 4];
    for (k, t_k) in t.iter().enumerate() {
        let scale = t_k / half.powi(k as i32);
        for (j, c_j) in c.iter_mut().enumerate().take(k + 1) {
            *c_j += scale * BINOMIAL[k][j] * (-centre).powi((k - j) as i32);
        }
    }
    if c.iter().any(|v| !v.is_finite()) {
        return Err(CalibrationError::Fit("coefficients not finite"));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steps(f: impl Fn(f64) -> f64) -> Vec<(f64, Vec<f64>)> {
        (0..=10)
            .map(|k| {
                let a = 50.0 + 5.0 * k as f64;
                (a, vec![f(a) - 0.5, f(a), f(a) + 0.5])
            })
            .collect()
    }

    #[test]
    fn fit_recovers_a_cubic_works() {
        let truth = [-900.0, 35.0, -0.3, 0.0009];
        let c = Calibration::fit("coke", "bowl", "test", &steps(|a| cubic(&truth, a))).unwrap();
        for (got, want) in c.coefficients_ml.iter().zip(truth) {
            assert!(
                (got - want).abs() <= 1e-6 * want.abs().max(1.0),
                "{got} vs {want}"
            );
        }
        assert!(c.max_residual_ml < 1e-6, "{}", c.max_residual_ml);
        assert_eq!(c.angle_range_deg, [50.0, 100.0]);
        assert!((c.volume_ml_at(72.5).unwrap() - cubic(&truth, 72.5)).abs() < 1e-6);
        assert_eq!(c.volume_ml_at(40.0), None);
        assert_eq!(c.volume_ml_at(f64::NAN), None);
    }

    #[test]
    fn fit_shows_the_residuals_of_what_a_cubic_cannot_follow_works() {
        // A step at 75 deg: no cubic follows it, and the residuals say so.
        let c = Calibration::fit(
            "coke",
            "bowl",
            "test",
            &steps(|a| if a < 75.0 { 100.0 } else { 300.0 }),
        )
        .unwrap();
        assert!(c.max_residual_ml > 20.0, "{}", c.max_residual_ml);
        let sum: f64 = c.points.iter().map(|p| p.residual_ml).sum();
        // Least squares with a constant term: the residuals sum to zero.
        assert!(sum.abs() < 1e-6, "{sum}");
    }

    #[test]
    fn poured_over_a_held_tilt_drains_to_the_calibration_works() {
        let c = Calibration::fit("coke", "bowl", "test", &steps(|a| 4.0 * (a - 30.0))).unwrap();
        let can = CanModel {
            fill_ml: 355.0,
            flow_start_tilt_deg: 29.0,
            drain_time_s: 2.0,
        };
        // Held at 70 deg for 30 s (20 drain times): all but nothing of
        // f(70) = 160 ml; for 2 s (one drain time): 1 - 1/e of it.
        let held = |s: f64| -> Vec<(f64, f64)> {
            (0..=(s * 100.0) as usize)
                .map(|k| (k as f64 * 0.01, 70.0))
                .collect()
        };
        assert!((c.poured_ml_over(&held(30.0), &can) - 160.0).abs() < 1e-3);
        let short = c.poured_ml_over(&held(2.0), &can);
        assert!(
            (short - 160.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-6,
            "{short}"
        );
        // Upright, nothing; below the calibrated tilts, less than at 50.
        assert_eq!(c.equilibrium_poured_ml(0.0, 29.0), 0.0);
        let at_40 = c.equilibrium_poured_ml(40.0, 29.0);
        assert!(at_40 > 0.0 && at_40 < c.equilibrium_poured_ml(50.0, 29.0));
        assert_eq!(
            c.equilibrium_poured_ml(120.0, 29.0),
            c.equilibrium_poured_ml(100.0, 29.0)
        );
    }

    #[test]
    fn fit_with_three_angles_fails() {
        let three = vec![
            (50.0, vec![1.0]),
            (60.0, vec![2.0]),
            (70.0, vec![3.0]),
            (70.0, vec![3.5]),
        ];
        assert!(matches!(
            Calibration::fit("coke", "bowl", "test", &three),
            Err(CalibrationError::TooFewAngles(3))
        ));
    }

    #[test]
    fn fit_without_readings_or_with_nan_fails() {
        let mut s = steps(|a| a);
        s[2].1.clear();
        assert!(matches!(
            Calibration::fit("coke", "bowl", "test", &s),
            Err(CalibrationError::NoReadings { .. })
        ));
        let mut s = steps(|a| a);
        s[3].1[1] = f64::NAN;
        assert!(matches!(
            Calibration::fit("coke", "bowl", "test", &s),
            Err(CalibrationError::NotFinite)
        ));
    }

    #[test]
    fn save_and_load_round_trip_works() {
        let dir = std::env::temp_dir().join(format!("pour-calibration-{}", std::process::id()));
        let path = dir.join("sub").join("coke.toml");
        let c = Calibration::fit("coke", "bowl", "test", &steps(|a| 3.0 * a)).unwrap();
        c.save(&path).unwrap();
        let back = Calibration::load(&path).unwrap();
        assert_eq!(back.drink, c.drink);
        assert_eq!(back.points.len(), 11);
        for (a, b) in back.coefficients_ml.iter().zip(c.coefficients_ml) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0));
        }
        std::fs::write(&path, "drink = 3").unwrap();
        assert!(matches!(
            Calibration::load(&path),
            Err(CalibrationError::Parse { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
