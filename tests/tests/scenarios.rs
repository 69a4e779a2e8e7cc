//! Scenarios through the four processes: the pre-pour checks ask for a
//! glass and the pour goes on once one is there; a container taken away
//! mid-pour stops the pour with the can upright.

use tests::cell::{instance, pour_sim, summary};

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run(scenario: &str) -> (serde_json::Value, String, bool) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let output = pour_sim(
        &instance(scenario),
        &["--scenario", scenario, "--target", "50", "--drink", "coke"],
    );
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    (summary(&output), stderr, output.status.success())
}

/// The pre-pour check refuses the scene with one of `prompts`, the scene
/// is put right, and the pour then ends normally at its target.
fn pours_after_a_prompt(scenario: &str, prompts: &[&str]) {
    let (s, stderr, ok) = run(scenario);
    assert!(prompts.iter().any(|p| stderr.contains(p)), "{stderr}");
    assert_eq!(s["outcome"], "done", "{s}");
    assert!(ok);
    assert!(
        (s["final_level_pct_scale"].as_f64().unwrap() - 50.0).abs() <= 2.0,
        "{s}"
    );
}

#[test]
fn scenario_no_cup_then_cup_works() {
    pours_after_a_prompt("no-cup-then-cup", &["no container in view"]);
}

#[test]
fn scenario_mug_then_glass_works() {
    // The mug is seen, and refused as opaque.
    pours_after_a_prompt("mug-then-glass", &["not transparent"]);
}

#[test]
fn scenario_cup_removed_fails_safely() {
    let (s, _, ok) = run("cup-removed");
    assert_eq!(s["outcome"], "container_lost", "{s}");
    assert!(!ok, "a lost container is not a normal finish");
    assert_eq!(s["upright"], true, "{s}");
}
