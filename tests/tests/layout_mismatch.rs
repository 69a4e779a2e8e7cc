//! A service opened with another message layout is refused when the port
//! is opened, with a clear error, never misread: iceoryx2 compares the
//! payload's type name, size and alignment. (A layout that keeps all three
//! but moves fields is caught per sample by `layout_version`: the fault
//! suite's `estimate wrong layout version` case.)

use iceoryx2::prelude::*;
use shared_types::Instance;
use std::process::Command;
use tests::cell::{bin, instance};

/// LevelEstimate as an older build might have had it: the same type name,
/// a different size.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("pour::LevelEstimate")]
struct OldLevelEstimate {
    layout_version: u32,
    flags: u32,
    frame_seq: u64,
    liquid_level: f32,
    foam_top_level: f32,
}

/// The estimate service as the old build opens it (the service lives as
/// long as the returned factory).
fn old_estimates(node: &Node<ipc::Service>, instance: &str) -> Result<impl Sized, String> {
    let name = ServiceName::new(&format!("pour/{instance}/perception/level"))
        .map_err(|e| format!("{e:?}"))?;
    node.service_builder(&name)
        .publish_subscribe::<OldLevelEstimate>()
        .open_or_create()
        .map_err(|e| format!("{e:?}"))
}

#[test]
fn layout_mismatch_opening_a_service_fails() {
    shared_types::services::quiet_iceoryx2_log();
    let name = instance("layout-late");
    let cell = Instance::new(&name).expect("instance");
    let node = cell.node("perception").expect("node");
    let _current = cell.level_estimates(&node).expect("the current layout");
    // The old build's node, from the cell's own iceoryx2 config (a node on
    // iceoryx2's default config would not see the cell's services, and
    // would take the process-wide config from the other test).
    let old = cell.node("old-build").expect("node");
    let Err(err) = old_estimates(&old, &name) else {
        panic!("an old layout must be refused");
    };
    assert!(err.contains("IncompatibleTypes"), "{err}");
}

/// The old build came first and holds the service: the current
/// perception refuses to start, in one line that names the service.
#[test]
fn layout_mismatch_refuses_the_process_at_start_fails() {
    shared_types::services::quiet_iceoryx2_log();
    let name = instance("layout-first");
    let old = Instance::new(&name)
        .expect("instance")
        .node("old-build")
        .expect("node");
    let _service = old_estimates(&old, &name).expect("the old layout creates the service");
    let mut perception = Command::new(bin("perception"))
        .args(["--instance", &name])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("perception");
    // A perception that got past the check would wait for frames forever.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while perception.try_wait().ok().flatten().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = perception.kill();
            panic!("perception started on an incompatible service");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let output = perception.wait_with_output().expect("perception");
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(
        lines[0].contains("perception/level") && lines[0].contains("IncompatibleTypes"),
        "{err}"
    );
}
