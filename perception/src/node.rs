//! The perception process: frames in, estimates out, over iceoryx2. Blocks
//! on the wake-up event between frames (never busy-polls). Every frame is
//! answered, a camera fault with an estimate that flags it, so that the
//! cell's lockstep never waits on a frame perception chose to ignore.

use crate::container::Intrinsics;
use crate::pipeline::FramePipeline;
use crate::record::Recorder;
use crate::Rgb8;
use anyhow::{Context, Result};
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
    /// A folder source played its last frame.
    SourceEnded,
}

/// Runs until SIGTERM or SIGINT, reading frames from `camera_service`
/// under the instance (`services::CAMERA_FRAMES` for pour-sim's camera).
/// `focal_px` overrides the focal length the frames report.
/// `record`, when given, is a folder every estimated frame is saved to
/// (`record.rs`), for a folder replay.
pub fn run(
    instance: &str,
    camera_service: &str,
    focal_px: Option<f32>,
    record: Option<&std::path::Path>,
) -> Result<Ended> {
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
    let mut pipeline = FramePipeline::new(focal_px);
    let mut recorder = record.map(Recorder::create).transpose()?;
    let mut sequence = SequenceCheck::new();
    let mut refused = 0u64;
    let mut last_frame_at: Option<Instant> = None;
    let ended = loop {
        if node.wait(Duration::ZERO).is_err() {
            break Ended::Stopped;
        }
        if last_frame_at.is_some_and(|t| t.elapsed() > CAMERA_LOST) {
            break Ended::CameraLost;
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
        let reported = Intrinsics {
            focal_px: frame.focal_px,
            cx_px: frame.cx_px,
            cy_px: frame.cy_px,
        };
        let mut estimate = pipeline.estimate(&image, frame.seq, frame.capture_time_ns, reported)?;
        if let Some(recorder) = recorder.as_mut() {
            recorder.keep(&image, frame.seq, reported);
        }
        drop(frame);
        estimate.processing_time_us =
            started.elapsed().as_micros().min(u128::from(u32::MAX)) as u32;
        estimates
            .send_copy(estimate)
            .context("publishing an estimate")?;
        wake_sim
            .notify_with_custom_event_id(EventId::new(wake_sim::ESTIMATE))
            .context("waking pour-sim")?;
        // Queued for the writer thread after the estimate is out: the cell
        // does not wait on the disk.
        if let Some(recorder) = recorder.as_mut() {
            recorder.write(&estimate)?;
        }
    };
    // Every queued frame written before the process says it ended.
    if let Some(recorder) = recorder.as_mut() {
        recorder.finish()?;
    }
    Ok(ended)
}

/// Frame-captured to estimate-published latencies kept for the summary at
/// the end, at most this many (an hour at 60 Hz; a fixed buffer, full is
/// said rather than grown).
const LATENCIES_KEPT: usize = 216_000;

/// Runs frames from `source` (a folder, a camera) through the same
/// pipeline and out on the same estimate service as [`run`], at `fps`
/// frames a second when given (a folder), until the source ends or
/// SIGTERM or SIGINT. Prints the frame-to-estimate latency at the end.
pub fn run_source(
    instance: &str,
    source: &mut dyn crate::source::FrameSource,
    what: &str,
    fps: Option<f64>,
    focal_px: Option<f32>,
    record: Option<&std::path::Path>,
) -> Result<Ended> {
    quiet_iceoryx2_log();
    let instance = Instance::new(instance)?;
    let node = instance.node("perception")?;
    let estimates = instance
        .level_estimates(&node)?
        .publisher_builder()
        .create()?;
    let mut pipeline = FramePipeline::new(focal_px);
    let mut recorder = record.map(Recorder::create).transpose()?;
    let period = fps.map(|f| Duration::from_secs_f64(1.0 / f));
    let clock = Instant::now();
    let mut latencies_ns: Vec<u64> = Vec::with_capacity(LATENCIES_KEPT);
    let mut frames = 0u64;
    let ended = loop {
        if node.wait(Duration::ZERO).is_err() {
            break Ended::Stopped;
        }
        if let Some(period) = period {
            let due = period.mul_f64(frames as f64);
            if let Some(wait) = due.checked_sub(clock.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        let Some(frame) = source.next_frame().with_context(|| what.to_string())? else {
            break Ended::SourceEnded;
        };
        // Captured: when the source hands the frame over.
        let captured = clock.elapsed();
        let capture_time_ns = captured.as_nanos().min(u128::from(u64::MAX)) as u64;
        let image = frame.image.view();
        let mut estimate =
            pipeline.estimate(&image, frame.seq, capture_time_ns, frame.intrinsics)?;
        estimate.processing_time_us = (clock.elapsed() - captured)
            .as_micros()
            .min(u128::from(u32::MAX)) as u32;
        estimates
            .send_copy(estimate)
            .context("publishing an estimate")?;
        if latencies_ns.len() < LATENCIES_KEPT {
            latencies_ns.push((clock.elapsed() - captured).as_nanos() as u64);
        }
        frames += 1;
        if let Some(recorder) = recorder.as_mut() {
            recorder.keep(&image, frame.seq, frame.intrinsics);
            recorder.write(&estimate)?;
        }
    };
    if let Some(recorder) = recorder.as_mut() {
        recorder.finish()?;
    }
    if !latencies_ns.is_empty() {
        latencies_ns.sort_unstable();
        let at = |q: f64| {
            latencies_ns[((latencies_ns.len() - 1) as f64 * q).round() as usize] as f64 / 1e6
        };
        eprintln!(
            "perception: {frames} frames from {what}; frame captured to estimate published p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms{}",
            at(0.5),
            at(0.99),
            at(1.0),
            if latencies_ns.len() == LATENCIES_KEPT { " (first frames only: buffer full)" } else { "" }
        );
    }
    Ok(ended)
}
