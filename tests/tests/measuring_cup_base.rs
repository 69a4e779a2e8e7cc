//! Perception finds a measuring cup: its base behind its graduations, and
//! its rim where camera 2 sees the walls start above it.
//!
//! Tuning seed 15 turns the measuring cup so that its graduation marks face
//! cameras 1-3 and cross the centre column where the base's ring does,
//! darker than the ring seen through the glass. The base was taken at two
//! marks, every level read 5-50 points low, and a pour to 60 % of water on
//! camera 1 ended at 71 % by the scale.

use tests::render_truth::{run_case, Case};

#[test]
fn measuring_cup_base_behind_its_graduations_works() {
    for camera in ["1", "2", "3"] {
        let case = Case {
            drink: "water".into(),
            container: "measuring-cup".into(),
            camera: camera.into(),
            seed: 15,
            old_world: false,
        };
        let e = run_case(&case, None).expect("the case renders");
        assert_eq!(e.invalid, 0, "camera {camera}: {:?}", e.failures);
        assert!(!e.liquid_reads.is_empty(), "camera {camera}: no level read");
        let worst = e.liquid_pct().into_iter().fold(0.0, f64::max);
        assert!(
            worst < 2.0,
            "camera {camera}: worst level {worst:.2} % off: {:?}",
            e.failures
        );
    }
}

/// Camera 2 sees the measuring cup's wall lines start above the rim's
/// widest (tuning seeds 10 and 20): the rim's front crossing lay a row
/// under the search window, no container was found, and every pour ended
/// `no_container`.
#[test]
fn measuring_cup_rim_under_the_walls_tops_works() {
    for seed in [10, 20] {
        let case = Case {
            drink: "water".into(),
            container: "measuring-cup".into(),
            camera: "2".into(),
            seed,
            old_world: false,
        };
        let e = run_case(&case, None).expect("the case renders");
        assert_eq!(e.invalid, 0, "seed {seed}: {:?}", e.failures);
        let worst = e.liquid_pct().into_iter().fold(0.0, f64::max);
        assert!(
            worst < 3.0,
            "seed {seed}: worst level {worst:.2} % off: {:?}",
            e.failures
        );
    }
}
