//! Drinks: their density, how they look, and how they foam, parsed from
//! `sim/data/drinks/*.toml` into typed structs with validation.
//!
//! The presets are embedded with `include_str!`, so the binary works from any
//! directory; [`Drink::load_from_dir`] reads the same format from elsewhere.
//! Every physical number is a [`Param`] (nominal value and perturbation
//! range); the files say which figures are measured and which are estimates.

use std::path::Path;

use serde::Deserialize;

use crate::data_files::{self, DataFileError, DataKind};
use crate::perturb::Param;

/// Names of the embedded drinks, in the order [`Drink::list`] gives them.
const EMBEDDED: [(&str, &str); 5] = [
    ("coke", include_str!("../data/drinks/coke.toml")),
    ("mtn-dew", include_str!("../data/drinks/mtn-dew.toml")),
    ("sprite", include_str!("../data/drinks/sprite.toml")),
    ("water", include_str!("../data/drinks/water.toml")),
    ("beer", include_str!("../data/drinks/beer.toml")),
];

const NAMES: [&str; 5] = ["coke", "mtn-dew", "sprite", "water", "beer"];

/// Bubbles rising through the liquid, for the renderer.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bubbles {
    /// Bubbles released per second per ml of liquid in the container.
    pub rate_per_ml_s: Param,
    /// Diameter of a rising bubble, mm.
    pub diameter_mm: Param,
    /// How well bubbles show against the liquid, 0 (hidden) to 1.
    pub visibility: f64,
}

/// A drink, as read from its data file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drink {
    /// Name, as given to [`Drink::load`].
    pub name: String,
    /// Whether it is carbonated (foams, and lifts bubbles).
    pub carbonated: bool,
    /// Density, g/ml (the scale's mass to volume).
    pub density_g_ml: Param,
    /// Colour of the liquid seen through about 7 cm, RGB 0-255.
    pub colour: [u8; 3],
    /// How much of the background shows through about 7 cm, 0 to 1.
    pub translucency: f64,
    /// Colour of its foam, RGB 0-255.
    pub foam_colour: [u8; 3],
    /// Foam volume made per ml poured at the reference impact speed
    /// (a 10 cm fall) and flow (30 ml/s); see [`crate::foam`].
    pub foam_per_ml: Param,
    /// Time constant of the foam's exponential decay, s.
    pub foam_tau_s: Param,
    /// Optional Sauerbrei `c` of `ln V = a - b t - c t^2.5`, per s^2.5.
    #[serde(default)]
    pub sauerbrei_c_per_s2_5: Option<Param>,
    /// Share of a foam's volume that is liquid, returned as it collapses.
    pub foam_liquid_fraction: Param,
    /// Bubbles, for the renderer.
    pub bubbles: Bubbles,
}

impl Drink {
    /// Names of the embedded drinks.
    pub fn list() -> &'static [&'static str] {
        &NAMES
    }

    /// The embedded drink `name`.
    pub fn load(name: &str) -> Result<Drink, DataFileError> {
        let text = data_files::embedded(DataKind::Drink, &EMBEDDED, name)?;
        Drink::parse(name, text)
    }

    /// Drink `name` from `DIR/name.toml`; an unknown name lists the files
    /// that are there.
    pub fn load_from_dir(dir: &Path, name: &str) -> Result<Drink, DataFileError> {
        let text = data_files::from_dir(DataKind::Drink, dir, name)?;
        Drink::parse(name, &text)
    }

    /// Parses and validates the text of a drink file.
    pub fn from_toml_str(text: &str) -> Result<Drink, DataFileError> {
        Drink::parse("<text>", text)
    }

    fn parse(name: &str, text: &str) -> Result<Drink, DataFileError> {
        let drink: Drink = data_files::parse(DataKind::Drink, name, text)?;
        drink.validate()?;
        Ok(drink)
    }

    fn validate(&self) -> Result<(), DataFileError> {
        let bad = |key, reason| DataFileError::invalid(DataKind::Drink, &self.name, key, reason);
        const ORDER: &str = "needs finite numbers with range[0] <= nominal <= range[1]";
        let params: [(&'static str, &Param); 6] = [
            ("density_g_ml", &self.density_g_ml),
            ("foam_per_ml", &self.foam_per_ml),
            ("foam_tau_s", &self.foam_tau_s),
            ("foam_liquid_fraction", &self.foam_liquid_fraction),
            ("bubbles.rate_per_ml_s", &self.bubbles.rate_per_ml_s),
            ("bubbles.diameter_mm", &self.bubbles.diameter_mm),
        ];
        for (key, p) in params {
            if !p.is_valid() {
                return Err(bad(key, ORDER));
            }
        }
        if self.density_g_ml.range[0] <= 0.5 || self.density_g_ml.range[1] > 2.0 {
            return Err(bad("density_g_ml", "must lie in (0.5, 2.0] g/ml"));
        }
        if !(0.0..=1.0).contains(&self.translucency) {
            return Err(bad("translucency", "must lie in [0, 1]"));
        }
        if !(0.0..=1.0).contains(&self.bubbles.visibility) {
            return Err(bad("bubbles.visibility", "must lie in [0, 1]"));
        }
        if self.foam_per_ml.range[0] < 0.0 || self.foam_per_ml.range[1] > 5.0 {
            return Err(bad("foam_per_ml", "must lie in [0, 5] ml of foam per ml"));
        }
        if self.foam_tau_s.range[0] <= 0.0 {
            return Err(bad("foam_tau_s", "must be positive, s"));
        }
        let f = self.foam_liquid_fraction.range;
        if f[0] <= 0.0 || f[1] > 0.5 {
            return Err(bad("foam_liquid_fraction", "must lie in (0, 0.5]"));
        }
        if let Some(c) = &self.sauerbrei_c_per_s2_5 {
            if !c.is_valid() {
                return Err(bad("sauerbrei_c_per_s2_5", ORDER));
            }
            if c.range[0] < 0.0 {
                return Err(bad("sauerbrei_c_per_s2_5", "must not be negative"));
            }
        }
        if self.bubbles.rate_per_ml_s.range[0] < 0.0 || self.bubbles.diameter_mm.range[0] <= 0.0 {
            return Err(bad(
                "bubbles",
                "rate must not be negative and diameter must be positive",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drink_every_preset_loads_works() {
        for name in Drink::list() {
            let d = Drink::load(name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(d.name, *name);
        }
    }

    #[test]
    fn drink_unknown_lists_names_fails() {
        let e = Drink::load("lemonade").unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("lemonade") && text.contains("coke") && text.contains("beer"),
            "{text}"
        );
    }

    #[test]
    fn drink_from_dir_matches_embedded_works() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/drinks");
        for name in Drink::list() {
            let a = Drink::load_from_dir(&dir, name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(a, Drink::load(name).unwrap_or_else(|e| panic!("{e}")));
        }
        assert!(matches!(
            Drink::load_from_dir(&dir, "../drinks/coke"),
            Err(DataFileError::Unknown {
                kind: DataKind::Drink,
                ..
            })
        ));
    }

    #[test]
    fn drink_out_of_range_fails() {
        let text = include_str!("../data/drinks/coke.toml")
            .replace("translucency = 0.05", "translucency = 1.5");
        let e = Drink::from_toml_str(&text).unwrap_err();
        assert!(e.to_string().contains("translucency"), "{e}");
    }
}
