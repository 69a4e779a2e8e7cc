//! The control process's loop: woken by the robot's tick, reads the newest
//! arm state, estimate and request, steps the controller, and answers with
//! the joint command for that tick. Estimates are used when the cell's
//! schedule (published by the clock's owner) says they may be: in lockstep
//! at their due tick, in real time on arrival. Everything is set up before
//! the loop; inside it nothing allocates, and it blocks only on the tick's
//! event.

use anyhow::{anyhow, Context, Result};
use iceoryx2::prelude::*;
use rt_control::estimate_gate::{EstimateGate, GateLimits};
use rt_control::{
    q7_from_tilt, tilt_from_q7, Controller, ControllerConfig, CycleStats, Inputs, Outputs,
    PendingEstimates,
};
use shared_types::realtime::{enter_realtime, refusal_warning, RealtimeRequest};
use shared_types::services::{quiet_iceoryx2_log, wait_wakeup, wake_sim, Woken};
use shared_types::{
    ArmCommand, ControllerStatus, Fault, Instance, InvalidSample, LevelEstimate, Schedule,
    SequenceCheck, Stage, Validate, LAYOUT_VERSION, NS_PER_MS, POUR_JOINT,
};
use std::time::{Duration, Instant};

/// Longest block on the tick event before looking at signals and at the
/// robot's clock again.
const WAIT: Duration = Duration::from_millis(10);
/// No tick for this long mid-request and the robot is lost, in real time.
/// A second line of defence: the launcher sees a dead robot process within
/// its 2 ms poll, and a Panda stops on its own reflex after 20 missed
/// commands; this must not trip on a simulated robot that renders late on
/// a loaded host (50 ms did, under two builds and a hog).
const REALTIME_CLOCK_LOST: Duration = Duration::from_millis(200);
/// ... in lockstep, where the clock may wait on a slow perception
/// (`Schedule::LOCKSTEP_ESTIMATE_WAIT`) or a slow render.
const LOCKSTEP_CLOCK_LOST: Duration = Duration::from_secs(5);
/// A takeover is over once the can is this close to upright, rad (1 deg).
const TAKEOVER_UPRIGHT_RAD: f64 = 0.017_453_292_519_943_295;
/// At most this many missed ticks are caught up (more than 20 in a row and
/// the robot has stopped anyway).
const MAX_CATCH_UP_TICKS: u64 = 20;
/// After SIGTERM, no tick for this long means the robot's clock has
/// stopped (the robot holds position on its own): nothing left to do.
const CLOCK_GONE: Duration = Duration::from_millis(500);
/// After SIGTERM, how long the robot's clock gets to bring the can upright.
const STOP_GRACE: Duration = Duration::from_secs(10);

/// How the control loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// SIGTERM/SIGINT, the can upright (or the clock gone at rest).
    Stopped,
    /// The robot's clock stopped mid-request: nothing to command.
    RobotLost { silent_ms: u64 },
}

/// What the process was asked to do besides pouring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Takeover {
    /// Take over an arm whose controller died: clear its reflex (error
    /// recovery) and bring the can upright, under this request id.
    pub recover_request_id: Option<u64>,
}

/// Runs until SIGTERM/SIGINT; a pour in progress is aborted first and the
/// can brought upright. `realtime` is asked for once every port exists
/// (locked memory must not stop iceoryx2 from mapping its segments).
pub fn run(
    instance: &str,
    config: ControllerConfig,
    realtime: &RealtimeRequest,
    takeover: Takeover,
) -> Result<Ended> {
    quiet_iceoryx2_log();
    let instance = Instance::new(instance)?;
    let node = instance.node("rt-control")?;
    // Before the arm state: the clock's owner starts ticking once we
    // listen, and its schedule is already in the service's history.
    let schedules = instance.schedule(&node)?.subscriber_builder().create()?;
    let states = instance.arm_state(&node)?.subscriber_builder().create()?;
    let commands = instance.arm_command(&node)?.publisher_builder().create()?;
    let estimates = instance
        .level_estimates(&node)?
        .subscriber_builder()
        .create()?;
    let requests = instance
        .pour_requests(&node)?
        .subscriber_builder()
        .create()?;
    let status_out = instance
        .controller_status(&node)?
        .publisher_builder()
        .create()?;
    let wake_me = instance
        .wake_rt_control(&node)?
        .listener_builder()
        .create()?;
    let wake_sim = instance.wake_sim(&node)?.notifier_builder().create()?;
    let mut controller = Controller::new(config).map_err(|e| anyhow!("configuration: {e}"))?;
    let mut stats = CycleStats::new()?;
    let (granted, refused_rt) =
        enter_realtime(realtime).map_err(|e| anyhow!("real-time set-up (--require-rt): {e}"))?;
    if let Some(line) = refusal_warning("rt-control", &refused_rt) {
        eprintln!("{line}");
    }
    let mut rt_flags = 0;
    if granted.fifo_priority.is_some() {
        rt_flags |= ControllerStatus::FLAG_RT_PRIORITY;
    }
    if granted.memory_locked {
        rt_flags |= ControllerStatus::FLAG_MEMORY_LOCKED;
    }

    let mut outputs = Outputs::default();
    let mut ticks = SequenceCheck::new();
    let mut gate = EstimateGate::new();
    let gate_limits = |schedule: Option<&Schedule>| GateLimits {
        frame_period_ns: schedule.map_or(
            // No schedule yet: the fastest camera a schedule may name.
            NS_PER_MS,
            |s| (s.frame_period_ms() * 1e6) as u64,
        ),
        deadline_ns: config.estimate_deadline_ms * NS_PER_MS,
    };
    // The error recovery is asked for until the arm reports no fault,
    // then the can comes upright under the takeover's request.
    let mut recovering = takeover.recover_request_id;
    let mut estimate: Option<LevelEstimate> = None;
    let mut pending = PendingEstimates::new();
    let mut schedule: Option<Schedule> = None;
    let mut hold_joints: Option<[f64; 7]> = None;
    let mut refused = Refused::default();
    let mut stopping: Option<Instant> = None;
    let mut iterations = 0u64;
    let mut last_tick_at = Instant::now();
    let mut last_tick: Option<u64> = None;
    let mut last_state_time_ns = 0u64;
    let mut previous_state_at: Option<Instant> = None;
    loop {
        iterations += 1;
        if iterations.is_multiple_of(64) && stopping.is_none() && node.wait(Duration::ZERO).is_err()
        {
            stopping = Some(Instant::now());
        }
        let at_rest = matches!(controller.stage(), Stage::Idle | Stage::Finished);
        if let Some(since) = stopping {
            let clock_gone = last_tick_at.elapsed() > CLOCK_GONE;
            if at_rest || clock_gone || since.elapsed() > STOP_GRACE {
                return Ok(Ended::Stopped);
            }
        }
        let woken = wait_wakeup(&wake_me, WAIT)
            .map_err(|e| anyhow!("waiting for the robot's tick: {e:?}"))?;
        if woken == Woken::Interrupted && stopping.is_none() {
            stopping = Some(Instant::now());
        }
        let mut state = None;
        while let Some(sample) = states.receive().context("receiving the arm state")? {
            if sample.validate().is_ok() && ticks.accept(sample.tick).is_ok() {
                state = Some(*sample);
            }
        }
        let Some(state) = state else {
            // No tick: at rest that is a robot with nothing to do; mid-
            // request the robot (or its link) is lost. Say so in the
            // status, as far as anyone still listens, and stop.
            let lost_after = if schedule.is_some_and(|s| s.lockstep()) {
                LOCKSTEP_CLOCK_LOST
            } else {
                REALTIME_CLOCK_LOST
            };
            let silent = last_tick_at.elapsed();
            if last_tick.is_some() && !at_rest && silent > lost_after {
                let inputs = Inputs {
                    time_ns: last_state_time_ns + nanos(silent),
                    tilt_rad: outputs.status.tilt_rad.into(),
                    arm_faults: 0,
                    estimate,
                    request: None,
                    refused_request: None,
                    fault: Some(Fault::RobotClockLost),
                };
                controller.step(&inputs, &mut outputs);
                outputs.status.timing = stats.timing();
                outputs.status.flags |= rt_flags;
                status_out
                    .send_copy(outputs.status)
                    .context("publishing the status")?;
                return Ok(Ended::RobotLost {
                    silent_ms: u64::try_from(silent.as_millis()).unwrap_or(u64::MAX),
                });
            }
            continue;
        };
        last_state_time_ns = state.time_ns;
        // The tick's compute time runs from here to its command sent.
        let state_at = Instant::now();
        last_tick_at = state_at;
        while let Some(sample) = schedules.receive().context("receiving the schedule")? {
            match sample.validate() {
                Ok(()) => schedule = Some(*sample),
                Err(why) => refused.schedule(why),
            }
        }
        if matches!(controller.stage(), Stage::Idle | Stage::Finished) {
            // Between requests a restarted perception is welcome.
            gate.new_request();
        }
        let mut fault = None;
        while let Some(sample) = estimates.receive().context("receiving an estimate")? {
            let limits = gate_limits(schedule.as_ref());
            match gate.check(&sample, sample.origin(), state.time_ns, limits) {
                Ok(()) => {
                    if !pending.push(*sample) {
                        refused.overrun();
                    }
                }
                // Counted here, reported when the process ends: no
                // printing inside the 1 kHz cycle. The first one of a
                // tick goes to the controller.
                Err(why) => {
                    refused.estimate(why);
                    fault = fault.or(Some(why));
                }
            }
        }
        if let Some(usable) = pending.take_usable(schedule.as_ref(), state.time_ns) {
            estimate = Some(usable);
        }
        let mut request = None;
        let mut refused_request = None;
        while let Some(sample) = requests.receive().context("receiving a request")? {
            match sample.validate() {
                Ok(()) => request = Some(*sample),
                Err(why) => {
                    refused.request(why);
                    // Answered, not dropped: the sender sees InvalidRequest
                    // under its id (an id of 0 names nobody).
                    refused_request = Some(sample.request_id).filter(|&id| id != 0);
                }
            }
        }
        if stopping.is_some() && request.is_none() && controller.request_id() != 0 {
            // Stopped from outside mid-pour: the can comes upright first.
            request = Some(shared_types::PourRequest::abort(controller.request_id()));
        }
        // A takeover lasts until the can is upright under its request: any
        // reflex on the way (the arm was still moving when this process
        // took over, and a command from where it stands is a jump) is
        // cleared, and once the arm runs and the controller is at rest
        // with the can tilted, the takeover's abort brings it upright.
        let error_recovery = recovering.is_some() && state.faults != 0;
        if let Some(id) = recovering {
            let tilt_rad = tilt_from_q7(state.q_rad[POUR_JOINT]);
            let at_rest = matches!(controller.stage(), Stage::Idle | Stage::Finished);
            if at_rest && controller.request_id() == id && tilt_rad.abs() < TAKEOVER_UPRIGHT_RAD {
                recovering = None;
            } else if state.faults == 0 && at_rest && request.is_none() {
                request = Some(shared_types::PourRequest::abort(id));
            }
        }
        // Ticks this process did not see (it was late) still passed on the
        // robot: step through them, as libfranka's callback advances by the
        // period it is given, so the setpoints stay smooth in robot time.
        let missed = last_tick
            .map_or(0, |t| state.tick.saturating_sub(t + 1))
            .min(MAX_CATCH_UP_TICKS);
        for k in (0..=missed).rev() {
            let inputs = Inputs {
                time_ns: state.time_ns - k * NS_PER_MS,
                tilt_rad: tilt_from_q7(state.q_rad[POUR_JOINT]),
                arm_faults: state.faults,
                estimate,
                request: if k == missed { request } else { None },
                refused_request: if k == missed { refused_request } else { None },
                fault: if k == missed { fault } else { None },
            };
            controller.step(&inputs, &mut outputs);
        }
        last_tick = Some(state.tick);
        // Only the pour joint moves; the others hold where the arm started.
        let mut q = *hold_joints.get_or_insert(state.q_rad);
        q[POUR_JOINT] = q7_from_tilt(outputs.tilt_cmd_rad);
        let command = ArmCommand {
            layout_version: LAYOUT_VERSION,
            motion_finished: outputs.motion_finished,
            error_recovery,
            reserved: [0; 2],
            tick: state.tick,
            q_rad: q,
        };
        commands.send_copy(command).context("sending the command")?;
        // Compute ends with the command published; the doorbell after it
        // is the transport's (a datagram on this host, 10-20 us in a VM),
        // measured with the round trip by `pour bench rt`.
        let compute_ns = nanos(state_at.elapsed());
        wake_sim
            .notify_with_custom_event_id(EventId::new(wake_sim::COMMAND))
            .context("waking the robot")?;
        // Bookkeeping after the command is out: it never delays the robot.
        let period_ns = previous_state_at.map(|p| nanos(state_at.duration_since(p)));
        stats.tick(compute_ns, period_ns);
        previous_state_at = Some(state_at);
        stats.robot_lost(state.lost_commands);
        if let Some(used) = estimate {
            stats.estimate_age(state.time_ns.saturating_sub(used.capture_time_ns));
        }
        if outputs.status_due {
            outputs.status.timing = stats.timing();
            outputs.status.flags |= rt_flags;
            status_out
                .send_copy(outputs.status)
                .context("publishing the status")?;
        }
    }
}

/// A duration in whole ns, saturating (a u64 holds 584 years).
fn nanos(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// Samples refused by validation, counted in the cycle and reported once,
/// when the process ends.
#[derive(Debug, Default)]
struct Refused {
    estimates: u64,
    requests: u64,
    schedules: u64,
    /// Estimates dropped unused because newer ones piled up behind them.
    overruns: u64,
    last_estimate: Option<Fault>,
    last_request: Option<InvalidSample>,
    last_schedule: Option<InvalidSample>,
}

impl Refused {
    fn estimate(&mut self, why: Fault) {
        self.estimates += 1;
        self.last_estimate = Some(why);
    }

    fn request(&mut self, why: InvalidSample) {
        self.requests += 1;
        self.last_request = Some(why);
    }

    fn schedule(&mut self, why: InvalidSample) {
        self.schedules += 1;
        self.last_schedule = Some(why);
    }

    fn overrun(&mut self) {
        self.overruns += 1;
    }
}

impl Drop for Refused {
    fn drop(&mut self) {
        if let Some(why) = self.last_estimate {
            eprintln!(
                "rt-control: refused {} estimates (last: {})",
                self.estimates,
                why.describe()
            );
        }
        if let Some(why) = self.last_request {
            eprintln!(
                "rt-control: refused {} requests (last: {why})",
                self.requests
            );
        }
        if let Some(why) = self.last_schedule {
            eprintln!(
                "rt-control: refused {} schedules (last: {why}); estimates were used on arrival",
                self.schedules
            );
        }
        if self.overruns > 0 {
            eprintln!(
                "rt-control: dropped {} estimates that arrived faster than they could be used",
                self.overruns
            );
        }
    }
}
