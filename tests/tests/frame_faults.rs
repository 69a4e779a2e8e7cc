//! Camera faults injected from outside the product: `frame-tamper` (run by
//! `pour sim --perception`) sits between pour-sim's camera and the real
//! perception and, mid-pour, freezes, blacks out, saturates or stops the
//! frames. Perception flags the first three within 3 frames and the
//! controller ends the pour upright (`camera_fault`); a camera that stops
//! runs into the controller's estimate deadline (`perception_timeout`).
//! The next pour on the same instance, without the tamperer, is done.
//!
//! Release profile: `cargo test --release -p tests --test frame_faults`
//! (with `--nocapture` for the detection times).

use std::path::Path;
use std::process::{Command, Output};
use tests::cell::{bin, instance, pour_sim, summary};
use tests::frame_tamper::{FrameFault, Injection, AFTER_FRAMES_ENV, FAULT_ENV, REPORT_ENV};

const TARGET_PCT: f64 = 60.0;
/// The fault starts 5 s into the run (frame 300 at 60 Hz): mid-pour.
const AFTER_FRAMES: &str = "300";
/// Detection of a frozen, black or saturated image: within 3 frame periods
/// at 60 Hz of the first tampered frame's capture, to the controller's
/// decision (perception's latency of 25 ms included).
const DETECTION_MAX_S: f64 = 0.050;
/// A camera that stops: the estimate deadline (150 ms, counted from the
/// last good frame's capture, one frame before the stop) and a frame of
/// slack.
const STOP_DETECTION_MAX_S: f64 = 0.150 + 1.0 / 60.0;

/// One pour through `frame-tamper` with `fault` (`None`: a plain relay),
/// and the injection it reports.
fn tampered_pour(name: &str, fault: Option<FrameFault>) -> (Output, Option<Injection>) {
    let report = std::env::temp_dir().join(format!("{name}.injection"));
    let _ = std::fs::remove_file(&report);
    let output = Command::new(bin("pour"))
        .args(["sim", "--drink", "coke", "--target", "60", "--json"])
        .arg("--perception")
        .arg(bin("frame-tamper"))
        .args(["--instance", name])
        .env(FAULT_ENV, fault.map_or("none", FrameFault::name))
        .env(AFTER_FRAMES_ENV, AFTER_FRAMES)
        .env(REPORT_ENV, &report)
        .output()
        .expect("running pour");
    let injection = fault.map(|_| read_report(&report, &output));
    let _ = std::fs::remove_file(&report);
    (output, injection)
}

fn read_report(report: &Path, output: &Output) -> Injection {
    Injection::read(report).unwrap_or_else(|e| {
        panic!(
            "no injection report ({e}); stderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    })
}

fn stderr_of(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// What every tampered pour must show: a failure exit, one JSON object,
/// the can upright, nothing spilled, no overshoot of the target.
fn ended_safely(output: &Output, fault: FrameFault) -> serde_json::Value {
    let s = summary(output);
    let err = stderr_of(output);
    assert!(!output.status.success(), "{fault:?}: exit 0; {s}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(
        stdout.trim().lines().count(),
        1,
        "one JSON object: {stdout}"
    );
    assert_eq!(s["upright"], true, "{s}\n{err}");
    assert_eq!(s["spill_ml"].as_f64(), Some(0.0), "{s}");
    let level = s["final_level_pct_scale"].as_f64().expect("final level");
    assert!(
        level <= TARGET_PCT + 2.0,
        "{level} % for {TARGET_PCT} %: {s}"
    );
    s
}

/// Seconds from the first tampered frame's capture to the controller's
/// decision to end the pour.
fn detection_s(s: &serde_json::Value, injection: &Injection) -> f64 {
    let decided = s["end_decided_s"].as_f64().expect("end_decided_s");
    decided - injection.capture_time_ns as f64 * 1e-9
}

/// The next pour on `name`, straight to the camera, is done.
fn next_pour_done(name: &str) {
    let output = pour_sim(name, &["--drink", "coke", "--target", "60"]);
    let s = summary(&output);
    assert!(output.status.success(), "{s}\n{}", stderr_of(&output));
    assert_eq!(s["outcome"], "done", "{s}");
}

fn camera_fault_ends_the_pour(fault: FrameFault, fault_name: &str) {
    let name = instance(&format!("frames-{}", fault.name()));
    let (output, injection) = tampered_pour(&name, Some(fault));
    let injection = injection.expect("a fault was injected");
    let s = ended_safely(&output, fault);
    let err = stderr_of(&output);
    assert_eq!(s["outcome"], "camera_fault", "{s}\n{err}");
    assert_eq!(s["fault"], fault_name, "{s}");
    let onsets = err
        .lines()
        .filter(|l| l.starts_with("perception:") && l.contains(fault_name))
        .count();
    assert_eq!(onsets, 1, "one line per onset, not per frame:\n{err}");
    detected_within(&s, &injection, fault.name(), DETECTION_MAX_S);
    next_pour_done(&name);
}

/// Prints the detection time (BENCHMARKS.md's figure) and asserts it is
/// within `max_s` of the injection.
fn detected_within(s: &serde_json::Value, injection: &Injection, label: &str, max_s: f64) {
    let detected = detection_s(s, injection);
    println!(
        "{label}: injected at {:.3} s (frame {}), pour ended at {} s: {:.1} ms",
        injection.capture_time_ns as f64 * 1e-9,
        injection.seq,
        s["end_decided_s"],
        detected * 1e3
    );
    assert!(
        detected > 0.0 && detected <= max_s,
        "{:.1} ms from the injection to the decision: {s}",
        detected * 1e3
    );
}

#[test]
fn camera_frozen_mid_pour_fails_safely() {
    camera_fault_ends_the_pour(FrameFault::Freeze, "camera_frozen");
}

#[test]
fn camera_black_mid_pour_fails_safely() {
    camera_fault_ends_the_pour(FrameFault::Black, "camera_dark");
}

#[test]
fn camera_saturated_mid_pour_fails_safely() {
    camera_fault_ends_the_pour(FrameFault::Saturate, "camera_saturated");
}

#[test]
fn camera_stopped_mid_pour_fails_safely() {
    let name = instance("frames-stop");
    let (output, injection) = tampered_pour(&name, Some(FrameFault::Stop));
    let injection = injection.expect("a fault was injected");
    let s = ended_safely(&output, FrameFault::Stop);
    let err = stderr_of(&output);
    assert_eq!(s["outcome"], "perception_timeout", "{s}\n{err}");
    assert!(
        !s["fault"].as_str().unwrap_or("").starts_with("camera_"),
        "a stopped camera shows no image to judge: {s}"
    );
    // pour-sim waits for the first unanswered frame once, then goes on.
    let unanswered = err
        .lines()
        .filter(|l| l.contains("perception did not answer frame"))
        .count();
    assert_eq!(unanswered, 1, "{err}");
    detected_within(&s, &injection, "stop", STOP_DETECTION_MAX_S);
    next_pour_done(&name);
}

#[test]
fn frame_tamper_relaying_alone_is_done_works() {
    // The tamperer itself changes nothing: the pour through it is done.
    let name = instance("frames-relay");
    let (output, _) = tampered_pour(&name, None);
    let s = summary(&output);
    assert!(output.status.success(), "{s}\n{}", stderr_of(&output));
    assert_eq!(s["outcome"], "done", "{s}");
    let level = s["final_level_pct_scale"].as_f64().expect("final level");
    assert!((level - TARGET_PCT).abs() <= 2.0, "{s}");
}
