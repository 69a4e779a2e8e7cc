//! Whole-system tests of pour (see `tests/`), and an in-process twin of the
//! cell for fast tuning and diagnosis: the same World, Arm, Renderer,
//! Estimator and Controller, stepped in one thread with the cell's timing
//! (1 kHz ticks, 60 Hz frames, camera latency), without shared memory.
//! `frame_tamper` drives the `frame-tamper` binary: camera faults injected
//! between pour-sim's camera and perception.
//! `render_truth` runs perception against render truth under a perturbation
//! seed (`examples/perception_truth.rs`).

pub mod cell;
pub mod faults;
pub mod frame_tamper;
pub mod render_truth;
pub mod twin;
