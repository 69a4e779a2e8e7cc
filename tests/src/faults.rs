//! The fault suite: each case runs the real `pour sim` (four processes),
//! injects one fault from outside the product (a rogue publisher, a
//! signal) mid-pour, and collects what came out: the JSON object, the exit
//! status, the operator's lines, the detection time and whether the next
//! pour on the same instance starts cleanly. `tests/tests/faults.rs`
//! asserts on the results; `pour-faults` prints them as BENCHMARKS.md's
//! table.

use crate::cell::{bin, child_named};
use serde_json::Value;
use shared_types::{ControllerStatus, Instance, Stage, Validate};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The seed of every faulted pour, and of the pour after it: tuning seeds
/// (below 1000), since `tests/tests/faults.rs` runs this suite and no test
/// may touch an evaluation seed.
const FAULTED_POUR_SEED: &str = "900";
const NEXT_POUR_SEED: &str = "901";

/// The true level (fraction of the height) at which faults are injected.
pub const INJECT_AT_LEVEL: f64 = 0.25;

/// How a case's fault reaches the cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    /// `rogue-estimates` runs as the perception, with this POUR_ROGUE_FAULT.
    RogueAsPerception(&'static str),
    /// `rogue-estimates --second-publisher` beside the real perception.
    SecondPublisher,
    /// `frame-tamper` between pour-sim's camera and the real perception,
    /// with this POUR_FRAME_FAULT (from frame 300, 5 s in).
    FrameTamper(&'static str),
    /// This signal to the child `process` of `pour`, mid-pour; `then_cont`:
    /// SIGCONT this long (ms, wall) after.
    Signal {
        process: &'static str,
        signal: i32,
        then_cont_ms: Option<u64>,
    },
    /// Perception stopped (SIGSTOP) mid-pour and a new perception started
    /// on the instance at once, as a supervisor restarting a hung process
    /// would: the new one knows nothing of the pour (its first frame is
    /// its empty-glass reference), so the pour must not go on on its word.
    Restart,
    /// The world does it (a scenario, a target, a hog): `at_ms`, the robot
    /// time it happens at, when scripted.
    Scene { at_ms: Option<u64> },
}

/// rt-control's configuration for the foam case: a hold of 5 s is a foam
/// that never settles (the default, 300 s, is for a real lager), and the
/// final settling gives up after 5 s.
pub const FOAM_TIMEOUT_CONFIG: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/data/foam-timeout.toml");
/// `foam_hold_max_ms` in [`FOAM_TIMEOUT_CONFIG`].
pub const FOAM_HOLD_MAX_MS: f64 = 5000.0;

/// One fault case.
#[derive(Debug, Clone, Copy)]
pub struct Case {
    /// Row name in the table.
    pub name: &'static str,
    pub injection: Injection,
    /// Run at wall-clock rate (where timing is the point).
    pub realtime: bool,
    /// The `outcome` the JSON must name.
    pub outcome: &'static str,
    /// The `fault` the JSON must name.
    pub fault: &'static str,
    /// A word the operator's line must contain.
    pub line_names: &'static str,
    /// Target level, % of the height.
    pub target_pct: f64,
    /// More `pour sim` arguments.
    pub args: &'static [&'static str],
}

/// Every case of the suite, in the order.
pub fn cases() -> Vec<Case> {
    let rogue = |name, mode, fault, line_names| Case {
        name,
        injection: Injection::RogueAsPerception(mode),
        realtime: false,
        outcome: "perception_fault",
        fault,
        line_names,
        target_pct: 60.0,
        args: &[],
    };
    let frame = |name, mode, outcome, fault, line_names| Case {
        name,
        injection: Injection::FrameTamper(mode),
        realtime: false,
        outcome,
        fault,
        line_names,
        target_pct: 60.0,
        args: &[],
    };
    let signal = |name, process, signal, then_cont_ms, outcome, fault, line_names| Case {
        name,
        injection: Injection::Signal {
            process,
            signal,
            then_cont_ms,
        },
        realtime: true,
        outcome,
        fault,
        line_names,
        target_pct: 60.0,
        args: &[],
    };
    // The world ends the pour by itself; the line names the outcome.
    let scene = |name, outcome, target_pct, args| Case {
        name,
        injection: Injection::Scene { at_ms: None },
        realtime: false,
        outcome,
        fault: "none",
        line_names: outcome,
        target_pct,
        args,
    };
    vec![
        signal(
            "perception SIGKILL",
            "perception",
            libc::SIGKILL,
            None,
            "perception_died",
            "perception_died",
            "perception died (signal 9)",
        ),
        signal(
            "perception SIGSTOP, SIGCONT 2 s later",
            "perception",
            libc::SIGSTOP,
            Some(2000),
            "perception_timeout",
            "none",
            "perception_timeout",
        ),
        rogue("estimate NaN", "nan", "estimate_not_finite", "NaN"),
        rogue("estimate +inf", "inf", "estimate_not_finite", "infinite"),
        rogue(
            "estimate negative",
            "negative",
            "estimate_out_of_range",
            "out of range",
        ),
        rogue(
            "estimate above the rim (120 %)",
            "above-rim",
            "estimate_out_of_range",
            "out of range",
        ),
        rogue(
            "estimate wrong layout version",
            "layout",
            "estimate_layout",
            "layout version",
        ),
        rogue(
            "estimate sequence backwards",
            "backwards",
            "estimate_out_of_sequence",
            "backwards",
        ),
        rogue(
            "estimate sequence repeated",
            "repeat",
            "estimate_out_of_sequence",
            "repeated",
        ),
        rogue(
            "estimate from the future (+500 ms)",
            "future",
            "estimate_from_future",
            "future",
        ),
        rogue(
            "estimate too old (-500 ms)",
            "old",
            "estimate_too_old",
            "older",
        ),
        rogue(
            "estimate flood (100x)",
            "flood",
            "estimate_flood",
            "frame rate",
        ),
        frame(
            "camera frozen",
            "freeze",
            "camera_fault",
            "camera_frozen",
            "froze",
        ),
        frame(
            "camera black",
            "black",
            "camera_fault",
            "camera_dark",
            "black",
        ),
        frame(
            "camera saturated",
            "saturate",
            "camera_fault",
            "camera_saturated",
            "saturated",
        ),
        frame(
            "camera stops",
            "stop",
            "perception_timeout",
            "none",
            "perception_timeout",
        ),
        Case {
            name: "perception stopped, a new one started",
            injection: Injection::Restart,
            realtime: false,
            outcome: "perception_fault",
            fault: "second_estimate_publisher",
            line_names: "second publisher",
            target_pct: 60.0,
            args: &[],
        },
        Case {
            name: "second estimate publisher",
            injection: Injection::SecondPublisher,
            realtime: false,
            outcome: "perception_fault",
            fault: "second_estimate_publisher",
            line_names: "second publisher",
            target_pct: 60.0,
            args: &[],
        },
        signal(
            "rt-control SIGKILL",
            "rt-control",
            libc::SIGKILL,
            None,
            "rt_control_died",
            "rt_control_died",
            "rt-control died (signal 9)",
        ),
        signal(
            "pour-sim (the robot) SIGKILL",
            "pour-sim",
            libc::SIGKILL,
            None,
            "robot_lost",
            "robot_lost",
            "robot is lost",
        ),
        Case {
            name: "container removed mid-pour",
            injection: Injection::Scene {
                at_ms: Some(sim::scenario::REMOVE_AT_MS),
            },
            realtime: false,
            outcome: "container_lost",
            fault: "none",
            line_names: "container_lost",
            target_pct: 60.0,
            args: &["--scenario", "cup-removed"],
        },
        scene(
            "can runs empty",
            "can_empty",
            60.0,
            &["--scenario", "can-nearly-empty"],
        ),
        scene(
            "target beyond the container (100 %)",
            "container_full",
            100.0,
            &[],
        ),
        Case {
            name: "foam that never settles (5 s hold)",
            injection: Injection::RogueAsPerception("foam-stuck"),
            realtime: false,
            outcome: "foam_timeout",
            fault: "none",
            line_names: "foam",
            target_pct: 60.0,
            args: &["--controller-config", FOAM_TIMEOUT_CONFIG],
        },
        Case {
            name: "CPU hog on both cores, real time",
            injection: Injection::Scene { at_ms: None },
            realtime: true,
            outcome: "done",
            fault: "none",
            line_names: "",
            target_pct: 60.0,
            args: &["--hog"],
        },
    ]
}

/// What one case produced.
#[derive(Debug, Clone)]
pub struct CaseResult {
    pub case: Case,
    /// `pour`'s exit status (`None`: killed by a signal).
    pub exit_code: Option<i32>,
    /// The JSON object `pour sim --json` printed (`Null` if none).
    pub summary: Value,
    /// JSON objects on stdout (must be exactly one).
    pub json_objects: usize,
    /// `pour`'s own lines on stderr (`pour: ...`).
    pub operator_lines: Vec<String>,
    /// Everything on stderr, for messages.
    pub stderr: String,
    /// Robot time the fault went in, ns (`None`: never injected).
    pub injected_ns: Option<u64>,
    /// Robot time from injection to the controller's decision to end the
    /// pour (`end_decided_s`), ms.
    pub detection_ms: Option<f64>,
    /// The scale's level above the target at the end, % of the height (0
    /// when at or under it).
    pub overpour_pct: f64,
    /// The next `pour sim` on the same instance ended `done`.
    pub next_pour_done: bool,
    /// Wall time from a signal to `pour` exiting with its report, ms.
    pub reported_after_ms: Option<f64>,
}

/// Runs `case` on instance `instance` (unique per run) with a coke pour on
/// seed 900, then a plain water 40 % on seed 901 on the same instance.
pub fn run(case: &Case, instance: &str) -> Result<CaseResult, String> {
    let report = std::env::temp_dir().join(format!("pour-fault-{instance}.json"));
    let _ = std::fs::remove_file(&report);
    let mut pour = Command::new(bin("pour"));
    pour.args([
        "sim",
        "--drink",
        "coke",
        "--seed",
        FAULTED_POUR_SEED,
        "--json",
    ])
    .args(["--target", &case.target_pct.to_string()])
    .args(case.args)
    .args(["--instance", instance])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    if case.realtime {
        pour.arg("--realtime");
    }
    if let Injection::RogueAsPerception(mode) = case.injection {
        pour.arg("--perception")
            .arg(bin("rogue-estimates"))
            .env("POUR_ROGUE_FAULT", mode)
            .env("POUR_ROGUE_AFTER_LEVEL", INJECT_AT_LEVEL.to_string())
            .env("POUR_ROGUE_REPORT", &report);
    }
    if let Injection::FrameTamper(mode) = case.injection {
        pour.arg("--perception")
            .arg(bin("frame-tamper"))
            .env(crate::frame_tamper::FAULT_ENV, mode)
            .env(crate::frame_tamper::REPORT_ENV, &report);
    }
    let child = pour.spawn().map_err(|e| format!("starting pour: {e}"))?;
    let pid = child.id();
    if matches!(
        case.injection,
        Injection::SecondPublisher | Injection::Signal { .. } | Injection::Restart
    ) {
        // The launcher refuses to start beside another live node of its
        // instance: the injector's come up once the cell runs (pour-sim is
        // started last; before, `pour-sim --check` runs alone).
        let deadline = Instant::now() + Duration::from_secs(30);
        while child_named(pid, "pour-sim").is_none() || child_named(pid, "rt-control").is_none() {
            if Instant::now() > deadline {
                return Err("the cell did not start".to_string());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // A process of the test's own beside the cell, stopped after the pour.
    let mut intruder = None;
    let mut injected_ns = None;
    let mut signalled_at = None;
    match case.injection {
        Injection::RogueAsPerception(_) | Injection::FrameTamper(_) => {}
        Injection::Scene { at_ms } => injected_ns = at_ms.map(|ms| ms * 1_000_000),
        Injection::SecondPublisher => {
            intruder = Some(
                Command::new(bin("rogue-estimates"))
                    .args(["--instance", instance, "--second-publisher"])
                    .env("POUR_ROGUE_AFTER_LEVEL", INJECT_AT_LEVEL.to_string())
                    .env("POUR_ROGUE_REPORT", &report)
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| format!("starting the rogue: {e}"))?,
            );
        }
        Injection::Signal { .. } | Injection::Restart => {
            // A restart is a hung perception (SIGSTOP) and a new one.
            let (process, signal, then_cont_ms) = match case.injection {
                Injection::Signal {
                    process,
                    signal,
                    then_cont_ms,
                } => (process, signal, then_cont_ms),
                _ => ("perception", libc::SIGSTOP, None),
            };
            let at = match wait_mid_pour(instance, Duration::from_secs(60)) {
                Ok(at) => at,
                Err(e) => {
                    let output = child.wait_with_output().map_err(|e| e.to_string())?;
                    return Err(format!(
                        "{e}; pour said: {}",
                        String::from_utf8_lossy(&output.stderr).trim()
                    ));
                }
            };
            let target = child_named(pid, process)
                .ok_or_else(|| format!("no {process} under pour (pid {pid})"))?;
            // SAFETY: kill(2) on a pid just read from /proc; no memory effects.
            unsafe {
                libc::kill(target as libc::pid_t, signal);
            }
            injected_ns = Some(at);
            if case.injection == Injection::Restart {
                intruder = Some(
                    Command::new(bin("perception"))
                        .args(["--instance", instance])
                        .stdout(Stdio::null())
                        .stderr(Stdio::null())
                        .spawn()
                        .map_err(|e| format!("starting the new perception: {e}"))?,
                );
            } else {
                signalled_at = Some(Instant::now());
            }
            if let Some(ms) = then_cont_ms {
                std::thread::sleep(Duration::from_millis(ms));
                // SAFETY: as above.
                unsafe {
                    libc::kill(target as libc::pid_t, libc::SIGCONT);
                }
            }
        }
    }
    let output = child
        .wait_with_output()
        .map_err(|e| format!("waiting for pour: {e}"))?;
    let reported_after_ms = signalled_at.map(|t| t.elapsed().as_secs_f64() * 1e3);
    if let Some(mut r) = intruder {
        let _ = r.kill();
        let _ = r.wait();
    }
    if let Injection::FrameTamper(_) = case.injection {
        injected_ns = crate::frame_tamper::Injection::read(&report)
            .ok()
            .map(|i| i.capture_time_ns);
    }
    if injected_ns.is_none() {
        injected_ns = std::fs::read_to_string(&report)
            .ok()
            .and_then(|t| serde_json::from_str::<Value>(&t).ok())
            .and_then(|v| v["injected_ns"].as_u64());
    }
    let _ = std::fs::remove_file(&report);
    let stdout = String::from_utf8_lossy(&output.stdout);
    let objects: Vec<Value> = stdout
        .lines()
        .filter_map(|l| serde_json::from_str(l.trim()).ok())
        .collect();
    let summary = objects.first().cloned().unwrap_or(Value::Null);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    let detection_ms = match (summary["end_decided_s"].as_f64(), injected_ns) {
        (Some(decided_s), Some(ns)) => Some(decided_s * 1e3 - ns as f64 / 1e6),
        _ => None,
    };
    let overpour_pct = match (
        summary["final_level_pct_scale"].as_f64(),
        summary["target_pct"].as_f64(),
    ) {
        (Some(level), Some(target)) => (level - target).max(0.0),
        _ => 0.0,
    };
    let next = Command::new(bin("pour"))
        .args(["sim", "--drink", "water", "--target", "40", "--json"])
        .args(["--seed", NEXT_POUR_SEED])
        .args(["--instance", instance])
        .output()
        .map_err(|e| format!("running the next pour: {e}"))?;
    let next_done = serde_json::from_str::<Value>(String::from_utf8_lossy(&next.stdout).trim())
        .is_ok_and(|v| v["outcome"] == "done");
    Ok(CaseResult {
        case: *case,
        exit_code: output.status.code(),
        json_objects: objects.len(),
        summary,
        operator_lines: stderr
            .lines()
            .filter(|l| l.starts_with("pour: "))
            .map(str::to_string)
            .collect(),
        stderr,
        injected_ns,
        detection_ms,
        overpour_pct,
        next_pour_done: next_done,
        reported_after_ms,
    })
}

/// Waits until the controller of `instance` is pouring and perception's
/// level is at [`INJECT_AT_LEVEL`]; returns the robot time then, ns.
pub fn wait_mid_pour(instance: &str, within: Duration) -> Result<u64, String> {
    shared_types::services::quiet_iceoryx2_log();
    let instance = Instance::new(instance).map_err(|e| e.to_string())?;
    let node = instance.node("fault-injector").map_err(|e| e.to_string())?;
    let status = instance
        .controller_status(&node)
        .map_err(|e| e.to_string())?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("{e:?}"))?;
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        while let Some(s) = status.receive().map_err(|e| format!("{e:?}"))? {
            let s: &ControllerStatus = &s;
            let pouring = matches!(
                s.stage(),
                Some(Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam)
            );
            if s.validate().is_ok() && pouring && f64::from(s.liquid_level) >= INJECT_AT_LEVEL {
                return Ok(s.time_ns);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err("the pour never reached the injection level".to_string())
}

/// The Markdown table of results, for BENCHMARKS.md.
pub fn markdown(results: &[CaseResult]) -> String {
    let mut out = String::from(
        "| fault | detection ms | reported after ms | outcome | fault named | spill ml | overpour % | upright | exit | next pour |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        let s = &r.summary;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} |\n",
            r.case.name,
            r.detection_ms
                .map_or("-".to_string(), |d| format!("{d:.0}")),
            r.reported_after_ms
                .map_or("-".to_string(), |d| format!("{d:.0}")),
            s["outcome"].as_str().unwrap_or("(none)"),
            s["fault"].as_str().unwrap_or("(none)"),
            s["spill_ml"]
                .as_f64()
                .map_or("-".to_string(), |v| format!("{v:.1}")),
            r.overpour_pct,
            s["upright"],
            r.exit_code.map_or("signal".to_string(), |c| c.to_string()),
            if r.next_pour_done { "done" } else { "FAILED" },
        ));
        if let Some(ml) = s["recovery_poured_ml"].as_f64() {
            out.push_str(&format!(
                "| ... recovery controller: {:.2} s to upright, {ml:.1} ml poured meanwhile | | | | | | | | | |\n",
                s["recovery_s"].as_f64().unwrap_or(f64::NAN)
            ));
        }
    }
    out
}
