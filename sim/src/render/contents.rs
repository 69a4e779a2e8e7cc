//! The liquid and the foam in the container's cavity. Every pixel whose ray
//! crosses the cavity is traced once (where it enters and leaves, how far
//! it runs per metre of height, what the liquid column shows behind it);
//! a frame then shades those pixels for the current liquid and foam
//! heights: the liquid's Beer-Lambert tint, its cylindrical-lens view of
//! the background, the surface's Fresnel sheen and meniscus, and opaque
//! foam.
//!
//! The cavity is the [`Container`]'s own: below its inner profile
//! ([`Container::radius_m_at`]), from the inner bottom to the rim.

use super::background::BackgroundLook;
use super::geometry::{along, cylinder_hits};
use super::scene::{Scene, LIQUID_REFERENCE_PATH_M};
use super::surface::{self, value_noise, SurfaceLook};
use super::truth::Seen;
use crate::container::Container;

/// Refractive index of the drinks (water-like).
const LIQUID_REFRACTIVE_INDEX: f64 = 1.333;
/// Path in liquid past which a ray shows the refracted background, m.
const REFRACTION_FULL_M: f32 = 0.004;
/// Reflectance of a water surface at normal incidence ((n-1)/(n+1))^2.
const SURFACE_R0: f32 = 0.02;
/// Foam is nearly opaque: light through this much foam drops to 1/e.
const FOAM_EXTINCTION_M: f64 = 0.0015;

/// One pixel whose ray crosses the container's cavity.
#[derive(Debug, Clone, Copy)]
pub(super) struct CavityRay {
    pub(super) index: u32,
    /// Lowest and highest z of the ray inside the cavity, m.
    z_lo: f32,
    z_hi: f32,
    /// Path length inside the cavity per metre of z travelled.
    len_per_z: f32,
    /// Whole path length inside the cavity, m.
    len: f32,
    /// Ray origin and direction in the xy plane, for the surface crossing.
    ox: f32,
    oy: f32,
    oz: f32,
    dx: f32,
    dy: f32,
    dz: f32,
    /// The background as seen through a container full of liquid.
    pub(super) refracted: [f32; 3],
    /// The near half of the rim's highlight or the base's ring over it:
    /// premultiplied colour and coverage.
    pub(super) near: [f32; 4],
    /// The pixel's column, for the lamp's change across the view.
    pub(super) column: u16,
    /// Share of the pixel's light that is the lamp's, 0-1.
    pub(super) lamp_share: f32,
    /// The foam's cells where the ray meets it (0 to 1), and how far the
    /// foam's uneven top is moved for it (-1 to 1).
    pub(super) foam_grain: f32,
    pub(super) foam_top_jitter: f32,
}

/// Where a ray runs inside the cavity (radius below the inner profile,
/// height between the bottom and the rim), by marching and bisection.
pub(super) fn trace_cavity(
    container: &Container,
    o: [f64; 3],
    d: [f64; 3],
    index: u32,
) -> Option<CavityRay> {
    let h = container.inner_height_m();
    let inside = |t: f64| {
        let p = along(o, d, t);
        p[2] >= 0.0 && p[2] <= h && (p[0] * p[0] + p[1] * p[1]).sqrt() < container.radius_m_at(p[2])
    };
    // The bounding cylinder's interval along the ray: the widest point of
    // the profile, and the wall.
    let widest_m = container
        .profile_m()
        .iter()
        .map(|p| p.1)
        .fold(0.0, f64::max)
        + container.wall_thickness_m();
    let (t0, t1) = cylinder_hits(o, d, widest_m)?;
    const STEPS: usize = 160;
    let step = (t1 - t0) / STEPS as f64;
    let mut first = None;
    let mut last = None;
    for k in 0..=STEPS {
        let t = t0 + k as f64 * step;
        if inside(t) {
            first.get_or_insert(t);
            last = Some(t);
        }
    }
    let (first, last) = (first?, last?);
    let refine = |mut out_t: f64, mut in_t: f64| {
        for _ in 0..24 {
            let mid = 0.5 * (out_t + in_t);
            if inside(mid) {
                in_t = mid;
            } else {
                out_t = mid;
            }
        }
        in_t
    };
    let t_in = refine(first - step, first);
    let t_out = refine(last + step, last);
    let z_in = o[2] + t_in * d[2];
    let z_out = o[2] + t_out * d[2];
    let len = t_out - t_in;
    let dz = (z_in - z_out).abs();
    Some(CavityRay {
        index,
        z_lo: z_in.min(z_out) as f32,
        z_hi: z_in.max(z_out) as f32,
        len_per_z: if dz > 1e-9 { (len / dz) as f32 } else { 0.0 },
        len: len as f32,
        ox: o[0] as f32,
        oy: o[1] as f32,
        oz: o[2] as f32,
        dx: d[0] as f32,
        dy: d[1] as f32,
        dz: d[2] as f32,
        refracted: [0.0; 3],
        near: [0.0; 4],
        column: 0,
        lamp_share: 0.0,
        foam_grain: foam_grain(along(o, d, t_in)),
        foam_top_jitter: foam_top_jitter(along(o, d, t_out)),
    })
}

/// The foam's cells at a point of the cavity: noise on a lattice of a foam
/// bubble's size (about 1.2 mm) over the wall it is seen against.
fn foam_grain(p: [f64; 3]) -> f32 {
    let azimuth_m = p[1].atan2(p[0]) * 0.035;
    let fine = value_noise(azimuth_m / 0.0012, p[2] / 0.0012);
    let coarse = value_noise(azimuth_m / 0.004 + 17.0, p[2] / 0.004);
    (0.65 * fine + 0.35 * coarse) as f32
}

/// How far the foam's top is moved where a ray meets the far wall: a few
/// lumps round the container, -1 to 1.
fn foam_top_jitter(p: [f64; 3]) -> f32 {
    let azimuth = p[1].atan2(p[0]);
    let lumps = value_noise(azimuth * 1.8 + 3.0, 0.5) + 0.5 * value_noise(azimuth * 5.0, 7.5);
    ((lumps / 1.5) * 2.0 - 1.0) as f32
}

/// The background seen along a ray that crosses the container full of
/// liquid: the liquid column is a cylindrical lens, so in the horizontal
/// plane the ray turns toward the axis by `2 (asin s - asin(s / n))`, `s`
/// its offset from the axis over the radius; it leaves at the back wall.
pub(super) fn refracted_background(
    bg: &BackgroundLook,
    container: &Container,
    o: [f64; 3],
    d: [f64; 3],
    ray: &CavityRay,
) -> [f32; 3] {
    let horizontal = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if horizontal < 1e-9 {
        return bg.colour(o, d);
    }
    let (hx, hy) = (d[0] / horizontal, d[1] / horizontal);
    let z_mid = 0.5 * f64::from(ray.z_lo + ray.z_hi);
    let radius = container.radius_m_at(z_mid).max(1e-6);
    let offset = o[0] * hy - o[1] * hx;
    let s = (offset / radius).clamp(-0.999, 0.999);
    let turn = 2.0 * (s.asin() - (s / LIQUID_REFRACTIVE_INDEX).asin());
    let (sin_t, cos_t) = turn.sin_cos();
    let (nx, ny) = (hx * cos_t - hy * sin_t, hx * sin_t + hy * cos_t);
    // Leave where the straight ray leaves the cavity.
    let t_in = (f64::from(ray.z_lo) - o[2]) / d[2];
    let t_out = if d[2].abs() > 1e-9 {
        t_in.max((f64::from(ray.z_hi) - o[2]) / d[2])
    } else {
        0.0
    };
    let t_exit = if t_out.is_finite() && t_out > 0.0 {
        t_out
    } else {
        0.0
    };
    let exit = along(o, d, t_exit);
    bg.colour(exit, [nx * horizontal, ny * horizontal, d[2]])
}

/// The cavity's pixels, traced, and what a liquid surface reflects.
pub(super) struct Cavity {
    pub(super) rays: Vec<CavityRay>,
    /// The whole image with the cavity empty, RGB f32: the background
    /// through the glass, and the far halves of the container's lines.
    pub(super) plain: Vec<[f32; 3]>,
    /// The lit room above the back wall, RGB.
    pub(super) sky_rgb: [f32; 3],
}

impl Cavity {
    /// Shades the liquid and foam of `scene` into the cavity's pixels of
    /// `out`, at the frame's `gain` and with its `noise`, and marks them in
    /// `mask`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn shade(
        &self,
        container: &Container,
        scene: &Scene,
        look: &SurfaceLook,
        gain: f32,
        column_steps: &[i16],
        noise: &[i8],
        out: &mut [u8],
        mut mask: Option<&mut [u8]>,
    ) {
        let width = column_steps.len();
        let calm = look.motion.calm();
        let liquid = scene.liquid_top_m.max(0.0) as f32;
        let foam = scene.foam_top_m.max(scene.liquid_top_m).max(0.0) as f32;
        let liquid_rgb = scene.liquid_rgb.map(f32::from);
        let foam_rgb = scene.foam_rgb.map(f32::from);
        let ln_translucency =
            (scene.translucency.clamp(1e-4, 1.0).ln() / LIQUID_REFERENCE_PATH_M) as f32;
        let rim_m = container.inner_height_m() as f32;
        let r_wall = container.radius_m_at(f64::from(liquid)) as f32;
        for ray in &self.rays {
            // The ripple moves this ray's surface (where it crosses it).
            let mut slope = 0.0;
            let mut surface_xy = (0.0, 0.0);
            let crosses_flat = ray.z_lo < liquid && liquid < ray.z_hi && ray.dz.abs() > 1e-4;
            let mut liquid = liquid;
            if crosses_flat {
                let t_s = (liquid - ray.oz) / ray.dz;
                surface_xy = (ray.ox + t_s * ray.dx, ray.oy + t_s * ray.dy);
                if !calm {
                    let (dh, s) = look.motion.at(surface_xy.0, surface_xy.1);
                    liquid += dh;
                    slope = s;
                }
            }
            let foam = if foam > liquid {
                surface::foam_top_m(foam, liquid, ray.foam_top_jitter)
            } else {
                liquid
            };
            let in_liquid = (liquid.min(ray.z_hi) - ray.z_lo).max(0.0);
            let in_foam = (foam.min(ray.z_hi) - liquid.max(ray.z_lo)).max(0.0);
            if in_liquid <= 0.0 && in_foam <= 0.0 {
                continue;
            }
            let (len_liquid, len_foam) = if ray.z_hi - ray.z_lo < 1e-6 {
                // A level ray: it is wholly in the liquid or wholly above it.
                let inside = if ray.z_lo < liquid { ray.len } else { 0.0 };
                let in_f = if ray.z_lo >= liquid && ray.z_lo < foam {
                    ray.len
                } else {
                    0.0
                };
                (inside, in_f)
            } else {
                (in_liquid * ray.len_per_z, in_foam * ray.len_per_z)
            };
            let t = fast_exp(ln_translucency * len_liquid);
            let a_foam = if len_foam > 0.0 {
                1.0 - fast_exp(-len_foam / FOAM_EXTINCTION_M as f32)
            } else {
                0.0
            };
            let i = ray.index as usize;
            // Through a few mm of liquid the background is seen refracted.
            let w = (len_liquid / REFRACTION_FULL_M).min(1.0);
            let plain = self.plain[i];
            let bg = [0, 1, 2].map(|c| plain[c] * (1.0 - w) + ray.refracted[c] * w);
            // The meniscus: a bright line where the surface meets the wall.
            let crosses_surface = ray.z_lo < liquid && liquid < ray.z_hi;
            let mut meniscus = 0.0;
            if crosses_flat && liquid < rim_m && foam - liquid < 0.002 {
                let (x, y) = surface_xy;
                let edge = ((x * x + y * y).sqrt() / r_wall - 1.0).abs();
                meniscus = (1.0 - edge / 0.03).max(0.0) * 0.35;
            }
            // Looking down through the surface, part of the light is the
            // room reflected off it (Fresnel, Schlick's approximation):
            // a sheen over the whole surface ellipse.
            let mut reflected = self.sky_rgb;
            let reflect = if crosses_surface && ray.dz < 0.0 {
                let cos_i = (-ray.dz).clamp(0.0, 1.0);
                let fresnel = SURFACE_R0 + (1.0 - SURFACE_R0) * (1.0 - cos_i).powi(5);
                // What the surface mirrors: the room, the lamp's glint,
                // the arm above it; the ripple tips the mirror.
                let mirrored = [ray.dx, ray.dy + slope, -ray.dz];
                let g = surface::glint(mirrored, look);
                if let Some(layer) = look.mirror {
                    let (u, v) = (i % width, i / width);
                    let shift = (slope * surface::MIRROR_PX_PER_SLOPE).clamp(-3.0, 3.0) as isize;
                    if let Some(rgb) = layer.at(u, v.saturating_add_signed(shift)) {
                        reflected = rgb;
                    }
                }
                reflected = reflected.map(|c| c + g);
                (fresnel * surface::sheen_factor(slope)).min(1.0)
            } else {
                0.0
            };
            let grain = surface::foam_grain_factor(ray.foam_grain);
            let lit_gain = gain
                * (1.0 + ray.lamp_share * f32::from(column_steps[usize::from(ray.column)]) / 256.0);
            for c in 0..3 {
                let through = bg[c] * t + liquid_rgb[c] * (1.0 - t);
                let surface = through * (1.0 - reflect) + reflected[c] * reflect;
                let mut value = foam_rgb[c] * grain * a_foam + surface * (1.0 - a_foam);
                value += (255.0 - value) * meniscus;
                value = ray.near[c] + value * (1.0 - ray.near[3]);
                let noisy = value * lit_gain + f32::from(noise[i * 3 + c]);
                out[i * 3 + c] = noisy.clamp(0.0, 255.0) as u8;
            }
            if let Some(mask) = mask.as_deref_mut() {
                mask[i] = if len_foam > 0.0 {
                    Seen::Foam as u8
                } else {
                    Seen::Liquid as u8
                };
            }
        }
    }
}

/// `e^x` to about 2e-4 relative, for `x` in [-80, 80]: a shade needs no
/// more, and the library call is a fifth of a frame's cost.
#[inline]
pub(super) fn fast_exp(x: f32) -> f32 {
    let y = (x * std::f32::consts::LOG2_E).clamp(-126.0, 126.0);
    // The floor without a library call (the cubic meets 2 at f = 1, so an
    // integer y rounded down a whole step still gives 2^y).
    let whole = y as i32 - i32::from(y < 0.0);
    let f = y - whole as f32;
    // 2^f on [0, 1]: a cubic fit.
    let p = 1.0 + f * (0.695_976_1 + f * (0.224_940_3 + f * 0.079_083_6));
    f32::from_bits(((whole + 127) as u32) << 23) * p
}
