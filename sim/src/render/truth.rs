//! Ground truth for tests and benches, never for perception: what each
//! pixel of a frame shows ([`Seen`], one mask byte per pixel), and where
//! the physics puts the liquid and the foam, as fractions of the
//! container's height and in the image ([`FrameTruth`]).

use super::projection::Pinhole;
use super::scene::Scene;
use crate::container::Container;

/// What a pixel of a frame shows, as
/// [`Renderer::render_with_mask`](super::Renderer::render_with_mask) gives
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
    /// The falling stream (and its crown where it lands), in front of
    /// everything.
    Stream = 4,
    /// The can, the gripper or the forearm.
    Arm = 5,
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
            Seen::Arm,
        ]
        .into_iter()
        .find(|s| *s as u8 == b)
    }
}

/// Where the physics puts the contents, as fractions and in the image.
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

/// Where `scene` puts the liquid and the foam in `container`, seen by
/// `camera`.
pub(super) fn frame_truth(camera: &Pinhole, container: &Container, scene: &Scene) -> FrameTruth {
    let h = container.inner_height_m();
    let liquid = scene.liquid_top_m.clamp(0.0, h);
    let foam = scene.foam_top_m.clamp(liquid, h);
    // The vertical plane through the camera and the axis meets a
    // horizontal circle at its nearest and farthest points.
    let (dx, dy) = (-camera.position_m[0], -camera.position_m[1]);
    let n = dx.hypot(dy).max(1e-9);
    let (hx, hy) = (dx / n, dy / n);
    let points = |z: f64| {
        let r = container.radius_m_at(z);
        let nowhere = (f64::NAN, f64::NAN);
        let back = camera.project([r * hx, r * hy, z]).unwrap_or(nowhere);
        let front = camera.project([-r * hx, -r * hy, z]).unwrap_or(nowhere);
        (back, front)
    };
    let (liquid_back_px, liquid_front_px) = points(liquid);
    let (foam_back_px, foam_front_px) = points(foam);
    FrameTruth {
        liquid_level: liquid / h,
        foam_top_level: foam / h,
        liquid_back_px,
        liquid_front_px,
        foam_back_px,
        foam_front_px,
    }
}
