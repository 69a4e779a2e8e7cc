//! The source can: its geometry presets, the liquid a tilted can keeps, the
//! height of the free surface for a given volume, and the outflow law.
//!
//! Can frame: z along the axis from the inner bottom, x toward the pour lip.
//! At tilt `theta` (from vertical, toward +x) a point's world height relative
//! to the can's bottom centre is `-x sin(theta) + z cos(theta)`. Every formula
//! here is written in that form (never with `tan(theta)` alone), so it holds
//! past 90 degrees and at exactly 90.
//!
//! The volume under a horizontal surface is a closed form (circular-segment
//! integrals), with two formulations chosen by the angle so that neither
//! divides by a small `cos` or `sin`; the surface for a volume is found by a
//! safeguarded Newton iteration from the previous solution, whose derivative
//! is the area of the free surface. No allocation anywhere.

use std::f64::consts::PI;

/// Gravity, m/s^2.
pub const G_M_S2: f64 = 9.81;

/// m^3 per ml.
pub const M3_PER_ML: f64 = 1e-6;

/// The opening of a can with a lid: where the liquid leaves.
///
/// Modelled as a rectangle in the lid plane (`z = height_m`), reaching from the
/// lip point (`x = centre_from_axis_m`, the point farthest from the axis,
/// lowest when tilted) a length `length_m` toward the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mouth {
    /// Open area, m^2.
    pub area_m2: f64,
    /// Distance of the lip point from the can's axis, toward +x, m.
    pub centre_from_axis_m: f64,
    /// Height of the lip in the can frame, m.
    pub height_m: f64,
    /// Radial extent of the opening from the lip toward the axis, m.
    pub length_m: f64,
    /// Discharge coefficient of the orifice law.
    pub discharge_coefficient: f64,
    /// Largest flow the single opening lets through while air has to enter
    /// by the same hole (glugging), ml/s.
    pub glug_cap_ml_s: f64,
    /// How far the lid sits below the top of the can's rim (for drawing), m.
    pub lid_recess_m: f64,
}

/// A source can: an upright cylinder of liquid with either a mouth in its lid
/// or (plain cylinder, a glass) an open top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanGeometry {
    /// Inner radius, m.
    pub radius_m: f64,
    /// Inner height (bottom to lid, or to the rim of an open top), m.
    pub height_m: f64,
    /// Liquid in the can at the start, ml.
    pub fill_ml: f64,
    /// The opening; `None` is an open top whose lip is the rim at x = R, z = H.
    pub mouth: Option<Mouth>,
    /// Weir coefficient of an open top (`None` mouth): the discharge
    /// coefficient of a sharp-crested weir.
    pub weir_coefficient: f64,
    /// Outflow at which half of the stream clings to the outside of the can
    /// and runs down it instead of falling free, ml/s.
    pub cling_flow_ml_s: f64,
}

impl Default for CanGeometry {
    fn default() -> Self {
        CanGeometry::soda_can()
    }
}

/// Gauss-Legendre nodes and weights on [0, 1] (8 points), for the weir
/// integral along a rim.
const GAUSS8_X: [f64; 8] = [
    0.019_855_071_751_231_856,
    0.101_666_761_293_186_63,
    0.237_233_795_041_835_5,
    0.408_282_678_752_175_1,
    0.591_717_321_247_825,
    0.762_766_204_958_164_5,
    0.898_333_238_706_813_4,
    0.980_144_928_248_768_2,
];
const GAUSS8_W: [f64; 8] = [
    0.050_614_268_145_188_13,
    0.111_190_517_226_687_24,
    0.156_853_322_938_943_64,
    0.181_341_891_689_181,
    0.181_341_891_689_181,
    0.156_853_322_938_943_64,
    0.111_190_517_226_687_24,
    0.050_614_268_145_188_13,
];

impl CanGeometry {
    /// The paper's model can: a right circular cylinder, R 33 mm, H 122 mm,
    /// 355 ml, open top. Its lip is the rim at x = R, z = H; liquid leaves
    /// over the rim by the weir law with the sharp-crested coefficient 0.62
    /// (textbook value for a thin edge).
    pub fn plain_cylinder() -> CanGeometry {
        CanGeometry {
            radius_m: 0.033,
            height_m: 0.122,
            fill_ml: 355.0,
            mouth: None,
            weir_coefficient: 0.62,
            cling_flow_ml_s: 2.0,
        }
    }

    /// A 355 ml soda can. The body is modelled as a cylinder of R 33 mm up to
    /// the lid, 118 mm (the lid sits about 4 mm below the 122 mm rim: the
    /// neck and the seam are folded into that height, which gives the
    /// can about 400 ml of room, 355 ml of drink and the head space). The
    /// keyhole mouth is about 3 cm^2 (20 mm long, 15 mm wide), its lip 27 mm
    /// from the axis. Orifice law with C_d 0.6 (sharp orifice) and a glugging
    /// cap of 50 ml/s (*estimate*: an inverted can empties in 5-10 s). Flow
    /// starts at about 28 degrees when full.
    pub fn soda_can() -> CanGeometry {
        CanGeometry {
            radius_m: 0.033,
            height_m: 0.118,
            fill_ml: 355.0,
            mouth: Some(Mouth {
                area_m2: 3.0e-4,
                centre_from_axis_m: 0.027,
                height_m: 0.118,
                length_m: 0.020,
                discharge_coefficient: 0.6,
                glug_cap_ml_s: 50.0,
                lid_recess_m: 0.004,
            }),
            weir_coefficient: 0.62,
            cling_flow_ml_s: 2.0,
        }
    }

    /// Inner volume, ml.
    pub fn capacity_ml(&self) -> f64 {
        PI * self.radius_m * self.radius_m * self.height_m / M3_PER_ML
    }

    /// The lip point in the can frame, (x, z), m.
    pub fn lip_can_m(&self) -> (f64, f64) {
        match self.mouth {
            Some(m) => (m.centre_from_axis_m, m.height_m),
            None => (self.radius_m, self.height_m),
        }
    }

    /// World height of the lip above the can's bottom centre at `tilt_rad`, m.
    pub fn lip_height_m(&self, tilt_rad: f64) -> f64 {
        let (x, z) = self.lip_can_m();
        -x * tilt_rad.sin() + z * tilt_rad.cos()
    }

    /// Lowest and highest world height of any point of the inner cylinder,
    /// relative to the bottom centre, m. Every surface height lies between.
    pub fn height_range_m(&self, tilt_rad: f64) -> (f64, f64) {
        let rs = self.radius_m * tilt_rad.sin().abs();
        let hc = self.height_m * tilt_rad.cos();
        (hc.min(0.0) - rs, hc.max(0.0) + rs)
    }

    /// Volume of liquid below a horizontal surface at world height
    /// `surface_m` (relative to the bottom centre) at `tilt_rad`, m^3: the
    /// inner cylinder's part with `-x sin + z cos <= surface`.
    pub fn volume_below_m3(&self, surface_m: f64, tilt_rad: f64) -> f64 {
        // Rounding can leave a few 1e-20 m^3 outside [0, full].
        let full = PI * self.radius_m * self.radius_m * self.height_m;
        self.volume_and_area(surface_m, tilt_rad).0.clamp(0.0, full)
    }

    /// Area of the free surface at world height `surface_m`, m^2: the
    /// derivative of [`CanGeometry::volume_below_m3`] in the height.
    pub fn surface_area_m2(&self, surface_m: f64, tilt_rad: f64) -> f64 {
        self.volume_and_area(surface_m, tilt_rad).1
    }

    /// Volume kept at `tilt_rad`: the liquid below the horizontal surface
    /// through the lip, over the full disk, clamped to [0, H], ml.
    pub fn retained_ml(&self, tilt_rad: f64) -> f64 {
        self.volume_below_m3(self.lip_height_m(tilt_rad), tilt_rad) / M3_PER_ML
    }

    /// World height of the surface that holds `volume_m3` at `tilt_rad`,
    /// relative to the bottom centre, m. Newton from `guess_m` (the previous
    /// solution), falling back to bisection inside the height range; an
    /// empty can gives the lowest point, a full one the highest.
    pub fn surface_for_volume_m(&self, volume_m3: f64, tilt_rad: f64, guess_m: f64) -> f64 {
        let (mut lo, mut hi) = self.height_range_m(tilt_rad);
        if volume_m3 <= 0.0 {
            return lo;
        }
        let full_m3 = PI * self.radius_m * self.radius_m * self.height_m;
        if volume_m3 >= full_m3 {
            return hi;
        }
        // 1e-7 ml: far below anything measured, reached in 2-3 steps.
        const TOL_M3: f64 = 1e-13;
        let mut s = if guess_m.is_finite() {
            guess_m.clamp(lo, hi)
        } else {
            0.5 * (lo + hi)
        };
        for _ in 0..60 {
            let (v, area) = self.volume_and_area(s, tilt_rad);
            let f = v - volume_m3;
            if f.abs() < TOL_M3 {
                break;
            }
            if f > 0.0 {
                hi = s;
            } else {
                lo = s;
            }
            let newton = if area > 0.0 { s - f / area } else { f64::NAN };
            s = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-12 {
                break;
            }
        }
        s
    }

    /// Outflow rate at `tilt_rad` with a head `head_m` of the surface above
    /// the lip (world heights), m^3/s. Zero for a head at or below zero.
    pub fn outflow_for_head_m3_s(&self, tilt_rad: f64, head_m: f64) -> f64 {
        if head_m <= 0.0 || !head_m.is_finite() {
            return 0.0;
        }
        match self.mouth {
            Some(m) => mouth_outflow_m3_s(&m, tilt_rad, head_m),
            None => self.rim_outflow_m3_s(tilt_rad, head_m),
        }
    }

    /// Outflow rate for `volume_m3` in the can at `tilt_rad`, m^3/s (solves
    /// the surface from scratch; the world keeps its previous surface and
    /// uses [`CanGeometry::surface_for_volume_m`] instead).
    pub fn outflow_m3_s(&self, tilt_rad: f64, volume_m3: f64) -> f64 {
        let s = self.surface_for_volume_m(volume_m3, tilt_rad, 0.0);
        self.outflow_for_head_m3_s(tilt_rad, s - self.lip_height_m(tilt_rad))
    }

    /// Weir flow over an open rim: the sharp-crested weir law
    /// `dQ = 2/3 C sqrt(2 g) (h - delta)^1.5 ds` along the wetted arc of the
    /// rim, `delta` the rim's height above the lip at arc length s.
    fn rim_outflow_m3_s(&self, tilt_rad: f64, head_m: f64) -> f64 {
        let r = self.radius_m;
        // Height of the rim above the lip at angle phi from the lip:
        // r (1 - cos phi) |sin theta|.
        let drop = r * tilt_rad.sin().abs();
        let phi_max = if drop <= 0.0 {
            PI
        } else {
            (1.0 - head_m / drop).clamp(-1.0, 1.0).acos()
        };
        let mut sum = 0.0;
        for (x, w) in GAUSS8_X.iter().zip(GAUSS8_W.iter()) {
            let phi = x * phi_max;
            let local = (head_m - drop * (1.0 - phi.cos())).max(0.0);
            sum += w * local * local.sqrt();
        }
        // Both sides of the lip: 2 * r * phi_max * mean of (h - delta)^1.5.
        let integral = 2.0 * r * phi_max * sum;
        2.0 / 3.0 * self.weir_coefficient * (2.0 * G_M_S2).sqrt() * integral
    }

    /// Volume below the surface and the surface's area, (m^3, m^2).
    fn volume_and_area(&self, surface_m: f64, tilt_rad: f64) -> (f64, f64) {
        let r = self.radius_m;
        let h = self.height_m;
        // The disk is symmetric in x, so only |sin| matters.
        let s = tilt_rad.sin().abs();
        let c = tilt_rad.cos();
        if c.abs() >= s {
            // Nearer upright (or inverted): liquid column over each x,
            // z from 0 to clamp((S + x s) / c, 0, H) (c > 0), or the
            // complement (c < 0). |s / c| <= 1, |c| >= 0.707: well
            // conditioned.
            let a = surface_m / c;
            let b = s / c.abs();
            let (f0, a0) = ramp_integral(r, a, b);
            let (f1, a1) = ramp_integral(r, a - h, b);
            let area = (a0 - a1) / c.abs();
            if c > 0.0 {
                (f0 - f1, area)
            } else {
                (PI * r * r * h - (f0 - f1), area)
            }
        } else {
            // Nearer horizontal: at each height z along the axis the liquid
            // fills the part of the disk with x >= p + q z (p = -S / s,
            // q = c / s, |q| < 1), a circular segment.
            let p = -surface_m / s;
            let q = c / s;
            if q.abs() < 1e-6 {
                // The segment hardly changes along the axis: midpoint rule,
                // error O(q^2), far below 1e-9 ml.
                let cm = p + 0.5 * q * h;
                (h * segment_area(r, cm), h * chord(r, cm) / s)
            } else {
                let volume = (segment_area_antiderivative(r, p + q * h)
                    - segment_area_antiderivative(r, p))
                    / q;
                let area = (segment_area(r, p) - segment_area(r, p + q * h)) / c;
                (volume, area)
            }
        }
    }
}

/// Orifice law through the mouth: `Q = C_d A_sub sqrt(2 g h_mean)`, with the
/// submerged part of the opening and its mean head (the head varies linearly
/// along the opening's length), capped smoothly at the glugging limit.
fn mouth_outflow_m3_s(m: &Mouth, tilt_rad: f64, head_lip_m: f64) -> f64 {
    // Head at the inner end of the opening: that end is higher by
    // length * sin(theta) when tilted toward the lip.
    let head_inner_m = head_lip_m - m.length_m * tilt_rad.sin();
    let hi = head_lip_m.max(head_inner_m);
    let lo = head_lip_m.min(head_inner_m);
    if hi <= 0.0 {
        return 0.0;
    }
    let (fraction, mean_head_m) = if lo >= 0.0 {
        (1.0, 0.5 * (hi + lo))
    } else {
        (hi / (hi - lo), 0.5 * hi)
    };
    let orifice =
        m.discharge_coefficient * m.area_m2 * fraction * (2.0 * G_M_S2 * mean_head_m).sqrt();
    let cap = m.glug_cap_ml_s * M3_PER_ML;
    if cap <= 0.0 {
        return 0.0;
    }
    // Smooth minimum: the orifice law below the cap, the cap above, and no
    // corner for the controller to feel.
    let ratio = orifice / cap;
    orifice / (1.0 + ratio * ratio * ratio * ratio).sqrt().sqrt()
}

/// `r^2 - c^2` as `(r - c)(r + c)`, exact near the disk's edge (c clamped).
fn edge_square(r: f64, c: f64) -> f64 {
    let c = c.clamp(-r, r);
    ((r - c) * (r + c)).max(0.0)
}

/// `acos(c / r)` for c in [-r, r], as `2 atan2(sqrt(r - c), sqrt(r + c))`:
/// `acos` loses half its digits next to +-1, which the nearly horizontal
/// formulation would divide by a small number.
fn edge_angle(r: f64, c: f64) -> f64 {
    let c = c.clamp(-r, r);
    2.0 * (r - c).sqrt().atan2((r + c).sqrt())
}

/// Chord length of the disk of radius `r` at abscissa `c` (0 outside).
fn chord(r: f64, c: f64) -> f64 {
    if c.abs() >= r {
        0.0
    } else {
        2.0 * edge_square(r, c).sqrt()
    }
}

/// Area of the part of the disk of radius `r` with x >= c (c clamped).
fn segment_area(r: f64, c: f64) -> f64 {
    let c = c.clamp(-r, r);
    r * r * edge_angle(r, c) - c * edge_square(r, c).sqrt()
}

/// `integral of 2 x sqrt(r^2 - x^2) dx` from c to r (c clamped).
fn segment_moment(r: f64, c: f64) -> f64 {
    let d = edge_square(r, c);
    2.0 / 3.0 * d * d.sqrt()
}

/// An antiderivative in c of `segment_area(r, c)`, extended past the disk
/// (area pi r^2 for c < -r, 0 for c > r).
fn segment_area_antiderivative(r: f64, c: f64) -> f64 {
    if c <= -r {
        return PI * r * r * c;
    }
    if c >= r {
        return 0.0;
    }
    let d = edge_square(r, c);
    r * r * (c * edge_angle(r, c) - d.sqrt()) + d * d.sqrt() / 3.0
}

/// `integral over the disk of max(a + b x, 0)` (b >= 0) and its derivative in
/// a (the area where a + b x > 0).
fn ramp_integral(r: f64, a: f64, b: f64) -> (f64, f64) {
    let c = if b > 0.0 {
        (-a / b).clamp(-r, r)
    } else if a > 0.0 {
        -r
    } else {
        r
    };
    let area = segment_area(r, c);
    (a * area + b * segment_moment(r, c), area)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force volume: columns over a fine x grid.
    fn brute_volume(can: &CanGeometry, surface: f64, tilt: f64) -> f64 {
        let n = 20_000;
        let r = can.radius_m;
        let (s, c) = tilt.sin_cos();
        let mut total = 0.0;
        for i in 0..n {
            let x = -r + (i as f64 + 0.5) * 2.0 * r / n as f64;
            let w = 2.0 * (r * r - x * x).sqrt();
            // Points z in [0, H] with -x s + z c <= surface.
            let len = if c.abs() < 1e-12 {
                if -x * s <= surface {
                    can.height_m
                } else {
                    0.0
                }
            } else if c > 0.0 {
                ((surface + x * s) / c).clamp(0.0, can.height_m)
            } else {
                can.height_m - ((surface + x * s) / c).clamp(0.0, can.height_m)
            };
            total += w * len * 2.0 * r / n as f64;
        }
        total
    }

    #[test]
    fn volume_below_matches_brute_force_works() {
        let can = CanGeometry::plain_cylinder();
        for deg in [
            0.0f64, 1e-7, 10.0, 30.0, 44.9, 45.0, 45.1, 60.0, 89.99, 89.9999, 89.99999, 89.999999,
            90.0, 90.00001, 100.0, 120.0, 135.0, 140.0, -30.0,
        ] {
            let t = deg.to_radians();
            let (lo, hi) = can.height_range_m(t);
            for k in 0..=20 {
                let s = lo + (hi - lo) * k as f64 / 20.0;
                let v = can.volume_below_m3(s, t);
                let b = brute_volume(&can, s, t);
                assert!((v - b).abs() < 2e-9, "deg {deg} k {k}: {v} vs {b}");
            }
        }
    }

    #[test]
    fn surface_area_is_volume_derivative_works() {
        let can = CanGeometry::soda_can();
        for deg in [0.0f64, 20.0, 44.0, 46.0, 70.0, 89.9999, 90.0, 110.0] {
            let t = deg.to_radians();
            let (lo, hi) = can.height_range_m(t);
            for k in 1..10 {
                let s = lo + (hi - lo) * k as f64 / 10.0;
                let e = 1e-6;
                let numeric =
                    (can.volume_below_m3(s + e, t) - can.volume_below_m3(s - e, t)) / (2.0 * e);
                let area = can.surface_area_m2(s, t);
                assert!(
                    (numeric - area).abs() < 1e-6 * area.max(1e-3),
                    "deg {deg} k {k}: {numeric} vs {area}"
                );
            }
        }
    }

    #[test]
    fn surface_for_volume_inverts_works() {
        let can = CanGeometry::soda_can();
        for deg in [0.0f64, 30.0, 60.0, 90.0, 120.0] {
            let t = deg.to_radians();
            for ml in [0.5, 50.0, 200.0, 355.0, 399.0] {
                let v = ml * M3_PER_ML;
                let s = can.surface_for_volume_m(v, t, 0.0);
                assert!(
                    (can.volume_below_m3(s, t) - v).abs() < 1e-12,
                    "deg {deg} ml {ml}"
                );
            }
        }
    }

    #[test]
    fn mouth_outflow_is_capped_works() {
        let can = CanGeometry::soda_can();
        let t = 90f64.to_radians();
        let q = can.outflow_for_head_m3_s(t, 0.05) / M3_PER_ML;
        assert!(q < 50.0 && q > 40.0, "{q}");
        assert_eq!(can.outflow_for_head_m3_s(t, -0.01), 0.0);
    }
}
