//! The crown where the stream lands: a ring of liquid thrown up round the
//! jet's landing point, its spikes and their droplets rising and falling
//! from frame to frame, in the liquid's colour whitened by the air it
//! carries, drawn in front of the contents with the stream.

use rand::Rng;
use rand_pcg::Pcg64Mcg;

use super::projection::Pinhole;
use super::scene::{Scene, Stream};
use super::truth::Seen;

/// Spikes round the crown.
const SPIKES: usize = 14;
/// Crown radius over the jet's diameter, plus a base, m (*estimate*: a
/// crown two to three jet widths across).
const RADIUS_PER_JET_WIDTH: f64 = 1.3;
const RADIUS_BASE_M: f64 = 0.002;
/// Spike height per metre per second of impact speed, m, and at most
/// (*estimate*: a few millimetres at 1-1.5 m/s).
const HEIGHT_PER_M_S: f64 = 0.003;
const HEIGHT_MAX_M: f64 = 0.006;
/// How opaque a spike is, and how much air whitens it.
const SPIKE_ALPHA: f32 = 0.55;
const WHITENING: f32 = 0.45;

/// Draws the crown of `stream` landing on `scene`'s top into `out` at
/// the frame's `gain`, its spikes drawn from `rng`, and marks it in `mask`
/// as the stream's.
pub(super) fn draw_crown(
    camera: &Pinhole,
    stream: &Stream,
    scene: &Scene,
    gain: f32,
    rng: &mut Pcg64Mcg,
    out: &mut [u8],
    mut mask: Option<&mut [u8]>,
) {
    let fall = (stream.top_z_m - stream.bottom_z_m).max(0.0);
    let speed = (2.0 * 9.81 * fall).sqrt();
    let radius = RADIUS_BASE_M + RADIUS_PER_JET_WIDTH * stream.width_m;
    let top = (HEIGHT_PER_M_S * speed).min(HEIGHT_MAX_M);
    let z = stream.bottom_z_m;
    let rgb = scene
        .liquid_rgb
        .map(|c| (f32::from(c) * (1.0 - WHITENING) + 255.0 * WHITENING) * gain);
    let (width, height) = (camera.width_px as i64, camera.height_px as i64);
    let turn = rng.gen::<f64>() * std::f64::consts::TAU;
    for k in 0..SPIKES {
        let a = turn + k as f64 / SPIKES as f64 * std::f64::consts::TAU;
        let (x, y) = (stream.x_m + radius * a.cos(), stream.y_m + radius * a.sin());
        let h = top * (0.3 + 0.7 * rng.gen::<f64>());
        let (Some((u0, v0)), Some((u1, v1))) =
            (camera.project([x, y, z]), camera.project([x, y, z + h]))
        else {
            continue;
        };
        let steps = ((v0 - v1).abs().ceil() as usize).max(1);
        for s in 0..=steps {
            let f = s as f64 / steps as f64;
            let (u, v) = (u0 + f * (u1 - u0), v0 + f * (v1 - v0));
            // Thinner toward the tip, a droplet at it.
            let half_px = if s == steps { 1.2 } else { 0.9 - 0.4 * f };
            let (x0, x1) = ((u - half_px).floor() as i64, (u + half_px).ceil() as i64);
            let row = v.floor() as i64;
            if row < 0 || row >= height {
                continue;
            }
            for col in x0.max(0)..x1.min(width) {
                let cover = (half_px + 0.5 - (col as f64 + 0.5 - u).abs()).clamp(0.0, 1.0) as f32;
                let a = SPIKE_ALPHA * cover;
                let i = (row * width + col) as usize;
                for c in 0..3 {
                    let px = f32::from(out[i * 3 + c]);
                    out[i * 3 + c] = (px * (1.0 - a) + rgb[c] * a).clamp(0.0, 255.0) as u8;
                }
                if a > 0.25 {
                    if let Some(mask) = mask.as_deref_mut() {
                        mask[i] = Seen::Stream as u8;
                    }
                }
            }
        }
    }
}
