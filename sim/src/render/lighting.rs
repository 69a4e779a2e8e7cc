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
/// (*estimate*: a person half-way between a lamp a metre up and the table
/// blocks a cone about as wide as their shoulders at the table, softened
/// by the lamp's size; a window's light more broadly still).
const PASSER_HALF_WIDTH_M: f64 = 0.6;
/// Where the passer-by's shadow starts and ends its crossing, world x, m:
/// out of every camera's view.
const PASSER_PATH_M: f64 = 1.5;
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
    pub(super) fn direction_to_lamp(&self, p: [f64; 3]) -> [f64; 3] {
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

/// Lamp shares are kept in 7 bits (0-127) per byte, so that the exposure
/// runs in 16-bit lanes.
pub(super) const SHARE_ONE: f32 = 127.0;

/// `image` at gain step `step` (1/256 on top of 1), each byte's lamp share
/// (`share`, 0-127 of its light) moved by its column's `column_steps` (per
/// byte, a row long), plus `noise`, into `out`: the sensor's exposure of a
/// room whose lamp changes. 16-bit arithmetic the compiler vectorises.
pub(super) fn expose_lit(
    image: &[u8],
    noise: &[i8],
    step: i16,
    share: &[u8],
    column_steps: &[i16],
    out: &mut [u8],
) {
    let row = column_steps.len();
    for (((img, nse), sh), o) in image
        .chunks_exact(row)
        .zip(noise.chunks_exact(row))
        .zip(share.chunks_exact(row))
        .zip(out.chunks_exact_mut(row))
    {
        for k in 0..row {
            let s = (step + ((i16::from(sh[k]) * column_steps[k]) >> 7)).clamp(-127, 127);
            let b = i16::from(img[k]);
            let value = b + ((b * s + 128) >> 8) + i16::from(nse[k]);
            o[k] = value.clamp(0, 255) as u8;
        }
    }
}

/// The arm's shadow on the table: a coarse grid of how much of the lamp
/// the arm hides over the table around the container, worked out each
/// frame where the shadow can fall, and laid bilinearly (a soft edge, as a
/// lamp of some size gives) on every pixel that sees the table there,
/// directly, through the glass or through the liquid.
pub(super) struct TableShadow {
    /// Pixels that see the table inside the grid, by cell: index, where in
    /// the cell (1/256 of it, across and along), the lamp's share of its
    /// light (0-255).
    pixels: Vec<(u32, u8, u8, u8)>,
    /// Each pixel's cell, while they are added.
    cells: Vec<u16>,
    /// Where each cell's pixels start in `pixels` (one more than cells).
    cell_start: Vec<u32>,
    /// Lamp hidden, 0-1, per grid node.
    grid: Vec<f32>,
    /// The shadow as last worked out: each darkened pixel and how much of
    /// its light the arm takes at the lamp's nominal light (0-255), and the
    /// tilt it was worked out for.
    shaded: Vec<(u32, u8)>,
    shaded_for_tilt_rad: Option<f64>,
}

/// The shadow is worked out again when the tilt has moved by more than
/// this, rad (its far edge moves by about a millimetre).
const RESHADE_TILT_RAD: f64 = 0.0015;

/// Table area the shadow is worked out over: x and y within this of the
/// point `SHADOW_CENTRE_Y_M` behind the container's axis, m: the table
/// from in front of the container to the furthest wall (0.6 m).
const SHADOW_HALF_SIZE_M: f64 = 0.5;
const SHADOW_CENTRE_Y_M: f64 = 0.15;
/// Grid nodes per side.
const SHADOW_NODES: usize = 65;
const SHADOW_CELLS: usize = SHADOW_NODES - 1;
/// Margin round the shadow's outline where nodes are worked out, m: more
/// than the widest penumbra (the forearm's top, half a metre up).
const SHADOW_MARGIN_M: f64 = 0.1;

impl TableShadow {
    pub(super) fn new() -> TableShadow {
        TableShadow {
            pixels: Vec::new(),
            cells: Vec::new(),
            cell_start: Vec::new(),
            grid: vec![0.0; SHADOW_NODES * SHADOW_NODES],
            shaded: Vec::new(),
            shaded_for_tilt_rad: None,
        }
    }

    fn cell_m() -> f64 {
        2.0 * SHADOW_HALF_SIZE_M / SHADOW_CELLS as f64
    }

    /// Lists pixel `index` as seeing the table at `(x, y)`, its light the
    /// lamp's by `share` (0-1).
    pub(super) fn add(&mut self, index: usize, x_m: f64, y_m: f64, share: f32) {
        let gx = (x_m + SHADOW_HALF_SIZE_M) / Self::cell_m();
        let gy = (y_m - SHADOW_CENTRE_Y_M + SHADOW_HALF_SIZE_M) / Self::cell_m();
        let top = SHADOW_CELLS as f64;
        if !(0.0..top).contains(&gx) || !(0.0..top).contains(&gy) {
            return;
        }
        let (i, j) = (gx as usize, gy as usize);
        let frac = |g: f64| ((g - g.floor()) * 256.0).min(255.0) as u8;
        self.pixels.push((
            index as u32,
            frac(gx),
            frac(gy),
            (share.clamp(0.0, 1.0) * 255.0) as u8,
        ));
        self.cells.push((j * SHADOW_CELLS + i) as u16);
    }

    /// Sorts the listed pixels by cell, once all are added.
    pub(super) fn finish(&mut self) {
        let mut order: Vec<usize> = (0..self.pixels.len()).collect();
        order.sort_by_key(|&k| self.cells[k]);
        self.pixels = order.iter().map(|&k| self.pixels[k]).collect();
        let cells: Vec<u16> = order.iter().map(|&k| self.cells[k]).collect();
        self.cell_start = vec![0; SHADOW_CELLS * SHADOW_CELLS + 1];
        for &c in &cells {
            self.cell_start[usize::from(c) + 1] += 1;
        }
        for k in 1..self.cell_start.len() {
            self.cell_start[k] += self.cell_start[k - 1];
        }
        self.cells = Vec::new();
        self.shaded = Vec::with_capacity(self.pixels.len());
    }

    /// Darkens `out` where `arm` (at `tilt_rad`) keeps the lamp's light
    /// (now `lamp_now` of its nominal) off the table. Does not allocate.
    pub(super) fn apply(
        &mut self,
        arm: &ArmSolids,
        tilt_rad: f64,
        lighting: &Lighting,
        lamp_now: f64,
        out: &mut [u8],
    ) {
        let moved = self
            .shaded_for_tilt_rad
            .is_none_or(|t| (t - tilt_rad).abs() >= RESHADE_TILT_RAD);
        if moved {
            self.shaded_for_tilt_rad = Some(tilt_rad);
            self.work_out(arm, lighting);
        }
        let strength = (lamp_now.clamp(0.0, 1.0) * 256.0) as u32;
        for &(index, dark) in &self.shaded {
            let keep = 256 - ((u32::from(dark) * strength) >> 8);
            let at = index as usize * 3;
            for px in &mut out[at..at + 3] {
                *px = ((u32::from(*px) * keep) >> 8) as u8;
            }
        }
    }

    /// Works out which listed pixels the arm darkens, and by how much.
    fn work_out(&mut self, arm: &ArmSolids, lighting: &Lighting) {
        self.shaded.clear();
        let cell = Self::cell_m();
        let table_z = -super::background::BASE_THICKNESS_M;
        // Where the shadow can fall: the arm's corners seen from the lamp,
        // on the table.
        let lamp = lighting.lamp_m;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in arm.corners() {
            if c[2] >= lamp[2] - 1e-3 {
                // A corner level with the lamp or above it: anywhere.
                (x0, x1, y0, y1) = (f64::MIN, f64::MAX, f64::MIN, f64::MAX);
                break;
            }
            let k = (lamp[2] - table_z) / (lamp[2] - c[2]);
            let (x, y) = (
                lamp[0] + (c[0] - lamp[0]) * k,
                lamp[1] + (c[1] - lamp[1]) * k,
            );
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        let node = |v: f64| ((v + SHADOW_HALF_SIZE_M) / cell).clamp(0.0, SHADOW_CELLS as f64);
        let (i0, i1) = (
            node(x0 - SHADOW_MARGIN_M).floor() as usize,
            node(x1 + SHADOW_MARGIN_M).ceil() as usize,
        );
        let (j0, j1) = (
            node(y0 - SHADOW_MARGIN_M).floor() as usize,
            node(y1 + SHADOW_MARGIN_M).ceil() as usize,
        );
        if i0 >= i1 || j0 >= j1 {
            return;
        }
        for j in j0..=j1 {
            for i in i0..=i1 {
                let p = [
                    -SHADOW_HALF_SIZE_M + i as f64 * cell,
                    SHADOW_CENTRE_Y_M - SHADOW_HALF_SIZE_M + j as f64 * cell,
                    table_z,
                ];
                let to = sub(lamp, p);
                let dist = dot(to, to).sqrt();
                self.grid[j * SHADOW_NODES + i] =
                    arm.occlusion(p, normalize(to), dist, LAMP_RADIUS_M) as f32;
            }
        }
        for j in j0..j1.min(SHADOW_CELLS) {
            for i in i0..i1.min(SHADOW_CELLS) {
                let g = |i: usize, j: usize| self.grid[j * SHADOW_NODES + i];
                let (g00, g10, g01, g11) = (g(i, j), g(i + 1, j), g(i, j + 1), g(i + 1, j + 1));
                if g00 + g10 + g01 + g11 <= 0.0 {
                    continue;
                }
                let c = j * SHADOW_CELLS + i;
                let (from, to) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                for &(index, fx, fy, share) in &self.pixels[from..to] {
                    let (fx, fy) = (f32::from(fx) / 256.0, f32::from(fy) / 256.0);
                    let shadow = (g00 * (1.0 - fx) + g10 * fx) * (1.0 - fy)
                        + (g01 * (1.0 - fx) + g11 * fx) * fy;
                    let dark = (shadow * f32::from(share)).round() as u8;
                    if dark > 0 {
                        self.shaded.push((index, dark));
                    }
                }
            }
        }
        // Clear what was worked out, for the next frame.
        for j in j0..=j1 {
            self.grid[j * SHADOW_NODES + i0..=j * SHADOW_NODES + i1].fill(0.0);
        }
    }
}
