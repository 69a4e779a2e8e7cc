//! The `pour-sim` process: the simulated robot, camera and scale of one pour
//! cell, over iceoryx2. It is the robot's clock: every 1 ms of sim time it
//! publishes the arm state, wakes rt-control and waits for its command, as a
//! Franka does over FCI. It publishes the cell's [`Schedule`] before its
//! first tick and keeps to it: in lockstep it hands each frame to
//! perception when it is exposed, ticks and renders on while perception
//! works, and waits for the estimate where the schedule says it is due
//! (and before the next frame goes out), so that a run is deterministic
//! under its seed and both cores work.

use crate::arm::{Arm, POUR_JOINT};
use crate::container::Container;
use crate::drink::Drink;
use crate::perturb::Perturbation;
use crate::render::{container_look, scene_of, CameraConfig, Renderer};
use crate::scenario::{Scenario, CHANGE_AT_MS, REMOVE_AT_MS};
use crate::world::{World, WorldConfig};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::prelude::*;
use shared_types::realtime::{enter_realtime, refusal_warning, RealtimeRequest};
use shared_types::services::{quiet_iceoryx2_log, wait_wakeup, Woken, CAMERA_FRAMES};
use shared_types::{
    ArmCommand, ArmState, CameraFrame, FrameHeader, Instance, ScaleReading, Schedule, Validate,
    LAYOUT_VERSION,
};
use std::time::{Duration, Instant};

/// What one pour-sim run simulates.
#[derive(Debug, Clone)]
pub struct CellConfig {
    pub instance: String,
    pub drink: Drink,
    pub container: Option<Container>,
    pub camera: CameraConfig,
    pub perturbation: Perturbation,
    pub seed: u64,
    /// Ticks, frames (at the camera file's rate), latency and clock.
    pub schedule: Schedule,
    /// Scripted changes of the scene.
    pub scenario: Scenario,
    /// Real-time set-up of the clock's thread, asked for in real time only
    /// (lockstep has no deadline to keep).
    pub realtime: RealtimeRequest,
}

/// How long the peers get to connect.
const CONNECT_WAIT: Duration = Duration::from_secs(20);
/// Scale readings every this many ticks (100 Hz).
const SCALE_EVERY_TICKS: u64 = 10;
/// Frames rendered but not yet handed over (real time: latency / frame
/// period + 1; lockstep: one).
const FRAMES_IN_FLIGHT: usize = 8;

/// A frame exposed and rendered, not yet handed to perception.
struct PendingFrame {
    handover_tick: u64,
    due_tick: u64,
    seq: u64,
    capture_time_ns: u64,
    pixels: Vec<u8>,
}

/// Lockstep: the frame perception works on, whose estimate is not in yet.
#[derive(Debug, Clone, Copy)]
struct Outstanding {
    seq: u64,
    due_tick: u64,
}

/// Runs the cell until SIGTERM or SIGINT.
pub fn run(config: &CellConfig) -> Result<()> {
    quiet_iceoryx2_log();
    let instance = Instance::new(&config.instance)?;
    let node = instance.node("pour-sim")?;
    let state_topic = instance.arm_state(&node)?;
    let command_topic = instance.arm_command(&node)?;
    let frame_topic = instance.camera_frames(&node, CAMERA_FRAMES)?;
    let estimate_topic = instance.level_estimates(&node)?;
    let scale_topic = instance.scale_readings(&node)?;
    let wake_rt_topic = instance.wake_rt_control(&node)?;
    let wake_perception_topic = instance.wake_perception(&node)?;
    let schedule_topic = instance.schedule(&node)?;
    let state_out = state_topic.publisher_builder().create()?;
    let commands = command_topic.subscriber_builder().create()?;
    let frames_out = frame_topic.publisher_builder().create()?;
    let estimates = estimate_topic.subscriber_builder().create()?;
    let scale_out = scale_topic.publisher_builder().create()?;
    let wake_rt = wake_rt_topic.notifier_builder().create()?;
    let wake_perception = wake_perception_topic.notifier_builder().create()?;
    let wake_me = instance.wake_sim(&node)?.listener_builder().create()?;
    let schedule_out = schedule_topic.publisher_builder().create()?;
    let schedule = config.schedule;
    let lockstep = schedule.lockstep();

    let build_world = |container: Option<Container>| {
        let mut world_config = WorldConfig::new(config.drink.clone(), container);
        world_config.perturbation = config.perturbation;
        if config.scenario == Scenario::CanNearlyEmpty {
            world_config.can.fill_ml = crate::scenario::NEARLY_EMPTY_CAN_ML;
        }
        World::new(world_config).map_err(|e| anyhow!("cannot build the world: {e}"))
    };
    let mug = match config.scenario {
        Scenario::MugThenGlass => Some(
            Container::load("mug")
                .map_err(|e| anyhow!("{e}"))?
                .ok_or_else(|| anyhow!("the mug data file has no container"))?,
        ),
        _ => None,
    };
    let mut world = build_world(mug.clone().or_else(|| config.container.clone()))?;
    if config.scenario == Scenario::NoCupThenCup {
        world.set_container_present(false);
    }
    // Every view the run needs, traced before the clock starts.
    let look = config.container.as_ref().map(container_look);
    let mut renderer = Renderer::new(&config.camera, look.as_ref(), config.seed);
    let mut empty_table = Renderer::new(&config.camera, None, config.seed);
    let mut mug_view = mug
        .as_ref()
        .map(|m| Renderer::new(&config.camera, Some(&container_look(m)), config.seed));
    let mut arm = Arm::new();
    let frame_bytes = renderer.frame_bytes();
    let (width, height) = renderer.size();
    // The camera reports its nominal calibration with every frame, as a
    // RealSense does; perception measures with it.
    let focal_px = config.camera.image.focal_px as f32;
    let mut free: Vec<Vec<u8>> = (0..FRAMES_IN_FLIGHT)
        .map(|_| vec![0; frame_bytes])
        .collect();
    let mut pending: std::collections::VecDeque<PendingFrame> =
        std::collections::VecDeque::with_capacity(FRAMES_IN_FLIGHT);

    // Barrier: history is short, so nothing may be sent before the peers
    // listen (a frame or a tick sent into the void would stall lockstep).
    let connected = || {
        state_topic.dynamic_config().number_of_subscribers() >= 1
            && command_topic.dynamic_config().number_of_publishers() >= 1
            && frame_topic.dynamic_config().number_of_subscribers() >= 1
            && estimate_topic.dynamic_config().number_of_publishers() >= 1
            && wake_rt_topic.dynamic_config().number_of_listeners() >= 1
            && wake_perception_topic.dynamic_config().number_of_listeners() >= 1
            && schedule_topic.dynamic_config().number_of_subscribers() >= 1
    };
    let deadline = Instant::now() + CONNECT_WAIT;
    while !connected() {
        if Instant::now() > deadline {
            bail!(
                "rt-control or perception did not connect within {} s",
                CONNECT_WAIT.as_secs()
            );
        }
        if node.wait(Duration::from_millis(2)).is_err() {
            return Ok(());
        }
    }

    // Sent once rt-control listens, so it has the schedule before the first
    // tick; kept in the service's history for whoever connects later.
    schedule_out
        .send_copy(config.schedule)
        .context("publishing the schedule")?;
    if !lockstep {
        let (_, refused) = enter_realtime(&config.realtime)
            .map_err(|e| anyhow!("real-time set-up (--require-rt): {e}"))?;
        if let Some(line) = refusal_warning("pour-sim", &refused) {
            eprintln!("{line}");
        }
    }
    let start = Instant::now();
    let mut next_frame = 0u64;
    let mut outstanding: Option<Outstanding> = None;
    let mut last_command_q = arm.joint_positions_rad();
    let mut perception = PerceptionWatch {
        answering: true,
        stop_requested: false,
    };
    let mut reported_fault = false;
    let mut stop_requested = false;
    let mut tick = 0u64;
    loop {
        // `node.wait` consumes the termination request it reports: look at it
        // in one place and remember it.
        stop_requested |= perception.stop_requested;
        if stop_requested || (tick.is_multiple_of(100) && node.wait(Duration::ZERO).is_err()) {
            return Ok(());
        }
        let time_ns = schedule.time_ns(tick);
        let state = ArmState {
            layout_version: LAYOUT_VERSION,
            faults: arm.fault_bits(),
            tick,
            time_ns,
            q_rad: arm.joint_positions_rad(),
            dq_rad_s: arm.joint_velocities_rad_s(),
            q_cmd_rad: last_command_q,
            lost_commands: arm.lost_in_a_row(),
            reserved: 0,
        };
        state_out
            .send_copy(state)
            .context("publishing the arm state")?;
        wake_rt.notify().context("waking rt-control")?;

        let tick_deadline = if lockstep {
            Instant::now() + Schedule::LOCKSTEP_COMMAND_WAIT
        } else {
            // Each packet gives the controller most of a cycle, even when
            // the sim runs late (a frame was rendered in this tick).
            (start + Duration::from_micros((tick + 1) * 1000 - 100))
                .max(Instant::now() + Schedule::REALTIME_ANSWER_BUDGET)
        };
        match wait_command(&commands, &wake_me, tick, tick_deadline)? {
            Some(command) => {
                if command.error_recovery && arm.is_faulted() {
                    // libfranka's automaticErrorRecovery: a controller
                    // taking over clears the reflex; the joint is at rest
                    // where it stopped.
                    eprintln!("pour-sim: error recovery at {tick} ms: the arm's reflex is cleared");
                    arm.recover();
                    reported_fault = false;
                }
                last_command_q = command.q_rad;
                arm.command(command.q_rad[POUR_JOINT]);
            }
            None => {
                arm.hold();
                // A wait cut short may have been a SIGTERM: do not tick on
                // for a hundred lost commands before looking.
                stop_requested = node.wait(Duration::ZERO).is_err();
            }
        }
        if arm.fault_bits() != 0 && !reported_fault {
            eprintln!(
                "pour-sim: the arm stopped on a reflex at {} ms (fault bits {:#x}, {} commands lost in a row)",
                tick,
                arm.fault_bits(),
                arm.lost_in_a_row()
            );
            reported_fault = true;
        }
        world.step(1e-3, arm.tilt_rad());
        match config.scenario {
            Scenario::NoCupThenCup if tick == CHANGE_AT_MS => world.set_container_present(true),
            Scenario::MugThenGlass if tick == CHANGE_AT_MS => {
                if world.can_ml() < world.initial_ml() - 1e-6 {
                    eprintln!("pour-sim: something was poured into the mug; it stays");
                } else {
                    world = build_world(config.container.clone())?;
                    mug_view = None;
                }
            }
            Scenario::CupRemoved if tick == REMOVE_AT_MS => world.set_container_present(false),
            _ => {}
        }

        // Camera: expose (render) now; hand over when the schedule says.
        if tick >= schedule.frame_tick(next_frame) {
            if let Some(mut pixels) = free.pop() {
                let view = if !world.container_present() {
                    &mut empty_table
                } else if let Some(mug) = mug_view.as_mut() {
                    mug
                } else {
                    &mut renderer
                };
                view.render(&scene_of(&world), &mut pixels);
                pending.push_back(PendingFrame {
                    handover_tick: schedule.frame_handover_tick(tick),
                    due_tick: schedule.estimate_due_tick(tick),
                    seq: next_frame,
                    capture_time_ns: time_ns,
                    pixels,
                });
            }
            next_frame += 1;
        }
        while pending.front().is_some_and(|f| f.handover_tick <= tick) {
            let Some(frame) = pending.pop_front() else {
                break;
            };
            // Perception gets one frame at a time: it never has to drop one,
            // and every estimate lands where the schedule says.
            if let Some(previous) = outstanding.take() {
                perception.wait(&estimates, &wake_me, &node, previous.seq)?;
            }
            publish_frame(&frames_out, &frame, (width, height), focal_px)?;
            wake_perception.notify().context("waking perception")?;
            if lockstep {
                outstanding = Some(Outstanding {
                    seq: frame.seq,
                    due_tick: frame.due_tick,
                });
            }
            free.push(frame.pixels);
        }
        if let Some(due) = outstanding.filter(|o| o.due_tick <= tick) {
            perception.wait(&estimates, &wake_me, &node, due.seq)?;
            outstanding = None;
        }

        if tick.is_multiple_of(SCALE_EVERY_TICKS) {
            scale_out
                .send_copy(reading(&world, time_ns))
                .context("publishing the scale")?;
        }
        tick += 1;
        if !lockstep {
            let due = start + Duration::from_millis(tick);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }
}

type Sub<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;
type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// The command for `tick`, waiting on the wake-up event until `deadline`.
fn wait_command(
    commands: &Sub<ArmCommand>,
    wake: &Listener,
    tick: u64,
    deadline: Instant,
) -> Result<Option<ArmCommand>> {
    loop {
        let mut found = None;
        while let Some(sample) = commands.receive().context("receiving a command")? {
            if sample.tick == tick && sample.validate().is_ok() {
                found = Some(*sample);
            }
        }
        if found.is_some() {
            return Ok(found);
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(None);
        }
        if wait_wakeup(wake, deadline - now)
            .map_err(|e| anyhow!("waiting for rt-control: {e:?}"))?
            == Woken::Interrupted
        {
            return Ok(None);
        }
    }
}

/// Lockstep's view of perception: whether it answers in time.
struct PerceptionWatch {
    /// A perception that missed one frame's deadline is not waited for
    /// again until it answers: the pour (and its safe stop) goes on in sim
    /// time instead of crawling.
    answering: bool,
    /// A wait cut short by SIGTERM or SIGINT.
    stop_requested: bool,
}

impl PerceptionWatch {
    /// Waits (wall time) for the estimate of frame `seq`.
    fn wait(
        &mut self,
        estimates: &Sub<shared_types::LevelEstimate>,
        wake: &Listener,
        node: &Node<ipc::Service>,
        seq: u64,
    ) -> Result<()> {
        let wait = if self.answering {
            Schedule::LOCKSTEP_ESTIMATE_WAIT
        } else {
            Duration::ZERO
        };
        let answered = wait_estimate(estimates, wake, seq, Instant::now() + wait)?;
        if !answered && self.answering {
            self.stop_requested = node.wait(Duration::ZERO).is_err();
            if !self.stop_requested {
                eprintln!(
                    "pour-sim: perception did not answer frame {seq} in time; going on without it"
                );
            }
        }
        self.answering = answered;
        Ok(())
    }
}

/// Waits until perception has published its estimate of frame `seq`.
fn wait_estimate(
    estimates: &Sub<shared_types::LevelEstimate>,
    wake: &Listener,
    seq: u64,
    deadline: Instant,
) -> Result<bool> {
    loop {
        while let Some(sample) = estimates.receive().context("receiving an estimate")? {
            if sample.frame_seq >= seq {
                return Ok(true);
            }
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(false);
        }
        if wait_wakeup(wake, deadline - now)
            .map_err(|e| anyhow!("waiting for perception: {e:?}"))?
            == Woken::Interrupted
        {
            return Ok(false);
        }
    }
}

fn publish_frame(
    publisher: &iceoryx2::port::publisher::Publisher<ipc::Service, CameraFrame, ()>,
    frame: &PendingFrame,
    (width, height): (usize, usize),
    focal_px: f32,
) -> Result<()> {
    let mut sample = publisher.loan_uninit().context("loaning a frame")?;
    // SAFETY: the loaned payload is writable memory for one CameraFrame;
    // init_in_place writes every header field and returns the pixel bytes,
    // which are all written below. The unused tail is never read.
    let sample = unsafe {
        let pixels = CameraFrame::init_in_place(
            sample.payload_mut().as_mut_ptr(),
            &FrameHeader {
                width: width as u32,
                height: height as u32,
                focal_px,
                cx_px: width as f32 / 2.0,
                cy_px: height as f32 / 2.0,
                seq: frame.seq,
                capture_time_ns: frame.capture_time_ns,
            },
        )
        .ok_or_else(|| anyhow!("a {width}x{height} frame exceeds the contract's maximum"))?;
        pixels.copy_from_slice(&frame.pixels);
        sample.assume_init()
    };
    sample.send().context("sending a frame")?;
    Ok(())
}

fn reading(world: &World, time_ns: u64) -> ScaleReading {
    let mass_g = world.scale_g() as f32;
    let density_g_ml = world.density_g_ml() as f32;
    ScaleReading {
        layout_version: LAYOUT_VERSION,
        reserved: 0,
        time_ns,
        mass_g,
        density_g_ml,
        truth_volume_ml: world.cup_liquid_ml() as f32,
        truth_level: world.level_fraction() as f32,
        truth_foam_top_level: world.foam_top_fraction() as f32,
        truth_can_ml: world.can_ml() as f32,
        truth_in_flight_ml: world.in_flight_ml() as f32,
        truth_spill_ml: (world.spill().missed_ml + world.spill().overflow_ml) as f32,
        truth_dribble_ml: world.spill().dribble_ml as f32,
        truth_tilt_rad: world.tilt_rad() as f32,
        container_present: world.container_present(),
        reserved2: [0; 3],
        truth_scale_level: world.container().map_or(0.0, |c| {
            c.level_fraction(f64::from(mass_g) / f64::from(density_g_ml))
        }),
    }
}
