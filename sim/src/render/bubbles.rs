//! A carbonated drink's bubbles, as the camera sees them through the
//! glass: bubbles rising from nucleation sites on the wall and the bottom
//! (and from the plunge under the stream) to the surface, and bubbles
//! stuck to the wall below the surface. The numbers are the drink file's
//! `[bubbles]` (rate per ml of liquid and second, diameter, visibility:
//! Sprite's are the most and the brightest). Drawn over the shaded
//! contents as small bright rings with a darker core (a bubble is a lens
//! that bends the light round it), under the seed.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::geometry::sub;
use super::projection::Pinhole;
use super::scene::Scene;
use crate::container::Container;

/// Mixed into the renderer's seed for the bubbles' draws.
const BUBBLE_STREAM: u64 = 0xb0bb_1e5e_ed00_0001;
/// Rising bubbles kept at most (the rate times the rise time of the
/// fullest Sprite is about 300).
const MAX_RISING: usize = 480;
/// Nucleation sites on the wall that may hold a stuck bubble.
const WALL_SITES: usize = 220;
/// Rise speed of a bubble of `REFERENCE_DIAMETER_M`, m/s (*estimate*:
/// millimetre bubbles in soda rise at 5-10 cm/s), growing with the
/// diameter.
const RISE_M_S: f64 = 0.07;
const REFERENCE_DIAMETER_M: f64 = 0.0007;
/// Bubbles the plunging stream drags under per frame, at most.
const PLUNGE_PER_FRAME: usize = 3;
/// How deep the plunge carries them, m.
const PLUNGE_DEPTH_M: f64 = 0.02;
/// Share of new bubbles that start on the wall (the rest on the bottom).
const WALL_START_SHARE: f64 = 0.6;
/// A drink at this rate and full visibility fills every wall site.
const FULL_WALL_RATE_PER_ML_S: f64 = 1.0;

#[derive(Debug, Clone, Copy)]
struct Bubble {
    p_m: [f64; 3],
    diameter_m: f64,
}

#[derive(Debug, Clone, Copy)]
struct WallSite {
    azimuth_rad: f64,
    /// Height as a share of the inner height.
    height_share: f64,
    /// A site holds a bubble when this is below the drink's wall density.
    threshold: f64,
    /// Size against the drink's diameter.
    size: f64,
}

/// The bubbles in the container, frame to frame.
pub(super) struct Bubbles {
    rising: Vec<Bubble>,
    wall: Vec<WallSite>,
    rng: Pcg64Mcg,
}

impl Bubbles {
    pub(super) fn new(seed: u64) -> Bubbles {
        let mut rng = Pcg64Mcg::seed_from_u64(seed ^ BUBBLE_STREAM);
        let wall = (0..WALL_SITES)
            .map(|_| WallSite {
                azimuth_rad: rng.gen::<f64>() * std::f64::consts::TAU,
                height_share: rng.gen::<f64>(),
                threshold: rng.gen::<f64>(),
                size: 0.6 + 1.2 * rng.gen::<f64>(),
            })
            .collect();
        Bubbles {
            rising: Vec::with_capacity(MAX_RISING),
            wall,
            rng,
        }
    }

    /// Moves the bubbles on by `dt_s` in `scene`: new ones released, the
    /// others risen, those at the surface gone. Does not allocate.
    pub(super) fn advance(&mut self, container: &Container, scene: &Scene, dt_s: f64) {
        let liquid = scene.liquid_top_m.max(0.0);
        let b = scene.bubbles;
        if b.rate_per_ml_s <= 0.0 || b.diameter_m <= 0.0 || liquid < 0.003 {
            self.rising.clear();
            return;
        }
        let rise = |d: f64| RISE_M_S * (d / REFERENCE_DIAMETER_M).sqrt();
        self.rising.retain_mut(|bubble| {
            bubble.p_m[2] += rise(bubble.diameter_m) * dt_s;
            // They grow a little as they rise (CO2 diffuses in).
            bubble.diameter_m *= 1.0 + 0.3 * dt_s;
            bubble.p_m[2] < liquid
        });
        let expected = b.rate_per_ml_s * container.volume_ml_at_height(liquid) * dt_s;
        let mut born = expected.floor() as usize;
        if self.rng.gen::<f64>() < expected.fract() {
            born += 1;
        }
        for _ in 0..born {
            if self.rising.len() >= MAX_RISING {
                break;
            }
            let z = self.rng.gen::<f64>() * liquid;
            let on_wall = self.rng.gen::<f64>() < WALL_START_SHARE;
            let r = if on_wall {
                container.radius_m_at(z) * 0.97
            } else {
                container.radius_m_at(0.0) * self.rng.gen::<f64>().sqrt() * 0.95
            };
            let z = if on_wall { z } else { 0.002 };
            let a = self.rng.gen::<f64>() * std::f64::consts::TAU;
            let d = b.diameter_m * (0.5 + self.rng.gen::<f64>());
            self.rising.push(Bubble {
                p_m: [r * a.cos(), r * a.sin(), z],
                diameter_m: d,
            });
        }
        if let Some(stream) = scene.stream {
            for _ in 0..PLUNGE_PER_FRAME {
                if self.rising.len() >= MAX_RISING {
                    break;
                }
                let spread = stream.width_m * 2.0;
                let x = stream.x_m + (self.rng.gen::<f64>() - 0.5) * spread;
                let y = stream.y_m + (self.rng.gen::<f64>() - 0.5) * spread;
                let z = liquid - self.rng.gen::<f64>() * PLUNGE_DEPTH_M.min(liquid);
                if x.hypot(y) < container.radius_m_at(z) {
                    let d = b.diameter_m * (0.5 + self.rng.gen::<f64>());
                    self.rising.push(Bubble {
                        p_m: [x, y, z],
                        diameter_m: d,
                    });
                }
            }
        }
    }

    /// Draws the bubbles into `out` at the frame's `gain`.
    pub(super) fn draw(
        &self,
        camera: &Pinhole,
        container: &Container,
        scene: &Scene,
        gain: f32,
        out: &mut [u8],
    ) {
        let b = scene.bubbles;
        if b.visibility <= 0.0 || b.diameter_m <= 0.0 {
            return;
        }
        let liquid = scene.liquid_top_m.max(0.0);
        let strength = b.visibility as f32;
        let density = (b.rate_per_ml_s / FULL_WALL_RATE_PER_ML_S * b.visibility).min(1.0);
        let h = container.inner_height_m();
        let wall = self.wall.iter().filter_map(|site| {
            let z = site.height_share * h;
            (site.threshold < density && z < liquid - 0.001).then(|| {
                let r = container.radius_m_at(z) * 0.995;
                let (s, c) = site.azimuth_rad.sin_cos();
                Bubble {
                    p_m: [r * c, r * s, z],
                    diameter_m: b.diameter_m * site.size,
                }
            })
        });
        for bubble in self.rising.iter().copied().chain(wall) {
            draw_bubble(camera, &bubble, strength, gain, out);
        }
    }
}

fn draw_bubble(camera: &Pinhole, bubble: &Bubble, strength: f32, gain: f32, out: &mut [u8]) {
    let Some((u, v)) = camera.project(bubble.p_m) else {
        return;
    };
    let d = sub(bubble.p_m, camera.position_m);
    let depth = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-3);
    // Seen behind the axis, through the liquid: fainter.
    let behind = bubble.p_m[0] * camera.position_m[0] + bubble.p_m[1] * camera.position_m[1] < 0.0;
    let strength = if behind { strength * 0.6 } else { strength };
    let radius_px = (0.5 * bubble.diameter_m * camera.focal_px / depth) as f32;
    let reach = radius_px.max(0.7) + 1.0;
    let (width, height) = (camera.width_px as i64, camera.height_px as i64);
    let (u0, u1) = (
        (u as f32 - reach).floor() as i64,
        (u as f32 + reach).ceil() as i64,
    );
    let (v0, v1) = (
        (v as f32 - reach).floor() as i64,
        (v as f32 + reach).ceil() as i64,
    );
    let white = 255.0 * gain;
    for y in v0.max(0)..v1.min(height) {
        for x in u0.max(0)..u1.min(width) {
            let dist =
                ((x as f32 + 0.5 - u as f32).powi(2) + (y as f32 + 0.5 - v as f32).powi(2)).sqrt();
            // A bright ring at the bubble's edge, a darker core; a bubble
            // under a pixel shows as a dot of its share of it.
            let (bright, dark) = if radius_px < 0.8 {
                let share = (1.0 - dist / 1.2).max(0.0) * (radius_px / 0.8).max(0.3);
                (share * 0.8, 0.0)
            } else {
                let ring = (1.0 - (dist - radius_px).abs() / 0.9).max(0.0);
                let core = if dist < radius_px - 0.6 { 0.25 } else { 0.0 };
                (ring * 0.7, core)
            };
            if bright <= 0.0 && dark <= 0.0 {
                continue;
            }
            let i = (y * width + x) as usize * 3;
            for c in 0..3 {
                let px = f32::from(out[i + c]);
                let lit = px + (white - px).max(0.0) * bright * strength;
                out[i + c] = (lit * (1.0 - dark * strength)).clamp(0.0, 255.0) as u8;
            }
        }
    }
}
