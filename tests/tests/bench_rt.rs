//! `pour bench rt` runs rt-control against this machine's clock and prints
//! every figure it promises, as one JSON object. No timing thresholds here:
//! the figures belong to BENCHMARKS.md, the machine is shared.

use std::process::Command;
use tests::cell::bin;

#[test]
fn bench_rt_prints_every_figure_works() {
    let output = Command::new(bin("pour"))
        .args(["bench", "rt", "--seconds", "2", "--json"])
        .output()
        .expect("running pour bench rt");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = String::from_utf8_lossy(&output.stdout);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("one JSON object");
    let number = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing or not a number in {v}"))
    };
    for k in ["cycle_compute", "wakeup_jitter", "round_trip"] {
        let p50 = number(&format!("{k}_p50_us"));
        let p99 = number(&format!("{k}_p99_us"));
        assert!(p50 > 0.0 && p50 <= p99, "{k}: {v}");
    }
    assert!(number("wakeup_jitter_p99_us") <= number("wakeup_jitter_p999_us"));
    assert!(number("cycle_compute_max_us") >= number("cycle_compute_p99_us"));
    assert_eq!(number("ticks"), 2000.0);
    assert!(
        number("deadline_misses") < 2000.0,
        "rt-control never answered: {v}"
    );
    assert!(v["rt_priority_granted"].is_boolean(), "{v}");
}
