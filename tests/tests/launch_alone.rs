//! `pour` stands on its own, as it must on a robot: the launcher is built
//! without the simulator (nor perception or rt-control) in its dependency
//! tree, and a pour through the four processes still ends `done`.

use std::process::Command;
use tests::cell::{instance, pour_sim, summary};

/// The launcher's normal (non-dev) dependencies, one crate name a line.
fn launch_dependencies() -> Vec<String> {
    let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace above tests/");
    let output = Command::new(env!("CARGO"))
        .args([
            "tree",
            "-p",
            "launch",
            "-e",
            "normal,build",
            "--prefix",
            "none",
            "--offline",
        ])
        .current_dir(workspace)
        .output()
        .expect("running cargo tree");
    assert!(
        output.status.success(),
        "cargo tree: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|line| line.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn launch_without_sim_pours_works() {
    let deps = launch_dependencies();
    assert!(deps.iter().any(|d| d == "shared-types"), "{deps:?}");
    for other in ["sim", "perception", "rt-control"] {
        assert!(
            !deps.iter().any(|d| d == other),
            "launch depends on {other}: {deps:?}"
        );
    }
    let output = pour_sim(
        &instance("alone"),
        &["--drink", "water", "--target", "50", "--seed", "4"],
    );
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    assert!(output.status.success());
}
