//! Requests in words through the real `pour` and the four processes: the
//! words pour and report in `pour sim`'s JSON object with the words added;
//! refused words print one JSON object and start no pour.

use std::process::{Command, Output};
use tests::cell::{bin, instance, summary};

/// Runs `pour WORDS ARGS --json --instance INSTANCE`.
/// With POUR_TRACE set, a cell that starts says so on stderr.
fn pour_words(words: &str, instance: &str, args: &[&str]) -> Output {
    Command::new(bin("pour"))
        .env("POUR_TRACE", "1")
        .arg(words)
        .args(args)
        .args(["--json", "--instance", instance])
        .output()
        .expect("running pour")
}

#[test]
fn words_half_a_glass_of_water_pours_works() {
    let output = pour_words(
        "half a glass of water",
        &instance("words-half"),
        &["--seed", "3"],
    );
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    assert!(output.status.success(), "exit {:?}: {s}", output.status);
    assert_eq!(s["drink"], "water", "{s}");
    assert_eq!(s["container"], "cup", "{s}");
    assert_eq!(s["target_pct"], 50.0, "{s}");
    assert_eq!(s["request_text"], "half a glass of water", "{s}");
    assert_eq!(s["interpretation"]["kind"], "pour", "{s}");
    assert_eq!(s["interpretation"]["interpreter"], "words", "{s}");
    let level = s["final_level_pct_scale"].as_f64().expect("final level");
    assert!((level - 50.0).abs() <= 2.0, "scale level {level}: {s}");
    // Every field of `pour sim`'s object is there.
    for field in [
        "volume_ml_scale",
        "predicted_volume_ml",
        "spill_ml",
        "pour_time_s",
        "upright",
        "fault",
        "error",
    ] {
        assert!(s.get(field).is_some(), "{field} missing: {s}");
    }
}

#[test]
fn words_refused_prints_one_object_fails() {
    for (words, outcome, part) in [
        ("500 ml of water", "invalid_request", "the most it takes"),
        ("banana helicopter", "invalid_request", "could not make out"),
        ("some soda", "needs_clarification", "Which soda"),
    ] {
        let name = instance("words-refused");
        let started = std::time::Instant::now();
        let output = pour_words(words, &name, &[]);
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert_eq!(stdout.trim().lines().count(), 1, "{words}: {stdout}");
        let s = summary(&output);
        assert_eq!(output.status.code(), Some(2), "{words}: {s}");
        assert_eq!(s["outcome"], outcome, "{words}: {s}");
        assert!(
            s["error"].as_str().is_some_and(|e| e.contains(part)),
            "{words}: {s}"
        );
        assert_eq!(s["request_text"], words, "{s}");
        // No pour started: no cell connected, no report of one.
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("cell connected"), "{words}: {stderr}");
        assert!(s.get("volume_ml_scale").is_none(), "{words}: {s}");
        assert!(
            started.elapsed().as_secs_f64() < 10.0,
            "{words}: took {:?}",
            started.elapsed()
        );
    }
}

/// `pour` with requests on a pipe: the question, its answer, the pour;
/// one JSON object for each.
#[test]
fn words_conversation_on_a_pipe_works() {
    use std::io::Write;
    let mut child = Command::new(bin("pour"))
        .args([
            "--json",
            "--seed",
            "2",
            "--instance",
            &instance("words-talk"),
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("running pour");
    if let Some(mut stdin) = child.stdin.take() {
        stdin
            .write_all(b"fill it to 70 percent\nwater\nquit\n")
            .expect("writing the requests");
    }
    let output = child.wait_with_output().expect("pour's output");
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let objects: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object a line"))
        .collect();
    assert_eq!(objects.len(), 2, "{stdout}");
    assert_eq!(objects[0]["outcome"], "needs_clarification", "{stdout}");
    assert_eq!(objects[1]["outcome"], "done", "{stdout}");
    assert_eq!(objects[1]["drink"], "water", "{stdout}");
    assert_eq!(objects[1]["target_pct"], 70.0, "{stdout}");
}
