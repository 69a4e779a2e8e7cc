//! `cargo bench -p rt-control --bench cycle`: what one `Controller::step`
//! costs, tick by tick, over whole pours (pre-pour, initial pour, the pour
//! law, settle), against a toy glass that fills with the tilt and a camera
//! at 60 Hz with 25 ms latency.
//!
//! Two runs: hot (ticks back to back: the code's own cost) and paced (a
//! 1 ms sleep between ticks, as on the robot: caches and the CPU's idle
//! states cost their share). Prints p50, p99, p99.9 and max of the step's
//! wall time. The process's whole cycle (IPC included) is `pour bench rt`.

use rt_control::{q7_from_tilt, tilt_from_q7, Controller, ControllerConfig, Inputs, Outputs};
use shared_types::{FixedName, LevelEstimate, PourRequest, Stage, NS_PER_MS};
use std::time::{Duration, Instant};

/// The glass fills at this rate per rad of tilt past the lip, fraction/s.
const FILL_PER_RAD_S: f64 = 0.35;
/// Below this tilt nothing flows, rad.
const LIP_RAD: f64 = 0.7;
/// A camera frame every this many ticks (60 Hz), its estimate this much
/// later (25 ms).
const FRAME_EVERY_TICKS: u64 = 17;
const LATENCY_TICKS: u64 = 25;
/// After a pour, the next request waits for the fresh glass to be seen.
const NEXT_POUR_AFTER_TICKS: u64 = 300;

fn percentile(sorted: &[u64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k] as f64 / 1e3
}

/// Steps the controller through pours for `ticks` ticks; returns each
/// step's wall time, ns, and the pours finished.
fn pours(ticks: u64, pace: Option<Duration>) -> (Vec<u64>, u64) {
    let mut controller = Controller::new(ControllerConfig::default()).expect("defaults");
    let mut outputs = Outputs::default();
    let coke = FixedName::new("coke").expect("name");
    let mut request_id = 1;
    let mut request = Some(PourRequest::pour(request_id, 0.6, coke, coke));
    let mut q7 = q7_from_tilt(0.0);
    let mut level = 0.1;
    let mut frames: std::collections::VecDeque<(u64, f64)> = Default::default();
    let mut estimate = None;
    let mut costs = Vec::with_capacity(ticks as usize);
    let mut next_request_at = None;
    for tick in 0..ticks {
        let tilt = tilt_from_q7(q7);
        level = (level + FILL_PER_RAD_S * (tilt - LIP_RAD).max(0.0) * 1e-3).min(1.0);
        if tick % FRAME_EVERY_TICKS == 0 {
            frames.push_back((tick, level));
        }
        while frames
            .front()
            .is_some_and(|(t, _)| t + LATENCY_TICKS < tick)
        {
            if let Some((t, seen)) = frames.pop_front() {
                estimate = Some(LevelEstimate::seen(
                    t / FRAME_EVERY_TICKS,
                    t * NS_PER_MS,
                    seen as f32,
                    seen as f32,
                ));
            }
        }
        let inputs = Inputs {
            time_ns: tick * NS_PER_MS,
            tilt_rad: tilt,
            arm_faults: 0,
            estimate,
            request: request.take(),
            refused_request: None,
            fault: None,
        };
        let started = Instant::now();
        controller.step(&inputs, &mut outputs);
        costs.push(started.elapsed().as_nanos() as u64);
        q7 = q7_from_tilt(outputs.tilt_cmd_rad);
        // A finished pour: a fresh glass, and the next request once the
        // camera has shown it (the frames in flight still show the full one).
        if controller.stage() == Stage::Finished && next_request_at.is_none() {
            level = 0.1;
            next_request_at = Some(tick + NEXT_POUR_AFTER_TICKS);
        }
        if next_request_at.is_some_and(|t| tick >= t) {
            next_request_at = None;
            request_id += 1;
            request = Some(PourRequest::pour(request_id, 0.6, coke, coke));
        }
        if let Some(p) = pace {
            std::thread::sleep(p);
        }
    }
    (costs, request_id - 1)
}

fn report(what: &str, (mut costs, pours): (Vec<u64>, u64)) {
    costs.sort_unstable();
    println!(
        "Controller::step, {what}: p50 {:.2} us, p99 {:.2} us, p99.9 {:.2} us, max {:.2} us over {} ticks, {pours} pours",
        percentile(&costs, 0.5),
        percentile(&costs, 0.99),
        percentile(&costs, 0.999),
        *costs.last().unwrap_or(&0) as f64 / 1e3,
        costs.len()
    );
}

fn main() {
    report("hot (back to back)", pours(600_000, None));
    report(
        "paced (1 ms sleep between ticks)",
        pours(10_000, Some(Duration::from_millis(1))),
    );
}
