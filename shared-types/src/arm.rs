//! The arm's 1 kHz exchange: state from the robot (or pour-sim), joint
//! position command back, as a Franka does it over FCI.

use iceoryx2::prelude::*;

/// Joints of a Panda.
pub const JOINT_COUNT: usize = 7;
/// Index of the joint that tilts the can (the wrist, joint 7).
pub const POUR_JOINT: usize = 6;

/// Robot state at one 1 ms tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ArmState")]
pub struct ArmState {
    pub layout_version: u32,
    /// `FAULT_*` bits: set once the robot has stopped on a reflex.
    pub faults: u32,
    /// Tick counter of the robot clock, +1 every 1 ms.
    pub tick: u64,
    /// Robot clock, ns (`tick * 1 ms` in simulation).
    pub time_ns: u64,
    /// Measured joint positions, rad.
    pub q_rad: [f64; JOINT_COUNT],
    /// Measured joint velocities, rad/s.
    pub dq_rad_s: [f64; JOINT_COUNT],
    /// Last commanded joint positions the robot accepted, rad.
    pub q_cmd_rad: [f64; JOINT_COUNT],
    /// Commands lost in a row (not answered within the cycle).
    pub lost_commands: u32,
    pub reserved: u32,
}

impl ArmState {
    /// A commanded position outside the joint's range.
    pub const FAULT_POSITION_LIMIT: u32 = 1 << 0;
    /// A commanded velocity above the joint's limit.
    pub const FAULT_VELOCITY_LIMIT: u32 = 1 << 1;
    /// A commanded acceleration above the joint's limit.
    pub const FAULT_ACCELERATION_LIMIT: u32 = 1 << 2;
    /// A commanded jerk above the joint's limit.
    pub const FAULT_JERK_LIMIT: u32 = 1 << 3;
    /// More than the allowed number of commands lost in a row.
    pub const FAULT_COMMUNICATION: u32 = 1 << 4;
    /// Every fault bit this layout version defines.
    pub const FAULTS_KNOWN: u32 = 0b1_1111;
}

/// Joint position command for one tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ArmCommand")]
pub struct ArmCommand {
    pub layout_version: u32,
    /// The controller has finished its motion (libfranka's
    /// `motion_finished`): the robot holds the last position.
    pub motion_finished: bool,
    /// Clear a latched reflex first (libfranka's
    /// `automaticErrorRecovery`): sent by a recovery controller taking over
    /// an arm that stopped when its controller went silent.
    pub error_recovery: bool,
    pub reserved: [u8; 2],
    /// The [`ArmState::tick`] this command answers.
    pub tick: u64,
    /// Commanded joint positions, rad.
    pub q_rad: [f64; JOINT_COUNT],
}
