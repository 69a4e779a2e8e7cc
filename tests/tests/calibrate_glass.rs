//! `pour calibrate-glass`: a glass measured through the cell, its use by
//! `pour sim` for another pour into the same glass, its refusal of another
//! glass, typed readings, and bad input.

use std::path::PathBuf;
use std::process::{Command, Output};
use tests::cell::{bin, fresh_temp_dir, instance, pour_sim, pour_typed, summary};

fn temp_dir(test: &str) -> PathBuf {
    fresh_temp_dir(&format!("glass-{test}"))
}

fn calibrate_glass(instance: &str, args: &[&str], stdin: &str) -> Output {
    pour_typed("calibrate-glass", instance, args, stdin)
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no number {key} in {v}"))
}

#[test]
fn calibrate_glass_measures_and_pour_sim_uses_it_works() {
    let dir = temp_dir("sim");
    let file = dir.join("glass-cup.toml");
    let file_arg = file.display().to_string();
    // Tuning seed 13 draws a cup that holds about 7 % less than the
    // catalogue's: the catalogue's curve is some 15 ml off at 70 %.
    let world = ["--seed", "13", "--perturb", "13"];
    let mut args = vec!["--targets", "40", "--readings", "2", "--out", &file_arg];
    args.extend(world);
    let out = calibrate_glass(&instance("glass"), &args, "");
    let r = summary(&out);
    assert_eq!(r["outcome"], "done", "{r}");
    assert_eq!(out.status.code(), Some(0));
    let g = &r["glass"];
    assert_eq!(g["sim_glass"], 13);
    assert_eq!(g["points"].as_array().map(Vec::len), Some(1), "{g}");
    assert_eq!(
        r["steps"][0]["readings_ml"].as_array().map(Vec::len),
        Some(2)
    );
    assert!(file.is_file());

    // Another drink to another level, into the same glass.
    let mut args = vec![
        "--drink",
        "coke",
        "--target",
        "70",
        "--no-run-folder",
        "--glass",
        &file_arg,
    ];
    args.extend(world);
    let s = summary(&pour_sim(&instance("glass-use"), &args));
    assert_eq!(s["outcome"], "done", "{s}");
    assert_eq!(s["glass_file"], file_arg.as_str());
    let scale = number(&s, "volume_ml_scale");
    let measured = number(&s, "predicted_volume_ml_vision_glass");
    let catalogue = number(&s, "predicted_volume_ml_vision");
    assert!(
        (measured - scale).abs() < 4.0 && (catalogue - scale).abs() > 8.0,
        "measured glass {measured} ml, catalogue {catalogue} ml, scale {scale} ml"
    );

    // Words: "200 ml" is this glass's 200 ml (the catalogue's curve
    // would put the level some 14 ml short).
    let out = Command::new(bin("pour"))
        .arg("200 ml of water")
        .args(world)
        .args(["--glass", &file_arg, "--no-run-folder", "--json"])
        .args(["--instance", &instance("glass-words")])
        .output()
        .expect("running pour");
    let s = summary(&out);
    assert_eq!(s["outcome"], "done", "{s}");
    let scale = number(&s, "volume_ml_scale");
    assert!(
        (scale - 200.0).abs() < 5.0,
        "200 ml asked, {scale} ml poured: {s}"
    );

    // Another seed's world is another glass: not used, and said.
    let out = pour_sim(
        &instance("glass-other"),
        &[
            "--target",
            "30",
            "--seed",
            "14",
            "--perturb",
            "14",
            "--no-run-folder",
            "--glass",
            &file_arg,
        ],
    );
    let s = summary(&out);
    assert_eq!(s["outcome"], "done", "{s}");
    assert!(s["predicted_volume_ml_vision_glass"].is_null(), "{s}");
    assert!(s["glass_file"].is_null(), "{s}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--perturb 13"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_glass_typed_readings_works() {
    let dir = temp_dir("typed");
    let file = dir.join("glass-cup.toml");
    let file_arg = file.display().to_string();
    // One mistyped line asked again, then one reading in ml.
    let out = calibrate_glass(
        &instance("glass-typed"),
        &[
            "--targets",
            "30",
            "--readings",
            "1",
            "--typed",
            "--out",
            &file_arg,
        ],
        "a lot\n104 ml\n",
    );
    let r = summary(&out);
    assert_eq!(r["outcome"], "done", "{r}");
    let p = &r["glass"]["points"][0];
    assert_eq!(p["readings_ml"], serde_json::json!([104.0]));
    let factor = number(&r["glass"], "volume_factor");
    assert!(
        (factor * number(p, "nominal_ml") - 104.0).abs() < 1e-6,
        "{r}"
    );
    assert!(r["glass"]["source"]
        .as_str()
        .is_some_and(|s| s.contains("typed")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_glass_refuses_bad_levels_fails() {
    let dir = temp_dir("refused");
    let file = dir.join("glass-cup.toml");
    let file_arg = file.display().to_string();
    for targets in ["95", "5,40", "nan"] {
        let out = calibrate_glass(
            &instance("glass-refused"),
            &["--targets", targets, "--out", &file_arg],
            "",
        );
        assert_eq!(out.status.code(), Some(2), "--targets {targets}");
        let r = summary(&out);
        assert_eq!(r["outcome"], "invalid_request", "{r}");
        assert!(r["steps"].as_array().is_some_and(Vec::is_empty), "{r}");
    }
    assert!(!file.exists());
}
