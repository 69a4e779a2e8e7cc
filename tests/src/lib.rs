//! Whole-system tests of pour (see `tests/`), and an in-process twin of the
//! cell for fast tuning and diagnosis: the same World, Arm, Renderer,
//! Estimator and Controller, stepped in one thread with the cell's timing
//! (1 kHz ticks, 60 Hz frames, camera latency), without shared memory.

pub mod cell;
pub mod faults;
pub mod twin;
