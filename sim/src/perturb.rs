//! Perturbation of the physical parameters: the nominal-plus-range type that
//! every data file uses ([`Param`]), the can's own ranges, and
//! [`Perturbation`], a seeded draw of where in its range each parameter lies.
//!
//! A draw holds quantiles, not values, so one seed means the same thing for
//! every drink and can: the value comes from the file's range when the world
//! is built. Seed 0 is the nominal world. Deterministic: `rand_pcg` under the
//! seed, nothing from the host.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// A physical parameter: its nominal value and the range a perturbation may
/// draw it from (`range[0] <= nominal <= range[1]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// Value of the nominal world.
    pub nominal: f64,
    /// Lowest and highest value a perturbation may give.
    pub range: [f64; 2],
}

impl Param {
    /// A parameter with no spread.
    pub const fn fixed(value: f64) -> Param {
        Param {
            nominal: value,
            range: [value, value],
        }
    }

    /// Whether the numbers are finite and ordered `lo <= nominal <= hi`.
    pub fn is_valid(&self) -> bool {
        let [lo, hi] = self.range;
        self.nominal.is_finite()
            && lo.is_finite()
            && hi.is_finite()
            && lo <= self.nominal
            && self.nominal <= hi
    }

    /// Value at quantile `u` in [0, 1] of a distribution whose median is the
    /// nominal value: the lower half maps linearly onto `[lo, nominal]`, the
    /// upper half onto `[nominal, hi]`, so a range that is not centred on the
    /// nominal value (most *estimates* are not) still draws it half the time
    /// below and half above.
    pub fn at_quantile(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let [lo, hi] = self.range;
        if u < 0.5 {
            lo + (self.nominal - lo) * (u / 0.5)
        } else {
            self.nominal + (hi - self.nominal) * ((u - 0.5) / 0.5)
        }
    }
}

/// The parameters a perturbation moves, one quantile each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Knob {
    /// Fill of the can (factor on its nominal fill).
    FillFactor,
    /// Discharge coefficient of the mouth, or weir coefficient of a rim.
    FlowCoefficientFactor,
    /// Glugging cap of a single-opening can.
    GlugCapFactor,
    /// Flow below which the stream clings to the can.
    ClingFlowFactor,
    /// Density of the drink.
    Density,
    /// Foam made per ml poured.
    FoamPerMl,
    /// Foam lifetime.
    FoamTau,
    /// Liquid returned by collapsing foam, per volume of foam.
    FoamLiquidFraction,
    /// Sauerbrei t^2.5 coefficient.
    FoamSauerbrei,
    /// The container's inner radius (factor on its profile's radii).
    ContainerRadiusFactor,
    /// The container's inner height (factor on its profile's heights).
    ContainerHeightFactor,
    /// The container's wall thickness (factor).
    ContainerWallFactor,
    /// How strongly the container's material tints (factor on 255 - tint).
    ContainerTintStrength,
    /// Where a measuring cup's printed marks face, deg from the camera.
    GraduationAzimuth,
    /// The can's mouth: open area (factor).
    MouthAreaFactor,
    /// The can's mouth: its lip's distance from the can's axis, offset mm.
    MouthPositionOffset,
    /// The grasp: the can's axis off the gripper's centre, toward the lip, mm.
    GraspOffsetX,
    /// The grasp: the can held higher (+) or lower in the gripper, mm.
    GraspOffsetZ,
}

/// Number of [`Knob`]s.
pub const KNOB_COUNT: usize = 18;

impl Knob {
    /// All knobs, in the order they are drawn (fixed: changing it changes
    /// what every seed means; new knobs go at the end, so a seed's earlier
    /// draws stay what they were).
    pub const ALL: [Knob; KNOB_COUNT] = [
        Knob::FillFactor,
        Knob::FlowCoefficientFactor,
        Knob::GlugCapFactor,
        Knob::ClingFlowFactor,
        Knob::Density,
        Knob::FoamPerMl,
        Knob::FoamTau,
        Knob::FoamLiquidFraction,
        Knob::FoamSauerbrei,
        Knob::ContainerRadiusFactor,
        Knob::ContainerHeightFactor,
        Knob::ContainerWallFactor,
        Knob::ContainerTintStrength,
        Knob::GraduationAzimuth,
        Knob::MouthAreaFactor,
        Knob::MouthPositionOffset,
        Knob::GraspOffsetX,
        Knob::GraspOffsetZ,
    ];

    fn index(self) -> usize {
        self as usize
    }
}

/// Ranges of the can's parameters, as factors on the geometry's own values.
pub mod can_ranges {
    use super::Param;

    /// Fill. *Estimate*: filling lines hold a few ml around the label volume
    /// (+-1.5 % of 355 ml is about +-5 ml).
    pub const FILL_FACTOR: Param = Param {
        nominal: 1.0,
        range: [0.985, 1.015],
    };
    /// Discharge coefficient. *Estimate*: 0.6 for a sharp orifice, up to 0.7
    /// for a rounded opening such as a can's scored lip (0.55 to 0.70).
    pub const FLOW_COEFFICIENT_FACTOR: Param = Param {
        nominal: 1.0,
        range: [0.92, 1.17],
    };
    /// Glugging cap. *Estimate* (PHYSICS.md): an inverted can empties in
    /// 5-10 s, 35-70 ml/s, around the nominal 50 ml/s.
    pub const GLUG_CAP_FACTOR: Param = Param {
        nominal: 1.0,
        range: [0.7, 1.4],
    };
    /// Cling flow. *Estimate*: "below a few ml/s", 1 to 4 ml/s around 2.
    pub const CLING_FLOW_FACTOR: Param = Param {
        nominal: 1.0,
        range: [0.5, 2.0],
    };
    /// Mouth area. *Estimate*: the keyhole openings of 355 ml can ends
    /// (202 and 206 ends, "large opening" ends) run from about 2.7 to
    /// 3.6 cm^2 around the nominal 3.0.
    pub const MOUTH_AREA_FACTOR: Param = Param {
        nominal: 1.0,
        range: [0.9, 1.2],
    };
    /// Mouth position: the lip's distance from the can's axis, offset mm.
    /// *Estimate*: the openings of those ends sit with their outer edge
    /// 25-29 mm from the axis (nominal 27 mm).
    pub const MOUTH_POSITION_OFFSET_MM: Param = Param {
        nominal: 0.0,
        range: [-2.0, 2.0],
    };
}

/// Ranges of the grasp: where the gripper holds the can, offsets of the
/// can frame's pivot point, mm.
pub mod grasp_ranges {
    use super::Param;

    /// Across the can's axis, toward the lip. *Estimate*: a Panda's
    /// parallel fingers centre a cylinder they close on to within a few mm
    /// (the fingers' compliance and the can's dents).
    pub const OFFSET_X_MM: Param = Param {
        nominal: 0.0,
        range: [-3.0, 3.0],
    };
    /// Along the can's axis. *Estimate*: a can put down by hand in front of
    /// the gripper is taken within about 1 cm of the height meant.
    pub const OFFSET_Z_MM: Param = Param {
        nominal: 0.0,
        range: [-10.0, 10.0],
    };
}

/// A seeded draw of every parameter's quantile, or the nominal world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbation {
    seed: u64,
    quantiles: Option<[f64; KNOB_COUNT]>,
}

impl Default for Perturbation {
    fn default() -> Self {
        Perturbation::nominal()
    }
}

impl Perturbation {
    /// The nominal world: every parameter at its nominal value.
    pub const fn nominal() -> Perturbation {
        Perturbation {
            seed: 0,
            quantiles: None,
        }
    }

    /// Draws every quantile under `seed` (uniform in [0, 1], so values follow
    /// [`Param::at_quantile`]); seed 0 is [`Perturbation::nominal`].
    pub fn draw(seed: u64) -> Perturbation {
        if seed == 0 {
            return Perturbation::nominal();
        }
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut quantiles = [0.5; KNOB_COUNT];
        for knob in Knob::ALL {
            quantiles[knob.index()] = rng.gen::<f64>();
        }
        Perturbation {
            seed,
            quantiles: Some(quantiles),
        }
    }

    /// The seed it was drawn from (0 for nominal).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Whether this is the nominal world.
    pub fn is_nominal(&self) -> bool {
        self.quantiles.is_none()
    }

    /// Quantile of `knob` (0.5, the median, for nominal).
    pub fn quantile(&self, knob: Knob) -> f64 {
        self.quantiles.map_or(0.5, |q| q[knob.index()])
    }

    /// Value of `param` for `knob` under this draw: its nominal value when
    /// nominal, else the drawn quantile of its range.
    pub fn pick(&self, knob: Knob, param: &Param) -> f64 {
        match self.quantiles {
            None => param.nominal,
            Some(q) => param.at_quantile(q[knob.index()]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn param_quantile_median_is_nominal_works() {
        let p = Param {
            nominal: 3.0,
            range: [2.0, 4.5],
        };
        assert_eq!(p.at_quantile(0.5), 3.0);
        assert_eq!(p.at_quantile(0.0), 2.0);
        assert_eq!(p.at_quantile(1.0), 4.5);
        assert!(p.is_valid());
        assert!(!Param {
            nominal: 5.0,
            range: [2.0, 4.5]
        }
        .is_valid());
    }

    #[test]
    fn perturbation_draw_is_deterministic_works() {
        assert_eq!(Perturbation::draw(7), Perturbation::draw(7));
        assert_ne!(Perturbation::draw(7), Perturbation::draw(8));
        assert!(Perturbation::draw(0).is_nominal());
        let p = Param {
            nominal: 1.0,
            range: [0.5, 2.0],
        };
        assert_eq!(Perturbation::nominal().pick(Knob::FoamTau, &p), 1.0);
        for seed in 1..50 {
            let v = Perturbation::draw(seed).pick(Knob::FoamTau, &p);
            assert!((0.5..=2.0).contains(&v));
        }
    }
}
