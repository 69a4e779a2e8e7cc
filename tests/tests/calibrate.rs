//! `pour calibrate`: the paper's volume calibration through the cell, its
//! typed readings, its refusals, and its use by `pour sim`.

use std::path::PathBuf;
use std::process::Output;
use tests::cell::{fresh_temp_dir, instance, pour_sim, pour_typed, summary};

fn temp_dir(test: &str) -> PathBuf {
    fresh_temp_dir(&format!("calibrate-{test}"))
}

/// A fresh folder for `test` and the calibration file `name` in it, with
/// that file's path as an argument.
fn calibration_out(test: &str, name: &str) -> (PathBuf, PathBuf, String) {
    let dir = temp_dir(test);
    let file = dir.join(name);
    let file_arg = file.display().to_string();
    (dir, file, file_arg)
}

fn calibrate(instance: &str, args: &[&str], stdin: &str) -> Output {
    pour_typed("calibrate", instance, args, stdin)
}

#[test]
fn calibrate_fits_saves_and_pour_sim_uses_it_works() {
    let (dir, file, file_arg) = calibration_out("sim", "coke.toml");
    let out = calibrate(
        &instance("calibrate"),
        &[
            "--drink",
            "coke",
            "--angles-deg",
            "50,65,80,100",
            "--out",
            &file_arg,
        ],
        "",
    );
    let r = summary(&out);
    assert_eq!(r["outcome"], "done", "{r}");
    assert_eq!(out.status.code(), Some(0));
    let steps = r["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), 4);
    let mut last_ml = 0.0;
    for s in steps {
        assert_eq!(s["outcome"], "done", "{s}");
        let readings: Vec<f64> = s["readings_ml"]
            .as_array()
            .expect("readings")
            .iter()
            .map(|v| v.as_f64().expect("a reading"))
            .collect();
        assert_eq!(readings.len(), 3, "{s}");
        // A larger tilt leaves less in the can: more in the bowl.
        assert!(readings[0] > last_ml + 10.0, "{s}");
        last_ml = readings[0];
        assert_eq!(s["spill_ml"], 0.0, "{s}");
    }
    // Most of a 355 ml can at 100 degrees.
    assert!((300.0..=356.0).contains(&last_ml), "{last_ml}");
    let c = &r["calibration"];
    assert_eq!(c["angle_range_deg"], serde_json::json!([50.0, 100.0]));
    // Four tilts, four coefficients: the cubic goes through the means.
    assert!(
        c["max_residual_ml"].as_f64().expect("residual") < 1e-6,
        "{c}"
    );
    assert!(file.is_file());

    let pour = pour_sim(
        &instance("calibrate-use"),
        &[
            "--drink",
            "coke",
            "--target",
            "60",
            "--no-run-folder",
            "--calibration",
            &file_arg,
        ],
    );
    let s = summary(&pour);
    assert_eq!(s["outcome"], "done", "{s}");
    assert_eq!(s["calibration_file"], file_arg.as_str());
    let calibrated = s["predicted_volume_ml_calibrated"]
        .as_f64()
        .expect("a calibrated prediction");
    let scale = s["volume_ml_scale"].as_f64().expect("scale");
    // A held tilt delivers at least what a pour that came back from it
    // did (the calibration is the drained can's).
    assert!(calibrated > scale - 5.0, "{calibrated} vs {scale}");
    assert!(calibrated < 356.0, "{calibrated}");
    // The can model's outflow with the calibration's equilibrium in place
    // of the cylinder's follows the dynamic pour, much closer than the
    // cylinder's outflow does.
    let flow = s["predicted_volume_ml_flow"].as_f64().expect("flow");
    let calibrated_flow = s["predicted_volume_ml_calibrated_flow"]
        .as_f64()
        .expect("a calibrated flow prediction");
    assert!(
        (calibrated_flow - scale).abs() < 10.0
            && (calibrated_flow - scale).abs() < 0.5 * (flow - scale).abs(),
        "calibrated flow {calibrated_flow}, flow {flow}, scale {scale}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_typed_readings_works() {
    let (dir, _, file_arg) = calibration_out("typed", "water.toml");
    // Grams of water (density 0.998), one mistyped line asked again, and
    // one in ml.
    let typed = "60\n61 g\n60.5\n150\noops\n151\n150.5\n250\n250\n250\n330 ml\n331\n330\n";
    let out = calibrate(
        &instance("calibrate-typed"),
        &[
            "--drink",
            "water",
            "--angles-deg",
            "50,65,80,100",
            "--typed",
            "--out",
            &file_arg,
        ],
        typed,
    );
    let r = summary(&out);
    assert_eq!(r["outcome"], "done", "{r}");
    let first = &r["steps"][0]["readings_ml"];
    assert!(
        (first[0].as_f64().expect("typed") - 60.0 / 0.998).abs() < 1e-9,
        "{first}"
    );
    assert_eq!(r["steps"][3]["readings_ml"][0], 330.0);
    assert!(r["calibration"]["source"]
        .as_str()
        .expect("source")
        .contains("typed"));
    // The input ending before the last reading stops the protocol, saving
    // nothing.
    let short = calibrate(
        &instance("calibrate-short"),
        &[
            "--drink",
            "water",
            "--angles-deg",
            "50,65,80,100",
            "--typed",
            "--out",
            &file_arg,
        ],
        "60\n61\n",
    );
    let r = summary(&short);
    assert_eq!(r["outcome"], "step_failed", "{r}");
    assert_eq!(short.status.code(), Some(1));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn calibrate_refuses_what_it_cannot_fit_or_hold_works() {
    let (dir, file, file_arg) = calibration_out("refused", "coke.toml");
    let three = calibrate(
        &instance("calibrate-three"),
        &["--angles-deg", "50,60,70", "--out", &file_arg],
        "",
    );
    let r = summary(&three);
    assert_eq!(r["outcome"], "invalid_request", "{r}");
    assert_eq!(three.status.code(), Some(2));
    // The cup cannot take a whole can below the controller's capacity
    // limit: the step at 100 degrees stops there, and says what to do.
    let cup = calibrate(
        &instance("calibrate-cup"),
        &[
            "--container",
            "cup",
            "--angles-deg",
            "100,50,60,70",
            "--out",
            &file_arg,
        ],
        "",
    );
    let r = summary(&cup);
    assert_eq!(r["outcome"], "step_failed", "{r}");
    assert_eq!(r["steps"][0]["outcome"], "container_full", "{r}");
    assert!(r["error"]
        .as_str()
        .expect("error")
        .contains("--container bowl"));
    assert_eq!(r["steps"][0]["spill_ml"], 0.0, "{r}");
    assert!(!file.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// MTN DEW's head low in the bowl: at 70 degrees its liquid's front and
/// the head's end both lie below the base's front in the image, and were
/// read as the bottom for a few frames in a row; rt-control refused them
/// as a drop and the step ended `perception_timeout` at its deadline
/// (session 14). Now the head is read at its top there.
#[test]
fn calibrate_mtn_dew_into_the_bowl_works() {
    let (dir, file, file_arg) = calibration_out("mtn-dew", "mtn-dew.toml");
    let out = calibrate(
        &instance("calibrate-mtn-dew"),
        &[
            "--drink",
            "mtn-dew",
            "--angles-deg",
            "70,75,80,85",
            "--out",
            &file_arg,
        ],
        "",
    );
    let r = summary(&out);
    assert_eq!(r["outcome"], "done", "{r}");
    for s in r["steps"].as_array().expect("steps") {
        assert_eq!(s["outcome"], "done", "{s}");
    }
    assert!(file.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
