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

mod counting;

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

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
            counting::counted(|| controller.step(inputs, outputs));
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
        assert_eq!(counting::allocations(), 0);
    }

    // The counter does count: an allocation in the window is seen.
    let v: Vec<u8> = counting::counted(|| Vec::with_capacity(16));
    drop(v);
    assert!(counting::allocations() >= 1);
}
