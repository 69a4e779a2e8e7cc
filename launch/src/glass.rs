//! A glass as measured: how much more or less it holds than the
//! catalogue's entry of its kind says, from pours weighed on the scale
//! (`pour calibrate-glass`), saved as TOML and read back so that the
//! volume seen by vision is this glass's, not the catalogue's
//! (`predicted_volume_ml_vision_glass`).
//!
//! Why one factor: two glasses of one kind differ in radius and height
//! (the data files draw +-3 % and +-2.5 %), and a glass whose profile is
//! the catalogue's scaled by `k_r` across and `k_h` up holds
//! `k_r^2 k_h` times the catalogue's volume at every fraction of its
//! height, whatever the profile. The level perception reads is such a
//! fraction, so one factor on the catalogue's curve is the measured
//! glass. A glass of another shape shows in the residuals. The factor also
//! takes in what perception reads high or low on that camera, the same in
//! the calibration and in the pours after it.

use crate::calibration::{calibration_dir, read_toml, write_toml, CalibrationError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The factor a glass may be measured at: beyond this it is not the
/// catalogue's kind (or vision did not see its level), and the catalogue's
/// entry is the thing to fix.
pub const FACTOR_RANGE: [f64; 2] = [0.75, 1.33];

/// One weighed pour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlassPoint {
    /// The level asked for, % of the height.
    pub target_pct: f64,
    /// The settled level vision read, % of the height.
    pub level_pct: f64,
    /// The catalogue's volume at that level, ml.
    pub nominal_ml: f64,
    /// The scale's readings of the settled glass, ml.
    pub readings_ml: Vec<f64>,
    /// Their mean, ml: what the fit sees.
    pub mean_ml: f64,
    /// The measured glass at that level, ml.
    pub fit_ml: f64,
    /// `mean_ml - fit_ml`.
    pub residual_ml: f64,
}

/// A measured glass: what `pour calibrate-glass` saves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Glass {
    /// The catalogue's kind of glass it is.
    pub container: String,
    /// Where the readings came from: pour-sim and its seeds, or typed in.
    pub source: String,
    /// In pour-sim, the perturbation seed that drew this glass (another
    /// seed is another glass); `None` for a glass of a real cell.
    pub sim_glass: Option<u64>,
    /// The camera placement vision read the levels from.
    pub camera: String,
    /// When it was measured, Unix time, s.
    pub created_unix_s: u64,
    /// This glass's volume over the catalogue's, at the same level seen.
    pub volume_factor: f64,
    /// Root mean square and largest absolute residual, ml.
    pub rms_residual_ml: f64,
    pub max_residual_ml: f64,
    pub points: Vec<GlassPoint>,
}

/// One weighed pour as it came: target %, level seen %, the catalogue's
/// volume there, ml, and the readings, ml.
#[derive(Debug, Clone, PartialEq)]
pub struct Weighed {
    pub target_pct: f64,
    pub level_pct: f64,
    pub nominal_ml: f64,
    pub readings_ml: Vec<f64>,
}

impl Glass {
    /// The least-squares factor through the origin: `sum(V n) / sum(n^2)`
    /// over the weighed pours (`V` the scale's mean, `n` the catalogue's
    /// volume at the level seen).
    pub fn fit(
        container: &str,
        source: &str,
        sim_glass: Option<u64>,
        camera: &str,
        weighed: &[Weighed],
    ) -> Result<Glass, CalibrationError> {
        if weighed.is_empty() {
            return Err(CalibrationError::NoGlassPours);
        }
        let mut means = Vec::with_capacity(weighed.len());
        for w in weighed {
            if w.readings_ml.is_empty() {
                return Err(CalibrationError::NoGlassReadings {
                    target_pct: w.target_pct,
                });
            }
            let finite = [w.target_pct, w.level_pct, w.nominal_ml]
                .iter()
                .chain(&w.readings_ml)
                .all(|v| v.is_finite());
            if !finite {
                return Err(CalibrationError::NotFinite);
            }
            means.push(w.readings_ml.iter().sum::<f64>() / w.readings_ml.len() as f64);
        }
        let nn: f64 = weighed.iter().map(|w| w.nominal_ml * w.nominal_ml).sum();
        let vn: f64 = weighed
            .iter()
            .zip(&means)
            .map(|(w, v)| w.nominal_ml * v)
            .sum();
        if nn <= 0.0 {
            return Err(CalibrationError::Fit("no pour left a level vision read"));
        }
        let volume_factor = vn / nn;
        check_factor(volume_factor).map_err(|why| CalibrationError::Invalid {
            path: container.to_string(),
            why,
        })?;
        let points: Vec<GlassPoint> = weighed
            .iter()
            .zip(&means)
            .map(|(w, &mean_ml)| {
                let fit_ml = volume_factor * w.nominal_ml;
                GlassPoint {
                    target_pct: w.target_pct,
                    level_pct: w.level_pct,
                    nominal_ml: w.nominal_ml,
                    readings_ml: w.readings_ml.clone(),
                    mean_ml,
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
        Ok(Glass {
            container: container.to_string(),
            source: source.to_string(),
            sim_glass,
            camera: camera.to_string(),
            created_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            volume_factor,
            rms_residual_ml,
            max_residual_ml,
            points,
        })
    }

    /// This glass's volume where the catalogue's curve says `nominal_ml`.
    pub fn volume_ml(&self, nominal_ml: f64) -> f64 {
        self.volume_factor * nominal_ml
    }

    /// Why this measurement does not describe the glass of a pour into
    /// `container` in pour-sim's world `perturb`; `None` when it does.
    pub fn mismatch(&self, container: &str, perturb: u64) -> Option<String> {
        if self.container != container {
            return Some(format!(
                "it is of a {}, this pour is into a {container}",
                self.container
            ));
        }
        match self.sim_glass {
            Some(g) if g != perturb => Some(format!(
                "it is pour-sim's glass of --perturb {g}, this pour's is --perturb {perturb}"
            )),
            None => Some("it is of a real cell's glass, this pour is in pour-sim".to_string()),
            Some(_) => None,
        }
    }

    /// Reads a saved glass, checked.
    pub fn load(path: &Path) -> Result<Glass, CalibrationError> {
        let g: Glass = read_toml(path)?;
        check_factor(g.volume_factor).map_err(|why| CalibrationError::Invalid {
            path: path.display().to_string(),
            why,
        })?;
        Ok(g)
    }

    /// Writes it to `path` (its folder made if need be).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        let header = format!(
            "# pour calibrate-glass: this glass holds volume_factor times the\n\
             # catalogue's {} at every level vision reads.\n",
            self.container
        );
        write_toml(path, &header, self)
    }

    /// The report for a person: a line per pour, then the factor.
    pub fn text(&self) -> String {
        let mut out = format!(
            "glass: a {} measured on camera {} ({})\n\
             target %   level seen %   catalogue ml   readings ml                 mean ml   fit ml   residual ml\n",
            self.container, self.camera, self.source
        );
        for p in &self.points {
            let readings: Vec<String> = p.readings_ml.iter().map(|r| format!("{r:.1}")).collect();
            out.push_str(&format!(
                "{:8.1}   {:12.2}   {:12.1}   {:<26}  {:7.1}  {:7.1}  {:+8.2}\n",
                p.target_pct,
                p.level_pct,
                p.nominal_ml,
                readings.join(", "),
                p.mean_ml,
                p.fit_ml,
                p.residual_ml
            ));
        }
        out.push_str(&format!(
            "it holds {:.4} times the catalogue's {} ({:+.1} %)\n\
             residuals: rms {:.2} ml, largest {:.2} ml",
            self.volume_factor,
            self.container,
            (self.volume_factor - 1.0) * 100.0,
            self.rms_residual_ml,
            self.max_residual_ml
        ));
        out
    }
}

/// A factor inside [`FACTOR_RANGE`], or why not.
fn check_factor(factor: f64) -> Result<(), String> {
    let [lo, hi] = FACTOR_RANGE;
    if factor.is_finite() && (lo..=hi).contains(&factor) {
        Ok(())
    } else {
        Err(format!(
            "the glass would hold {factor:.3} times the catalogue's volume (outside {lo}-{hi}): \
             not that kind of glass, or vision misread its level"
        ))
    }
}

/// Where `container`'s measured glass is saved by default, beside the
/// volume calibrations: `glass-CONTAINER.toml`.
pub fn default_path(container: &str) -> Result<PathBuf, CalibrationError> {
    Ok(calibration_dir()?.join(format!("glass-{container}.toml")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weighed(target_pct: f64, nominal_ml: f64, readings_ml: &[f64]) -> Weighed {
        Weighed {
            target_pct,
            level_pct: target_pct,
            nominal_ml,
            readings_ml: readings_ml.to_vec(),
        }
    }

    #[test]
    fn glass_fit_finds_the_factor_works() {
        // A glass 4 % larger than the catalogue's, read without error.
        let g = Glass::fit(
            "cup",
            "test",
            Some(7),
            "1",
            &[
                weighed(40.0, 140.0, &[145.6, 145.6]),
                weighed(80.0, 280.0, &[291.2]),
            ],
        )
        .expect("fits");
        assert!((g.volume_factor - 1.04).abs() < 1e-9, "{}", g.volume_factor);
        assert!(g.max_residual_ml < 1e-9);
        assert!((g.volume_ml(200.0) - 208.0).abs() < 1e-9);
        // A mis-read point shows as a residual, both ways.
        let g = Glass::fit(
            "cup",
            "test",
            Some(7),
            "1",
            &[
                weighed(40.0, 140.0, &[150.0]),
                weighed(80.0, 280.0, &[280.0]),
            ],
        )
        .expect("fits");
        assert!(g.points[0].residual_ml > 5.0 && g.points[1].residual_ml < -1.0);
    }

    #[test]
    fn glass_fit_refuses_nonsense_fails() {
        assert!(Glass::fit("cup", "t", None, "1", &[]).is_err());
        assert!(Glass::fit("cup", "t", None, "1", &[weighed(40.0, 140.0, &[])]).is_err());
        assert!(Glass::fit("cup", "t", None, "1", &[weighed(40.0, 0.0, &[140.0])]).is_err());
        assert!(Glass::fit("cup", "t", None, "1", &[weighed(40.0, f64::NAN, &[1.0])]).is_err());
        // Twice the catalogue's volume is another kind of glass.
        let e = Glass::fit("cup", "t", None, "1", &[weighed(40.0, 140.0, &[280.0])])
            .expect_err("refused");
        assert!(e.to_string().contains("not that kind of glass"), "{e}");
    }

    #[test]
    fn glass_mismatch_names_the_other_glass_works() {
        let g =
            Glass::fit("cup", "t", Some(7), "1", &[weighed(40.0, 140.0, &[140.0])]).expect("fits");
        assert_eq!(g.mismatch("cup", 7), None);
        assert!(g
            .mismatch("cup", 8)
            .is_some_and(|m| m.contains("--perturb 7")));
        assert!(g.mismatch("bowl", 7).is_some_and(|m| m.contains("a cup")));
        let real = Glass {
            sim_glass: None,
            ..g
        };
        assert!(real.mismatch("cup", 7).is_some());
    }

    #[test]
    fn glass_save_and_load_works() {
        let dir = std::env::temp_dir().join(format!("pour-glass-test-{}", std::process::id()));
        let path = dir.join("glass-cup.toml");
        let g = Glass::fit(
            "cup",
            "t",
            Some(3),
            "2",
            &[weighed(60.0, 210.0, &[205.0, 206.0])],
        )
        .expect("fits");
        g.save(&path).expect("saved");
        assert_eq!(Glass::load(&path).expect("loaded"), g);
        // A hand-edited factor out of range is refused by name.
        let text = std::fs::read_to_string(&path).expect("read");
        let factor_line = text
            .lines()
            .find(|l| l.starts_with("volume_factor"))
            .expect("a factor line")
            .to_string();
        std::fs::write(&path, text.replace(&factor_line, "volume_factor = 3.0")).expect("written");
        let e = Glass::load(&path).expect_err("refused");
        assert!(e.to_string().contains("glass-cup.toml"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
