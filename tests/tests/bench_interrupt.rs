//! A signal stops a whole population of runs, not only the pour it lands
//! in: `pour bench pours` used to bring that can upright, count the run as
//! `aborted` and go on with the next seed.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tests::cell::{bin, children_of};

#[test]
fn sigint_stops_the_bench_works() {
    let bench = Command::new(bin("pour"))
        .args([
            "bench",
            "pours",
            "--drinks",
            "water",
            "--targets",
            "80",
            "--seeds",
            "1-5",
            "--each",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pour bench pours");
    // The first pour's cell up (pour-sim, perception, rt-control), and
    // pouring a little while.
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(20) && children_of(bench.id()).len() < 3 {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(children_of(bench.id()).len(), 3, "the cell did not start");
    std::thread::sleep(Duration::from_millis(700));
    // SAFETY: kill(2) with the pid of a child we spawned; no memory effects.
    unsafe {
        libc::kill(bench.id() as libc::pid_t, libc::SIGINT);
    }
    let output = bench.wait_with_output().expect("waiting for the bench");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let runs: Vec<serde_json::Value> = stdout
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("a JSON summary"))
        .collect();
    // The signal lands in the first pour, or (on a slow machine) in a
    // later one: the bench stops there either way, before its fifth.
    assert!(runs.len() < 5, "{stdout}");
    // A signal during a cell's start-up ends the bench with no summary.
    if let Some(last) = runs.last() {
        assert_eq!(last["interrupted"], true, "{last}");
        assert_eq!(last["outcome"], "aborted", "{last}");
        assert_eq!(last["upright"], true, "{last}");
    }
    // No table: it would count the aborted run as a failure.
    assert!(!stdout.contains("| drink |"), "{stdout}");
}
