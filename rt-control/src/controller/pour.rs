//! `Pour`: what belongs to one pour as a whole, from its request to
//! `Finished`, whatever stage it is in.

use shared_types::{Fault, Outcome, NS_PER_MS};

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Pour {
    /// The request this pour answers (0: none yet).
    pub request_id: u64,
    /// How the pour ended; `Pending` while that is not decided.
    pub outcome: Outcome,
    /// Level the pour stops at: the request's, cut to the capacity limit.
    pub target_level: f64,
    /// The capacity limit cut the request's target.
    pub target_cut: bool,
    /// A calibration step's tilt, rad (`None`: a pour to a target).
    pub hold_tilt_rad: Option<f64>,
    /// Robot clock at the first tilt; `None` before it and once upright.
    pub start_ns: Option<u64>,
    /// First tilt until upright again, ms (Settling does not count).
    pub pour_time_ms: f32,
    /// Largest measured tilt while tilting, rad.
    pub max_tilt_rad: f64,
    /// (since, level) of the current stretch at the largest tilt, for
    /// `CanEmpty`; it spans Pouring and HoldForFoam.
    pub at_max_since: Option<(u64, f64)>,
    /// This pour has waited for its head once (a top-up does not again).
    pub waited_for_head: bool,
    /// Pour time before the second look's top-up, ms (0 before it).
    pub earlier_pour_ms: f32,
    /// The tilt the top-up's InitialPour goes to, rad, fixed when it
    /// starts (`None`: no top-up; a pour tops up once at most).
    pub top_up_tilt_rad: Option<f64>,
    /// It ended `PerceptionTimeout` while valid levels kept coming, refused
    /// by the level source (perception alive): it settles and takes its
    /// second look.
    pub levels_refused: bool,
    /// The first fault seen in this request (`None`: none).
    pub fault: Fault,
    /// Robot clock when it was seen, ns (0: none).
    pub fault_time_ns: u64,
}

impl Pour {
    /// A pour for request `request_id`, nothing decided yet.
    pub fn new(request_id: u64) -> Pour {
        Pour {
            request_id,
            outcome: Outcome::Pending,
            target_level: 0.0,
            target_cut: false,
            hold_tilt_rad: None,
            start_ns: None,
            pour_time_ms: 0.0,
            max_tilt_rad: 0.0,
            at_max_since: None,
            waited_for_head: false,
            earlier_pour_ms: 0.0,
            top_up_tilt_rad: None,
            levels_refused: false,
            fault: Fault::None,
            fault_time_ns: 0,
        }
    }

    /// Keeps the first fault of this request and when it came.
    pub fn record_fault(&mut self, fault: Fault, now: u64) {
        if self.fault == Fault::None && fault != Fault::None {
            self.fault = fault;
            self.fault_time_ns = now;
        }
    }

    /// The outcome of reaching the target: `ContainerFull` when the
    /// capacity limit set it.
    pub fn reached_outcome(&self) -> Outcome {
        if self.target_cut {
            Outcome::ContainerFull
        } else {
            Outcome::Done
        }
    }

    /// Starts the pour clock and the per-pour watches at the first tilt.
    pub fn start_tilting(&mut self, now: u64) {
        self.start_ns = Some(now);
        self.at_max_since = None;
        self.waited_for_head = false;
    }

    /// The second look upright disagreed with the first: undecided again,
    /// the pour clock goes on from the time poured so far, and the head is
    /// waited for again (the watches start afresh, as at the first tilt).
    pub fn start_top_up(&mut self, now: u64, tilt_rad: f64) {
        self.outcome = Outcome::Pending;
        self.levels_refused = false;
        self.top_up_tilt_rad = Some(tilt_rad);
        self.earlier_pour_ms = self.pour_time_ms;
        self.start_tilting(now);
    }

    /// This pour has topped up on its second look upright.
    pub fn topped_up(&self) -> bool {
        self.top_up_tilt_rad.is_some()
    }

    /// The pour clock, while it runs.
    pub fn update_clock(&mut self, now: u64) {
        if let Some(start) = self.start_ns {
            self.pour_time_ms = self.earlier_pour_ms + ms_between(start, now);
        }
    }

    /// Stops the pour clock at `now` (upright, or a fault).
    pub fn stop_clock(&mut self, now: u64) {
        if let Some(start) = self.start_ns.take() {
            self.pour_time_ms = self.earlier_pour_ms + ms_between(start, now);
        }
    }
}

fn ms_between(start: u64, now: u64) -> f32 {
    (now.saturating_sub(start) as f64 / NS_PER_MS as f64) as f32
}
