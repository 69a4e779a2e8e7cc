//! The controller against scripted frames, tick by tick.

use super::upright::TOP_UP_UNDER_FLOW_RAD;
use super::*;
use crate::level_estimator::EstimatorConfig;
use shared_types::{FixedName, Validate};

const MS: u64 = NS_PER_MS;

fn estimate(seq: u64, capture_ns: u64, level: f32) -> LevelEstimate {
    LevelEstimate::seen(seq, capture_ns, level, level)
}

fn tick(
    c: &mut Controller,
    time_ns: u64,
    estimate: Option<LevelEstimate>,
    request: Option<PourRequest>,
) -> Outputs {
    let inputs = Inputs {
        time_ns,
        tilt_rad: c.shaper().position_rad(),
        arm_faults: 0,
        estimate,
        request,
        refused_request: None,
        fault: None,
    };
    step(c, &inputs)
}

fn step(c: &mut Controller, inputs: &Inputs) -> Outputs {
    let mut out = Outputs::default();
    c.step(inputs, &mut out);
    out
}

#[test]
fn outputs_default_status_validates_works() {
    assert_eq!(Outputs::default().status.validate(), Ok(()));
}

#[test]
fn abort_while_idle_is_ignored_works() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let out = tick(&mut c, 0, None, Some(PourRequest::abort(9)));
    assert_eq!(out.status.stage(), Some(Stage::Idle));
    assert_eq!(out.status.outcome(), Some(Outcome::Pending));
    assert_eq!(out.status.request_id, 0);
}

#[test]
fn new_pour_starts_initial_pour_on_fresh_estimate_works() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let name = FixedName::new("water").unwrap();
    let e = estimate(1, 1_000 * MS, 0.2);
    tick(&mut c, 1_010 * MS, Some(e), None);
    let out = tick(
        &mut c,
        1_011 * MS,
        Some(e),
        Some(PourRequest::pour(5, 0.5, name, name)),
    );
    assert_eq!(out.status.stage(), Some(Stage::InitialPour));
    assert!(out.status_due);
    assert_eq!(out.status.request_id, 5);
    assert!(out.tilt_cmd_rad > 0.0);
    assert!((out.status.estimate_age_ms - 11.0).abs() < 1e-3);
    assert_eq!(c.target_level(), 0.5);
}

#[test]
fn target_above_capacity_is_cut_works() {
    let config = ControllerConfig::default();
    let mut c = Controller::new(config).unwrap();
    let name = FixedName::new("water").unwrap();
    tick(&mut c, 0, None, Some(PourRequest::pour(5, 1.0, name, name)));
    assert_eq!(
        c.target_level(),
        config.capacity_level - config.capacity_margin
    );
}

/// Frame k is captured at k * 17 ms and arrives 30 ms later.
fn foam_frame(ms: u64, liquid: f32, foam: f32) -> LevelEstimate {
    let k = (ms - 30) / 17;
    let mut e = estimate(k + 1, k * 17 * MS, liquid);
    e.foam_top_level = foam;
    e
}

/// A controller under `config` that has just been asked to pour to
/// `target`, with the first frame showing `liquid` under foam at `foam`.
fn foamy_pour(config: ControllerConfig, target: f32, liquid: f32, foam: f32) -> Controller {
    let mut c = Controller::new(config).unwrap();
    let name = FixedName::new("beer").unwrap();
    let request = PourRequest::pour(1, target, name, name);
    tick(
        &mut c,
        30 * MS,
        Some(foam_frame(30, liquid, foam)),
        Some(request),
    );
    c
}

#[test]
fn foam_above_target_under_headroom_pours_on_works() {
    // Liquid 0.5 under a head up to 0.66, target 0.6: the head fits in
    // the glass and the settled level (0.516) is short: pour on.
    let mut c = foamy_pour(ControllerConfig::default(), 0.6, 0.5, 0.66);
    for ms in 31..500u64 {
        tick(&mut c, ms * MS, Some(foam_frame(ms, 0.5, 0.66)), None);
        assert!(
            !matches!(c.stage(), Stage::HoldForFoam | Stage::SettleWait),
            "{ms} ms"
        );
    }
    assert!(
        matches!(c.stage(), Stage::InitialPour | Stage::Pouring),
        "{:?}",
        c.stage()
    );
}

/// A pour at `target` whose frames show the liquid at `liquid` under
/// foam at `foam_high`, then at `foam_low` from `switch_ms` on: it must
/// hold at once; returns when it went back to `Pouring`.
fn hold_then_resume_ms(
    config: ControllerConfig,
    target: f32,
    liquid: f32,
    (foam_high, foam_low): (f32, f32),
    switch_ms: u64,
) -> u64 {
    let mut c = Controller::new(config).unwrap();
    let name = FixedName::new("coke").unwrap();
    let request = PourRequest::pour(1, target, name, name);
    let frame = |ms: u64| {
        let foam = if ms < switch_ms { foam_high } else { foam_low };
        foam_frame(ms, liquid, foam)
    };
    tick(&mut c, 30 * MS, Some(frame(30)), Some(request));
    tick(&mut c, 31 * MS, Some(frame(31)), None);
    assert_eq!(c.stage(), Stage::HoldForFoam);
    for ms in 32..switch_ms + 4_000 {
        tick(&mut c, ms * MS, Some(frame(ms)), None);
        if c.stage() != Stage::HoldForFoam {
            assert_eq!(c.stage(), Stage::Pouring);
            return ms;
        }
    }
    panic!("still holding");
}

#[test]
fn foam_hold_with_liquid_near_target_resumes_works() {
    // The paper's rule (no headroom). The liquid 0.5 % short of the
    // target and not rising (the can has drained to its lip at the held
    // tilt), the foam settled to just above it: the foam can never fall
    // the full hysteresis (1 %) below the target, and the hold must
    // still end.
    let config = ControllerConfig {
        foam_headroom: 0.0,
        foam_liquid_fraction: 0.0,
        ..ControllerConfig::default()
    };
    let resumed_ms = hold_then_resume_ms(config, 0.6, 0.595, (0.65, 0.597), 2_000);
    // Once the foam fit has settled (one 300 ms window after the change).
    assert!((2_000..2_400).contains(&resumed_ms), "{resumed_ms}");
}

#[test]
fn foam_near_capacity_holds_then_resumes_works() {
    // Target 0.8, liquid 0.7 under a head up to the capacity's margin
    // (0.89): hold; the head sinks to 0.85: pour on.
    let config = ControllerConfig::default();
    let resumed_ms = hold_then_resume_ms(config, 0.8, 0.7, (0.9, 0.85), 1_000);
    assert!((1_000..1_400).contains(&resumed_ms), "{resumed_ms}");
}

#[test]
fn foam_settled_level_at_target_is_done_works() {
    // The liquid 0.4 % short under a head of 6 % that does not come
    // down (beer): a tenth of the head is liquid, so the glass is at the
    // target. The can waits, backed off, for the head, and finishes on
    // the settled level once the wait is over.
    let config = ControllerConfig::default();
    let mut c = foamy_pour(config, 0.6, 0.596, 0.656);
    let mut done_ms = None;
    for ms in 31..12_000u64 {
        let out = tick(&mut c, ms * MS, Some(foam_frame(ms, 0.596, 0.656)), None);
        if c.outcome() == Outcome::Done {
            done_ms = Some(ms);
            break;
        }
        if ms > 100 {
            assert_eq!(c.stage(), Stage::SettleWait, "{ms} ms");
            assert_eq!(out.status.stage(), Some(Stage::SettleWait));
            assert!(out.status.tilt_goal_rad as f64 <= config.pour_min_tilt_rad + 1e-6);
        }
    }
    let done_ms = done_ms.expect("the pour ends");
    let wait_ms = config.foam_settle_wait_ms;
    assert!((wait_ms..wait_ms + 500).contains(&done_ms), "{done_ms}");
}

#[test]
fn foam_settles_short_of_target_tops_up_works() {
    // At the target under a 6 % head that then collapses, leaving the
    // liquid 1 % short: the can tops up.
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let name = FixedName::new("coke").unwrap();
    let request = PourRequest::pour(1, 0.6, name, name);
    let frame = |ms: u64| {
        if ms < 2_000 {
            foam_frame(ms, 0.596, 0.656)
        } else {
            foam_frame(ms, 0.59, 0.59)
        }
    };
    tick(&mut c, 30 * MS, Some(frame(30)), Some(request));
    let mut resumed_ms = None;
    for ms in 31..6_000u64 {
        tick(&mut c, ms * MS, Some(frame(ms)), None);
        if ms > 100 && c.stage() == Stage::Pouring {
            resumed_ms = Some(ms);
            break;
        }
    }
    let resumed_ms = resumed_ms.expect("tops up");
    assert!((2_000..2_500).contains(&resumed_ms), "{resumed_ms}");
    assert_eq!(c.outcome(), Outcome::Pending);
}

#[test]
fn foam_without_liquid_share_is_not_done_works() {
    // The same glass with no liquid counted in the head: 0.4 % short,
    // not done at once.
    let config = ControllerConfig {
        foam_liquid_fraction: 0.0,
        ..ControllerConfig::default()
    };
    let mut c = foamy_pour(config, 0.6, 0.596, 0.656);
    for ms in 31..200u64 {
        tick(&mut c, ms * MS, Some(foam_frame(ms, 0.596, 0.656)), None);
    }
    assert_eq!(c.outcome(), Outcome::Pending);
}

#[test]
fn perception_restart_is_accepted_works() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    tick(&mut c, 100 * MS, Some(estimate(500, 90 * MS, 0.3)), None);
    // Same frame again, and an older one: no news.
    tick(&mut c, 101 * MS, Some(estimate(500, 90 * MS, 0.3)), None);
    tick(&mut c, 102 * MS, Some(estimate(400, 80 * MS, 0.9)), None);
    assert_eq!(c.level_fit().unwrap().liquid_level, f64::from(0.3f32));
    // A restarted perception counts from 1 again, later in time.
    tick(&mut c, 200 * MS, Some(estimate(1, 190 * MS, 0.35)), None);
    let fit = c.level_fit().unwrap();
    assert!((fit.liquid_level - 0.35).abs() < 1e-6);
    assert_eq!(fit.samples, 1);
}

/// Scripted frames, as `foam_frame` (every 17 ms, 30 ms late), showing
/// what `levels` gives for a frame's capture time, ms: (liquid, foam top);
/// `None`: the camera delivers nothing new.
struct Scripted<F> {
    c: Controller,
    ms: u64,
    levels: F,
    /// Perception's confidence in the frame captured at that time, ms.
    confidence: fn(u64) -> f32,
    delivered: Option<LevelEstimate>,
}

impl<F: Fn(u64) -> Option<(f32, f32)>> Scripted<F> {
    /// A pour to `target` asked for at 30 ms, with the first frame.
    fn pour(config: ControllerConfig, target: f32, levels: F) -> Scripted<F> {
        let mut s = Scripted {
            c: Controller::new(config).unwrap(),
            ms: 29,
            levels,
            confidence: |_| 0.9,
            delivered: None,
        };
        let name = FixedName::new("coke").unwrap();
        s.tick(Some(PourRequest::pour(1, target, name, name)), None);
        s
    }

    /// The next tick.
    fn tick(&mut self, request: Option<PourRequest>, refused: Option<u64>) -> Outputs {
        self.ms += 1;
        let k = (self.ms - 30) / 17;
        if let Some((liquid, foam)) = (self.levels)(k * 17) {
            let mut e = estimate(k + 1, k * 17 * MS, liquid);
            e.foam_top_level = foam;
            e.confidence = (self.confidence)(k * 17);
            self.delivered = Some(e);
        }
        let inputs = Inputs {
            time_ns: self.ms * MS,
            tilt_rad: self.c.shaper().position_rad(),
            arm_faults: 0,
            estimate: self.delivered,
            request,
            refused_request: refused,
            fault: None,
        };
        step(&mut self.c, &inputs)
    }

    /// Ticks until the controller is in `stage` (at most `limit_ms`);
    /// returns that tick's outputs.
    fn run_until(&mut self, stage: Stage, limit_ms: u64) -> Outputs {
        while self.ms < limit_ms {
            let out = self.tick(None, None);
            if self.c.stage() == stage {
                return out;
            }
        }
        panic!("not in {stage:?} by {limit_ms} ms: {:?}", self.c.stage());
    }
}

/// 5 % under the target 0.5 until 300 ms, then at it: the pour is done
/// during the initial pour, and the can upright again about a second in.
fn short_pour(capture_ms: u64) -> Option<(f32, f32)> {
    let level = if capture_ms < 300 { 0.45 } else { 0.5 };
    Some((level, level))
}

#[test]
fn settling_ends_settled_with_flag_works() {
    let config = ControllerConfig::default();
    let mut s = Scripted::pour(config, 0.5, short_pour);
    let returning = s.run_until(Stage::Returning, 5_000);
    assert_eq!(returning.status.outcome(), Some(Outcome::Done));
    let settling = s.run_until(Stage::Settling, 5_000);
    let upright_ms = s.ms;
    assert!(settling.status_due);
    assert_eq!(settling.tilt_cmd_rad, 0.0);
    assert_eq!(settling.status.outcome(), Some(Outcome::Done));
    assert!(!settling.status.level_settled());
    let pour_time_ms = settling.status.pour_time_ms;
    assert!(pour_time_ms > 0.0);
    let finished = s.run_until(Stage::Finished, upright_ms + 10_000);
    let settled_after_ms = s.ms - upright_ms;
    // The level was steady all along: settled as soon as allowed.
    assert_eq!(settled_after_ms, config.settle_min_ms);
    assert!(finished.status_due);
    assert!(finished.status.level_settled());
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert_eq!(finished.status.liquid_level, 0.5);
    // Settling does not count as pour time.
    assert_eq!(finished.status.pour_time_ms, pour_time_ms);
    assert!(!finished.motion_finished);
    // Finished stays so, with its flag.
    let later = s.tick(None, None);
    assert_eq!(later.status.stage(), Some(Stage::Finished));
    assert!(later.status.level_settled());
}

/// A false read while pouring: 5 % until 1.1 s, then the target 0.5 for
/// 0.1 s (the pour ends as reached), then nothing for 0.6 s (the arm in
/// view), then 10 % (the truth, upright) until 7 s, when the top-up
/// brings it to the target.
fn false_early_done(capture_ms: u64) -> Option<(f32, f32)> {
    let level = match capture_ms {
        0..1_100 => 0.05,
        1_100..1_200 => 0.5,
        1_200..1_800 => return None,
        1_800..7_000 => 0.1,
        _ => 0.5,
    };
    Some((level, level))
}

#[test]
fn second_look_under_the_target_tops_up_once_works() {
    let config = ControllerConfig::default();
    let mut s = Scripted::pour(config, 0.5, false_early_done);
    let returning = s.run_until(Stage::Returning, 5_000);
    assert_eq!(returning.status.outcome(), Some(Outcome::Done));
    assert!(!returning.status.topped_up());
    let settling = s.run_until(Stage::Settling, 5_000);
    let first_pour_ms = settling.status.pour_time_ms;
    // Settled at 10 %, 40 points under the target: the pour goes on.
    let top_up = s.run_until(Stage::InitialPour, 10_000);
    assert_eq!(top_up.status.outcome(), Some(Outcome::Pending));
    assert!(top_up.status.topped_up());
    assert!(s.ms >= 1_800 + config.settle_min_ms, "{}", s.ms);
    // No further than the initial tilt: the model's can, a few ml down,
    // flows again under it.
    assert_eq!(s.c.target_level(), 0.5);
    let pouring = s.run_until(Stage::Pouring, 12_000);
    assert!(
        (pouring.tilt_cmd_rad - config.initial_tilt_rad).abs() < 1e-6,
        "{}",
        pouring.tilt_cmd_rad
    );
    let finished = s.run_until(Stage::Finished, 30_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(finished.status.level_settled());
    assert!(finished.status.topped_up());
    assert_eq!(finished.status.liquid_level, 0.5);
    // The pour time counts both pours, and no Settling.
    assert!(finished.status.pour_time_ms > first_pour_ms + 1_000.0);
    assert!(finished.status.pour_time_ms < first_pour_ms + 4_000.0);
}

#[test]
fn second_look_after_a_long_first_pour_starts_where_the_can_flows_works() {
    // The false read comes at 3 s, after the pour law has tilted the can
    // well past the initial tilt: the top-up starts near where the model's
    // can, that much emptier, flows again, and goes on to the pour law.
    let levels = |ms: u64| match ms {
        0..3_000 => Some((0.05, 0.05)),
        3_000..3_100 => Some((0.5, 0.5)),
        3_100..3_700 => None,
        3_700..9_000 => Some((0.1, 0.1)),
        _ => Some((0.5, 0.5)),
    };
    let config = ControllerConfig::default();
    let mut s = Scripted::pour(config, 0.5, levels);
    s.run_until(Stage::Returning, 5_000);
    let max_tilt_rad = f64::from(s.tick(None, None).status.max_tilt_rad);
    assert!(
        max_tilt_rad > config.initial_tilt_rad + 0.1,
        "{max_tilt_rad}"
    );
    s.run_until(Stage::InitialPour, 12_000);
    let pouring = s.run_until(Stage::Pouring, 15_000);
    let kept_ml = config.can.fill_ml - s.c.level_estimator().model_poured_ml();
    let flows_at_rad = config.can.tilt_for_retained_ml(kept_ml);
    assert!(pouring.tilt_cmd_rad > config.initial_tilt_rad + 0.05);
    assert!(
        (pouring.tilt_cmd_rad - (flows_at_rad - TOP_UP_UNDER_FLOW_RAD)).abs() < 0.01,
        "{} against {flows_at_rad}",
        pouring.tilt_cmd_rad
    );
    let finished = s.run_until(Stage::Finished, 40_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(finished.status.topped_up());
}

#[test]
fn second_look_after_levels_refused_tops_up_works() {
    // A false 30 % read at 1.1 s (under the target, so no end) that the
    // estimator restarts on; the true 8 % after it is a drop, refused
    // while pouring: the deadline ends the pour, but valid levels kept
    // coming, so it settles upright and tops up on what it sees there.
    let levels = |ms: u64| {
        let level = match ms {
            0..1_100 => 0.05,
            1_100..1_200 => 0.3,
            1_200..7_000 => 0.08,
            _ => 0.5,
        };
        Some((level, level))
    };
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, levels);
    let returning = s.run_until(Stage::Returning, 5_000);
    assert_eq!(returning.status.outcome(), Some(Outcome::PerceptionTimeout));
    s.run_until(Stage::Settling, 5_000);
    let top_up = s.run_until(Stage::InitialPour, 10_000);
    assert_eq!(top_up.status.outcome(), Some(Outcome::Pending));
    assert!(top_up.status.topped_up());
    let finished = s.run_until(Stage::Finished, 30_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(finished.status.level_settled());
}

#[test]
fn levels_that_stop_time_out_without_a_second_look_works() {
    // The same pour with the camera stopping at 1.2 s: no level came, so
    // nothing is known of the glass and the pour ends as it was.
    let levels = |ms: u64| match ms {
        0..1_100 => Some((0.05, 0.05)),
        1_100..1_200 => Some((0.3, 0.3)),
        _ => None,
    };
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, levels);
    let returning = s.run_until(Stage::Returning, 5_000);
    assert_eq!(returning.status.outcome(), Some(Outcome::PerceptionTimeout));
    let finished = s.run_until(Stage::Finished, 10_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::PerceptionTimeout));
    assert!(!finished.status.topped_up());
    assert!(!finished.status.level_settled());
}

/// A false read on a weak edge while pouring (the can over the glass on
/// camera 3): 0.86 with confidence 0.1 from 1.1 s to 1.5 s, over a level
/// that rises 0.2 /s from 5 % at 1.1 s. The pour is not ended by it, the
/// tilt holds meanwhile, and the pour ends at the target on the true reads
/// after it. With `restart_confidence_min` 0 (the rule before) the false
/// read ends it at once.
#[test]
fn false_read_on_a_weak_edge_holds_the_tilt_works() {
    let levels = |ms: u64| {
        let truth = 0.05 + 0.2 * (ms.saturating_sub(1_100) as f32 * 1e-3);
        let level = if (1_100..1_500).contains(&ms) {
            0.86
        } else {
            truth
        };
        Some((level, level))
    };
    let weak = |ms: u64| {
        if (1_100..1_500).contains(&ms) {
            0.1
        } else {
            0.9
        }
    };
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, levels);
    s.confidence = weak;
    let mut tilt_at_unsure = None;
    while s.ms < 1_700 {
        let out = s.tick(None, None);
        assert_ne!(s.c.stage(), Stage::Returning, "ended at {} ms", s.ms);
        if s.ms == 1_100 + 30 + 100 {
            tilt_at_unsure = Some(out.tilt_cmd_rad);
        }
        if (1_100 + 30 + 150..1_500).contains(&s.ms) {
            let held = tilt_at_unsure.unwrap();
            assert!(
                out.tilt_cmd_rad <= held + 0.01,
                "{} > {held}",
                out.tilt_cmd_rad
            );
        }
    }
    let returning = s.run_until(Stage::Returning, 10_000);
    assert_eq!(returning.status.outcome(), Some(Outcome::Done));
    assert!(s.ms > 3_000, "done at {} ms", s.ms);

    let before = ControllerConfig {
        estimator: EstimatorConfig {
            restart_confidence_min: 0.0,
            ..EstimatorConfig::default()
        },
        ..ControllerConfig::default()
    };
    let mut s = Scripted::pour(before, 0.5, levels);
    s.confidence = weak;
    s.run_until(Stage::Returning, 1_700);
}

#[test]
fn second_look_tops_up_only_once_works() {
    // The top-up too ends on a false read: the pour finishes as it is.
    let levels = |ms: u64| match ms {
        7_000..7_100 => Some((0.5, 0.5)),
        7_100..7_700 => None,
        7_700.. => Some((0.1, 0.1)),
        _ => false_early_done(ms),
    };
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, levels);
    s.run_until(Stage::InitialPour, 10_000);
    let finished = s.run_until(Stage::Finished, 30_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(finished.status.topped_up());
    assert!((finished.status.liquid_level - 0.1).abs() < 1e-6);
}

#[test]
fn second_look_within_the_shortfall_finishes_works() {
    // 2 points short upright (under 3): done, no top-up.
    let levels = |ms: u64| Some(if ms < 300 { (0.45, 0.45) } else { (0.48, 0.48) });
    let mut s = Scripted::pour(ControllerConfig::default(), 0.47, levels);
    let finished = s.run_until(Stage::Finished, 30_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(!finished.status.topped_up());
    // Off: a false read's pour finishes as it is.
    let config = ControllerConfig {
        second_look_shortfall: 0.0,
        ..ControllerConfig::default()
    };
    let mut s = Scripted::pour(config, 0.5, false_early_done);
    let finished = s.run_until(Stage::Finished, 30_000);
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert!(!finished.status.topped_up());
    assert!((finished.status.liquid_level - 0.1).abs() < 1e-6);
}

#[test]
fn settling_head_that_stays_ends_at_deadline_works() {
    // A head of 5 % that never comes down: the level never counts as
    // settled, and Settling ends at its deadline without the flag.
    let config = ControllerConfig {
        settle_max_ms: 5_000,
        foam_settle_wait_ms: 0,
        ..ControllerConfig::default()
    };
    let mut s = Scripted::pour(config, 0.5, |capture_ms| {
        short_pour(capture_ms).map(|(liquid, _)| (liquid, liquid + 0.05))
    });
    s.run_until(Stage::Settling, 5_000);
    let upright_ms = s.ms;
    let finished = s.run_until(Stage::Finished, upright_ms + 10_000);
    assert_eq!(s.ms - upright_ms, config.settle_max_ms);
    assert!(!finished.status.level_settled());
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
    assert_eq!(finished.status.foam_top_level, 0.5f32 + 0.05);
}

#[test]
fn settling_stale_perception_ends_without_flag_works() {
    // The camera stops 1.5 s after the can is upright: Finished at the
    // perception deadline, before the level could count as settled.
    let config = ControllerConfig::default();
    let mut probe = Scripted::pour(config, 0.5, short_pour);
    probe.run_until(Stage::Settling, 5_000);
    let camera_off_ms = probe.ms + 1_500;
    let mut s = Scripted::pour(config, 0.5, |capture_ms| {
        (capture_ms < camera_off_ms).then(|| short_pour(capture_ms).unwrap())
    });
    s.run_until(Stage::Settling, 5_000);
    let finished = s.run_until(Stage::Finished, camera_off_ms + 5_000);
    let last_capture_ms = (camera_off_ms - 1) / 17 * 17;
    assert_eq!(
        s.ms,
        last_capture_ms + config.estimate_deadline_ms + 1,
        "the tick after the deadline"
    );
    assert!(!finished.status.level_settled());
    assert_eq!(finished.status.outcome(), Some(Outcome::Done));
}

#[test]
fn settling_abort_finishes_at_once_works() {
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, short_pour);
    s.run_until(Stage::Settling, 5_000);
    for _ in 0..500 {
        s.tick(None, None);
    }
    let out = s.tick(Some(PourRequest::abort(1)), None);
    assert_eq!(out.status.stage(), Some(Stage::Finished));
    assert_eq!(out.status.outcome(), Some(Outcome::Done), "outcome kept");
    assert!(!out.status.level_settled());
    assert!(out.status_due);
    assert_eq!(out.tilt_cmd_rad, 0.0);
}

#[test]
fn settling_arm_fault_finishes_with_robot_fault_works() {
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, short_pour);
    s.run_until(Stage::Settling, 5_000);
    s.ms += 1;
    let mut out = Outputs::default();
    let inputs = Inputs {
        time_ns: s.ms * MS,
        tilt_rad: 0.0,
        arm_faults: 1,
        estimate: s.delivered,
        request: None,
        refused_request: None,
        fault: None,
    };
    s.c.step(&inputs, &mut out);
    assert_eq!(out.status.stage(), Some(Stage::Finished));
    assert_eq!(out.status.outcome(), Some(Outcome::RobotFault));
    assert!(out.motion_finished);
    assert!(!out.status.level_settled());
}

#[test]
fn settle_wait_is_its_own_stage_works() {
    // At the target under a head (the foamy pour above): the wait to
    // observe is SettleWait, entered from the initial pour, announced at
    // once, never HoldForFoam; the pour then returns and settles (the head
    // stays: until the deadline).
    let config = ControllerConfig {
        settle_max_ms: 5_000,
        ..ControllerConfig::default()
    };
    let mut c = foamy_pour(config, 0.6, 0.596, 0.656);
    let mut stages = vec![c.stage()];
    for ms in 31..20_000u64 {
        let out = tick(&mut c, ms * MS, Some(foam_frame(ms, 0.596, 0.656)), None);
        let stage = out.status.stage().unwrap();
        if stages.last() != Some(&stage) {
            assert!(out.status_due, "{stage:?} announced");
            stages.push(stage);
        }
        if stage == Stage::SettleWait {
            assert!(f64::from(out.status.tilt_goal_rad) <= config.pour_min_tilt_rad + 1e-6);
        }
    }
    assert_eq!(
        stages,
        [
            Stage::InitialPour,
            Stage::SettleWait,
            Stage::Returning,
            Stage::Settling,
            Stage::Finished
        ]
    );
    assert_eq!(c.outcome(), Outcome::Done);
}

#[test]
fn refused_request_while_idle_is_invalid_works() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    tick(&mut c, 0, None, None);
    let inputs = Inputs {
        time_ns: MS,
        tilt_rad: 0.0,
        arm_faults: 0,
        estimate: None,
        request: None,
        refused_request: Some(11),
        fault: None,
    };
    let out = step(&mut c, &inputs);
    assert_eq!(out.status.stage(), Some(Stage::Finished));
    assert_eq!(out.status.outcome(), Some(Outcome::InvalidRequest));
    assert_eq!(out.status.request_id, 11);
    assert!(out.status_due);
    // Finished takes requests too: the next one is answered the same way.
    let out = step(
        &mut c,
        &Inputs {
            time_ns: 2 * MS,
            refused_request: Some(12),
            fault: None,
            ..inputs
        },
    );
    assert_eq!(out.status.outcome(), Some(Outcome::InvalidRequest));
    assert_eq!(out.status.request_id, 12);
}

#[test]
fn refused_request_while_pouring_is_ignored_works() {
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, |_| Some((0.2, 0.2)));
    s.run_until(Stage::Pouring, 5_000);
    let out = s.tick(None, Some(12));
    assert_eq!(out.status.stage(), Some(Stage::Pouring));
    assert_eq!(out.status.request_id, 1);
    assert_eq!(out.status.outcome(), Some(Outcome::Pending));
}

#[test]
fn refused_request_while_settling_is_ignored_works() {
    let mut s = Scripted::pour(ControllerConfig::default(), 0.5, short_pour);
    s.run_until(Stage::Settling, 5_000);
    let out = s.tick(None, Some(12));
    assert_eq!(out.status.stage(), Some(Stage::Settling));
    assert_eq!(out.status.request_id, 1);
    assert_eq!(out.status.outcome(), Some(Outcome::Done));
}

#[test]
fn levels_are_latency_compensated_works() {
    // A level rising at 10 %/s, frames every 16 ms handed over 26 ms after
    // their capture: the controller acts on the level at the present tick,
    // not on the newest frame's.
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let level = |ms: u64| 0.2 + 0.1 * (ms as f64 - 1000.0) * 1e-3;
    let mut newest = None;
    for ms in 1000..3000u64 {
        if ms >= 1026 && (ms - 1026) % 16 == 0 {
            let capture_ms = ms - 26;
            newest = Some(estimate(
                capture_ms,
                capture_ms * MS,
                level(capture_ms) as f32,
            ));
        }
        tick(&mut c, ms * MS, newest, None);
        if ms >= 1500 {
            let now = c.levels(ms * MS).unwrap();
            let held = f64::from(newest.unwrap().liquid_level);
            assert!(
                (now.liquid_level - level(ms)).abs() < 0.0005,
                "{ms}: {now:?}"
            );
            assert!(level(ms) - held >= 0.1 * 0.026 - 1e-6);
            assert!((now.rate_per_s - 0.1).abs() < 0.005);
        }
    }
}

#[test]
fn foam_that_never_settles_ends_foam_timeout_works() {
    // A head that stays at the hold level: after `foam_hold_max_ms` of
    // holding the pour ends FoamTimeout and the can returns upright;
    // a millisecond earlier it is still holding.
    let config = ControllerConfig {
        foam_hold_max_ms: 2_000,
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(config).unwrap();
    let name = FixedName::new("beer").unwrap();
    let request = PourRequest::pour(1, 0.6, name, name);
    tick(
        &mut c,
        30 * MS,
        Some(foam_frame(30, 0.4, 0.95)),
        Some(request),
    );
    tick(&mut c, 31 * MS, Some(foam_frame(31, 0.4, 0.95)), None);
    assert_eq!(c.stage(), Stage::HoldForFoam);
    let mut ended_ms = None;
    for ms in 32..4_000u64 {
        let out = tick(&mut c, ms * MS, Some(foam_frame(ms, 0.4, 0.95)), None);
        if c.stage() != Stage::HoldForFoam {
            assert_eq!(out.status.outcome(), Some(Outcome::FoamTimeout));
            ended_ms = Some(ms);
            break;
        }
    }
    assert_eq!(ended_ms, Some(31 + 2_000));
    for ms in 4_000..8_000u64 {
        tick(&mut c, ms * MS, Some(foam_frame(ms, 0.4, 0.95)), None);
    }
    // Liquid went in: upright and settling or finished, never pouring.
    assert!(
        matches!(c.stage(), Stage::Settling | Stage::Finished),
        "{:?}",
        c.stage()
    );
}

/// Runs a calibration step at `tilt_deg` against frames whose level is
/// `level(ms)`, until it is decided or `until_ms`; returns the controller,
/// the largest tilt commanded and the tick at which the outcome came.
fn calibration_step(
    tilt_deg: f64,
    level: impl Fn(u64) -> f32,
    until_ms: u64,
) -> (Controller, f64, Option<u64>) {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let name = FixedName::new("coke").unwrap();
    let request = PourRequest::calibration_step(1, tilt_deg.to_radians() as f32, name, name);
    let mut max_cmd: f64 = 0.0;
    for ms in 30..until_ms {
        let l = level(ms);
        let out = tick(
            &mut c,
            ms * MS,
            Some(foam_frame(ms, l, l)),
            (ms == 30).then_some(request),
        );
        max_cmd = max_cmd.max(out.tilt_cmd_rad);
        if out.status.outcome() != Some(Outcome::Pending) {
            return (c, max_cmd, Some(ms));
        }
    }
    (c, max_cmd, None)
}

#[test]
fn calibration_step_holds_its_tilt_until_the_level_stops_works() {
    // 50 deg, below the initial pour's 55: the level rises for 6 s, then
    // stands still.
    let rising = |ms: u64| (0.1 + 0.05 * (ms.min(6_000) as f32 / 1000.0)).min(0.4);
    let (c, max_cmd, decided) = calibration_step(50.0, rising, 20_000);
    assert!((max_cmd - 50f64.to_radians()).abs() < 1e-6, "{max_cmd}");
    assert_eq!(c.outcome(), Outcome::Done);
    let decided = decided.unwrap();
    // The still level must last can_empty_timeout_ms (3 s) after the rise.
    assert!((9_000..9_300).contains(&decided), "{decided} ms");
    assert_eq!(c.stage(), Stage::Returning);
}

#[test]
fn calibration_step_never_ends_while_the_level_rises_works() {
    let rising = |ms: u64| 0.1 + 0.02 * (ms as f32 / 1000.0);
    let (c, _, decided) = calibration_step(80.0, rising, 15_000);
    assert_eq!(decided, None);
    assert_eq!(c.stage(), Stage::CalibrationHold);
}

#[test]
fn calibration_step_at_capacity_ends_container_full_works() {
    let config = ControllerConfig::default();
    let limit = (config.capacity_level - config.capacity_margin) as f32;
    let rising = move |ms: u64| (0.1 + 0.1 * (ms as f32 / 1000.0)).min(limit + 0.02);
    let (c, _, decided) = calibration_step(100.0, rising, 20_000);
    assert_eq!(c.outcome(), Outcome::ContainerFull);
    assert!(decided.unwrap() < 9_000);
}

#[test]
fn calibration_step_past_the_largest_tilt_is_refused_works() {
    let config = ControllerConfig::default();
    let too_far = config.max_tilt_rad.to_degrees() + 1.0;
    let (c, max_cmd, decided) = calibration_step(too_far, |_| 0.1, 1_000);
    assert_eq!(c.outcome(), Outcome::InvalidRequest);
    assert_eq!(decided, Some(30));
    assert_eq!(max_cmd, 0.0);
}

/// A false read that jumps in once the can pours (the arm over the glass)
/// and wobbles there: the levels restart on it with a wild rate, but the
/// stop's lookahead believes no faster rise than `estimator.rise_rate_max_per_s`,
/// so reads a third of the way short of the target never end the pour as
/// reached.
#[test]
fn wobbling_false_read_does_not_reach_the_target_works() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    let name = FixedName::new("sprite").unwrap();
    let request = PourRequest::pour(1, 0.4, name, name);
    tick(
        &mut c,
        30 * MS,
        Some(foam_frame(30, 0.0, 0.0)),
        Some(request),
    );
    // As the sim's false reads wobble (camera 3, seed 1000: 18.7-24.8 %).
    let wobble = [0.20f32, 0.23, 0.19, 0.24, 0.21, 0.22];
    for ms in 31..2_000u64 {
        let e = ((ms - 30) % 17 == 0).then(|| {
            let k = ((ms - 30) / 17) as usize;
            let level = if ms < 800 {
                0.0
            } else {
                wobble[k % wobble.len()]
            };
            foam_frame(ms, level, level)
        });
        let out = tick(&mut c, ms * MS, e, None);
        let outcome = out.status.outcome();
        assert_ne!(outcome, Some(Outcome::Done), "ended as reached at {ms} ms");
    }
}
