//! The thin lines on the container: the highlight the rim catches along
//! its whole round, the darker ring of the base's edge (seen only through
//! glass), and a measuring cup's printed graduations. Each is a horizontal
//! circle or arc, projected and antialiased.
//!
//! The circles' far halves lie behind the contents and their near halves
//! in front of them, so they are drawn into two layers of premultiplied
//! colour and coverage, which the renderer lays under and over the cavity.

use super::projection::Pinhole;
use super::scene::ContainerLook;
use super::truth::Seen;

/// Ink of a measuring cup's printed graduations, RGB (*estimate*: a red
/// scale, as on the common glass jugs).
const GRADUATION_RGB: [f32; 3] = [150.0, 40.0, 35.0];

/// The lines behind and in front of the contents, per pixel: premultiplied
/// colour and coverage.
pub(super) struct LineLayers {
    pub(super) far: Vec<[f32; 4]>,
    pub(super) near: Vec<[f32; 4]>,
}

/// `layer` laid over `px`.
pub(super) fn over(layer: [f32; 4], px: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|c| layer[c] + px[c] * (1.0 - layer[3]))
}

/// Draws the rim, the base and the graduations of `look`, and marks in
/// `seen` the pixels they cover as the container's.
pub(super) fn draw_lines(camera: &Pinhole, look: &ContainerLook, seen: &mut [u8]) -> LineLayers {
    let container = look.container();
    let layer_len = camera.width_px * camera.height_px;
    let mut near = vec![[0.0f32; 4]; layer_len];
    let mut far = vec![[0.0f32; 4]; layer_len];
    // The rim catches the light along its whole round; the base's edge is
    // a darker line, seen only through glass (an opaque body hides its
    // inside). Peak coverage of each line.
    let lines = [
        (container.inner_height_m(), [255.0, 255.0, 255.0], 0.75),
        (0.0, [60.0, 60.0, 60.0], 0.6),
    ];
    let drawn = if container.transparent() { 2 } else { 1 };
    // A pixel's coverage by one line is its largest from any point of the
    // line (the points overlap).
    let mut coverage = vec![[0.0f32; 2]; layer_len];
    for (z_m, rgb, strength) in lines.into_iter().take(drawn) {
        let circle = Circle {
            z_m,
            radius_m: container.radius_m_at(z_m) + container.wall_thickness_m() * 0.5,
            azimuth_rad: 0.0..std::f64::consts::TAU,
            strength,
        };
        coverage.fill([0.0; 2]);
        draw_circle(camera, &circle, |index, a, in_front| {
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
                seen[index] = Seen::Container as u8;
            }
        }
    }
    // The graduation marks, printed on the outside, starting at the
    // container's azimuth from the camera (a perturbation turns the cup):
    // short arcs, every other one longer, in front of everything.
    let toward =
        camera.position_m[1].atan2(camera.position_m[0]) + container.graduation_azimuth_rad();
    for (k, &z_m) in look.graduations_z_m().iter().enumerate() {
        let length_rad = if k % 2 == 1 { 0.40 } else { 0.25 };
        let mark = Circle {
            z_m,
            radius_m: container.radius_m_at(z_m) + container.wall_thickness_m(),
            azimuth_rad: toward..toward + length_rad,
            strength: 0.8,
        };
        draw_circle(camera, &mark, |index, a, _| {
            let px = &mut near[index];
            for c in 0..3 {
                px[c] = GRADUATION_RGB[c] * a + px[c] * (1.0 - a);
            }
            px[3] = a + px[3] * (1.0 - a);
            if a > 0.15 {
                seen[index] = Seen::Container as u8;
            }
        });
    }
    LineLayers { far, near }
}

/// A horizontal circle of the container drawn as a line: its height,
/// radius, extent and strength.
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
fn draw_circle(camera: &Pinhole, circle: &Circle, mut paint: impl FnMut(usize, f32, bool)) {
    let (width, height) = (camera.width_px, camera.height_px);
    let r = circle.radius_m;
    let span = circle.azimuth_rad.end - circle.azimuth_rad.start;
    // About as dense as 2048 points on the whole round.
    let points = ((2048.0 * span / std::f64::consts::TAU).ceil() as usize).max(2);
    for k in 0..points {
        let phi = circle.azimuth_rad.start + k as f64 / points as f64 * span;
        let (x, y) = (r * phi.cos(), r * phi.sin());
        let in_front = x * camera.position_m[0] + y * camera.position_m[1] > 0.0;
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
