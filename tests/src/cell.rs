//! Running the real `pour` binary (four processes) from tests.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

/// Directory of the workspace's binaries for the profile the tests run in
/// (`target/<profile>/`: the parent of a test's `deps/`, or where a
/// binary of this crate runs from).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().expect("executable directory");
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.parent().expect("profile directory").to_path_buf()
    } else {
        dir.to_path_buf()
    }
}

/// The direct children of process `pid` (from /proc).
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for entry in entries.flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // The parent pid is the second field after the ")" of the name.
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().nth(1));
        if ppid.and_then(|p| p.parse::<u32>().ok()) == Some(pid) {
            found.push(child);
        }
    }
    found
}

/// The child of `pid` running the program `name` (its executable, not its
/// arguments: the instance name may say perception too).
pub fn child_named(pid: u32, name: &str) -> Option<u32> {
    children_of(pid).into_iter().find(|child| {
        std::fs::read_to_string(format!("/proc/{child}/cmdline")).is_ok_and(|c| {
            c.split('\0')
                .next()
                .is_some_and(|exe| exe.rsplit('/').next() == Some(name))
        })
    })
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

/// Runs `pour SUBCOMMAND ARGS --json --no-run-folder --instance INSTANCE`
/// with `stdin` typed in (a calibration's readings) and returns the output.
pub fn pour_typed(subcommand: &str, instance: &str, args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(bin("pour"))
        .arg(subcommand)
        .args(args)
        .args(["--json", "--no-run-folder", "--instance", instance])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("running pour {subcommand}: {e}"));
    if let Some(mut input) = child.stdin.take() {
        input
            .write_all(stdin.as_bytes())
            .expect("typing the readings");
    }
    child
        .wait_with_output()
        .unwrap_or_else(|e| panic!("pour {subcommand}'s output: {e}"))
}

/// An empty folder of this test process's own, `pour-NAME-PID`.
pub fn fresh_temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pour-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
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
