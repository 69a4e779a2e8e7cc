//! The room's local light: one lamp (or window) with a position, as the
//! camera file's `[lamp]` gives it, drawn per seed. It shades the table and
//! the wall (a pool of light under the lamp, brighter where its light falls
//! square), puts a glint of itself on the rim and on the liquid's surface
//! where the camera sees it mirrored (so both move with the camera's pose),
//! shades the arm, and casts the arm's shadow on the table
//! ([`TableShadow`]). During a pour its light changes slowly: a cloud over
//! the window, and once a person walking between the lamp and the table,
//! whose soft shadow crosses the view. Only the lamp's share of each
//! pixel's light changes, so the change differs across the image and the
//! camera's global exposure gain does not undo it.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::arm::ArmSolids;
use super::geometry::{dot, normalize, sub};
use super::projection::Pinhole;
use crate::lamp::LampSpec;

/// Mixed into the renderer's seed for the lamp's draws, so that they do
/// not repeat the noise's.
const LAMP_STREAM: u64 = 0x1a3b_0f1e_c10d_da75;
/// Width of a passer-by's shadow across the scene (half width at 1/e), m
/// (*estimate*: a person a metre or two from a small lamp).
const PASSER_HALF_WIDTH_M: f64 = 0.3;
/// Where the passer-by's shadow starts and ends its crossing, world x, m:
/// out of every camera's view.
const PASSER_PATH_M: f64 = 0.9;
/// Radius of the lamp (a pendant's shade, a window's light as one patch),
/// m (*estimate*): the arm's shadow's penumbra grows with it.
const LAMP_RADIUS_M: f64 = 0.06;
/// How bright the lamp's glint on the rim and on the surface is at its
/// peak, grey levels at unit gain (*estimate*: a small lamp's mirror image
/// saturates a camera set for the room).
pub(super) const GLINT_GREY: f32 = 230.0;

/// The lamp as drawn for one set-up.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lighting {
    /// Lamp centre, world m.
    pub(super) lamp_m: [f64; 3],
    /// Share of the light on the table at the container that is the lamp's.
    share: f64,
    cloud_depth: f64,
    cloud_period_s: f64,
    cloud_phase_rad: f64,
    passer_depth: f64,
    passer_crossing_s: f64,
    passer_at_s: f64,
    /// +1: the passer-by walks toward +x, -1 toward -x.
    passer_heading: f64,
    /// The lamp's Lambert term on the table under the container's axis
    /// (cos / d^2), the reference the others are taken against.
    reference_term: f64,
}

impl Lighting {
    /// The lamp of `spec` under `seed` (0: the nominal lamp), each value
    /// drawn from its range as [`crate::perturb::Param::at_quantile`] of a
    /// uniform draw.
    pub(super) fn new(spec: &LampSpec, seed: u64) -> Lighting {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ LAMP_STREAM);
        let mut draw = |p: &crate::perturb::Param| {
            let u = rng.gen::<f64>();
            if seed == 0 {
                p.nominal
            } else {
                p.at_quantile(u)
            }
        };
        let share = draw(&spec.share);
        let cloud_depth = draw(&spec.cloud_depth);
        let cloud_period_s = draw(&spec.cloud_period_s);
        let passer_depth = draw(&spec.passer_depth);
        let passer_crossing_s = draw(&spec.passer_crossing_s);
        let passer_at_s = draw(&spec.passer_at_s);
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ LAMP_STREAM ^ 0xff);
        let mut lamp_m = spec.position_m;
        let (phase, heading) = if seed == 0 {
            (0.0, 1.0)
        } else {
            for (axis, spread) in spec.position_spread_mm.iter().enumerate() {
                lamp_m[axis] += (2.0 * rng.gen::<f64>() - 1.0) * spread * 1e-3;
            }
            let heading = if rng.gen::<bool>() { 1.0 } else { -1.0 };
            (rng.gen::<f64>() * std::f64::consts::TAU, heading)
        };
        let mut lighting = Lighting {
            lamp_m,
            share,
            cloud_depth,
            cloud_period_s,
            cloud_phase_rad: phase,
            passer_depth,
            passer_crossing_s,
            passer_at_s,
            passer_heading: heading,
            reference_term: 1.0,
        };
        lighting.reference_term = lighting.lambert([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).max(1e-9);
        lighting
    }

    /// Unit direction from `p` to the lamp.
    pub(super) fn to_lamp(&self, p: [f64; 3]) -> [f64; 3] {
        normalize(sub(self.lamp_m, p))
    }

    fn lambert(&self, p: [f64; 3], normal: [f64; 3]) -> f64 {
        let d = sub(self.lamp_m, p);
        let d2 = dot(d, d).max(1e-6);
        (dot(d, normal) / d2.sqrt()).max(0.0) / d2
    }

    /// The static shading of a surface point with unit `normal`: the factor
    /// on its colour (the room's diffuse share plus the lamp's, 1 under the
    /// container) and the share of its light that is the lamp's.
    pub(super) fn surface(&self, p: [f64; 3], normal: [f64; 3]) -> (f32, f32) {
        let term = (self.lambert(p, normal) / self.reference_term).min(2.0);
        let lamp = self.share * term;
        let factor = 1.0 - self.share + lamp;
        (factor as f32, (lamp / factor.max(1e-6)) as f32)
    }

    /// The share of the light on the table at the container that is the
    /// lamp's.
    pub(super) fn share(&self) -> f64 {
        self.share
    }

    /// The lamp's light at `time_s`, over its nominal, at world x `x_m`
    /// (across the view): a cloud's slow dip, and a passer-by's shadow.
    pub(super) fn lamp_now(&self, time_s: f64, x_m: f64) -> f64 {
        let angle = std::f64::consts::TAU * time_s / self.cloud_period_s + self.cloud_phase_rad;
        let cloud = self.cloud_depth * 0.5 * (1.0 - angle.cos());
        let walked = (time_s - self.passer_at_s) / self.passer_crossing_s;
        let passer = if (-0.5..1.5).contains(&walked) {
            let centre = self.passer_heading * PASSER_PATH_M * (2.0 * walked - 1.0);
            self.passer_depth * (-((x_m - centre) / PASSER_HALF_WIDTH_M).powi(2)).exp()
        } else {
            0.0
        };
        (1.0 - cloud) * (1.0 - passer)
    }

    /// Per image column, the step (1/256 of the gain) the lamp's change
    /// adds to a pixel whose light is all the lamp's, at `time_s`.
    pub(super) fn column_steps(&self, time_s: f64, column_x_m: &[f32], steps: &mut [i16]) {
        for (step, &x) in steps.iter_mut().zip(column_x_m) {
            let delta = self.lamp_now(time_s, f64::from(x)) - 1.0;
            *step = (delta * 256.0).round().clamp(-255.0, 255.0) as i16;
        }
    }
}

/// Where a ray from `origin` along `dir` meets the table or the back wall
/// (as [`super::background::BackgroundLook::colour`] finds them), and the
/// surface's unit normal there.
pub(super) fn background_point(
    origin: [f64; 3],
    dir: [f64; 3],
    wall_distance_m: f64,
) -> Option<([f64; 3], [f64; 3])> {
    let table_z = -super::background::BASE_THICKNESS_M;
    let t_table = if dir[2] < -1e-9 {
        (table_z - origin[2]) / dir[2]
    } else {
        f64::INFINITY
    };
    let t_wall = if dir[1] > 1e-9 {
        (wall_distance_m - origin[1]) / dir[1]
    } else {
        f64::INFINITY
    };
    let (t, normal) = if t_table < t_wall {
        (t_table, [0.0, 0.0, 1.0])
    } else {
        (t_wall, [0.0, -1.0, 0.0])
    };
    t.is_finite()
        .then(|| ([0, 1, 2].map(|i| origin[i] + t * dir[i]), normal))
}

/// World x where each column's ray through the middle row meets the plane
/// through the container's axis facing the camera: where a passer-by's
/// shadow is across the view.
pub(super) fn column_x_m(camera: &Pinhole) -> Vec<f32> {
    let toward = normalize([-camera.position_m[0], -camera.position_m[1], 0.0]);
    (0..camera.width_px)
        .map(|u| {
            let d = camera.ray(u as f64 + 0.5, camera.cy_px);
            let along = dot(d, toward);
            let t = if along > 1e-6 {
                -dot(camera.position_m, toward) / along
            } else {
                0.0
            };
            let t = t.max(0.0);
            (camera.position_m[0] + t * d[0]) as f32
        })
        .collect()
}

/// `image` at gain step `step` (1/256 on top of 1), each pixel's lamp
/// share (`share`, 0-255 of its light) moved by its column's `column_steps`,
/// plus `noise`, into `out`: the sensor's exposure of a room whose lamp
/// changes.
pub(super) fn expose_lit(
    image: &[u8],
    noise: &[i8],
    step: i16,
    share: &[u8],
    column_steps: &[i16],
    out: &mut [u8],
) {
    let width = column_steps.len();
    for (row, ((img, nse), (sh, o))) in image
        .chunks_exact(width * 3)
        .zip(noise.chunks_exact(width * 3))
        .zip(
            share
                .chunks_exact(width)
                .zip(out.chunks_exact_mut(width * 3)),
        )
        .enumerate()
    {
        let _ = row;
        for u in 0..width {
            let s = i32::from(step) + ((i32::from(sh[u]) * i32::from(column_steps[u])) >> 8);
            for c in 0..3 {
                let i = u * 3 + c;
                let b = i32::from(img[i]);
                let value = b + ((b * s + 128) >> 8) + i32::from(nse[i]);
                o[i] = value.clamp(0, 255) as u8;
            }
        }
    }
}

/// The arm's shadow on the table: a coarse grid of the lamp's visibility
/// over the table around the container, filled each frame by testing the
/// way to the lamp against the arm, and laid bilinearly (a soft edge, as a
/// lamp of some size gives) on every pixel that sees the table there,
/// directly, through the glass or through the liquid.
pub(super) struct TableShadow {
    /// Pixels that see the table inside the grid: index, and where in the
    /// grid, in cells (fixed point, 1/256 of a cell).
    pixels: Vec<(u32, u16, u16)>,
    /// Share of each listed pixel's light that is the lamp's, 0-255.
    shares: Vec<u8>,
    /// Lamp blocked, 0-1, per grid node.
    grid: Vec<f32>,
}

/// Table area the shadow is worked out over: x and y within this of the
/// container's axis, m.
const SHADOW_HALF_SIZE_M: f64 = 0.3;
/// Grid nodes per side.
const SHADOW_NODES: usize = 61;

impl TableShadow {
    pub(super) fn new() -> TableShadow {
        TableShadow {
            pixels: Vec::new(),
            shares: Vec::new(),
            grid: vec![0.0; SHADOW_NODES * SHADOW_NODES],
        }
    }

    /// Lists pixel `index` as seeing the table at `(x, y)`, its light the
    /// lamp's by `share` (0-1).
    pub(super) fn add(&mut self, index: usize, x_m: f64, y_m: f64, share: f32) {
        let cell = 2.0 * SHADOW_HALF_SIZE_M / (SHADOW_NODES - 1) as f64;
        let gx = (x_m + SHADOW_HALF_SIZE_M) / cell;
        let gy = (y_m + SHADOW_HALF_SIZE_M) / cell;
        let top = (SHADOW_NODES - 1) as f64;
        if !(0.0..top).contains(&gx) || !(0.0..top).contains(&gy) {
            return;
        }
        self.pixels
            .push((index as u32, (gx * 256.0) as u16, (gy * 256.0) as u16));
        self.shares.push((share.clamp(0.0, 1.0) * 255.0) as u8);
    }

    /// Darkens `out` where `arm` keeps the lamp's light (now `lamp_now` of
    /// its nominal) off the table.
    pub(super) fn apply(
        &mut self,
        arm: &ArmSolids,
        lighting: &Lighting,
        lamp_now: f64,
        out: &mut [u8],
    ) {
        let cell = 2.0 * SHADOW_HALF_SIZE_M / (SHADOW_NODES - 1) as f64;
        let table_z = -super::background::BASE_THICKNESS_M;
        let mut any = false;
        for j in 0..SHADOW_NODES {
            for i in 0..SHADOW_NODES {
                let p = [
                    -SHADOW_HALF_SIZE_M + i as f64 * cell,
                    -SHADOW_HALF_SIZE_M + j as f64 * cell,
                    table_z,
                ];
                let to = sub(lighting.lamp_m, p);
                let dist = dot(to, to).sqrt();
                let hidden = arm.occlusion(p, normalize(to), dist, LAMP_RADIUS_M) as f32;
                self.grid[j * SHADOW_NODES + i] = hidden;
                any |= hidden > 0.0;
            }
        }
        if !any {
            return;
        }
        let strength = lamp_now as f32;
        for (&(index, gx, gy), &share) in self.pixels.iter().zip(&self.shares) {
            let (i, j) = (usize::from(gx >> 8), usize::from(gy >> 8));
            let (fx, fy) = (f32::from(gx & 255) / 256.0, f32::from(gy & 255) / 256.0);
            let g = |i: usize, j: usize| self.grid[j * SHADOW_NODES + i];
            let shadow = (g(i, j) * (1.0 - fx) + g(i + 1, j) * fx) * (1.0 - fy)
                + (g(i, j + 1) * (1.0 - fx) + g(i + 1, j + 1) * fx) * fy;
            if shadow <= 0.0 {
                continue;
            }
            let keep = 1.0 - shadow * strength * f32::from(share) / 255.0;
            let at = index as usize * 3;
            for c in &mut out[at..at + 3] {
                *c = (f32::from(*c) * keep) as u8;
            }
        }
    }
}
