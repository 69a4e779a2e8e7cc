//! The perception process: frames in, estimates out, over iceoryx2. Blocks
//! on the wake-up event between frames (never busy-polls). Every frame is
//! answered, a camera fault with an estimate that flags it, so that the
//! cell's lockstep never waits on a frame perception chose to ignore.

use crate::container::Intrinsics;
use crate::{frame_check, Estimator, FrameCheck, Rgb8};
use anyhow::{bail, Context, Result};
use iceoryx2::prelude::*;
use shared_types::services::{quiet_iceoryx2_log, wait_wakeup, wake_sim, Woken};
use shared_types::{Instance, SequenceCheck, Validate};
use std::time::{Duration, Instant};

/// How long to block on the wake-up event before looking at signals again.
const WAIT: Duration = Duration::from_millis(100);
/// No frame for this long after frames came, and the camera (pour-sim, or
/// a camera driver) is taken as gone: perception stops by itself, exit
/// status `shared_types::exit::CAMERA_LOST`. Longer than a lockstep clock's wait for a
/// perception that does not answer (2 s), so that a camera that only
/// stops is the controller's estimate deadline's to catch, not this.
pub const CAMERA_LOST: Duration = Duration::from_secs(5);

/// How the perception loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// SIGTERM or SIGINT.
    Stopped,
    /// No frame for [`CAMERA_LOST`] after frames had come.
    CameraLost,
}

/// Runs until SIGTERM or SIGINT, reading frames from `camera_service`
/// under the instance (`services::CAMERA_FRAMES` for pour-sim's camera).
/// `focal_px` overrides the focal length the frames report.
pub fn run(instance: &str, camera_service: &str, focal_px: Option<f32>) -> Result<Ended> {
    quiet_iceoryx2_log();
    let instance = Instance::new(instance)?;
    let node = instance.node("perception")?;
    let frames = instance
        .camera_frames(&node, camera_service)?
        .subscriber_builder()
        .create()?;
    let estimates = instance
        .level_estimates(&node)?
        .publisher_builder()
        .create()?;
    let wake_me = instance
        .wake_perception(&node)?
        .listener_builder()
        .create()?;
    let wake_sim = instance.wake_sim(&node)?.notifier_builder().create()?;
    let mut estimator = None::<Estimator>;
    let mut frame_check = FrameCheck::new();
    let mut sequence = SequenceCheck::new();
    let mut refused = 0u64;
    let mut last_frame_at: Option<Instant> = None;
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(Ended::Stopped);
        }
        if last_frame_at.is_some_and(|t| t.elapsed() > CAMERA_LOST) {
            return Ok(Ended::CameraLost);
        }
        if wait_wakeup(&wake_me, WAIT).map_err(|e| anyhow::anyhow!("waiting for frames: {e:?}"))?
            == Woken::Interrupted
        {
            continue;
        }
        // Only the newest frame matters; older ones are dropped.
        let mut newest = None;
        while let Some(sample) = frames.receive().context("receiving a frame")? {
            newest = Some(sample);
        }
        let Some(frame) = newest else { continue };
        let started = Instant::now();
        last_frame_at = Some(started);
        if let Err(why) = frame.validate().and_then(|()| sequence.accept(frame.seq)) {
            refused += 1;
            if refused.is_power_of_two() {
                eprintln!(
                    "perception: refused frame {} ({why}); {refused} so far",
                    frame.seq
                );
            }
            continue;
        }
        let (w, h) = (frame.width as usize, frame.height as usize);
        let Some(image) = Rgb8::new(w, h, frame.pixels()) else {
            continue;
        };
        let verdict = frame_check.check(&image);
        if verdict.onset {
            if let Some(line) = verdict.onset_line(frame.seq, frame.capture_time_ns) {
                eprintln!("{line}");
            }
        }
        let mut estimate = if let Some(fault) = verdict.fault {
            // Nothing to measure in; the estimator keeps its reference for
            // when the camera comes back.
            frame_check::fault_estimate(fault, frame.seq, frame.capture_time_ns)
        } else {
            if estimator.is_none() {
                let focal_px = focal_px.unwrap_or(frame.focal_px);
                if focal_px <= 0.0 {
                    bail!(
                        "frame {} reports no focal length and none was given (--focal-px)",
                        frame.seq
                    );
                }
                estimator = Some(Estimator::new().with_intrinsics(Intrinsics {
                    focal_px,
                    cx_px: frame.cx_px,
                    cy_px: frame.cy_px,
                }));
            }
            let Some(estimator) = estimator.as_mut() else {
                continue;
            };
            estimator.estimate(&image, frame.seq, frame.capture_time_ns)
        };
        drop(frame);
        estimate.processing_time_us =
            started.elapsed().as_micros().min(u128::from(u32::MAX)) as u32;
        estimates
            .send_copy(estimate)
            .context("publishing an estimate")?;
        wake_sim
            .notify_with_custom_event_id(EventId::new(wake_sim::ESTIMATE))
            .context("waking pour-sim")?;
    }
}
