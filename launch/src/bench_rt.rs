//! `pour bench rt`: rt-control ticked in real time, as a Panda ticks it.
//!
//! This process plays the robot: a clock thread (SCHED_FIFO where the host
//! grants it) sleeps to each 1 ms deadline on CLOCK_MONOTONIC, publishes
//! the arm state, wakes rt-control and waits for its command until just
//! before the next deadline; a command that comes later is lost, as on
//! FCI. Around it a toy glass whose level rises with the tilt, seen by a
//! toy camera at 60 Hz with 25 ms latency, so that rt-control pours (pre-
//! pour, initial pour, pour law, settle) again and again for the whole run.
//!
//! Measured here: the clock's wake-up jitter (how late after its deadline
//! the thread runs: the host's real-time quality) and the round trip to
//! rt-control's command. Measured by rt-control and read from its status:
//! its cycle's compute time and whether it got SCHED_FIFO. `--hog` runs a
//! CPU-bound process on every core (normal priority) meanwhile.

use crate::supervisor::{binary_dir, describe, sibling, Cell};
use anyhow::{anyhow, bail, Context, Result};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use serde::Serialize;
use shared_types::realtime::{enter_realtime, refusal_warning, RealtimeRequest};
use shared_types::services::{wait_wakeup, Woken};
use shared_types::{
    ArmState, Clock, ControllerStatus, FixedName, Instance, LevelEstimate, PourRequest, Schedule,
    Stage, Validate, LAYOUT_VERSION, NS_PER_MS, POUR_JOINT,
};
use std::time::{Duration, Instant};

/// What to run.
#[derive(Debug, Clone)]
pub struct RtBench {
    /// Robot time to run, s (the clock runs at wall-clock rate).
    pub seconds: f64,
    /// A CPU hog on every core during the run.
    pub hog: bool,
    /// The clock thread's SCHED_FIFO priority (below rt-control's 80).
    pub clock_priority: i32,
}

/// The figures, one JSON object.
#[derive(Debug, Clone, Serialize)]
pub struct RtFigures {
    pub seconds: f64,
    pub hog: bool,
    pub ticks: u64,
    /// rt-control's cycle, from its status: state in hand to command sent.
    pub cycle_compute_p50_us: f64,
    pub cycle_compute_p99_us: f64,
    pub cycle_compute_max_us: f64,
    /// How late the clock thread woke after each 1 ms deadline.
    pub wakeup_jitter_p50_us: f64,
    pub wakeup_jitter_p99_us: f64,
    pub wakeup_jitter_p999_us: f64,
    pub wakeup_jitter_max_us: f64,
    /// From the state published to rt-control's command received.
    pub round_trip_p50_us: f64,
    pub round_trip_p99_us: f64,
    pub round_trip_p999_us: f64,
    pub round_trip_max_us: f64,
    /// Ticks whose command did not come back before the next deadline.
    pub deadline_misses: u64,
    /// rt-control ran under SCHED_FIFO (its status says).
    pub rt_priority_granted: bool,
    /// rt-control's memory was locked.
    pub memory_locked: bool,
    /// This clock thread ran under SCHED_FIFO.
    pub clock_rt_priority_granted: bool,
    /// Pours rt-control finished during the run.
    pub pours_finished: u64,
}

/// Joint 7 with the can upright (rt-control's `UPRIGHT_Q7_RAD`, pi/4): the
/// toy arm starts there and reads the tilt as the angle from it.
const UPRIGHT_Q7_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// The toy camera's rate and latency: the simulator's defaults.
const FRAME_RATE_HZ: f64 = 60.0;
/// Each command must be back this long before the next deadline, ns (as
/// pour-sim gives a controller most of the cycle).
const ANSWER_MARGIN_NS: u64 = 100_000;
/// The toy glass fills at this rate per rad of tilt past the lip, fraction
/// of its height per s: a 60 % pour takes a few seconds, as a real one.
const FILL_PER_RAD_S: f64 = 0.35;
/// The lip: below this tilt nothing flows, rad (about 40 degrees).
const LIP_RAD: f64 = 0.7;
/// Level of the glass at the start of each pour, fraction.
const START_LEVEL: f64 = 0.1;
/// Target of each pour, fraction.
const TARGET_LEVEL: f32 = 0.6;
/// After a pour, the next request waits this many ticks for the fresh
/// glass to be seen (the frames in flight still show the full one).
const NEXT_POUR_AFTER_TICKS: u64 = 300;

/// Sleeps until `deadline_ns` on CLOCK_MONOTONIC (absolute: no drift).
fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: ts is a valid timespec; the remainder is not asked for.
    // EINTR only wakes it early, which the jitter then shows as negative
    // (clamped to 0).
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        );
    }
}

fn histogram() -> Result<Histogram<u64>> {
    // ns, 1 ns .. 1 s, 3 significant digits.
    Histogram::new_with_bounds(1, 1_000_000_000, 3).map_err(|e| anyhow!("histogram: {e}"))
}

fn us(h: &Histogram<u64>, q: f64) -> f64 {
    (h.value_at_quantile(q) as f64 / 1e3 * 100.0).round() / 100.0
}

fn max_us(h: &Histogram<u64>) -> f64 {
    (h.max() as f64 / 1e3 * 100.0).round() / 100.0
}

/// Runs the bench.
pub fn run(bench: &RtBench) -> Result<RtFigures> {
    if !(bench.seconds.is_finite() && (1.0..=3600.0).contains(&bench.seconds)) {
        bail!("--seconds {} is outside 1-3600", bench.seconds);
    }
    let dir = binary_dir();
    let control_bin = sibling(&dir, "rt-control")?;
    let pour_bin = sibling(&dir, "pour")?;
    shared_types::services::quiet_iceoryx2_log();
    let name = format!("bench-rt-{}", std::process::id());
    let instance = Instance::new(&name).map_err(|e| anyhow!("{e}"))?;
    let node = instance.node("robot")?;
    let state_topic = instance.arm_state(&node)?;
    let states = state_topic.publisher_builder().create()?;
    let commands = instance.arm_command(&node)?.subscriber_builder().create()?;
    let wake_rt = instance
        .wake_rt_control(&node)?
        .notifier_builder()
        .create()?;
    let wake_me = instance.wake_sim(&node)?.listener_builder().create()?;
    let estimates = instance
        .level_estimates(&node)?
        .publisher_builder()
        .create()?;
    let request_topic = instance.pour_requests(&node)?;
    let requests = request_topic.publisher_builder().create()?;
    let statuses = instance
        .controller_status(&node)?
        .subscriber_builder()
        .create()?;
    let schedule = Schedule::new(
        Clock::Realtime,
        FRAME_RATE_HZ,
        shared_types::schedule::DEFAULT_PERCEPTION_LATENCY_MS,
    )?;
    let schedule_topic = instance.schedule(&node)?;
    let schedule_out = schedule_topic.publisher_builder().create()?;

    let mut cell = Cell::default();
    cell.spawn(
        "rt-control",
        &control_bin,
        &["--instance".to_string(), name.clone()],
    )?;
    if bench.hog {
        for _ in 0..std::thread::available_parallelism().map_or(2, |n| n.get()) {
            cell.spawn("hog", &pour_bin, &["bench".into(), "hog".into()])?;
        }
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    while state_topic.dynamic_config().number_of_subscribers() == 0
        || request_topic.dynamic_config().number_of_subscribers() == 0
        || schedule_topic.dynamic_config().number_of_subscribers() == 0
    {
        if let Some((who, st)) = cell.exited() {
            bail!("{who} exited during start-up ({})", describe(st));
        }
        if Instant::now() > deadline {
            bail!("rt-control did not connect within 20 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    schedule_out.send_copy(schedule)?;
    let coke = FixedName::new("coke").ok_or_else(|| anyhow!("name"))?;
    let mut request_id = 1;
    requests.send_copy(PourRequest::pour(request_id, TARGET_LEVEL, coke, coke))?;

    let (granted, refused) = enter_realtime(&RealtimeRequest {
        fifo_priority: (bench.clock_priority != 0).then_some(bench.clock_priority),
        cpu: None,
        require: false,
    })?;
    if let Some(line) = refusal_warning("pour bench rt (clock)", &refused) {
        eprintln!("{line}");
    }

    let mut jitter = histogram()?;
    let mut round_trip = histogram()?;
    let ticks = (bench.seconds * 1000.0) as u64;
    let mut q7_cmd = UPRIGHT_Q7_RAD;
    let mut q = [0.0; 7];
    q[POUR_JOINT] = UPRIGHT_Q7_RAD;
    let mut level = START_LEVEL;
    // (capture tick, level) of frames exposed, not yet due.
    let mut frames: std::collections::VecDeque<(u64, f64)> = Default::default();
    let mut next_frame = 0u64;
    let mut lost_in_a_row = 0u32;
    let mut misses = 0u64;
    let mut last_status: Option<ControllerStatus> = None;
    let mut pours_finished = 0u64;
    let mut next_request_at: Option<u64> = None;
    let start_ns = crate::bench_ipc::monotonic_ns() + NS_PER_MS;
    for tick in 0..ticks {
        let due_ns = start_ns + tick * NS_PER_MS;
        sleep_until(due_ns);
        let woke_ns = crate::bench_ipc::monotonic_ns();
        jitter.saturating_record(woke_ns.saturating_sub(due_ns).max(1));

        // The toy world: the tilt follows the command, the glass fills.
        let tilt_rad = q7_cmd - UPRIGHT_Q7_RAD;
        level = (level + FILL_PER_RAD_S * (tilt_rad - LIP_RAD).max(0.0) * 1e-3).min(1.0);
        q[POUR_JOINT] = q7_cmd;
        let time_ns = schedule.time_ns(tick);
        if tick >= schedule.frame_tick(next_frame) {
            frames.push_back((tick, level));
            next_frame += 1;
        }
        while let Some(&(capture_tick, seen)) = frames.front() {
            if schedule.estimate_due_tick(capture_tick) > tick {
                break;
            }
            frames.pop_front();
            estimates.send_copy(LevelEstimate::seen(
                capture_tick,
                schedule.time_ns(capture_tick),
                seen as f32,
                seen as f32,
            ))?;
        }
        states.send_copy(ArmState {
            layout_version: LAYOUT_VERSION,
            faults: 0,
            tick,
            time_ns,
            q_rad: q,
            dq_rad_s: [0.0; 7],
            q_cmd_rad: q,
            lost_commands: lost_in_a_row,
            reserved: 0,
        })?;
        let sent_ns = crate::bench_ipc::monotonic_ns();
        wake_rt.notify()?;
        let answer_by_ns = due_ns + NS_PER_MS - ANSWER_MARGIN_NS;
        let mut answered = false;
        while !answered {
            while let Some(c) = commands.receive()? {
                if c.tick == tick && c.validate().is_ok() {
                    q7_cmd = c.q_rad[POUR_JOINT];
                    answered = true;
                }
            }
            let now = crate::bench_ipc::monotonic_ns();
            if answered || now >= answer_by_ns {
                break;
            }
            if wait_wakeup(&wake_me, Duration::from_nanos(answer_by_ns - now))
                .map_err(|e| anyhow!("waiting for rt-control: {e:?}"))?
                == Woken::Interrupted
            {
                bail!("interrupted");
            }
        }
        if answered {
            round_trip.saturating_record(
                crate::bench_ipc::monotonic_ns()
                    .saturating_sub(sent_ns)
                    .max(1),
            );
            lost_in_a_row = 0;
        } else {
            misses += 1;
            lost_in_a_row += 1;
        }
        // Statuses every 10 ms; a finished pour starts the next one in a
        // fresh glass.
        while let Some(s) = statuses.receive()? {
            if s.validate().is_ok() {
                last_status = Some(*s);
            }
        }
        let finished = last_status
            .is_some_and(|s| s.request_id == request_id && s.stage() == Some(Stage::Finished));
        if finished && next_request_at.is_none() {
            pours_finished += 1;
            level = START_LEVEL;
            next_request_at = Some(tick + NEXT_POUR_AFTER_TICKS);
        }
        if next_request_at.is_some_and(|t| tick >= t) {
            next_request_at = None;
            request_id += 1;
            requests.send_copy(PourRequest::pour(request_id, TARGET_LEVEL, coke, coke))?;
        }
        if let Some((who, st)) = cell.exited() {
            bail!("{who} died during the run ({})", describe(st));
        }
    }
    // The last status, after the run: rt-control's own figures.
    std::thread::sleep(Duration::from_millis(20));
    while let Some(s) = statuses.receive().context("reading the status")? {
        if s.validate().is_ok() {
            last_status = Some(*s);
        }
    }
    drop(cell);
    let status = last_status.ok_or_else(|| anyhow!("rt-control never reported"))?;
    let t = status.timing;
    Ok(RtFigures {
        seconds: bench.seconds,
        hog: bench.hog,
        ticks,
        cycle_compute_p50_us: f64::from(t.compute_p50_us),
        cycle_compute_p99_us: f64::from(t.compute_p99_us),
        cycle_compute_max_us: f64::from(t.compute_max_us),
        wakeup_jitter_p50_us: us(&jitter, 0.5),
        wakeup_jitter_p99_us: us(&jitter, 0.99),
        wakeup_jitter_p999_us: us(&jitter, 0.999),
        wakeup_jitter_max_us: max_us(&jitter),
        round_trip_p50_us: us(&round_trip, 0.5),
        round_trip_p99_us: us(&round_trip, 0.99),
        round_trip_p999_us: us(&round_trip, 0.999),
        round_trip_max_us: max_us(&round_trip),
        deadline_misses: misses,
        rt_priority_granted: status.flags & ControllerStatus::FLAG_RT_PRIORITY != 0,
        memory_locked: status.flags & ControllerStatus::FLAG_MEMORY_LOCKED != 0,
        clock_rt_priority_granted: granted.fifo_priority.is_some(),
        pours_finished,
    })
}

/// `pour bench hog`: burns one core until stopped (for `--hog`).
pub fn hog() -> ! {
    let mut x = 0u64;
    loop {
        x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
    }
}
