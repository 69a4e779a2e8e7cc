//! The scene the camera sees, built from the sim's own data: the target
//! container, fixed for a renderer's life ([`ContainerLook`]), and what
//! changes from frame to frame (the contents, the stream, the light:
//! [`Scene`], from the [`World`] by [`scene_of`]).

use crate::container::Container;
use crate::drink::Drink;
use crate::world::World;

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
    }
}
