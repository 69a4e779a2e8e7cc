//! `Controller`: the pour state machine (the paper's Algorithm 1), called
//! once per 1 ms robot tick with [`Controller::step`].
//!
//! Stages, in the order of `shared_types::Stage`; each is a variant of
//! `stage::StageState` that carries its own timers and data:
//! - `Idle`: upright, no request yet; a `Pour` request starts `PrePour`.
//! - `PrePour`: upright until perception shows a transparent container with
//!   a valid level: then `InitialPour`, or `Finished` with `Done`
//!   (`ContainerFull`) at once if the level is already at the target
//!   (nothing poured, so no `Settling`). No container or an opaque one seen
//!   consistently for `prepour_timeout_ms` ends with `NoContainer` /
//!   `OpaqueContainer`; no frame at all for `estimate_deadline_ms` with
//!   `PerceptionTimeout`. PrePour always ends within twice its timeout.
//! - `InitialPour`: shaped move to `initial_tilt_rad`, past the dead zone;
//!   `Pouring` once the shaper has settled there.
//! - `Pouring`: the pour law ([`crate::pour_law`]), a PID on
//!   `e = target - predicted level` in cascade form (the level predicted
//!   at the present tick by `level_source`: the [`crate::level_estimator`]
//!   by default, or the least-squares fit): `e` asks for a bounded level
//!   rate and the tilt goal moves until the measured rate matches, within
//!   `[pour_min_tilt, max_tilt]`; it holds on stale data.
//! - `HoldForFoam`: entered from `InitialPour` or `Pouring` when the foam
//!   top reaches the hold level (the target plus `foam_headroom`, at most
//!   where foam nears the capacity; the paper's rule, the target itself,
//!   with a headroom of 0) while the settled level is below the target: the
//!   tilt stops increasing (held where the shaper can stop); foam near the
//!   capacity backs it off a few degrees (which stops the outflow); foam
//!   below the hold level resumes `Pouring`; the settled level at the target
//!   with its rise stopped ends the pour as reached; a hold longer than
//!   `foam_hold_max_ms` ends it with `FoamTimeout`.
//! - `SettleWait`, the paper's wait-to-observe: the target reached while a
//!   head is still seen, once per pour: the can backs off to
//!   `pour_min_tilt_rad` (the outflow stops) and waits, at most
//!   `foam_settle_wait_ms`, for the head to come down; then the pour ends
//!   as reached, or tops up once (`Pouring`) on what it then sees.
//! - `Returning`: shaped move to upright. There, a pour that ended with
//!   `Done`, `ContainerFull`, `CanEmpty` or `FoamTimeout` (liquid went
//!   into the glass) goes to `Settling`, and so does a `PerceptionTimeout`
//!   while valid levels kept coming and were refused (perception alive,
//!   `end_checks::time_out`) unless the second look is off; any other to
//!   `Finished`.
//! - `Settling`: upright, waiting for the liquid in flight to land and the
//!   head to settle. `Finished` with `FLAG_LEVEL_SETTLED` once
//!   `settle_min_ms` has passed and a fresh frame shows no head (at most
//!   `settle_head_max`) and a level steady; without the flag at
//!   `settle_max_ms`, when no valid estimate came for
//!   `estimate_deadline_ms`, or on an `Abort` (the outcome stays). The
//!   second look: a pour that ended as reached (`Done`, `ContainerFull`,
//!   or `PerceptionTimeout` on levels refused) whose settled level is
//!   more than `second_look_shortfall` under the target was ended by a
//!   false read while pouring; it tops up once, `InitialPour` to a little
//!   under the tilt where the model's can flows again, with its outcome
//!   `Pending` again and `FLAG_TOPPED_UP` set.
//! - `Finished`: over; `outcome` says how it ended. The next `Pour`
//!   request starts a new pour.
//! - `CalibrationHold`: a `CalibrationStep` request (`pour calibrate`)
//!   goes through PrePour and InitialPour to its own tilt, then holds there
//!   until the outflow has stopped (module `calibration`): `Done`, upright,
//!   Settling. Its target is the capacity limit (`ContainerFull`).
//!
//! In `InitialPour`, `Pouring` and `HoldForFoam`, each tick (module
//! `end_checks`): the container missing for `container_lost_ms` ->
//! `ContainerLost`; no valid estimate for `estimate_deadline_ms` ->
//! `PerceptionTimeout`; predicted settled level (the liquid plus the share
//! of the foam that is liquid) + rate * lookahead at the target -> `Done`
//! (`ContainerFull` when the capacity limit cut the target), or first
//! `SettleWait`; at the largest tilt with no rise for
//! `can_empty_timeout_ms` -> `CanEmpty`. `SettleWait` keeps the first two.
//! Each of them returns the can upright.
//!
//! Safety rules that hold whatever the inputs:
//! - While the newest valid estimate is older than `estimate_fresh_ms` the
//!   tilt goal is at most where the shaper can stop now: stale, missing or
//!   invalid data never moves the can further toward pouring, and the PID
//!   integral does not run on it.
//! - The target is cut to `capacity_level - capacity_margin`.
//! - Every setpoint comes out of the jerk-limited [`TiltShaper`], inside
//!   `[0, max_tilt]` except where the shaper starts outside it.
//! - An arm fault ends the motion at once (`RobotFault`, `Finished`,
//!   `motion_finished`) in any stage; the tick after the faults clear is a
//!   first tick again, which starts the shaper where the arm is, so a new
//!   motion never jumps.
//!
//! Requests: an `Abort` (whatever its id: a stop is never refused over a
//! bookkeeping mismatch) returns a pour from `PrePour` to `SettleWait`
//! upright with `Aborted`, and ends `Settling` at once with its outcome
//! kept. A `Pour` while a pour is in progress (up to `Finished`) is
//! ignored: the pour in progress is not disturbed, its id stays in the
//! status, and the launcher aborts and waits for `Finished` before it asks
//! again. A `Pour` with a target outside (0, 1] or an unknown kind, or a
//! request the IPC loop refused ([`Inputs::refused_request`]), ends at once
//! with `InvalidRequest` under that request's id when no pour is in
//! progress.
//!
//! The status reports the outcome as soon as it is decided, during
//! `Returning` and `Settling` too; `Finished` means upright, with the last
//! valid estimate's levels (the final level by vision; settled when
//! `FLAG_LEVEL_SETTLED` is set). `pour_time_ms` runs from the first tilt
//! until upright. `estimate_age_ms` is `f32::MAX` while no valid estimate
//! ever arrived.

mod calibration;
mod end_checks;
mod frames;
mod pour;
mod pouring;
mod stage;
mod status;
mod upright;

use crate::can_model::CanModel;
use crate::config::{ConfigError, ControllerConfig};
use crate::level_estimator::{LevelEstimator, LevelNow};
use crate::level_filter::LevelFit;
use crate::pour_law::PourLaw;
use crate::shaper::TiltShaper;
use frames::Frames;
use pour::Pour;
use shared_types::{
    ControllerStatus, CycleTiming, Fault, LevelEstimate, Outcome, PourRequest, RequestKind, Stage,
    LAYOUT_VERSION, NS_PER_MS,
};
use stage::StageState;

/// The robot tick, s: libfranka and pour-sim call `step` every 1 ms.
pub const TICK_S: f64 = 1e-3;

/// Longest robot-clock gap integrated as one tick, s: after lost packets the
/// integral must not jump.
const MAX_STEP_S: f64 = 0.005;

/// The tilt goal of the upright stages, and of a pour that has just ended.
const UPRIGHT_RAD: f64 = 0.0;
/// A can tilted further than this is not at rest upright, rad (1 degree).
const TILTED_RAD: f64 = 0.017_453_292_519_943_295;

/// A level rate below this (fraction/s) is a stopped rise: perception's
/// noise on a still level, not liquid arriving.
const STOPPED_RISE_RATE_PER_S: f64 = 0.002;
/// Frames the levels must rest on (since the start or a perception
/// restart) before they may end a pour or call a level settled.
const MIN_SAMPLES_TO_STOP: usize = 3;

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
    /// The id (non-zero; 0 is ignored) of a request that arrived this tick
    /// and failed validation, given for exactly one tick: answered with
    /// `InvalidRequest` when no pour is in progress. Taken before `request`,
    /// so that of the two, a valid one arriving with it is the one that runs.
    pub refused_request: Option<u64>,
    /// A fault the IPC loop saw this tick (an estimate refused, from a
    /// second publisher, a flood; the robot's clock lost), given for the
    /// tick it was seen: a pour in progress ends with the outcome of its
    /// kind, the can upright. Camera faults come in the estimate itself.
    pub fault: Option<Fault>,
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
                fault: Fault::None as u32,
                liquid_level_now: 0.0,
                fault_time_ns: 0,
                timing: CycleTiming::default(),
                model_poured_ml: 0.0,
                reserved: 0,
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

/// The pour controller. Everything is allocated in [`Controller::new`];
/// [`Controller::step`] allocates nothing, takes no lock and never blocks.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControllerConfig,
    can: CanModel,
    shaper: TiltShaper,
    /// What perception has shown, the level estimator and the level filter.
    frames: Frames,
    motion: Motion,
    state: StageState,
    /// The pour in progress, or the last one.
    pour: Pour,
    /// Robot clock at the previous tick, ns.
    last_time_ns: u64,
    next_status_ns: u64,
    /// Tilt goal given to the shaper at the previous tick, rad.
    goal_rad: f64,
}

impl Controller {
    /// A controller in `Idle`, after validating `config`.
    pub fn new(config: ControllerConfig) -> Result<Controller, ConfigError> {
        config.validate()?;
        Ok(Controller {
            config,
            can: config.can,
            shaper: TiltShaper::new(config.shaper_limits(), TICK_S),
            frames: Frames::new(&config),
            motion: Motion::FirstTick,
            state: StageState::Idle,
            pour: Pour::new(0),
            last_time_ns: 0,
            next_status_ns: 0,
            goal_rad: 0.0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The current stage.
    pub fn stage(&self) -> Stage {
        self.state.stage()
    }

    /// How the last pour ended (`Pending` while none has).
    pub fn outcome(&self) -> Outcome {
        self.pour.outcome
    }

    /// The request the controller works on, or worked on last (0: none).
    pub fn request_id(&self) -> u64 {
        self.pour.request_id
    }

    /// Level the current pour stops at, fraction of container height.
    pub fn target_level(&self) -> f64 {
        self.pour.target_level
    }

    /// The setpoint shaper (for inspection).
    pub fn shaper(&self) -> &TiltShaper {
        &self.shaper
    }

    /// The level filter's current fit.
    pub fn level_fit(&self) -> Option<LevelFit> {
        self.frames.fit()
    }

    /// The level estimator (kept up to date whatever the level source).
    pub fn level_estimator(&self) -> &LevelEstimator {
        self.frames.estimator()
    }

    /// The levels the controller acts on at `now_ns` (its `level_source`);
    /// `None` before the first valid frame.
    pub fn levels(&self, now_ns: u64) -> Option<LevelNow> {
        self.frames.level(now_ns)
    }

    /// One robot tick: reads `inputs`, writes every field of `outputs`.
    pub fn step(&mut self, inputs: &Inputs, outputs: &mut Outputs) {
        let now = inputs.time_ns;
        let stage_before = self.stage();
        if self.motion == Motion::FirstTick {
            self.shaper.reset(inputs.tilt_rad);
            self.goal_rad = inputs.tilt_rad;
            self.last_time_ns = now;
            self.motion = Motion::Running;
        }
        let dt_s = (now.saturating_sub(self.last_time_ns) as f64 * 1e-9).min(MAX_STEP_S);
        self.last_time_ns = now;
        // The shaper's position is the setpoint commanded at the last tick:
        // the tilt the can has been brought to since.
        self.frames.tick(now, self.shaper.position_rad());

        if let Some(estimate) = inputs.estimate {
            self.frames.ingest(&estimate);
            if let Some(camera) = estimate.camera_fault() {
                self.data_fault(camera, now);
            }
        }
        if let Some(fault) = inputs.fault {
            self.data_fault(fault, now);
        }

        if inputs.arm_faults != 0 {
            self.fault(inputs, now);
            outputs.tilt_cmd_rad = self.shaper.position_rad();
            outputs.motion_finished = true;
        } else {
            if let Some(request_id) = inputs.refused_request {
                self.refuse_request(request_id);
            }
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
            self.pour.max_tilt_rad = self.pour.max_tilt_rad.max(inputs.tilt_rad);
            self.pour.update_clock(now);
        }
        self.write_status(inputs, outputs);
        // next_status_ns starts at 0: the first tick is due.
        let due = self.stage() != stage_before || now >= self.next_status_ns;
        if due {
            self.next_status_ns = now.saturating_add(self.config.status_period_ms * NS_PER_MS);
        }
        outputs.status_due = due;
    }

    /// The can has left upright in this pour (or is on its way back).
    fn pouring_started(&self) -> bool {
        self.stage().tilting() && self.pour.start_ns.is_some()
    }

    /// The shaper has brought the can upright and stopped there.
    fn upright(&self) -> bool {
        self.shaper.is_settled() && self.shaper.position_rad() == 0.0
    }

    /// Ends the pour with `outcome`: `Finished` at once if the can is
    /// upright, else `Returning`. Returns the tilt goal for this tick.
    fn end_pour(&mut self, outcome: Outcome) -> f64 {
        self.pour.outcome = outcome;
        self.state = if self.upright() {
            StageState::Finished {
                level_settled: false,
            }
        } else {
            StageState::Returning
        };
        UPRIGHT_RAD
    }

    /// An arm fault: `Finished` with `RobotFault` at once, whatever the
    /// stage; a request given with it is answered with that.
    fn fault(&mut self, inputs: &Inputs, now: u64) {
        if let Some(request_id) = inputs.refused_request.filter(|id| *id != 0) {
            self.pour.request_id = request_id;
        }
        if let Some(r) = inputs
            .request
            .filter(|r| r.kind() != Some(RequestKind::Abort))
        {
            self.pour.request_id = r.request_id;
        }
        let faulted = StageState::Finished {
            level_settled: false,
        };
        if self.state != faulted || self.pour.outcome != Outcome::RobotFault {
            self.pour.record_fault(Fault::RobotReflex, now);
            self.pour.stop_clock(now);
            self.pour.outcome = Outcome::RobotFault;
            self.state = faulted;
        }
        // The robot stopped on a reflex; whatever moves next starts afresh.
        self.motion = Motion::FirstTick;
    }

    /// A fault in the data (module doc): kept as the request's first fault
    /// while a request is in progress; a pour that has not ended yet ends
    /// with the fault's outcome and returns upright. In `Idle` and
    /// `Finished` there is nothing to stop (the IPC loop counts it).
    fn data_fault(&mut self, fault: Fault, now: u64) {
        if matches!(self.state, StageState::Idle | StageState::Finished { .. }) {
            return;
        }
        self.pour.record_fault(fault, now);
        if self.state.aborts_to_returning() && self.pour.outcome == Outcome::Pending {
            self.end_pour(outcome_of(fault));
        }
    }

    /// A request that failed validation in the IPC loop: `InvalidRequest`
    /// under its id when no pour is in progress, else ignored like any
    /// request (module doc).
    fn refuse_request(&mut self, request_id: u64) {
        if request_id != 0 && self.state.takes_request() {
            self.pour = Pour::new(request_id);
            self.end_pour(Outcome::InvalidRequest);
        }
    }

    fn handle_request(&mut self, request: &PourRequest, now: u64) {
        match request.kind() {
            Some(RequestKind::Abort) if self.state.aborts_to_returning() => {
                self.end_pour(Outcome::Aborted);
            }
            Some(RequestKind::Abort)
                if self.state.takes_request() && self.shaper.position_rad() > TILTED_RAD =>
            {
                // A can left tilted with no pour of ours (a controller
                // taking over from one that died): the abort brings it
                // upright, reported under its id.
                self.pour = Pour::new(request.request_id);
                self.pour.start_tilting(now);
                self.end_pour(Outcome::Aborted);
            }
            Some(RequestKind::Abort) if matches!(self.state, StageState::Settling { .. }) => {
                // Upright already: only the wait for the level is cut short.
                self.state = StageState::Finished {
                    level_settled: false,
                };
            }
            Some(RequestKind::Pour) if self.state.takes_request() => {
                self.pour = Pour::new(request.request_id);
                self.frames.new_pour();
                let target = f64::from(request.target_level);
                if !(target > 0.0 && target <= 1.0) {
                    self.end_pour(Outcome::InvalidRequest);
                    return;
                }
                let limit = self.config.capacity_level - self.config.capacity_margin;
                self.pour.target_cut = target > limit;
                self.pour.target_level = target.min(limit);
                self.state = StageState::PrePour { since_ns: now };
            }
            Some(RequestKind::CalibrationStep) if self.state.takes_request() => {
                self.start_calibration_step(request, now);
            }
            None if self.state.takes_request() => {
                self.pour = Pour::new(request.request_id);
                self.end_pour(Outcome::InvalidRequest);
            }
            // An abort with nothing to abort, or a request while busy, is
            // ignored (module doc).
            _ => {}
        }
    }

    /// Runs the current stage's function; returns the tilt goal it wants,
    /// rad.
    fn stage_goal(&mut self, now: u64, dt_s: f64) -> f64 {
        match self.state {
            StageState::Idle | StageState::Returning | StageState::Finished { .. } => UPRIGHT_RAD,
            StageState::PrePour { since_ns } => self.pre_pour(since_ns, now),
            StageState::InitialPour => self.initial_pour(now),
            StageState::Pouring { law } => self.pouring(law, now, dt_s),
            StageState::HoldForFoam {
                since_ns,
                goal_rad,
                last_backoff_ns,
            } => self.hold_for_foam(since_ns, goal_rad, last_backoff_ns, now, dt_s),
            StageState::SettleWait { since_ns, goal_rad } => {
                self.settle_wait(since_ns, goal_rad, now, dt_s)
            }
            StageState::Settling { since_ns } => self.settling(since_ns, now),
            StageState::CalibrationHold { still } => self.calibration_hold(still, now),
        }
    }

    /// The goal after the safety rules: inside `[0, max_tilt]`, and no
    /// further toward pouring than the shaper's stop while data is stale.
    fn safe_goal(&self, goal: f64, now: u64) -> f64 {
        let mut goal = goal.clamp(0.0, self.config.max_tilt_rad);
        if self.state.pours() && !self.frames.fresh(now, self.config.estimate_fresh_ms) {
            goal = goal.min(self.shaper.stopping_position_rad());
        }
        goal
    }

    /// Transitions that wait for the shaper: InitialPour at its tilt starts
    /// Pouring; Returning upright starts Settling or Finished.
    fn after_motion(&mut self, now: u64) {
        match self.state {
            StageState::InitialPour
                if self.shaper.is_settled()
                    && self.shaper.position_rad() >= self.first_tilt_rad() =>
            {
                self.state = if self.pour.hold_tilt_rad.is_some() {
                    StageState::CalibrationHold { still: None }
                } else {
                    StageState::Pouring {
                        law: PourLaw::new(self.shaper.position_rad()),
                    }
                };
            }
            StageState::Returning if self.upright() => {
                self.pour.stop_clock(now);
                self.state = if liquid_went_in(self.pour.outcome) || self.pour.levels_refused {
                    StageState::Settling { since_ns: now }
                } else {
                    StageState::Finished {
                        level_settled: false,
                    }
                };
            }
            _ => {}
        }
    }
}

/// The outcome a pour ends with on `fault`.
fn outcome_of(fault: Fault) -> Outcome {
    match fault {
        Fault::CameraFrozen | Fault::CameraDark | Fault::CameraSaturated => Outcome::CameraFault,
        Fault::RobotClockLost => Outcome::RobotLost,
        Fault::RobotReflex => Outcome::RobotFault,
        _ => Outcome::PerceptionFault,
    }
}

/// A pour that ended so put liquid in the glass: its level settles before
/// it is final.
fn liquid_went_in(outcome: Outcome) -> bool {
    matches!(
        outcome,
        Outcome::Done | Outcome::ContainerFull | Outcome::CanEmpty | Outcome::FoamTimeout
    )
}

#[cfg(test)]
mod tests;
