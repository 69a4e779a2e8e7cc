//! `cargo bench -p rt-control --bench shaper`: the shaper's planners on the
//! same goal sequences: the hand-written one that `TiltShaper` had before
//! (`shaper/hand_written.rs`) against rsruckig, Ruckig's time-optimal online
//! trajectory generation stepped every 1 ms with the goal as its target (the
//! `TiltShaper` of today), under the controller's comfort limits
//! (`ControllerConfig::shaper_limits`) and under Panda joint 7's own limits.
//!
//! Per sequence and shaper it prints: the time to target (the last goal
//! change to within 0.1 deg for good, and to at rest exactly on the goal),
//! the overshoot past the last goal, the mean distance to a moving goal,
//! the smallest margin to each limit as a % of it (position: of the range;
//! velocity, acceleration and jerk: of the finite differences of the 1 ms
//! setpoints, what the robot sees), the allocations inside `step`, and the
//! cycle cost (ns per `step` while the shaper moves, median and p99, over
//! `SHAPER_BENCH_REPS` repetitions, default 20; each figure includes one
//! clock read, ~20 ns).
//!
//! Both sides see the same goal on the same tick; the stop sequence gives
//! each shaper its own stopping position, as the controller does.
//! `SHAPER_BENCH_DUMP=<sequence>` prints both setpoints every tick instead.

#[path = "shaper/hand_written.rs"]
mod hand_written;

use hand_written::HandWrittenShaper;

use rsruckig::prelude::*;
use rt_control::joint::{
    tilt_from_q7, Q7_ACCELERATION_LIMIT_RAD_S2, Q7_JERK_LIMIT_RAD_S3, Q7_MAX_RAD, Q7_MIN_RAD,
    Q7_VELOCITY_LIMIT_RAD_S,
};
use rt_control::{ControllerConfig, ShaperLimits, TiltShaper, TICK_S};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Counts the allocations made while `IN_STEP` is set on this thread.
struct Counting;

static ALLOCATIONS_IN_STEP: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static IN_STEP: Cell<bool> = const { Cell::new(false) };
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if IN_STEP.with(Cell::get) {
            ALLOCATIONS_IN_STEP.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Within this of the goal counts as at the target, rad (0.1 deg).
const AT_TARGET_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// What the benchmark drives: the calls the controller makes on its shaper.
trait Shaper {
    const NAME: &'static str;
    fn new(limits: ShaperLimits, dt_s: f64) -> Self;
    fn reset(&mut self, position_rad: f64);
    fn set_goal(&mut self, goal_rad: f64);
    fn step(&mut self) -> f64;
    fn is_settled(&self) -> bool;
    fn stopping_position_rad(&self) -> f64;
}

impl Shaper for HandWrittenShaper {
    const NAME: &'static str = "hand-written";
    fn new(limits: ShaperLimits, dt_s: f64) -> Self {
        HandWrittenShaper::new(limits, dt_s)
    }
    fn reset(&mut self, position_rad: f64) {
        HandWrittenShaper::reset(self, position_rad)
    }
    fn set_goal(&mut self, goal_rad: f64) {
        HandWrittenShaper::set_goal(self, goal_rad)
    }
    fn step(&mut self) -> f64 {
        HandWrittenShaper::step(self)
    }
    fn is_settled(&self) -> bool {
        HandWrittenShaper::is_settled(self)
    }
    fn stopping_position_rad(&self) -> f64 {
        HandWrittenShaper::stopping_position_rad(self)
    }
}

impl Shaper for TiltShaper {
    const NAME: &'static str = "rsruckig";
    fn new(limits: ShaperLimits, dt_s: f64) -> Self {
        TiltShaper::new(limits, dt_s)
    }
    fn reset(&mut self, position_rad: f64) {
        TiltShaper::reset(self, position_rad)
    }
    fn set_goal(&mut self, goal_rad: f64) {
        TiltShaper::set_goal(self, goal_rad)
    }
    fn step(&mut self) -> f64 {
        TiltShaper::step(self)
    }
    fn is_settled(&self) -> bool {
        TiltShaper::is_settled(self)
    }
    fn stopping_position_rad(&self) -> f64 {
        TiltShaper::stopping_position_rad(self)
    }
}

/// What the goal does at one tick.
#[derive(Clone, Copy)]
enum Goal {
    Keep,
    Set(f64),
    /// Set to where the shaper can stop now.
    StopHere,
}

struct Sequence {
    name: &'static str,
    start_rad: f64,
    /// The goal moves until its last change (the mean distance to it until
    /// then is a figure).
    tracks: bool,
    /// One entry per tick.
    goals: Vec<Goal>,
}

/// A seeded generator (xorshift64*): the same sequences on every run.
struct Noise(u64);

impl Noise {
    /// Uniform in [-1, 1).
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        x as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

fn ticks(seconds: f64) -> usize {
    (seconds / TICK_S).round() as usize
}

/// A goal set once, then held for `hold_s`.
fn step_sequence(name: &'static str, from_deg: f64, to_deg: f64, hold_s: f64) -> Sequence {
    let mut goals = vec![Goal::Keep; ticks(hold_s)];
    goals[0] = Goal::Set(deg(to_deg));
    Sequence {
        name,
        start_rad: deg(from_deg),
        tracks: false,
        goals,
    }
}

fn sequences(config: &ControllerConfig) -> Vec<Sequence> {
    let (lo, hi) = (config.pour_min_tilt_rad, config.max_tilt_rad);
    let frame_ticks = 17; // 60 Hz
    let mut out = vec![
        step_sequence("step 0->55", 0.0, 55.0, 3.0),
        step_sequence("step 55->80", 55.0, 80.0, 3.0),
        step_sequence("step 80->0", 80.0, 0.0, 3.0),
    ];

    // The pour law: the goal moves every tick at a speed that changes with
    // each 60 Hz frame (level error and rate noise), within the law's speed
    // limit and the pouring range; 15 s, then held.
    let mut noise = Noise(0x5eed_0001);
    let mut goals = Vec::new();
    let (mut goal, mut speed) = (config.initial_tilt_rad, 0.0);
    for k in 0..ticks(15.0) {
        if k % frame_ticks == 0 {
            speed = (deg(1.0) + deg(3.0) * noise.next()).clamp(
                -config.tilt_goal_speed_max_rad_s,
                config.tilt_goal_speed_max_rad_s,
            );
        }
        goal = (goal + speed * TICK_S).clamp(lo, hi);
        goals.push(Goal::Set(goal));
    }
    goals.extend(std::iter::repeat_n(Goal::Keep, ticks(3.0)));
    out.push(Sequence {
        name: "pour-law ramp",
        start_rad: config.initial_tilt_rad,
        tracks: true,
        goals,
    });

    // Reversals mid-motion: 90 <-> 40 deg every 250 ms, then 60 deg (the
    // shapers reach 2 s in different states: the mean distance compares
    // them); and the same held at 90 deg from 1 s (the same state there).
    let mut goals = vec![Goal::Keep; ticks(2.0) + ticks(3.0)];
    for (i, k) in (0..ticks(2.0)).step_by(ticks(0.25)).enumerate() {
        goals[k] = Goal::Set(deg(if i % 2 == 0 { 90.0 } else { 40.0 }));
    }
    goals[ticks(2.0)] = Goal::Set(deg(60.0));
    let mut held = goals.clone();
    held[ticks(1.0) + 1..].fill(Goal::Keep);
    out.push(Sequence {
        name: "reversals",
        start_rad: deg(55.0),
        tracks: true,
        goals,
    });
    out.push(Sequence {
        name: "reversals, held",
        start_rad: deg(55.0),
        tracks: true,
        goals: held,
    });

    // Perception updates: the goal jumps at 30-60 Hz to a slow ramp plus
    // noise (+-2 deg); 10 s, then held.
    let mut noise = Noise(0x5eed_0002);
    let mut goals = vec![Goal::Keep; ticks(10.0) + ticks(3.0)];
    let mut k = 0;
    while k < ticks(10.0) {
        let t_s = k as f64 * TICK_S;
        goals[k] = Goal::Set(
            (config.initial_tilt_rad + deg(1.0) * t_s + deg(2.0) * noise.next()).clamp(lo, hi),
        );
        // 17..=33 ticks: 60 Hz to 30 Hz.
        k += 25 + (8.0 * noise.next()).round() as usize;
    }
    out.push(Sequence {
        name: "jumps 30-60 Hz",
        start_rad: config.initial_tilt_rad,
        tracks: true,
        goals,
    });

    // Stop: heading for 100 deg, told to stop where it can, while
    // accelerating (100 ms) and at cruise (400 ms).
    for (name, at_s) in [("stop accel", 0.1), ("stop cruise", 0.4)] {
        let mut goals = vec![Goal::Keep; ticks(3.0)];
        goals[0] = Goal::Set(deg(100.0));
        goals[ticks(at_s)] = Goal::StopHere;
        out.push(Sequence {
            name,
            start_rad: 0.0,
            tracks: false,
            goals,
        });
    }
    out
}

/// The figures of one shaper on one sequence.
struct Figures {
    to_target_ms: Option<usize>,
    settled_ms: Option<usize>,
    overshoot_deg: f64,
    /// Mean distance to a moving goal before its last change, deg (`None`:
    /// the goal does not move).
    lag_deg: Option<f64>,
    /// Margins, % of the limit: position (of the range), velocity,
    /// acceleration, jerk.
    margins: [f64; 4],
    allocations: usize,
    /// ns per moving step, every repetition.
    cost_ns: Vec<u32>,
}

/// Runs `seq` once; returns the setpoints (three copies of the start first:
/// the arm was at rest there), the goal of each tick, the tick of the last
/// goal change, and whether the shaper was settled after each tick.
fn run_once<S: Shaper>(
    seq: &Sequence,
    limits: ShaperLimits,
    cost_ns: &mut Vec<u32>,
) -> (Vec<f64>, Vec<f64>, usize, Vec<bool>) {
    let mut s = S::new(limits, TICK_S);
    s.reset(seq.start_rad);
    let mut positions = vec![seq.start_rad; 3];
    let mut goal_log = Vec::with_capacity(seq.goals.len());
    let mut settled = Vec::with_capacity(seq.goals.len());
    let (mut goal, mut last_change) = (seq.start_rad, 0);
    for (k, g) in seq.goals.iter().enumerate() {
        match *g {
            Goal::Keep => {}
            Goal::Set(x) => {
                goal = x;
                last_change = k;
            }
            Goal::StopHere => {
                goal = s.stopping_position_rad();
                last_change = k;
            }
        }
        let moving = !s.is_settled() || !matches!(g, Goal::Keep);
        s.set_goal(goal);
        IN_STEP.with(|f| f.set(true));
        let t0 = Instant::now();
        let p = black_box(s.step());
        let ns = t0.elapsed().as_nanos();
        IN_STEP.with(|f| f.set(false));
        if moving {
            cost_ns.push(ns.min(u32::MAX as u128) as u32);
        }
        positions.push(p);
        goal_log.push(goal);
        settled.push(s.is_settled());
    }
    (positions, goal_log, last_change, settled)
}

fn measure<S: Shaper>(
    seq: &Sequence,
    limits: ShaperLimits,
    range: (f64, f64),
    reps: usize,
) -> Figures {
    let mut cost_ns = Vec::with_capacity(seq.goals.len() * reps);
    let allocations_before = ALLOCATIONS_IN_STEP.load(Ordering::Relaxed);
    let (positions, goals, last_change, settled) = run_once::<S>(seq, limits, &mut cost_ns);
    let allocations = ALLOCATIONS_IN_STEP.load(Ordering::Relaxed) - allocations_before;
    for _ in 1..reps {
        run_once::<S>(seq, limits, &mut cost_ns);
    }
    cost_ns.sort_unstable();

    let emitted = &positions[3..];
    let goal = goals[last_change];
    // The setpoint before the last goal change: the motion approaches the
    // goal from there.
    let from = positions[2 + last_change];
    let direction = (goal - from).signum();
    let after = &emitted[last_change..];
    let within_from = after
        .iter()
        .rposition(|p| (p - goal).abs() > AT_TARGET_RAD)
        .map_or(0, |i| i + 1);
    let to_target_ms = (within_from < after.len()).then_some(within_from);
    let settled_ms = settled[last_change..]
        .iter()
        .position(|s| *s)
        .map(|i| i + 1);
    let overshoot = after
        .iter()
        .map(|p| direction * (p - goal))
        .fold(0.0f64, f64::max);
    let lag = emitted[..last_change]
        .iter()
        .zip(&goals)
        .map(|(p, g)| (p - g).abs())
        .sum::<f64>()
        / last_change.max(1) as f64;

    let (mut v, mut a, mut j) = (0.0f64, 0.0f64, 0.0f64);
    for w in positions.windows(4) {
        v = v.max(((w[3] - w[2]) / TICK_S).abs());
        a = a.max(((w[3] - 2.0 * w[2] + w[1]) / (TICK_S * TICK_S)).abs());
        j = j.max(((w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]) / TICK_S.powi(3)).abs());
    }
    let (lo, hi) = range;
    let position_margin = positions
        .iter()
        .map(|p| (p - lo).min(hi - p))
        .fold(f64::INFINITY, f64::min)
        / (hi - lo);
    let margin = |x: f64, limit: f64| 100.0 * (1.0 - x / limit);
    Figures {
        to_target_ms,
        settled_ms,
        overshoot_deg: overshoot.to_degrees(),
        lag_deg: seq.tracks.then_some(lag.to_degrees()),
        margins: [
            100.0 * position_margin,
            margin(v, limits.velocity_rad_s),
            margin(a, limits.acceleration_rad_s2),
            margin(j, limits.jerk_rad_s3),
        ],
        allocations,
        cost_ns,
    }
}

fn percentile(sorted: &[u32], q: f64) -> u32 {
    if sorted.is_empty() {
        return 0;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn print_row(seq: &str, shaper: &str, f: &Figures) {
    let ms = |x: Option<usize>| x.map_or("never".to_string(), |v| v.to_string());
    println!(
        "| {seq} | {shaper} | {} | {} | {:.4} | {} | {:.1} | {:.2} | {:.2} | {:.2} | {} | {} | {} |",
        ms(f.to_target_ms),
        ms(f.settled_ms),
        f.overshoot_deg,
        f.lag_deg.map_or("-".to_string(), |l| format!("{l:.2}")),
        f.margins[0],
        f.margins[1],
        f.margins[2],
        f.margins[3],
        f.allocations,
        percentile(&f.cost_ns, 0.5),
        percentile(&f.cost_ns, 0.99),
    );
}

/// Prints the goal and both setpoints every tick of the sequence `name`
/// (comfort limits), for a look at where they differ.
fn dump(seqs: &[Sequence], name: &str, limits: ShaperLimits) {
    let Some(seq) = seqs.iter().find(|s| s.name == name) else {
        eprintln!("no sequence {name:?}");
        return;
    };
    let mut cost = Vec::new();
    let (hand, goals, ..) = run_once::<HandWrittenShaper>(seq, limits, &mut cost);
    let (ruckig, ..) = run_once::<TiltShaper>(seq, limits, &mut cost);
    println!("tick goal_deg hand_deg ruckig_deg");
    for (k, g) in goals.iter().enumerate() {
        println!(
            "{k} {:.6} {:.6} {:.6}",
            g.to_degrees(),
            hand[k + 3].to_degrees(),
            ruckig[k + 3].to_degrees()
        );
    }
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken.
    let reps: usize = std::env::var("SHAPER_BENCH_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let config = ControllerConfig::default();
    let joint7 = ShaperLimits {
        velocity_rad_s: Q7_VELOCITY_LIMIT_RAD_S,
        acceleration_rad_s2: Q7_ACCELERATION_LIMIT_RAD_S2,
        jerk_rad_s3: Q7_JERK_LIMIT_RAD_S3,
    };
    let sets = [
        (
            "comfort",
            config.shaper_limits(),
            (0.0, config.max_tilt_rad),
        ),
        (
            "joint 7",
            joint7,
            (tilt_from_q7(Q7_MIN_RAD), tilt_from_q7(Q7_MAX_RAD)),
        ),
    ];
    let seqs = sequences(&config);
    if let Ok(name) = std::env::var("SHAPER_BENCH_DUMP") {
        dump(&seqs, &name, config.shaper_limits());
        return;
    }
    let mut all: [[Vec<u32>; 2]; 2] = Default::default();
    for (set_index, (set_name, limits, range)) in sets.iter().enumerate() {
        let mut excess = [0.0f64; 2];
        println!(
            "\n### {set_name} limits: {} rad/s, {} rad/s^2, {} rad/s^3; position range [{:.3}, {:.3}] rad of tilt; {reps} repetitions\n",
            limits.velocity_rad_s, limits.acceleration_rad_s2, limits.jerk_rad_s3, range.0, range.1
        );
        println!("| sequence | shaper | to 0.1 deg ms | settled ms | overshoot deg | mean dist deg | pos margin % | vel margin % | acc margin % | jerk margin % | allocs in step | ns median | ns p99 |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for seq in &seqs {
            let hand = measure::<HandWrittenShaper>(seq, *limits, *range, reps);
            let ruckig = measure::<TiltShaper>(seq, *limits, *range, reps);
            print_row(seq.name, HandWrittenShaper::NAME, &hand);
            print_row(seq.name, TiltShaper::NAME, &ruckig);
            for (e, f) in excess.iter_mut().zip([&hand, &ruckig]) {
                let worst_margin = f.margins[1..].iter().copied().fold(0.0f64, f64::min);
                *e = e.max(-worst_margin / 100.0);
            }
            all[set_index][0].extend_from_slice(&hand.cost_ns);
            all[set_index][1].extend_from_slice(&ruckig.cost_ns);
        }
        println!(
            "\nlargest excess over a velocity, acceleration or jerk limit, relative: {} {:.1e}, {} {:.1e} (rounding; 0: none)",
            HandWrittenShaper::NAME,
            excess[0],
            TiltShaper::NAME,
            excess[1]
        );
    }

    println!("\n### cycle cost over all moving steps, ns (median / p99 / p99.9 / max)\n");
    for (set_index, (set_name, ..)) in sets.iter().enumerate() {
        for (i, name) in [HandWrittenShaper::NAME, TiltShaper::NAME]
            .iter()
            .enumerate()
        {
            let v = &mut all[set_index][i];
            v.sort_unstable();
            println!(
                "{set_name:8} {name:13} {:6} / {:6} / {:6} / {:6}  ({} steps)",
                percentile(v, 0.5),
                percentile(v, 0.99),
                percentile(v, 0.999),
                v.last().copied().unwrap_or(0),
                v.len()
            );
        }
    }

    // The shortest stop, asked every tick while data is stale: the closed
    // form in the shaper against Ruckig's velocity interface to zero.
    let limits = config.shaper_limits();
    let mut stop_otg = Ruckig::<1, IgnoreErrorHandler>::new(None, TICK_S);
    let mut stop_input = InputParameter::<1>::new(None);
    stop_input.control_interface = ControlInterface::Velocity;
    stop_input.max_velocity[0] = limits.velocity_rad_s;
    stop_input.max_acceleration[0] = limits.acceleration_rad_s2;
    stop_input.max_jerk[0] = limits.jerk_rad_s3;
    let mut stop_trajectory = Trajectory::<1>::new(None);
    let mut end = DataArrayOrVec::<f64, 1>::new(None, 0.0);
    let mut cost = [Vec::new(), Vec::new()];
    let mut largest_difference_rad = 0.0f64;
    for _ in 0..reps {
        let mut s = TiltShaper::new(limits, TICK_S);
        s.set_goal(deg(55.0));
        for _ in 0..1000 {
            s.step();
            let t0 = Instant::now();
            let closed_form = black_box(s.stopping_position_rad());
            cost[0].push(t0.elapsed().as_nanos() as u32);
            let t0 = Instant::now();
            stop_input.current_position[0] = s.position_rad();
            stop_input.current_velocity[0] = s.velocity_rad_s();
            stop_input.current_acceleration[0] = s.acceleration_rad_s2();
            let _ = stop_otg.calculate(&stop_input, &mut stop_trajectory);
            stop_trajectory.at_time(
                stop_trajectory.get_duration(),
                &mut Some(&mut end),
                &mut None,
                &mut None,
                &mut None,
                &mut None,
            );
            let by_ruckig = black_box(end[0]);
            cost[1].push(t0.elapsed().as_nanos() as u32);
            largest_difference_rad = largest_difference_rad.max((closed_form - by_ruckig).abs());
        }
    }
    println!("\n### shortest stop from a 0->55 deg move, comfort limits, ns (median / p99)\n");
    for (i, name) in ["closed form", "Ruckig velocity interface"]
        .iter()
        .enumerate()
    {
        cost[i].sort_unstable();
        println!(
            "{name:26} {:6} / {:6}",
            percentile(&cost[i], 0.5),
            percentile(&cost[i], 0.99)
        );
    }
    println!("largest difference between the two: {largest_difference_rad:.1e} rad");
}
