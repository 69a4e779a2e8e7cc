//! The fault suite (`tests::faults`): each fault injected from outside the
//! product into a real `pour sim`, mid-pour. For every case: the can ends
//! upright, nothing spills, the scale is not above the target's margin,
//! `--json` prints its one object naming the outcome and the fault, the
//! exit status is non-zero, the operator gets one line naming it, and the
//! next pour on the same instance is done. Data faults are detected within
//! three frame periods.
//!
//! The cases run one at a time (the real-time ones need the machine), one
//! test per case so that a failure names its fault.

use std::sync::Mutex;
use tests::faults::{self, CaseResult, Injection};

/// Real-time pours must not share the 2 cores with another pour.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Three frame periods at 60 Hz, ms.
const DATA_FAULT_DETECTION_MS: f64 = 50.0;
/// rt-control's default `estimate_deadline_ms`.
const RESTART_DETECTION_MS: f64 = 150.0;
/// The level a pour may end above its target, % of the height.
const MARGIN_PCT: f64 = 2.0;

fn run(name: &str) -> CaseResult {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let case = faults::cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no fault case named {name}"));
    run_case(case, name)
}

fn run_case(case: faults::Case, name: &str) -> CaseResult {
    let instance = tests::cell::instance(&format!("fault{}", name.len()));
    let r = faults::run(&case, &instance).unwrap_or_else(|e| panic!("{name}: {e}"));
    let s = &r.summary;
    let context = format!("{name}: {s}\nstderr: {}", r.stderr);
    assert_eq!(r.json_objects, 1, "one JSON object: {context}");
    assert_eq!(s["outcome"], case.outcome, "{context}");
    assert_eq!(s["fault"], case.fault, "{context}");
    if case.outcome == "robot_lost" {
        // No robot is left to bring the can upright (a Panda holds where
        // its reflex stopped it); the report must not claim it is.
        assert_eq!(s["upright"], false, "{context}");
    } else {
        assert_eq!(s["upright"], true, "{context}");
    }
    if case.outcome == "container_lost" {
        // What was in the stream when the glass went lands on the table:
        // measured, and small.
        assert!(
            s["spill_ml"].as_f64().is_some_and(|ml| ml < 30.0),
            "{context}"
        );
    } else {
        assert_eq!(s["spill_ml"].as_f64(), Some(0.0), "{context}");
    }
    if case.outcome == "done" {
        assert_eq!(r.exit_code, Some(0), "{context}");
        assert!(s["error"].is_null(), "{context}");
    } else {
        assert_eq!(r.exit_code, Some(1), "{context}");
        assert_eq!(r.operator_lines.len(), 1, "one line: {context}");
        assert!(
            r.operator_lines[0].contains(case.line_names),
            "the line names the fault ({}): {context}",
            case.line_names
        );
        assert_eq!(
            s["error"].as_str(),
            r.operator_lines[0].strip_prefix("pour: "),
            "{context}"
        );
    }
    if s["recovery_poured_ml"].is_null() {
        assert!(
            r.overpour_pct <= MARGIN_PCT,
            "{} % over the target: {context}",
            r.overpour_pct
        );
    }
    if case.outcome == "foam_timeout" {
        // Not a data fault: the hold's own deadline, from the first stuck
        // head to the hold's end (reaching the hold takes a few frames).
        let detection = r.detection_ms.unwrap_or(f64::INFINITY);
        assert!(
            (faults::FOAM_HOLD_MAX_MS..=faults::FOAM_HOLD_MAX_MS + 1000.0).contains(&detection),
            "ended {detection} ms after the head stuck: {context}"
        );
    } else if case.injection == Injection::Restart {
        // From the SIGSTOP: the old perception's silence, then the new
        // one's start and first frame; refused before the stale-data
        // deadline (rt-control's estimate_deadline_ms) would end the pour.
        let detection = r.detection_ms.unwrap_or(f64::INFINITY);
        assert!(
            (0.0..=RESTART_DETECTION_MS).contains(&detection),
            "detected after {detection} ms: {context}"
        );
    } else if matches!(
        case.injection,
        Injection::RogueAsPerception(_) | Injection::SecondPublisher
    ) {
        let detection = r.detection_ms.unwrap_or(f64::INFINITY);
        assert!(
            (0.0..=DATA_FAULT_DETECTION_MS).contains(&detection),
            "detected after {detection} ms: {context}"
        );
    }
    assert!(r.next_pour_done, "the next pour: {context}");
    r
}

#[test]
fn fault_perception_sigkill_fails_safely() {
    run("perception SIGKILL");
}

/// Perception comes back (SIGCONT) after the controller stopped on its
/// deadline: the pour does not resume by itself.
#[test]
fn fault_perception_sigstop_fails_safely() {
    let r = run("perception SIGSTOP, SIGCONT 2 s later");
    assert!(
        r.summary["final_level_pct_scale"].as_f64() < Some(55.0),
        "the pour resumed: {}",
        r.summary
    );
}

#[test]
fn fault_estimate_nan_fails_safely() {
    run("estimate NaN");
}

#[test]
fn fault_estimate_inf_fails_safely() {
    run("estimate +inf");
}

#[test]
fn fault_estimate_negative_fails_safely() {
    run("estimate negative");
}

#[test]
fn fault_estimate_above_rim_fails_safely() {
    run("estimate above the rim (120 %)");
}

#[test]
fn fault_estimate_layout_fails_safely() {
    run("estimate wrong layout version");
}

#[test]
fn fault_estimate_backwards_fails_safely() {
    run("estimate sequence backwards");
}

#[test]
fn fault_estimate_repeated_fails_safely() {
    run("estimate sequence repeated");
}

#[test]
fn fault_estimate_future_fails_safely() {
    run("estimate from the future (+500 ms)");
}

#[test]
fn fault_estimate_old_fails_safely() {
    run("estimate too old (-500 ms)");
}

#[test]
fn fault_estimate_flood_fails_safely() {
    run("estimate flood (100x)");
}

/// A new perception joins mid-pour (the old one hung): its estimates come
/// from another publisher and are refused; the pour ends, never goes on
/// on the new one's reference, and the next pour runs on a fresh cell.
#[test]
fn fault_perception_restarted_mid_pour_fails_safely() {
    let r = run("perception stopped, a new one started");
    assert!(
        r.summary["final_level_pct_scale"].as_f64() < Some(55.0),
        "the pour went on: {}",
        r.summary
    );
}

/// A head that never comes down (the rogue reports one at 90 %): the hold
/// ends at `foam_hold_max_ms` with the can upright, short of the target.
#[test]
fn fault_foam_never_settles_fails_safely() {
    let r = run("foam that never settles (5 s hold)");
    assert!(
        r.summary["final_level_pct_scale"].as_f64() < Some(60.0),
        "{}",
        r.summary
    );
}

#[test]
fn fault_second_publisher_fails_safely() {
    run("second estimate publisher");
}

/// The arm stops after 20 lost commands and holds, pouring; the recovery
/// controller brings it upright and the overpour is measured.
#[test]
fn fault_rt_control_sigkill_fails_safely() {
    let r = run("rt-control SIGKILL");
    let s = &r.summary;
    assert!(s["recovery_s"].as_f64().is_some_and(|t| t > 0.0), "{s}");
    assert!(
        s["recovery_poured_ml"].as_f64().is_some_and(|ml| ml >= 0.0),
        "{s}"
    );
}

#[test]
fn fault_pour_sim_sigkill_fails_safely() {
    run("pour-sim (the robot) SIGKILL");
}

#[test]
fn fault_container_removed_fails_safely() {
    run("container removed mid-pour");
}

#[test]
fn fault_can_runs_empty_fails_safely() {
    run("can runs empty");
}

#[test]
fn fault_target_beyond_container_fails_safely() {
    run("target beyond the container (100 %)");
}

/// Deadline misses are counted and reported; the pour ends done within
/// the margin, or stops safely (a perception starved by the hog sends its
/// estimates too late): upright, no spill, the line and the object naming
/// why.
#[test]
fn fault_cpu_hog_realtime_works() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let name = "CPU hog on both cores, real time";
    let case = faults::cases()
        .into_iter()
        .find(|c| c.name == name)
        .expect("the hog case");
    let instance = tests::cell::instance("fault-hog");
    let r = faults::run(&case, &instance).unwrap_or_else(|e| panic!("{name}: {e}"));
    let s = &r.summary;
    let context = format!("{s}\nstderr: {}", r.stderr);
    assert_eq!(r.json_objects, 1, "{context}");
    assert!(s["deadline_misses"].is_u64(), "{context}");
    assert_eq!(s["upright"], true, "{context}");
    assert_eq!(s["spill_ml"].as_f64(), Some(0.0), "{context}");
    if s["outcome"] == "done" {
        let level = s["final_level_pct_scale"].as_f64().unwrap_or(f64::NAN);
        assert!((level - 60.0).abs() <= MARGIN_PCT, "{context}");
        assert_eq!(r.exit_code, Some(0), "{context}");
    } else {
        assert!(r.overpour_pct <= MARGIN_PCT, "{context}");
        assert_eq!(r.exit_code, Some(1), "{context}");
        assert_eq!(r.operator_lines.len(), 1, "{context}");
    }
    assert!(r.next_pour_done, "{context}");
}
