//! Starting, watching and stopping the child processes of a pour cell.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Why the cell could not be started or kept running.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    /// A sibling binary is not next to `pour`.
    #[error("cannot find '{name}' next to {dir} (build the workspace: cargo build --release)")]
    MissingBinary { name: &'static str, dir: String },
    /// The OS refused to start a child.
    #[error("cannot start {name}: {source}")]
    Spawn {
        name: &'static str,
        source: std::io::Error,
    },
}

/// A running child, known by its role name.
#[derive(Debug)]
pub struct Process {
    pub name: &'static str,
    child: Child,
}

/// The children of one pour cell; all are stopped when this is dropped.
#[derive(Debug, Default)]
pub struct Cell {
    processes: Vec<Process>,
}

/// The directory `pour` runs from, where its siblings are.
pub fn binary_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Path of sibling binary `name` in `dir`, checked to exist.
pub fn sibling(dir: &Path, name: &'static str) -> Result<PathBuf, SupervisorError> {
    let path = dir.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(SupervisorError::MissingBinary {
            name,
            dir: dir.display().to_string(),
        })
    }
}

impl Cell {
    /// Starts `path args` as child `name`, in its own process group so that
    /// the terminal's Ctrl-C reaches only `pour`, which then brings the can
    /// upright before it stops the children.
    pub fn spawn(
        &mut self,
        name: &'static str,
        path: &Path,
        args: &[String],
    ) -> Result<(), SupervisorError> {
        let mut command = Command::new(path);
        command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .process_group(0);
        // SAFETY: prctl is async-signal-safe; it only asks the kernel to
        // send SIGTERM to the child when `pour` dies (even by SIGKILL), so
        // no orphan cell keeps running or holding its services.
        unsafe {
            command.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = command
            .spawn()
            .map_err(|source| SupervisorError::Spawn { name, source })?;
        self.processes.push(Process { name, child });
        Ok(())
    }

    /// The first child that has exited, with its status; it is reaped and
    /// no longer one of the cell's (a replacement may take its name).
    pub fn exited(&mut self) -> Option<(&'static str, ExitStatus)> {
        let (index, status) =
            self.processes
                .iter_mut()
                .enumerate()
                .find_map(|(i, p)| match p.child.try_wait() {
                    Ok(Some(status)) => Some((i, status)),
                    _ => None,
                })?;
        Some((self.processes.remove(index).name, status))
    }

    /// Process ids by name, for messages.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.processes
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.child.id())
    }

    /// SIGTERM to every child (continued first if stopped; pour-sim, the
    /// robot's clock, first and alone, so that nobody waits on a peer that
    /// has already gone), then
    /// SIGKILL to those still running after `grace`. Returns the children
    /// that had to be killed.
    pub fn stop(&mut self, grace: Duration) -> Vec<&'static str> {
        self.processes.sort_by_key(|p| p.name != "pour-sim");
        let mut killed = Vec::new();
        let mut rest = std::mem::take(&mut self.processes);
        let clock: Vec<Process> = if rest.first().is_some_and(|p| p.name == "pour-sim") {
            vec![rest.remove(0)]
        } else {
            Vec::new()
        };
        for mut group in [clock, rest] {
            for p in &mut group {
                if matches!(p.child.try_wait(), Ok(None)) {
                    let pid = p.child.id() as libc::pid_t;
                    // A stopped child (SIGSTOP) must run to handle SIGTERM:
                    // continued first, and only then, because a SIGCONT
                    // after the SIGTERM is the last signal iceoryx2's
                    // handler records, and the termination request is lost.
                    // SAFETY: kill(2) on our own child's pid has no memory effects.
                    unsafe {
                        if stopped(pid) {
                            libc::kill(pid, libc::SIGCONT);
                        }
                        libc::kill(pid, libc::SIGTERM);
                    }
                }
            }
            let deadline = Instant::now() + grace;
            for p in &mut group {
                loop {
                    match p.child.try_wait() {
                        Ok(Some(_)) | Err(_) => break,
                        Ok(None) if Instant::now() >= deadline => {
                            let _ = p.child.kill();
                            let _ = p.child.wait();
                            killed.push(p.name);
                            break;
                        }
                        Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                    }
                }
            }
        }
        killed
    }
}

impl Drop for Cell {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(2));
    }
}

/// A one-line description of how a child ended.
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(signal)) => format!("signal {signal}"),
        _ => "unknown status".to_string(),
    }
}

/// Whether process `pid` is stopped by a signal (state `T` in
/// `/proc/PID/stat`); false when that cannot be read.
fn stopped(pid: libc::pid_t) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|stat| {
            // The state follows the command name, which is in parentheses
            // and may itself contain spaces or parentheses.
            let after_name = &stat[stat.rfind(')')? + 1..];
            after_name
                .split_whitespace()
                .next()
                .map(|state| state == "T")
        })
        .unwrap_or(false)
}
