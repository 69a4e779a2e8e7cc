//! The paper's analytic model of the source can: a right circular cylinder
//! with thin walls, tilted about its lip.
//!
//! This is the controller's own model, independent of the simulator's (whose
//! outflow physics is richer), so the error between the two is real. Once the
//! can has poured, its liquid surface passes through the lip; the volume
//! still inside at a tilt `theta` is `V_stay(theta)`, and the volume poured by
//! a pour whose largest tilt was `theta` is `fill - V_stay(theta)` (the
//! paper's `V_pour`, without the in-flight offset).
//!
//! Geometry, in the can's frame (axis z up from the bottom, x towards the
//! lip): with the can tilted by `theta`, the horizontal surface through the
//! lip `(x = R, z = H)` is the plane `z = H - (R - x) tan(theta)`.
//! - While that plane meets the far wall above the bottom
//!   (`2 R tan(theta) <= H`), the liquid is a cylinder cut by a plane and
//!   `V_stay = pi R^2 (H - R tan(theta))`.
//! - Past that, the plane cuts the bottom at `x0 = R - H / tan(theta)` and
//!   the liquid is a cylindrical wedge over the bottom segment `x > x0`:
//!   `V_stay = tan(theta) [ 2/3 (R^2 - x0^2)^(3/2) - x0 A(x0) ]`, with the
//!   segment area `A(x0) = R^2 acos(x0 / R) - x0 sqrt(R^2 - x0^2)`.
//! - At 90 degrees and beyond the lip is the lowest point: nothing stays.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Cubic millimetres per millilitre.
const MM3_PER_ML: f64 = 1000.0;

/// A cylindrical source can and how full it was before the pour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CanModel {
    /// Inner radius, mm (33 mm: a standard 355 ml / 12 oz soda can).
    pub radius_mm: f64,
    /// Inner height from the bottom to the lip, mm (122 mm: same can).
    pub height_mm: f64,
    /// Liquid in the can before the pour, ml (355 ml: a full can).
    pub fill_ml: f64,
}

impl CanModel {
    /// A full 355 ml soda can, as in the paper.
    pub const SODA_355_ML: CanModel = CanModel {
        radius_mm: 33.0,
        height_mm: 122.0,
        fill_ml: 355.0,
    };

    /// Volume of the whole cylinder up to the lip, ml.
    pub fn capacity_ml(&self) -> f64 {
        PI * self.radius_mm * self.radius_mm * self.height_mm / MM3_PER_ML
    }

    /// Volume the can holds with its surface through the lip at `tilt_rad`
    /// from vertical, ml (`V_stay`; the whole cylinder at tilt <= 0).
    pub fn retained_volume_ml(&self, tilt_rad: f64) -> f64 {
        let r = self.radius_mm;
        let h = self.height_mm;
        if tilt_rad <= 0.0 {
            return self.capacity_ml();
        }
        if tilt_rad >= FRAC_PI_2 {
            return 0.0;
        }
        let k = tilt_rad.tan();
        if 2.0 * r * k <= h {
            return PI * r * r * (h - r * k) / MM3_PER_ML;
        }
        let x0 = r - h / k;
        let chord_half = (r * r - x0 * x0).max(0.0).sqrt();
        let segment_area = r * r * (x0 / r).clamp(-1.0, 1.0).acos() - x0 * chord_half;
        let wedge = k * (2.0 / 3.0 * chord_half.powi(3) - x0 * segment_area);
        wedge.max(0.0) / MM3_PER_ML
    }

    /// Volume poured by a pour whose largest tilt was `max_tilt_rad`, ml:
    /// `fill - V_stay(max tilt)`, 0 before the liquid reaches the lip.
    pub fn poured_volume_ml(&self, max_tilt_rad: f64) -> f64 {
        (self.fill_ml - self.retained_volume_ml(max_tilt_rad)).max(0.0)
    }

    /// Tilt at which the fill first reaches the lip (no flow below it), rad.
    pub fn flow_start_tilt_rad(&self) -> f64 {
        self.tilt_for_retained_ml(self.fill_ml)
    }

    /// Tilt at which the surface through the lip reaches the far edge of
    /// the bottom, rad (where `V_stay` changes form).
    pub fn bottom_reached_tilt_rad(&self) -> f64 {
        (self.height_mm / (2.0 * self.radius_mm)).atan()
    }

    /// Smallest tilt at which the can keeps no more than `volume_ml`, rad:
    /// the angle to go to for a wanted retained volume (the inverse of
    /// [`CanModel::retained_volume_ml`], by bisection, which is monotone).
    pub fn tilt_for_retained_ml(&self, volume_ml: f64) -> f64 {
        if volume_ml >= self.capacity_ml() {
            return 0.0;
        }
        if volume_ml <= 0.0 {
            return FRAC_PI_2;
        }
        let (mut lo, mut hi) = (0.0, FRAC_PI_2);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.retained_volume_ml(mid) > volume_ml {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

impl Default for CanModel {
    fn default() -> Self {
        CanModel::SODA_355_ML
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAN: CanModel = CanModel::SODA_355_ML;

    #[test]
    fn can_model_keeps_256_ml_at_55_deg_works() {
        let kept = CAN.retained_volume_ml(55f64.to_radians());
        assert!((kept - 256.0).abs() < 1.0, "{kept}");
        let poured = CAN.poured_volume_ml(55f64.to_radians());
        assert!((poured - 99.0).abs() < 1.0, "{poured}");
    }

    #[test]
    fn can_model_flow_starts_near_28_9_deg_works() {
        let start = CAN.flow_start_tilt_rad().to_degrees();
        assert!((start - 28.9).abs() < 0.1, "{start}");
        assert_eq!(CAN.poured_volume_ml(28f64.to_radians()), 0.0);
        assert!(CAN.poured_volume_ml(30f64.to_radians()) > 0.0);
    }

    #[test]
    fn can_model_plane_reaches_bottom_near_61_6_deg_works() {
        let bottom = CAN.bottom_reached_tilt_rad().to_degrees();
        assert!((bottom - 61.6).abs() < 0.1, "{bottom}");
        // Both forms agree where they meet.
        let b = CAN.bottom_reached_tilt_rad();
        let before = CAN.retained_volume_ml(b - 1e-9);
        let after = CAN.retained_volume_ml(b + 1e-9);
        assert!((before - after).abs() < 1e-4, "{before} {after}");
    }

    #[test]
    fn can_model_wedge_matches_numeric_integral_works() {
        // Midpoint rule over x of the chord length times the liquid height.
        let (r, h) = (CAN.radius_mm, CAN.height_mm);
        for deg in [62.0, 70.0, 80.0, 89.0] {
            let k = f64::to_radians(deg).tan();
            let n = 200_000;
            let dx = 2.0 * r / n as f64;
            let mut v = 0.0;
            for i in 0..n {
                let x = -r + (i as f64 + 0.5) * dx;
                let height = (h - (r - x) * k).clamp(0.0, h);
                v += 2.0 * (r * r - x * x).sqrt() * height * dx;
            }
            let closed = CAN.retained_volume_ml(f64::to_radians(deg));
            assert!(
                (closed - v / 1000.0).abs() < 0.01,
                "{deg}: {closed} vs {}",
                v / 1000.0
            );
        }
    }

    #[test]
    fn can_model_is_monotone_and_empty_at_90_deg_works() {
        let mut last = CAN.capacity_ml();
        for i in 0..=1000 {
            let v = CAN.retained_volume_ml(i as f64 * 1e-3 * FRAC_PI_2);
            assert!(v <= last + 1e-9);
            last = v;
        }
        assert_eq!(CAN.retained_volume_ml(FRAC_PI_2), 0.0);
        assert_eq!(CAN.retained_volume_ml(2.0), 0.0);
        // A thin wedge (~0.05 ml) stays just short of 90 degrees.
        assert!(CAN.retained_volume_ml(89.9f64.to_radians()) < 0.1);
        assert!((CAN.poured_volume_ml(2.0) - 355.0).abs() < 1e-9);
    }

    #[test]
    fn can_model_inverse_round_trip_works() {
        for ml in [10.0, 100.0, 256.0, 355.0] {
            let tilt = CAN.tilt_for_retained_ml(ml);
            assert!((CAN.retained_volume_ml(tilt) - ml).abs() < 1e-6);
        }
    }
}
