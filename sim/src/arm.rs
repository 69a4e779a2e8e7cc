//! The arm as the pour sees it: Panda joint 7 (index 6) follows position
//! setpoints the way Franka's internal joint controller does, every
//! commanded setpoint is checked against joint 7's limits, and a violation
//! or too many lost commands latch a fault after which the joint holds.
//!
//! The other six joints stay at the ready pose. The can is upright at
//! `q7 = pi/4` and `tilt = q7 - pi/4`.
//!
//! The checks use finite differences of the commanded positions at the 1 ms
//! packet period, like the robot's own: velocity, acceleration and jerk of
//! the command stream, not of the measured motion. A lost packet ([`Arm::hold`])
//! keeps the last setpoint; the next command is differenced over the time
//! since the last one that arrived, so a lost packet does not by itself read
//! as a step in velocity.

use std::f64::consts::FRAC_PI_4;

/// Panda ready pose, rad (joints 1..7).
pub const READY_POSE: [f64; 7] = [
    0.0,
    -FRAC_PI_4,
    0.0,
    -3.0 * FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    FRAC_PI_4,
];

/// Joint 7 angle with the can upright, rad.
pub const UPRIGHT_Q7_RAD: f64 = FRAC_PI_4;

/// Index of the pour joint (joint 7).
pub const POUR_JOINT: usize = 6;

/// Packet period of the Franka control interface, s.
pub const TICK_S: f64 = 0.001;

/// Joint 7 position limits (Panda datasheet), rad.
pub const Q7_MIN_RAD: f64 = -2.8973;
/// Joint 7 upper position limit, rad.
pub const Q7_MAX_RAD: f64 = 2.8973;
/// Joint 7 velocity limit, rad/s.
pub const Q7_MAX_VELOCITY_RAD_S: f64 = 2.61;
/// Joint 7 acceleration limit, rad/s^2.
pub const Q7_MAX_ACCELERATION_RAD_S2: f64 = 20.0;
/// Joint 7 jerk limit, rad/s^3.
pub const Q7_MAX_JERK_RAD_S3: f64 = 10_000.0;

/// More lost packets in a row than this stop the robot (FCI).
pub const MAX_LOST_IN_A_ROW: u32 = 20;

/// Fault bit: commanded position out of range (as `shared_types::ArmState`).
pub const FAULT_POSITION_LIMIT: u32 = 1 << 0;
/// Fault bit: commanded velocity over the limit.
pub const FAULT_VELOCITY_LIMIT: u32 = 1 << 1;
/// Fault bit: commanded acceleration over the limit.
pub const FAULT_ACCELERATION_LIMIT: u32 = 1 << 2;
/// Fault bit: commanded jerk over the limit.
pub const FAULT_JERK_LIMIT: u32 = 1 << 3;
/// Fault bit: too many lost commands in a row.
pub const FAULT_COMMUNICATION: u32 = 1 << 4;

/// Time constant of the joint's tracking, s. *Estimate*: Franka's joint
/// impedance controller follows a smooth setpoint stream within a few ms;
/// a critically damped second-order response with 2.5 ms stands for it.
pub const TRACKING_TAU_S: f64 = 0.0025;

/// Relative slack on the limits so that a setpoint exactly at a limit is not
/// failed by rounding in the finite differences.
const LIMIT_SLACK: f64 = 1e-9;

/// Whether `value` is within `limit` (NaN is not).
fn within(value: f64, limit: f64) -> bool {
    value.abs() <= limit * (1.0 + LIMIT_SLACK)
}

/// Joint 7 of a Panda following position commands.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    q_rad: f64,
    dq_rad_s: f64,
    target_rad: f64,
    /// Last accepted command and its finite-difference velocity and
    /// acceleration.
    last_cmd_rad: f64,
    last_cmd_v: f64,
    last_cmd_a: f64,
    /// Ticks since the last command arrived (1 when none was lost).
    ticks_since_cmd: u32,
    lost_in_a_row: u32,
    fault_bits: u32,
    time_s: f64,
}

impl Default for Arm {
    fn default() -> Self {
        Arm::new()
    }
}

impl Arm {
    /// At the ready pose, can upright, at rest.
    pub fn new() -> Arm {
        Arm::at(UPRIGHT_Q7_RAD)
    }

    /// At rest at joint 7 angle `q7_rad` (the other joints at the ready pose).
    pub fn at(q7_rad: f64) -> Arm {
        Arm {
            q_rad: q7_rad,
            dq_rad_s: 0.0,
            target_rad: q7_rad,
            last_cmd_rad: q7_rad,
            last_cmd_v: 0.0,
            last_cmd_a: 0.0,
            ticks_since_cmd: 0,
            lost_in_a_row: 0,
            fault_bits: 0,
            time_s: 0.0,
        }
    }

    /// One 1 ms tick with a fresh setpoint for joint 7. The setpoint is
    /// checked first; a violation latches the fault and the joint holds.
    pub fn command(&mut self, q7_cmd_rad: f64) {
        if self.fault_bits == 0 {
            let dt = TICK_S * f64::from(self.ticks_since_cmd + 1);
            let v = (q7_cmd_rad - self.last_cmd_rad) / dt;
            let a = (v - self.last_cmd_v) / dt;
            let j = (a - self.last_cmd_a) / dt;
            let mut bits = 0;
            if !q7_cmd_rad.is_finite() || !(Q7_MIN_RAD..=Q7_MAX_RAD).contains(&q7_cmd_rad) {
                bits |= FAULT_POSITION_LIMIT;
            }
            if !within(v, Q7_MAX_VELOCITY_RAD_S) {
                bits |= FAULT_VELOCITY_LIMIT;
            }
            if !within(a, Q7_MAX_ACCELERATION_RAD_S2) {
                bits |= FAULT_ACCELERATION_LIMIT;
            }
            if !within(j, Q7_MAX_JERK_RAD_S3) {
                bits |= FAULT_JERK_LIMIT;
            }
            if bits != 0 {
                self.latch(bits);
            } else {
                self.last_cmd_rad = q7_cmd_rad;
                self.last_cmd_v = v;
                self.last_cmd_a = a;
                self.target_rad = q7_cmd_rad;
                self.ticks_since_cmd = 0;
                self.lost_in_a_row = 0;
            }
        }
        self.advance();
    }

    /// One 1 ms tick in which no command arrived: the last setpoint stays;
    /// more than [`MAX_LOST_IN_A_ROW`] in a row latch the communication fault.
    pub fn hold(&mut self) {
        if self.fault_bits == 0 {
            self.lost_in_a_row += 1;
            self.ticks_since_cmd += 1;
            if self.lost_in_a_row > MAX_LOST_IN_A_ROW {
                self.latch(FAULT_COMMUNICATION);
            }
        }
        self.advance();
    }

    /// Clears a latched fault (the operator's error recovery), at rest where
    /// the joint is.
    pub fn recover(&mut self) {
        let t = self.time_s;
        *self = Arm::at(self.q_rad);
        self.time_s = t;
    }

    /// Joint 7 angle, rad.
    pub fn q7_rad(&self) -> f64 {
        self.q_rad
    }

    /// Joint 7 velocity, rad/s.
    pub fn dq7_rad_s(&self) -> f64 {
        self.dq_rad_s
    }

    /// Tilt of the can from vertical, rad (`q7 - pi/4`).
    pub fn tilt_rad(&self) -> f64 {
        self.q_rad - UPRIGHT_Q7_RAD
    }

    /// The setpoint the joint is following, rad.
    pub fn target_q7_rad(&self) -> f64 {
        self.target_rad
    }

    /// Last accepted command, rad.
    pub fn last_command_q7_rad(&self) -> f64 {
        self.last_cmd_rad
    }

    /// All seven joint angles, rad.
    pub fn joint_positions_rad(&self) -> [f64; 7] {
        let mut q = READY_POSE;
        q[POUR_JOINT] = self.q_rad;
        q
    }

    /// All seven joint velocities, rad/s.
    pub fn joint_velocities_rad_s(&self) -> [f64; 7] {
        let mut dq = [0.0; 7];
        dq[POUR_JOINT] = self.dq_rad_s;
        dq
    }

    /// Latched `FAULT_*` bits (0 when running).
    pub fn fault_bits(&self) -> u32 {
        self.fault_bits
    }

    /// Whether a fault is latched.
    pub fn is_faulted(&self) -> bool {
        self.fault_bits != 0
    }

    /// Lost commands in a row so far.
    pub fn lost_in_a_row(&self) -> u32 {
        self.lost_in_a_row
    }

    /// Time since construction, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    fn latch(&mut self, bits: u32) {
        // A reflex: the brakes hold the joint where it is.
        self.fault_bits |= bits;
        self.target_rad = self.q_rad;
        self.dq_rad_s = 0.0;
    }

    /// Critically damped second-order tracking of the setpoint over one
    /// tick, integrated exactly (the setpoint is constant over the tick).
    fn advance(&mut self) {
        self.time_s += TICK_S;
        if self.fault_bits != 0 {
            return;
        }
        let w = 1.0 / TRACKING_TAU_S;
        let e0 = self.q_rad - self.target_rad;
        let v0 = self.dq_rad_s;
        let b = v0 + w * e0;
        let decay = (-w * TICK_S).exp();
        let e1 = (e0 + b * TICK_S) * decay;
        let v1 = (v0 - w * b * TICK_S) * decay;
        self.q_rad = self.target_rad + e1;
        self.dq_rad_s = v1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A jerk-limited ramp to `to` at `v` rad/s (trapezoid in acceleration).
    fn smooth_ramp(arm: &mut Arm, to: f64, ticks: usize) {
        let from = arm.last_command_q7_rad();
        for k in 1..=ticks {
            let s = k as f64 / ticks as f64;
            // Smoothstep of degree 7: zero velocity, acceleration, jerk at ends.
            let p = s * s * s * s * (35.0 - 84.0 * s + 70.0 * s * s - 20.0 * s * s * s);
            arm.command(from + (to - from) * p);
        }
    }

    #[test]
    fn arm_tracks_smooth_setpoints_works() {
        let mut arm = Arm::new();
        smooth_ramp(&mut arm, UPRIGHT_Q7_RAD + 1.0, 2000);
        assert_eq!(arm.fault_bits(), 0);
        for _ in 0..50 {
            arm.command(UPRIGHT_Q7_RAD + 1.0);
        }
        assert!((arm.tilt_rad() - 1.0).abs() < 1e-6);
        assert_eq!(arm.joint_positions_rad()[0..6], READY_POSE[0..6]);
    }

    #[test]
    fn arm_step_command_latches_fault_fails() {
        let mut arm = Arm::new();
        arm.command(UPRIGHT_Q7_RAD + 0.1);
        assert_ne!(arm.fault_bits() & FAULT_VELOCITY_LIMIT, 0);
        assert_ne!(arm.fault_bits() & FAULT_ACCELERATION_LIMIT, 0);
        assert_ne!(arm.fault_bits() & FAULT_JERK_LIMIT, 0);
        let q = arm.q7_rad();
        for _ in 0..100 {
            arm.command(UPRIGHT_Q7_RAD + 0.1);
        }
        assert_eq!(arm.q7_rad(), q);
    }

    #[test]
    fn arm_position_limit_fails() {
        let mut arm = Arm::at(Q7_MAX_RAD);
        arm.command(Q7_MAX_RAD + 1e-6);
        assert_ne!(arm.fault_bits() & FAULT_POSITION_LIMIT, 0);
    }

    #[test]
    fn arm_lost_commands_latch_communication_fails() {
        let mut arm = Arm::new();
        for _ in 0..MAX_LOST_IN_A_ROW {
            arm.hold();
        }
        assert_eq!(arm.fault_bits(), 0);
        arm.command(UPRIGHT_Q7_RAD);
        for _ in 0..=MAX_LOST_IN_A_ROW {
            arm.hold();
        }
        assert_eq!(arm.fault_bits(), FAULT_COMMUNICATION);
    }

    #[test]
    fn arm_lost_command_while_moving_works() {
        let mut arm = Arm::new();
        // Accelerate gently to 0.5 rad/s, lose one packet, carry on.
        let mut q = UPRIGHT_Q7_RAD;
        let mut v = 0.0;
        for k in 0..2000 {
            v = (v + 5.0 * TICK_S).min(0.5);
            q += v * TICK_S;
            if k == 1500 {
                arm.hold();
            } else {
                arm.command(q);
            }
        }
        assert_eq!(arm.fault_bits(), 0);
    }
}
