//! `Controller::step` never allocates: a counting global allocator runs a
//! whole pour (60 s of 1 ms ticks: pre-pour, initial pour, PID, foam hold,
//! return, and the idle after it) and counts allocations made inside `step`
//! on this thread, with the controller acting on the level estimator (its
//! history, re-propagation at every frame and learned gain) and on the
//! least-squares fit. The plant around it may allocate freely.

mod common;

use common::*;
use rt_control::LevelSource;
use shared_types::{Outcome, Stage};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS_IN_STEP: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // const-initialised and without a destructor: safe to read inside the
    // allocator, it never allocates itself.
    static IN_STEP: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if IN_STEP.with(Cell::get) {
        ALLOCATIONS_IN_STEP.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count();
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn pour_counting(level_source: LevelSource) -> (u64, Run) {
    let mut steps = 0u64;
    let run = run_with(
        &Scenario {
            foam_gain_s: 4.0,
            duration_ns: 60_000 * MS,
            // Holds for foam at the target, so that every pouring stage runs.
            config: rt_control::ControllerConfig {
                foam_headroom: 0.0,
                level_source,
                ..rt_control::ControllerConfig::default()
            },
            ..Scenario::default()
        },
        |controller, inputs, outputs| {
            IN_STEP.with(|f| f.set(true));
            controller.step(inputs, outputs);
            IN_STEP.with(|f| f.set(false));
            steps += 1;
        },
    );
    (steps, run)
}

#[test]
fn step_never_allocates_works() {
    for level_source in [LevelSource::Estimator, LevelSource::Fit] {
        let (steps, run) = pour_counting(level_source);
        assert_eq!(steps, 60_001);
        assert_eq!(run.outcome(), Outcome::Done, "{level_source:?}");
        assert!(run.stages().contains(&Stage::HoldForFoam));
        // The estimator ran through the pour, whichever source acted.
        let estimator = run.controller.level_estimator();
        assert!(estimator.now().is_some_and(|l| l.samples > 1000));
        assert_eq!(ALLOCATIONS_IN_STEP.load(Ordering::Relaxed), 0);
    }

    // The counter does count: an allocation in the window is seen.
    IN_STEP.with(|f| f.set(true));
    let v: Vec<u8> = Vec::with_capacity(16);
    IN_STEP.with(|f| f.set(false));
    drop(v);
    assert!(ALLOCATIONS_IN_STEP.load(Ordering::Relaxed) >= 1);
}
