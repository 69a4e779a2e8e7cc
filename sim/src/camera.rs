//! Cameras as data: where the camera stands, what it looks at, the light and
//! sensor, and the room behind the container, parsed from
//! `sim/data/cameras/*.toml` (the paper's locations 1-3) into a typed
//! [`CameraConfig`] with validation.
//!
//! Every optical number that varies between set-ups has a perturbation range
//! next to its nominal value; [`CameraConfig::perturbed`] draws from them
//! under a seed (seed 0: nominal). The files say which figures are measured
//! and which are estimates.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Deserialize;

use crate::data_files::{self, DataFileError, DataKind};
use crate::perturb::Param;

/// The embedded cameras, in the order [`CameraConfig::list`] gives them.
const EMBEDDED: [(&str, &str); 3] = [
    ("1", include_str!("../data/cameras/1.toml")),
    ("2", include_str!("../data/cameras/2.toml")),
    ("3", include_str!("../data/cameras/3.toml")),
];

const NAMES: [&str; 3] = ["1", "2", "3"];

/// Mixed into a perturbation seed so that the camera's draws do not repeat
/// the physical parameters' draws of the same seed.
const CAMERA_STREAM: u64 = 0xca3e_7a5e_0f1e_1d5e;

/// The sensor and lens.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageSpec {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length the camera reports (its factory calibration), px: what
    /// perception is told. The lens's true focal length, principal point
    /// and distortion are in [`Lens`].
    pub focal_px: f64,
    /// Frames per second (the exposure drift runs on this clock).
    pub frame_rate_hz: f64,
}

/// How the real lens differs from the reported pinhole: the calibration's
/// error, an off-centre principal point and radial distortion
/// (Brown-Conrady `x_d = x (1 + k1 r^2 + k2 r^4)` on normalised image
/// coordinates). Drawn per camera seed; nominal is the ideal pinhole.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lens {
    /// True focal length minus the reported `image.focal_px`, px.
    pub focal_error_px: Param,
    /// Principal point right of the image centre, px.
    pub principal_offset_x_px: Param,
    /// Principal point below the image centre, px.
    pub principal_offset_y_px: Param,
    /// Radial distortion coefficient of r^2.
    pub k1: Param,
    /// Radial distortion coefficient of r^4.
    pub k2: Param,
}

/// How long the camera and perception take.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// From a frame's exposure until its estimate is published, ms.
    pub perception_latency_ms: Param,
}

/// Where the camera stands and looks, and how far a hand-placed tripod
/// strays from that.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Camera centre in the world (container axis at x = y = 0, inner
    /// bottom at z = 0), m.
    pub position_m: [f64; 3],
    /// Point the optical axis goes through, m.
    pub look_at_m: [f64; 3],
    /// Rotation about the optical axis, deg (positive: the image turns
    /// clockwise).
    pub roll_deg: f64,
    /// Perturbation: the position moves by up to this much along world x,
    /// y and z, mm.
    pub position_spread_mm: [f64; 3],
    /// Perturbation: the aim turns by up to this much in yaw and in pitch,
    /// deg.
    pub aim_spread_deg: f64,
    /// Perturbation: the roll changes by up to this much, deg.
    pub roll_spread_deg: f64,
}

/// Light level and sensor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Global gain of the room's light and the exposure (1: the colours
    /// the files give).
    pub exposure: Param,
    /// Amplitude of the auto-exposure's slow drift, fraction of the gain.
    pub drift: Param,
    /// Period of the drift's slowest component, s.
    pub drift_period_s: Param,
    /// Standard deviation of sensor noise, grey levels.
    pub noise_grey: Param,
}

/// What the back wall looks like.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WallLook {
    /// Painted: one colour, lit more strongly low down.
    Plain {
        /// RGB.
        rgb: [u8; 3],
    },
    /// A tiled backsplash: square tiles in a grid, grout between them.
    Tiles {
        /// Tile colour, RGB.
        rgb: [u8; 3],
        /// Grout colour, RGB.
        grout_rgb: [u8; 3],
        /// Tile pitch, mm.
        tile_mm: f64,
        /// Grout width, mm.
        grout_mm: f64,
    },
}

/// What the table top looks like.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TableLook {
    /// Wood: grain in slow stripes across x.
    Wood {
        /// RGB.
        rgb: [u8; 3],
    },
    /// A laminate or stone counter: a fine random speckle.
    Speckle {
        /// RGB.
        rgb: [u8; 3],
        /// Speckle contrast, fraction of the colour.
        contrast: f64,
        /// Speckle grain, mm.
        grain_mm: f64,
    },
}

/// The room behind and under the container.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Background {
    /// Where the back wall stands (world y), m.
    pub wall_distance_m: f64,
    /// The back wall.
    pub wall: WallLook,
    /// The table.
    pub table: TableLook,
}

/// A camera placement, as read from its data file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Name, as given to [`CameraConfig::load`].
    pub name: String,
    /// One line on the placement.
    pub description: String,
    /// Sensor and the calibration it reports.
    pub image: ImageSpec,
    /// The lens as it really is.
    pub lens: Lens,
    /// Frame to estimate.
    pub timing: Timing,
    /// Placement.
    pub pose: Pose,
    /// Light and sensor noise.
    pub light: Light,
    /// Wall and table.
    pub background: Background,
    /// The room's local light (`[lamp]`).
    pub lamp: crate::lamp::LampSpec,
}

impl Default for CameraConfig {
    /// Camera 1.
    fn default() -> Self {
        CameraConfig::load("1").expect("the embedded camera 1 is valid (tested)")
    }
}

impl CameraConfig {
    /// Names of the embedded cameras.
    pub fn list() -> &'static [&'static str] {
        &NAMES
    }

    /// The embedded camera `name`.
    pub fn load(name: &str) -> Result<CameraConfig, DataFileError> {
        let text = data_files::embedded(DataKind::Camera, &EMBEDDED, name)?;
        CameraConfig::parse(name, text)
    }

    /// Parses and validates the text of a camera file.
    pub fn from_toml_str(text: &str) -> Result<CameraConfig, DataFileError> {
        CameraConfig::parse("<text>", text)
    }

    fn parse(name: &str, text: &str) -> Result<CameraConfig, DataFileError> {
        let camera: CameraConfig = data_files::parse(DataKind::Camera, name, text)?;
        camera.validate()?;
        Ok(camera)
    }

    /// The same camera without sensor noise or exposure drift, for tests
    /// that look at single pixels.
    pub fn noiseless(mut self) -> CameraConfig {
        self.light.noise_grey = Param::fixed(0.0);
        self.light.drift = Param::fixed(0.0);
        self
    }

    /// The camera as placed and lit under perturbation `seed`: position,
    /// aim and roll moved within their spreads, exposure, drift and noise,
    /// then the lens (focal error, principal point, distortion) and the
    /// perception latency drawn from their ranges (as
    /// [`Param::at_quantile`] of a uniform draw; the lens and latency come
    /// last so that the earlier draws of a seed are those they always
    /// were). `image.focal_px`, the calibration perception is told, stays. Every drawn value becomes the nominal value of a fixed
    /// parameter and the spreads become zero, so the result describes one
    /// set-up. Seed 0 is the nominal camera. Deterministic under the seed.
    pub fn perturbed(&self, seed: u64) -> CameraConfig {
        if seed == 0 {
            return self.clone();
        }
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ CAMERA_STREAM);
        let mut symmetric = |spread: f64| (2.0 * rng.gen::<f64>() - 1.0) * spread;
        let mut out = self.clone();
        let pose = &mut out.pose;
        for axis in 0..3 {
            pose.position_m[axis] += symmetric(pose.position_spread_mm[axis]) * 1e-3;
        }
        let yaw = symmetric(pose.aim_spread_deg).to_radians();
        let pitch = symmetric(pose.aim_spread_deg).to_radians();
        pose.roll_deg += symmetric(pose.roll_spread_deg);
        pose.look_at_m = turned_aim(self.pose.position_m, self.pose.look_at_m, yaw, pitch);
        // The aim is relative to the camera: the look-at point moves with it.
        for axis in 0..3 {
            pose.look_at_m[axis] += pose.position_m[axis] - self.pose.position_m[axis];
        }
        pose.position_spread_mm = [0.0; 3];
        pose.aim_spread_deg = 0.0;
        pose.roll_spread_deg = 0.0;
        let light = &mut out.light;
        for param in [
            &mut light.exposure,
            &mut light.drift,
            &mut light.drift_period_s,
            &mut light.noise_grey,
        ] {
            *param = Param::fixed(param.at_quantile(rng.gen::<f64>()));
        }
        let lens = &mut out.lens;
        for param in [
            &mut lens.focal_error_px,
            &mut lens.principal_offset_x_px,
            &mut lens.principal_offset_y_px,
            &mut lens.k1,
            &mut lens.k2,
            &mut out.timing.perception_latency_ms,
        ] {
            *param = Param::fixed(param.at_quantile(rng.gen::<f64>()));
        }
        out
    }

    /// The true focal length of the lens, px (nominal for an unperturbed
    /// camera: the reported one).
    pub fn true_focal_px(&self) -> f64 {
        self.image.focal_px + self.lens.focal_error_px.nominal
    }

    /// The perception latency of this set-up, whole ms.
    pub fn perception_latency_ms(&self) -> u64 {
        self.timing.perception_latency_ms.nominal.round().max(0.0) as u64
    }

    fn validate(&self) -> Result<(), DataFileError> {
        let bad = |key, reason| DataFileError::invalid(DataKind::Camera, &self.name, key, reason);
        let image = &self.image;
        if !(16..=1280).contains(&image.width) || !(16..=720).contains(&image.height) {
            return Err(bad(
                "image.width/height",
                "must be 16-1280 by 16-720 px (the frame contract's maximum)",
            ));
        }
        if !(image.focal_px.is_finite() && image.focal_px > 10.0 && image.focal_px < 10_000.0) {
            return Err(bad("image.focal_px", "must lie in (10, 10000) px"));
        }
        if !(image.frame_rate_hz.is_finite() && (1.0..=1000.0).contains(&image.frame_rate_hz)) {
            return Err(bad("image.frame_rate_hz", "must lie in [1, 1000] Hz"));
        }
        let pose = &self.pose;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&pose.position_m) || !finite(&pose.look_at_m) || !pose.roll_deg.is_finite() {
            return Err(bad("pose", "needs finite numbers"));
        }
        let d = [0, 1, 2].map(|i| pose.look_at_m[i] - pose.position_m[i]);
        let horizontal = d[0].hypot(d[1]);
        if horizontal < 0.05 || d[2].abs() > 3.0 * horizontal {
            return Err(bad(
                "pose.look_at_m",
                "must be at least 5 cm away horizontally and less than 72 deg below or above",
            ));
        }
        if pose.position_m[1] > -0.1 {
            return Err(bad(
                "pose.position_m",
                "y must be below -0.1 m (in front of the container, facing the wall)",
            ));
        }
        if pose.roll_deg.abs() > 10.0 {
            return Err(bad("pose.roll_deg", "must lie in [-10, 10] deg"));
        }
        let spreads_ok = pose
            .position_spread_mm
            .iter()
            .all(|s| (0.0..=50.0).contains(s))
            && (0.0..=10.0).contains(&pose.aim_spread_deg)
            && (0.0..=5.0).contains(&pose.roll_spread_deg);
        if !spreads_ok {
            return Err(bad(
                "pose.*_spread",
                "must be 0-50 mm per axis, 0-10 deg of aim and 0-5 deg of roll",
            ));
        }
        self.lamp.validate(&self.name)?;
        let lamp_back_m = self.lamp.position_m[1] + self.lamp.position_spread_mm[1] * 1e-3;
        if lamp_back_m >= self.background.wall_distance_m {
            return Err(bad(
                "lamp.position_m",
                "y plus its spread must lie in front of the back wall (background.wall_distance_m)",
            ));
        }
        let light = &self.light;
        const ORDER: &str = "needs finite numbers with range[0] <= nominal <= range[1]";
        for (key, p) in [
            ("light.exposure", &light.exposure),
            ("light.drift", &light.drift),
            ("light.drift_period_s", &light.drift_period_s),
            ("light.noise_grey", &light.noise_grey),
        ] {
            if !p.is_valid() {
                return Err(bad(key, ORDER));
            }
        }
        if light.exposure.range[0] < 0.5 || light.exposure.range[1] > 1.5 {
            return Err(bad("light.exposure", "must lie in [0.5, 1.5]"));
        }
        if light.drift.range[0] < 0.0 || light.drift.range[1] > 0.2 {
            return Err(bad("light.drift", "must lie in [0, 0.2] of the gain"));
        }
        if light.drift_period_s.range[0] < 0.5 {
            return Err(bad("light.drift_period_s", "must be at least 0.5 s"));
        }
        if light.noise_grey.range[0] < 0.0 || light.noise_grey.range[1] > 20.0 {
            return Err(bad("light.noise_grey", "must lie in [0, 20] grey levels"));
        }
        let lens = &self.lens;
        for (key, p) in [
            ("lens.focal_error_px", &lens.focal_error_px),
            ("lens.principal_offset_x_px", &lens.principal_offset_x_px),
            ("lens.principal_offset_y_px", &lens.principal_offset_y_px),
            ("lens.k1", &lens.k1),
            ("lens.k2", &lens.k2),
            (
                "timing.perception_latency_ms",
                &self.timing.perception_latency_ms,
            ),
        ] {
            if !p.is_valid() {
                return Err(bad(key, ORDER));
            }
        }
        if lens.focal_error_px.range[0]
            .abs()
            .max(lens.focal_error_px.range[1].abs())
            > 0.05 * image.focal_px
        {
            return Err(bad(
                "lens.focal_error_px",
                "must stay within 5 % of image.focal_px",
            ));
        }
        let half_size = [f64::from(image.width), f64::from(image.height)].map(|s| 0.1 * s);
        for (key, p, limit) in [
            (
                "lens.principal_offset_x_px",
                &lens.principal_offset_x_px,
                half_size[0],
            ),
            (
                "lens.principal_offset_y_px",
                &lens.principal_offset_y_px,
                half_size[1],
            ),
        ] {
            if p.range[0] < -limit || p.range[1] > limit {
                return Err(bad(key, "must stay within 10 % of the image size"));
            }
        }
        // Beyond these the model's inverse (undistortion by fixed-point
        // iteration) need not converge over the image.
        if lens.k1.range[0] < -0.3 || lens.k1.range[1] > 0.3 {
            return Err(bad("lens.k1", "must lie in [-0.3, 0.3]"));
        }
        if lens.k2.range[0] < -0.2 || lens.k2.range[1] > 0.2 {
            return Err(bad("lens.k2", "must lie in [-0.2, 0.2]"));
        }
        let latency = &self.timing.perception_latency_ms;
        if latency.range[0] < 0.0
            || latency.range[1] > shared_types::schedule::MAX_PERCEPTION_LATENCY_MS as f64
        {
            return Err(bad(
                "timing.perception_latency_ms",
                "must lie in [0, 1000] ms (the schedule's limit)",
            ));
        }
        let bg = &self.background;
        if !(bg.wall_distance_m.is_finite() && (0.1..=5.0).contains(&bg.wall_distance_m)) {
            return Err(bad(
                "background.wall_distance_m",
                "must lie in [0.1, 5] m (behind the container)",
            ));
        }
        if let WallLook::Tiles {
            tile_mm, grout_mm, ..
        } = bg.wall
        {
            if !(tile_mm.is_finite() && (10.0..=600.0).contains(&tile_mm)) {
                return Err(bad("background.wall.tile_mm", "must lie in [10, 600] mm"));
            }
            if !(grout_mm.is_finite() && grout_mm > 0.0 && grout_mm < 0.5 * tile_mm) {
                return Err(bad(
                    "background.wall.grout_mm",
                    "must be positive and under half the tile pitch",
                ));
            }
        }
        if let TableLook::Speckle {
            contrast, grain_mm, ..
        } = bg.table
        {
            if !(0.0..=0.5).contains(&contrast) {
                return Err(bad("background.table.contrast", "must lie in [0, 0.5]"));
            }
            if !(grain_mm.is_finite() && (0.1..=50.0).contains(&grain_mm)) {
                return Err(bad("background.table.grain_mm", "must lie in [0.1, 50] mm"));
            }
        }
        Ok(())
    }
}

/// The look-at point after turning the optical axis by `yaw` about the
/// vertical and `pitch` about the camera's horizontal axis (positive: down).
fn turned_aim(position: [f64; 3], look_at: [f64; 3], yaw: f64, pitch: f64) -> [f64; 3] {
    let d = [0, 1, 2].map(|i| look_at[i] - position[i]);
    let horizontal = d[0].hypot(d[1]);
    let range = (horizontal * horizontal + d[2] * d[2]).sqrt();
    let heading = d[1].atan2(d[0]) + yaw;
    let elevation = d[2].atan2(horizontal) - pitch;
    [
        position[0] + range * elevation.cos() * heading.cos(),
        position[1] + range * elevation.cos() * heading.sin(),
        position[2] + range * elevation.sin(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_embedded_files_load_works() {
        for &name in CameraConfig::list() {
            let camera = CameraConfig::load(name).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(camera.name, name);
        }
        assert_eq!(CameraConfig::default(), CameraConfig::load("1").unwrap());
    }

    #[test]
    fn camera_unknown_name_lists_known_fails() {
        let e = CameraConfig::load("4").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("unknown camera `4`"), "{text}");
        assert!(text.contains("1, 2, 3"), "{text}");
    }

    #[test]
    fn camera_out_of_range_key_is_named_fails() {
        let text = EMBEDDED[0].1.replace("focal_px = 615.0", "focal_px = -3.0");
        let e = CameraConfig::from_toml_str(&text).unwrap_err();
        assert!(e.to_string().contains("image.focal_px"), "{e}");
        let text = EMBEDDED[0].1.replace("[image]", "[image]\nzoom = 2");
        let e = CameraConfig::from_toml_str(&text).unwrap_err();
        assert!(e.to_string().contains("zoom"), "{e}");
    }

    #[test]
    fn camera_perturbed_lens_and_latency_keep_the_reported_focal_works() {
        let nominal = CameraConfig::load("1").unwrap();
        assert_eq!(nominal.true_focal_px(), nominal.image.focal_px);
        assert_eq!(nominal.perception_latency_ms(), 25);
        let latencies: Vec<u64> = (1..200)
            .map(|seed| nominal.perturbed(seed).perception_latency_ms())
            .collect();
        assert!(latencies.iter().all(|l| (15..=60).contains(l)));
        assert!(latencies.iter().any(|&l| l < 20) && latencies.iter().any(|&l| l > 50));
        for seed in 1..50 {
            let p = nominal.perturbed(seed);
            // Perception is told the nominal calibration, whatever the lens.
            assert_eq!(p.image.focal_px, nominal.image.focal_px);
            assert!((p.true_focal_px() - nominal.image.focal_px).abs() <= 8.0);
        }
        // The lens comes after the pose and light: those draws did not move.
        let mut no_lens = nominal.clone();
        no_lens.lens = Lens {
            focal_error_px: Param::fixed(0.0),
            principal_offset_x_px: Param::fixed(0.0),
            principal_offset_y_px: Param::fixed(0.0),
            k1: Param::fixed(0.0),
            k2: Param::fixed(0.0),
        };
        assert_eq!(no_lens.perturbed(9).pose, nominal.perturbed(9).pose);
        assert_eq!(no_lens.perturbed(9).light, nominal.perturbed(9).light);
    }

    #[test]
    fn camera_perturbed_stays_in_ranges_works() {
        let nominal = CameraConfig::load("2").unwrap();
        assert_eq!(nominal.perturbed(0), nominal);
        assert_eq!(nominal.perturbed(5), nominal.perturbed(5));
        assert_ne!(nominal.perturbed(5), nominal.perturbed(6));
        for seed in 1..100 {
            let p = nominal.perturbed(seed);
            for axis in 0..3 {
                let moved = (p.pose.position_m[axis] - nominal.pose.position_m[axis]).abs();
                assert!(moved <= nominal.pose.position_spread_mm[axis] * 1e-3 + 1e-12);
            }
            assert!(
                (p.pose.roll_deg - nominal.pose.roll_deg).abs() <= nominal.pose.roll_spread_deg
            );
            // The aim turned by at most the spread in yaw and pitch.
            let axis = |c: &CameraConfig| {
                let d = [0, 1, 2].map(|i| c.pose.look_at_m[i] - c.pose.position_m[i]);
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                d.map(|v| v / n)
            };
            let (a, b) = (axis(&p), axis(&nominal));
            let turn = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).min(1.0).acos();
            assert!(turn.to_degrees() <= nominal.pose.aim_spread_deg * 1.5 + 1e-9);
            let l = &nominal.light;
            for (drawn, param) in [
                (p.light.exposure, l.exposure),
                (p.light.drift, l.drift),
                (p.light.drift_period_s, l.drift_period_s),
                (p.light.noise_grey, l.noise_grey),
                (p.lens.focal_error_px, nominal.lens.focal_error_px),
                (
                    p.lens.principal_offset_x_px,
                    nominal.lens.principal_offset_x_px,
                ),
                (
                    p.lens.principal_offset_y_px,
                    nominal.lens.principal_offset_y_px,
                ),
                (p.lens.k1, nominal.lens.k1),
                (p.lens.k2, nominal.lens.k2),
                (
                    p.timing.perception_latency_ms,
                    nominal.timing.perception_latency_ms,
                ),
            ] {
                assert_eq!(drawn.range[0], drawn.range[1]);
                assert!((param.range[0]..=param.range[1]).contains(&drawn.nominal));
            }
        }
    }
}
