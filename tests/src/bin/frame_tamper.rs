//! `frame-tamper`: a stand-in for perception (`pour sim --perception
//! PATH`) that runs the real perception next to it as its own child and
//! puts itself between the camera and it. It relays pour-sim's frames on
//! another camera service ([`TAMPERED_FRAMES`]; perception gets
//! `--camera-service`), each into a loaned sample of the same QoS, with
//! pour-sim's wake-up after each, and at the trigger freezes, blacks out,
//! saturates or stops them (`POUR_FRAME_FAULT`, `POUR_FRAME_FAULT_AFTER_FRAMES`;
//! `tests::frame_tamper`). The first tampered frame's robot time goes to
//! `POUR_FRAME_FAULT_REPORT`, for detection times.
//!
//! To the launcher it is perception: one process, which ends when its
//! child does, as its child did; its child ends when it does (SIGTERM
//! relayed, PR_SET_PDEATHSIG if it is killed).

use iceoryx2::prelude::*;
use shared_types::services::{quiet_iceoryx2_log, wait_wakeup, Woken, CAMERA_FRAMES};
use shared_types::{CameraFrame, FrameHeader, Instance, FRAME_MAX_BYTES};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use tests::frame_tamper::{FaultPlan, FrameFault, Injection, TAMPERED_FRAMES};

/// How long perception gets to open its ports.
const CHILD_READY_WAIT: Duration = Duration::from_secs(20);
/// How long perception gets to stop on SIGTERM before SIGKILL.
const CHILD_STOP_WAIT: Duration = Duration::from_secs(2);
/// How long to block on the wake-up event before looking at the child and
/// at signals again.
const WAIT: Duration = Duration::from_millis(100);

type Error = Box<dyn std::error::Error>;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("frame-tamper: {e}");
            ExitCode::from(2)
        }
    }
}

/// The value after `flag` in `args` (`--flag VALUE` or `--flag=VALUE`).
fn value_of<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    args.iter().enumerate().find_map(|(i, a)| {
        if a == flag {
            args.get(i + 1).map(String::as_str)
        } else {
            a.strip_prefix(flag)?.strip_prefix('=')
        }
    })
}

/// `args` without `--camera-service` and its value.
fn without_camera_service(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut skip = false;
    for a in args {
        if std::mem::take(&mut skip) {
            continue;
        }
        if a == "--camera-service" {
            skip = true;
        } else if !a.starts_with("--camera-service=") {
            out.push(a.clone());
        }
    }
    out
}

fn run(args: &[String]) -> Result<ExitCode, Error> {
    let plan = FaultPlan::from_env()?;
    quiet_iceoryx2_log();
    let instance = Instance::new(value_of(args, "--instance").unwrap_or("pour"))?;
    let camera = value_of(args, "--camera-service").unwrap_or(CAMERA_FRAMES);
    let node = instance.node("frame-tamper")?;
    let tampered_topic = instance.camera_frames(&node, TAMPERED_FRAMES)?;
    let frames_out = tampered_topic.publisher_builder().create()?;
    let estimates_topic = instance.level_estimates(&node)?;
    let wake_topic = instance.wake_perception(&node)?;

    let mut child_args = without_camera_service(args);
    child_args.extend(["--camera-service".to_string(), TAMPERED_FRAMES.to_string()]);
    let mut child = spawn_perception(&child_args)?;
    // pour-sim starts once perception's ports are there: ours on its
    // camera must not be before perception's on ours, or the first frames
    // would go to nobody.
    let deadline = Instant::now() + CHILD_READY_WAIT;
    while !(tampered_topic.dynamic_config().number_of_subscribers() >= 1
        && estimates_topic.dynamic_config().number_of_publishers() >= 1
        && wake_topic.dynamic_config().number_of_listeners() >= 1)
    {
        if let Some(status) = child.try_wait()? {
            return Ok(exit_as(status));
        }
        if node.wait(Duration::from_millis(2)).is_err() {
            return Ok(stop(&mut child));
        }
        if Instant::now() > deadline {
            stop(&mut child);
            return Err(format!(
                "perception did not connect within {} s",
                CHILD_READY_WAIT.as_secs()
            )
            .into());
        }
    }
    let frames_in = instance
        .camera_frames(&node, camera)?
        .subscriber_builder()
        .create()?;
    let wake_me = wake_topic.listener_builder().create()?;
    let wake_perception = wake_topic.notifier_builder().create()?;

    // The freeze's image: the last good frame's pixels, kept when it goes by.
    let mut held: Vec<u8> = Vec::with_capacity(FRAME_MAX_BYTES);
    let mut received = 0u64;
    let mut injected = false;
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(stop(&mut child));
        }
        if let Some(status) = child.try_wait()? {
            return Ok(exit_as(status));
        }
        // Our own wake-up of perception wakes us too: then nothing is there.
        if wait_wakeup(&wake_me, WAIT).map_err(|e| format!("waiting for frames: {e:?}"))?
            == Woken::Interrupted
        {
            continue;
        }
        while let Some(frame) = frames_in.receive()? {
            let index = received;
            received += 1;
            let fault = plan.fault.filter(|_| index >= plan.after_frames);
            if let Some(fault) = fault.filter(|_| !injected) {
                injected = true;
                let injection = Injection {
                    fault,
                    seq: frame.seq,
                    capture_time_ns: frame.capture_time_ns,
                };
                eprintln!(
                    "frame-tamper: {} from frame {} (captured at {:.3} s)",
                    fault.name(),
                    frame.seq,
                    frame.capture_time_ns as f64 * 1e-9
                );
                if let Some(path) = &plan.report {
                    if let Err(e) = injection.write(path) {
                        eprintln!("frame-tamper: cannot write the report: {e}");
                    }
                }
            }
            if plan.fault == Some(FrameFault::Freeze) && index + 1 == plan.after_frames {
                held.clear();
                held.extend_from_slice(frame.pixels());
            }
            let pixels = match fault {
                // Dropped: perception is neither sent it nor woken.
                Some(FrameFault::Stop) => continue,
                None => Pixels::Copy(frame.pixels()),
                Some(FrameFault::Freeze) => Pixels::Copy(&held),
                Some(FrameFault::Black) => Pixels::Fill(0),
                Some(FrameFault::Saturate) => Pixels::Fill(u8::MAX),
            };
            if !publish(&frames_out, &frame, pixels)? {
                eprintln!(
                    "frame-tamper: frame {} is {}x{}, past the contract's maximum; not relayed",
                    frame.seq, frame.width, frame.height
                );
                continue;
            }
            drop(frame);
            wake_perception.notify()?;
        }
    }
}

/// What a relayed frame's pixels are.
enum Pixels<'a> {
    /// These bytes (the frame's own, or the held ones).
    Copy(&'a [u8]),
    /// Every byte this value.
    Fill(u8),
}

/// Publishes `frame`'s header (sequence, time, calibration) with `pixels`
/// in a loaned sample; `false` when the header's size is past the
/// contract's maximum.
fn publish(
    publisher: &iceoryx2::port::publisher::Publisher<ipc::Service, CameraFrame, ()>,
    frame: &CameraFrame,
    pixels: Pixels,
) -> Result<bool, Error> {
    let header = FrameHeader {
        width: frame.width,
        height: frame.height,
        focal_px: frame.focal_px,
        cx_px: frame.cx_px,
        cy_px: frame.cy_px,
        seq: frame.seq,
        capture_time_ns: frame.capture_time_ns,
    };
    let mut sample = publisher.loan_uninit()?;
    // SAFETY: the loaned payload is writable memory for one CameraFrame;
    // init_in_place writes every header field and returns the pixel bytes
    // of that size, all of which are written below (a shorter source, a
    // held frame of another size, leaves the rest 0). The unused tail is
    // never read.
    let sample = unsafe {
        let Some(out) = CameraFrame::init_in_place(sample.payload_mut().as_mut_ptr(), &header)
        else {
            return Ok(false);
        };
        match pixels {
            Pixels::Copy(source) => {
                let n = source.len().min(out.len());
                out[..n].copy_from_slice(&source[..n]);
                out[n..].fill(0);
            }
            Pixels::Fill(value) => out.fill(value),
        }
        sample.assume_init()
    };
    sample.send()?;
    Ok(true)
}

/// The real perception, next to this binary, as a child that gets SIGTERM
/// when this process dies, however it dies.
fn spawn_perception(args: &[String]) -> Result<Child, Error> {
    let path = std::env::current_exe()?
        .parent()
        .map(|dir| dir.join("perception"))
        .filter(|p| p.is_file())
        .ok_or("cannot find 'perception' next to frame-tamper (cargo build --release)")?;
    // SAFETY: getpid has no preconditions.
    let parent = unsafe { libc::getpid() };
    let mut command = Command::new(&path);
    command.args(args).stdin(Stdio::null());
    // SAFETY: prctl and getppid are async-signal-safe. The check after
    // prctl catches a parent that died before it took effect.
    unsafe {
        command.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                return Err(std::io::Error::other("frame-tamper died"));
            }
            Ok(())
        });
    }
    Ok(command
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", path.display()))?)
}

/// SIGTERM to the child, SIGKILL after [`CHILD_STOP_WAIT`]; this process
/// then exits as the child did.
fn stop(child: &mut Child) -> ExitCode {
    // SAFETY: kill(2) on our own child's pid has no memory effects.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let deadline = Instant::now() + CHILD_STOP_WAIT;
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return exit_as(status),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return ExitCode::FAILURE;
            }
        }
    }
}

/// Ends this process the way the child ended: its exit code, or its
/// signal, raised again here, so that the launcher reports perception's
/// death as it was.
fn exit_as(status: ExitStatus) -> ExitCode {
    if let Some(signal) = status.signal() {
        // SAFETY: back to the default action, then the signal to ourselves:
        // no memory effects (the process ends here for a fatal signal).
        unsafe {
            libc::signal(signal, libc::SIG_DFL);
            libc::raise(signal);
        }
        return ExitCode::from(128u8.saturating_add(signal as u8));
    }
    ExitCode::from(status.code().map_or(1, |c| c.clamp(0, 255) as u8))
}
