//! The camera's sensor, frame by frame: an auto-exposure that drifts by a
//! few percent (three slow sinusoids, their phases drawn under the seed),
//! the gain applied to the static image, and sensor noise.
//!
//! The noise is a fixed table drawn once and read from a random offset
//! each frame: as good as fresh noise for a camera, and far cheaper. Two
//! frames in a row never read the same offset: a real sensor's noise is
//! never the same twice, and perception takes an image repeated bit for
//! bit for a frozen camera.

use rand::Rng;
use rand_pcg::Pcg64Mcg;

use crate::camera::Light;

/// Shares of the drift's amplitude, slowest component first.
const DRIFT_WEIGHTS: [f64; 3] = [0.6, 0.3, 0.1];
/// Periods of the faster components, fractions of the slowest one (not
/// multiples of one another, so the sum does not repeat soon).
const DRIFT_PERIOD_RATIOS: [f64; 3] = [1.0, 0.37, 0.137];
/// Offsets a frame's noise may start at: the table is this much longer
/// than one frame's bytes.
pub(super) const NOISE_OFFSETS: usize = 4096;

/// The auto-exposure: a base gain and a slow drift of three seeded
/// sinusoids whose amplitudes add up to `drift`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Exposure {
    pub(super) base: f64,
    drift: f64,
    periods_s: [f64; 3],
    phases: [f64; 3],
}

impl Exposure {
    /// The camera file's exposure and drift, the drift's phases drawn from
    /// `rng`.
    pub(super) fn new(light: &Light, rng: &mut Pcg64Mcg) -> Exposure {
        let slowest = light.drift_period_s.nominal;
        Exposure {
            base: light.exposure.nominal,
            drift: light.drift.nominal,
            periods_s: DRIFT_PERIOD_RATIOS.map(|r| slowest * r),
            phases: [0; 3].map(|_| rng.gen::<f64>() * std::f64::consts::TAU),
        }
    }

    /// The gain at `time_s` of the camera's clock.
    pub(super) fn gain(&self, time_s: f64) -> f64 {
        let wobble: f64 = (0..3)
            .map(|k| {
                let angle = std::f64::consts::TAU * time_s / self.periods_s[k] + self.phases[k];
                DRIFT_WEIGHTS[k] * angle.sin()
            })
            .sum();
        self.base * (1.0 + self.drift * wobble)
    }
}

/// The offset a frame reads its noise from, `drawn` unless that is the
/// previous frame's: then the next one (the draw itself, and so the rest of
/// the seeded stream, stays as it was).
pub(super) fn noise_offset(drawn: usize, previous: Option<usize>) -> usize {
    if Some(drawn) == previous {
        (drawn + 1) % NOISE_OFFSETS
    } else {
        drawn
    }
}

/// The noise table for frames of `frame_bytes`: grey levels of standard
/// deviation `std_grey`, near Gaussian (a sum of four uniforms).
pub(super) fn noise_table(frame_bytes: usize, std_grey: f64, rng: &mut Pcg64Mcg) -> Vec<i8> {
    let std = std_grey.max(0.0);
    (0..frame_bytes + NOISE_OFFSETS)
        .map(|_| {
            let g: f64 =
                (0..4).map(|_| rng.gen::<f64>() - 0.5).sum::<f64>() * (12.0f64 / 4.0).sqrt();
            (g * std).round().clamp(-127.0, 127.0) as i8
        })
        .collect()
}

/// A gain as a signed step of 1/256 on top of 1: exact enough for a
/// sensor's gain, and byte arithmetic the compiler vectorises.
pub(super) fn gain_step(gain: f64) -> i16 {
    ((gain - 1.0) * 256.0).round().clamp(-127.0, 127.0) as i16
}

/// The gain a step stands for.
pub(super) fn step_gain(step: i16) -> f32 {
    1.0 + f32::from(step) / 256.0
}

/// `image` at gain step `step` plus `noise`, into `out` (all the same
/// length).
pub(super) fn expose(image: &[u8], noise: &[i8], step: i16, out: &mut [u8]) {
    if step == 0 {
        for ((o, &b), &e) in out.iter_mut().zip(image).zip(noise) {
            *o = b.saturating_add_signed(e);
        }
    } else {
        for ((o, &b), &e) in out.iter_mut().zip(image).zip(noise) {
            let b = i16::from(b);
            let value = b + ((b * step + 128) >> 8) + i16::from(e);
            *o = value.clamp(0, 255) as u8;
        }
    }
}
