//! The [`Renderer`]: one camera and one container. The scene is static
//! except for the contents and the stream, so [`Renderer::new`] traces
//! every pixel's ray once (the background, the glass, the cavity) and
//! draws the container's lines; a frame then exposes the static image,
//! shades the cavity for the current liquid and foam, and draws the stream.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::arm::{ArmLayer, ArmSolids};
use super::background::BackgroundLook;
use super::bubbles::Bubbles;
use super::contents::{refracted_background, trace_cavity, Cavity};
use super::glass::{glass_view, through_shell, Glass};
use super::lighting::{self, column_x_m, expose_lit, Lighting, TableShadow, GLINT_GREY};
use super::lines::{draw_lines, over};
use super::projection::Pinhole;
use super::scene::{ContainerLook, Scene};
use super::sensor::{self, Exposure, NOISE_OFFSETS};
use super::splash::draw_crown;
use super::stream::draw_stream;
use super::surface::{SurfaceLook, SurfaceMotion};
use super::truth::{frame_truth, FrameTruth, Seen};
use crate::camera::CameraConfig;

/// Renders frames for one camera and one container.
pub struct Renderer {
    camera: Pinhole,
    /// The container, `None` for an empty table.
    look: Option<ContainerLook>,
    /// Background with the empty container's glass and lines drawn, bytes.
    base_u8: Vec<u8>,
    /// The background alone (the container taken away), bytes.
    bare_u8: Vec<u8>,
    /// What each pixel of `base_u8` shows: background or container.
    base_seen: Vec<u8>,
    cavity: Cavity,
    noise: Vec<i8>,
    /// Where the last frame's noise started in `noise`.
    last_noise_offset: Option<usize>,
    rng: Pcg64Mcg,
    exposure: Exposure,
    frame_period_s: f64,
    /// Frames rendered (or skipped) so far: the exposure's clock.
    frame: u64,
    /// The gain of the last frame.
    last_gain: f64,
    /// The room's lamp, and the share of each pixel's light that is its
    /// own, per byte, 0-127 (`lighting::SHARE_ONE`), for the exposure.
    lighting: Lighting,
    lamp_share_bytes: Vec<u8>,
    column_x_m: Vec<f32>,
    /// The lamp's change per column this frame, and per byte of a row.
    column_steps: Vec<i16>,
    column_step_bytes: Vec<i16>,
    /// The arm's shadow on the table.
    shadow: TableShadow,
    /// The arm as seen this frame, and its mirror image in the surface.
    arm_layer: ArmLayer,
    mirror_layer: ArmLayer,
    /// The image rectangle the cavity's pixels lie in (columns, rows, end
    /// exclusive): where a mirror image on the surface can be seen.
    cavity_rect: [usize; 4],
    /// The drink's bubbles, the surface's ripple, the crown's draws.
    bubbles: Bubbles,
    surface: SurfaceMotion,
    splash_rng: Pcg64Mcg,
}

/// Mixed into the renderer's seed for the crown's draws.
const SPLASH_STREAM: u64 = 0x5b1a_54c0_0c0a_0003;

impl Renderer {
    /// Traces the static scene. `container` is `None` for an empty table.
    /// `seed` fixes the sensor noise, the exposure drift's phases and the
    /// stream's streaks.
    pub fn new(config: &CameraConfig, container: Option<&ContainerLook>, seed: u64) -> Renderer {
        let camera = Pinhole::new(config);
        let (width, height) = (camera.width_px, camera.height_px);
        let bg = BackgroundLook::new(config, camera.focal_px);
        let lighting = Lighting::new(&config.lamp, seed);
        let mut lamp_share = vec![0u8; width * height];
        let mut shadow = TableShadow::new();
        let wall_distance_m = config.background.wall_distance_m;
        let mut base = vec![[0.0f32; 3]; width * height];
        let mut bare = vec![[0.0f32; 3]; width * height];
        let mut base_seen = vec![Seen::Background as u8; width * height];
        let mut rays = Vec::new();
        let eye = camera.position_m;
        for v in 0..height {
            for u in 0..width {
                let dir = camera.ray(u as f64 + 0.5, v as f64 + 0.5);
                let index = v * width + u;
                // The lamp's light where the straight ray meets the room.
                let lit = |o: [f64; 3], d: [f64; 3]| {
                    lighting::background_point(o, d, wall_distance_m)
                        .map(|(p, n)| (p, lighting.surface(p, n)))
                };
                let direct = lit(eye, dir);
                let factor = direct.map_or(1.0, |(_, (f, _))| f);
                let plain = bg.colour(eye, dir).map(|c| c * factor);
                bare[index] = plain;
                base[index] = plain;
                let mut seen_at = direct;
                let Some(look) = container else {
                    record_light(&mut lamp_share, &mut shadow, index, seen_at, direct);
                    continue;
                };
                let body = look.container();
                let keep = match glass_view(body, eye, dir) {
                    Glass::Miss => 1.0,
                    Glass::Opaque(rgb) => {
                        base[index] = rgb;
                        base_seen[index] = Seen::Container as u8;
                        continue;
                    }
                    Glass::Clear(keep) => {
                        let (o, d) = through_shell(body, eye, dir).unwrap_or((eye, dir));
                        seen_at = lit(o, d);
                        let factor = seen_at.map_or(1.0, |(_, (f, _))| f);
                        base[index] = bg.colour(o, d).map(|c| c * keep * factor);
                        base_seen[index] = Seen::Container as u8;
                        keep * factor
                    }
                };
                // The lamp's share is the room's as seen straight on, so
                // that the container taken away leaves the bare table's
                // frame; the shadow follows the ray through the glass.
                record_light(&mut lamp_share, &mut shadow, index, seen_at, direct);
                if let Some(mut ray) = trace_cavity(body, eye, dir, index as u32) {
                    // What the glass does to the light applies to the
                    // refracted view as well.
                    let seen = refracted_background(&bg, body, eye, dir, &ray);
                    ray.refracted = seen.map(|c| c * keep);
                    ray.column = u as u16;
                    ray.lamp_share = lighting.share() as f32;
                    rays.push(ray);
                }
            }
        }
        // The lines' far halves are part of what is seen through the
        // contents, straight or through the liquid lens alike; their near
        // halves lie over whatever fills the cup.
        let layers = container.map(|look| draw_lines(&camera, look, &mut base_seen));
        if let Some(layers) = &layers {
            for (px, &layer) in base.iter_mut().zip(&layers.far) {
                *px = over(layer, *px);
            }
            for ray in &mut rays {
                let i = ray.index as usize;
                ray.refracted = over(layers.far[i], ray.refracted);
                ray.near = layers.near[i];
            }
        }
        let in_front = |index: usize, px: [f32; 3]| match &layers {
            Some(layers) => over(layers.near[index], px),
            None => px,
        };
        let finished: Vec<[f32; 3]> = base
            .iter()
            .enumerate()
            .map(|(index, &px)| in_front(index, px))
            .collect();
        shadow.finish();
        let cavity_rect = rays.iter().fold([usize::MAX, 0, usize::MAX, 0], |r, ray| {
            let (u, v) = (ray.index as usize % width, ray.index as usize / width);
            [r[0].min(u), r[1].max(u + 1), r[2].min(v), r[3].max(v + 1)]
        });
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x5eed_ca3e);
        let noise = sensor::noise_table(
            width * height * 3,
            config.light.noise_grey.nominal,
            &mut rng,
        );
        let exposure = Exposure::new(&config.light, &mut rng);
        let to_bytes = |image: &[[f32; 3]]| -> Vec<u8> {
            image
                .iter()
                .flat_map(|px| px.map(|c| c.round().clamp(0.0, 255.0) as u8))
                .collect()
        };
        Renderer {
            camera,
            look: container.cloned(),
            base_u8: to_bytes(&finished),
            bare_u8: to_bytes(&bare),
            base_seen,
            cavity: Cavity {
                rays,
                plain: base,
                sky_rgb: bg.sky_rgb(),
            },
            noise,
            last_noise_offset: None,
            rng,
            exposure,
            frame_period_s: 1.0 / config.image.frame_rate_hz,
            frame: 0,
            last_gain: exposure.base,
            lighting,
            // The slow changes move the lamp's share of the light at the
            // container alike over the whole view (across it only with a
            // passer-by's shadow): with each pixel's own share, a cloud
            // darkened the table beside the container more than the wall
            // seen through it, and perception's one exposure gain read the
            // difference as contents in every live pour (BENCHMARKS.md,
            // issue 8).
            lamp_share_bytes: vec![
                (lighting.share() as f32 * lighting::SHARE_ONE).round() as u8;
                lamp_share.len() * 3
            ],
            column_x_m: column_x_m(&camera),
            column_steps: vec![0; width],
            column_step_bytes: vec![0; width * 3],
            shadow,
            arm_layer: ArmLayer::new(width, height),
            cavity_rect,
            mirror_layer: ArmLayer::new(width, height),
            bubbles: Bubbles::new(seed),
            surface: SurfaceMotion::new(),
            splash_rng: Pcg64Mcg::seed_from_u64(seed ^ SPLASH_STREAM),
        }
    }

    /// Image size, px.
    pub fn size(&self) -> (usize, usize) {
        (self.camera.width_px, self.camera.height_px)
    }

    /// Bytes of one RGB8 frame.
    pub fn frame_bytes(&self) -> usize {
        self.camera.width_px * self.camera.height_px * 3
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
        Some(frame_truth(&self.camera, look.container(), scene))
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
        let n = self.camera.width_px * self.camera.height_px;
        if out.len() < n * 3 || mask.as_ref().is_some_and(|m| m.len() < n) {
            return;
        }
        let gain_wanted = scene.exposure_gain * self.exposure_at(self.frame);
        let time_s = self.frame as f64 * self.frame_period_s;
        self.frame += 1;
        let step = sensor::gain_step(gain_wanted);
        let gain = sensor::step_gain(step);
        self.last_gain = f64::from(gain);
        let offset =
            sensor::noise_offset(self.rng.gen_range(0..NOISE_OFFSETS), self.last_noise_offset);
        self.last_noise_offset = Some(offset);
        let noise = &self.noise[offset..offset + n * 3];
        let look = self.look.as_ref().filter(|_| scene.container_present);
        let image = if look.is_some() {
            &self.base_u8
        } else {
            &self.bare_u8
        };
        self.lighting
            .column_steps(time_s, &self.column_x_m, &mut self.column_steps);
        if self.column_steps.iter().all(|&s| s == 0) {
            sensor::expose(image, noise, step, &mut out[..n * 3]);
        } else {
            for (bytes, &s) in self
                .column_step_bytes
                .chunks_exact_mut(3)
                .zip(&self.column_steps)
            {
                bytes.fill(s);
            }
            expose_lit(
                image,
                noise,
                step,
                &self.lamp_share_bytes,
                &self.column_step_bytes,
                &mut out[..n * 3],
            );
        }
        let lamp_now = self.lighting.lamp_now(time_s, 0.0) as f32;
        let arm = scene.arm.map(|pose| ArmSolids::at(&pose, scene.liquid_rgb));
        if let Some(mask) = mask.as_deref_mut() {
            if look.is_some() {
                mask[..n].copy_from_slice(&self.base_seen);
            } else {
                mask[..n].fill(Seen::Background as u8);
            }
        }
        if let Some(look) = look {
            let container = look.container();
            self.surface.advance(scene, time_s);
            self.bubbles.advance(container, scene, self.frame_period_s);
            let liquid_m = scene.liquid_top_m.max(0.0);
            let to_lamp = self
                .lighting
                .direction_to_lamp([0.0, 0.0, liquid_m])
                .map(|c| c as f32);
            let mirror = match &arm {
                Some(solids) => {
                    self.mirror_layer.trace(
                        solids,
                        &self.camera,
                        &self.lighting,
                        lamp_now,
                        Some(liquid_m),
                        self.cavity_rect,
                    );
                    Some(&self.mirror_layer)
                }
                None => None,
            };
            let surface = SurfaceLook {
                motion: &self.surface,
                to_lamp,
                glint_grey: GLINT_GREY * self.lighting.share() as f32 * lamp_now,
                mirror,
            };
            self.cavity.shade(
                container,
                scene,
                &surface,
                gain,
                &self.column_steps,
                noise,
                out,
                mask.as_deref_mut(),
            );
            self.bubbles.draw(&self.camera, container, scene, gain, out);
        }
        if let Some(solids) = &arm {
            let tilt_rad = scene.arm.map_or(0.0, |pose| pose.tilt_rad);
            self.shadow
                .apply(solids, tilt_rad, &self.lighting, f64::from(lamp_now), out);
            let whole = [0, self.camera.width_px, 0, self.camera.height_px];
            self.arm_layer
                .trace(solids, &self.camera, &self.lighting, lamp_now, None, whole);
            self.arm_layer
                .draw(self.camera.width_px, gain, noise, out, mask.as_deref_mut());
        }
        if let Some(stream) = scene.stream {
            let streaks = [0; 3].map(|_| self.rng.gen::<f32>() * std::f32::consts::TAU);
            draw_stream(
                &self.camera,
                &stream,
                scene,
                gain,
                streaks,
                out,
                mask.as_deref_mut(),
            );
            if look.is_some() {
                draw_crown(
                    &self.camera,
                    &stream,
                    scene,
                    gain,
                    &mut self.splash_rng,
                    out,
                    mask,
                );
            }
        }
    }
}

/// Notes what pixel `index` sees of the lamp: its share of the light where
/// the straight ray meets the room (`direct`), and the table point the
/// arm's shadow may fall on (`seen_at`, through the glass).
fn record_light(
    lamp_share: &mut [u8],
    shadow: &mut TableShadow,
    index: usize,
    seen_at: Option<([f64; 3], (f32, f32))>,
    direct: Option<([f64; 3], (f32, f32))>,
) {
    if let Some((_, (_, share))) = direct {
        lamp_share[index] = (share.clamp(0.0, 1.0) * 255.0).round() as u8;
    }
    let Some((p, (_, share))) = seen_at else {
        return;
    };
    if p[2] < 0.0 {
        shadow.add(index, p[0], p[1], share);
    }
}
