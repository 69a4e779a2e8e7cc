//! What moves on the liquid's top from frame to frame: the ripple the
//! stream raises where it lands (rings running out from the landing point,
//! dying away after the stream stops), the lamp's glint and the arm's
//! mirror image on it, and the foam's texture and uneven top. The cavity's
//! shading ([`super::contents::Cavity::shade`]) asks this for each ray that
//! crosses the surface or the foam.
//!
//! The levels stay the physics' own: the ripple's heights average out to
//! the flat surface over its rings, and the foam's top varies about the
//! foam top the physics gives.

use super::arm::ArmLayer;
use super::scene::Scene;

/// Ripple amplitude per metre of jet diameter at the landing point
/// (*estimate*: a 4-6 mm jet landing at 1-1.5 m/s raises rings of half a
/// millimetre or so).
const RIPPLE_PER_JET_WIDTH: f64 = 0.12;
/// Largest ripple amplitude, m.
const RIPPLE_MAX_M: f64 = 0.0007;
/// Rings die away over this distance from the landing point, m.
const RIPPLE_REACH_M: f64 = 0.03;
/// Ring spacing (the wavelength of capillary-gravity waves of a few
/// centimetres a second), m.
const RIPPLE_WAVELENGTH_M: f64 = 0.008;
/// Speed the rings run out at, m/s.
const RIPPLE_SPEED_M_S: f64 = 0.25;
/// The rings calm with this time constant once the stream stops, s.
const RIPPLE_CALM_S: f64 = 0.8;
/// Samples of the ripple's radial profile per frame, and their reach, m.
const RIPPLE_SAMPLES: usize = 128;
const RIPPLE_TABLE_M: f64 = 0.12;
/// How far the ripple's slope moves the mirror image, px per rad.
pub(super) const MIRROR_PX_PER_SLOPE: f32 = 60.0;
/// How much a surface slope (rad) brightens or darkens the sheen.
const SHEEN_PER_SLOPE: f32 = 8.0;
/// The foam's top varies by this share of the foam's thickness, at most
/// `FOAM_TOP_MAX_M`.
const FOAM_TOP_SHARE: f32 = 0.15;
const FOAM_TOP_MAX_M: f32 = 0.002;
/// The foam's texture: its brightness varies by this much across its cells.
const FOAM_GRAIN_CONTRAST: f32 = 0.18;

/// The surface's motion, kept from frame to frame.
pub(super) struct SurfaceMotion {
    landing_m: [f32; 2],
    amplitude_m: f64,
    time_s: f64,
    /// Height and slope against distance from the landing point, this frame.
    height_m: [f32; RIPPLE_SAMPLES],
    slope: [f32; RIPPLE_SAMPLES],
}

/// What a frame's surface shows, for the cavity's shading.
pub(super) struct SurfaceLook<'a> {
    pub(super) motion: &'a SurfaceMotion,
    /// Unit direction to the lamp from the surface, and the glint's peak,
    /// grey levels at unit gain (0 with the lamp dimmed to nothing).
    pub(super) to_lamp: [f32; 3],
    pub(super) glint_grey: f32,
    /// The arm's mirror image in the surface, when it is in view.
    pub(super) mirror: Option<&'a ArmLayer>,
}

impl SurfaceMotion {
    pub(super) fn new() -> SurfaceMotion {
        SurfaceMotion {
            landing_m: [0.0; 2],
            amplitude_m: 0.0,
            time_s: 0.0,
            height_m: [0.0; RIPPLE_SAMPLES],
            slope: [0.0; RIPPLE_SAMPLES],
        }
    }

    /// Moves the ripple on to `time_s` for `scene`'s stream.
    pub(super) fn advance(&mut self, scene: &Scene, time_s: f64) {
        let dt = (time_s - self.time_s).clamp(0.0, 1.0);
        self.time_s = time_s;
        match scene.stream {
            Some(stream) => {
                self.landing_m = [stream.x_m as f32, stream.y_m as f32];
                self.amplitude_m = (stream.width_m * RIPPLE_PER_JET_WIDTH).min(RIPPLE_MAX_M);
            }
            None => self.amplitude_m *= (-dt / RIPPLE_CALM_S).exp(),
        }
        let k = std::f64::consts::TAU / RIPPLE_WAVELENGTH_M;
        for i in 0..RIPPLE_SAMPLES {
            let r = i as f64 / (RIPPLE_SAMPLES - 1) as f64 * RIPPLE_TABLE_M;
            let envelope = self.amplitude_m * (-r / RIPPLE_REACH_M).exp();
            let phase = k * (r - RIPPLE_SPEED_M_S * time_s);
            self.height_m[i] = (envelope * phase.sin()) as f32;
            self.slope[i] = (envelope * k * phase.cos()) as f32;
        }
    }

    /// Whether the surface is still enough to skip the ripple.
    pub(super) fn calm(&self) -> bool {
        self.amplitude_m < 1e-6
    }

    /// Height and slope of the surface at `(x, y)`, m and rad.
    #[inline]
    pub(super) fn at(&self, x: f32, y: f32) -> (f32, f32) {
        let (dx, dy) = (x - self.landing_m[0], y - self.landing_m[1]);
        let r = (dx * dx + dy * dy).sqrt();
        let i = (r / RIPPLE_TABLE_M as f32 * (RIPPLE_SAMPLES - 1) as f32) as usize;
        if i >= RIPPLE_SAMPLES {
            return (0.0, 0.0);
        }
        (self.height_m[i], self.slope[i])
    }
}

/// The sheen's factor for a surface sloped by `slope` rad.
#[inline]
pub(super) fn sheen_factor(slope: f32) -> f32 {
    (1.0 + SHEEN_PER_SLOPE * slope).clamp(0.2, 3.0)
}

/// The lamp's glint where a ray mirrored by the surface runs along `r`.
#[inline]
pub(super) fn glint(r: [f32; 3], look: &SurfaceLook) -> f32 {
    let c = (r[0] * look.to_lamp[0] + r[1] * look.to_lamp[1] + r[2] * look.to_lamp[2]).max(0.0);
    // c^256: a small lamp's sharp image.
    let mut g = c;
    for _ in 0..8 {
        g *= g;
    }
    g * look.glint_grey
}

/// The foam's top for a ray, m: the physics' foam top `foam_m` moved by the
/// ray's `top_jitter` (-1 to 1) within the foam's thickness over
/// `liquid_m`.
#[inline]
pub(super) fn foam_top_m(foam_m: f32, liquid_m: f32, top_jitter: f32) -> f32 {
    let spread = (FOAM_TOP_SHARE * (foam_m - liquid_m)).min(FOAM_TOP_MAX_M);
    (foam_m + spread * top_jitter).max(liquid_m)
}

/// The foam's brightness factor for a ray's `grain` (0 to 1).
#[inline]
pub(super) fn foam_grain_factor(grain: f32) -> f32 {
    1.0 + FOAM_GRAIN_CONTRAST * (grain - 0.5) * 2.0
}

/// Smooth noise in [0, 1] on a unit lattice.
pub(super) fn value_noise(x: f64, y: f64) -> f64 {
    super::background::value_noise(x, y)
}
