//! The room behind and under the container, as the camera file describes
//! it: the back wall (painted, or tiles and grout) and the table top (wood
//! grain, or a speckled counter). The wall is lit more strongly low down,
//! the table darkens toward the wall; a ray that meets neither sees the dim
//! room above.
//!
//! Patterns finer than a pixel average out (the grout's and the speckle's
//! share of the pixel's footprint), so a far wall does not alias.

use crate::camera::{CameraConfig, TableLook, WallLook};

/// Height of the table surface below the container's inner bottom, m (the
/// glass base).
pub(super) const BASE_THICKNESS_M: f64 = 0.006;

/// The wall and the table in the renderer's terms.
pub(super) struct BackgroundLook {
    wall_distance_m: f64,
    wall: WallLook,
    table: TableLook,
    wall_rgb: [f32; 3],
    /// Metres of scene per metre of distance that one pixel spans.
    pixel_rad: f64,
}

impl BackgroundLook {
    pub(super) fn new(config: &CameraConfig, focal_px: f64) -> BackgroundLook {
        let bg = &config.background;
        let wall_rgb = match bg.wall {
            WallLook::Plain { rgb } | WallLook::Tiles { rgb, .. } => rgb.map(f32::from),
        };
        BackgroundLook {
            wall_distance_m: bg.wall_distance_m,
            wall: bg.wall.clone(),
            table: bg.table.clone(),
            wall_rgb,
            pixel_rad: 1.0 / focal_px,
        }
    }

    /// What a liquid surface reflects: the lit room above the back wall.
    pub(super) fn sky_rgb(&self) -> [f32; 3] {
        self.wall_rgb.map(|c| c * 1.1)
    }

    /// Colour of the back wall or the table where a ray meets them.
    pub(super) fn colour(&self, origin: [f64; 3], dir: [f64; 3]) -> [f32; 3] {
        let table_z = -BASE_THICKNESS_M;
        let t_table = if dir[2] < -1e-9 {
            (table_z - origin[2]) / dir[2]
        } else {
            f64::INFINITY
        };
        let t_wall = if dir[1] > 1e-9 {
            (self.wall_distance_m - origin[1]) / dir[1]
        } else {
            f64::INFINITY
        };
        if t_table < t_wall {
            let x = origin[0] + t_table * dir[0];
            let y = origin[1] + t_table * dir[1];
            // Darker toward the wall, away from the light.
            let depth = 1.0 - 0.15 * ((y + 0.3) / 0.8).clamp(0.0, 1.0);
            let (rgb, pattern) = match self.table {
                TableLook::Wood { rgb } => {
                    // Wood grain: slow stripes across x.
                    let grain = 1.0
                        + 0.10 * (x * 90.0 + (y * 13.0).sin() * 2.0).sin()
                        + 0.05 * (x * 410.0 + (y * 37.0).sin() * 3.0).sin();
                    (rgb, grain)
                }
                TableLook::Speckle {
                    rgb,
                    contrast,
                    grain_mm,
                } => {
                    // Grains smaller than a pixel average out.
                    let footprint = t_table * self.pixel_rad / (-dir[2]).max(0.2);
                    let grain_m = grain_mm * 1e-3;
                    let seen = (grain_m / footprint.max(1e-9)).min(1.0);
                    let n = value_noise(x / grain_m, y / grain_m) - 0.5;
                    (rgb, 1.0 + 2.0 * contrast * seen * n)
                }
            };
            rgb.map(|c| (f64::from(c) * pattern * depth) as f32)
        } else if t_wall.is_finite() {
            let x = origin[0] + t_wall * dir[0];
            let z = origin[2] + t_wall * dir[2];
            // Light falls off toward the top of the wall.
            let shade = 1.05 - 0.25 * (z / 0.4).clamp(0.0, 1.0);
            match self.wall {
                WallLook::Plain { rgb } => rgb.map(|c| (f64::from(c) * shade) as f32),
                WallLook::Tiles {
                    rgb,
                    grout_rgb,
                    tile_mm,
                    grout_mm,
                } => {
                    let pitch = tile_mm * 1e-3;
                    let grout = grout_mm * 1e-3;
                    let footprint = t_wall * self.pixel_rad;
                    // Distance to the nearest grout line's middle, across
                    // and along; a pixel is the share of it that is grout.
                    let to_line = |s: f64| {
                        let f = (s / pitch).rem_euclid(1.0);
                        f.min(1.0 - f) * pitch
                    };
                    let cover = |d: f64| {
                        ((0.5 * grout + 0.5 * footprint - d) / footprint.max(1e-9)).clamp(0.0, 1.0)
                    };
                    // The grid starts on the table.
                    let zt = z + BASE_THICKNESS_M;
                    let g = cover(to_line(x)).max(cover(to_line(zt)));
                    // Glazed tiles differ a little from one another.
                    let tile = value_noise((x / pitch).floor() * 7.3, (zt / pitch).floor() * 3.1);
                    let glaze = 0.97 + 0.06 * tile;
                    [0, 1, 2].map(|c| {
                        let t = f64::from(rgb[c]) * glaze;
                        ((t * (1.0 - g) + f64::from(grout_rgb[c]) * g) * shade) as f32
                    })
                }
            }
        } else {
            self.wall_rgb.map(|c| c * 0.8)
        }
    }
}

/// Smooth noise in [0, 1] on a unit lattice (bilinear between hashed
/// corners).
pub(super) fn value_noise(x: f64, y: f64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (fx, fy) = (x - xf, y - yf);
    let corner = |i: f64, j: f64| {
        let mut h = (i as i64 as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (j as i64 as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
        h ^= h >> 29;
        h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h ^= h >> 32;
        (h >> 11) as f64 / (1u64 << 53) as f64
    };
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let top = corner(xf, yf) * (1.0 - sx) + corner(xf + 1.0, yf) * sx;
    let low = corner(xf, yf + 1.0) * (1.0 - sx) + corner(xf + 1.0, yf + 1.0) * sx;
    top * (1.0 - sy) + low * sy
}
