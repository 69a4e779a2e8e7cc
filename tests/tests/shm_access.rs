//! Who may touch a cell's shared memory (README "Threat model"): a whole
//! pour, in lockstep, started from a world-writable directory holding a
//! `config/iceoryx2.toml` (iceoryx2's first place to look, where any user
//! could have put one). The planted config must be ignored, and nothing the
//! cell creates may be writable by group or others, or be another user's.
//! Needs the workspace's binaries built (`cargo build --release --workspace`).

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use shared_types::shm_access::{created_files, euid, root_dir, shm_prefix, Created, SHM_DIR};
use tests::cell::{bin, instance, summary};

/// How often the files are looked at while the pour runs.
const POLL: Duration = Duration::from_millis(5);

#[test]
fn planted_config_ignored_and_files_private_works() {
    let dir = std::env::temp_dir().join(format!("pour-planted-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("config")).expect("temp dir");
    // World-writable, as a shared working directory would be.
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).expect("chmod");
    let planted_root = dir.join("planted-root");
    let planted_prefix = format!("planted_{}_", std::process::id());
    std::fs::write(
        dir.join("config/iceoryx2.toml"),
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"{planted_prefix}\"\n",
            planted_root.display()
        ),
    )
    .expect("planted config");

    let running = Arc::new(AtomicBool::new(true));
    let watcher = {
        let running = Arc::clone(&running);
        std::thread::spawn(move || {
            let mut seen: BTreeMap<(PathBuf, u32), Created> = BTreeMap::new();
            while running.load(Ordering::Relaxed) {
                for c in created_files() {
                    seen.insert((c.path.clone(), c.mode), c);
                }
                std::thread::sleep(POLL);
            }
            seen
        })
    };
    let output = Command::new(bin("pour"))
        .current_dir(&dir)
        .args(["sim", "--drink", "water", "--target", "40", "--json"])
        .args(["--instance", &instance("shm-access")])
        .output()
        .expect("running pour");
    running.store(false, Ordering::Relaxed);
    let seen = watcher.join().expect("watcher");

    let s = summary(&output);
    assert_eq!(s["outcome"], "done", "{s}");
    let mut planted_used = planted_root.exists();
    for entry in std::fs::read_dir(SHM_DIR).expect("/dev/shm").flatten() {
        if entry
            .file_name()
            .to_string_lossy()
            .starts_with(&planted_prefix)
        {
            planted_used = true;
            // Not left behind when this fails.
            let _ = std::fs::remove_file(entry.path());
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        !planted_used,
        "the cell used the config planted in its working directory"
    );

    let count = |suffix: &str| {
        seen.keys()
            .filter(|(p, _)| p.to_string_lossy().ends_with(suffix))
            .count()
    };
    // The cell's files were seen at all: static and dynamic service
    // storage, sample data, event sockets, node details and monitors.
    for suffix in [
        ".service",
        ".dynamic",
        ".data",
        ".event",
        ".details",
        ".node_monitor",
    ] {
        assert!(
            count(suffix) > 0,
            "no {suffix} file seen: {:?}",
            seen.keys()
        );
    }
    let shm = seen.keys().filter(|(p, _)| p.starts_with(SHM_DIR)).count();
    assert!(shm > 0, "nothing in {SHM_DIR} with prefix {}", shm_prefix());

    let me = euid();
    let bad: Vec<String> = seen
        .values()
        .filter(|c| c.mode & 0o022 != 0 || c.owner_uid != me)
        .map(|c| format!("{:o} uid {} {}", c.mode, c.owner_uid, c.path.display()))
        .collect();
    assert!(
        bad.is_empty(),
        "writable by group or others, or not this user's:\n{}",
        bad.join("\n")
    );
    let root = seen
        .values()
        .find(|c| c.path == root_dir())
        .expect("the root was seen");
    assert_eq!(root.mode, 0o700, "{root:?}");
}
