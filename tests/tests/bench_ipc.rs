//! `pour bench ipc --json` runs its two processes to the end and reports
//! every figure, finite and in order. No timing thresholds: figures belong
//! to BENCHMARKS.md, not to tests.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tests::cell::bin;

/// The run takes a few seconds; past this it hangs.
const WATCHDOG: Duration = Duration::from_secs(120);

/// Name prefixes of the paths, each with `_min_us` .. `_max_us`.
const PATHS: [&str; 6] = [
    "iceoryx2",
    "uds",
    "iceoryx2_poll",
    "uds_poll",
    "frame_iceoryx2",
    "frame_uds",
];

#[test]
fn bench_ipc_json_figures_works() {
    let mut child = Command::new(bin("pour"))
        .args(["bench", "ipc", "--samples", "300", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting pour");
    let started = Instant::now();
    while child.try_wait().expect("waiting for pour").is_none() {
        if started.elapsed() > WATCHDOG {
            let _ = child.kill();
            panic!("pour bench ipc ran past {} s", WATCHDOG.as_secs());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = child.wait_with_output().expect("reading pour's output");
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "pour bench ipc failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let figures: serde_json::Value = serde_json::from_str(text.trim()).expect("one JSON object");
    let number = |key: &str| {
        let value = figures[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing or not a number in {text}"));
        assert!(value.is_finite(), "{key} = {value}");
        value
    };
    assert_eq!(number("samples"), 300.0);
    assert!(number("rate_hz") > 0.0);
    assert!(number("frame_rate_hz") > 0.0);
    assert_eq!(number("frame_bytes"), 921_600.0);
    for path in PATHS {
        let [min, p50, p99, p999, max] =
            ["min", "p50", "p99", "p999", "max"].map(|q| number(&format!("{path}_{q}_us")));
        assert!(
            0.0 < min && min <= p50 && p50 <= p99 && p99 <= p999 && p999 <= max,
            "{path}: {min} {p50} {p99} {p999} {max}"
        );
    }
}
