//! Running the real `pour` binary (four processes) from tests.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Directory of the workspace's binaries for the profile the tests run in
/// (`target/<profile>/`, the parent of the test's `deps/`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("deps directory");
    deps.parent().expect("profile directory").to_path_buf()
}

/// Path of the workspace binary `name`; panics with a hint when missing.
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.is_file(),
        "{} is missing: run `cargo test --workspace` (builds it)",
        path.display()
    );
    path
}

/// A per-test instance name, so that tests can run in parallel.
pub fn instance(test: &str) -> String {
    format!("t{}-{test}", std::process::id())
}

/// Runs `pour sim ARGS --json --instance INSTANCE` and returns the output.
pub fn pour_sim(instance: &str, args: &[&str]) -> Output {
    Command::new(bin("pour"))
        .arg("sim")
        .args(args)
        .args(["--json", "--instance", instance])
        .output()
        .expect("running pour")
}

/// The JSON summary on stdout.
pub fn summary(output: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "no JSON summary ({e}); stdout: {text}; stderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    })
}
