//! The pinhole camera: the camera file's pose (position, look-at point,
//! roll) turned into an image plane, the ray through a pixel, and the pixel
//! of a world point. The principal point is the image centre, as
//! [`ImageSpec`](crate::camera::ImageSpec) says; there is no lens
//! distortion.

use super::geometry::{cross, dot, normalize, sub};
use crate::camera::CameraConfig;

/// The camera's position and image plane in the world.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pinhole {
    /// Camera centre, world m.
    pub(super) position_m: [f64; 3],
    /// Unit vectors of the optical axis and of the image's right and down.
    pub(super) forward: [f64; 3],
    pub(super) right: [f64; 3],
    pub(super) down: [f64; 3],
    pub(super) focal_px: f64,
    /// Principal point, px.
    pub(super) cx_px: f64,
    pub(super) cy_px: f64,
    /// Image size, px.
    pub(super) width_px: usize,
    pub(super) height_px: usize,
}

impl Pinhole {
    pub(super) fn new(c: &CameraConfig) -> Pinhole {
        let forward = normalize(sub(c.pose.look_at_m, c.pose.position_m));
        let level_right = normalize(cross(forward, [0.0, 0.0, 1.0]));
        let level_down = cross(forward, level_right);
        let (sin_r, cos_r) = c.pose.roll_deg.to_radians().sin_cos();
        let right = [0, 1, 2].map(|i| cos_r * level_right[i] + sin_r * level_down[i]);
        let down = [0, 1, 2].map(|i| cos_r * level_down[i] - sin_r * level_right[i]);
        Pinhole {
            position_m: c.pose.position_m,
            forward,
            right,
            down,
            focal_px: c.image.focal_px,
            cx_px: f64::from(c.image.width) / 2.0,
            cy_px: f64::from(c.image.height) / 2.0,
            width_px: c.image.width as usize,
            height_px: c.image.height as usize,
        }
    }

    /// Unit direction of the ray through image point `(u, v)`, px.
    pub(super) fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let a = (u - self.cx_px) / self.focal_px;
        let b = (v - self.cy_px) / self.focal_px;
        normalize([
            self.forward[0] + a * self.right[0] + b * self.down[0],
            self.forward[1] + a * self.right[1] + b * self.down[1],
            self.forward[2] + a * self.right[2] + b * self.down[2],
        ])
    }

    /// Pixel of a world point, `None` behind the camera.
    pub(super) fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        let d = sub(p, self.position_m);
        let z = dot(d, self.forward);
        if z <= 1e-6 {
            return None;
        }
        Some((
            self.cx_px + self.focal_px * dot(d, self.right) / z,
            self.cy_px + self.focal_px * dot(d, self.down) / z,
        ))
    }

    /// Distance of a world point in front of the camera, along the optical
    /// axis, m.
    pub(super) fn depth_m(&self, p: [f64; 3]) -> f64 {
        dot(sub(p, self.position_m), self.forward)
    }
}
