//! `rt-control`: the 1 kHz pour controller.
//!
//! Owns the pour state machine (the paper's Algorithm 1: pre-pour checks,
//! initial pour, PID on the level error, hold for foam, wait to observe,
//! stop and return, then the wait for the level to settle: the controller
//! decides when a pour is over), the level estimator that predicts the
//! levels every tick between perception's frames (a Kalman filter with
//! the can model's flow as input) and the older least-squares level
//! filter, the jerk-limited tilt setpoint shaper, the safety watchdogs (perception deadline, capacity limit, container lost,
//! arm faults), the controller's own cylinder model of the can for the
//! poured volume, and the map between tilt and joint 7.
//!
//! The library is pure: [`Controller::step`] takes the tick's [`Inputs`] and
//! writes its [`Outputs`], with no allocation, lock, I/O or clock of its own
//! (the robot drives the time). The IPC loop lives in the binary.
//!
//! It depends only on `shared-types`, never on `sim` or `perception`: they
//! meet only through shared memory, so the controller's model error against
//! the simulator is real.

pub mod can_model;
pub mod config;
pub mod controller;
pub mod cycle_stats;
pub mod estimate_gate;
pub mod joint;
pub mod level_estimator;
pub mod level_filter;
pub mod pending_estimates;
pub mod pour_law;
pub mod shaper;

pub use can_model::CanModel;
pub use config::{ConfigError, ControllerConfig, LevelSource, LoadError};
pub use controller::{Controller, Inputs, Outputs, TICK_S};
pub use cycle_stats::CycleStats;
pub use joint::{q7_from_tilt, tilt_from_q7, UPRIGHT_Q7_RAD};
pub use level_estimator::{EstimatorConfig, LevelEstimator, LevelNow, HISTORY_TICKS};
pub use level_filter::{LevelFilter, LevelFit, LEVEL_FILTER_CAPACITY};
pub use pending_estimates::{PendingEstimates, PENDING_CAPACITY};
pub use shaper::{ShaperLimits, TiltShaper};
