//! The falling stream, drawn over a finished frame: a jet that narrows as
//! it speeds up, motion-blurred by the exposure (soft edges, and its
//! ripples smeared into streaks along its fall), with a highlight on its
//! lit side, in front of the container.
//!
//! Where the stream falls is the physics' ([`crate::stream`]); this is how
//! it looks.

use super::projection::Pinhole;
use super::scene::{Scene, Stream};
use super::truth::Seen;

/// Speed of the jet where it leaves the lip, m/s (*estimate*: the head over
/// a can's lip is a few mm to a few cm).
const STREAM_EXIT_SPEED_M_S: f64 = 0.4;
/// Exposure time of one frame, s (*estimate*: auto-exposure indoors runs
/// near half the frame period); the stream's streaks are this long.
const EXPOSURE_TIME_S: f64 = 0.008;
const G_M_S2: f64 = 9.81;

/// Draws `stream` into `out` at the frame's `gain`, the streaks at phases
/// `streaks` (drawn per frame), and marks it in `mask`.
pub(super) fn draw_stream(
    camera: &Pinhole,
    stream: &Stream,
    scene: &Scene,
    gain: f32,
    streaks: [f32; 3],
    out: &mut [u8],
    mut mask: Option<&mut [u8]>,
) {
    let (width, height) = (camera.width_px, camera.height_px);
    let top = [stream.x_m, stream.y_m, stream.top_z_m];
    let bottom = [stream.x_m, stream.y_m, stream.bottom_z_m];
    let (Some((u0, v0)), Some((u1, v1))) = (camera.project(top), camera.project(bottom)) else {
        return;
    };
    let depth = camera.depth_m(bottom).max(1e-3);
    let px_per_m = camera.focal_px / depth;
    let alpha = (1.0 - scene.translucency * 0.6).clamp(0.3, 0.95) as f32;
    let rgb = scene.liquid_rgb.map(|c| f32::from(c) * gain);
    let fall_m = (stream.top_z_m - stream.bottom_z_m).max(0.0);
    // Ripples shorter than the smear of one exposure wash out.
    let smear_px = (2.0 * G_M_S2 * fall_m).sqrt() * EXPOSURE_TIME_S * px_per_m;
    let ripple = (0.12 / (1.0 + smear_px as f32 / 6.0)).min(0.12);
    let v_start = v0.min(v1).max(0.0) as usize;
    let v_end = v0.max(v1).min(height as f64 - 1.0);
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
        let u_end = ((uc + half_px + soft_px + 1.0) as usize).min(width - 1);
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
            let i = (v * width + u) * 3;
            for c in 0..3 {
                let lit = rgb[c] + (255.0 * gain - rgb[c]).max(0.0) * highlight;
                let value = f32::from(out[i + c]) * (1.0 - a) + lit * a;
                out[i + c] = value.clamp(0.0, 255.0) as u8;
            }
            if a > 0.25 {
                if let Some(mask) = mask.as_deref_mut() {
                    mask[v * width + u] = Seen::Stream as u8;
                }
            }
        }
    }
}
