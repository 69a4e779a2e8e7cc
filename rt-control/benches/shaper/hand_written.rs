//! The hand-written tilt shaper that `rt_control::TiltShaper` used before
//! it moved to rsruckig (commit b7710c5), kept as the benchmark's
//! reference, unchanged but for the accessors it does not call; its tests went with it into git history.
//!
//! Its flaw, found by this benchmark: the root search below assumes the
//! displacement grows with `vc`; from a moving state (`a0 != 0`) it does
//! not always, and the search can settle on the slower of two roots (the
//! "reversals" figures).
//!
//! Perception updates the goal at 30-60 Hz and the PID moves it every tick;
//! the robot needs a setpoint every 1 ms that its own rate limiter accepts
//! unchanged. Each tick the shaper plans, from its current position,
//! velocity and acceleration, a fast profile to the goal (at rest) under the
//! velocity, acceleration and jerk limits, and advances one tick along it.
//! The profile is exact piecewise-constant jerk, so the
//! emitted positions are samples of one C2 curve whose jerk never exceeds
//! the limit; finite differences of such samples are weighted averages of
//! the curve's derivatives, so they respect the same limits.
//!
//! The profile is: change velocity from `(v0, a0)` to a cruise velocity
//! `vc` (ramp up / hold / ramp down acceleration), cruise, change velocity
//! from `vc` to 0. `vc` is the largest speed towards the goal, within the
//! velocity limit, whose displacement does not pass the goal; it is found by
//! a bracketing root search (the displacement grows with `vc`), ~15 profile
//! evaluations, ~1.5 us a tick in a release build. When the goal lies closer
//! than the shortest stop, `vc` has the other sign: the shaper brakes as hard
//! as it may, passes the goal, and comes back. The plan ends exactly at the
//! goal with zero velocity and acceleration, and the shaper then holds it.

use rt_control::ShaperLimits;

/// A stretch of constant jerk.
#[derive(Debug, Clone, Copy, Default)]
struct Piece {
    duration_s: f64,
    jerk_rad_s3: f64,
}

/// Distance to the goal a plan may miss by before the final landing on the
/// goal absorbs it, rad: its jump, over dt^3, is far below any jerk limit.
const ROOT_TOLERANCE_RAD: f64 = 1e-13;
/// Bound on root-finding steps (a few suffice; bisection-safe regardless).
const MAX_ROOT_STEPS: usize = 100;

/// The most pieces a plan has: 3 velocity change, 1 cruise, 3 stop.
const MAX_PIECES: usize = 7;

/// A profile to the goal, as pieces of constant jerk (fixed size).
#[derive(Debug, Clone, Copy, Default)]
struct Plan {
    pieces: [Piece; MAX_PIECES],
    len: usize,
}

impl Plan {
    fn push(&mut self, duration_s: f64, jerk_rad_s3: f64) {
        if duration_s > 0.0 && self.len < MAX_PIECES {
            self.pieces[self.len] = Piece {
                duration_s,
                jerk_rad_s3,
            };
            self.len += 1;
        }
    }

    fn pieces(&self) -> &[Piece] {
        &self.pieces[..self.len]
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
    /// The motion after `t` seconds at constant `jerk`.
    fn advance(self, t: f64, jerk: f64) -> Motion {
        Motion {
            pos: self.pos + t * (self.vel + t * (self.acc / 2.0 + t * jerk / 6.0)),
            vel: self.vel + t * (self.acc + t * jerk / 2.0),
            acc: self.acc + t * jerk,
        }
    }

    fn follow(self, pieces: &[Piece]) -> Motion {
        pieces
            .iter()
            .fold(self, |m, p| m.advance(p.duration_s, p.jerk_rad_s3))
    }
}

/// Jerk-limited setpoint shaper for the can's tilt.
#[derive(Debug, Clone)]
pub struct HandWrittenShaper {
    limits: ShaperLimits,
    dt_s: f64,
    goal_rad: f64,
    motion: Motion,
}

impl HandWrittenShaper {
    /// A shaper at rest at 0 rad, stepping `dt_s` seconds per [`HandWrittenShaper::step`].
    /// The limits and `dt_s` must be positive and finite (the controller's
    /// configuration validation ensures it).
    pub fn new(limits: ShaperLimits, dt_s: f64) -> HandWrittenShaper {
        HandWrittenShaper {
            limits,
            dt_s,
            goal_rad: 0.0,
            motion: Motion {
                pos: 0.0,
                vel: 0.0,
                acc: 0.0,
            },
        }
    }

    /// Puts the shaper at rest at `position_rad`, with that as its goal (a
    /// motion starts where the robot is).
    pub fn reset(&mut self, position_rad: f64) {
        self.goal_rad = position_rad;
        self.motion = Motion {
            pos: position_rad,
            vel: 0.0,
            acc: 0.0,
        };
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
        let plan = self.plan();
        let mut left_s = self.dt_s;
        let mut m = self.motion;
        for piece in plan.pieces() {
            let t = piece.duration_s.min(left_s);
            m = m.advance(t, piece.jerk_rad_s3);
            left_s -= t;
            if left_s <= 0.0 {
                break;
            }
        }
        if left_s > 0.0 {
            // The plan ended inside this tick: it ends at rest on the goal,
            // up to rounding, so land there exactly.
            m = Motion {
                pos: self.goal_rad,
                vel: 0.0,
                acc: 0.0,
            };
        }
        self.motion = m;
        m.pos
    }

    /// At rest exactly on the goal.
    pub fn is_settled(&self) -> bool {
        self.motion.pos == self.goal_rad && self.motion.vel == 0.0 && self.motion.acc == 0.0
    }

    /// Where the shaper comes to rest if told to stop now (the shortest
    /// jerk-limited stop), rad. A goal set here stops the can without
    /// reversing it.
    pub fn stopping_position_rad(&self) -> f64 {
        let mut plan = Plan::default();
        self.velocity_change(self.motion.vel, self.motion.acc, 0.0, &mut plan);
        self.motion.follow(plan.pieces()).pos
    }

    /// Appends the shortest pieces that take `(v0, a0)` to `(v1, 0)`:
    /// acceleration ramps towards a peak at the jerk limit, holds at most
    /// the acceleration limit, and ramps back to zero.
    fn velocity_change(&self, v0: f64, a0: f64, v1: f64, plan: &mut Plan) {
        let j = self.limits.jerk_rad_s3;
        let a_max = self.limits.acceleration_rad_s2;
        // Velocity reached by ramping the acceleration to zero at once.
        let v_ramp = v0 + a0 * a0.abs() / (2.0 * j);
        let s = if v1 >= v_ramp { 1.0 } else { -1.0 };
        // Work in the mirrored frame where the change is upwards.
        let (v0m, a0m, v1m) = (s * v0, s * a0, s * v1);
        let dv = v1m - v0m;
        let dv_at_limit = (2.0 * a_max * a_max - a0m * a0m) / (2.0 * j);
        let (a_peak, hold_s) = if dv >= dv_at_limit {
            (a_max, (dv - dv_at_limit) / a_max)
        } else {
            (((2.0 * j * dv + a0m * a0m) / 2.0).max(0.0).sqrt(), 0.0)
        };
        plan.push(((a_peak - a0m) / j).max(0.0), s * j);
        plan.push(hold_s, 0.0);
        plan.push(a_peak / j, -s * j);
    }

    /// The profile through cruise velocity `vc` (no cruise), and the goal
    /// minus where it ends.
    fn profile(&self, vc: f64) -> (Plan, f64) {
        let mut plan = Plan::default();
        let m = self.motion;
        self.velocity_change(m.vel, m.acc, vc, &mut plan);
        self.velocity_change(vc, 0.0, 0.0, &mut plan);
        let end = m.follow(plan.pieces());
        (plan, self.goal_rad - end.pos)
    }

    /// The profile to the goal: the fastest cruise velocity that ends on it.
    fn plan(&self) -> Plan {
        let v_max = self.limits.velocity_rad_s;
        let rest_up = self.profile(v_max).1;
        if rest_up >= 0.0 {
            return self.with_cruise(v_max, rest_up);
        }
        let rest_down = self.profile(-v_max).1;
        if rest_down <= 0.0 {
            return self.with_cruise(-v_max, rest_down);
        }
        // rest(vc) falls from > 0 at -v_max to < 0 at +v_max. Find its root
        // by the Illinois method: a secant step that always keeps the root
        // bracketed, and converges in a few steps on this smooth function.
        let (mut lo, mut r_lo, mut hi, mut r_hi) = (-v_max, rest_down, v_max, rest_up);
        let mut vc = 0.0;
        let mut kept_side = 0i8;
        for _ in 0..MAX_ROOT_STEPS {
            vc = (lo * r_hi - hi * r_lo) / (r_hi - r_lo);
            if !(vc > lo && vc < hi) {
                vc = 0.5 * (lo + hi);
            }
            let r = self.profile(vc).1;
            if r.abs() <= ROOT_TOLERANCE_RAD || hi - lo <= f64::EPSILON * v_max {
                break;
            }
            if r > 0.0 {
                (lo, r_lo) = (vc, r);
                if kept_side == 1 {
                    r_hi *= 0.5;
                }
                kept_side = 1;
            } else {
                (hi, r_hi) = (vc, r);
                if kept_side == -1 {
                    r_lo *= 0.5;
                }
                kept_side = -1;
            }
        }
        let (plan, rest) = self.profile(vc);
        // What the root search left over is absorbed by a short cruise when
        // its sign allows (a long one at a crawl would never end); otherwise
        // the landing on the goal takes it.
        if vc != 0.0 && rest / vc > 0.0 && rest / vc <= self.dt_s {
            self.with_cruise(vc, rest)
        } else {
            plan
        }
    }

    /// The profile through `vc` with a cruise covering `distance`.
    fn with_cruise(&self, vc: f64, distance: f64) -> Plan {
        let mut plan = Plan::default();
        let m = self.motion;
        self.velocity_change(m.vel, m.acc, vc, &mut plan);
        plan.push(distance / vc, 0.0);
        self.velocity_change(vc, 0.0, 0.0, &mut plan);
        plan
    }
}
