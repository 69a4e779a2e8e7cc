//! Bad input gives one clear line and a non-zero exit; a cell killed with
//! SIGKILL leaves nothing that blocks the next start.

use std::process::Command;
use std::time::{Duration, Instant};
use tests::cell::{bin, children_of, instance, pour_sim, summary};

fn stderr_of(args: &[&str]) -> (i32, String) {
    let output = Command::new(bin("pour"))
        .arg("sim")
        .args(args)
        .output()
        .expect("running pour");
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stderr).trim().to_string(),
    )
}

#[test]
fn unknown_drink_fails() {
    let (code, err) = stderr_of(&["--drink", "lemonade", "--instance", &instance("bad-drink")]);
    assert_ne!(code, 0);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("lemonade") && err.contains("coke"), "{err}");
}

/// `--json` keeps its one object when no pour could run: the outcome and
/// the operator's line in it, exit status 2.
#[test]
fn unknown_drink_json_object_fails() {
    let output = pour_sim(&instance("bad-drink-json"), &["--drink", "lemonade"]);
    assert_eq!(output.status.code(), Some(2));
    let s = summary(&output);
    assert_eq!(s["outcome"], "invalid_request", "{s}");
    assert_eq!(s["drink"], "lemonade", "{s}");
    assert_eq!(s["camera"], "1", "{s}");
    let err = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        s["error"].as_str(),
        err.trim().strip_prefix("pour: "),
        "{s} {err}"
    );
}

/// A controller configuration that is missing or has a key out of range
/// is refused before anything starts, in one line that names the file or
/// the key, and `--json` says `invalid_request`.
#[test]
fn bad_controller_config_fails() {
    let dir = std::env::temp_dir().join(format!("pour-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "foam_hold_max_ms = 10\n").expect("write the config");
    let missing = dir.join("missing.toml");
    for (path, names) in [(&bad, "foam_hold_max_ms"), (&missing, "missing.toml")] {
        let path = path.display().to_string();
        let output = pour_sim(&instance("bad-config"), &["--controller-config", &path]);
        assert_eq!(output.status.code(), Some(2), "{path}");
        let s = summary(&output);
        assert_eq!(s["outcome"], "invalid_request", "{s}");
        let err = String::from_utf8_lossy(&output.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(names), "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn target_out_of_range_fails() {
    for target in ["150", "-5", "0"] {
        let arg = format!("--target={target}");
        let (code, err) = stderr_of(&[&arg, "--instance", &instance("bad-target")]);
        assert_ne!(code, 0, "{target}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("0-100"), "{err}");
    }
}

#[test]
fn missing_sibling_binary_fails() {
    let dir = std::env::temp_dir().join(format!("pour-alone-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let alone = dir.join("pour");
    std::fs::copy(bin("pour"), &alone).expect("copy pour");
    let output = Command::new(&alone)
        .args(["sim", "--instance", &instance("alone")])
        .output()
        .expect("running pour");
    let err = String::from_utf8_lossy(&output.stderr).trim().to_string();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!output.status.success());
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("cannot find 'pour-sim'"), "{err}");
}

#[test]
fn services_left_by_sigkill_recover_works() {
    let name = instance("killed");
    let mut first = Command::new(bin("pour"))
        .args([
            "sim",
            "--drink",
            "coke",
            "--target",
            "60",
            "--json",
            "--instance",
            &name,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("first pour");
    // Let the cell come up and start pouring, then kill all four at once.
    let started = Instant::now();
    let mut children = Vec::new();
    while started.elapsed() < Duration::from_secs(20) && children.len() < 3 {
        std::thread::sleep(Duration::from_millis(50));
        children = children_of(first.id());
    }
    assert_eq!(children.len(), 3, "the cell did not start");
    std::thread::sleep(Duration::from_millis(700));
    for pid in children.iter().copied().chain([first.id()]) {
        // SAFETY: kill(2) with a pid we just read; no memory effects.
        unsafe {
            libc::kill(pid as libc::pid_t, libc::SIGKILL);
        }
    }
    let _ = first.wait();
    std::thread::sleep(Duration::from_millis(200));
    let output = pour_sim(&name, &["--drink", "water", "--target", "40"]);
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
}

#[test]
fn perception_killed_mid_pour_fails_safely() {
    let name = instance("perception-dies");
    let first = Command::new(bin("pour"))
        .args([
            "sim",
            "--drink",
            "coke",
            "--target",
            "80",
            "--json",
            "--instance",
            &name,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("pour");
    // The launcher refuses to start beside another node of its instance:
    // the cell first (pour-sim is started last), then mid-pour by the
    // controller's own status, not after a guessed wall time (on a loaded
    // machine the cell may not have reported yet).
    let started = Instant::now();
    let mut children = Vec::new();
    while started.elapsed() < Duration::from_secs(20) && children.len() < 3 {
        std::thread::sleep(Duration::from_millis(50));
        children = children_of(first.id());
    }
    if let Err(e) = tests::faults::wait_mid_pour(&name, Duration::from_secs(60)) {
        panic!("{e}");
    }
    let perception = children.iter().copied().find(|pid| {
        // The program, not its arguments (the instance name says perception too).
        std::fs::read_to_string(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
            c.split('\0')
                .next()
                .is_some_and(|exe| exe.ends_with("/perception"))
        })
    });
    let perception = perception.expect("perception is running");
    // SAFETY: kill(2) with a pid we just read; no memory effects.
    unsafe {
        libc::kill(perception as libc::pid_t, libc::SIGKILL);
    }
    let output = first.wait_with_output().expect("pour ends");
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(err.contains("perception died (signal 9)"), "{err}");
    assert!(err.contains("the can upright"), "{err}");
}
