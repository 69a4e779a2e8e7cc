//! Properties of the jerk-limited tilt shaper over random goal sequences,
//! checked on what the robot sees: finite differences of the emitted 1 ms
//! positions.

use proptest::prelude::*;
use rt_control::{ShaperLimits, TiltShaper, TICK_S};

const LIMITS: ShaperLimits = ShaperLimits {
    velocity_rad_s: 1.2,
    acceleration_rad_s2: 6.0,
    jerk_rad_s3: 300.0,
};

/// Rounding of positions near 2 rad, divided by dt^3, is ~1e-5 rad/s^3;
/// these tolerances are far below any limit and far above the rounding.
const VEL_TOL: f64 = 1e-9;
const ACC_TOL: f64 = 1e-6;
const JERK_TOL: f64 = 1e-3;
const POS_TOL: f64 = 1e-12;

/// Largest |finite difference| of order 1, 2, 3 over `p`, per dt^k.
fn max_differences(p: &[f64]) -> (f64, f64, f64) {
    let (mut v, mut a, mut j) = (0.0f64, 0.0f64, 0.0f64);
    for w in p.windows(4) {
        v = v.max(((w[3] - w[2]) / TICK_S).abs());
        a = a.max(((w[3] - 2.0 * w[2] + w[1]) / (TICK_S * TICK_S)).abs());
        j = j.max(((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]) / (TICK_S * TICK_S * TICK_S)).abs());
    }
    (v, a, j)
}

fn check_limits(positions: &[f64], limits: ShaperLimits) {
    let (v, a, j) = max_differences(positions);
    assert!(v <= limits.velocity_rad_s + VEL_TOL, "velocity {v}");
    assert!(
        a <= limits.acceleration_rad_s2 + ACC_TOL,
        "acceleration {a}"
    );
    assert!(j <= limits.jerk_rad_s3 + JERK_TOL, "jerk {j}");
}

/// Runs `segments` of (goal, ticks) from rest at `start`; the history starts
/// with three copies of `start` (the robot was at rest there).
fn run(start: f64, segments: &[(f64, usize)], limits: ShaperLimits) -> (TiltShaper, Vec<f64>) {
    let mut s = TiltShaper::new(limits, TICK_S);
    s.reset(start);
    let mut positions = vec![start; 3];
    for &(goal, ticks) in segments {
        s.set_goal(goal);
        for _ in 0..ticks {
            positions.push(s.step());
        }
    }
    (s, positions)
}

fn limits_strategy() -> impl Strategy<Value = ShaperLimits> {
    (0.2f64..2.3, 1.0f64..18.0, 20.0f64..9000.0).prop_map(|(v, a, j)| ShaperLimits {
        velocity_rad_s: v,
        acceleration_rad_s2: a,
        jerk_rad_s3: j,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Goals change at random moments, mid-motion included; every emitted
    /// position respects the limits, and the shaper settles exactly on the
    /// last goal.
    #[test]
    fn shaper_random_goals_respect_limits_and_settle_works(
        start in -0.5f64..2.0,
        segments in prop::collection::vec((-0.5f64..2.0, 1usize..1500), 1..10),
    ) {
        let (mut s, mut positions) = run(start, &segments, LIMITS);
        let goal = segments.last().unwrap().0;
        // 2.5 rad at 1.2 rad/s is ~2.3 s; 4 s is plenty from any state.
        for _ in 0..4000 {
            positions.push(s.step());
        }
        check_limits(&positions, LIMITS);
        prop_assert!(s.is_settled());
        prop_assert_eq!(s.position_rad(), goal);
        prop_assert_eq!(*positions.last().unwrap(), goal);
    }

    /// The same with random limits: nothing depends on the default values.
    #[test]
    fn shaper_random_limits_respect_limits_works(
        limits in limits_strategy(),
        segments in prop::collection::vec((-0.5f64..2.0, 1usize..800), 1..6),
    ) {
        let (mut s, mut positions) = run(0.0, &segments, limits);
        let goal = segments.last().unwrap().0;
        let settle_ticks = ((5.0 / limits.velocity_rad_s
            + 4.0 * limits.velocity_rad_s / limits.acceleration_rad_s2
            + 4.0 * limits.acceleration_rad_s2 / limits.jerk_rad_s3)
            / TICK_S) as usize
            + 1000;
        for _ in 0..settle_ticks {
            positions.push(s.step());
        }
        check_limits(&positions, limits);
        prop_assert!(s.is_settled());
        prop_assert_eq!(s.position_rad(), goal);
    }

    /// From rest, a constant goal is approached without passing it.
    #[test]
    fn shaper_constant_goal_no_overshoot_works(start in -0.5f64..2.0, goal in -0.5f64..2.0) {
        let (s, positions) = run(start, &[(goal, 4000)], LIMITS);
        let (lo, hi) = (start.min(goal), start.max(goal));
        for p in &positions {
            prop_assert!(*p >= lo - POS_TOL && *p <= hi + POS_TOL, "{p} outside [{lo}, {hi}]");
        }
        prop_assert!(s.is_settled());
        prop_assert_eq!(s.position_rad(), goal);
    }

    /// After a goal change mid-motion, the new goal is not passed whenever
    /// the shaper could still stop short of it (otherwise passing it is
    /// physics, and the shaper brakes as hard as it may and comes back).
    #[test]
    fn shaper_goal_change_mid_motion_no_avoidable_overshoot_works(
        first_goal in -0.5f64..2.0,
        change_after in 1usize..1200,
        goal in -0.5f64..2.0,
    ) {
        let mut s = TiltShaper::new(LIMITS, TICK_S);
        s.reset(0.3);
        s.set_goal(first_goal);
        for _ in 0..change_after {
            s.step();
        }
        let here = s.position_rad();
        let stop = s.stopping_position_rad();
        s.set_goal(goal);
        let ahead = |p: f64| if goal >= here { p - goal } else { goal - p };
        let avoidable = ahead(stop) <= 0.0;
        for _ in 0..4000 {
            let p = s.step();
            if avoidable {
                prop_assert!(ahead(p) <= POS_TOL, "passed {goal} at {p} (stop {stop})");
            }
        }
        prop_assert!(s.is_settled());
        prop_assert_eq!(s.position_rad(), goal);
    }
}

/// A 55-degree move at the default limits peaks at the velocity limit.
#[test]
fn shaper_initial_pour_move_reaches_velocity_limit_works() {
    let (_, positions) = run(0.0, &[(55f64.to_radians(), 1500)], LIMITS);
    let (v, a, j) = max_differences(&positions);
    assert!((v - 1.2).abs() < 1e-6, "{v}");
    assert!((a - 6.0).abs() < 0.01, "{a}");
    assert!(j > 250.0 && j <= 300.0 + JERK_TOL, "{j}");
}
