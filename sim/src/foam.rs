//! Foam on the drink in the container: made where the stream hits, decaying
//! exponentially (plus an optional Sauerbrei t^2.5 term), and holding a
//! share of liquid that it gives back as it collapses, so that liquid mass is
//! conserved whatever the foam does.
//!
//! Volumes here are the foam's whole volume (gas and the liquid in its
//! films); the liquid in it is `liquid_fraction` of that.

use crate::can::G_M_S2;

/// Impact speed at which `per_ml` is stated: a 10 cm fall, m/s.
pub fn reference_impact_m_s() -> f64 {
    (2.0 * G_M_S2 * 0.10).sqrt()
}

/// Flow at which `per_ml` is stated, m^3/s (30 ml/s).
pub const REFERENCE_FLOW_M3_S: f64 = 30e-6;

/// Largest factor that speed and flow together may put on `per_ml`.
/// *Estimate*: a plunging jet's air entrainment saturates; without a cap a
/// fast, high pour would foam without bound.
pub const MAX_FOAMING_FACTOR: f64 = 2.5;

/// The resolved (drawn) foam parameters of a drink.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoamParams {
    /// Foam volume per volume poured at the reference impact and flow.
    pub per_ml: f64,
    /// Exponential time constant, s.
    pub tau_s: f64,
    /// Sauerbrei `c` of `ln V = a - b t - c t^2.5`, per s^2.5 (0: none).
    pub sauerbrei_c_per_s2_5: f64,
    /// Share of the foam's volume that is liquid.
    pub liquid_fraction: f64,
}

/// Foam on the liquid in a container.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foam {
    params: FoamParams,
    volume_m3: f64,
    /// Volume-weighted age of the foam, s (the `t` of the t^2.5 term).
    age_s: f64,
}

impl Foam {
    /// No foam yet.
    pub fn new(params: FoamParams) -> Foam {
        Foam {
            params,
            volume_m3: 0.0,
            age_s: 0.0,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &FoamParams {
        &self.params
    }

    /// Foam volume, m^3.
    pub fn volume_m3(&self) -> f64 {
        self.volume_m3
    }

    /// Liquid held in the foam, m^3.
    pub fn liquid_m3(&self) -> f64 {
        self.volume_m3 * self.params.liquid_fraction
    }

    /// Volume-weighted age, s.
    pub fn age_s(&self) -> f64 {
        self.age_s
    }

    /// Foam made by `poured_m3` of liquid landing at `impact_m_s` with the
    /// stream flowing at `flow_m3_s`: `per_ml * (v / v_ref) * sqrt(Q / Q_ref)`
    /// per volume, the factor capped at [`MAX_FOAMING_FACTOR`]. *Estimate*:
    /// faster impact entrains more gas and nucleates more; a thin, slow stream
    /// makes little foam. Returns the liquid taken into the new foam, m^3
    /// (never more than was poured); the rest joins the bulk liquid.
    pub fn make(&mut self, poured_m3: f64, impact_m_s: f64, flow_m3_s: f64) -> f64 {
        if poured_m3 <= 0.0 || self.params.per_ml <= 0.0 {
            return 0.0;
        }
        let speed = impact_m_s.max(0.0) / reference_impact_m_s();
        let flow = (flow_m3_s.max(0.0) / REFERENCE_FLOW_M3_S).sqrt();
        let factor = (speed * flow).min(MAX_FOAMING_FACTOR);
        let phi = self.params.liquid_fraction;
        // The films of the new foam come out of the poured liquid.
        let made = (self.params.per_ml * factor * poured_m3).min(poured_m3 / phi);
        if made <= 0.0 {
            return 0.0;
        }
        let total = self.volume_m3 + made;
        self.age_s *= self.volume_m3 / total;
        self.volume_m3 = total;
        made * phi
    }

    /// Lets the foam collapse for `dt_s`: `dV/dt = -V (1/tau + 2.5 c t^1.5)`,
    /// integrated exactly over the step. Returns the liquid released, m^3.
    pub fn decay(&mut self, dt_s: f64) -> f64 {
        if self.volume_m3 <= 0.0 || dt_s <= 0.0 {
            self.age_s += dt_s.max(0.0);
            return 0.0;
        }
        let t0 = self.age_s;
        let t1 = t0 + dt_s;
        // integral of 2.5 c t^1.5 dt = c (t1^2.5 - t0^2.5)
        let c = self.params.sauerbrei_c_per_s2_5;
        let sauerbrei = if c > 0.0 {
            c * (t1 * t1 * t1.sqrt() - t0 * t0 * t0.sqrt())
        } else {
            0.0
        };
        let keep = (-(dt_s / self.params.tau_s) - sauerbrei).exp();
        let lost = self.volume_m3 * (1.0 - keep);
        self.volume_m3 -= lost;
        self.age_s = t1;
        if self.volume_m3 < 1e-15 {
            // Below a nanolitre: gone, and its liquid with it, exactly.
            let rest = self.volume_m3;
            self.volume_m3 = 0.0;
            return (lost + rest) * self.params.liquid_fraction;
        }
        lost * self.params.liquid_fraction
    }

    /// Removes `foam_m3` of foam (over the rim); returns the liquid it held,
    /// m^3.
    pub fn remove(&mut self, foam_m3: f64) -> f64 {
        let taken = foam_m3.clamp(0.0, self.volume_m3);
        self.volume_m3 -= taken;
        taken * self.params.liquid_fraction
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cola() -> FoamParams {
        FoamParams {
            per_ml: 0.6,
            tau_s: 3.0,
            sauerbrei_c_per_s2_5: 0.0,
            liquid_fraction: 0.08,
        }
    }

    #[test]
    fn foam_decays_exponentially_works() {
        let mut f = Foam::new(cola());
        f.make(100e-6, reference_impact_m_s(), REFERENCE_FLOW_M3_S);
        assert!((f.volume_m3() - 60e-6).abs() < 1e-12);
        let v0 = f.volume_m3();
        let mut released = 0.0;
        for _ in 0..3000 {
            released += f.decay(1e-3);
        }
        assert!((f.volume_m3() / v0 - (-1.0f64).exp()).abs() < 1e-9);
        assert!((released - (v0 - f.volume_m3()) * 0.08).abs() < 1e-15);
    }

    #[test]
    fn foam_make_keeps_liquid_works() {
        let mut f = Foam::new(FoamParams {
            per_ml: 5.0,
            liquid_fraction: 0.5,
            ..cola()
        });
        let held = f.make(1e-6, 10.0, 1e-3);
        assert!(held <= 1e-6 + 1e-18);
        assert!((f.liquid_m3() - held).abs() < 1e-18);
    }
}
