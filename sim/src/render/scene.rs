//! The scene the camera sees, built from the sim's own data: the target
//! container, fixed for a renderer's life ([`ContainerLook`]), and what
//! changes from frame to frame (the contents, the stream, the light:
//! [`Scene`], from the [`World`] by [`scene_of`]).

use crate::can::CanGeometry;
use crate::container::Container;
use crate::drink::Drink;
use crate::world::{PourPose, World};

/// Path length through liquid at which `Scene::translucency` is given, m.
pub const LIQUID_REFERENCE_PATH_M: f64 = 0.07;

/// The target container as the camera sees it. It holds the [`Container`]
/// itself, so the renderer measures the container's own profile, wall and
/// body (there is one geometry for the physics and the pictures), and adds
/// only where the printed marks lie.
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerLook {
    container: Container,
    /// Heights of the graduation marks printed on the outside, m (a
    /// measuring cup's scale; empty for a plain glass).
    graduations_z_m: Vec<f64>,
}

impl ContainerLook {
    /// The container: inner profile, wall, transparency, body colour.
    pub fn container(&self) -> &Container {
        &self.container
    }

    /// Heights of the graduation marks, m.
    pub fn graduations_z_m(&self) -> &[f64] {
        &self.graduations_z_m
    }
}

/// The renderer's view of a container: the container, and its marks at
/// the heights their volumes fill to.
pub fn container_look(container: &Container) -> ContainerLook {
    ContainerLook {
        container: container.clone(),
        graduations_z_m: container
            .graduations_ml()
            .iter()
            .map(|&ml| container.height_m_at_volume(ml))
            .collect(),
    }
}

/// The falling stream between the can's lip and the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stream {
    /// Where the stream falls, world x and y, m.
    pub x_m: f64,
    pub y_m: f64,
    /// Top (the lip) and bottom (where it meets the surface), world z, m.
    pub top_z_m: f64,
    pub bottom_z_m: f64,
    /// Stream diameter at the lip, m (it narrows as it falls).
    pub width_m: f64,
}

/// The can in the gripper, as the arm holds it: joint 7's tilt and where
/// the wrist holds the can (the sim's arm and pose, [`crate::world::PourPose`]),
/// and the can's size. The renderer draws the can, the gripper and the
/// forearm from it ([`super::arm`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    /// The can's tilt from vertical, rad (joint 7 from upright).
    pub tilt_rad: f64,
    /// The wrist's rotation axis in the world (x, z) and in the can frame
    /// (x toward the lip, z from the inner bottom), m.
    pub pivot_world_m: [f64; 2],
    pub pivot_can_m: [f64; 2],
    /// The can's radius and height, m.
    pub can_radius_m: f64,
    pub can_height_m: f64,
}

impl ArmPose {
    /// The sim's nominal wrist pose ([`PourPose::default`]) holding its
    /// soda can at `tilt_rad`: the arm of the test and truth frames.
    pub fn nominal(tilt_rad: f64) -> ArmPose {
        let pose = PourPose::default();
        let can = CanGeometry::soda_can();
        ArmPose {
            tilt_rad,
            pivot_world_m: pose.pivot_world_m,
            pivot_can_m: pose.pivot_can_m,
            can_radius_m: can.radius_m,
            can_height_m: can.height_m,
        }
    }
}

/// The drink's bubbles, from its data file (`[bubbles]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bubbling {
    /// Bubbles released per second per ml of liquid in the container.
    pub rate_per_ml_s: f64,
    /// Diameter of a rising bubble, m.
    pub diameter_m: f64,
    /// How bright a bubble stands out against the liquid, 0 to 1.
    pub visibility: f64,
}

impl Bubbling {
    /// No bubbles (a still drink).
    pub const NONE: Bubbling = Bubbling {
        rate_per_ml_s: 0.0,
        diameter_m: 0.0,
        visibility: 0.0,
    };

    /// The bubbles of `drink` at their nominal values (none unless it is
    /// carbonated).
    pub fn of_drink(drink: &Drink) -> Bubbling {
        if !drink.carbonated {
            return Bubbling::NONE;
        }
        Bubbling {
            rate_per_ml_s: drink.bubbles.rate_per_ml_s.nominal.max(0.0),
            diameter_m: drink.bubbles.diameter_mm.nominal.max(0.0) * 1e-3,
            visibility: drink.bubbles.visibility.clamp(0.0, 1.0),
        }
    }
}

/// What changes from frame to frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    /// The container is on the table.
    pub container_present: bool,
    /// Liquid surface height above the inner bottom, m.
    pub liquid_top_m: f64,
    /// Foam top height, m (`>= liquid_top_m`).
    pub foam_top_m: f64,
    /// Liquid colour seen through `LIQUID_REFERENCE_PATH_M`, RGB.
    pub liquid_rgb: [u8; 3],
    /// Fraction of background light through `LIQUID_REFERENCE_PATH_M` of
    /// liquid (0 opaque, 1 clear).
    pub translucency: f64,
    /// Foam colour, RGB.
    pub foam_rgb: [u8; 3],
    /// The stream, when liquid is falling.
    pub stream: Option<Stream>,
    /// Extra gain on the whole frame (1 = none), on top of the camera's
    /// own exposure and its drift.
    pub exposure_gain: f64,
    /// The can, gripper and forearm, `None` with no arm in the cell.
    pub arm: Option<ArmPose>,
    /// The drink's bubbles.
    pub bubbles: Bubbling,
}

impl Scene {
    /// A still of `drink` in the container, its liquid and foam tops at
    /// the given heights, at unit gain: the test and bench frames.
    pub fn of_drink(drink: &Drink, liquid_m: f64, foam_m: f64, stream: Option<Stream>) -> Scene {
        Scene {
            container_present: true,
            liquid_top_m: liquid_m,
            foam_top_m: foam_m,
            liquid_rgb: drink.colour,
            translucency: drink.translucency,
            foam_rgb: drink.foam_colour,
            stream,
            exposure_gain: 1.0,
            arm: None,
            bubbles: Bubbling::of_drink(drink),
        }
    }
}

/// The scene the camera sees now.
pub fn scene_of(world: &World) -> Scene {
    let drink = world.drink();
    let stream = world.stream();
    Scene {
        container_present: world.container_present(),
        liquid_top_m: world.liquid_height_m(),
        foam_top_m: world.foam_top_m(),
        liquid_rgb: drink.colour,
        translucency: drink.translucency,
        foam_rgb: drink.foam_colour,
        stream: (stream.outflow_ml_s > 0.05).then_some(Stream {
            x_m: stream.lip_world_m[0],
            y_m: stream.lip_world_m[1],
            top_z_m: stream.lip_world_m[2],
            bottom_z_m: stream.landing_z_m.max(world.foam_top_m()),
            width_m: stream.width_m.max(0.0008),
        }),
        exposure_gain: 1.0,
        arm: Some(ArmPose {
            tilt_rad: world.tilt_rad(),
            pivot_world_m: world.pose().pivot_world_m,
            pivot_can_m: world.pose().pivot_can_m,
            can_radius_m: world.can().radius_m,
            can_height_m: world.can().height_m,
        }),
        bubbles: Bubbling::of_drink(drink),
    }
}
