//! The room's local light as data: one lamp with a position (a ceiling
//! lamp or a window), the share of the light at the container that is its
//! own, and its slow changes during a pour (a cloud over the window, a
//! person walking between the lamp and the table), parsed from the
//! `[lamp]` section of `sim/data/cameras/*.toml`. The renderer draws one
//! value of each range per seed (`render::lighting`).

use serde::Deserialize;

use crate::data_files::{DataFileError, DataKind};
use crate::perturb::Param;

/// The lamp of one camera placement.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LampSpec {
    /// Centre of the lamp (or the window), world m.
    pub position_m: [f64; 3],
    /// How far the lamp may sit from `position_m` in a set-up, mm per axis.
    pub position_spread_mm: [f64; 3],
    /// Share of the light on the table at the container that comes from
    /// the lamp (the rest is the room's diffuse light), 0 to 1.
    pub share: Param,
    /// Deepest dip of the lamp's light in a slow change (a cloud), fraction
    /// of the lamp's light.
    pub cloud_depth: Param,
    /// Period of the slow change, s.
    pub cloud_period_s: Param,
    /// How much of the lamp's light a person walking by takes away, at the
    /// middle of their shadow.
    pub passer_depth: Param,
    /// How long the person's shadow takes to cross the view, s.
    pub passer_crossing_s: Param,
    /// When the person walks by, s after the camera starts.
    pub passer_at_s: Param,
}

impl LampSpec {
    /// Checks the ranges; `name` is the camera's.
    pub(crate) fn validate(&self, name: &str) -> Result<(), DataFileError> {
        let bad = |key, reason| DataFileError::invalid(DataKind::Camera, name, key, reason);
        let finite = self.position_m.iter().all(|x| x.is_finite());
        if !finite || self.position_m[2] < 0.2 {
            return Err(bad(
                "lamp.position_m",
                "needs finite numbers, z at least 0.2 m",
            ));
        }
        if !self
            .position_spread_mm
            .iter()
            .all(|s| (0.0..=500.0).contains(s))
        {
            return Err(bad("lamp.position_spread_mm", "must be 0-500 mm per axis"));
        }
        const SHARE: &str = "needs range[0] <= nominal <= range[1] within [0, 1]";
        for (key, p) in [
            ("lamp.share", &self.share),
            ("lamp.cloud_depth", &self.cloud_depth),
            ("lamp.passer_depth", &self.passer_depth),
        ] {
            if !p.is_valid() || p.range[0] < 0.0 || p.range[1] > 1.0 {
                return Err(bad(key, SHARE));
            }
        }
        const TIME: &str = "needs range[0] <= nominal <= range[1], at least 0.5 s";
        for (key, p) in [
            ("lamp.cloud_period_s", &self.cloud_period_s),
            ("lamp.passer_crossing_s", &self.passer_crossing_s),
        ] {
            if !p.is_valid() || p.range[0] < 0.5 {
                return Err(bad(key, TIME));
            }
        }
        if !self.passer_at_s.is_valid() || self.passer_at_s.range[0] < 0.0 {
            return Err(bad(
                "lamp.passer_at_s",
                "needs 0 <= range[0] <= nominal <= range[1]",
            ));
        }
        Ok(())
    }
}
