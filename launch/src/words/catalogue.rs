//! What the cell offers a request in words: the drinks it has cans of, the
//! containers it knows (each with its volume curve) and the controller's
//! limits. pour-sim owns the data files (`pour-sim --list --json`) and
//! rt-control its limits (`rt-control --limits`); a robot cell would read
//! the same from its catalogue of measured glasses and its controller.

use crate::supervisor::{describe, sibling, SupervisorError};
use serde::Deserialize;
use std::path::Path;
use std::process::Command;

/// Why the catalogue could not be had.
#[derive(Debug, thiserror::Error)]
pub enum CatalogueError {
    /// pour-sim or rt-control is not next to `pour`.
    #[error(transparent)]
    Missing(#[from] SupervisorError),
    /// The program could not be run.
    #[error("running {program}: {source}")]
    Run {
        program: String,
        source: std::io::Error,
    },
    /// The program ran and failed; `said` is its first line on stderr.
    #[error("{program} failed ({how}): {said}")]
    Failed {
        program: String,
        how: String,
        said: String,
    },
    /// Its answer was not the JSON object expected.
    #[error("{program} answered with unexpected JSON: {source}")]
    Json {
        program: String,
        source: serde_json::Error,
    },
    /// A container's curve cannot convert volumes to levels.
    #[error("container '{name}': {why}")]
    BadCurve { name: String, why: &'static str },
}

/// One container and its volume against level.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ContainerInfo {
    pub name: String,
    /// `false` for `none` (no container under the can).
    pub present: bool,
    #[serde(default)]
    pub transparent: bool,
    /// Volume up to the rim, ml.
    #[serde(default)]
    pub capacity_ml: f64,
    /// `[level_pct, volume_ml]` from 0 to 100 %, both rising.
    #[serde(default)]
    pub volume_curve: Vec<[f64; 2]>,
}

impl ContainerInfo {
    /// A container from its curve, checked (levels from 0 to 100, volumes
    /// rising, capacity the volume at 100 %).
    pub fn new(
        name: &str,
        transparent: bool,
        volume_curve: Vec<[f64; 2]>,
    ) -> Result<Self, CatalogueError> {
        let info = ContainerInfo {
            name: name.to_string(),
            present: true,
            transparent,
            capacity_ml: volume_curve.last().map_or(0.0, |p| p[1]),
            volume_curve,
        };
        info.check()?;
        Ok(info)
    }

    /// A cylinder's straight curve, ml at the rim (for tests and examples).
    pub fn cylinder(name: &str, capacity_ml: f64) -> Self {
        ContainerInfo {
            name: name.to_string(),
            present: true,
            transparent: true,
            capacity_ml,
            volume_curve: vec![[0.0, 0.0], [100.0, capacity_ml]],
        }
    }

    fn check(&self) -> Result<(), CatalogueError> {
        if !self.present {
            return Ok(());
        }
        let bad = |why| CatalogueError::BadCurve {
            name: self.name.clone(),
            why,
        };
        let c = &self.volume_curve;
        if c.len() < 2 || c.iter().flatten().any(|v| !v.is_finite()) {
            return Err(bad("fewer than two points, or a value not finite"));
        }
        if c[0] != [0.0, 0.0] || c[c.len() - 1][0] != 100.0 {
            return Err(bad("the curve must run from [0, 0] to level 100 %"));
        }
        if c.windows(2)
            .any(|w| w[1][0] <= w[0][0] || w[1][1] <= w[0][1])
        {
            return Err(bad("levels and volumes must rise"));
        }
        if (c[c.len() - 1][1] - self.capacity_ml).abs() > 0.5 {
            return Err(bad("the capacity is not the volume at the rim"));
        }
        Ok(())
    }

    /// The same kind of container holding `factor` times this one's
    /// volume at every level (a measured glass, [`crate::glass`]).
    pub fn scaled(&self, factor: f64) -> ContainerInfo {
        ContainerInfo {
            capacity_ml: self.capacity_ml * factor,
            volume_curve: self
                .volume_curve
                .iter()
                .map(|&[level, volume]| [level, volume * factor])
                .collect(),
            ..self.clone()
        }
    }

    /// Volume below `level_pct` of the inner height, ml (clamped to
    /// 0-100 %).
    pub fn volume_ml_at(&self, level_pct: f64) -> f64 {
        interpolate(&self.volume_curve, level_pct, 0, 1)
    }

    /// Level of a content of `volume_ml`, % of the inner height (clamped
    /// to the capacity).
    pub fn level_pct_at(&self, volume_ml: f64) -> f64 {
        interpolate(&self.volume_curve, volume_ml, 1, 0)
    }
}

/// Piecewise-linear `y(x)` through `curve`, clamped at its ends.
fn interpolate(curve: &[[f64; 2]], x: f64, xi: usize, yi: usize) -> f64 {
    let (Some(first), Some(last)) = (curve.first(), curve.last()) else {
        return 0.0;
    };
    if x.is_nan() || x <= first[xi] {
        return first[yi];
    }
    if x >= last[xi] {
        return last[yi];
    }
    for w in curve.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= b[xi] {
            let t = (x - a[xi]) / (b[xi] - a[xi]);
            return a[yi] + t * (b[yi] - a[yi]);
        }
    }
    last[yi]
}

/// What rt-control holds every request to.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct ControllerLimits {
    /// The controller's capacity limit, fraction of the container's height.
    pub capacity_level: f64,
    /// A target at or above that limit aims this much below it, fraction.
    pub capacity_margin: f64,
    /// What the can holds when full, ml.
    pub can_fill_ml: f64,
    /// The controller's can model: the tilt at which a full can starts to
    /// pour, degrees, and the time constant its excess drains with, ms.
    #[serde(default = "default_flow_start_tilt_deg")]
    pub can_flow_start_tilt_deg: f64,
    #[serde(default = "default_drain_time_ms")]
    pub drain_time_ms: u64,
}

fn default_flow_start_tilt_deg() -> f64 {
    ControllerLimits::default().can_flow_start_tilt_deg
}

fn default_drain_time_ms() -> u64 {
    ControllerLimits::default().drain_time_ms
}

impl Default for ControllerLimits {
    /// rt-control's defaults (`rt-control --limits`), for tests.
    fn default() -> Self {
        ControllerLimits {
            capacity_level: 0.92,
            capacity_margin: 0.01,
            can_fill_ml: 355.0,
            can_flow_start_tilt_deg: 28.92,
            drain_time_ms: 2000,
        }
    }
}

impl ControllerLimits {
    /// The highest level a pour is aimed at, % of the height.
    pub fn most_level_pct(&self) -> f64 {
        100.0 * (self.capacity_level - self.capacity_margin)
    }
}

/// Everything the interpreters check a request against.
#[derive(Debug, Clone, PartialEq)]
pub struct Catalogue {
    /// Drink names as pour-sim knows them (`coke`, `mtn-dew`, ...).
    pub drinks: Vec<String>,
    pub containers: Vec<ContainerInfo>,
    pub limits: ControllerLimits,
}

#[derive(Debug, Deserialize)]
struct SimList {
    drinks: Vec<String>,
    containers: Vec<ContainerInfo>,
    /// Nominal density per drink, g/ml.
    #[serde(default)]
    drink_densities_g_ml: std::collections::BTreeMap<String, f64>,
}

impl Catalogue {
    /// The catalogue of the cell whose binaries are in `dir`: asks
    /// pour-sim, and rt-control under `controller_config` (its limits may
    /// be configured).
    pub fn from_cell(dir: &Path, controller_config: Option<&Path>) -> Result<Self, CatalogueError> {
        let list: SimList = ask_json(&sibling(dir, "pour-sim")?, &["--list", "--json"])?;
        let limits = Catalogue::limits_of(&sibling(dir, "rt-control")?, controller_config)?;
        Catalogue::new(list.drinks, list.containers, limits)
    }

    /// What the cell's rt-control (under `controller_config`) holds a
    /// request to, and its can model.
    pub fn limits_of(
        control_bin: &Path,
        controller_config: Option<&Path>,
    ) -> Result<ControllerLimits, CatalogueError> {
        let mut args = vec!["--limits".to_string()];
        if let Some(path) = controller_config {
            args.extend(["--config".to_string(), path.display().to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        ask_json(control_bin, &args)
    }

    /// One container of the cell whose pour-sim is `sim_bin`, with its
    /// volume curve checked (`None`: pour-sim does not know it, or it is
    /// no container).
    pub fn container_of(
        sim_bin: &Path,
        name: &str,
    ) -> Result<Option<ContainerInfo>, CatalogueError> {
        let list: SimList = ask_json(sim_bin, &["--list", "--json"])?;
        let found = list
            .containers
            .into_iter()
            .find(|c| c.present && c.name == name);
        if let Some(c) = &found {
            c.check()?;
        }
        Ok(found)
    }

    /// The nominal density of `drink` in the cell whose pour-sim is
    /// `sim_bin`, g/ml (`None`: pour-sim does not give one).
    pub fn drink_density_of(sim_bin: &Path, drink: &str) -> Result<Option<f64>, CatalogueError> {
        let list: SimList = ask_json(sim_bin, &["--list", "--json"])?;
        Ok(list
            .drink_densities_g_ml
            .get(drink)
            .copied()
            .filter(|d| d.is_finite() && *d > 0.0))
    }

    /// A catalogue from its parts, every curve checked.
    pub fn new(
        drinks: Vec<String>,
        containers: Vec<ContainerInfo>,
        limits: ControllerLimits,
    ) -> Result<Self, CatalogueError> {
        for c in &containers {
            c.check()?;
        }
        Ok(Catalogue {
            drinks,
            containers,
            limits,
        })
    }

    /// The containers one can pour into (`none` left out).
    pub fn container(&self, name: &str) -> Option<&ContainerInfo> {
        self.containers.iter().find(|c| c.present && c.name == name)
    }

    pub fn has_drink(&self, name: &str) -> bool {
        self.drinks.iter().any(|d| d == name)
    }

    /// The drinks as a list a person reads: "beer, coke or water".
    pub fn drink_list(&self) -> String {
        or_list(&self.drinks)
    }

    /// The containers one can name, as a list a person reads.
    pub fn container_list(&self) -> String {
        let names: Vec<String> = self
            .containers
            .iter()
            .filter(|c| c.present)
            .map(|c| c.name.clone())
            .collect();
        or_list(&names)
    }
}

/// "a, b or c".
pub(crate) fn or_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

/// Runs `program args` and reads its stdout as one JSON object.
fn ask_json<T: serde::de::DeserializeOwned>(
    program: &Path,
    args: &[&str],
) -> Result<T, CatalogueError> {
    let name = program.display().to_string();
    let output = Command::new(program)
        .args(args)
        .output()
        .map_err(|source| CatalogueError::Run {
            program: name.clone(),
            source,
        })?;
    if !output.status.success() {
        return Err(CatalogueError::Failed {
            program: format!("{name} {}", args.join(" ")),
            how: describe(output.status),
            said: String::from_utf8_lossy(&output.stderr)
                .lines()
                .next()
                .unwrap_or("")
                .trim()
                .to_string(),
        });
    }
    serde_json::from_slice(&output.stdout).map_err(|source| CatalogueError::Json {
        program: name,
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_container_holds_the_factor_works() {
        let cup = ContainerInfo::new("cup", true, vec![[0.0, 0.0], [50.0, 150.0], [100.0, 350.0]])
            .expect("a curve");
        let measured = cup.scaled(0.9);
        assert!(measured.check().is_ok());
        assert!((measured.capacity_ml - 315.0).abs() < 1e-9);
        assert!((measured.volume_ml_at(50.0) - 135.0).abs() < 1e-9);
        // The same volume stands higher in the smaller glass.
        assert!(measured.level_pct_at(150.0) > cup.level_pct_at(150.0));
    }
}
