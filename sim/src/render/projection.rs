//! The camera: the camera file's pose (position, look-at point, roll)
//! turned into an image plane, and the lens as it really is (its true
//! focal length, an off-centre principal point, radial distortion
//! `x_d = x (1 + k1 r^2 + k2 r^4)`): the ray through a pixel and the pixel
//! of a world point. Perception is told only the nominal pinhole (the
//! reported focal length, the image centre).

use super::geometry::{cross, dot, normalize, sub};
use crate::camera::CameraConfig;

/// Fixed-point steps that undo the distortion of a pixel: with |k1| <= 0.3
/// and the image's normalised radius under 0.8 each step shrinks the error
/// by more than half, so 8 steps leave well under 0.01 px.
const UNDISTORT_STEPS: usize = 8;

/// The camera's position, image plane and lens in the world.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pinhole {
    /// Camera centre, world m.
    pub(super) position_m: [f64; 3],
    /// Unit vectors of the optical axis and of the image's right and down.
    pub(super) forward: [f64; 3],
    pub(super) right: [f64; 3],
    pub(super) down: [f64; 3],
    /// The lens's true focal length, px.
    pub(super) focal_px: f64,
    /// Principal point, px.
    pub(super) cx_px: f64,
    pub(super) cy_px: f64,
    /// Radial distortion coefficients of r^2 and r^4.
    k1: f64,
    k2: f64,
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
            focal_px: c.true_focal_px(),
            cx_px: f64::from(c.image.width) / 2.0 + c.lens.principal_offset_x_px.nominal,
            cy_px: f64::from(c.image.height) / 2.0 + c.lens.principal_offset_y_px.nominal,
            k1: c.lens.k1.nominal,
            k2: c.lens.k2.nominal,
            width_px: c.image.width as usize,
            height_px: c.image.height as usize,
        }
    }

    /// The radial factor `1 + k1 r^2 + k2 r^4` at squared radius `r2`.
    fn distortion(&self, r2: f64) -> f64 {
        1.0 + self.k1 * r2 + self.k2 * r2 * r2
    }

    /// Unit direction of the ray through image point `(u, v)`, px.
    pub(super) fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let (ad, bd) = (
            (u - self.cx_px) / self.focal_px,
            (v - self.cy_px) / self.focal_px,
        );
        let (mut a, mut b) = (ad, bd);
        if self.k1 != 0.0 || self.k2 != 0.0 {
            for _ in 0..UNDISTORT_STEPS {
                let factor = self.distortion(a * a + b * b);
                a = ad / factor;
                b = bd / factor;
            }
        }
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
        let (a, b) = (dot(d, self.right) / z, dot(d, self.down) / z);
        let factor = self.distortion(a * a + b * b);
        Some((
            self.cx_px + self.focal_px * a * factor,
            self.cy_px + self.focal_px * b * factor,
        ))
    }

    /// Distance of a world point in front of the camera, along the optical
    /// axis, m.
    pub(super) fn depth_m(&self, p: [f64; 3]) -> f64 {
        dot(sub(p, self.position_m), self.forward)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinhole_project_inverts_ray_under_distortion_works() {
        let base = CameraConfig::load("1").unwrap();
        for seed in [0, 3, 17, 400] {
            let camera = Pinhole::new(&base.perturbed(seed));
            for (u, v) in [(0.5, 0.5), (320.0, 240.0), (639.5, 479.5), (100.0, 400.0)] {
                let dir = camera.ray(u, v);
                let p = [0, 1, 2].map(|i| camera.position_m[i] + 0.4 * dir[i]);
                let (pu, pv) = camera.project(p).unwrap();
                assert!(
                    (pu - u).abs() < 0.01 && (pv - v).abs() < 0.01,
                    "seed {seed}: ({u}, {v}) came back as ({pu}, {pv})"
                );
            }
        }
    }

    #[test]
    fn pinhole_perturbed_lens_moves_the_image_works() {
        let base = CameraConfig::load("1").unwrap();
        let nominal = Pinhole::new(&base);
        assert_eq!((nominal.cx_px, nominal.cy_px), (320.0, 240.0));
        assert_eq!(nominal.focal_px, base.image.focal_px);
        // Some seed draws each of the lens's numbers away from nominal.
        let moved = (1..20).map(|seed| Pinhole::new(&base.perturbed(seed)));
        let (mut focal, mut centre, mut k) = (false, false, false);
        for p in moved {
            focal |= (p.focal_px - base.image.focal_px).abs() > 1.0;
            centre |= (p.cx_px - 320.0).abs() > 1.0 && (p.cy_px - 240.0).abs() > 1.0;
            k |= p.k1.abs() > 0.01;
        }
        assert!(focal && centre && k);
    }
}
