//! The geometry every ray needs: 3-vectors as `[f64; 3]` (world frame, m),
//! and rays against a vertical cylinder about the container's axis (the
//! world's z axis), which the walls, the cavity and their bounds are made
//! of.

pub(super) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(super) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(super) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt().max(1e-12);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// The point `t` along the ray from `p` in direction `d`.
pub(super) fn along(p: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]
}

/// Where a ray meets the vertical cylinder of radius `r` about the z axis:
/// the two crossings `t0 <= t1`, or `None` when it passes outside.
pub(super) fn cylinder_hits(o: [f64; 3], d: [f64; 3], r: f64) -> Option<(f64, f64)> {
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (o[0] * d[0] + o[1] * d[1]);
    let c = o[0] * o[0] + o[1] * o[1] - r * r;
    let disc = b * b - 4.0 * a * c;
    if a < 1e-12 || disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / (2.0 * a), (-b + s) / (2.0 * a)))
}

/// Outward horizontal normal of a vertical cylinder at `p`.
pub(super) fn radial(p: [f64; 3]) -> [f64; 3] {
    let r = p[0].hypot(p[1]).max(1e-12);
    [p[0] / r, p[1] / r, 0.0]
}
