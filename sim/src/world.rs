//! The pour's physical world: the can held by the wrist, the stream in
//! flight, the container (or none) with its liquid and foam, spill, and the
//! scale. [`World::step`] advances it by one time step at a given tilt; it
//! is deterministic and does not allocate.
//!
//! World frame: origin at the container's inner bottom centre, z up, the can
//! on the -x side tipping toward +x, the pour in the y = 0 plane. Volumes are
//! kept in m^3; the getters say their unit in their name.
//!
//! Liquid is conserved: can + in flight + container (bulk and the liquid in
//! the foam) + spill is the initial fill, to rounding.

use std::f64::consts::PI;

use thiserror::Error;

use crate::can::{CanGeometry, G_M_S2, M3_PER_ML};
use crate::container::Container;
use crate::drink::Drink;
use crate::foam::{Foam, FoamParams};
use crate::perturb::{can_ranges, grasp_ranges, Knob, Perturbation};
use crate::stream::{cling_fraction, fall_time_s, impact_speed_m_s, InFlight, Parcel};

/// Where the wrist holds the can: the rotation axis in both frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PourPose {
    /// The wrist's rotation axis in the world, (x, z), m.
    pub pivot_world_m: [f64; 2],
    /// The same axis in the can frame (x toward the lip, z from the inner
    /// bottom), m.
    pub pivot_can_m: [f64; 2],
}

impl Default for PourPose {
    /// The gripper holds the can at mid-height on its axis (z = 60 mm); the
    /// axis is 60 mm to the -x side of the container's axis and 145 mm above
    /// its inner bottom. The soda can's lip then stays within 25 mm of the
    /// container's axis from 30 to 120 degrees and sits 156 mm above the
    /// bottom at 55 degrees, 118 mm at 90: falls of 0.03-0.16 m.
    fn default() -> Self {
        PourPose {
            pivot_world_m: [-0.060, 0.145],
            pivot_can_m: [0.0, 0.060],
        }
    }
}

impl PourPose {
    /// A point of the can frame (x toward the lip, y, z from the inner
    /// bottom) in the world with the can at `tilt_rad`, m.
    pub fn can_to_world_m(&self, tilt_rad: f64, p_can_m: [f64; 3]) -> [f64; 3] {
        let (s, c) = tilt_rad.sin_cos();
        let dx = p_can_m[0] - self.pivot_can_m[0];
        let dz = p_can_m[2] - self.pivot_can_m[1];
        [
            self.pivot_world_m[0] + dx * c + dz * s,
            p_can_m[1],
            self.pivot_world_m[1] - dx * s + dz * c,
        ]
    }
}

/// Everything a world is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// The drink in the can.
    pub drink: Drink,
    /// The target container, or none (everything poured is spill).
    pub container: Option<Container>,
    /// The source can (its fill is the initial volume).
    pub can: CanGeometry,
    /// Where the can is held.
    pub pose: PourPose,
    /// Where in their ranges the physical parameters lie.
    pub perturbation: Perturbation,
    /// Parcels the in-flight ring holds (1 kHz and a 0.25 s fall need 250).
    pub in_flight_capacity: usize,
}

impl WorldConfig {
    /// A full soda can of `drink` over `container`, default pose, nominal
    /// parameters.
    pub fn new(drink: Drink, container: Option<Container>) -> WorldConfig {
        WorldConfig {
            drink,
            container,
            can: CanGeometry::soda_can(),
            pose: PourPose::default(),
            perturbation: Perturbation::nominal(),
            in_flight_capacity: 1024,
        }
    }
}

/// Why a world could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum WorldError {
    /// The can's dimensions are not positive and finite, or its lip is off
    /// the can.
    #[error("can geometry must have positive, finite radius and height and its lip on the can")]
    CanGeometry,
    /// The fill does not fit the can.
    #[error("can fill {fill_ml} ml is outside [0, {capacity_ml}] ml")]
    Fill {
        /// The fill asked for (after perturbation), ml.
        fill_ml: f64,
        /// What the can holds, ml.
        capacity_ml: f64,
    },
}

/// The stream as the renderer draws it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamGeometry {
    /// Lip position in the world, m.
    pub lip_world_m: [f64; 3],
    /// Height where the stream lands (liquid surface, or the table at 0), m.
    pub landing_z_m: f64,
    /// Fall height from the lip to where it lands, m.
    pub fall_height_m: f64,
    /// Outflow leaving the lip now, ml/s (0: no stream).
    pub outflow_ml_s: f64,
    /// Diameter of the jet at the lip, m.
    pub width_m: f64,
    /// Whether the lip is over the container's opening.
    pub over_container: bool,
}

/// Where spilt liquid went, ml.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spill {
    /// Clung to the can and ran down its outside (slow streams).
    pub dribble_ml: f64,
    /// Landed with no container, or beside it.
    pub missed_ml: f64,
    /// Ran over the rim (foam first, then liquid).
    pub overflow_ml: f64,
}

/// The simulated world of one pour.
#[derive(Debug, Clone)]
pub struct World {
    can: CanGeometry,
    pose: PourPose,
    drink: Drink,
    density_g_ml: f64,
    container: Option<Container>,
    container_present: bool,
    perturbation: Perturbation,

    time_s: f64,
    tilt_rad: f64,
    initial_m3: f64,
    can_m3: f64,
    /// Free surface in the can, world height above the can's bottom centre.
    surface_m: f64,
    head_m: f64,
    outflow_m3_s: f64,
    in_flight: InFlight,
    bulk_m3: f64,
    foam: Foam,
    dribble_m3: f64,
    missed_m3: f64,
    overflow_m3: f64,

    lip_world_m: [f64; 3],
    landing_z_m: f64,
    over_container: bool,
    liquid_height_m: f64,
    foam_top_m: f64,
}

impl World {
    /// Builds the world, drawing every physical parameter from its range
    /// under the configuration's perturbation. The can starts full and
    /// upright, the container empty and present.
    pub fn new(config: WorldConfig) -> Result<World, WorldError> {
        let WorldConfig {
            drink,
            container,
            mut can,
            mut pose,
            perturbation: p,
            in_flight_capacity,
        } = config;
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        let (lip_x, lip_z) = can.lip_can_m();
        let lip_on_can = lip_x.abs() <= can.radius_m && (0.0..=can.height_m * 1.1).contains(&lip_z);
        if !(finite_pos(can.radius_m) && finite_pos(can.height_m) && lip_on_can) {
            return Err(WorldError::CanGeometry);
        }
        can.fill_ml *= p.pick(Knob::FillFactor, &can_ranges::FILL_FACTOR);
        let flow_factor = p.pick(
            Knob::FlowCoefficientFactor,
            &can_ranges::FLOW_COEFFICIENT_FACTOR,
        );
        can.weir_coefficient *= flow_factor;
        can.cling_flow_ml_s *= p.pick(Knob::ClingFlowFactor, &can_ranges::CLING_FLOW_FACTOR);
        if let Some(m) = can.mouth.as_mut() {
            m.discharge_coefficient *= flow_factor;
            m.glug_cap_ml_s *= p.pick(Knob::GlugCapFactor, &can_ranges::GLUG_CAP_FACTOR);
            // A larger opening of the same keyhole shape: area and length.
            let area_factor = p.pick(Knob::MouthAreaFactor, &can_ranges::MOUTH_AREA_FACTOR);
            m.area_m2 *= area_factor;
            m.length_m *= area_factor.sqrt();
            m.centre_from_axis_m = (m.centre_from_axis_m
                + 1e-3
                    * p.pick(
                        Knob::MouthPositionOffset,
                        &can_ranges::MOUTH_POSITION_OFFSET_MM,
                    ))
            .min(can.radius_m);
        }
        // The can sits in the gripper a little off where it was meant to:
        // the pivot moves in the can's frame, the wrist stays where it is.
        pose.pivot_can_m[0] += 1e-3 * p.pick(Knob::GraspOffsetX, &grasp_ranges::OFFSET_X_MM);
        pose.pivot_can_m[1] += 1e-3 * p.pick(Knob::GraspOffsetZ, &grasp_ranges::OFFSET_Z_MM);
        let capacity_ml = can.capacity_ml();
        if !(can.fill_ml >= 0.0 && can.fill_ml <= capacity_ml) {
            return Err(WorldError::Fill {
                fill_ml: can.fill_ml,
                capacity_ml,
            });
        }
        let foam = Foam::new(FoamParams {
            per_ml: p.pick(Knob::FoamPerMl, &drink.foam_per_ml),
            tau_s: p.pick(Knob::FoamTau, &drink.foam_tau_s),
            sauerbrei_c_per_s2_5: drink
                .sauerbrei_c_per_s2_5
                .map_or(0.0, |c| p.pick(Knob::FoamSauerbrei, &c)),
            liquid_fraction: p.pick(Knob::FoamLiquidFraction, &drink.foam_liquid_fraction),
        });
        let density_g_ml = p.pick(Knob::Density, &drink.density_g_ml);
        let initial_m3 = can.fill_ml * M3_PER_ML;
        let surface_m = can.surface_for_volume_m(initial_m3, 0.0, 0.0);
        let mut world = World {
            can,
            pose,
            drink,
            density_g_ml,
            container,
            container_present: true,
            perturbation: p,
            time_s: 0.0,
            tilt_rad: 0.0,
            initial_m3,
            can_m3: initial_m3,
            surface_m,
            head_m: surface_m - can.lip_height_m(0.0),
            outflow_m3_s: 0.0,
            in_flight: InFlight::new(in_flight_capacity),
            bulk_m3: 0.0,
            foam,
            dribble_m3: 0.0,
            missed_m3: 0.0,
            overflow_m3: 0.0,
            lip_world_m: [0.0; 3],
            landing_z_m: 0.0,
            over_container: false,
            liquid_height_m: 0.0,
            foam_top_m: 0.0,
        };
        world.update_stream_geometry();
        Ok(world)
    }

    /// Advances the world by `dt_s` with the can at `tilt_rad` (from
    /// vertical). A non-finite tilt keeps the last one; a step that is not
    /// positive and finite does nothing.
    pub fn step(&mut self, dt_s: f64, tilt_rad: f64) {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return;
        }
        let tilt = if tilt_rad.is_finite() {
            tilt_rad.clamp(-PI, PI)
        } else {
            self.tilt_rad
        };
        self.time_s += dt_s;
        self.tilt_rad = tilt;

        // The can: surface from the previous one, head over the lip, flow.
        let can = self.can;
        self.surface_m = can.surface_for_volume_m(self.can_m3, tilt, self.surface_m);
        let lip_m = can.lip_height_m(tilt);
        self.head_m = self.surface_m - lip_m;
        let q = can.outflow_for_head_m3_s(tilt, self.head_m);
        let mut out_m3 = 0.0;
        if q > 0.0 {
            // Never more than stands above the lip: the step cannot
            // overshoot, whatever dt.
            let above = (self.can_m3 - can.volume_below_m3(lip_m, tilt)).max(0.0);
            out_m3 = (q * dt_s).min(above).min(self.can_m3);
            self.can_m3 -= out_m3;
        }
        self.outflow_m3_s = out_m3 / dt_s;

        // The stream: a trickle clings to the can; the rest falls.
        self.update_stream_geometry();
        if out_m3 > 0.0 {
            let dribble =
                out_m3 * cling_fraction(self.outflow_m3_s / M3_PER_ML, can.cling_flow_ml_s);
            self.dribble_m3 += dribble;
            let fall_m = self.lip_world_m[2] - self.landing_z_m;
            self.in_flight.push(Parcel {
                arrive_s: self.time_s + fall_time_s(fall_m),
                volume_m3: out_m3 - dribble,
                fall_m,
                flow_m3_s: self.outflow_m3_s,
                over_container: self.over_container,
            });
        }
        while let Some(parcel) = self.in_flight.pop_arrived(self.time_s) {
            self.land(parcel);
        }

        // Foam collapses into liquid; then whatever is over the rim spills.
        self.bulk_m3 += self.foam.decay(dt_s);
        self.spill_over_rim();
        self.update_heights();
    }

    /// Puts the container back under the can (`true`) or takes it away. Its
    /// contents stay with it; liquid that lands while it is away is spill,
    /// and the scale reads nothing.
    pub fn set_container_present(&mut self, present: bool) {
        self.container_present = present;
        self.update_stream_geometry();
    }

    /// Whether a container is under the can.
    pub fn container_present(&self) -> bool {
        self.container.is_some() && self.container_present
    }

    /// The container (present or not), if the world has one.
    pub fn container(&self) -> Option<&Container> {
        self.container.as_ref()
    }

    /// The drink.
    pub fn drink(&self) -> &Drink {
        &self.drink
    }

    /// The can with its drawn parameters.
    pub fn can(&self) -> &CanGeometry {
        &self.can
    }

    /// Where the can is held.
    pub fn pose(&self) -> &PourPose {
        &self.pose
    }

    /// The perturbation the world was built with.
    pub fn perturbation(&self) -> &Perturbation {
        &self.perturbation
    }

    /// The drawn foam parameters.
    pub fn foam_params(&self) -> &FoamParams {
        self.foam.params()
    }

    /// The drawn density, g/ml.
    pub fn density_g_ml(&self) -> f64 {
        self.density_g_ml
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Tilt of the last step, rad.
    pub fn tilt_rad(&self) -> f64 {
        self.tilt_rad
    }

    /// The can's fill at the start, ml.
    pub fn initial_ml(&self) -> f64 {
        self.initial_m3 / M3_PER_ML
    }

    /// Liquid in the can, ml.
    pub fn can_ml(&self) -> f64 {
        self.can_m3 / M3_PER_ML
    }

    /// Head of the can's surface over the lip at the last step (negative:
    /// below it, nothing flows), m.
    pub fn head_m(&self) -> f64 {
        self.head_m
    }

    /// Liquid between lip and container, ml.
    pub fn in_flight_ml(&self) -> f64 {
        self.in_flight.volume_m3() / M3_PER_ML
    }

    /// Liquid in the container, including the liquid in its foam (what the
    /// scale weighs, over the density), ml.
    pub fn cup_liquid_ml(&self) -> f64 {
        (self.bulk_m3 + self.foam.liquid_m3()) / M3_PER_ML
    }

    /// Bulk liquid under the foam, ml.
    pub fn cup_bulk_ml(&self) -> f64 {
        self.bulk_m3 / M3_PER_ML
    }

    /// Foam volume (gas and films), ml.
    pub fn foam_ml(&self) -> f64 {
        self.foam.volume_m3() / M3_PER_ML
    }

    /// All spilt liquid, ml.
    pub fn spill_ml(&self) -> f64 {
        (self.dribble_m3 + self.missed_m3 + self.overflow_m3) / M3_PER_ML
    }

    /// Spilt liquid by cause, ml.
    pub fn spill(&self) -> Spill {
        Spill {
            dribble_ml: self.dribble_m3 / M3_PER_ML,
            missed_ml: self.missed_m3 / M3_PER_ML,
            overflow_ml: self.overflow_m3 / M3_PER_ML,
        }
    }

    /// Can + in flight + container + spill: the initial fill, to rounding, ml.
    pub fn total_ml(&self) -> f64 {
        self.can_ml() + self.in_flight_ml() + self.cup_liquid_ml() + self.spill_ml()
    }

    /// Outflow leaving the can in the last step, ml/s.
    pub fn outflow_ml_s(&self) -> f64 {
        self.outflow_m3_s / M3_PER_ML
    }

    /// Height of the liquid surface in the container above its inner
    /// bottom, m (0 without a container).
    pub fn liquid_height_m(&self) -> f64 {
        self.liquid_height_m
    }

    /// Height of the foam's top, m (the liquid surface when there is none).
    pub fn foam_top_m(&self) -> f64 {
        self.foam_top_m
    }

    /// Liquid height over the container's inner height (the paper's level).
    pub fn level_fraction(&self) -> f64 {
        self.container
            .as_ref()
            .map_or(0.0, |c| self.liquid_height_m / c.inner_height_m())
    }

    /// Foam top over the container's inner height.
    pub fn foam_top_fraction(&self) -> f64 {
        self.container
            .as_ref()
            .map_or(0.0, |c| self.foam_top_m / c.inner_height_m())
    }

    /// The stream for the renderer.
    pub fn stream(&self) -> StreamGeometry {
        let q = self.outflow_m3_s;
        // Jet diameter from continuity at the exit speed of the head
        // (at least 0.3 m/s: a trickle does not stand still).
        let v = (2.0 * G_M_S2 * self.head_m.max(0.0)).sqrt().max(0.3);
        let width_m = if q > 0.0 {
            2.0 * (q / (PI * v)).sqrt()
        } else {
            0.0
        };
        StreamGeometry {
            lip_world_m: self.lip_world_m,
            landing_z_m: self.landing_z_m,
            fall_height_m: self.lip_world_m[2] - self.landing_z_m,
            outflow_ml_s: q / M3_PER_ML,
            width_m,
            over_container: self.over_container,
        }
    }

    /// What the kitchen scale under the container shows (tared with the
    /// empty container), g. Zero while the container is away.
    pub fn scale_g(&self) -> f64 {
        if self.container_present() {
            self.cup_liquid_ml() * self.density_g_ml
        } else {
            0.0
        }
    }

    /// A point of the can frame (x toward the lip, y, z from the inner
    /// bottom) in the world at the current tilt, m.
    pub fn can_to_world_m(&self, p_can_m: [f64; 3]) -> [f64; 3] {
        self.pose.can_to_world_m(self.tilt_rad, p_can_m)
    }

    fn land(&mut self, parcel: Parcel) {
        if self.container_present() && parcel.over_container {
            let held = self.foam.make(
                parcel.volume_m3,
                impact_speed_m_s(parcel.fall_m),
                parcel.flow_m3_s,
            );
            self.bulk_m3 += parcel.volume_m3 - held;
        } else {
            self.missed_m3 += parcel.volume_m3;
        }
    }

    /// Foam over the rim goes first (it is on top), then liquid.
    fn spill_over_rim(&mut self) {
        let Some(c) = self.container.as_ref() else {
            return;
        };
        let excess = self.bulk_m3 + self.foam.volume_m3() - c.capacity_m3();
        if excess <= 0.0 {
            return;
        }
        let foam_out = excess.min(self.foam.volume_m3());
        self.overflow_m3 += self.foam.remove(foam_out);
        let liquid_out = (excess - foam_out).min(self.bulk_m3).max(0.0);
        self.bulk_m3 -= liquid_out;
        self.overflow_m3 += liquid_out;
    }

    fn update_heights(&mut self) {
        if let Some(c) = self.container.as_ref() {
            self.liquid_height_m = c.height_m_at_volume_m3(self.bulk_m3);
            self.foam_top_m = c.height_m_at_volume_m3(self.bulk_m3 + self.foam.volume_m3());
        }
    }

    fn update_stream_geometry(&mut self) {
        let (x, z) = self.can.lip_can_m();
        self.lip_world_m = self.can_to_world_m([x, 0.0, z]);
        self.over_container = match (&self.container, self.container_present) {
            (Some(c), true) => self.lip_world_m[0].abs() <= c.rim_radius_m(),
            _ => false,
        };
        self.landing_z_m = if self.over_container {
            self.liquid_height_m
        } else {
            0.0
        };
    }
}
