//! ScaleReading: the kitchen scale under the container, and (in
//! simulation only) the referee: the world's ground truth beside it.

use iceoryx2::prelude::*;

/// Published by pour-sim at 100 Hz of sim time. A real scale gives only
/// `mass_g` (and the drink's density is known); every `truth_*` field is
/// the simulator's referee, for reports and tests only. Perception and
/// rt-control never subscribe to this, and no decision of the launcher
/// reads a `truth_*` field: on a robot there is no truth to ask.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ScaleReading")]
pub struct ScaleReading {
    pub layout_version: u32,
    pub reserved: u32,
    /// Robot clock, ns.
    pub time_ns: u64,
    /// Mass of the container's contents (liquid and foam), g.
    pub mass_g: f32,
    /// Density of the drink, g/ml, so that volume = mass / density.
    pub density_g_ml: f32,
    /// Liquid (including the liquid in foam) in the container, ml.
    pub truth_volume_ml: f32,
    /// Liquid level (foam collapsed), fraction of container height.
    pub truth_level: f32,
    /// Top of the foam, fraction of container height.
    pub truth_foam_top_level: f32,
    /// Liquid left in the can, ml.
    pub truth_can_ml: f32,
    /// Liquid between lip and container, ml.
    pub truth_in_flight_ml: f32,
    /// Liquid that missed or overflowed the container, ml.
    pub truth_spill_ml: f32,
    /// Liquid that clung to the can and ran down its outside (slow
    /// streams), ml; not part of `truth_spill_ml`.
    pub truth_dribble_ml: f32,
    /// Tilt of the can from vertical, rad.
    pub truth_tilt_rad: f32,
    /// A container is on the scale.
    pub container_present: bool,
    pub reserved2: [u8; 3],
    /// The scale's volume (`mass_g / density_g_ml`) through the
    /// container's true volume curve, fraction of its height: the level
    /// the scale says (referee; 0 without a container).
    pub truth_scale_level: f64,
}
