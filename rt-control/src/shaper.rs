//! `TiltShaper`: jerk-limited tracking of a moving tilt goal.
//!
//! Perception updates the goal at 30-60 Hz and the PID moves it every tick;
//! the robot needs a setpoint every 1 ms that its own rate limiter accepts
//! unchanged. Each tick the shaper asks Ruckig (crate `rsruckig`, one DoF on
//! the stack) for the time-optimal jerk-limited trajectory from its current
//! position, velocity and acceleration to the goal at rest, under the
//! velocity, acceleration and jerk limits, and advances one tick along it.
//! Ruckig recalculates only when the goal moved; otherwise it samples the
//! trajectory it has. Every trajectory is exact piecewise-constant jerk and
//! starts from the state where the last one was left, so the emitted
//! positions are samples of one C2 curve whose jerk never exceeds the limit;
//! finite differences of such samples are weighted averages of the curve's
//! derivatives, so they respect the same limits. When the goal lies closer
//! than the shortest stop, the trajectory brakes as hard as it may, passes
//! the goal, and comes back. It ends at rest on the goal (to Ruckig's
//! precision), where the shaper lands exactly and then holds.
//!
//! Ruckig replaced a hand-written planner whose root search could pick the
//! slower of two profiles from a moving state (BENCHMARKS.md, "Tilt shaper";
//! the old planner is the reference in `benches/shaper/`). The shortest stop
//! ([`TiltShaper::stopping_position_rad`], asked every tick while data is
//! stale) stays closed-form: it is ~20x cheaper than a Ruckig calculation,
//! and it is what the shaper falls back on should Ruckig ever refuse a
//! calculation.

use rsruckig::prelude::{
    InputParameter, OutputParameter, Ruckig, RuckigError, RuckigErrorHandler, RuckigResult,
};

/// Velocity, acceleration and jerk limits of the shaped tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaperLimits {
    /// rad/s, > 0.
    pub velocity_rad_s: f64,
    /// rad/s^2, > 0.
    pub acceleration_rad_s2: f64,
    /// rad/s^3, > 0.
    pub jerk_rad_s3: f64,
}

/// Ruckig's errors become error results, which `step` answers by braking.
/// (Ruckig formats its message before it calls the handler, so an error
/// allocates; none occurs with the finite, validated limits and goals the
/// controller gives.)
#[derive(Debug, Default, Clone)]
struct ErrorAsResult;

impl RuckigErrorHandler for ErrorAsResult {
    fn handle_validation_error(_message: &str) -> Result<(), RuckigError> {
        Ok(())
    }

    fn handle_calculator_error(_message: &str) -> Result<(), RuckigError> {
        Ok(())
    }
}

/// Position, velocity and acceleration of the shaped tilt.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Motion {
    pos: f64,
    vel: f64,
    acc: f64,
}

impl Motion {
    const fn at_rest(pos: f64) -> Motion {
        Motion {
            pos,
            vel: 0.0,
            acc: 0.0,
        }
    }

    /// The motion after `t` seconds at constant `jerk`.
    fn advance(self, t: f64, jerk: f64) -> Motion {
        Motion {
            pos: self.pos + t * (self.vel + t * (self.acc / 2.0 + t * jerk / 6.0)),
            vel: self.vel + t * (self.acc + t * jerk / 2.0),
            acc: self.acc + t * jerk,
        }
    }
}

/// The shortest stop: at most three stretches of constant jerk, as
/// `(duration_s, jerk_rad_s3)`.
type Stop = [(f64, f64); 3];

/// Jerk-limited setpoint shaper for the can's tilt.
#[derive(Debug, Clone)]
pub struct TiltShaper {
    limits: ShaperLimits,
    dt_s: f64,
    goal_rad: f64,
    motion: Motion,
    otg: Ruckig<1, ErrorAsResult>,
    input: InputParameter<1>,
    output: OutputParameter<1>,
}

impl TiltShaper {
    /// A shaper at rest at 0 rad, stepping `dt_s` seconds per [`TiltShaper::step`].
    /// The limits and `dt_s` must be positive and finite (the controller's
    /// configuration validation ensures it). Everything Ruckig needs is
    /// allocated here.
    pub fn new(limits: ShaperLimits, dt_s: f64) -> TiltShaper {
        let mut input = InputParameter::new(None);
        input.max_velocity[0] = limits.velocity_rad_s;
        input.max_acceleration[0] = limits.acceleration_rad_s2;
        input.max_jerk[0] = limits.jerk_rad_s3;
        TiltShaper {
            limits,
            dt_s,
            goal_rad: 0.0,
            motion: Motion::at_rest(0.0),
            otg: Ruckig::new(None, dt_s),
            input,
            output: OutputParameter::new(None),
        }
    }

    /// Puts the shaper at rest at `position_rad`, with that as its goal (a
    /// motion starts where the robot is).
    pub fn reset(&mut self, position_rad: f64) {
        self.goal_rad = position_rad;
        self.motion = Motion::at_rest(position_rad);
        // The trajectory Ruckig holds belongs to the old motion.
        self.otg.reset();
    }

    /// Sets the goal that the next steps head for, rad.
    pub fn set_goal(&mut self, goal_rad: f64) {
        self.goal_rad = goal_rad;
    }

    /// Advances one tick towards the goal and returns the new setpoint, rad.
    pub fn step(&mut self) -> f64 {
        if self.is_settled() {
            return self.motion.pos;
        }
        if !self.goal_rad.is_finite() {
            self.brake_one_tick();
            return self.motion.pos;
        }
        self.input.current_position[0] = self.motion.pos;
        self.input.current_velocity[0] = self.motion.vel;
        self.input.current_acceleration[0] = self.motion.acc;
        self.input.target_position[0] = self.goal_rad;
        match self.otg.update(&self.input, &mut self.output) {
            Ok(RuckigResult::Working) => {
                self.motion = Motion {
                    pos: self.output.new_position[0],
                    vel: self.output.new_velocity[0],
                    acc: self.output.new_acceleration[0],
                };
            }
            // The trajectory ended inside this tick, at rest on the goal up
            // to Ruckig's precision: land there exactly.
            Ok(RuckigResult::Finished) => self.motion = Motion::at_rest(self.goal_rad),
            // Not expected (see `ErrorAsResult`); stopping is always allowed.
            _ => self.brake_one_tick(),
        }
        self.motion.pos
    }

    /// The goal, rad.
    pub fn goal_rad(&self) -> f64 {
        self.goal_rad
    }

    /// The last setpoint, rad.
    pub fn position_rad(&self) -> f64 {
        self.motion.pos
    }

    /// Velocity of the shaped curve, rad/s.
    pub fn velocity_rad_s(&self) -> f64 {
        self.motion.vel
    }

    /// Acceleration of the shaped curve, rad/s^2.
    pub fn acceleration_rad_s2(&self) -> f64 {
        self.motion.acc
    }

    /// The limits the shaper keeps.
    pub fn limits(&self) -> ShaperLimits {
        self.limits
    }

    /// At rest exactly on the goal.
    pub fn is_settled(&self) -> bool {
        self.motion == Motion::at_rest(self.goal_rad)
    }

    /// Where the shaper comes to rest if told to stop now (the shortest
    /// jerk-limited stop), rad. A goal set here stops the can without
    /// reversing it.
    pub fn stopping_position_rad(&self) -> f64 {
        self.stop()
            .iter()
            .fold(self.motion, |m, &(t, j)| m.advance(t, j))
            .pos
    }

    /// One tick along the shortest stop, at rest where it ends.
    fn brake_one_tick(&mut self) {
        let mut left_s = self.dt_s;
        let mut m = self.motion;
        for (duration_s, jerk) in self.stop() {
            let t = duration_s.min(left_s);
            m = m.advance(t, jerk);
            left_s -= t;
        }
        self.motion = if left_s > 0.0 {
            Motion::at_rest(m.pos)
        } else {
            m
        };
    }

    /// The shortest stretches that take `(vel, acc)` to rest: acceleration
    /// ramps at the jerk limit towards a peak against the motion, holds at
    /// most the acceleration limit, and ramps back to zero.
    fn stop(&self) -> Stop {
        let j = self.limits.jerk_rad_s3;
        let a_max = self.limits.acceleration_rad_s2;
        let Motion { vel, acc, .. } = self.motion;
        // Velocity reached by ramping the acceleration to zero at once.
        let v_ramp = vel + acc * acc.abs() / (2.0 * j);
        let s = if v_ramp <= 0.0 { 1.0 } else { -1.0 };
        // Work in the mirrored frame where the change is upwards.
        let (v0m, a0m) = (s * vel, s * acc);
        let dv = -v0m;
        let dv_at_limit = (2.0 * a_max * a_max - a0m * a0m) / (2.0 * j);
        let (a_peak, hold_s) = if dv >= dv_at_limit {
            (a_max, (dv - dv_at_limit) / a_max)
        } else {
            (((2.0 * j * dv + a0m * a0m) / 2.0).max(0.0).sqrt(), 0.0)
        };
        [
            (((a_peak - a0m) / j).max(0.0), s * j),
            (hold_s, 0.0),
            (a_peak / j, -s * j),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: ShaperLimits = ShaperLimits {
        velocity_rad_s: 1.2,
        acceleration_rad_s2: 6.0,
        jerk_rad_s3: 300.0,
    };

    #[test]
    fn shaper_reaches_goal_exactly_works() {
        let mut s = TiltShaper::new(LIMITS, 1e-3);
        s.reset(0.0);
        s.set_goal(0.96);
        let mut ticks = 0;
        while !s.is_settled() {
            s.step();
            ticks += 1;
            assert!(ticks < 5000);
        }
        assert_eq!(s.position_rad(), 0.96);
        // 0.96 rad at 1.2 rad/s with 0.22 s ramps: a little over 1 s.
        assert!((1000..1100).contains(&ticks), "{ticks}");
    }

    /// A shaper `ticks` into a move from upright to 2 rad.
    fn heading_for_2_rad(ticks: usize) -> TiltShaper {
        let mut s = TiltShaper::new(LIMITS, 1e-3);
        s.reset(0.0);
        s.set_goal(2.0);
        for _ in 0..ticks {
            s.step();
        }
        s
    }

    #[test]
    fn shaper_stopping_position_stops_without_reversal_works() {
        let mut s = heading_for_2_rad(300);
        let stop = s.stopping_position_rad();
        assert!(stop > s.position_rad());
        s.set_goal(stop);
        let mut last = s.position_rad();
        for _ in 0..1000 {
            let p = s.step();
            assert!(p >= last - 1e-12 && p <= stop + 1e-12);
            last = p;
        }
        assert!(s.is_settled());
    }

    #[test]
    fn shaper_stopping_position_while_accelerating_works() {
        // Stopped during the first acceleration ramp and while the
        // acceleration is held: the closed form and Ruckig's own
        // trajectory to that goal agree, with no reversal.
        for ticks in [10, 100] {
            let mut s = heading_for_2_rad(ticks);
            assert!(s.acceleration_rad_s2() > 0.0);
            let stop = s.stopping_position_rad();
            s.set_goal(stop);
            let mut last = s.position_rad();
            for _ in 0..1000 {
                let p = s.step();
                assert!(p >= last - 1e-9 && p <= stop + 1e-9, "{p} {stop}");
                last = p;
            }
            assert!(s.is_settled());
        }
    }

    #[test]
    fn shaper_brake_reaches_rest_works() {
        // The fallback (a non-finite goal here) stops within limits.
        let mut s = heading_for_2_rad(300);
        let stop = s.stopping_position_rad();
        s.set_goal(f64::NAN);
        for _ in 0..1000 {
            s.step();
        }
        assert_eq!(s.velocity_rad_s(), 0.0);
        assert_eq!(s.acceleration_rad_s2(), 0.0);
        assert!((s.position_rad() - stop).abs() < 1e-9);
    }
}
