//! The camera: renders what a colour camera looking at the target container
//! sees, RGB8, from the world's state.
//!
//! The scene is static except for the contents and the stream, so all ray
//! geometry (background hit, the glass walls' refraction, the container's
//! cavity) is traced once in [`Renderer::new`]; a frame then only scales the
//! static image by the exposure, shades the cavity pixels for the current
//! liquid and foam heights, draws the stream and adds sensor noise.
//!
//! What a frame shows: perspective projection; the background seen through
//! the glass walls, shifted a little by their refraction and darkened at
//! grazing angles; a highlight on the rim and a dark ring at the base; the
//! liquid's Beer-Lambert tint, its cylindrical-lens view of the background,
//! the surface's Fresnel sheen and meniscus; opaque foam; the falling
//! stream, motion-blurred (soft edges, streaks along its fall), in front of
//! the cup; an auto-exposure that drifts by a few percent, deterministic
//! under the seed; sensor noise.
//!
//! [`Renderer::truth`] and [`Renderer::render_with_mask`] give the ground
//! truth (levels, the surface's rows, what each pixel shows) for tests and
//! benches. Nothing here is shared with perception: perception sees pixels.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

pub use crate::camera::{
    Background, CameraConfig, CameraError, ImageSpec, Light, Pose, TableLook, WallLook,
};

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
    /// Heights of the graduation marks printed on the outside, m (a
    /// measuring cup's scale; empty for a plain glass).
    pub graduations_z_m: Vec<f64>,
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
    /// Stream diameter at the lip, m (it narrows as it falls).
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
    /// Extra gain on the whole frame (1 = none), on top of the camera's
    /// own exposure and its drift.
    pub exposure_gain: f64,
}

/// What a pixel of a frame shows, as [`Renderer::render_with_mask`] gives
/// it (one byte per pixel).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Seen {
    /// The table or the wall, not through the container.
    Background = 0,
    /// The container: its glass (and the background through it), rim,
    /// base, or an opaque body.
    Container = 1,
    /// A ray that runs through liquid and meets no foam.
    Liquid = 2,
    /// A ray that meets foam.
    Foam = 3,
    /// The falling stream, in front of everything.
    Stream = 4,
}

impl Seen {
    /// The class of a mask byte (`None` for a byte no class has).
    pub fn from_byte(b: u8) -> Option<Seen> {
        [
            Seen::Background,
            Seen::Container,
            Seen::Liquid,
            Seen::Foam,
            Seen::Stream,
        ]
        .into_iter()
        .find(|s| *s as u8 == b)
    }
}

/// Where the physics puts the contents, as fractions and in the image:
/// ground truth for tests and benches, never for perception.
///
/// The points are where the centre line (the image of the vertical plane
/// through the camera and the container's axis) crosses the back and the
/// front of a surface's circle, `(column, row)` in px, continuous (pixel
/// `i` spans `i..i + 1`). Without roll and with the camera straight in
/// front, the centre line is the axis's image column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTruth {
    /// Liquid level, fraction of the container's inner height.
    pub liquid_level: f64,
    /// Foam top, fraction of the container's inner height.
    pub foam_top_level: f64,
    /// Back and front of the liquid surface.
    pub liquid_back_px: (f64, f64),
    pub liquid_front_px: (f64, f64),
    /// Back and front of the foam top.
    pub foam_back_px: (f64, f64),
    pub foam_front_px: (f64, f64),
}

/// Path length through liquid at which `Scene::translucency` is given, m.
pub const LIQUID_REFERENCE_PATH_M: f64 = 0.07;
/// Refractive index of the drinks (water-like).
const LIQUID_REFRACTIVE_INDEX: f64 = 1.333;
/// Refractive index of the container (clear polystyrene or PET, 1.49-1.59;
/// soda-lime glass 1.52).
const GLASS_REFRACTIVE_INDEX: f64 = 1.52;
/// Path in liquid past which a ray shows the refracted background, m.
const REFRACTION_FULL_M: f32 = 0.004;
/// Reflectance of a water surface at normal incidence ((n-1)/(n+1))^2.
const SURFACE_R0: f32 = 0.02;
/// Foam is nearly opaque: light through this much foam drops to 1/e.
const FOAM_EXTINCTION_M: f64 = 0.0015;
/// Ink of a measuring cup's printed graduations, RGB (*estimate*: a red
/// scale, as on the common glass jugs).
const GRADUATION_RGB: [f32; 3] = [150.0, 40.0, 35.0];
/// Speed of the jet where it leaves the lip, m/s (*estimate*: the head over
/// a can's lip is a few mm to a few cm).
const STREAM_EXIT_SPEED_M_S: f64 = 0.4;
/// Exposure time of one frame, s (*estimate*: auto-exposure indoors runs
/// near half the frame period); the stream's streaks are this long.
const EXPOSURE_TIME_S: f64 = 0.008;
const G_M_S2: f64 = 9.81;
/// Height of the table surface below the container's inner bottom, m (the
/// glass base).
const BASE_THICKNESS_M: f64 = 0.006;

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
    /// The near half of the rim's highlight or the base's ring over it:
    /// premultiplied colour and coverage.
    near: [f32; 4],
}

/// The auto-exposure: a base gain and a slow drift of three seeded
/// sinusoids whose amplitudes add up to `drift`.
#[derive(Debug, Clone, Copy)]
struct Exposure {
    base: f64,
    drift: f64,
    periods_s: [f64; 3],
    phases: [f64; 3],
}

/// Shares of the drift's amplitude, slowest component first.
const DRIFT_WEIGHTS: [f64; 3] = [0.6, 0.3, 0.1];
/// Periods of the faster components, fractions of the slowest one (not
/// multiples of one another, so the sum does not repeat soon).
const DRIFT_PERIOD_RATIOS: [f64; 3] = [1.0, 0.37, 0.137];

impl Exposure {
    fn gain(&self, time_s: f64) -> f64 {
        let wobble: f64 = (0..3)
            .map(|k| {
                let angle = std::f64::consts::TAU * time_s / self.periods_s[k] + self.phases[k];
                DRIFT_WEIGHTS[k] * angle.sin()
            })
            .sum();
        self.base * (1.0 + self.drift * wobble)
    }
}

/// Renders frames for one camera and one container.
pub struct Renderer {
    width: usize,
    height: usize,
    /// Background with the empty container's glass and rim drawn, RGB f32.
    base: Vec<[f32; 3]>,
    /// The same, rounded to bytes.
    base_u8: Vec<u8>,
    /// The background alone (the container taken away), bytes.
    bare_u8: Vec<u8>,
    /// What each pixel of `base` shows: background or container.
    base_seen: Vec<u8>,
    cavity: Vec<CavityRay>,
    look: Option<ContainerLook>,
    camera: Camera,
    /// What a liquid surface reflects: the lit room above the back wall.
    sky: [f32; 3],
    noise: Vec<i8>,
    rng: Pcg64Mcg,
    exposure: Exposure,
    frame_period_s: f64,
    /// Frames rendered (or skipped) so far: the exposure's clock.
    frame: u64,
    /// The gain of the last frame.
    last_gain: f64,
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
fn along(p: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]
}

impl Camera {
    fn new(c: &CameraConfig) -> Camera {
        let forward = normalize(sub(c.pose.look_at_m, c.pose.position_m));
        let level_right = normalize(cross(forward, [0.0, 0.0, 1.0]));
        let level_down = cross(forward, level_right);
        let (sin_r, cos_r) = c.pose.roll_deg.to_radians().sin_cos();
        let right = [0, 1, 2].map(|i| cos_r * level_right[i] + sin_r * level_down[i]);
        let down = [0, 1, 2].map(|i| cos_r * level_down[i] - sin_r * level_right[i]);
        Camera {
            pos: c.pose.position_m,
            forward,
            right,
            down,
            focal: c.image.focal_px,
            cx: f64::from(c.image.width) / 2.0,
            cy: f64::from(c.image.height) / 2.0,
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

impl Renderer {
    /// Traces the static scene. `container` is `None` for an empty table.
    /// `seed` fixes the sensor noise, the exposure drift's phases and the
    /// stream's streaks.
    pub fn new(config: &CameraConfig, container: Option<&ContainerLook>, seed: u64) -> Renderer {
        let width = config.image.width as usize;
        let height = config.image.height as usize;
        let camera = Camera::new(config);
        let bg = BackgroundLook::new(config, camera.focal);
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5eed_ca3e);
        let mut base = vec![[0.0f32; 3]; width * height];
        let mut bare = vec![[0.0f32; 3]; width * height];
        let mut base_seen = vec![Seen::Background as u8; width * height];
        let mut cavity = Vec::new();
        for v in 0..height {
            for u in 0..width {
                let dir = camera.ray(u as f64 + 0.5, v as f64 + 0.5);
                let index = v * width + u;
                let plain = bg.colour(camera.pos, dir);
                bare[index] = plain;
                base[index] = plain;
                let Some(look) = container else {
                    continue;
                };
                let keep = match glass_view(look, camera.pos, dir) {
                    Glass::Miss => 1.0,
                    Glass::Opaque(rgb) => {
                        base[index] = rgb;
                        base_seen[index] = Seen::Container as u8;
                        continue;
                    }
                    Glass::Clear(keep) => {
                        let (o, d) =
                            through_shell(look, camera.pos, dir).unwrap_or((camera.pos, dir));
                        base[index] = bg.colour(o, d).map(|c| c * keep);
                        base_seen[index] = Seen::Container as u8;
                        keep
                    }
                };
                if let Some(mut ray) = trace_cavity(look, camera.pos, dir, index as u32) {
                    // What the glass does to the light applies to the
                    // refracted view as well.
                    let seen = refracted_background(&bg, look, camera.pos, dir, &ray);
                    ray.refracted = seen.map(|c| c * keep);
                    cavity.push(ray);
                }
            }
        }
        // The rim's highlight and the base's ring: their far halves lie
        // behind the contents, their near halves in front, over whatever
        // fills the cup (premultiplied colour and coverage).
        let layer_len = if container.is_some() {
            width * height
        } else {
            0
        };
        let mut near = vec![[0.0f32; 4]; layer_len];
        let mut far = vec![[0.0f32; 4]; layer_len];
        if let Some(look) = container {
            // The rim catches the light along its whole round; the base's
            // edge is a darker line, seen only through glass (an opaque
            // body hides its inside). Peak coverage of each line.
            let lines = [
                (look.height_m(), [255.0, 255.0, 255.0], 0.75),
                (0.0, [60.0, 60.0, 60.0], 0.6),
            ];
            let drawn = if look.transparent { 2 } else { 1 };
            // A pixel's coverage by one line is its largest from any point
            // of the line (the points overlap).
            let mut coverage = vec![[0.0f32; 2]; layer_len];
            for (z_m, rgb, strength) in lines.into_iter().take(drawn) {
                let circle = Circle {
                    z_m,
                    radius_m: look.radius_m(z_m) + look.wall_m * 0.5,
                    azimuth_rad: 0.0..std::f64::consts::TAU,
                    strength,
                };
                coverage.fill([0.0; 2]);
                draw_circle(&camera, &circle, width, height, |index, a, in_front| {
                    let slot = &mut coverage[index][usize::from(in_front)];
                    *slot = slot.max(a);
                });
                for (index, &[a_far, a_near]) in coverage.iter().enumerate() {
                    for (a, layer) in [(a_far, &mut far), (a_near, &mut near)] {
                        if a <= 0.0 {
                            continue;
                        }
                        let px = &mut layer[index];
                        for c in 0..3 {
                            px[c] = rgb[c] * a + px[c] * (1.0 - a);
                        }
                        px[3] = a + px[3] * (1.0 - a);
                    }
                    if a_far.max(a_near) > 0.15 {
                        base_seen[index] = Seen::Container as u8;
                    }
                }
            }
            // The graduation marks, printed on the outside to the camera's
            // side of the front (clear of the middle of the view): short
            // arcs, every other one longer, in front of everything.
            let toward = camera.pos[1].atan2(camera.pos[0]);
            for (k, &z_m) in look.graduations_z_m.iter().enumerate() {
                let length_rad = if k % 2 == 1 { 0.40 } else { 0.25 };
                let mark = Circle {
                    z_m,
                    radius_m: look.radius_m(z_m) + look.wall_m,
                    azimuth_rad: toward + 0.55..toward + 0.55 + length_rad,
                    strength: 0.8,
                };
                draw_circle(&camera, &mark, width, height, |index, a, _| {
                    let px = &mut near[index];
                    for c in 0..3 {
                        px[c] = GRADUATION_RGB[c] * a + px[c] * (1.0 - a);
                    }
                    px[3] = a + px[3] * (1.0 - a);
                    if a > 0.15 {
                        base_seen[index] = Seen::Container as u8;
                    }
                });
            }
            // The far halves are part of what is seen through the contents,
            // straight or through the liquid lens alike.
            let over = |layer: [f32; 4], px: [f32; 3]| {
                [0, 1, 2].map(|c| layer[c] + px[c] * (1.0 - layer[3]))
            };
            for (px, &layer) in base.iter_mut().zip(&far) {
                *px = over(layer, *px);
            }
            for ray in &mut cavity {
                let i = ray.index as usize;
                ray.refracted = over(far[i], ray.refracted);
                ray.near = near[i];
            }
        }
        let in_front = |index: usize, px: [f32; 3]| match near.get(index) {
            Some(n) => [0, 1, 2].map(|c| n[c] + px[c] * (1.0 - n[3])),
            None => px,
        };
        let finished: Vec<[f32; 3]> = base
            .iter()
            .enumerate()
            .map(|(i, &px)| in_front(i, px))
            .collect();
        // A fixed table of noise, read from a random offset each frame: as
        // good as fresh noise for a camera, and far cheaper.
        let noise_len = width * height * 3 + 4096;
        let std = config.light.noise_grey.nominal.max(0.0);
        let noise = (0..noise_len)
            .map(|_| {
                let g: f64 =
                    (0..4).map(|_| rng.gen::<f64>() - 0.5).sum::<f64>() * (12.0f64 / 4.0).sqrt();
                (g * std).round().clamp(-127.0, 127.0) as i8
            })
            .collect();
        let to_bytes = |image: &[[f32; 3]]| -> Vec<u8> {
            image
                .iter()
                .flat_map(|px| px.map(|c| c.round().clamp(0.0, 255.0) as u8))
                .collect()
        };
        let slowest = config.light.drift_period_s.nominal;
        let exposure = Exposure {
            base: config.light.exposure.nominal,
            drift: config.light.drift.nominal,
            periods_s: DRIFT_PERIOD_RATIOS.map(|r| slowest * r),
            phases: [0; 3].map(|_| rng.gen::<f64>() * std::f64::consts::TAU),
        };
        Renderer {
            width,
            height,
            base_u8: to_bytes(&finished),
            bare_u8: to_bytes(&bare),
            base,
            base_seen,
            cavity,
            look: container.cloned(),
            camera,
            sky: bg.wall_rgb.map(|c| c * 1.1),
            noise,
            rng,
            exposure,
            frame_period_s: 1.0 / config.image.frame_rate_hz,
            frame: 0,
            last_gain: exposure.base,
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

    /// The camera's gain (exposure and drift, without `Scene::exposure_gain`)
    /// at frame `frame` of this renderer's clock.
    pub fn exposure_at(&self, frame: u64) -> f64 {
        self.exposure.gain(frame as f64 * self.frame_period_s)
    }

    /// The whole gain of the last frame rendered (1 before the first).
    pub fn last_gain(&self) -> f64 {
        self.last_gain
    }

    /// Frames rendered or skipped so far.
    pub fn frame_index(&self) -> u64 {
        self.frame
    }

    /// Moves the exposure's clock on by `frames`, as if they had been
    /// rendered and dropped (a test's way to look at a later moment).
    pub fn skip_frames(&mut self, frames: u64) {
        self.frame += frames;
    }

    /// Where `scene` puts the liquid and the foam, or `None` without a
    /// container (or with it taken away).
    pub fn truth(&self, scene: &Scene) -> Option<FrameTruth> {
        let look = self.look.as_ref()?;
        if !scene.container_present {
            return None;
        }
        let h = look.height_m();
        let liquid = scene.liquid_top_m.clamp(0.0, h);
        let foam = scene.foam_top_m.clamp(liquid, h);
        // The vertical plane through the camera and the axis meets a
        // horizontal circle at its nearest and farthest points.
        let (dx, dy) = (-self.camera.pos[0], -self.camera.pos[1]);
        let n = dx.hypot(dy).max(1e-9);
        let (hx, hy) = (dx / n, dy / n);
        let points = |z: f64| {
            let r = look.radius_m(z);
            let nowhere = (f64::NAN, f64::NAN);
            let back = self.camera.project([r * hx, r * hy, z]).unwrap_or(nowhere);
            let front = self
                .camera
                .project([-r * hx, -r * hy, z])
                .unwrap_or(nowhere);
            (back, front)
        };
        let (liquid_back_px, liquid_front_px) = points(liquid);
        let (foam_back_px, foam_front_px) = points(foam);
        Some(FrameTruth {
            liquid_level: liquid / h,
            foam_top_level: foam / h,
            liquid_back_px,
            liquid_front_px,
            foam_back_px,
            foam_front_px,
        })
    }

    /// Renders `scene` into `out` (RGB8, `frame_bytes()` long) and moves
    /// the exposure's clock on by one frame. Does not allocate.
    pub fn render(&mut self, scene: &Scene, out: &mut [u8]) {
        self.render_into(scene, out, None);
    }

    /// As [`Renderer::render`], and writes what each pixel shows into
    /// `mask` (one [`Seen`] byte per pixel, `width * height` long).
    pub fn render_with_mask(&mut self, scene: &Scene, out: &mut [u8], mask: &mut [u8]) {
        self.render_into(scene, out, Some(mask));
    }

    fn render_into(&mut self, scene: &Scene, out: &mut [u8], mut mask: Option<&mut [u8]>) {
        let n = self.width * self.height;
        if out.len() < n * 3 || mask.as_ref().is_some_and(|m| m.len() < n) {
            return;
        }
        let gain_wanted = scene.exposure_gain * self.exposure_at(self.frame);
        self.frame += 1;
        // The gain as a signed step of 1/256 on top of 1: exact enough for a
        // sensor's gain, and byte arithmetic the compiler vectorises.
        let step = ((gain_wanted - 1.0) * 256.0).round().clamp(-127.0, 127.0) as i16;
        let gain = 1.0 + f32::from(step) / 256.0;
        self.last_gain = f64::from(gain);
        let offset = self.rng.gen_range(0..4096usize);
        let noise = &self.noise[offset..offset + n * 3];
        let present = scene.container_present && self.look.is_some();
        let image = if present {
            &self.base_u8
        } else {
            &self.bare_u8
        };
        if step == 0 {
            for ((o, &b), &e) in out[..n * 3].iter_mut().zip(image).zip(noise) {
                *o = b.saturating_add_signed(e);
            }
        } else {
            for ((o, &b), &e) in out[..n * 3].iter_mut().zip(image).zip(noise) {
                let b = i16::from(b);
                let value = b + ((b * step + 128) >> 8) + i16::from(e);
                *o = value.clamp(0, 255) as u8;
            }
        }
        if let Some(mask) = mask.as_deref_mut() {
            if present {
                mask[..n].copy_from_slice(&self.base_seen);
            } else {
                mask[..n].fill(Seen::Background as u8);
            }
        }
        if present {
            self.shade_contents(scene, gain, noise, out, mask.as_deref_mut());
        }
        if let Some(stream) = scene.stream {
            let streaks = [0; 3].map(|_| self.rng.gen::<f32>() * std::f32::consts::TAU);
            self.draw_stream(&stream, scene, gain, streaks, out, mask);
        }
    }

    /// Liquid and foam in the cavity.
    fn shade_contents(
        &self,
        scene: &Scene,
        gain: f32,
        noise: &[i8],
        out: &mut [u8],
        mut mask: Option<&mut [u8]>,
    ) {
        let Some(look) = self.look.as_ref() else {
            return;
        };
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
            let t = fast_exp(ln_translucency * len_liquid);
            let a_foam = if len_foam > 0.0 {
                1.0 - fast_exp(-len_foam / FOAM_EXTINCTION_M as f32)
            } else {
                0.0
            };
            let i = ray.index as usize;
            // Through a few mm of liquid the background is seen refracted.
            let w = (len_liquid / REFRACTION_FULL_M).min(1.0);
            let plain = self.base[i];
            let bg = [0, 1, 2].map(|c| plain[c] * (1.0 - w) + ray.refracted[c] * w);
            // The meniscus: a bright line where the surface meets the wall.
            let crosses_surface = ray.z_lo < liquid && liquid < ray.z_hi;
            let mut meniscus = 0.0;
            if crosses_surface && liquid < rim_m && ray.dz.abs() > 1e-4 && foam - liquid < 0.002 {
                let t_s = (liquid - ray.oz) / ray.dz;
                let x = ray.ox + t_s * ray.dx;
                let y = ray.oy + t_s * ray.dy;
                let edge = ((x * x + y * y).sqrt() / r_wall - 1.0).abs();
                meniscus = (1.0 - edge / 0.03).max(0.0) * 0.35;
            }
            // Looking down through the surface, part of the light is the
            // room reflected off it (Fresnel, Schlick's approximation):
            // a sheen over the whole surface ellipse.
            let reflect = if crosses_surface && ray.dz < 0.0 {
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
                value = ray.near[c] + value * (1.0 - ray.near[3]);
                let noisy = value * gain + f32::from(noise[i * 3 + c]);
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

    /// The falling stream: a jet that narrows as it speeds up, with soft
    /// edges and streaks along its fall (the exposure smears the jet's
    /// ripples into lines), a highlight on its lit side, in front of the
    /// cup.
    fn draw_stream(
        &self,
        stream: &Stream,
        scene: &Scene,
        gain: f32,
        streaks: [f32; 3],
        out: &mut [u8],
        mut mask: Option<&mut [u8]>,
    ) {
        let top = [stream.x_m, stream.y_m, stream.top_z_m];
        let bottom = [stream.x_m, stream.y_m, stream.bottom_z_m];
        let (Some((u0, v0)), Some((u1, v1))) =
            (self.camera.project(top), self.camera.project(bottom))
        else {
            return;
        };
        let depth = dot(sub(bottom, self.camera.pos), self.camera.forward).max(1e-3);
        let px_per_m = self.camera.focal / depth;
        let alpha = (1.0 - scene.translucency * 0.6).clamp(0.3, 0.95) as f32;
        let rgb = scene.liquid_rgb.map(|c| f32::from(c) * gain);
        let fall_m = (stream.top_z_m - stream.bottom_z_m).max(0.0);
        // Ripples shorter than the smear of one exposure wash out.
        let smear_px = (2.0 * G_M_S2 * fall_m).sqrt() * EXPOSURE_TIME_S * px_per_m;
        let ripple = (0.12 / (1.0 + smear_px as f32 / 6.0)).min(0.12);
        let v_start = v0.min(v1).max(0.0) as usize;
        let v_end = v0.max(v1).min(self.height as f64 - 1.0);
        if v_end < 0.0 {
            return;
        }
        for v in v_start..=v_end as usize {
            let f = if (v1 - v0).abs() < 1e-9 {
                0.0
            } else {
                ((v as f64 + 0.5 - v0) / (v1 - v0)).clamp(0.0, 1.0)
            };
            let uc = u0 + f * (u1 - u0);
            // Continuity: the jet's area falls as its speed rises.
            let speed = (STREAM_EXIT_SPEED_M_S.powi(2) + 2.0 * G_M_S2 * f * fall_m).sqrt();
            let width_m = stream.width_m * (STREAM_EXIT_SPEED_M_S / speed).sqrt();
            let half_px = (width_m * px_per_m / 2.0).max(0.5);
            // Edge softness: the lens, and the jet's sway in an exposure.
            let soft_px = 0.8 + 0.15 * half_px;
            let along = (f as f32) * 6.0;
            let u_start = (uc - half_px - soft_px - 1.0).max(0.0) as usize;
            let u_end = ((uc + half_px + soft_px + 1.0) as usize).min(self.width - 1);
            for u in u_start..=u_end {
                let du = u as f64 + 0.5 - uc;
                let coverage = ((half_px + soft_px - du.abs()) / (2.0 * soft_px)).clamp(0.0, 1.0);
                if coverage <= 0.0 {
                    continue;
                }
                let across = (du / half_px.max(1.0)) as f32;
                let streak = ripple
                    * ((across * 5.0 + streaks[0] + 0.3 * along).sin()
                        + 0.6 * (across * 11.0 + streaks[1]).sin()
                        + 0.4 * (along * 2.0 + streaks[2]).sin());
                let highlight = 0.35 * (-((across + 0.4) * 4.0).powi(2)).exp();
                let a = (alpha * coverage as f32 * (1.0 + streak)).clamp(0.0, 1.0);
                let i = (v * self.width + u) * 3;
                for c in 0..3 {
                    let lit = rgb[c] + (255.0 * gain - rgb[c]).max(0.0) * highlight;
                    let value = f32::from(out[i + c]) * (1.0 - a) + lit * a;
                    out[i + c] = value.clamp(0.0, 255.0) as u8;
                }
                if a > 0.25 {
                    if let Some(mask) = mask.as_deref_mut() {
                        mask[v * self.width + u] = Seen::Stream as u8;
                    }
                }
            }
        }
    }
}

/// The room behind the container, as the camera file describes it, in the
/// renderer's terms.
struct BackgroundLook {
    wall_distance_m: f64,
    wall: WallLook,
    table: TableLook,
    wall_rgb: [f32; 3],
    /// Metres of scene per metre of distance that one pixel spans.
    pixel_rad: f64,
}

impl BackgroundLook {
    fn new(config: &CameraConfig, focal_px: f64) -> BackgroundLook {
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

    /// Colour of the back wall or the table where a ray meets them.
    fn colour(&self, origin: [f64; 3], dir: [f64; 3]) -> [f32; 3] {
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

/// `e^x` to about 2e-4 relative, for `x` in [-80, 80]: a shade needs no
/// more, and the library call is a fifth of a frame's cost.
#[inline]
fn fast_exp(x: f32) -> f32 {
    let y = (x * std::f32::consts::LOG2_E).clamp(-126.0, 126.0);
    // The floor without a library call (the cubic meets 2 at f = 1, so an
    // integer y rounded down a whole step still gives 2^y).
    let whole = y as i32 - i32::from(y < 0.0);
    let f = y - whole as f32;
    // 2^f on [0, 1]: a cubic fit.
    let p = 1.0 + f * (0.695_976_1 + f * (0.224_940_3 + f * 0.079_083_6));
    f32::from_bits(((whole + 127) as u32) << 23) * p
}

/// Smooth noise in [0, 1] on a unit lattice (bilinear between hashed
/// corners).
fn value_noise(x: f64, y: f64) -> f64 {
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

/// Where a ray runs inside the cavity (radius below the inner profile,
/// height between the bottom and the rim), by marching and bisection.
fn trace_cavity(look: &ContainerLook, o: [f64; 3], d: [f64; 3], index: u32) -> Option<CavityRay> {
    let h = look.height_m();
    let inside = |t: f64| {
        let p = along(o, d, t);
        p[2] >= 0.0 && p[2] <= h && (p[0] * p[0] + p[1] * p[1]).sqrt() < look.radius_m(p[2])
    };
    // The bounding cylinder's interval along the ray.
    let (t0, t1) = cylinder_hits(o, d, look.max_radius_m())?;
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
    })
}

/// Where a ray meets the vertical cylinder of radius `r` about the z axis:
/// the two crossings `t0 <= t1`, or `None` when it passes outside.
fn cylinder_hits(o: [f64; 3], d: [f64; 3], r: f64) -> Option<(f64, f64)> {
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (o[0] * d[0] + o[1] * d[1]);
    let c = o[0] * o[0] + o[1] * o[1] - r * r;
    let disc = b * b - 4.0 * a * c;
    if a < 1e-12 || disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / (2.0 * a), (-b + s) / (2.0 * a)))
}

/// Refraction of unit direction `d` at a surface whose unit normal `n`
/// faces the incoming ray, from index `n1` into `n2`; `None` on total
/// internal reflection.
fn refract(d: [f64; 3], n: [f64; 3], n1: f64, n2: f64) -> Option<[f64; 3]> {
    let eta = n1 / n2;
    let cos_i = -dot(n, d);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    if k < 0.0 {
        return None;
    }
    let f = eta * cos_i - k.sqrt();
    Some(normalize([0, 1, 2].map(|i| eta * d[i] + f * n[i])))
}

/// Outward horizontal normal of a vertical cylinder at `p`.
fn radial(p: [f64; 3]) -> [f64; 3] {
    let r = p[0].hypot(p[1]).max(1e-12);
    [p[0] / r, p[1] / r, 0.0]
}

/// The ray after it has crossed the glass walls (the front wall outside
/// in, the empty cavity, the back wall inside out), each interface by
/// Snell's law, so that the background behind a wall is seen shifted a
/// little. Walls are taken as cylinders of the radius at the ray's closest
/// approach to the axis; an interface above the rim or below the bottom is
/// open air. `None` when the ray misses the glass or is totally reflected.
fn through_shell(look: &ContainerLook, o: [f64; 3], d: [f64; 3]) -> Option<([f64; 3], [f64; 3])> {
    const EPS: f64 = 1e-9;
    let n_glass = GLASS_REFRACTIVE_INDEX;
    let h = look.height_m();
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return None;
    }
    let t_c = -(o[0] * d[0] + o[1] * d[1]) / a;
    let r_in = look.radius_m((o[2] + t_c * d[2]).clamp(0.0, h));
    let r_out = r_in + look.wall_m;
    let walled = |p: [f64; 3]| (0.0..=h).contains(&p[2]);
    let (mut p, mut d) = (o, d);
    let (t0, _) = cylinder_hits(p, d, r_out)?;
    if t0 <= EPS {
        return None;
    }
    let q = along(p, d, t0);
    if walled(q) {
        // Into the front wall.
        d = refract(d, radial(q), 1.0, n_glass)?;
        p = q;
        match cylinder_hits(p, d, r_in).filter(|&(t, _)| t > EPS) {
            Some((t, _)) => {
                // Out of the front wall into the cavity.
                let q = along(p, d, t);
                d = refract(d, radial(q), n_glass, 1.0)?;
                p = q;
            }
            None => {
                // A chord through the glass alone: out through the outside.
                let (_, t) = cylinder_hits(p, d, r_out)?;
                let q = along(p, d, t);
                let n = radial(q).map(|c| -c);
                return Some((q, refract(d, n, n_glass, 1.0)?));
            }
        }
    }
    // Across the cavity (or over the rim) to the back wall.
    if let Some((_, t)) = cylinder_hits(p, d, r_in).filter(|&(_, t)| t > EPS) {
        let q = along(p, d, t);
        if walled(q) {
            d = refract(d, radial(q).map(|c| -c), 1.0, n_glass)?;
            p = q;
            let (_, t) = cylinder_hits(p, d, r_out)?;
            let q = along(p, d, t);
            d = refract(d, radial(q).map(|c| -c), n_glass, 1.0)?;
            p = q;
        }
    }
    Some((p, d))
}

/// The background seen along a ray that crosses the container full of
/// liquid: the liquid column is a cylindrical lens, so in the horizontal
/// plane the ray turns toward the axis by `2 (asin s - asin(s / n))`, `s`
/// its offset from the axis over the radius; it leaves at the back wall.
fn refracted_background(
    bg: &BackgroundLook,
    look: &ContainerLook,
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
    let exit = along(o, d, t_exit);
    bg.colour(exit, [nx * horizontal, ny * horizontal, d[2]])
}

/// What the container does to a ray.
enum Glass {
    /// The ray misses it.
    Miss,
    /// An opaque body of this colour.
    Opaque([f32; 3]),
    /// Clear glass letting this share of the light through.
    Clear(f32),
}

/// Glass walls: dark at grazing angles (Fresnel reflection sends the
/// background away), a faint loss elsewhere. An opaque body hides the
/// background outright.
fn glass_view(look: &ContainerLook, o: [f64; 3], d: [f64; 3]) -> Glass {
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return Glass::Miss;
    }
    // Closest approach of the ray to the axis.
    let t = -(o[0] * d[0] + o[1] * d[1]) / a;
    let z = o[2] + t * d[2];
    let h = look.height_m();
    if !(0.0..=h).contains(&z) {
        return Glass::Miss;
    }
    let rho = ((o[0] + t * d[0]).powi(2) + (o[1] + t * d[1]).powi(2)).sqrt();
    let r_out = look.radius_m(z.max(0.0)) + look.wall_m;
    let e = rho / r_out;
    if e >= 1.0 {
        return Glass::Miss;
    }
    if !look.transparent {
        // Lit from the left: a cylinder's shading across its width.
        let across = (o[0] + t * d[0]) / r_out;
        let shade = (0.75 + 0.25 * (1.0 - (across + 0.3).powi(2)).max(0.0)) as f32;
        return Glass::Opaque(look.body_rgb.map(|c| f32::from(c) * shade));
    }
    let grazing = ((e - 0.86) / 0.14).clamp(0.0, 1.0).powi(3);
    Glass::Clear((0.93 - 0.55 * grazing) as f32)
}

/// A horizontal circle of the container drawn as a line (the rim's
/// highlight or the base's ring): its height and strength.
struct Circle {
    z_m: f64,
    radius_m: f64,
    /// Azimuths drawn, rad (the whole round: `0.0..TAU`).
    azimuth_rad: std::ops::Range<f64>,
    strength: f32,
}

/// Draws `circle` as a thin antialiased line: calls `paint(pixel index,
/// coverage, in front)` for every pixel it touches, `in front` for the half
/// nearer the camera than the container's axis.
fn draw_circle(
    camera: &Camera,
    circle: &Circle,
    width: usize,
    height: usize,
    mut paint: impl FnMut(usize, f32, bool),
) {
    let r = circle.radius_m;
    let span = circle.azimuth_rad.end - circle.azimuth_rad.start;
    // About as dense as 2048 points on the whole round.
    let points = ((2048.0 * span / std::f64::consts::TAU).ceil() as usize).max(2);
    for k in 0..points {
        let phi = circle.azimuth_rad.start + k as f64 / points as f64 * span;
        let (x, y) = (r * phi.cos(), r * phi.sin());
        let in_front = x * camera.pos[0] + y * camera.pos[1] > 0.0;
        let Some((u, v)) = camera.project([x, y, circle.z_m]) else {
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
                let a = (circle.strength * (1.0 - dist as f32 / 1.5).max(0.0)).min(1.0);
                if a > 0.0 {
                    paint(y as usize * width + x as usize, a, in_front);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUP_HEIGHT_M: f64 = 0.0917;

    fn cup() -> ContainerLook {
        ContainerLook {
            profile_m: vec![(0.0, 0.035), (CUP_HEIGHT_M, 0.035)],
            wall_m: 0.0015,
            transparent: true,
            body_rgb: [0, 0, 0],
            graduations_z_m: Vec::new(),
        }
    }

    fn coke(liquid_m: f64, foam_m: f64) -> Scene {
        Scene {
            container_present: true,
            liquid_top_m: liquid_m,
            foam_top_m: foam_m,
            liquid_rgb: [45, 20, 10],
            translucency: 0.05,
            foam_rgb: [205, 175, 135],
            stream: None,
            exposure_gain: 1.0,
        }
    }

    fn water(liquid_m: f64) -> Scene {
        Scene {
            liquid_rgb: [232, 240, 244],
            translucency: 0.97,
            foam_rgb: [250, 250, 250],
            ..coke(liquid_m, liquid_m)
        }
    }

    fn cameras() -> impl Iterator<Item = CameraConfig> {
        CameraConfig::list()
            .iter()
            .flat_map(|n| [0, 1, 2].map(|seed| CameraConfig::load(n).unwrap().perturbed(seed)))
    }

    /// Rows (top first) of the centre column where the mask says `seen`.
    fn column_rows(mask: &[u8], width: usize, column: usize, seen: Seen) -> Vec<usize> {
        (0..mask.len() / width)
            .filter(|&v| mask[v * width + column] == seen as u8)
            .collect()
    }

    #[test]
    fn render_fast_exp_is_close_works() {
        for k in -400..=100 {
            let x = k as f32 * 0.1;
            let (fast, exact) = (fast_exp(x), x.exp());
            assert!(
                (fast - exact).abs() <= 3e-4 * exact,
                "{x}: {fast} vs {exact}"
            );
        }
    }

    #[test]
    fn render_liquid_darkens_below_surface_works() {
        let config = CameraConfig::default().noiseless();
        let mut renderer = Renderer::new(&config, Some(&cup()), 1);
        let mut frame = vec![0u8; renderer.frame_bytes()];
        renderer.render(&coke(0.045, 0.045), &mut frame);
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

    #[test]
    fn render_mask_surface_where_physics_says_works() {
        // The mask comes from tracing every pixel's ray; the truth from
        // projecting the surface's circle. They must agree on every camera.
        for camera in cameras() {
            let mut renderer = Renderer::new(&camera, Some(&cup()), 2);
            let (w, h) = renderer.size();
            let mut frame = vec![0u8; renderer.frame_bytes()];
            let mut mask = vec![0u8; w * h];
            for k in 4..=18 {
                let liquid = CUP_HEIGHT_M * f64::from(k) / 20.0;
                let foam = (liquid + 0.008).min(CUP_HEIGHT_M);
                for scene in [coke(liquid, liquid), coke(liquid, foam)] {
                    renderer.render_with_mask(&scene, &mut frame, &mut mask);
                    let truth = renderer.truth(&scene).unwrap();
                    assert!((truth.liquid_level - liquid / CUP_HEIGHT_M).abs() < 1e-12);
                    let name = &camera.name;
                    // The first row of `seen` on the column of `point`,
                    // against the point's row (a pixel's centre is less than
                    // a pixel past the edge; a rolled camera tilts the edge
                    // across the column by a little more).
                    let check = |seen: Seen, point: (f64, f64), what: &str| {
                        let rows = column_rows(&mask, w, point.0 as usize, seen);
                        let top = rows.first().map_or(f64::NAN, |&r| r as f64 + 0.5);
                        assert!(
                            (top - point.1).abs() <= 1.05,
                            "camera {name} at {k}: {what} from row {top}, truth {truth:?}"
                        );
                    };
                    if scene.foam_top_m > liquid {
                        // Foam from the back of its top down to where the
                        // front wall meets the liquid surface.
                        check(Seen::Foam, truth.foam_back_px, "foam");
                        check(Seen::Liquid, truth.liquid_front_px, "liquid under foam");
                    } else {
                        let column = truth.liquid_back_px.0 as usize;
                        assert!(column_rows(&mask, w, column, Seen::Foam).is_empty());
                        check(Seen::Liquid, truth.liquid_back_px, "liquid");
                    }
                }
            }
        }
    }

    #[test]
    fn render_pixels_change_at_surface_works() {
        // The image itself, not the mask: on the centre column a dark drink
        // changes the picture from the back of its surface down, and a
        // foam top from the back of the foam's circle.
        for camera in cameras() {
            let camera = camera.noiseless();
            let mut renderer = Renderer::new(&camera, Some(&cup()), 2);
            let (w, h) = renderer.size();
            let mut empty = vec![0u8; renderer.frame_bytes()];
            let mut frame = vec![0u8; renderer.frame_bytes()];
            renderer.render(&coke(0.0, 0.0), &mut empty);
            for k in [5, 10, 16] {
                let liquid = CUP_HEIGHT_M * f64::from(k) / 20.0;
                for scene in [coke(liquid, liquid), coke(liquid, liquid + 0.01)] {
                    renderer.render(&scene, &mut frame);
                    let truth = renderer.truth(&scene).unwrap();
                    let (u, edge) = truth.foam_back_px;
                    let u = u as usize;
                    let changed = (0..h)
                        .find(|&v| {
                            let i = (v * w + u) * 3;
                            (0..3)
                                .map(|c| (i32::from(frame[i + c]) - i32::from(empty[i + c])).abs())
                                .sum::<i32>()
                                > 12
                        })
                        .unwrap();
                    assert!(
                        (changed as f64 + 0.5 - edge).abs() <= 2.0,
                        "camera {}: changed from row {changed}, back edge {edge}",
                        camera.name
                    );
                }
            }
        }
    }

    #[test]
    fn render_exposure_drifts_slowly_under_seed_works() {
        let camera = CameraConfig::default();
        let light = &camera.light;
        let a = Renderer::new(&camera, Some(&cup()), 7);
        let b = Renderer::new(&camera, Some(&cup()), 7);
        let c = Renderer::new(&camera, Some(&cup()), 8);
        let gains: Vec<f64> = (0..1200).map(|f| a.exposure_at(f)).collect();
        let lo = gains.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = gains.iter().copied().fold(0.0, f64::max);
        let bound = light.exposure.nominal * light.drift.nominal;
        assert!(lo >= light.exposure.nominal - bound - 1e-9);
        assert!(hi <= light.exposure.nominal + bound + 1e-9);
        // Several percent over 20 s, in small steps.
        assert!(hi - lo > 0.02, "drift only {lo}..{hi}");
        let step = gains
            .windows(2)
            .map(|g| (g[1] - g[0]).abs())
            .fold(0.0, f64::max);
        assert!(step < 0.002, "a frame-to-frame step of {step}");
        assert_eq!(a.exposure_at(300), b.exposure_at(300));
        assert_ne!(a.exposure_at(300), c.exposure_at(300));
    }

    #[test]
    fn render_exposure_scales_the_frame_works() {
        let camera = CameraConfig::default().noiseless();
        let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
        let mut one = vec![0u8; renderer.frame_bytes()];
        let mut brighter = vec![0u8; renderer.frame_bytes()];
        renderer.render(&coke(0.04, 0.04), &mut one);
        let scene = Scene {
            exposure_gain: 1.1,
            ..coke(0.04, 0.04)
        };
        renderer.render(&scene, &mut brighter);
        let mean = |f: &[u8]| f.iter().map(|&b| f64::from(b)).sum::<f64>() / f.len() as f64;
        let ratio = mean(&brighter) / mean(&one);
        assert!((ratio - 1.1).abs() < 0.01, "ratio {ratio}");
    }

    #[test]
    fn render_glass_shifts_background_near_walls_works() {
        let look = cup();
        let o = [0.0, -0.30, 0.05];
        let shift_at = |x_m: f64| {
            let d = normalize([x_m, 0.30, 0.0]);
            let (p, e) = through_shell(&look, o, d).unwrap();
            // Where the straight and the refracted ray meet the wall plane.
            let wall = 0.45;
            let straight = o[0] + (wall - o[1]) / d[1] * d[0];
            let bent = p[0] + (wall - p[1]) / e[1] * e[0];
            (bent - straight).abs()
        };
        // Straight through the middle; a few mm across the middle of the
        // cup (a thin shell is a weak diverging lens); more and more toward
        // the walls, where the rays cross the glass at grazing angles.
        assert!(shift_at(0.0) < 1e-9);
        assert!(shift_at(0.01) < 0.005, "{}", shift_at(0.01));
        let offsets = [0.005, 0.01, 0.02, 0.03, 0.0335];
        let shifts = offsets.map(shift_at);
        assert!(shifts.windows(2).all(|s| s[0] < s[1]), "{shifts:?}");
        assert!(
            (0.02..0.15).contains(&shifts[4]),
            "near the wall the background moves by {} m",
            shifts[4]
        );
    }

    #[test]
    fn render_stream_hides_cup_with_soft_edges_works() {
        let camera = CameraConfig::default().noiseless();
        let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
        let (w, h) = renderer.size();
        let mut plain = vec![0u8; renderer.frame_bytes()];
        let mut frame = vec![0u8; renderer.frame_bytes()];
        let mut mask = vec![0u8; w * h];
        let still = coke(0.03, 0.03);
        renderer.render(&still, &mut plain);
        let pouring = Scene {
            stream: Some(Stream {
                x_m: 0.0,
                y_m: 0.0,
                top_z_m: 0.15,
                bottom_z_m: 0.03,
                width_m: 0.006,
            }),
            ..still
        };
        renderer.render_with_mask(&pouring, &mut frame, &mut mask);
        // Half way down, inside the cup: the stream covers a few pixels.
        let (u, v) = renderer.project([0.0, 0.0, 0.07]).unwrap();
        let v = v as usize;
        let row: Vec<i32> = (0..w)
            .map(|x| {
                let i = (v * w + x) * 3;
                (0..3)
                    .map(|c| (i32::from(frame[i + c]) - i32::from(plain[i + c])).abs())
                    .sum()
            })
            .collect();
        let streamed = (0..w)
            .filter(|&x| mask[v * w + x] == Seen::Stream as u8)
            .count();
        assert!((3..30).contains(&streamed), "{streamed} stream pixels");
        assert_eq!(mask[v * w + u as usize], Seen::Stream as u8);
        let full = row.iter().copied().max().unwrap();
        let partial = row
            .iter()
            .filter(|&&d| d > full / 8 && d < full * 3 / 4)
            .count();
        assert!(partial >= 2, "hard edges: {row:?}");
    }

    #[test]
    fn render_container_taken_away_shows_table_works() {
        let camera = CameraConfig::default().noiseless();
        let mut with = Renderer::new(&camera, Some(&cup()), 1);
        let mut without = Renderer::new(&camera, None, 1);
        let mut a = vec![0u8; with.frame_bytes()];
        let mut b = vec![0u8; with.frame_bytes()];
        let gone = Scene {
            container_present: false,
            ..coke(0.04, 0.04)
        };
        with.render(&gone, &mut a);
        without.render(&gone, &mut b);
        assert!(a == b);
        assert!(with.truth(&gone).is_none());
    }

    #[test]
    fn render_graduations_printed_where_projected_works() {
        let camera = CameraConfig::default().noiseless();
        let plain = cup();
        let marked = ContainerLook {
            graduations_z_m: vec![0.03, 0.06],
            ..cup()
        };
        let p = camera.pose.position_m;
        let toward = p[1].atan2(p[0]);
        let mut frame = vec![0u8; Renderer::new(&camera, None, 1).frame_bytes()];
        let mut redness_at = |look: &ContainerLook, z_m: f64| {
            let mut renderer = Renderer::new(&camera, Some(look), 1);
            renderer.render(&coke(0.0, 0.0), &mut frame);
            // The middle of the short mark.
            let phi = toward + 0.55 + 0.125;
            let r = look.radius_m(z_m) + look.wall_m;
            let (u, v) = renderer
                .project([r * phi.cos(), r * phi.sin(), z_m])
                .unwrap();
            let (w, _) = renderer.size();
            let i = (v as usize * w + u as usize) * 3;
            i32::from(frame[i]) - i32::from(frame[i + 1])
        };
        for z_m in [0.03, 0.06] {
            let (with, without) = (redness_at(&marked, z_m), redness_at(&plain, z_m));
            assert!(with > 50 && without < 30, "z {z_m}: {with} vs {without}");
        }
    }

    /// Writes stills of every camera to `$RENDER_DUMP_DIR` to look at:
    /// `RENDER_DUMP_DIR=/tmp cargo test -p sim render_stills -- --ignored`.
    #[test]
    #[ignore]
    fn render_stills_dump() {
        let dir = std::env::var_os("RENDER_DUMP_DIR")
            .map_or_else(std::env::temp_dir, std::path::PathBuf::from);
        for name in CameraConfig::list() {
            let camera = CameraConfig::load(name).unwrap();
            let mut renderer = Renderer::new(&camera, Some(&cup()), 1);
            let (w, h) = renderer.size();
            let mut frame = vec![0u8; renderer.frame_bytes()];
            let pouring = Some(Stream {
                x_m: -0.01,
                y_m: 0.0,
                top_z_m: 0.15,
                bottom_z_m: 0.05,
                width_m: 0.005,
            });
            let scenes = [
                ("empty", coke(0.0, 0.0)),
                (
                    "coke",
                    Scene {
                        stream: pouring,
                        ..coke(0.045, 0.053)
                    },
                ),
                ("water", water(0.055)),
            ];
            for (what, scene) in scenes {
                renderer.render(&scene, &mut frame);
                let path = dir.join(format!("camera-{name}-{what}.png"));
                image::save_buffer(
                    &path,
                    &frame,
                    w as u32,
                    h as u32,
                    image::ExtendedColorType::Rgb8,
                )
                .unwrap();
            }
        }
    }
}
