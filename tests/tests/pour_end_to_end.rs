//! Whole pours through all four processes (pour, pour-sim, perception,
//! rt-control) and real iceoryx2 shared memory, in lockstep time.

use tests::cell::{instance, pour_sim, summary};

/// One pour at a time: lockstep waits have wall-clock time-outs (a peer
/// that never answers), and seven cells on two cores could reach them.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn pour_works(drink: &str, target: u32) {
    pour_in_works(drink, "cup", target, 0);
}

/// A pour into `container`, under perturbation seed `perturb` (0: nominal).
fn pour_in_works(drink: &str, container: &str, target: u32, perturb: u32) {
    pour_seen_works(drink, container, target, ("3", perturb), "1");
}

/// A pour seen by camera placement `camera`, under simulation seed
/// `seed.0` and perturbation seed `seed.1`.
fn pour_seen_works(drink: &str, container: &str, target: u32, seed: (&str, u32), camera: &str) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let name = instance(&format!("{drink}-{container}-{target}-{camera}"));
    let output = pour_sim(
        &name,
        &[
            "--drink",
            drink,
            "--container",
            container,
            "--target",
            &target.to_string(),
            "--seed",
            seed.0,
            "--perturb",
            &seed.1.to_string(),
            "--camera",
            camera,
        ],
    );
    let s = summary(&output);
    let f = |k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {s}"))
    };
    assert_eq!(s["outcome"], "done", "{s}");
    assert_eq!(s["camera"], camera, "{s}");
    // Present, and null: the pour reached its target by vision.
    assert!(
        s.get("short_of_target_pct").is_some_and(|v| v.is_null()),
        "{s}"
    );
    assert!(output.status.success(), "exit {:?}: {s}", output.status);
    let error = (f("final_level_pct_scale") - f64::from(target)).abs();
    assert!(
        error <= 2.0,
        "scale level {} for target {target}: {s}",
        f("final_level_pct_scale")
    );
    assert_eq!(f("spill_ml"), 0.0, "spill: {s}");
    assert_eq!(s["upright"], true, "can not upright: {s}");
}

#[test]
fn pour_water_40_works() {
    pour_works("water", 40);
}

#[test]
fn pour_water_60_works() {
    pour_works("water", 60);
}

#[test]
fn pour_water_80_works() {
    pour_works("water", 80);
}

#[test]
fn pour_coke_40_works() {
    pour_works("coke", 40);
}

#[test]
fn pour_coke_60_works() {
    pour_works("coke", 60);
}

#[test]
fn pour_coke_80_works() {
    pour_works("coke", 80);
}

/// The bowl: a shallow level, read from above (the profile from the
/// silhouette), under a thin head the controller waits out.
#[test]
fn pour_coke_bowl_35_works() {
    pour_in_works("coke", "bowl", 35, 2);
}

/// The bowl seen from above by camera 2 (tuning seed 10): found through
/// its curved walls' sweep across the columns (it ended `no_container`
/// before 2026-12-24).
#[test]
fn pour_coke_bowl_camera_2_works() {
    pour_seen_works("coke", "bowl", 30, ("10", 10), "2");
}

/// Camera 3, tuning seed 134: the arm's soft shadow crosses the table
/// behind the glass while the first head forms at the base. Its faint
/// change started the contents 15-20 % above the head, rt-control refused
/// every such read, and the pour (and its second look) ended
/// `perception_timeout` at 17 %.
#[test]
fn pour_coke_camera_3_in_the_arms_soft_shadow_works() {
    pour_seen_works("coke", "cup", 40, ("134", 134), "3");
}

/// Beer: the pour ends on the settled level (liquid plus the head's
/// liquid), which the scale weighs.
#[test]
fn pour_beer_40_works() {
    pour_in_works("beer", "cup", 40, 2);
}

#[test]
fn pour_same_seed_same_summary_works() {
    let run = |n: &str| {
        let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let mut s = summary(&pour_sim(
            &instance(n),
            &["--drink", "coke", "--target", "50", "--seed", "7"],
        ));
        let map = s.as_object_mut().expect("object");
        // Figures of the host's clock (how fast this machine ran the
        // cycle), not of the simulated world, and the run folder (named
        // by the wall clock): they differ run to run.
        map.retain(|field, _| {
            field != "wall_time_s"
                && field != "run_dir"
                && !field.starts_with("cycle_compute_")
                && !field.starts_with("tick_period_")
        });
        s
    };
    let (a, b) = (run("det-a"), run("det-b"));
    for world_field in [
        "final_level_pct_vision",
        "volume_ml_scale",
        "pour_time_s",
        "estimate_age_max_ms",
    ] {
        assert!(
            a.get(world_field).is_some(),
            "{world_field} missing from {a}"
        );
    }
    assert_eq!(a, b);
}
