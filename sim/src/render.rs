//! The camera: renders what a colour camera looking at the target container
//! sees, RGB8, from the world's state.
//!
//! The scene is static except for the contents and the stream, so all ray
//! geometry (background hit, glass walls, the container's cavity) is traced
//! once in [`Renderer::new`]; a frame then only shades the cavity pixels for
//! the current liquid and foam heights, draws the stream and adds sensor
//! noise. Nothing here is shared with perception: perception sees pixels.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::Deserialize;

/// A pinhole camera looking at a point, no roll.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length, px (a D435 colour stream at 640x480 is about 615).
    pub focal_px: f64,
    /// Camera centre in the world (container axis at x = y = 0, inner
    /// bottom at z = 0), m.
    pub position_m: [f64; 3],
    /// Point the optical axis goes through, m.
    pub look_at_m: [f64; 3],
    /// Standard deviation of sensor noise, grey levels.
    pub noise_grey: f64,
    /// Where the back wall stands (y), m.
    pub wall_distance_m: f64,
    /// Back wall colour, RGB.
    pub wall_rgb: [u8; 3],
    /// Table colour, RGB.
    pub table_rgb: [u8; 3],
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            width: 640,
            height: 480,
            focal_px: 615.0,
            position_m: [0.0, -0.30, 0.14],
            look_at_m: [0.0, 0.0, 0.045],
            noise_grey: 2.0,
            wall_distance_m: 0.45,
            wall_rgb: [196, 192, 184],
            table_rgb: [150, 118, 86],
        }
    }
}

/// The target container as the camera needs it: inner profile and glass.
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerLook {
    /// Inner radius at heights, `(z_m, r_m)`, z increasing from 0 to the rim.
    pub profile_m: Vec<(f64, f64)>,
    /// Wall thickness, m.
    pub wall_m: f64,
    /// Transparent glass (true) or an opaque body of `body_rgb`.
    pub transparent: bool,
    /// Colour of an opaque body, RGB.
    pub body_rgb: [u8; 3],
}

impl ContainerLook {
    /// Inner height (rim), m.
    pub fn height_m(&self) -> f64 {
        self.profile_m.last().map_or(0.0, |p| p.0)
    }

    /// Inner radius at height `z_m`, linear between profile points.
    pub fn radius_m(&self, z_m: f64) -> f64 {
        let p = &self.profile_m;
        if p.is_empty() {
            return 0.0;
        }
        if z_m <= p[0].0 {
            return p[0].1;
        }
        for w in p.windows(2) {
            if z_m <= w[1].0 {
                let f = (z_m - w[0].0) / (w[1].0 - w[0].0).max(1e-12);
                return w[0].1 + f * (w[1].1 - w[0].1);
            }
        }
        p[p.len() - 1].1
    }

    fn max_radius_m(&self) -> f64 {
        self.profile_m.iter().map(|p| p.1).fold(0.0, f64::max) + self.wall_m
    }
}

/// The falling stream between the can's lip and the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stream {
    /// Where the stream falls, world x and y, m.
    pub x_m: f64,
    pub y_m: f64,
    /// Top (the lip) and bottom (where it meets the surface), world z, m.
    pub top_z_m: f64,
    pub bottom_z_m: f64,
    /// Stream diameter, m.
    pub width_m: f64,
}

/// What changes from frame to frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    /// The container is on the table.
    pub container_present: bool,
    /// Liquid surface height above the inner bottom, m.
    pub liquid_top_m: f64,
    /// Foam top height, m (`>= liquid_top_m`).
    pub foam_top_m: f64,
    /// Liquid colour seen through `LIQUID_REFERENCE_PATH_M`, RGB.
    pub liquid_rgb: [u8; 3],
    /// Fraction of background light through `LIQUID_REFERENCE_PATH_M` of
    /// liquid (0 opaque, 1 clear).
    pub translucency: f64,
    /// Foam colour, RGB.
    pub foam_rgb: [u8; 3],
    /// The stream, when liquid is falling.
    pub stream: Option<Stream>,
    /// Exposure gain applied to the whole frame (1 = nominal).
    pub exposure_gain: f64,
}

/// Path length through liquid at which `Scene::translucency` is given, m.
pub const LIQUID_REFERENCE_PATH_M: f64 = 0.07;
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
struct CavityRay {
    index: u32,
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
    refracted: [f32; 3],
}

/// Renders frames for one camera and one container.
pub struct Renderer {
    width: usize,
    height: usize,
    /// Background with the empty container's glass and rim drawn, RGB f32.
    base: Vec<[f32; 3]>,
    /// The same, rounded to bytes.
    base_u8: Vec<u8>,
    cavity: Vec<CavityRay>,
    look: Option<ContainerLook>,
    camera: Camera,
    /// What a liquid surface reflects: the lit room above the back wall.
    sky: [f32; 3],
    noise: Vec<i8>,
    rng: Pcg64Mcg,
}

#[derive(Debug, Clone, Copy)]
struct Camera {
    pos: [f64; 3],
    forward: [f64; 3],
    right: [f64; 3],
    down: [f64; 3],
    focal: f64,
    cx: f64,
    cy: f64,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt().max(1e-12);
    [a[0] / n, a[1] / n, a[2] / n]
}

impl Camera {
    fn new(c: &CameraConfig) -> Camera {
        let forward = normalize(sub(c.look_at_m, c.position_m));
        let right = normalize(cross(forward, [0.0, 0.0, 1.0]));
        let down = cross(forward, right);
        Camera {
            pos: c.position_m,
            forward,
            right,
            down,
            focal: c.focal_px,
            cx: f64::from(c.width) / 2.0,
            cy: f64::from(c.height) / 2.0,
        }
    }

    fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let a = (u - self.cx) / self.focal;
        let b = (v - self.cy) / self.focal;
        normalize([
            self.forward[0] + a * self.right[0] + b * self.down[0],
            self.forward[1] + a * self.right[1] + b * self.down[1],
            self.forward[2] + a * self.right[2] + b * self.down[2],
        ])
    }

    /// Pixel of a world point, `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        let d = sub(p, self.pos);
        let z = dot(d, self.forward);
        if z <= 1e-6 {
            return None;
        }
        Some((
            self.cx + self.focal * dot(d, self.right) / z,
            self.cy + self.focal * dot(d, self.down) / z,
        ))
    }
}

/// Height of the table surface below the container's inner bottom, m (the
/// glass base).
const BASE_THICKNESS_M: f64 = 0.006;

impl Renderer {
    /// Traces the static scene. `container` is `None` for an empty table.
    pub fn new(config: &CameraConfig, container: Option<&ContainerLook>, seed: u64) -> Renderer {
        let width = config.width as usize;
        let height = config.height as usize;
        let camera = Camera::new(config);
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5eed_ca3e);
        let mut base = vec![[0.0f32; 3]; width * height];
        let mut cavity = Vec::new();
        for v in 0..height {
            for u in 0..width {
                let dir = camera.ray(u as f64 + 0.5, v as f64 + 0.5);
                let index = v * width + u;
                let plain = background(config, camera.pos, dir);
                base[index] = plain;
                if let Some(look) = container {
                    shade_glass(look, camera.pos, dir, &mut base[index]);
                    if let Some(mut ray) = trace_cavity(look, camera.pos, dir, index as u32) {
                        // What the glass does to the light applies to the
                        // refracted view as well.
                        let seen = refracted_background(config, look, camera.pos, dir, &ray);
                        for c in 0..3 {
                            let keep = if plain[c] > 1.0 {
                                base[index][c] / plain[c]
                            } else {
                                1.0
                            };
                            ray.refracted[c] = seen[c] * keep;
                        }
                        cavity.push(ray);
                    }
                }
            }
        }
        if let Some(look) = container {
            draw_circle(
                &camera,
                &mut base,
                width,
                height,
                look,
                look.height_m(),
                [255.0, 255.0, 255.0],
                0.9,
            );
            draw_circle(
                &camera,
                &mut base,
                width,
                height,
                look,
                0.0,
                [60.0, 60.0, 60.0],
                0.7,
            );
        }
        // A fixed table of noise, read from a random offset each frame: as
        // good as fresh noise for a camera, and far cheaper.
        let noise_len = width * height * 3 + 4096;
        let std = config.noise_grey.max(0.0);
        let noise = (0..noise_len)
            .map(|_| {
                let g: f64 =
                    (0..4).map(|_| rng.gen::<f64>() - 0.5).sum::<f64>() * (12.0f64 / 4.0).sqrt();
                (g * std).round().clamp(-127.0, 127.0) as i8
            })
            .collect();
        let base_u8 = base
            .iter()
            .flat_map(|px| px.map(|c| c.round().clamp(0.0, 255.0) as u8))
            .collect();
        Renderer {
            width,
            height,
            base,
            base_u8,
            cavity,
            look: container.cloned(),
            camera,
            sky: config.wall_rgb.map(|c| f32::from(c) * 1.1),
            noise,
            rng,
        }
    }

    /// Image size, px.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Bytes of one RGB8 frame.
    pub fn frame_bytes(&self) -> usize {
        self.width * self.height * 3
    }

    /// Pixel of a world point.
    pub fn project(&self, p_m: [f64; 3]) -> Option<(f64, f64)> {
        self.camera.project(p_m)
    }

    /// Renders `scene` into `out` (RGB8, `frame_bytes()` long). Does not
    /// allocate.
    pub fn render(&mut self, scene: &Scene, out: &mut [u8]) {
        let n = self.width * self.height;
        if out.len() < n * 3 {
            return;
        }
        let gain = scene.exposure_gain as f32;
        let offset = self.rng.gen_range(0..4096usize);
        let noise = &self.noise[offset..offset + n * 3];
        if gain == 1.0 {
            // The common case, as plain byte arithmetic the compiler vectorises.
            for ((o, &b), &n) in out[..n * 3].iter_mut().zip(&self.base_u8).zip(noise) {
                *o = b.saturating_add_signed(n);
            }
        } else {
            for (i, px) in self.base.iter().enumerate() {
                for c in 0..3 {
                    let value = px[c] * gain + f32::from(noise[i * 3 + c]);
                    out[i * 3 + c] = value.clamp(0.0, 255.0) as u8;
                }
            }
        }
        let Some(look) = self.look.as_ref() else {
            return;
        };
        if !scene.container_present {
            return;
        }
        let liquid = scene.liquid_top_m.max(0.0) as f32;
        let foam = scene.foam_top_m.max(scene.liquid_top_m).max(0.0) as f32;
        let liquid_rgb = scene.liquid_rgb.map(f32::from);
        let foam_rgb = scene.foam_rgb.map(f32::from);
        let ln_translucency =
            (scene.translucency.clamp(1e-4, 1.0).ln() / LIQUID_REFERENCE_PATH_M) as f32;
        let rim_m = look.height_m() as f32;
        let r_wall = look.radius_m(f64::from(liquid)) as f32;
        for ray in &self.cavity {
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
            let t = (ln_translucency * len_liquid).exp();
            let a_foam = 1.0 - (-len_foam / FOAM_EXTINCTION_M as f32).exp();
            let i = ray.index as usize;
            // Through a few mm of liquid the background is seen refracted.
            let w = (len_liquid / REFRACTION_FULL_M).min(1.0);
            let plain = self.base[i];
            let bg = [0, 1, 2].map(|c| plain[c] * (1.0 - w) + ray.refracted[c] * w);
            // The meniscus: a bright line where the surface meets the wall.
            let mut meniscus = 0.0;
            if liquid > 0.0 && liquid < rim_m && ray.dz.abs() > 1e-4 && foam - liquid < 0.002 {
                let t_s = (liquid - ray.oz) / ray.dz;
                let x = ray.ox + t_s * ray.dx;
                let y = ray.oy + t_s * ray.dy;
                let edge = ((x * x + y * y).sqrt() / r_wall - 1.0).abs();
                meniscus = (1.0 - edge / 0.03).max(0.0) * 0.35;
            }
            // Looking down through the surface, part of the light is the
            // room reflected off it (Fresnel, Schlick's approximation):
            // a sheen over the whole surface ellipse.
            let crosses_surface = ray.dz < 0.0 && ray.z_lo < liquid && liquid < ray.z_hi;
            let reflect = if crosses_surface {
                let cos_i = (-ray.dz).clamp(0.0, 1.0);
                SURFACE_R0 + (1.0 - SURFACE_R0) * (1.0 - cos_i).powi(5)
            } else {
                0.0
            };
            for c in 0..3 {
                let through = bg[c] * t + liquid_rgb[c] * (1.0 - t);
                let surface = through * (1.0 - reflect) + self.sky[c] * reflect;
                let mut value = foam_rgb[c] * a_foam + surface * (1.0 - a_foam);
                value += (255.0 - value) * meniscus;
                let noisy = value * gain + f32::from(noise[i * 3 + c]);
                out[i * 3 + c] = noisy.clamp(0.0, 255.0) as u8;
            }
        }
        if let Some(stream) = scene.stream {
            self.draw_stream(&stream, scene, out);
        }
    }

    fn draw_stream(&self, stream: &Stream, scene: &Scene, out: &mut [u8]) {
        let top = self
            .camera
            .project([stream.x_m, stream.y_m, stream.top_z_m]);
        let bottom = self
            .camera
            .project([stream.x_m, stream.y_m, stream.bottom_z_m]);
        let (Some((u0, v0)), Some((u1, v1))) = (top, bottom) else {
            return;
        };
        let depth = dot(
            sub([stream.x_m, stream.y_m, stream.bottom_z_m], self.camera.pos),
            self.camera.forward,
        );
        let half_px = (stream.width_m * self.camera.focal / depth.max(1e-3) / 2.0).max(0.5);
        let alpha = (1.0 - scene.translucency * 0.6).clamp(0.3, 0.95) as f32;
        let rgb = scene.liquid_rgb.map(f32::from);
        let v_start = v0.min(v1).max(0.0) as usize;
        let v_end = (v0.max(v1).min(self.height as f64 - 1.0)) as usize;
        for v in v_start..=v_end {
            let f = if (v1 - v0).abs() < 1e-9 {
                0.0
            } else {
                (v as f64 - v0) / (v1 - v0)
            };
            let uc = u0 + f * (u1 - u0);
            let u_start = (uc - half_px - 1.0).max(0.0) as usize;
            let u_end = ((uc + half_px + 1.0) as usize).min(self.width - 1);
            for u in u_start..=u_end {
                let coverage = (half_px + 0.5 - (u as f64 + 0.5 - uc).abs()).clamp(0.0, 1.0) as f32;
                let a = alpha * coverage;
                let i = (v * self.width + u) * 3;
                for c in 0..3 {
                    let value =
                        f32::from(out[i + c]) * (1.0 - a) + rgb[c] * scene.exposure_gain as f32 * a;
                    out[i + c] = value.clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
}

/// Colour of the back wall or the table where a ray meets them.
fn background(config: &CameraConfig, origin: [f64; 3], dir: [f64; 3]) -> [f32; 3] {
    let table_z = -BASE_THICKNESS_M;
    let t_table = if dir[2] < -1e-9 {
        (table_z - origin[2]) / dir[2]
    } else {
        f64::INFINITY
    };
    let t_wall = if dir[1] > 1e-9 {
        (config.wall_distance_m - origin[1]) / dir[1]
    } else {
        f64::INFINITY
    };
    if t_table < t_wall {
        let x = origin[0] + t_table * dir[0];
        let y = origin[1] + t_table * dir[1];
        // Wood grain: slow stripes across x, darker toward the wall.
        let grain = 1.0
            + 0.10 * (x * 90.0 + (y * 13.0).sin() * 2.0).sin()
            + 0.05 * (x * 410.0 + (y * 37.0).sin() * 3.0).sin();
        let depth = 1.0 - 0.15 * ((y + 0.3) / 0.8).clamp(0.0, 1.0);
        config
            .table_rgb
            .map(|c| (f64::from(c) * grain * depth) as f32)
    } else if t_wall.is_finite() {
        let z = origin[2] + t_wall * dir[2];
        // Light falls off toward the top of the wall.
        let shade = 1.05 - 0.25 * (z / 0.4).clamp(0.0, 1.0);
        config.wall_rgb.map(|c| (f64::from(c) * shade) as f32)
    } else {
        config.wall_rgb.map(|c| f32::from(c) * 0.8)
    }
}

/// Where a ray runs inside the cavity (radius below the inner profile,
/// height between the bottom and the rim), by marching and bisection.
fn trace_cavity(look: &ContainerLook, o: [f64; 3], d: [f64; 3], index: u32) -> Option<CavityRay> {
    let h = look.height_m();
    let inside = |t: f64| {
        let p = [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
        p[2] >= 0.0 && p[2] <= h && (p[0] * p[0] + p[1] * p[1]).sqrt() < look.radius_m(p[2])
    };
    // The bounding cylinder's interval along the ray.
    let r = look.max_radius_m();
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (o[0] * d[0] + o[1] * d[1]);
    let c = o[0] * o[0] + o[1] * o[1] - r * r;
    let disc = b * b - 4.0 * a * c;
    if a < 1e-12 || disc <= 0.0 {
        return None;
    }
    let t0 = (-b - disc.sqrt()) / (2.0 * a);
    let t1 = (-b + disc.sqrt()) / (2.0 * a);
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
    })
}

/// The background seen along a ray that crosses the container full of
/// liquid: the liquid column is a cylindrical lens, so in the horizontal
/// plane the ray turns toward the axis by `2 (asin s - asin(s / n))`, `s`
/// its offset from the axis over the radius; it leaves at the back wall.
fn refracted_background(
    config: &CameraConfig,
    look: &ContainerLook,
    o: [f64; 3],
    d: [f64; 3],
    ray: &CavityRay,
) -> [f32; 3] {
    let horizontal = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if horizontal < 1e-9 {
        return background(config, o, d);
    }
    let (hx, hy) = (d[0] / horizontal, d[1] / horizontal);
    let z_mid = 0.5 * f64::from(ray.z_lo + ray.z_hi);
    let radius = look.radius_m(z_mid).max(1e-6);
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
    let exit = [
        o[0] + t_exit * d[0],
        o[1] + t_exit * d[1],
        o[2] + t_exit * d[2],
    ];
    background(config, exit, [nx * horizontal, ny * horizontal, d[2]])
}

/// Glass walls: dark at grazing angles (Fresnel reflection sends the
/// background away), a faint tint elsewhere. An opaque body hides the
/// background outright.
fn shade_glass(look: &ContainerLook, o: [f64; 3], d: [f64; 3], px: &mut [f32; 3]) {
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return;
    }
    // Closest approach of the ray to the axis.
    let t = -(o[0] * d[0] + o[1] * d[1]) / a;
    let z = o[2] + t * d[2];
    let h = look.height_m();
    if !(0.0..=h).contains(&z) {
        return;
    }
    let rho = ((o[0] + t * d[0]).powi(2) + (o[1] + t * d[1]).powi(2)).sqrt();
    let r_out = look.radius_m(z.max(0.0)) + look.wall_m;
    let e = rho / r_out;
    if e >= 1.0 {
        return;
    }
    if !look.transparent {
        // Lit from the left: a cylinder's shading across its width.
        let across = (o[0] + t * d[0]) / r_out;
        let shade = (0.75 + 0.25 * (1.0 - (across + 0.3).powi(2)).max(0.0)) as f32;
        *px = look.body_rgb.map(|c| f32::from(c) * shade);
        return;
    }
    let grazing = ((e - 0.86) / 0.14).clamp(0.0, 1.0).powi(3);
    let keep = (0.93 - 0.55 * grazing) as f32;
    for c in px.iter_mut() {
        *c *= keep;
    }
}

/// Draws a horizontal circle of the container (rim or bottom) as a thin
/// antialiased line into the static image.
#[allow(clippy::too_many_arguments)]
fn draw_circle(
    camera: &Camera,
    image: &mut [[f32; 3]],
    width: usize,
    height: usize,
    look: &ContainerLook,
    z_m: f64,
    rgb: [f32; 3],
    strength: f32,
) {
    let r = look.radius_m(z_m) + look.wall_m * 0.5;
    const POINTS: usize = 2048;
    for k in 0..POINTS {
        let phi = k as f64 / POINTS as f64 * std::f64::consts::TAU;
        let Some((u, v)) = camera.project([r * phi.cos(), r * phi.sin(), z_m]) else {
            continue;
        };
        let (ui, vi) = (u.floor() as i64, v.floor() as i64);
        for dv in -1..=1 {
            for du in -1..=1 {
                let (x, y) = (ui + du, vi + dv);
                if x < 0 || y < 0 || x as usize >= width || y as usize >= height {
                    continue;
                }
                let dist = ((x as f64 + 0.5 - u).powi(2) + (y as f64 + 0.5 - v).powi(2)).sqrt();
                let a = (strength * (1.0 - dist as f32 / 1.5).max(0.0)).min(1.0) * 0.6;
                let px = &mut image[y as usize * width + x as usize];
                for c in 0..3 {
                    px[c] = px[c] * (1.0 - a) + rgb[c] * a;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cup() -> ContainerLook {
        ContainerLook {
            profile_m: vec![(0.0, 0.035), (0.0917, 0.035)],
            wall_m: 0.002,
            transparent: true,
            body_rgb: [0, 0, 0],
        }
    }

    fn scene(liquid_m: f64, foam_m: f64) -> Scene {
        Scene {
            container_present: true,
            liquid_top_m: liquid_m,
            foam_top_m: foam_m,
            liquid_rgb: [60, 25, 15],
            translucency: 0.05,
            foam_rgb: [215, 195, 160],
            stream: None,
            exposure_gain: 1.0,
        }
    }

    #[test]
    fn render_liquid_darkens_below_surface_works() {
        let config = CameraConfig {
            noise_grey: 0.0,
            ..CameraConfig::default()
        };
        let mut renderer = Renderer::new(&config, Some(&cup()), 1);
        let mut frame = vec![0u8; renderer.frame_bytes()];
        renderer.render(&scene(0.045, 0.045), &mut frame);
        let grey = |p: [f64; 3]| {
            let (u, v) = renderer.project(p).unwrap();
            let i = (v as usize * 640 + u as usize) * 3;
            u32::from(frame[i]) + u32::from(frame[i + 1]) + u32::from(frame[i + 2])
        };
        // Front wall, below and above the surface.
        let below = grey([0.0, -0.036, 0.02]);
        let above = grey([0.0, -0.036, 0.07]);
        assert!(below + 150 < above, "below {below} above {above}");
    }
}
