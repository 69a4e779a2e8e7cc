//! `pour sim --record DIR` saves a pour's frames; replaying the folder
//! through perception's pipeline gives the very estimates of the live run,
//! and the perception process plays it as a frame source
//! (`--source dir:DIR`).

use perception::pipeline::FramePipeline;
use perception::record::{read_estimates, RecordedEstimate};
use perception::source::{DirSource, FrameSource};
use std::process::Command;
use tests::cell::{bin, instance, pour_sim, summary};

/// Deletes the recording when the test ends, passed or not (about 0.5 MB a
/// frame).
struct Scratch(std::path::PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn record_then_replay_same_estimates_works() {
    let name = instance("record");
    let dir = Scratch(std::env::temp_dir().join(format!("pour-{name}")));
    let record = dir.0.display().to_string();
    let output = pour_sim(
        &name,
        &["--drink", "coke", "--target", "40", "--record", &record],
    );
    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    let live = read_estimates(&dir.0).expect("the live run's estimates");
    assert!(live.len() > 100, "only {} frames recorded", live.len());
    assert!(
        live.iter().any(|e| e.liquid_level > 0.3),
        "the recording never saw the level rise"
    );

    let mut source = DirSource::open(&dir.0).expect("the recording opens");
    assert_eq!(source.len(), live.len(), "one frame per estimate");
    let mut pipeline = FramePipeline::new(None);
    let mut replayed = Vec::new();
    while let Some(frame) = source.next_frame().expect("a frame") {
        let estimate = pipeline
            .estimate(&frame.image.view(), frame.seq, 0, frame.intrinsics)
            .expect("the recording's camera.json gives the focal length");
        replayed.push(RecordedEstimate::of(&estimate));
    }
    for (k, (a, b)) in live.iter().zip(&replayed).enumerate() {
        assert_eq!(
            a, b,
            "estimate {k} differs between the live run and the replay"
        );
    }

    // The process, on the folder as its source, as fast as it runs.
    let out = Command::new(bin("perception"))
        .args(["--instance", &instance("replay"), "--source"])
        .arg(format!("dir:{record}"))
        .args(["--fps", "0"])
        .output()
        .expect("running perception");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "perception --source dir: {stderr}");
    assert!(
        stderr.contains(&format!("{} frames from dir:", live.len())),
        "{stderr}"
    );
    println!("{}", stderr.trim());
}
