//! Where a continuous function changes sign, by bisection: the geometry's
//! inverse maps (pitch from ellipses, height from a row) have no closed form.

/// Halvings: past f32 precision for the spans used here.
const HALVINGS: usize = 40;

/// A root of `f` between `lo` and `hi`, where `f(lo)` and `f(hi)` differ in
/// sign (otherwise the end nearer a root of the same sign is approached).
pub(crate) fn sign_change(f: impl Fn(f32) -> f32, mut lo: f32, mut hi: f32) -> f32 {
    let lo_sign = f(lo).signum();
    for _ in 0..HALVINGS {
        let mid = 0.5 * (lo + hi);
        if f(mid).signum() == lo_sign {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_change_finds_root_works() {
        let x = sign_change(|x| x * x - 2.0, 0.0, 3.0);
        assert!((x - std::f32::consts::SQRT_2).abs() < 1e-5, "{x}");
        let y = sign_change(|y| 1.0 - y, 0.0, 4.0);
        assert!((y - 1.0).abs() < 1e-5, "{y}");
    }
}
