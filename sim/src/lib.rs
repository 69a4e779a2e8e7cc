//! `sim`: the physics of the pour (source can, stream, foam, target
//! container, spill, scale, the arm's pour joint) and the camera renderer,
//! behind the `pour-sim` binary. Pure, deterministic library code; it never
//! depends on `rt-control`, `perception` or `launch`.

pub mod arm;
pub mod camera;
pub mod can;
pub mod cell;
pub mod container;
pub mod data_files;
pub mod drink;
pub mod foam;
pub mod lamp;
pub mod perturb;
pub mod render;
pub mod scenario;
pub mod stream;
pub mod world;
