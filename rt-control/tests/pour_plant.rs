//! The controller against a toy plant (see `common`): whole pours, each
//! failure path, and the safety rules, checked on what the robot and the
//! launcher would see.

mod common;

use common::*;
use rt_control::{Controller, ControllerConfig, Inputs, Outputs, ShaperLimits};
use shared_types::{
    FixedName, LevelEstimate, Outcome, PourRequest, Stage, Validate, LAYOUT_VERSION,
};

/// Every emitted setpoint keeps the configured limits (what libfranka's rate
/// limiter checks) and stays in [0, max tilt].
fn assert_setpoints_within_limits(run: &Run) {
    let c = ControllerConfig::default();
    let limits = ShaperLimits {
        velocity_rad_s: c.velocity_limit_rad_s,
        acceleration_rad_s2: c.acceleration_limit_rad_s2,
        jerk_rad_s3: c.jerk_limit_rad_s3,
    };
    let mut commands = vec![0.0; 3];
    commands.extend(run.commands());
    let (v, a, j) = max_differences(&commands);
    assert!(v <= limits.velocity_rad_s + 1e-9, "velocity {v}");
    assert!(a <= limits.acceleration_rad_s2 + 1e-6, "acceleration {a}");
    assert!(j <= limits.jerk_rad_s3 + 1e-3, "jerk {j}");
    // The shaper lands on upright to within rounding (it may end a return
    // at -1e-14 rad): the same allowance as at the largest tilt.
    for t in &run.ticks {
        assert!(t.out.tilt_cmd_rad >= -1e-12 && t.out.tilt_cmd_rad <= c.max_tilt_rad + 1e-12);
    }
}

/// The tilt goal through each stretch of HoldForFoam, without repeats. The
/// retained-volume can stops pouring while held, so a foamy pour holds,
/// resumes and holds again; each hold starts where the shaper can stop.
fn hold_goals(run: &Run) -> Vec<Vec<f32>> {
    let mut holds: Vec<Vec<f32>> = Vec::new();
    let mut holding = false;
    for t in &run.ticks {
        let hold = t.out.status.stage() == Some(Stage::HoldForFoam);
        if hold {
            if !holding {
                holds.push(Vec::new());
            }
            let goals = holds.last_mut().unwrap();
            if goals.last() != Some(&t.out.status.tilt_goal_rad) {
                goals.push(t.out.status.tilt_goal_rad);
            }
        }
        holding = hold;
    }
    holds
}

/// Time from the first tick in `stage` to the first tick in Finished, s.
fn seconds_to_finished(run: &Run, from: u64) -> f64 {
    (run.first_in(Stage::Finished).expect("finished") - from) as f64 / 1e9
}

#[test]
fn pour_reaches_target_within_one_percent_works() {
    let capacity = ControllerConfig::default().capacity_level;
    let mut worst: f64 = 0.0;
    // Targets over the paper's range; cans that pour 0.25-0.75 of the cup
    // a second per radian past their lip (the 3 %/s of the approach comes
    // 7-2 degrees past it; the initial pour dumps at up to 11-33 %/s);
    // three noise seeds each.
    for (target, flow_gain, seed) in [0.3f32, 0.4, 0.6, 0.8, 0.9]
        .into_iter()
        .flat_map(|t| [0.25, 0.5, 0.75].map(|g| (t, g)))
        .flat_map(|(t, g)| [1, 2, 3].map(|s| (t, g, s)))
    {
        let run = run(&Scenario {
            target,
            flow_gain,
            seed,
            ..Scenario::default()
        });
        let error = run.final_level - f64::from(target);
        let case = format!("target {target} gain {flow_gain} seed {seed}");
        assert_eq!(run.outcome(), Outcome::Done, "{case}");
        assert_eq!(run.stage(), Stage::Finished, "{case}");
        assert!(error.abs() < 0.01, "{case}: final {}", run.final_level);
        assert!(run.max_level <= capacity, "{case}");
        assert_eq!(
            run.last().out.tilt_cmd_rad,
            0.0,
            "{case}: upright at the end"
        );
        assert_setpoints_within_limits(&run);
        assert_eq!(
            run.stages(),
            [
                Stage::Idle,
                Stage::InitialPour,
                Stage::Pouring,
                Stage::Returning,
                Stage::Settling,
                Stage::Finished
            ],
            "{case}"
        );
        assert!(run.last().out.status.level_settled(), "{case}");
        worst = if error.abs() > worst.abs() {
            error
        } else {
            worst
        };
    }
    println!("worst final level error: {worst:+.4} of the container height");
}

#[test]
fn pour_above_capacity_stops_at_capacity_works() {
    let capacity = ControllerConfig::default().capacity_level;
    for (flow_gain, seed) in [(0.25, 1), (0.5, 2), (0.75, 3)] {
        let run = run(&Scenario {
            target: 1.0,
            flow_gain,
            seed,
            ..Scenario::default()
        });
        assert_eq!(run.outcome(), Outcome::ContainerFull);
        assert!(run.max_level <= capacity, "max {}", run.max_level);
        assert!(
            run.final_level > capacity - 0.02,
            "final {}",
            run.final_level
        );
        assert_eq!(run.stage(), Stage::Finished);
    }
}

#[test]
fn pour_estimates_stop_mid_pour_times_out_upright_works() {
    let stop_ns = 6_000 * MS;
    let run = run(&Scenario {
        camera_stop_ns: Some(stop_ns),
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::PerceptionTimeout);
    assert_eq!(run.stage(), Stage::Finished);
    let config = ControllerConfig::default();
    let fresh_ns = config.estimate_fresh_ms * MS;
    let deadline_ns = config.estimate_deadline_ms * MS;
    // The last frame was captured before the camera stopped; the return
    // starts at its deadline, on the tick.
    let returning = run.first_in(Stage::Returning).unwrap();
    let last_capture = run.ticks[(returning / MS) as usize - 1].valid_age_ns;
    assert!(last_capture <= deadline_ns && last_capture > deadline_ns - 2 * MS);
    // While stale, the goal never rises and the can moves no further than
    // the shaper's shortest stop.
    let mut stale_goal: Option<f32> = None;
    for t in run.ticks.iter().filter(|t| t.t_ns > stop_ns) {
        if t.valid_age_ns > fresh_ns {
            let goal = t.out.status.tilt_goal_rad;
            if let Some(previous) = stale_goal {
                assert!(goal <= previous, "goal rose while stale");
            }
            stale_goal = Some(goal);
        }
    }
    // Upright within the deadline plus a return from the largest tilt.
    let upright_s = seconds_to_finished(&run, stop_ns);
    assert!(upright_s < 0.2 + 2.5, "{upright_s}");
    assert!((run.final_level - run.ticks[(stop_ns / MS) as usize].level) < 0.05);
    assert_setpoints_within_limits(&run);
}

#[test]
fn pour_frame_gaps_never_raise_the_goal_works() {
    // Perception drops frames in bursts (every 7th to 10th of 10): the
    // goal may only hold or fall while the newest estimate is stale, and the
    // pour still ends at the target (gaps stay under the deadline).
    let run = run(&Scenario {
        drop_frame: |i| i % 10 >= 6,
        ..Scenario::default()
    });
    let fresh_ns = ControllerConfig::default().estimate_fresh_ms * MS;
    let mut previous: Option<f32> = None;
    let mut stale_ticks = 0;
    for t in &run.ticks {
        let goal = t.out.status.tilt_goal_rad;
        let pouring = matches!(
            t.out.status.stage(),
            Some(Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam)
        );
        if pouring && t.valid_age_ns > fresh_ns {
            stale_ticks += 1;
            if let Some(p) = previous {
                assert!(
                    goal <= p + 1e-7,
                    "goal rose from {p} to {goal} on stale data"
                );
            }
        }
        previous = Some(goal);
    }
    assert!(stale_ticks > 1000, "{stale_ticks}");
    assert_eq!(run.outcome(), Outcome::Done);
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
}

/// The paper's rule: hold as soon as the foam top reaches the target (no
/// headroom). The plant's foam holds no liquid.
fn paper_hold() -> ControllerConfig {
    ControllerConfig {
        foam_headroom: 0.0,
        foam_liquid_fraction: 0.0,
        ..ControllerConfig::default()
    }
}

#[test]
fn pour_foam_above_target_holds_then_done_works() {
    let run = run(&Scenario {
        target: 0.6,
        foam_gain_s: 4.0,
        foam_tau_s: 2.0,
        config: paper_hold(),
        ..Scenario::default()
    });
    let stages = run.stages();
    assert!(stages.contains(&Stage::HoldForFoam), "{stages:?}");
    assert_eq!(run.outcome(), Outcome::Done);
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
    // Foam reached the target while the liquid was below it.
    let hold = run.first_in(Stage::HoldForFoam).unwrap();
    let at_hold = &run.ticks[(hold / MS) as usize];
    assert!(at_hold.level < 0.6 && at_hold.foam_top > 0.58);
    // Holding never raised the tilt.
    for goals in hold_goals(&run) {
        assert!(goals.windows(2).all(|w| w[1] <= w[0]), "{goals:?}");
    }
    assert_setpoints_within_limits(&run);
}

/// A pour to 0.6 that foams heavily and briefly.
fn heavy_foam_run(config: ControllerConfig) -> Run {
    run(&Scenario {
        target: 0.6,
        foam_gain_s: 8.0,
        foam_tau_s: 1.0,
        config,
        ..Scenario::default()
    })
}

#[test]
fn pour_heavy_foam_backs_off_below_the_rim_works() {
    let config = paper_hold();
    let run = heavy_foam_run(config);
    assert_eq!(run.outcome(), Outcome::Done, "{:?}", run.stages());
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
    assert!(run.max_level <= config.capacity_level);
    assert!(
        run.max_foam_top < 1.0,
        "foam over the rim: {}",
        run.max_foam_top
    );
    // Foam near the capacity backed the held tilt off, at least twice, in
    // 3-degree steps, never below the PID's floor.
    let holds = hold_goals(&run);
    let backoffs: usize = holds.iter().map(|goals| goals.len() - 1).sum();
    assert!(backoffs >= 2, "{holds:?}");
    for goals in &holds {
        for w in goals.windows(2) {
            let step = f64::from(w[0] - w[1]);
            assert!(
                (step - config.foam_backoff_rad).abs() < 1e-5
                    || f64::from(w[1]) == config.pour_min_tilt_rad,
                "{goals:?}"
            );
        }
        assert!(goals
            .iter()
            .all(|g| f64::from(*g) >= config.pour_min_tilt_rad - 1e-6));
    }
}

#[test]
fn pour_heavy_foam_slows_under_the_hold_level_works() {
    // With the default headroom the foam top has its own limit in the pour
    // law: the pour slows as the head nears it and never has to hold.
    let config = ControllerConfig {
        foam_liquid_fraction: 0.0,
        ..ControllerConfig::default()
    };
    let run = heavy_foam_run(config);
    assert_eq!(run.outcome(), Outcome::Done, "{:?}", run.stages());
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
    let hold_level = config.capacity_level - config.foam_capacity_margin;
    assert!(
        run.max_foam_top <= hold_level + 0.02,
        "foam top {} over the hold level {hold_level}",
        run.max_foam_top
    );
    assert_setpoints_within_limits(&run);
}

#[test]
fn pour_foam_settles_and_pouring_resumes_works() {
    // A burst of foam at the start of the pour, which then settles.
    let run = run(&Scenario {
        target: 0.6,
        foam_gain_s: 8.0,
        foam_tau_s: 1.0,
        foam_until_ns: 3_500 * MS,
        config: paper_hold(),
        ..Scenario::default()
    });
    assert_eq!(
        run.stages(),
        [
            Stage::Idle,
            Stage::InitialPour,
            Stage::Pouring,
            Stage::HoldForFoam,
            Stage::Pouring,
            Stage::Returning,
            Stage::Settling,
            Stage::Finished
        ]
    );
    assert_eq!(run.outcome(), Outcome::Done);
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
}

#[test]
fn pour_failed_outcomes_finish_without_settling_works() {
    // A pour that did not end as planned is over once upright: no
    // Settling, no settled level.
    for (scenario, outcome) in [
        (
            Scenario {
                abort_at_ns: Some(5_000 * MS),
                ..Scenario::default()
            },
            Outcome::Aborted,
        ),
        (
            Scenario {
                container_removed_ns: Some(6_000 * MS),
                ..Scenario::default()
            },
            Outcome::ContainerLost,
        ),
        (
            Scenario {
                camera_stop_ns: Some(6_000 * MS),
                ..Scenario::default()
            },
            Outcome::PerceptionTimeout,
        ),
    ] {
        let run = run(&scenario);
        assert_eq!(run.outcome(), outcome);
        assert!(
            run.stages().ends_with(&[Stage::Returning, Stage::Finished]),
            "{outcome:?}: {:?}",
            run.stages()
        );
        assert!(!run.last().out.status.level_settled());
        // Finished on the tick the return ends upright.
        let finished = (run.first_in(Stage::Finished).unwrap() / MS) as usize;
        assert_eq!(run.ticks[finished].out.tilt_cmd_rad, 0.0, "{outcome:?}");
        assert_eq!(
            run.ticks[finished - 1].out.status.stage(),
            Some(Stage::Returning)
        );
        assert_eq!(run.ticks[finished].out.status.outcome(), Some(outcome));
    }
}

#[test]
fn pour_no_container_fails() {
    let run = run(&Scenario {
        container_present: false,
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::NoContainer);
    assert_eq!(run.stages(), [Stage::Idle, Stage::PrePour, Stage::Finished]);
    let after_request_s = seconds_to_finished(&run, REQUEST_AT_NS);
    assert!((1.5..1.6).contains(&after_request_s), "{after_request_s}");
    assert!(run.ticks.iter().all(|t| t.out.tilt_cmd_rad == 0.0));
    assert_eq!(run.final_level, 0.1);
}

#[test]
fn pour_opaque_container_fails() {
    let run = run(&Scenario {
        container_transparent: false,
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::OpaqueContainer);
    assert!(run.ticks.iter().all(|t| t.out.tilt_cmd_rad == 0.0));
}

#[test]
fn pour_level_already_at_target_is_done_works() {
    let run = run(&Scenario {
        start_level: 0.65,
        target: 0.6,
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::Done);
    assert!(run.ticks.iter().all(|t| t.out.tilt_cmd_rad == 0.0));
    assert_eq!(run.last().out.status.pour_time_ms, 0.0);
}

#[test]
fn pour_abort_returns_upright_works() {
    let abort_ns = 5_000 * MS;
    let run = run(&Scenario {
        abort_at_ns: Some(abort_ns),
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::Aborted);
    assert_eq!(run.stage(), Stage::Finished);
    assert_eq!(run.first_in(Stage::Returning), Some(abort_ns));
    assert!(seconds_to_finished(&run, abort_ns) < 2.5);
    assert_eq!(run.last().out.tilt_cmd_rad, 0.0);
    assert_eq!(run.last().out.status.request_id, REQUEST_ID);
    assert_setpoints_within_limits(&run);
}

#[test]
fn pour_container_lost_fails() {
    let removed_ns = 6_000 * MS;
    let run = run(&Scenario {
        container_removed_ns: Some(removed_ns),
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::ContainerLost);
    let returning = run.first_in(Stage::Returning).unwrap();
    // First frame without it, + latency, + 100 ms.
    let after_ms = (returning - removed_ns) / MS;
    assert!((100..=100 + 17 + 30 + 2).contains(&after_ms), "{after_ms}");
    assert_eq!(run.last().out.tilt_cmd_rad, 0.0);
}

#[test]
fn pour_can_runs_empty_fails() {
    let run = run(&Scenario {
        target: 0.8,
        can_content: 0.3,
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::CanEmpty, "{:?}", run.stages());
    let max_tilt = ControllerConfig::default().max_tilt_rad;
    assert!(run.ticks.iter().any(|t| t.out.tilt_cmd_rad == max_tilt));
    assert!((run.final_level - 0.4).abs() < 1e-9);
    assert_eq!(run.last().out.tilt_cmd_rad, 0.0);
    // The can poured all it had: the level in the glass settles first.
    assert!(run
        .stages()
        .ends_with(&[Stage::Returning, Stage::Settling, Stage::Finished]));
}

#[test]
fn pour_arm_fault_finishes_motion_fails() {
    let fault_ns = 4_000 * MS;
    let run = run(&Scenario {
        fault_at_ns: Some(fault_ns),
        ..Scenario::default()
    });
    let at_fault = &run.ticks[(fault_ns / MS) as usize];
    assert!(at_fault.out.motion_finished);
    assert_eq!(at_fault.out.status.outcome(), Some(Outcome::RobotFault));
    assert_eq!(at_fault.out.status.stage(), Some(Stage::Finished));
    assert!(at_fault.out.status_due);
    // The command holds where the motion stopped.
    let before = &run.ticks[(fault_ns / MS) as usize - 1];
    assert_eq!(at_fault.out.tilt_cmd_rad, before.out.tilt_cmd_rad);
    assert_eq!(run.outcome(), Outcome::RobotFault);
}

#[test]
fn pour_arm_fault_recovery_returns_upright_smoothly_works() {
    // The arm stops mid-pour on a reflex and is recovered 2 s later: the
    // next motion starts where the arm is and takes the can upright.
    let fault_ns = 4_000 * MS;
    let clear_ns = 6_000 * MS;
    let run = run(&Scenario {
        fault_at_ns: Some(fault_ns),
        fault_until_ns: clear_ns,
        ..Scenario::default()
    });
    assert!(run.ticks.iter().filter(|t| t.out.motion_finished).count() == 2000);
    let after: Vec<f64> = run.ticks[(clear_ns / MS) as usize - 3..]
        .iter()
        .map(|t| t.out.tilt_cmd_rad)
        .collect();
    let (v, a, j) = max_differences(&after);
    assert!(
        v <= 1.2 + 1e-9 && a <= 6.0 + 1e-6 && j <= 300.0 + 1e-3,
        "{v} {a} {j}"
    );
    assert_eq!(run.outcome(), Outcome::RobotFault);
    assert_eq!(run.stage(), Stage::Finished);
    assert_eq!(run.last().out.tilt_cmd_rad, 0.0);
}

#[test]
fn pour_twice_in_a_row_works() {
    let run = run(&Scenario {
        target: 0.4,
        second_request: Some((20_000 * MS, 0.6)),
        ..Scenario::default()
    });
    let first_end = &run.ticks[(20_000 * MS / MS) as usize - 1];
    assert_eq!(first_end.out.status.outcome(), Some(Outcome::Done));
    assert_eq!(first_end.out.status.request_id, REQUEST_ID);
    assert!((first_end.level - 0.4).abs() < 0.01);
    assert_eq!(run.outcome(), Outcome::Done);
    assert_eq!(run.last().out.status.request_id, REQUEST_ID + 1);
    assert!((run.final_level - 0.6).abs() < 0.01, "{}", run.final_level);
    assert_setpoints_within_limits(&run);
}

#[test]
fn pour_request_while_busy_is_ignored_works() {
    let run = run(&Scenario {
        second_request: Some((3_000 * MS, 0.2)),
        ..Scenario::default()
    });
    assert_eq!(run.outcome(), Outcome::Done);
    assert!(run
        .ticks
        .iter()
        .all(|t| t.out.status.request_id == 0 || t.out.status.request_id == REQUEST_ID));
    assert!((run.final_level - 0.6).abs() < 0.01);
}

#[test]
fn pour_status_is_complete_and_periodic_works() {
    let run = run(&Scenario::default());
    let can = ControllerConfig::default().can;
    let mut last_due: Option<u64> = None;
    let mut last_stage = None;
    for t in &run.ticks {
        let s = t.out.status;
        assert_eq!(s.layout_version, LAYOUT_VERSION);
        assert_eq!(s.time_ns, T0_NS + t.t_ns);
        assert_eq!(s.validate(), Ok(()));
        let stage_changed = last_stage != Some(s.stage);
        if stage_changed {
            assert!(t.out.status_due, "stage change at {}", t.t_ns);
        }
        if t.out.status_due {
            if let Some(previous) = last_due {
                assert!(
                    t.t_ns - previous == 10 * MS || stage_changed,
                    "due at {}",
                    t.t_ns
                );
            }
            last_due = Some(t.t_ns);
        } else {
            assert!(t.t_ns - last_due.unwrap() < 10 * MS);
        }
        last_stage = Some(s.stage);
        if t.t_ns >= REQUEST_AT_NS {
            assert_eq!(s.request_id, REQUEST_ID);
        }
        if s.stage() == Some(Stage::Pouring) {
            assert!(
                s.estimate_age_ms >= 30.0 && s.estimate_age_ms < 50.0,
                "{}",
                s.estimate_age_ms
            );
            assert!((s.liquid_level as f64 - t.level).abs() < 0.02);
        }
    }
    let s = run.last().out.status;
    let max_tilt = run.commands().iter().cloned().fold(0.0, f64::max);
    assert!((f64::from(s.poured_volume_ml) - can.poured_volume_ml(max_tilt)).abs() < 0.01);
    let tilting = run
        .ticks
        .iter()
        .find(|t| t.out.tilt_cmd_rad > 0.0)
        .unwrap()
        .t_ns;
    // Pour time stops upright, when Settling starts.
    let upright = run.first_in(Stage::Settling).unwrap();
    assert!((f64::from(s.pour_time_ms) - (upright - tilting) as f64 / 1e6).abs() <= 1.0);
}

#[test]
fn pour_is_deterministic_works() {
    let a = run(&Scenario::default());
    let b = run(&Scenario::default());
    assert_eq!(a.ticks.len(), b.ticks.len());
    assert!(a.ticks.iter().zip(&b.ticks).all(|(x, y)| x.out == y.out));
}

fn one_tick(c: &mut Controller, time_ns: u64, request: Option<PourRequest>) -> Outputs {
    let mut out = Outputs::default();
    c.step(
        &Inputs {
            time_ns,
            tilt_rad: 0.0,
            arm_faults: 0,
            estimate: None,
            request,
            refused_request: None,
            fault: None,
        },
        &mut out,
    );
    out
}

#[test]
fn request_bad_target_fails() {
    let name = FixedName::new("coke").unwrap();
    for bad in [0.0f32, -0.1, 1.5, f32::NAN] {
        let mut c = Controller::new(ControllerConfig::default()).unwrap();
        one_tick(&mut c, T0_NS, None);
        let out = one_tick(
            &mut c,
            T0_NS + MS,
            Some(PourRequest::pour(3, bad, name, name)),
        );
        assert_eq!(out.status.outcome(), Some(Outcome::InvalidRequest), "{bad}");
        assert_eq!(out.status.stage(), Some(Stage::Finished));
        assert_eq!(out.status.request_id, 3);
        assert!(out.status_due);
    }
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let mut r = PourRequest::pour(4, 0.5, name, name);
    r.kind = 99;
    let out = one_tick(&mut c, T0_NS, Some(r));
    assert_eq!(out.status.outcome(), Some(Outcome::InvalidRequest));
}

#[test]
fn pour_without_any_estimate_times_out_works() {
    let name = FixedName::new("coke").unwrap();
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    one_tick(&mut c, T0_NS, Some(PourRequest::pour(1, 0.5, name, name)));
    assert_eq!(c.stage(), Stage::PrePour);
    let mut t = T0_NS;
    while c.stage() == Stage::PrePour {
        t += MS;
        let out = one_tick(&mut c, t, None);
        assert_eq!(out.tilt_cmd_rad, 0.0);
        assert_eq!(out.status.estimate_age_ms, f32::MAX);
    }
    assert_eq!(c.outcome(), Outcome::PerceptionTimeout);
    assert_eq!(c.stage(), Stage::Finished);
    assert_eq!((t - T0_NS) / MS, 151);
}

#[test]
fn first_tick_starts_where_the_arm_is_works() {
    // A controller started while the can is tilted (a restart mid-pour)
    // takes it upright, smoothly, from where it is.
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let mut out = Outputs::default();
    let mut tilt = 0.8;
    let mut commands = vec![tilt; 3];
    for k in 0..3000u64 {
        let inputs = Inputs {
            time_ns: 123 * MS + k * MS,
            tilt_rad: tilt,
            arm_faults: 0,
            estimate: Some(LevelEstimate::empty(1, 0)),
            request: None,
            refused_request: None,
            fault: None,
        };
        c.step(&inputs, &mut out);
        tilt = out.tilt_cmd_rad;
        commands.push(tilt);
    }
    let (v, a, j) = max_differences(&commands);
    assert!(v <= 1.2 + 1e-9 && a <= 6.0 + 1e-6 && j <= 300.0 + 1e-3);
    assert_eq!(tilt, 0.0);
    assert_eq!(c.stage(), Stage::Idle);
}
