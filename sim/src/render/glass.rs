//! The container's walls as the camera sees them: clear glass that darkens
//! at grazing angles and bends the background behind it by Snell's law at
//! each of its four surfaces, or an opaque body shaded as a lit cylinder.
//!
//! The walls are the [`Container`]'s own: its inner profile
//! ([`Container::radius_m_at`]) plus its wall thickness.

use super::geometry::{along, cylinder_hits, dot, normalize, radial};
use crate::container::Container;

/// Refractive index of the container (clear polystyrene or PET, 1.49-1.59;
/// soda-lime glass 1.52).
const GLASS_REFRACTIVE_INDEX: f64 = 1.52;

/// What the container does to a ray.
pub(super) enum Glass {
    /// The ray misses it.
    Miss,
    /// An opaque body of this colour.
    Opaque([f32; 3]),
    /// Clear glass letting this share of the light through.
    Clear(f32),
}

/// Glass walls: dark at grazing angles (Fresnel reflection sends the
/// background away), a faint loss elsewhere. An opaque body hides the
/// background outright.
pub(super) fn glass_view(container: &Container, o: [f64; 3], d: [f64; 3]) -> Glass {
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return Glass::Miss;
    }
    // Closest approach of the ray to the axis.
    let t = -(o[0] * d[0] + o[1] * d[1]) / a;
    let z = o[2] + t * d[2];
    let h = container.inner_height_m();
    if !(0.0..=h).contains(&z) {
        return Glass::Miss;
    }
    let rho = ((o[0] + t * d[0]).powi(2) + (o[1] + t * d[1]).powi(2)).sqrt();
    let r_out = container.radius_m_at(z.max(0.0)) + container.wall_thickness_m();
    let e = rho / r_out;
    if e >= 1.0 {
        return Glass::Miss;
    }
    if !container.transparent() {
        // Lit from the left: a cylinder's shading across its width.
        let across = (o[0] + t * d[0]) / r_out;
        let shade = (0.75 + 0.25 * (1.0 - (across + 0.3).powi(2)).max(0.0)) as f32;
        return Glass::Opaque(container.tint_rgb().map(|c| f32::from(c) * shade));
    }
    let grazing = ((e - 0.86) / 0.14).clamp(0.0, 1.0).powi(3);
    Glass::Clear((0.93 - 0.55 * grazing) as f32)
}

/// The ray after it has crossed the glass walls (the front wall outside
/// in, the empty cavity, the back wall inside out), each interface by
/// Snell's law, so that the background behind a wall is seen shifted a
/// little. Walls are taken as cylinders of the radius at the ray's closest
/// approach to the axis; an interface above the rim or below the bottom is
/// open air. `None` when the ray misses the glass or is totally reflected.
pub(super) fn through_shell(
    container: &Container,
    o: [f64; 3],
    d: [f64; 3],
) -> Option<([f64; 3], [f64; 3])> {
    const EPS: f64 = 1e-9;
    let n_glass = GLASS_REFRACTIVE_INDEX;
    let h = container.inner_height_m();
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return None;
    }
    let t_c = -(o[0] * d[0] + o[1] * d[1]) / a;
    let r_in = container.radius_m_at((o[2] + t_c * d[2]).clamp(0.0, h));
    let r_out = r_in + container.wall_thickness_m();
    let walled = |p: [f64; 3]| (0.0..=h).contains(&p[2]);
    let (mut p, mut d) = (o, d);
    let (t0, _) = cylinder_hits(p, d, r_out)?;
    if t0 <= EPS {
        return None;
    }
    let q = along(p, d, t0);
    if walled(q) {
        // Into the front wall.
        d = refract(d, radial(q), 1.0, n_glass)?;
        p = q;
        match cylinder_hits(p, d, r_in).filter(|&(t, _)| t > EPS) {
            Some((t, _)) => {
                // Out of the front wall into the cavity.
                let q = along(p, d, t);
                d = refract(d, radial(q), n_glass, 1.0)?;
                p = q;
            }
            None => {
                // A chord through the glass alone: out through the outside.
                let (_, t) = cylinder_hits(p, d, r_out)?;
                let q = along(p, d, t);
                let n = radial(q).map(|c| -c);
                return Some((q, refract(d, n, n_glass, 1.0)?));
            }
        }
    }
    // Across the cavity (or over the rim) to the back wall.
    if let Some((_, t)) = cylinder_hits(p, d, r_in).filter(|&(_, t)| t > EPS) {
        let q = along(p, d, t);
        if walled(q) {
            d = refract(d, radial(q).map(|c| -c), 1.0, n_glass)?;
            p = q;
            let (_, t) = cylinder_hits(p, d, r_out)?;
            let q = along(p, d, t);
            d = refract(d, radial(q).map(|c| -c), n_glass, 1.0)?;
            p = q;
        }
    }
    Some((p, d))
}

/// Refraction of unit direction `d` at a surface whose unit normal `n`
/// faces the incoming ray, from index `n1` into `n2`; `None` on total
/// internal reflection.
fn refract(d: [f64; 3], n: [f64; 3], n1: f64, n2: f64) -> Option<[f64; 3]> {
    let eta = n1 / n2;
    let cos_i = -dot(n, d);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    if k < 0.0 {
        return None;
    }
    let f = eta * cos_i - k.sqrt();
    Some(normalize([0, 1, 2].map(|i| eta * d[i] + f * n[i])))
}
