//! Every pour keeps a run folder: the JSON summary `--json` printed, the
//! time series as CSV and the plot; `--no-run-folder` keeps none.

use tests::cell::{instance, pour_sim, summary};

#[test]
fn run_folder_keeps_summary_series_and_plot_works() {
    let root = std::env::temp_dir().join(format!("pour-runs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let root_arg = root.display().to_string();
    let output = pour_sim(
        &instance("run-folder"),
        &[
            "--drink",
            "water",
            "--target",
            "40",
            "--runs-dir",
            &root_arg,
        ],
    );
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    let dir = std::path::PathBuf::from(s["run_dir"].as_str().expect("run_dir in the summary"));
    assert!(dir.starts_with(&root), "{}", dir.display());

    // summary.json is the object on stdout.
    let kept: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json")).expect("summary.json"),
    )
    .expect("summary.json parses");
    assert_eq!(kept, s);

    // The series: one row per status (100 Hz of robot time), in time
    // order, from the pre-pour checks to the end, with the scale's volume
    // at the end as the summary says.
    let csv = std::fs::read_to_string(dir.join("series.csv")).expect("series.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert_eq!(header[0], "time_s");
    assert!(header.contains(&"liquid_pct_vision") && header.contains(&"stage"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let sim_s = s["sim_time_s"].as_f64().expect("sim_time_s");
    assert!(
        rows.len() as f64 >= 0.9 * sim_s * 100.0,
        "{} rows",
        rows.len()
    );
    let times: Vec<f64> = rows.iter().map(|r| r[0].parse().expect("time")).collect();
    assert!(times.windows(2).all(|w| w[1] >= w[0]));
    let stage = header.iter().position(|h| *h == "stage").expect("stage");
    assert_eq!(rows[0][stage], "pre-pour");
    assert!(rows.iter().any(|r| r[stage] == "pouring"));
    let volume = header
        .iter()
        .position(|h| *h == "volume_ml_scale")
        .expect("volume");
    let last_volume: f64 = rows
        .iter()
        .rev()
        .find_map(|r| r[volume].parse().ok())
        .expect("a scale volume");
    let reported = s["volume_ml_scale"].as_f64().expect("volume_ml_scale");
    assert!(
        (last_volume - reported).abs() < 2.0,
        "{last_volume} vs {reported}"
    );

    let plot = image::open(dir.join("levels.png")).expect("levels.png is an image");
    assert_eq!((plot.width(), plot.height()), (1200, 700));
    let _ = std::fs::remove_dir_all(&root);
}

/// `launch::run_folder::RUNS_DIR_ENV` (nothing depends on `launch`).
const RUNS_DIR_ENV: &str = "POUR_RUNS_DIR";

#[test]
fn no_run_folder_keeps_none_works() {
    let root = std::env::temp_dir().join(format!("pour-no-runs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let output = std::process::Command::new(tests::cell::bin("pour"))
        .args(["sim", "--drink", "water", "--target", "30", "--json"])
        .args(["--no-run-folder", "--instance", &instance("no-run-folder")])
        .env(RUNS_DIR_ENV, &root)
        .output()
        .expect("running pour");
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    assert!(s["run_dir"].is_null(), "{s}");
    assert!(!root.exists(), "a folder was made at {}", root.display());
}
