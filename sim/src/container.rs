//! Target containers: a surface of revolution given by its inner radius
//! against height, parsed from `sim/data/containers/*.toml`, with the tables
//! that turn a volume into a height and back.
//!
//! The profile is piecewise linear, so each slice is a frustum and the
//! volume up to any height is exact; the cumulative volume at each profile
//! point and a table of heights at evenly spaced volumes are built once in
//! [`Container::new`], and lookups interpolate (then one Newton step makes the
//! height exact). Nothing allocates after construction.

use std::f64::consts::PI;
use std::path::Path;

use serde::Deserialize;

use crate::can::M3_PER_ML;
use crate::data_files::{self, DataFileError, DataKind};
use crate::perturb::{Knob, Param, Perturbation};

const EMBEDDED: [(&str, &str); 5] = [
    ("cup", include_str!("../data/containers/cup.toml")),
    (
        "measuring-cup",
        include_str!("../data/containers/measuring-cup.toml"),
    ),
    ("bowl", include_str!("../data/containers/bowl.toml")),
    ("mug", include_str!("../data/containers/mug.toml")),
    ("none", include_str!("../data/containers/none.toml")),
];

const NAMES: [&str; 5] = ["cup", "measuring-cup", "bowl", "mug", "none"];

/// Entries of the volume-to-height table.
const HEIGHT_TABLE_LEN: usize = 1025;

/// A container file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContainerSpec {
    name: String,
    /// `false` for the `none` preset: no container at all.
    #[serde(default = "yes")]
    present: bool,
    #[serde(default)]
    transparent: bool,
    #[serde(default)]
    tint: [u8; 3],
    #[serde(default)]
    wall_thickness_mm: f64,
    #[serde(default)]
    bottom_thickness_mm: f64,
    #[serde(default)]
    profile: Vec<[f64; 2]>,
    #[serde(default)]
    graduations_ml: Vec<f64>,
    #[serde(default)]
    perturbation: ContainerRanges,
}

/// How far one container of a kind differs from its file's nominal one,
/// and how it stands on the table: the `[perturbation]` table of a
/// container file (each range with where it comes from). Without one,
/// nothing moves.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerRanges {
    /// Factor on every radius of the profile.
    pub radius_factor: Param,
    /// Factor on every height of the profile.
    pub height_factor: Param,
    /// Factor on the wall's thickness.
    pub wall_thickness_factor: Param,
    /// Factor on how far the tint is from white (`255 - tint`): a clearer
    /// or a more coloured piece of the same material.
    pub tint_strength: Param,
    /// Where the printed marks start, deg of azimuth from the direction of
    /// the camera, counter-clockwise seen from above (how the cup was put
    /// down).
    pub graduation_azimuth_deg: Param,
}

/// The marks' azimuth of a container without a `[perturbation]` table,
/// deg: to the camera's side of the front, clear of the middle of the view.
const DEFAULT_GRADUATION_AZIMUTH_DEG: f64 = 31.5;

impl Default for ContainerRanges {
    fn default() -> Self {
        ContainerRanges {
            radius_factor: Param::fixed(1.0),
            height_factor: Param::fixed(1.0),
            wall_thickness_factor: Param::fixed(1.0),
            tint_strength: Param::fixed(1.0),
            graduation_azimuth_deg: Param::fixed(DEFAULT_GRADUATION_AZIMUTH_DEG),
        }
    }
}

fn yes() -> bool {
    true
}

/// A target container: inner surface of revolution, look, and tables.
#[derive(Debug, Clone, PartialEq)]
pub struct Container {
    name: String,
    transparent: bool,
    tint_rgb: [u8; 3],
    wall_thickness_m: f64,
    bottom_thickness_m: f64,
    /// (z, r) of the inner wall from the inner bottom, m.
    profile_m: Vec<(f64, f64)>,
    /// Volume below each profile point, m^3.
    cumulative_m3: Vec<f64>,
    /// Height at volume `k * capacity / (len - 1)`, m.
    height_at_volume_m: Vec<f64>,
    graduations_ml: Vec<f64>,
    /// Where a perturbation may take this container.
    ranges: ContainerRanges,
    /// Where the printed marks start, rad of azimuth from the camera.
    graduation_azimuth_rad: f64,
}

impl Container {
    /// Names of the embedded containers (including `none`).
    pub fn list() -> &'static [&'static str] {
        &NAMES
    }

    /// The embedded container `name`: `Ok(None)` for `none` (no container).
    pub fn load(name: &str) -> Result<Option<Container>, DataFileError> {
        let text = data_files::embedded(DataKind::Container, &EMBEDDED, name)?;
        Container::parse(name, text)
    }

    /// Container `name` from `DIR/name.toml`; an unknown name lists the
    /// files that are there.
    pub fn load_from_dir(dir: &Path, name: &str) -> Result<Option<Container>, DataFileError> {
        let text = data_files::from_dir(DataKind::Container, dir, name)?;
        Container::parse(name, &text)
    }

    /// Parses and validates the text of a container file.
    pub fn from_toml_str(text: &str) -> Result<Option<Container>, DataFileError> {
        Container::parse("<text>", text)
    }

    fn parse(name: &str, text: &str) -> Result<Option<Container>, DataFileError> {
        let spec: ContainerSpec = data_files::parse(DataKind::Container, name, text)?;
        if !spec.present {
            return Ok(None);
        }
        Container::new(
            &spec.name,
            &spec.profile,
            spec.wall_thickness_mm,
            spec.bottom_thickness_mm,
            spec.transparent,
            spec.tint,
            &spec.graduations_ml,
        )
        .and_then(|c| c.with_ranges(spec.perturbation))
        .map(Some)
    }

    /// The container with `ranges` as its perturbation ranges, checked.
    fn with_ranges(mut self, ranges: ContainerRanges) -> Result<Container, DataFileError> {
        let bad =
            |key, reason| DataFileError::invalid(DataKind::Container, &self.name, key, reason);
        const ORDER: &str = "needs finite numbers with range[0] <= nominal <= range[1]";
        for (key, p, lo, hi) in [
            (
                "perturbation.radius_factor",
                ranges.radius_factor,
                0.8,
                1.25,
            ),
            (
                "perturbation.height_factor",
                ranges.height_factor,
                0.8,
                1.25,
            ),
            (
                "perturbation.wall_thickness_factor",
                ranges.wall_thickness_factor,
                0.25,
                4.0,
            ),
            ("perturbation.tint_strength", ranges.tint_strength, 0.0, 3.0),
            (
                "perturbation.graduation_azimuth_deg",
                ranges.graduation_azimuth_deg,
                -90.0,
                90.0,
            ),
        ] {
            if !p.is_valid() {
                return Err(bad(key, ORDER));
            }
            if p.range[0] < lo || p.range[1] > hi {
                return Err(match key {
                    "perturbation.graduation_azimuth_deg" => bad(
                        key,
                        "must lie in [-90, 90] deg (the marks on the half facing the camera)",
                    ),
                    "perturbation.tint_strength" => bad(key, "must lie in [0, 3]"),
                    "perturbation.wall_thickness_factor" => bad(key, "must lie in [0.25, 4]"),
                    _ => bad(key, "must lie in [0.8, 1.25]"),
                });
            }
        }
        self.ranges = ranges;
        self.graduation_azimuth_rad = ranges.graduation_azimuth_deg.nominal.to_radians();
        Ok(self)
    }

    /// The container as it is under `perturbation`: radius, height, wall
    /// thickness and tint drawn from the ranges of its file, the marks
    /// turned to a drawn azimuth (the volume they mark stays, so they sit
    /// where that volume fills to in this container). The nominal
    /// perturbation gives the container unchanged. The ranges were checked
    /// when the file was read, so the drawn container is valid.
    pub fn perturbed(&self, perturbation: &Perturbation) -> Container {
        if perturbation.is_nominal() {
            return self.clone();
        }
        let r = &self.ranges;
        let radius = perturbation.pick(Knob::ContainerRadiusFactor, &r.radius_factor);
        let height = perturbation.pick(Knob::ContainerHeightFactor, &r.height_factor);
        let wall = perturbation.pick(Knob::ContainerWallFactor, &r.wall_thickness_factor);
        let tint = perturbation.pick(Knob::ContainerTintStrength, &r.tint_strength);
        let azimuth_deg = perturbation.pick(Knob::GraduationAzimuth, &r.graduation_azimuth_deg);
        let profile_mm: Vec<[f64; 2]> = self
            .profile_m
            .iter()
            .map(|&(z, rad)| [z * 1e3 * height, (rad * 1e3 * radius).clamp(1.0, 500.0)])
            .collect();
        let tint_rgb = self.tint_rgb.map(|c| {
            (255.0 - (255.0 - f64::from(c)) * tint)
                .round()
                .clamp(0.0, 255.0) as u8
        });
        // Marks beyond the drawn capacity are not printed.
        let capacity_ml: f64 = {
            let scale = radius * radius * height;
            self.capacity_ml() * scale
        };
        let graduations_ml: Vec<f64> = self
            .graduations_ml
            .iter()
            .copied()
            .filter(|&g| g < capacity_ml)
            .collect();
        let built = Container::new(
            &self.name,
            &profile_mm,
            (self.wall_thickness_m * 1e3 * wall).min(50.0),
            self.bottom_thickness_m * 1e3,
            self.transparent,
            tint_rgb,
            &graduations_ml,
        );
        match built {
            Ok(mut c) => {
                c.ranges = *r;
                c.graduation_azimuth_rad = azimuth_deg.to_radians();
                c
            }
            // Unreachable with checked ranges; keep the nominal container.
            Err(_) => self.clone(),
        }
    }

    /// The perturbation ranges of the container's file.
    pub fn ranges(&self) -> &ContainerRanges {
        &self.ranges
    }

    /// Where the printed marks start, rad of azimuth from the direction of
    /// the camera (counter-clockwise seen from above).
    pub fn graduation_azimuth_rad(&self) -> f64 {
        self.graduation_azimuth_rad
    }

    /// Builds a container from its profile (`[z_mm, r_mm]`, z from 0 strictly
    /// increasing, r positive) and look, and precomputes its tables.
    pub fn new(
        name: &str,
        profile_mm: &[[f64; 2]],
        wall_thickness_mm: f64,
        bottom_thickness_mm: f64,
        transparent: bool,
        tint_rgb: [u8; 3],
        graduations_ml: &[f64],
    ) -> Result<Container, DataFileError> {
        let bad = |key, reason| DataFileError::invalid(DataKind::Container, name, key, reason);
        if profile_mm.len() < 2 {
            return Err(bad("profile", "needs at least two [z_mm, r_mm] points"));
        }
        if profile_mm.iter().flatten().any(|v| !v.is_finite()) {
            return Err(bad("profile", "needs finite numbers"));
        }
        if profile_mm[0][0] != 0.0 {
            return Err(bad("profile", "must start at z_mm = 0 (the inner bottom)"));
        }
        if profile_mm.windows(2).any(|w| w[1][0] <= w[0][0]) {
            return Err(bad("profile", "needs strictly increasing z_mm"));
        }
        if profile_mm.iter().any(|p| p[1] < 1.0 || p[1] > 500.0) {
            return Err(bad("profile", "needs r_mm in [1, 500]"));
        }
        if !(0.0..=50.0).contains(&wall_thickness_mm) {
            return Err(bad("wall_thickness_mm", "must lie in [0, 50] mm"));
        }
        if !(0.0..=50.0).contains(&bottom_thickness_mm) {
            return Err(bad("bottom_thickness_mm", "must lie in [0, 50] mm"));
        }
        let profile_m: Vec<(f64, f64)> = profile_mm
            .iter()
            .map(|p| (p[0] * 1e-3, p[1] * 1e-3))
            .collect();
        let mut cumulative_m3 = Vec::with_capacity(profile_m.len());
        let mut total = 0.0;
        cumulative_m3.push(0.0);
        for w in profile_m.windows(2) {
            total += frustum_m3(w[0].1, w[1].1, w[1].0 - w[0].0);
            cumulative_m3.push(total);
        }
        if graduations_ml
            .iter()
            .any(|g| !g.is_finite() || *g <= 0.0 || *g * M3_PER_ML > total)
        {
            return Err(bad(
                "graduations_ml",
                "marks must be positive and within the capacity",
            ));
        }
        let mut container = Container {
            name: name.to_owned(),
            transparent,
            tint_rgb,
            wall_thickness_m: wall_thickness_mm * 1e-3,
            bottom_thickness_m: bottom_thickness_mm * 1e-3,
            profile_m,
            cumulative_m3,
            height_at_volume_m: Vec::new(),
            graduations_ml: graduations_ml.to_vec(),
            ranges: ContainerRanges::default(),
            graduation_azimuth_rad: DEFAULT_GRADUATION_AZIMUTH_DEG.to_radians(),
        };
        // Heights at even volumes by bisection on the exact volume: slow, once.
        let mut table = Vec::with_capacity(HEIGHT_TABLE_LEN);
        let top = container.inner_height_m();
        for k in 0..HEIGHT_TABLE_LEN {
            let v = total * k as f64 / (HEIGHT_TABLE_LEN - 1) as f64;
            let (mut lo, mut hi) = (0.0, top);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if container.volume_m3_at_height(mid) < v {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            table.push(0.5 * (lo + hi));
        }
        container.height_at_volume_m = table;
        Ok(container)
    }

    /// Name, as given to [`Container::load`].
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Whether the camera sees the contents through the wall.
    pub fn transparent(&self) -> bool {
        self.transparent
    }

    /// Tint of the glass (transparent) or colour of the body (opaque), RGB.
    pub fn tint_rgb(&self) -> [u8; 3] {
        self.tint_rgb
    }

    /// Wall thickness, m.
    pub fn wall_thickness_m(&self) -> f64 {
        self.wall_thickness_m
    }

    /// Thickness of the bottom below the inner bottom, m.
    pub fn bottom_thickness_m(&self) -> f64 {
        self.bottom_thickness_m
    }

    /// The inner wall, (z, r) from the inner bottom, m, for the renderer.
    pub fn profile_m(&self) -> &[(f64, f64)] {
        &self.profile_m
    }

    /// Printed marks, ml.
    pub fn graduations_ml(&self) -> &[f64] {
        &self.graduations_ml
    }

    /// Inner height (the rim), m.
    pub fn inner_height_m(&self) -> f64 {
        self.profile_m[self.profile_m.len() - 1].0
    }

    /// Inner radius at the rim, m.
    pub fn rim_radius_m(&self) -> f64 {
        self.profile_m[self.profile_m.len() - 1].1
    }

    /// Volume up to the rim, ml.
    pub fn capacity_ml(&self) -> f64 {
        self.capacity_m3() / M3_PER_ML
    }

    /// Volume up to the rim, m^3.
    pub fn capacity_m3(&self) -> f64 {
        self.cumulative_m3[self.cumulative_m3.len() - 1]
    }

    /// Inner radius at height `z_m` (clamped to the profile), m.
    pub fn radius_m_at(&self, z_m: f64) -> f64 {
        let (i, t) = self.segment(z_m);
        let (a, b) = (self.profile_m[i], self.profile_m[i + 1]);
        a.1 + (b.1 - a.1) * t
    }

    /// Horizontal cross-section at height `z_m`, m^2.
    pub fn cross_section_m2(&self, z_m: f64) -> f64 {
        let r = self.radius_m_at(z_m);
        PI * r * r
    }

    /// Volume below height `z_m` (clamped to [0, rim]), ml.
    pub fn volume_ml_at_height(&self, z_m: f64) -> f64 {
        self.volume_m3_at_height(z_m) / M3_PER_ML
    }

    /// Height of a content of `v_ml` (clamped to [0, capacity]), m.
    pub fn height_m_at_volume(&self, v_ml: f64) -> f64 {
        self.height_m_at_volume_m3(v_ml * M3_PER_ML)
    }

    /// Height as a fraction of the inner height for a content of `v_ml`
    /// (the paper's level %, divided by 100).
    pub fn level_fraction(&self, v_ml: f64) -> f64 {
        self.height_m_at_volume(v_ml) / self.inner_height_m()
    }

    /// Volume below height `z_m`, m^3.
    pub fn volume_m3_at_height(&self, z_m: f64) -> f64 {
        let top = self.inner_height_m();
        if z_m.is_nan() || z_m <= 0.0 {
            return 0.0;
        }
        if z_m >= top {
            return self.capacity_m3();
        }
        let (i, t) = self.segment(z_m);
        let (a, b) = (self.profile_m[i], self.profile_m[i + 1]);
        let r = a.1 + (b.1 - a.1) * t;
        self.cumulative_m3[i] + frustum_m3(a.1, r, z_m - a.0)
    }

    /// Height of a content of `v_m3` (clamped to [0, capacity]), m.
    pub fn height_m_at_volume_m3(&self, v_m3: f64) -> f64 {
        let cap = self.capacity_m3();
        if v_m3.is_nan() || v_m3 <= 0.0 {
            return 0.0;
        }
        if v_m3 >= cap {
            return self.inner_height_m();
        }
        let n = self.height_at_volume_m.len() - 1;
        let x = v_m3 / cap * n as f64;
        let k = (x as usize).min(n - 1);
        let f = x - k as f64;
        let z = self.height_at_volume_m[k]
            + (self.height_at_volume_m[k + 1] - self.height_at_volume_m[k]) * f;
        // One Newton step on the exact volume: the table's chord error is
        // second order, this makes it fourth.
        let err = self.volume_m3_at_height(z) - v_m3;
        (z - err / self.cross_section_m2(z)).clamp(0.0, self.inner_height_m())
    }

    /// Profile segment holding `z_m` and the fraction along it.
    fn segment(&self, z_m: f64) -> (usize, f64) {
        let p = &self.profile_m;
        let last = p.len() - 2;
        // Profiles have a handful of points: the first with z above is found
        // in a few comparisons.
        let i = p[1..].partition_point(|q| q.0 < z_m).min(last);
        let (a, b) = (p[i], p[i + 1]);
        (i, ((z_m - a.0) / (b.0 - a.0)).clamp(0.0, 1.0))
    }
}

/// Volume of a frustum with end radii `r0`, `r1` and height `h`, m^3.
fn frustum_m3(r0: f64, r1: f64, h: f64) -> f64 {
    PI * h * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0
}

#[cfg(test)]
mod tests {
    #[test]
    fn container_perturbed_stays_in_ranges_works() {
        let cup = Container::load("measuring-cup").unwrap().unwrap();
        assert_eq!(cup.perturbed(&Perturbation::nominal()), cup);
        let r = *cup.ranges();
        let (mut azimuth_moved, mut size_moved) = (false, false);
        for seed in 1..100 {
            let p = cup.perturbed(&Perturbation::draw(seed));
            assert_eq!(p, cup.perturbed(&Perturbation::draw(seed)));
            let radius = p.rim_radius_m() / cup.rim_radius_m();
            let height = p.inner_height_m() / cup.inner_height_m();
            let wall = p.wall_thickness_m() / cup.wall_thickness_m();
            let azimuth = p.graduation_azimuth_rad().to_degrees();
            let inside =
                |v: f64, param: Param| (param.range[0] - 1e-9..=param.range[1] + 1e-9).contains(&v);
            assert!(
                inside(radius, r.radius_factor),
                "seed {seed}: radius x{radius}"
            );
            assert!(
                inside(height, r.height_factor),
                "seed {seed}: height x{height}"
            );
            assert!(
                inside(wall, r.wall_thickness_factor),
                "seed {seed}: wall x{wall}"
            );
            assert!(
                inside(azimuth, r.graduation_azimuth_deg),
                "seed {seed}: {azimuth} deg"
            );
            azimuth_moved |= azimuth < 0.0;
            size_moved |= (radius - 1.0).abs() > 0.01;
            // The marks sit where their volumes fill to in this container.
            for &ml in p.graduations_ml() {
                assert!(ml < p.capacity_ml());
            }
        }
        assert!(azimuth_moved && size_moved);
    }

    #[test]
    fn container_bad_perturbation_range_is_named_fails() {
        let text = include_str!("../data/containers/cup.toml")
            .replace("range = [0.97, 1.03] }", "range = [0.5, 1.03] }");
        let e = Container::from_toml_str(&text).unwrap_err();
        assert!(e.to_string().contains("perturbation.radius_factor"), "{e}");
    }

    use super::*;

    fn load(name: &str) -> Container {
        match Container::load(name) {
            Ok(Some(c)) => c,
            Ok(None) => panic!("{name} is no container"),
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn container_presets_capacity_works() {
        let cup = load("cup");
        assert!(
            (cup.capacity_ml() - 352.9).abs() < 0.5,
            "{}",
            cup.capacity_ml()
        );
        let mc = load("measuring-cup");
        assert!(
            (mc.capacity_ml() - 320.0).abs() < 3.0,
            "{}",
            mc.capacity_ml()
        );
        let bowl = load("bowl");
        assert!(
            (bowl.capacity_ml() - 670.0).abs() < 10.0,
            "{}",
            bowl.capacity_ml()
        );
        let at30 = bowl.volume_ml_at_height(0.3 * bowl.inner_height_m());
        let at40 = bowl.volume_ml_at_height(0.4 * bowl.inner_height_m());
        assert!((138.0..=200.0).contains(&at30), "{at30}");
        assert!((200.0..=268.0).contains(&at40), "{at40}");
        assert!(bowl.volume_ml_at_height(0.6 * bowl.inner_height_m()) > 355.0);
        assert!(!load("mug").transparent());
        assert!(matches!(Container::load("none"), Ok(None)));
    }

    #[test]
    fn container_height_inverts_volume_works() {
        for name in ["cup", "measuring-cup", "bowl", "mug"] {
            let c = load(name);
            for k in 0..=200 {
                let v = c.capacity_ml() * k as f64 / 200.0;
                let z = c.height_m_at_volume(v);
                assert!((c.volume_ml_at_height(z) - v).abs() < 1e-6, "{name} {v}");
            }
            assert_eq!(c.level_fraction(c.capacity_ml()), 1.0);
        }
    }

    #[test]
    fn container_unknown_lists_names_fails() {
        let e = Container::load("vase").unwrap_err().to_string();
        assert!(
            e.contains("vase") && e.contains("measuring-cup") && e.contains("none"),
            "{e}"
        );
    }

    #[test]
    fn container_bad_profile_fails() {
        let e = Container::new(
            "x",
            &[[0.0, 30.0], [0.0, 30.0]],
            1.0,
            1.0,
            true,
            [0; 3],
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("profile"), "{e}");
    }

    #[test]
    fn container_from_dir_matches_embedded_works() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/containers");
        for name in Container::list() {
            let a = Container::load_from_dir(&dir, name).unwrap_or_else(|e| panic!("{e}"));
            let b = Container::load(name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(a, b);
        }
    }
}
