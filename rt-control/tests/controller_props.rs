//! Properties of the whole `Controller` over arbitrary input sequences,
//! checked on what the robot sees: every commanded tilt and its finite
//! differences at 1 ms (velocity, acceleration, jerk) stay inside the
//! position range `[0, max_tilt]`, the shaper's comfort limits and Panda
//! joint 7's limits, whatever perception, the operator and the arm do.
//!
//! The inputs model what can reach `Controller::step` (the IPC loop has
//! validated every sample, so no NaN or out-of-range value arrives): levels
//! from a toy plant, valid but wild levels, persistent jumps, repeated and
//! out-of-order frames, a perception restart, container flicker (absent,
//! opaque, occluded), camera gaps of seconds, latency spikes, pour requests,
//! refused requests and aborts at random ticks, arm faults (after which the
//! operator may have moved the arm), and robot clock gaps.
//!
//! The documented exceptions: a motion that starts outside `[0, max_tilt]`
//! may command tilts between its start and the range; the motion after an
//! arm fault starts where the arm is (from rest there), so the differences
//! are checked per motion, not across a fault.

mod common;

use common::{lip_angle_rad, Noise, MS, T0_NS};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rt_control::joint::{
    q7_from_tilt, Q7_ACCELERATION_LIMIT_RAD_S2, Q7_JERK_LIMIT_RAD_S3, Q7_MAX_RAD, Q7_MIN_RAD,
    Q7_VELOCITY_LIMIT_RAD_S,
};
use rt_control::{Controller, ControllerConfig, Inputs, Outputs, ShaperLimits, TICK_S};
use shared_types::{ArmState, FixedName, LevelEstimate, Outcome, PourRequest, Stage};
use std::collections::VecDeque;

/// Rounding of positions near 2 rad, divided by dt^k, is ~1e-6 rad/s^3 at
/// most; these tolerances are far below any limit and far above it.
const POS_TOL_RAD: f64 = 1e-9;
const VEL_TOL: f64 = 1e-9;
const ACC_TOL: f64 = 1e-6;
const JERK_TOL: f64 = 1e-3;

/// Perception's usual latency, ns (as the toy plant in `common`).
const LATENCY_NS: u64 = 30 * MS;
/// Settling time of the toy plant's head, s.
const FOAM_TAU_S: f64 = 2.0;
/// The first pour request, ms after the first tick.
const FIRST_REQUEST_MS: u64 = 100;

/// What the camera and perception deliver for one frame.
#[derive(Debug, Clone, Copy)]
enum Frame {
    /// The plant's level and head (plus any jump so far), with noise.
    Plant,
    /// A valid level anywhere in the allowed range.
    Wild { liquid: f32, foam: f32 },
    /// From this frame on, the plant's level reads this much off.
    Jump { offset: f32 },
    /// The previous estimate again (same sequence number).
    Repeat,
    /// An older estimate (lower sequence number, older capture).
    OutOfOrder { back: u64 },
    /// Perception restarted: sequence numbers start again at 1.
    Restart,
    /// Container seen, level not (occluded).
    Occluded,
    /// Container not seen.
    NoContainer,
    /// An opaque container.
    Opaque,
    /// The camera delivers nothing for this long, ms.
    Gap { ms: u64 },
    /// This frame (and the ones queued behind it) arrives this much late, ms.
    LatencySpike { ms: u64 },
}

/// What the operator, the IPC loop or the arm does at one tick.
#[derive(Debug, Clone, Copy)]
enum Event {
    Pour {
        target: f32,
    },
    Abort,
    /// A request that failed validation in the IPC loop.
    Refused,
    /// The arm stops on a reflex for `ms`; when the faults clear, the
    /// operator has moved it by `moved_rad`.
    Fault {
        ms: u64,
        moved_rad: f64,
    },
    /// The robot clock jumps by this many ms (beyond libfranka's catch-up).
    ClockGap {
        ms: u64,
    },
}

/// A frame that is not the plant's.
fn disturbance_strategy() -> impl Strategy<Value = Frame> {
    prop_oneof![
        2 => (0.0f32..1.4, 0.0f32..0.6).prop_map(|(liquid, foam)| Frame::Wild { liquid, foam }),
        1 => (-0.5f32..0.5).prop_map(|offset| Frame::Jump { offset }),
        2 => Just(Frame::Repeat),
        2 => (1u64..6).prop_map(|back| Frame::OutOfOrder { back }),
        1 => Just(Frame::Restart),
        2 => Just(Frame::Occluded),
        2 => Just(Frame::NoContainer),
        1 => Just(Frame::Opaque),
        1 => (50u64..3000).prop_map(|ms| Frame::Gap { ms }),
        1 => (40u64..1000).prop_map(|ms| Frame::LatencySpike { ms }),
    ]
}

fn event_strategy() -> impl Strategy<Value = Event> {
    prop_oneof![
        3 => (0.01f32..=1.0).prop_map(|target| Event::Pour { target }),
        2 => Just(Event::Abort),
        1 => Just(Event::Refused),
        2 => (1u64..1500, -0.3f64..0.3).prop_map(|(ms, moved_rad)| Event::Fault { ms, moved_rad }),
        1 => (21u64..200).prop_map(|ms| Event::ClockGap { ms }),
    ]
}

/// One case: the arm's starting tilt, the camera's frame period, the
/// target of the first request, how much head the drink makes, the frames
/// that are not the plant's (by frame index), timed events, the length.
#[derive(Debug, Clone)]
struct Script {
    start_tilt_rad: f64,
    frame_period_ms: u64,
    first_target: f32,
    /// Head made per unit of level rate, s (0: water; 4: a soda's).
    foam_gain_s: f64,
    disturbances: Vec<(u64, Frame)>,
    events: Vec<(u64, Event)>,
    duration_ms: u64,
}

fn script_strategy(duration_ms: u64) -> impl Strategy<Value = Script> {
    (
        // Mostly upright; sometimes outside the pouring range, inside the
        // joint's (the documented exception).
        prop_oneof![3 => Just(0.0f64), 1 => -0.3f64..2.1],
        prop_oneof![Just(17u64), Just(25), Just(33)],
        0.05f32..=1.0,
        prop_oneof![Just(0.0f64), 0.0f64..6.0],
        // From a clean pour to one disturbed every few frames.
        prop::collection::vec((0..duration_ms / 17, disturbance_strategy()), 0..40),
        prop::collection::vec((0..duration_ms, event_strategy()), 0..8),
    )
        .prop_map(
            move |(
                start_tilt_rad,
                frame_period_ms,
                first_target,
                foam_gain_s,
                mut disturbances,
                mut events,
            )| {
                disturbances.sort_by_key(|(frame, _)| *frame);
                events.sort_by_key(|(at_ms, _)| *at_ms);
                Script {
                    start_tilt_rad,
                    frame_period_ms,
                    first_target,
                    foam_gain_s,
                    disturbances,
                    events,
                    duration_ms,
                }
            },
        )
}

fn limits_strategy() -> impl Strategy<Value = ShaperLimits> {
    // The ranges `ControllerConfig::validate` allows (up to 90 % of joint 7's).
    (0.05f64..2.349, 0.5f64..18.0, 20.0f64..9000.0).prop_map(|(v, a, j)| ShaperLimits {
        velocity_rad_s: v,
        acceleration_rad_s2: a,
        jerk_rad_s3: j,
    })
}

/// Checks every commanded tilt of one motion against the limits.
struct Checker {
    limits: ShaperLimits,
    max_tilt_rad: f64,
    /// The last three setpoints of this motion, oldest first.
    history: [f64; 3],
    low_rad: f64,
    high_rad: f64,
    /// Setpoints checked, over all motions.
    checked: u64,
}

impl Checker {
    fn new(config: &ControllerConfig) -> Checker {
        Checker {
            limits: config.shaper_limits(),
            max_tilt_rad: config.max_tilt_rad,
            history: [0.0; 3],
            low_rad: 0.0,
            high_rad: 0.0,
            checked: 0,
        }
    }

    /// A motion starts from rest where the arm is.
    fn start(&mut self, arm_tilt_rad: f64) {
        self.history = [arm_tilt_rad; 3];
        self.low_rad = arm_tilt_rad.min(0.0);
        self.high_rad = arm_tilt_rad.max(self.max_tilt_rad);
    }

    fn check(&mut self, t_ms: u64, cmd: f64) -> Result<(), TestCaseError> {
        let [p0, p1, p2] = self.history;
        let v = ((cmd - p2) / TICK_S).abs();
        let a = ((cmd - 2.0 * p2 + p1) / (TICK_S * TICK_S)).abs();
        let j = ((cmd - 3.0 * p2 + 3.0 * p1 - p0) / TICK_S.powi(3)).abs();
        prop_assert!(
            cmd >= self.low_rad - POS_TOL_RAD && cmd <= self.high_rad + POS_TOL_RAD,
            "t {t_ms} ms: tilt {cmd} outside [{}, {}]",
            self.low_rad,
            self.high_rad
        );
        let q7 = q7_from_tilt(cmd);
        prop_assert!(
            (Q7_MIN_RAD..=Q7_MAX_RAD).contains(&q7),
            "t {t_ms} ms: q7 {q7}"
        );
        let l = self.limits;
        for (what, x, comfort, joint, tol) in [
            (
                "velocity",
                v,
                l.velocity_rad_s,
                Q7_VELOCITY_LIMIT_RAD_S,
                VEL_TOL,
            ),
            (
                "acceleration",
                a,
                l.acceleration_rad_s2,
                Q7_ACCELERATION_LIMIT_RAD_S2,
                ACC_TOL,
            ),
            ("jerk", j, l.jerk_rad_s3, Q7_JERK_LIMIT_RAD_S3, JERK_TOL),
        ] {
            prop_assert!(
                x <= comfort.min(joint) + tol,
                "t {t_ms} ms: {what} {x} over {comfort} (joint 7: {joint})"
            );
        }
        self.history = [p1, p2, cmd];
        self.checked += 1;
        Ok(())
    }
}

/// What a run showed, for the checks that the script did something.
struct Summary {
    checked: u64,
    /// Stages seen, as bits `1 << Stage as u32`.
    stages: u32,
    max_tilt_rad: f64,
    last_outcome: Outcome,
}

/// Runs `script` through a controller with `config` and a toy plant,
/// checking every tick.
fn run_script(script: &Script, config: ControllerConfig) -> Result<Summary, TestCaseError> {
    let mut controller = Controller::new(config).expect("valid config");
    let mut checker = Checker::new(&config);
    let mut noise = Noise::new(script.disturbances.len() as u64 + 1);
    let (name, cup) = (
        FixedName::new("coke").unwrap(),
        FixedName::new("cup").unwrap(),
    );

    // Plant: the arm follows the command (stiff position control); the can
    // pours while the tilt is past its lip angle.
    let mut tilt = script.start_tilt_rad;
    let (mut level, mut in_can, mut foam) = (0.1f64, 1.0f64, 0.0f64);
    // Camera and perception.
    let mut disturbances = script.disturbances.iter().peekable();
    let mut frame_index = 0u64;
    let mut next_capture_ms = 0u64;
    let mut seq = 0u64;
    let mut offset = 0.0f32;
    let mut spike_ns = 0u64;
    let mut queue: VecDeque<(u64, LevelEstimate)> = VecDeque::new();
    let mut history: VecDeque<LevelEstimate> = VecDeque::new();
    let mut delivered: Option<LevelEstimate> = None;
    // Events.
    let mut events = script.events.iter().peekable();
    let mut request_id = 1u64;
    let mut fault_until_ms: Option<(u64, f64)> = None;
    let mut clock_ns = T0_NS;
    let mut in_motion = false;
    let mut out = Outputs::default();
    let mut max_tilt = tilt;
    let mut stages = 0u32;

    for t_ms in 0..=script.duration_ms {
        clock_ns += MS;
        let now = clock_ns;
        let rate = 0.5 * (tilt - lip_angle_rad(in_can, 1.0)).max(0.0);
        let rise = (rate * TICK_S).min(in_can);
        in_can -= rise;
        level += rise;
        foam += (script.foam_gain_s * rate - foam / FOAM_TAU_S) * TICK_S;

        if t_ms >= next_capture_ms {
            next_capture_ms = t_ms + script.frame_period_ms;
            let mut frame = Frame::Plant;
            while let Some((_, f)) = disturbances.next_if(|(i, _)| *i <= frame_index) {
                frame = *f;
            }
            frame_index += 1;
            let mut e = LevelEstimate::empty(seq + 1, now);
            e.container_present = true;
            e.container_transparent = true;
            e.flags = LevelEstimate::FLAG_LEVEL_VALID;
            e.confidence = 0.9;
            let plant_level =
                ((level as f32 + offset) + 0.002 * noise.next() as f32).clamp(0.0, 1.4);
            e.liquid_level = plant_level;
            e.foam_top_level = plant_level;
            match frame {
                Frame::Plant => e.foam_top_level = (plant_level + foam as f32).min(1.4),
                Frame::Wild { liquid, foam } => {
                    e.liquid_level = liquid;
                    e.foam_top_level = (liquid + foam).min(1.4);
                }
                Frame::Jump { offset: o } => {
                    offset = o;
                    let l = (level as f32 + offset).clamp(0.0, 1.4);
                    e.liquid_level = l;
                    e.foam_top_level = l;
                }
                Frame::Restart => e.frame_seq = 1,
                Frame::Occluded => e.flags = LevelEstimate::FLAG_OCCLUDED,
                Frame::NoContainer => {
                    e.flags = 0;
                    e.container_present = false;
                    e.container_transparent = false;
                }
                Frame::Opaque => {
                    e.flags = 0;
                    e.container_transparent = false;
                }
                Frame::Gap { ms } => next_capture_ms = t_ms + ms,
                Frame::LatencySpike { ms } => spike_ns = ms * MS,
                Frame::Repeat | Frame::OutOfOrder { .. } => {}
            }
            let send = match frame {
                Frame::Repeat => history.back().copied(),
                Frame::OutOfOrder { back } => history
                    .len()
                    .checked_sub(1 + back as usize)
                    .map(|i| history[i]),
                Frame::Gap { .. } => None,
                _ => {
                    seq = e.frame_seq;
                    history.push_back(e);
                    if history.len() > 8 {
                        history.pop_front();
                    }
                    Some(e)
                }
            };
            if let Some(e) = send {
                // Perception hands estimates on in order: a late one holds
                // back the ones behind it.
                let due = (now + LATENCY_NS + spike_ns).max(queue.back().map_or(0, |q| q.0));
                queue.push_back((due, e));
            }
            spike_ns = 0;
        }
        while queue.front().is_some_and(|(at, _)| *at <= now) {
            delivered = queue.pop_front().map(|q| q.1);
        }

        let (mut request, mut refused_request) = (None, None);
        if t_ms == FIRST_REQUEST_MS {
            request = Some(PourRequest::pour(
                request_id,
                script.first_target,
                name,
                cup,
            ));
        }
        while let Some((_, event)) = events.next_if(|(at, _)| *at == t_ms) {
            match *event {
                Event::Pour { target } => {
                    request_id += 1;
                    request = Some(PourRequest::pour(request_id, target, name, cup));
                }
                Event::Abort => request = Some(PourRequest::abort(request_id)),
                Event::Refused => {
                    request_id += 1;
                    refused_request = Some(request_id);
                }
                Event::Fault { ms, moved_rad } => {
                    fault_until_ms.get_or_insert((t_ms + ms, moved_rad));
                }
                Event::ClockGap { ms } => clock_ns += ms * MS,
            }
        }
        let faults = match fault_until_ms {
            Some((until, moved_rad)) if t_ms >= until => {
                // Recovered: the operator may have moved the arm, within
                // the joint's range.
                tilt = (tilt + moved_rad).clamp(-0.3, 2.1);
                fault_until_ms = None;
                0
            }
            Some(_) => ArmState::FAULT_VELOCITY_LIMIT,
            None => 0,
        };

        let inputs = Inputs {
            time_ns: clock_ns,
            tilt_rad: tilt,
            arm_faults: faults,
            estimate: delivered,
            request,
            refused_request,
            fault: None,
        };
        controller.step(&inputs, &mut out);
        stages |= 1 << controller.stage() as u32;
        if out.motion_finished {
            // The robot holds and ignores the command; the next motion
            // starts afresh where the arm is.
            in_motion = false;
            continue;
        }
        if !in_motion {
            checker.start(tilt);
            in_motion = true;
        }
        checker.check(t_ms, out.tilt_cmd_rad)?;
        tilt = out.tilt_cmd_rad;
        max_tilt = max_tilt.max(tilt);
    }
    Ok(Summary {
        checked: checker.checked,
        stages,
        max_tilt_rad: max_tilt,
        last_outcome: controller.outcome(),
    })
}

/// `cases` cases; a failure is kept beside this file, as `shaper_props`'s.
fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(200))]

    /// Default configuration: every setpoint inside the limits.
    #[test]
    fn controller_arbitrary_inputs_setpoints_within_limits_works(
        script in script_strategy(12_000),
    ) {
        let summary = run_script(&script, ControllerConfig::default())?;
        prop_assert!(summary.checked > 0);
    }
}

proptest! {
    #![proptest_config(config(48))]

    /// The same with random shaper limits, up to the 90 % of joint 7's that
    /// the configuration allows: nothing depends on the default values.
    #[test]
    fn controller_arbitrary_inputs_random_limits_within_limits_works(
        limits in limits_strategy(),
        script in script_strategy(8_000),
    ) {
        let config = ControllerConfig {
            velocity_limit_rad_s: limits.velocity_rad_s,
            acceleration_limit_rad_s2: limits.acceleration_rad_s2,
            jerk_limit_rad_s3: limits.jerk_rad_s3,
            ..ControllerConfig::default()
        };
        let summary = run_script(&script, config)?;
        prop_assert!(summary.checked > 0);
    }
}

/// The harness is not vacuous: with plant frames only and no events, the
/// script pours to the target and brings the can back.
#[test]
fn controller_props_harness_pours_works() {
    let script = Script {
        start_tilt_rad: 0.0,
        frame_period_ms: 17,
        first_target: 0.6,
        foam_gain_s: 4.0,
        disturbances: Vec::new(),
        events: Vec::new(),
        duration_ms: 40_000,
    };
    let summary = run_script(&script, ControllerConfig::default()).unwrap();
    assert_eq!(summary.last_outcome, Outcome::Done);
    assert!(summary.max_tilt_rad > ControllerConfig::default().initial_tilt_rad - 1e-9);
    assert_eq!(summary.checked, 40_001);
    for stage in [
        Stage::InitialPour,
        Stage::Pouring,
        Stage::Returning,
        Stage::Settling,
    ] {
        assert!(summary.stages & (1 << stage as u32) != 0, "{stage:?}");
    }
}
