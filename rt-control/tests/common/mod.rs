//! A toy plant for the controller's tests: a can that keeps what lies below
//! its lip, foam that grows with the flow and settles, and a camera that
//! delivers estimates every 16.7 ms with 30 ms of latency and a little
//! seeded noise. Deliberately crude and independent of the controller's own
//! can model (and of `sim`).
//!
//! The can (a retained-volume model): what is left in it sits at the lip at
//! its lip angle, 30 degrees when full, climbing linearly to 110 degrees as
//! it empties (a mouth in the lid lies inside the rim, so a little stays
//! past 90). It pours in proportion to how far the tilt is past that angle.
//! So, as with a real can, the tilt that gives a flow rises as the can
//! empties; held still, the can drains toward its lip and the flow dies
//! away; tilted back below the lip angle, a few degrees at the rates of an
//! approach, it stops at once, which is what the default stop lookahead is
//! set for. The initial pour to 55 degrees dumps about a third of a full
//! can.

#![allow(dead_code)]

use rt_control::{Controller, ControllerConfig, Inputs, Outputs};
use shared_types::{ArmState, FixedName, LevelEstimate, Outcome, PourRequest, Stage};
use std::collections::VecDeque;

pub const MS: u64 = 1_000_000;
/// Robot clock at the first tick: not 0, the first tick is a state.
pub const T0_NS: u64 = 5_000_000_000;
pub const FRAME_PERIOD_NS: u64 = 16_700_000;
pub const LATENCY_NS: u64 = 30 * MS;
pub const REQUEST_AT_NS: u64 = 100 * MS;
pub const REQUEST_ID: u64 = 7;

pub fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// A tiny seeded generator (xorshift64*), so the tests need no `rand`.
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Noise {
        Noise(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in [-1, 1).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        x as f64 / (1u64 << 52) as f64 - 1.0
    }
}

#[derive(Clone, Copy)]
pub struct Scenario {
    pub start_level: f64,
    /// Level rate per radian of tilt past the lip angle, fraction/s/rad
    /// (0.5: the 3 %/s of an approach comes 3.4 degrees past the lip; the
    /// initial pour, 25 degrees past it, dumps at about 20 %/s).
    pub flow_gain: f64,
    pub target: f32,
    /// Foam height made per unit of level rate (s), and its settling time.
    pub foam_gain_s: f64,
    pub foam_tau_s: f64,
    /// Foam is made only before this time (a burst of released gas).
    pub foam_until_ns: u64,
    /// What the full can holds, as a level in the cup (fraction; 1.0: a
    /// can the size of the cup, as the paper's). A smaller can's lip angle
    /// climbs faster, and it runs empty sooner (CanEmpty).
    pub can_content: f64,
    pub container_present: bool,
    pub container_transparent: bool,
    /// Time (from the first tick) after which the camera delivers nothing.
    pub camera_stop_ns: Option<u64>,
    /// Time after which the container is gone from the frames.
    pub container_removed_ns: Option<u64>,
    /// Frames (by index) that perception drops.
    pub drop_frame: fn(u64) -> bool,
    pub abort_at_ns: Option<u64>,
    pub fault_at_ns: Option<u64>,
    /// The fault clears at this time (the operator recovered the arm).
    pub fault_until_ns: u64,
    /// A second pour request (id `REQUEST_ID + 1`): time and target.
    pub second_request: Option<(u64, f32)>,
    pub duration_ns: u64,
    pub noise: f64,
    pub seed: u64,
    pub config: ControllerConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            start_level: 0.1,
            flow_gain: 0.5,
            target: 0.6,
            foam_gain_s: 0.0,
            foam_tau_s: 2.0,
            foam_until_ns: u64::MAX,
            can_content: 1.0,
            container_present: true,
            container_transparent: true,
            camera_stop_ns: None,
            container_removed_ns: None,
            drop_frame: |_| false,
            abort_at_ns: None,
            fault_at_ns: None,
            fault_until_ns: u64::MAX,
            second_request: None,
            duration_ns: 60_000 * MS,
            noise: 0.002,
            seed: 1,
            config: ControllerConfig::default(),
        }
    }
}

/// What one tick showed.
#[derive(Clone, Copy)]
pub struct Tick {
    /// Time since the first tick, ns.
    pub t_ns: u64,
    pub out: Outputs,
    pub level: f64,
    pub foam_top: f64,
    /// Age of the newest valid estimate delivered, ns (u64::MAX: none).
    pub valid_age_ns: u64,
}

pub struct Run {
    pub ticks: Vec<Tick>,
    pub controller: Controller,
    pub final_level: f64,
    pub max_level: f64,
    pub max_foam_top: f64,
}

impl Run {
    pub fn last(&self) -> &Tick {
        self.ticks.last().unwrap()
    }

    pub fn outcome(&self) -> Outcome {
        self.last().out.status.outcome().unwrap()
    }

    pub fn stage(&self) -> Stage {
        self.last().out.status.stage().unwrap()
    }

    /// Stages in the order they were entered.
    pub fn stages(&self) -> Vec<Stage> {
        let mut stages: Vec<Stage> = Vec::new();
        for t in &self.ticks {
            let s = t.out.status.stage().unwrap();
            if stages.last() != Some(&s) {
                stages.push(s);
            }
        }
        stages
    }

    /// First tick (time since start) at which `stage` was seen.
    pub fn first_in(&self, stage: Stage) -> Option<u64> {
        self.ticks
            .iter()
            .find(|t| t.out.status.stage() == Some(stage))
            .map(|t| t.t_ns)
    }

    pub fn commands(&self) -> Vec<f64> {
        self.ticks.iter().map(|t| t.out.tilt_cmd_rad).collect()
    }
}

/// Runs a scenario, calling `each` with the controller and inputs before
/// every step and with the outputs after it (for the allocation counter).
pub fn run_with(
    scenario: &Scenario,
    mut around_step: impl FnMut(&mut Controller, &Inputs, &mut Outputs),
) -> Run {
    let mut controller = Controller::new(scenario.config).expect("valid config");
    let mut noise = Noise::new(scenario.seed);
    let mut level = scenario.start_level;
    let mut foam = 0.0;
    let mut in_can = scenario.can_content;
    let mut tilt = 0.0;
    let mut in_flight: VecDeque<(u64, LevelEstimate)> = VecDeque::new();
    let mut delivered: Option<LevelEstimate> = None;
    let mut last_valid_capture: Option<u64> = None;
    let mut next_capture = 0u64;
    let mut seq = 0u64;
    let mut out = Outputs::default();
    let mut ticks = Vec::with_capacity((scenario.duration_ns / MS) as usize + 1);
    let (mut max_level, mut max_foam_top) = (level, level);
    let dt = 1e-3;
    let name = FixedName::new("coke").unwrap();
    let cup = FixedName::new("cup").unwrap();

    let mut t = 0u64;
    while t <= scenario.duration_ns {
        let now = T0_NS + t;
        // Plant: the measured tilt is last tick's command (stiff position
        // control); the can pours while the tilt is past its lip angle.
        let rate =
            scenario.flow_gain * (tilt - lip_angle_rad(in_can, scenario.can_content)).max(0.0);
        let rise = (rate * dt).min(in_can);
        in_can -= rise;
        level += rise;
        let foaming = if t < scenario.foam_until_ns {
            scenario.foam_gain_s
        } else {
            0.0
        };
        foam += (foaming * rate - foam / scenario.foam_tau_s) * dt;
        max_level = max_level.max(level);
        max_foam_top = max_foam_top.max(level + foam);

        // Camera and perception.
        let camera_on = scenario.camera_stop_ns.is_none_or(|s| t < s);
        if t >= next_capture && camera_on {
            let frame_index = seq;
            seq += 1;
            next_capture += FRAME_PERIOD_NS;
            if !(scenario.drop_frame)(frame_index) {
                let present = scenario.container_present
                    && scenario.container_removed_ns.is_none_or(|r| t < r);
                let mut e = LevelEstimate::empty(seq, now);
                e.container_present = present;
                e.container_transparent = present && scenario.container_transparent;
                if e.container_transparent {
                    let l = (level + scenario.noise * noise.next()).max(0.0) as f32;
                    e.flags = LevelEstimate::FLAG_LEVEL_VALID;
                    e.liquid_level = l;
                    e.foam_top_level = l.max((level + foam) as f32);
                    e.confidence = 0.9;
                }
                in_flight.push_back((now + LATENCY_NS, e));
            }
        }
        while in_flight.front().is_some_and(|(at, _)| *at <= now) {
            let e = in_flight.pop_front().unwrap().1;
            if e.level_valid() {
                last_valid_capture = Some(e.capture_time_ns);
            }
            delivered = Some(e);
        }

        let mut request = None;
        if t == REQUEST_AT_NS {
            request = Some(PourRequest::pour(REQUEST_ID, scenario.target, name, cup));
        }
        if let Some((_, target)) = scenario.second_request.filter(|(at, _)| *at == t) {
            request = Some(PourRequest::pour(REQUEST_ID + 1, target, name, cup));
        }
        if scenario.abort_at_ns == Some(t) {
            request = Some(PourRequest::abort(REQUEST_ID));
        }
        let faults = if scenario.fault_at_ns.is_some_and(|f| t >= f) && t < scenario.fault_until_ns
        {
            ArmState::FAULT_VELOCITY_LIMIT
        } else {
            0
        };
        let inputs = Inputs {
            time_ns: now,
            tilt_rad: tilt,
            arm_faults: faults,
            estimate: delivered,
            request,
            refused_request: None,
            fault: None,
        };
        around_step(&mut controller, &inputs, &mut out);
        if !out.motion_finished {
            tilt = out.tilt_cmd_rad;
        }
        ticks.push(Tick {
            t_ns: t,
            out,
            level,
            foam_top: level + foam,
            valid_age_ns: last_valid_capture.map_or(u64::MAX, |c| now - c),
        });
        t += MS;
    }
    Run {
        ticks,
        controller,
        final_level: level,
        max_level,
        max_foam_top,
    }
}

/// Lip angle of the toy can when full, rad (30 degrees).
pub const LIP_FULL_RAD: f64 = 30f64.to_radians();
/// Lip angle of the toy can when empty, rad (110 degrees).
pub const LIP_EMPTY_RAD: f64 = 110f64.to_radians();

/// Tilt at which `in_can` (of a full can's `content`) sits at the lip, rad.
pub fn lip_angle_rad(in_can: f64, content: f64) -> f64 {
    let emptied = (1.0 - in_can / content).clamp(0.0, 1.0);
    LIP_FULL_RAD + (LIP_EMPTY_RAD - LIP_FULL_RAD) * emptied
}

pub fn run(scenario: &Scenario) -> Run {
    run_with(scenario, |c, i, o| c.step(i, o))
}

/// Largest |finite difference| of order 1, 2, 3 of 1 ms positions, per dt^k.
pub fn max_differences(p: &[f64]) -> (f64, f64, f64) {
    let dt = 1e-3;
    let (mut v, mut a, mut j) = (0.0f64, 0.0f64, 0.0f64);
    for w in p.windows(4) {
        v = v.max(((w[3] - w[2]) / dt).abs());
        a = a.max(((w[3] - 2.0 * w[2] + w[1]) / (dt * dt)).abs());
        j = j.max(((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]) / (dt * dt * dt)).abs());
    }
    (v, a, j)
}
