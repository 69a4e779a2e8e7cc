//! The wrist joint that tilts the can: Panda joint 7, its limits, and the
//! map between its angle and the can's tilt from vertical.
//!
//! The controller thinks in tilt (0 = upright, positive = lip down, the
//! paper's angle); the robot takes joint positions. The grasp puts the can
//! upright at `q7 = pi/4`, which leaves about 121 degrees of joint range for
//! tilting before the joint's upper stop.

use std::f64::consts::FRAC_PI_4;

/// Joint 7 angle at which the can stands upright (tilt 0), rad.
pub const UPRIGHT_Q7_RAD: f64 = FRAC_PI_4;

/// Panda joint 7 lower position limit, rad (Franka datasheet).
pub const Q7_MIN_RAD: f64 = -2.8973;
/// Panda joint 7 upper position limit, rad (Franka datasheet).
pub const Q7_MAX_RAD: f64 = 2.8973;
/// Panda joint 7 velocity limit, rad/s (Franka FCI).
pub const Q7_VELOCITY_LIMIT_RAD_S: f64 = 2.61;
/// Panda joint 7 acceleration limit, rad/s^2 (Franka FCI).
pub const Q7_ACCELERATION_LIMIT_RAD_S2: f64 = 20.0;
/// Panda joint 7 jerk limit, rad/s^3 (Franka FCI).
pub const Q7_JERK_LIMIT_RAD_S3: f64 = 10_000.0;

/// The can's tilt from vertical for a joint 7 angle, rad.
pub fn tilt_from_q7(q7_rad: f64) -> f64 {
    q7_rad - UPRIGHT_Q7_RAD
}

/// The joint 7 angle that gives a tilt from vertical, rad.
pub fn q7_from_tilt(tilt_rad: f64) -> f64 {
    tilt_rad + UPRIGHT_Q7_RAD
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_q7_round_trip_works() {
        assert_eq!(tilt_from_q7(UPRIGHT_Q7_RAD), 0.0);
        for tilt in [-0.3, 0.0, 0.96, 2.0] {
            assert!((tilt_from_q7(q7_from_tilt(tilt)) - tilt).abs() < 1e-15);
        }
    }

    #[test]
    fn max_pour_tilt_fits_joint_range_works() {
        // 115 degrees of tilt must stay inside joint 7's range.
        assert!(q7_from_tilt(115f64.to_radians()) < Q7_MAX_RAD);
    }
}
