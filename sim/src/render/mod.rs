//! The camera: renders what a colour camera looking at the target container
//! sees, RGB8, from the world's state.
//!
//! What a frame shows: perspective projection through a slightly
//! distorted lens; the background seen through
//! the glass walls, shifted a little by their refraction and darkened at
//! grazing angles; a highlight on the rim and a dark ring at the base; the
//! liquid's Beer-Lambert tint, its cylindrical-lens view of the background,
//! the surface's Fresnel sheen and meniscus; opaque foam; the falling
//! stream, motion-blurred (soft edges, streaks along its fall), in front of
//! the cup; an auto-exposure that drifts by a few percent, deterministic
//! under the seed; sensor noise.
//!
//! One file per role, in the order a frame is made:
//! - `scene`: what the camera looks at, built from the sim's data: the
//!   container ([`ContainerLook`], the [`Container`](crate::container::Container)
//!   itself) and what changes per frame ([`Scene`], [`scene_of`]);
//! - `projection`: the camera (pose, rays, projection) with its lens as it
//!   really is (focal error, off-centre principal point, radial
//!   distortion, drawn per camera seed), over the vector and cylinder
//!   arithmetic of `geometry`;
//! - `background`: the wall and the table;
//! - `glass`: the container's walls, clear or opaque;
//! - `contents`: the liquid and the foam in the cavity;
//! - `lines`: the rim's highlight, the base's ring, the graduations;
//! - `sensor`: exposure drift, gain and noise;
//! - `stream`: the falling stream and its motion blur;
//! - `arm`: the can, gripper and forearm from the arm's pose, and their
//!   mirror image in the liquid's surface;
//! - `lighting`: the room's lamp (shading, glint, slow changes) and the
//!   arm's shadow on the table;
//! - `bubbles`, `surface` (ripple, foam texture and uneven top), `splash`
//!   (the crown where the stream lands): the liquid's details;
//! - `truth`: ground truth ([`FrameTruth`], [`Seen`]);
//! - `renderer`: the [`Renderer`], which traces the static scene once and
//!   composes the rest per frame.
//!
//! [`Renderer::truth`] and [`Renderer::render_with_mask`] give the ground
//! truth (levels, the surface's rows, what each pixel shows) for tests and
//! benches. Nothing here is shared with perception: perception sees pixels.

mod arm;
mod background;
mod bubbles;
mod contents;
mod geometry;
mod glass;
mod lighting;
mod lines;
mod projection;
mod renderer;
mod scene;
mod sensor;
mod splash;
mod stream;
mod surface;
mod truth;

#[cfg(test)]
mod tests;

pub use crate::camera::{Background, CameraConfig, ImageSpec, Light, Pose, TableLook, WallLook};
pub use arm::{CARRY_END_TILT_RAD, CARRY_LIFT_M};
pub use renderer::Renderer;
pub use scene::{
    container_look, scene_of, ArmPose, Bubbling, ContainerLook, Scene, Stream,
    LIQUID_REFERENCE_PATH_M,
};
pub use truth::{FrameTruth, Seen};
