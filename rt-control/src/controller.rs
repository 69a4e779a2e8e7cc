//! `Controller`: the pour state machine (the paper's Algorithm 1), called
//! once per 1 ms robot tick with [`Controller::step`].
//!
//! Stages (`shared_types::Stage`):
//! - `Idle`: hold upright, wait for a pour request.
//! - `PrePour`: hold upright until perception shows a transparent container
//!   with a valid level (then `InitialPour`, or `Finished`/`Done` at once if
//!   the level is already at the target); no container or an opaque one seen
//!   consistently for `prepour_timeout_ms` ends with `NoContainer` /
//!   `OpaqueContainer`; no frame at all for `estimate_deadline_ms` with
//!   `PerceptionTimeout`. PrePour always ends within twice its timeout.
//! - `InitialPour`: shaped move to `initial_tilt_rad`, past the dead zone.
//! - `Pouring`: the pour law ([`crate::pour_law`]), a PID on
//!   `e = target - predicted level` in cascade form: `e` asks for a bounded
//!   level rate and the tilt goal moves until the measured rate matches,
//!   within `[pour_min_tilt, max_tilt]`; it holds on stale data.
//! - `HoldForFoam`, also the wait-to-observe: at the target with a head
//!   still seen, the can backs off until the outflow stops and waits (at
//!   most `foam_settle_wait_ms`) for the head to come down, then finishes
//!   or tops up once on what it then sees.
//! - `HoldForFoam`: the foam top at the hold level (the target plus
//!   `foam_headroom`, at most where foam nears the capacity; the paper's
//!   rule, the target itself, with a headroom of 0) while the settled level
//!   is below the target: the tilt stops increasing (held where the shaper
//!   can stop); foam near the capacity backs it off a few degrees (which
//!   stops the outflow); foam below the hold level resumes `Pouring`.
//! - `Returning`: shaped move to upright; `Finished` when there.
//!
//! In every pouring stage (`InitialPour`, `Pouring`, `HoldForFoam`), each tick:
//! the container missing for `container_lost_ms` -> `ContainerLost`; no valid
//! estimate for `estimate_deadline_ms` -> `PerceptionTimeout`; predicted
//! settled level (the liquid plus the share of the foam that is liquid) +
//! rate * lookahead at the target -> `Done` (`ContainerFull` when the
//! capacity limit cut the target); at the largest tilt with no rise for
//! `can_empty_timeout_ms` -> `CanEmpty`. Each of them returns the can upright.
//!
//! Safety rules that hold whatever the inputs:
//! - While the newest valid estimate is older than `estimate_fresh_ms` the
//!   tilt goal is at most where the shaper can stop now: stale, missing or
//!   invalid data never moves the can further toward pouring, and the PID
//!   integral does not run on it.
//! - The target is cut to `capacity_level - capacity_margin`.
//! - Every setpoint comes out of the jerk-limited [`TiltShaper`], inside
//!   `[0, max_tilt]` except where the shaper starts outside it.
//! - An arm fault ends the motion at once (`RobotFault`, `motion_finished`);
//!   the tick after the faults clear is a first tick again, which starts the
//!   shaper where the arm is, so a new motion never jumps.
//!
//! Requests: an `Abort` (whatever its id: a stop is never refused over a
//! bookkeeping mismatch) returns an active pour upright with `Aborted`. A
//! `Pour` while a pour is active or returning is ignored: the pour in
//! progress is not disturbed, its id stays in the status, and the launcher
//! aborts and waits for `Finished` before it asks again. A `Pour` with a
//! target outside (0, 1] or an unknown kind ends at once with
//! `InvalidRequest`, under that request's id.
//!
//! The status reports the outcome as soon as it is decided, during
//! `Returning` too; `Finished` means upright. `estimate_age_ms` is
//! `f32::MAX` while no valid estimate ever arrived.

use crate::can_model::CanModel;
use crate::config::{ConfigError, ControllerConfig};
use crate::level_filter::{LevelFilter, LevelFit};
use crate::pour_law::PourLaw;
use crate::shaper::TiltShaper;
use shared_types::{
    ControllerStatus, LevelEstimate, Outcome, PourRequest, RequestKind, Stage, LAYOUT_VERSION,
    NS_PER_MS,
};

/// The robot tick, s: libfranka and pour-sim call `step` every 1 ms.
pub const TICK_S: f64 = 1e-3;

/// Longest robot-clock gap integrated as one tick, s: after lost packets the
/// integral must not jump.
const MAX_STEP_S: f64 = 0.005;

/// Within this of the largest tilt counts as "at the largest tilt", rad
/// (1 degree).
const AT_MAX_TILT_RAD: f64 = 0.017_453_292_519_943_295;

/// What the controller reads at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Robot clock, ns.
    pub time_ns: u64,
    /// Measured tilt of the can from vertical, rad.
    pub tilt_rad: f64,
    /// `ArmState::faults` bits; any set bit is a fault.
    pub arm_faults: u32,
    /// The newest validated estimate (`None` if none ever arrived). The same
    /// one may be given on many ticks; only a higher `frame_seq` is news.
    pub estimate: Option<LevelEstimate>,
    /// A newly received validated request, given for exactly one tick.
    pub request: Option<PourRequest>,
}

/// What the controller writes at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    /// Tilt setpoint for this tick, rad (joint 7 = `q7_from_tilt`).
    pub tilt_cmd_rad: f64,
    /// The motion is over (libfranka's `motion_finished`): the robot holds.
    pub motion_finished: bool,
    /// The controller's state.
    pub status: ControllerStatus,
    /// Publish `status` now: every `status_period_ms` and on a stage change.
    pub status_due: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs {
            tilt_cmd_rad: 0.0,
            motion_finished: false,
            status: ControllerStatus {
                layout_version: LAYOUT_VERSION,
                stage: Stage::Idle as u32,
                request_id: 0,
                time_ns: 0,
                outcome: Outcome::Pending as u32,
                tilt_rad: 0.0,
                tilt_goal_rad: 0.0,
                liquid_level: 0.0,
                foam_top_level: 0.0,
                poured_volume_ml: 0.0,
                estimate_age_ms: f32::MAX,
                pour_time_ms: 0.0,
                flags: 0,
                max_tilt_rad: 0.0,
            },
            status_due: false,
        }
    }
}

/// The first tick of a motion is a state: the shaper starts where the arm is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Motion {
    FirstTick,
    Running,
}

/// What the newest camera frame showed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FrameKind {
    /// No frame yet.
    None,
    /// A transparent container with a valid level.
    Valid,
    NoContainer,
    Opaque,
    /// A transparent container without a valid level (no reference yet).
    NoLevel,
}

/// In HoldForFoam, a liquid this close under the target (fraction of
/// container height) with its rise stopped ends the pour as reached.
const HOLD_DONE_TOLERANCE: f64 = 0.004;
/// A level rate below this (fraction/s) is a stopped rise.
const HOLD_DONE_RATE_PER_S: f64 = 0.002;
/// Estimates the level fit must hold before it may end a pour.
const MIN_SAMPLES_TO_STOP: usize = 3;

/// The pour controller. Everything is allocated in [`Controller::new`];
/// [`Controller::step`] allocates nothing, takes no lock and never blocks.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    can: CanModel,
    shaper: TiltShaper,
    filter: LevelFilter,
    motion: Motion,
    stage: Stage,
    outcome: Outcome,
    request_id: u64,
    /// Level the pour stops at: the request's, cut to the capacity limit.
    target_level: f64,
    /// The capacity limit cut the request's target.
    target_cut: bool,
    stage_since_ns: u64,
    last_time_ns: u64,
    next_status_ns: u64,
    goal_rad: f64,
    newest_frame_seq: Option<u64>,
    newest_frame_capture_ns: Option<u64>,
    newest_frame_kind: FrameKind,
    last_valid: Option<LevelEstimate>,
    /// Capture time of the first frame of the current run without container.
    absent_since_ns: Option<u64>,
    /// Capture time of the first frame of the current run of opaque frames.
    opaque_since_ns: Option<u64>,
    /// Integral of the level error, fraction * s.
    law: PourLaw,
    hold_goal_rad: f64,
    last_backoff_ns: Option<u64>,
    /// (since, level) of the current stretch at the largest tilt.
    at_max_since: Option<(u64, f64)>,
    /// Since when the can, backed off at the target, waits for a head.
    settle_since_ns: Option<u64>,
    /// This pour has waited for its head once (a top-up does not again).
    settle_waited: bool,
    pour_start_ns: Option<u64>,
    pour_time_ms: f32,
    max_tilt_reached_rad: f64,
}

impl Controller {
    /// A controller in `Idle`, after validating `config`.
    pub fn new(config: ControllerConfig) -> Result<Controller, ConfigError> {
        config.validate()?;
        Ok(Controller {
            config,
            can: config.can,
            shaper: TiltShaper::new(config.shaper_limits(), TICK_S),
            filter: LevelFilter::new(config.filter_window_ms),
            motion: Motion::FirstTick,
            stage: Stage::Idle,
            outcome: Outcome::Pending,
            request_id: 0,
            target_level: 0.0,
            target_cut: false,
            stage_since_ns: 0,
            last_time_ns: 0,
            next_status_ns: 0,
            goal_rad: 0.0,
            newest_frame_seq: None,
            newest_frame_capture_ns: None,
            newest_frame_kind: FrameKind::None,
            last_valid: None,
            absent_since_ns: None,
            opaque_since_ns: None,
            law: PourLaw::new(0.0),
            hold_goal_rad: 0.0,
            last_backoff_ns: None,
            at_max_since: None,
            settle_since_ns: None,
            settle_waited: false,
            pour_start_ns: None,
            pour_time_ms: 0.0,
            max_tilt_reached_rad: 0.0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The current stage.
    pub fn stage(&self) -> Stage {
        self.stage
    }

    /// How the last pour ended (`Pending` while none has).
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// The request the controller works on, or worked on last (0: none).
    pub fn request_id(&self) -> u64 {
        self.request_id
    }

    /// Level the current pour stops at, fraction of container height.
    pub fn target_level(&self) -> f64 {
        self.target_level
    }

    /// The setpoint shaper (for inspection).
    pub fn shaper(&self) -> &TiltShaper {
        &self.shaper
    }

    /// The level filter's current fit.
    pub fn level_fit(&self) -> Option<LevelFit> {
        self.filter.fit()
    }

    /// One robot tick: reads `inputs`, writes every field of `outputs`.
    pub fn step(&mut self, inputs: &Inputs, outputs: &mut Outputs) {
        let now = inputs.time_ns;
        let stage_before = self.stage;
        if self.motion == Motion::FirstTick {
            self.shaper.reset(inputs.tilt_rad);
            self.goal_rad = inputs.tilt_rad;
            self.last_time_ns = now;
            self.motion = Motion::Running;
        }
        let dt_s = (now.saturating_sub(self.last_time_ns) as f64 * 1e-9).min(MAX_STEP_S);
        self.last_time_ns = now;

        if let Some(estimate) = inputs.estimate {
            self.ingest(&estimate);
        }

        if inputs.arm_faults != 0 {
            self.fault(inputs.request.as_ref(), now);
            outputs.tilt_cmd_rad = self.shaper.position_rad();
            outputs.motion_finished = true;
        } else {
            if let Some(request) = inputs.request {
                self.handle_request(&request, now);
            }
            let goal = self.stage_goal(now, dt_s);
            self.goal_rad = self.safe_goal(goal, now);
            self.shaper.set_goal(self.goal_rad);
            outputs.tilt_cmd_rad = self.shaper.step();
            outputs.motion_finished = false;
            self.after_motion(now);
        }

        if self.pouring_started() {
            self.max_tilt_reached_rad = self.max_tilt_reached_rad.max(inputs.tilt_rad);
        }
        self.update_pour_time(now);
        self.write_status(inputs, outputs);
        // next_status_ns starts at 0: the first tick is due.
        let due = self.stage != stage_before || now >= self.next_status_ns;
        if due {
            self.next_status_ns = now.saturating_add(self.config.status_period_ms * NS_PER_MS);
        }
        outputs.status_due = due;
    }

    /// Takes a frame in if it is new (a higher `frame_seq`); valid levels go
    /// to the filter. A lower `frame_seq` captured after the newest frame is
    /// a restarted perception: the filter starts again from it, so a
    /// perception restart never blocks the controller.
    fn ingest(&mut self, e: &LevelEstimate) {
        let restarted = self.newest_frame_seq.is_some_and(|seq| e.frame_seq < seq)
            && self
                .newest_frame_capture_ns
                .is_some_and(|c| e.capture_time_ns > c);
        if restarted {
            self.filter.clear();
        } else if self.newest_frame_seq.is_some_and(|seq| e.frame_seq <= seq) {
            return;
        }
        self.newest_frame_seq = Some(e.frame_seq);
        self.newest_frame_capture_ns = Some(e.capture_time_ns);
        let kind = if !e.container_present {
            FrameKind::NoContainer
        } else if !e.container_transparent {
            FrameKind::Opaque
        } else if !e.level_valid() {
            FrameKind::NoLevel
        } else {
            FrameKind::Valid
        };
        self.newest_frame_kind = kind;
        if kind == FrameKind::NoContainer {
            self.absent_since_ns.get_or_insert(e.capture_time_ns);
        } else {
            self.absent_since_ns = None;
        }
        if kind == FrameKind::Opaque {
            self.opaque_since_ns.get_or_insert(e.capture_time_ns);
        } else {
            self.opaque_since_ns = None;
        }
        if kind == FrameKind::Valid
            && self.filter.push(
                e.frame_seq,
                e.capture_time_ns,
                f64::from(e.liquid_level),
                f64::from(e.foam_top_level),
            )
        {
            self.last_valid = Some(*e);
        }
    }

    /// Age of the newest valid estimate, ns; `None` if none ever arrived.
    fn valid_age_ns(&self, now: u64) -> Option<u64> {
        self.last_valid
            .map(|e| now.saturating_sub(e.capture_time_ns))
    }

    fn fresh(&self, now: u64) -> bool {
        self.valid_age_ns(now)
            .is_some_and(|age| age <= self.config.estimate_fresh_ms * NS_PER_MS)
    }

    fn set_stage(&mut self, stage: Stage, now: u64) {
        self.stage = stage;
        self.stage_since_ns = now;
    }

    /// Between a pour request and the end of its return.
    fn active(&self) -> bool {
        matches!(
            self.stage,
            Stage::PrePour | Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam
        )
    }

    /// The can has left upright in this pour (or is on its way back).
    fn pouring_started(&self) -> bool {
        matches!(
            self.stage,
            Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam | Stage::Returning
        ) && self.pour_start_ns.is_some()
    }

    /// Ends the pour: upright at once if the can is there, else `Returning`.
    fn end_pour(&mut self, outcome: Outcome, now: u64) {
        self.outcome = outcome;
        if self.shaper.is_settled() && self.shaper.position_rad() == 0.0 {
            self.set_stage(Stage::Finished, now);
        } else {
            self.set_stage(Stage::Returning, now);
        }
    }

    fn fault(&mut self, request: Option<&PourRequest>, now: u64) {
        if let Some(r) = request.filter(|r| r.kind() != Some(RequestKind::Abort)) {
            self.request_id = r.request_id;
        }
        if self.stage != Stage::Finished || self.outcome != Outcome::RobotFault {
            self.stop_pour_clock(now);
            self.outcome = Outcome::RobotFault;
            self.set_stage(Stage::Finished, now);
        }
        // The robot stopped on a reflex; whatever moves next starts afresh.
        self.motion = Motion::FirstTick;
    }

    fn handle_request(&mut self, request: &PourRequest, now: u64) {
        let idle = matches!(self.stage, Stage::Idle | Stage::Finished);
        match request.kind() {
            Some(RequestKind::Abort) if self.active() => {
                self.end_pour(Outcome::Aborted, now);
            }
            Some(RequestKind::Pour) if idle => {
                self.begin_request(request.request_id);
                let target = f64::from(request.target_level);
                if !(target > 0.0 && target <= 1.0) {
                    self.end_pour(Outcome::InvalidRequest, now);
                    return;
                }
                let limit = self.config.capacity_level - self.config.capacity_margin;
                self.target_cut = target > limit;
                self.target_level = target.min(limit);
                self.set_stage(Stage::PrePour, now);
            }
            None if idle => {
                self.begin_request(request.request_id);
                self.end_pour(Outcome::InvalidRequest, now);
            }
            // An abort with nothing to abort, or a request while busy, is
            // ignored (module doc).
            _ => {}
        }
    }

    /// Forgets the last pour's bookkeeping for request `request_id`.
    fn begin_request(&mut self, request_id: u64) {
        self.request_id = request_id;
        self.outcome = Outcome::Pending;
        self.target_level = 0.0;
        self.target_cut = false;
        self.pour_start_ns = None;
        self.pour_time_ms = 0.0;
        self.max_tilt_reached_rad = 0.0;
    }

    /// Runs the current stage; returns the tilt goal it wants, rad.
    fn stage_goal(&mut self, now: u64, dt_s: f64) -> f64 {
        match self.stage {
            Stage::Idle | Stage::Finished | Stage::Returning | Stage::Settling => 0.0,
            Stage::PrePour => {
                self.pre_pour(now);
                if self.stage == Stage::InitialPour {
                    self.config.initial_tilt_rad
                } else {
                    0.0
                }
            }
            Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam | Stage::SettleWait => {
                self.pour(now, dt_s)
            }
        }
    }

    fn pre_pour(&mut self, now: u64) {
        let timeout_ns = self.config.prepour_timeout_ms * NS_PER_MS;
        let since = self.stage_since_ns;
        if self.newest_frame_kind == FrameKind::Valid && self.fresh(now) {
            let Some(fit) = self.filter.fit() else {
                return;
            };
            if fit.liquid_at(now) >= self.target_level {
                self.end_pour(self.reached_outcome(), now);
            } else {
                self.pour_start_ns = Some(now);
                self.law = PourLaw::new(self.config.initial_tilt_rad);
                self.at_max_since = None;
                self.settle_since_ns = None;
                self.settle_waited = false;
                self.set_stage(Stage::InitialPour, now);
            }
            return;
        }
        let last_heard = self.newest_frame_capture_ns.unwrap_or(0).max(since);
        if now.saturating_sub(last_heard) > self.config.estimate_deadline_ms * NS_PER_MS {
            self.end_pour(Outcome::PerceptionTimeout, now);
            return;
        }
        let run_done =
            |run: Option<u64>| run.is_some_and(|s| now.saturating_sub(s.max(since)) >= timeout_ns);
        if self.newest_frame_kind == FrameKind::NoContainer && run_done(self.absent_since_ns) {
            self.end_pour(Outcome::NoContainer, now);
        } else if self.newest_frame_kind == FrameKind::Opaque && run_done(self.opaque_since_ns) {
            self.end_pour(Outcome::OpaqueContainer, now);
        } else if now.saturating_sub(since) >= 2 * timeout_ns {
            // Frames that flicker between kinds, or never a valid level.
            let outcome = match self.newest_frame_kind {
                FrameKind::NoContainer => Outcome::NoContainer,
                FrameKind::Opaque => Outcome::OpaqueContainer,
                _ => Outcome::PerceptionTimeout,
            };
            self.end_pour(outcome, now);
        }
    }

    fn reached_outcome(&self) -> Outcome {
        if self.target_cut {
            Outcome::ContainerFull
        } else {
            Outcome::Done
        }
    }

    /// InitialPour, Pouring and HoldForFoam: the end checks, then the goal.
    fn pour(&mut self, now: u64, dt_s: f64) -> f64 {
        let c = self.config;
        if self
            .absent_since_ns
            .is_some_and(|s| now.saturating_sub(s) > c.container_lost_ms * NS_PER_MS)
        {
            self.end_pour(Outcome::ContainerLost, now);
            return 0.0;
        }
        let (Some(age_ns), Some(fit)) = (self.valid_age_ns(now), self.filter.fit()) else {
            self.end_pour(Outcome::PerceptionTimeout, now);
            return 0.0;
        };
        if age_ns > c.estimate_deadline_ms * NS_PER_MS {
            self.end_pour(Outcome::PerceptionTimeout, now);
            return 0.0;
        }
        let fresh = self.fresh(now);
        let liquid = fit.liquid_at(now);
        let foam = fit.foam_top_at(now);
        // Where the liquid will stand once the head has come down.
        let settled = liquid + c.foam_liquid_fraction * (foam - liquid).max(0.0);
        let lookahead_s = c.stop_lookahead_ms as f64 * 1e-3;
        // A head is seen when it is tall, or when perception saw foam too
        // thin to see the liquid under it (it then reports both levels at
        // the foam's top).
        let thin_head = self
            .last_valid
            .is_some_and(|e| e.foam_seen() && e.foam_top_level <= e.liquid_level);
        let head_seen = foam - liquid > c.head_seen || thin_head;
        // Even a low head can bias the liquid read under it (the read then
        // sinks as the head does): the wait ends when the head is all but
        // gone and the liquid's read has stopped moving.
        let foam_gone =
            foam - liquid <= 0.25 * c.head_seen && fit.rate_per_s.abs() < HOLD_DONE_RATE_PER_S;
        if let Some(since) = self.settle_since_ns {
            // Backed off at the target, the outflow stopped: finish or top
            // up once the head is gone or the wait is over.
            let waited = now.saturating_sub(since) >= c.foam_settle_wait_ms * NS_PER_MS;
            if !(fresh && (foam_gone || waited)) {
                return self.hold_goal_rad;
            }
            self.settle_since_ns = None;
            if settled >= self.target_level - HOLD_DONE_TOLERANCE {
                self.end_pour(self.reached_outcome(), now);
                return 0.0;
            }
            self.law = PourLaw::new(self.shaper.position_rad());
            self.set_stage(Stage::Pouring, now);
        }
        // A fit of one or two frames (just after a restart) does not end a pour.
        if fit.samples >= MIN_SAMPLES_TO_STOP
            && settled + fit.rate_per_s.max(0.0) * lookahead_s >= self.target_level
        {
            if fresh && head_seen && !self.settle_waited && c.foam_settle_wait_ms > 0 {
                self.settle_since_ns = Some(now);
                self.settle_waited = true;
                self.hold_goal_rad = c.pour_min_tilt_rad.min(self.shaper.position_rad());
                self.set_stage(Stage::HoldForFoam, now);
                return self.hold_goal_rad;
            }
            self.end_pour(self.reached_outcome(), now);
            return 0.0;
        }
        if self.can_empty(now, fit.liquid_level) {
            self.end_pour(Outcome::CanEmpty, now);
            return 0.0;
        }

        let hold_level = self.foam_hold_level();
        match self.stage {
            Stage::InitialPour | Stage::Pouring if fresh && foam >= hold_level => {
                self.hold_goal_rad = self.shaper.stopping_position_rad().min(self.goal_rad);
                self.last_backoff_ns = None;
                self.set_stage(Stage::HoldForFoam, now);
                self.hold_goal_rad
            }
            Stage::InitialPour => c.initial_tilt_rad,
            Stage::Pouring => self.pid(settled, foam, &fit, fresh, dt_s),
            // HoldForFoam: `pour` runs only in the three pouring stages.
            _ => {
                // The liquid at the target within the paper's accuracy, its
                // rise stopped: done, rather than hold for a head that
                // drains for minutes (beer) to let a last few ml through.
                if fresh
                    && settled >= self.target_level - HOLD_DONE_TOLERANCE
                    && fit.rate_per_s.abs() < HOLD_DONE_RATE_PER_S
                {
                    self.end_pour(self.reached_outcome(), now);
                    return 0.0;
                }
                let backoff_due = self.last_backoff_ns.is_none_or(|t| {
                    now.saturating_sub(t) >= c.foam_backoff_interval_ms * NS_PER_MS
                });
                if fresh
                    && foam >= c.capacity_level - c.foam_capacity_margin
                    && self.shaper.is_settled()
                    && backoff_due
                {
                    self.hold_goal_rad =
                        (self.hold_goal_rad - c.foam_backoff_rad).max(c.pour_min_tilt_rad);
                    self.last_backoff_ns = Some(now);
                }
                // The foam top never falls below the liquid: with the liquid
                // within twice the hysteresis of the target, the foam has to
                // fall only halfway to it, or a can that has stopped pouring
                // at the held tilt would hold forever.
                let hysteresis = c
                    .foam_resume_hysteresis
                    .min(0.5 * (hold_level - liquid))
                    .max(0.0);
                if fresh && foam < hold_level - hysteresis {
                    self.law = PourLaw::new(self.hold_goal_rad);
                    self.set_stage(Stage::Pouring, now);
                    return self.pid(settled, foam, &fit, fresh, dt_s);
                }
                self.hold_goal_rad
            }
        }
    }

    /// The foam top at which a pour holds: the target plus the headroom a
    /// head may use, at most where foam near the capacity backs the can
    /// off, never below the target.
    fn foam_hold_level(&self) -> f64 {
        let c = self.config;
        (self.target_level + c.foam_headroom)
            .min(c.capacity_level - c.foam_capacity_margin)
            .max(self.target_level)
    }

    /// The pour law (a PID in cascade form, see `pour_law`): the settled
    /// level toward the target and the foam top toward the hold level,
    /// whichever is ahead.
    fn pid(&mut self, settled: f64, foam: f64, fit: &LevelFit, fresh: bool, dt_s: f64) -> f64 {
        let c = self.config;
        let liquid = PourLaw::shortfall_per_s(&c, self.target_level - settled, fit.rate_per_s);
        let head = PourLaw::shortfall_per_s(&c, self.foam_hold_level() - foam, fit.foam_rate_per_s);
        self.law.advance(&c, liquid.min(head), fresh, dt_s)
    }

    /// At the largest tilt with no rise for the timeout.
    fn can_empty(&mut self, now: u64, level: f64) -> bool {
        let c = self.config;
        let at_max = matches!(self.stage, Stage::Pouring | Stage::HoldForFoam)
            && self.shaper.position_rad() >= c.max_tilt_rad - AT_MAX_TILT_RAD;
        if !at_max {
            self.at_max_since = None;
            return false;
        }
        match self.at_max_since {
            Some((_, reference)) if level > reference + c.can_empty_min_rise => {
                self.at_max_since = Some((now, level));
                false
            }
            Some((since, _)) => now.saturating_sub(since) >= c.can_empty_timeout_ms * NS_PER_MS,
            None => {
                self.at_max_since = Some((now, level));
                false
            }
        }
    }

    /// The goal after the safety rules: inside `[0, max_tilt]`, and no
    /// further toward pouring than the shaper's stop while data is stale.
    fn safe_goal(&self, goal: f64, now: u64) -> f64 {
        let mut goal = goal.clamp(0.0, self.config.max_tilt_rad);
        let pouring = matches!(
            self.stage,
            Stage::InitialPour | Stage::Pouring | Stage::HoldForFoam
        );
        if pouring && !self.fresh(now) {
            goal = goal.min(self.shaper.stopping_position_rad());
        }
        goal
    }

    /// Transitions that wait for the shaper.
    fn after_motion(&mut self, now: u64) {
        match self.stage {
            Stage::InitialPour
                if self.shaper.is_settled()
                    && self.shaper.position_rad() >= self.config.initial_tilt_rad =>
            {
                self.law = PourLaw::new(self.shaper.position_rad());
                self.set_stage(Stage::Pouring, now);
            }
            Stage::Returning if self.shaper.is_settled() && self.shaper.position_rad() == 0.0 => {
                self.stop_pour_clock(now);
                self.set_stage(Stage::Finished, now);
            }
            _ => {}
        }
    }

    /// Pour time runs from the first tilt until upright again.
    fn update_pour_time(&mut self, now: u64) {
        if let Some(start) = self.pour_start_ns.filter(|_| self.pouring_started()) {
            self.pour_time_ms = (now.saturating_sub(start) as f64 / NS_PER_MS as f64) as f32;
        }
    }

    /// Stops the pour clock at `now`.
    fn stop_pour_clock(&mut self, now: u64) {
        if let Some(start) = self.pour_start_ns.take() {
            self.pour_time_ms = (now.saturating_sub(start) as f64 / NS_PER_MS as f64) as f32;
        }
    }

    fn write_status(&self, inputs: &Inputs, outputs: &mut Outputs) {
        let (liquid, foam) = self
            .last_valid
            .map_or((0.0, 0.0), |e| (e.liquid_level, e.foam_top_level));
        let age_ms = self
            .valid_age_ns(inputs.time_ns)
            .map_or(f32::MAX, |ns| (ns as f64 / NS_PER_MS as f64) as f32);
        outputs.status = ControllerStatus {
            layout_version: LAYOUT_VERSION,
            stage: self.stage as u32,
            request_id: self.request_id,
            time_ns: inputs.time_ns,
            outcome: self.outcome as u32,
            tilt_rad: inputs.tilt_rad as f32,
            tilt_goal_rad: self.goal_rad as f32,
            liquid_level: liquid,
            foam_top_level: foam,
            poured_volume_ml: self.can.poured_volume_ml(self.max_tilt_reached_rad) as f32,
            estimate_age_ms: age_ms,
            pour_time_ms: self.pour_time_ms,
            flags: if self.target_cut {
                ControllerStatus::FLAG_TARGET_CUT
            } else {
                0
            },
            max_tilt_rad: self.max_tilt_reached_rad as f32,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{FixedName, Validate};

    const MS: u64 = NS_PER_MS;

    fn estimate(seq: u64, capture_ns: u64, level: f32) -> LevelEstimate {
        LevelEstimate {
            flags: LevelEstimate::FLAG_LEVEL_VALID,
            liquid_level: level,
            foam_top_level: level,
            confidence: 0.9,
            container_present: true,
            container_transparent: true,
            ..LevelEstimate::empty(seq, capture_ns)
        }
    }

    fn tick(
        c: &mut Controller,
        time_ns: u64,
        estimate: Option<LevelEstimate>,
        request: Option<PourRequest>,
    ) -> Outputs {
        let mut out = Outputs::default();
        let inputs = Inputs {
            time_ns,
            tilt_rad: c.shaper().position_rad(),
            arm_faults: 0,
            estimate,
            request,
        };
        c.step(&inputs, &mut out);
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
            assert_ne!(c.stage(), Stage::HoldForFoam, "{ms} ms");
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
                assert_eq!(c.stage(), Stage::HoldForFoam, "{ms} ms");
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
}
