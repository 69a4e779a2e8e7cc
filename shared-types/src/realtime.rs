//! Real-time set-up of a control thread, once, before its loop: SCHED_FIFO
//! at a priority, memory locked, pinned to a CPU, the stack pre-faulted.
//! Used by rt-control and by pour-sim in real time (it plays the robot's
//! clock).
//!
//! As libfranka's `RealtimeConfig`: by default a host that refuses
//! real-time priority (no `rtprio` limit, no CAP_SYS_NICE) still runs,
//! after one clear warning; `require` makes the refusal an error. What
//! was granted is reported, so the status and the benches can say it.
//!
//! Limits a user needs (README "Real time"): `rtprio` at least the
//! priority asked for, and `memlock` unlimited (or above the process's
//! size), e.g. in `/etc/security/limits.d/pour.conf`:
//! `@pour - rtprio 95` and `@pour - memlock unlimited`.

/// Stack pre-faulted before the loop, bytes: the cycle's deepest call
/// chain is far below this, so no page fault happens inside it.
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// What to ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeRequest {
    /// SCHED_FIFO priority (1-99); `None`: stay at normal scheduling.
    pub fifo_priority: Option<i32>,
    /// Pin the calling thread to this CPU; `None`: leave it free.
    pub cpu: Option<usize>,
    /// A refusal is an error, not a warning.
    pub require: bool,
}

/// What the host granted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeGranted {
    /// The SCHED_FIFO priority in force, if any.
    pub fifo_priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
    /// The CPU the thread is pinned to, if any.
    pub cpu: Option<usize>,
}

/// A part of the set-up the host refused (errno from the call).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RealtimeError {
    /// The priority is outside SCHED_FIFO's 1-99.
    #[error("SCHED_FIFO priority {0} is outside 1-99")]
    Priority(i32),
    /// `sched_setscheduler` refused (EPERM: no rtprio limit or CAP_SYS_NICE).
    #[error("SCHED_FIFO priority {priority} refused (errno {errno}): raise the rtprio limit")]
    Scheduler { priority: i32, errno: i32 },
    /// `mlockall` refused (ENOMEM/EPERM: the memlock limit).
    #[error("mlockall refused (errno {errno}): raise the memlock limit")]
    LockMemory { errno: i32 },
    /// `sched_setaffinity` refused (no such CPU, or not allowed).
    #[error("pinning to CPU {cpu} refused (errno {errno})")]
    Affinity { cpu: usize, errno: i32 },
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// Touches `PREFAULT_STACK_BYTES` of stack so that its pages are mapped
/// (and, after `mlockall`, locked) before the loop.
#[inline(never)]
fn prefault_stack() {
    let mut stack = [0u8; PREFAULT_STACK_BYTES];
    for page in stack.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&stack);
}

/// Sets up the calling thread for its real-time loop. Returns what was
/// granted and the refusals (empty when everything was granted); with
/// `require`, the first refusal is the error instead.
pub fn enter_realtime(
    request: &RealtimeRequest,
) -> Result<(RealtimeGranted, Vec<RealtimeError>), RealtimeError> {
    let mut granted = RealtimeGranted::default();
    let mut refused = Vec::new();
    let mut refuse = |e: RealtimeError| -> Result<(), RealtimeError> {
        if request.require {
            Err(e)
        } else {
            refused.push(e);
            Ok(())
        }
    };
    if let Some(cpu) = request.cpu {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes
        // inside it; sched_setaffinity reads it for the calling thread.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
        };
        if ok {
            granted.cpu = Some(cpu);
        } else {
            refuse(RealtimeError::Affinity {
                cpu,
                errno: errno(),
            })?;
        }
    }
    // SAFETY: mlockall only changes the process's paging; no memory effects.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        granted.memory_locked = true;
    } else {
        refuse(RealtimeError::LockMemory { errno: errno() })?;
    }
    prefault_stack();
    if let Some(priority) = request.fifo_priority {
        if !(1..=99).contains(&priority) {
            return Err(RealtimeError::Priority(priority));
        }
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: param is a valid sched_param; 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            granted.fifo_priority = Some(priority);
        } else {
            refuse(RealtimeError::Scheduler {
                priority,
                errno: errno(),
            })?;
        }
    }
    Ok((granted, refused))
}

/// One line for the operator about what was refused, or `None`.
pub fn refusal_warning(process: &str, refused: &[RealtimeError]) -> Option<String> {
    if refused.is_empty() {
        return None;
    }
    let what: Vec<String> = refused.iter().map(ToString::to_string).collect();
    Some(format!(
        "{process}: running without full real-time set-up: {} (see README, Real time; --require-rt makes this an error)",
        what.join("; ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realtime_bad_priority_fails() {
        let request = RealtimeRequest {
            fifo_priority: Some(150),
            cpu: None,
            require: false,
        };
        assert_eq!(
            enter_realtime(&request).map(|_| ()),
            Err(RealtimeError::Priority(150))
        );
    }

    #[test]
    fn realtime_without_priority_works() {
        // Normal scheduling asked for: whatever the host allows, it runs and
        // says what it granted.
        let request = RealtimeRequest {
            fifo_priority: None,
            cpu: None,
            require: false,
        };
        let (granted, refused) = enter_realtime(&request).expect("never an error without require");
        assert_eq!(granted.fifo_priority, None);
        assert_eq!(granted.memory_locked, refused.is_empty());
        // SAFETY: undoes this test's mlockall for the rest of the test process.
        unsafe {
            libc::munlockall();
        }
    }

    #[test]
    fn refusal_warning_names_the_limit_works() {
        let line = refusal_warning(
            "rt-control",
            &[RealtimeError::Scheduler {
                priority: 80,
                errno: 1,
            }],
        )
        .expect("a warning");
        assert!(
            line.contains("rtprio") && line.contains("--require-rt"),
            "{line}"
        );
        assert_eq!(refusal_warning("x", &[]), None);
    }
}
