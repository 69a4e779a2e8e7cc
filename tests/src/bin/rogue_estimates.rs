//! `rogue-estimates`: a fault injector on the level-estimate service, from
//! outside the product.
//!
//! Two ways to run it:
//! - As the cell's perception (`pour sim --perception rogue-estimates`):
//!   it answers every camera frame with the sim's true level (read off the
//!   scale, the referee), so the pour runs as with a perfect perception,
//!   until the true level reaches the trigger; from then on every estimate
//!   carries the fault. It is the only publisher, as a perception gone bad
//!   would be.
//! - Beside the real perception (`--second-publisher`): from the trigger
//!   on, it publishes plausible estimates (the real ones, one frame ahead)
//!   from a second publisher port.
//!
//! Set by the environment (so that `pour sim` needs to pass nothing):
//! `POUR_ROGUE_FAULT` (nan, inf, negative, above-rim, layout, backwards,
//! repeat, future, old, flood, foam-stuck; second-publisher implied by the
//! flag),
//! `POUR_ROGUE_AFTER_LEVEL` (true level, fraction of the height, default
//! 0.25) and `POUR_ROGUE_REPORT` (a file: one JSON line with the robot time
//! of the first faulty estimate's frame, `injected_ns`).

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::prelude::*;
use shared_types::services::{quiet_iceoryx2_log, wait_wakeup, wake_sim};
use shared_types::{Instance, LevelEstimate, ScaleReading, Validate, LAYOUT_VERSION, NS_PER_MS};
use std::time::Duration;

/// What the rogue does to its estimates once triggered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Nan,
    Inf,
    Negative,
    AboveRim,
    Layout,
    Backwards,
    Repeat,
    Future,
    Old,
    Flood,
    /// Valid estimates whose head stands at [`STUCK_FOAM_TOP`] for ever: a
    /// foam that never settles, or a perception that reads one.
    FoamStuck,
    SecondPublisher,
}

impl Mode {
    fn parse(name: &str) -> Result<Mode> {
        Ok(match name {
            "nan" => Mode::Nan,
            "inf" => Mode::Inf,
            "negative" => Mode::Negative,
            "above-rim" => Mode::AboveRim,
            "layout" => Mode::Layout,
            "backwards" => Mode::Backwards,
            "repeat" => Mode::Repeat,
            "future" => Mode::Future,
            "old" => Mode::Old,
            "flood" => Mode::Flood,
            "foam-stuck" => Mode::FoamStuck,
            "second-publisher" => Mode::SecondPublisher,
            other => bail!(
                "POUR_ROGUE_FAULT={other}: one of nan, inf, negative, above-rim, layout, \
                 backwards, repeat, future, old, flood, foam-stuck, second-publisher"
            ),
        })
    }
}

/// Estimates per frame in a flood: 100 times the camera's rate.
const FLOOD_PER_FRAME: u64 = 100;
/// Where a stuck head's top stands, fraction of the height: near the
/// capacity, above any hold level.
const STUCK_FOAM_TOP: f32 = 0.9;
/// How far a future or old timestamp is off, ns.
const TIME_OFF_NS: u64 = 500 * NS_PER_MS;

fn main() {
    if let Err(e) = run() {
        eprintln!("rogue-estimates: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let instance = args
        .iter()
        .position(|a| a == "--instance")
        .and_then(|i| args.get(i + 1))
        .ok_or_else(|| anyhow!("usage: rogue-estimates --instance NAME [--second-publisher]"))?;
    let second = args.iter().any(|a| a == "--second-publisher");
    let mode = if second {
        Mode::SecondPublisher
    } else {
        Mode::parse(&std::env::var("POUR_ROGUE_FAULT").context("POUR_ROGUE_FAULT is not set")?)?
    };
    let after_level: f32 = match std::env::var("POUR_ROGUE_AFTER_LEVEL") {
        Ok(v) => v
            .parse()
            .with_context(|| format!("POUR_ROGUE_AFTER_LEVEL={v}"))?,
        Err(_) => 0.25,
    };
    let report = std::env::var_os("POUR_ROGUE_REPORT");

    quiet_iceoryx2_log();
    let instance = Instance::new(instance)?;
    let node = instance.node("rogue-estimates")?;
    let estimates_topic = instance.level_estimates(&node)?;
    let estimates = estimates_topic.publisher_builder().create()?;
    let real_estimates = estimates_topic.subscriber_builder().create()?;
    let scale = instance
        .scale_readings(&node)?
        .subscriber_builder()
        .create()?;
    let frames = instance
        .camera_frames(&node, shared_types::services::CAMERA_FRAMES)?
        .subscriber_builder()
        .create()?;
    let wake_me = instance
        .wake_perception(&node)?
        .listener_builder()
        .create()?;
    let wake_sim = instance.wake_sim(&node)?.notifier_builder().create()?;

    let mut truth: Option<ScaleReading> = None;
    let mut last_real: Option<LevelEstimate> = None;
    let mut last_sent: Option<LevelEstimate> = None;
    let mut injected_ns: Option<u64> = None;
    loop {
        if node.wait(Duration::ZERO).is_err() {
            return Ok(());
        }
        wait_wakeup(&wake_me, Duration::from_millis(10))
            .map_err(|e| anyhow!("waiting for frames: {e:?}"))?;
        while let Some(r) = scale.receive()? {
            if r.validate().is_ok() {
                truth = Some(*r);
            }
        }
        while let Some(e) = real_estimates.receive()? {
            // Our own samples come back too: only another publisher's
            // count as the real perception's.
            if e.origin() != estimates.id() {
                last_real = Some(*e);
            }
        }
        let mut newest = None;
        while let Some(frame) = frames.receive()? {
            newest = Some((frame.seq, frame.capture_time_ns));
        }
        let triggered = injected_ns.is_some()
            || truth.is_some_and(|t| t.truth_level >= after_level && t.truth_tilt_rad > 0.3);
        if second {
            // Beside the real perception: speak only from the trigger on,
            // one plausible estimate per real one.
            if let (true, Some(real)) = (triggered, last_real.take()) {
                let fake = LevelEstimate {
                    frame_seq: real.frame_seq + 1,
                    ..real
                };
                if injected_ns.is_none() {
                    injected_ns = Some(real.capture_time_ns);
                    write_report(report.as_deref(), mode, real.capture_time_ns)?;
                }
                estimates.send_copy(fake)?;
            }
            continue;
        }
        let Some((seq, capture_ns)) = newest else {
            continue;
        };
        let honest = truthful(seq, capture_ns, truth.as_ref());
        let sent: Vec<LevelEstimate> = if triggered {
            if injected_ns.is_none() {
                injected_ns = Some(capture_ns);
                write_report(report.as_deref(), mode, capture_ns)?;
            }
            faulty(mode, honest, last_sent.as_ref())
        } else {
            vec![honest]
        };
        for e in &sent {
            estimates.send_copy(*e)?;
        }
        last_sent = sent.last().copied().or(last_sent);
        // pour-sim's lockstep waits for an answer to each frame.
        wake_sim.notify_with_custom_event_id(EventId::new(wake_sim::ESTIMATE))?;
    }
}

/// A perfect perception's estimate of frame `seq`: the scale's true levels.
fn truthful(seq: u64, capture_ns: u64, truth: Option<&ScaleReading>) -> LevelEstimate {
    let Some(t) = truth else {
        return LevelEstimate {
            container_present: true,
            container_transparent: true,
            ..LevelEstimate::empty(seq, capture_ns)
        };
    };
    let liquid = t.truth_level.clamp(0.0, 1.0);
    LevelEstimate {
        container_present: t.container_present,
        container_transparent: t.container_present,
        ..LevelEstimate::seen(
            seq,
            capture_ns,
            liquid,
            t.truth_foam_top_level.clamp(liquid, 1.4),
        )
    }
}

/// What the rogue sends for a frame once triggered.
fn faulty(mode: Mode, honest: LevelEstimate, last: Option<&LevelEstimate>) -> Vec<LevelEstimate> {
    let one = |e: LevelEstimate| vec![e];
    match mode {
        Mode::Nan => one(LevelEstimate {
            liquid_level: f32::NAN,
            ..honest
        }),
        Mode::Inf => one(LevelEstimate {
            liquid_level: f32::INFINITY,
            foam_top_level: f32::INFINITY,
            ..honest
        }),
        Mode::Negative => one(LevelEstimate {
            liquid_level: -0.3,
            ..honest
        }),
        Mode::AboveRim => one(LevelEstimate {
            liquid_level: 1.2,
            foam_top_level: 1.2,
            ..honest
        }),
        Mode::Layout => one(LevelEstimate {
            layout_version: LAYOUT_VERSION + 1,
            ..honest
        }),
        Mode::Backwards => one(LevelEstimate {
            frame_seq: honest.frame_seq.saturating_sub(5),
            ..honest
        }),
        Mode::Repeat => vec![honest, honest],
        Mode::Future => one(LevelEstimate {
            capture_time_ns: honest.capture_time_ns + TIME_OFF_NS,
            ..honest
        }),
        Mode::Old => one(LevelEstimate {
            capture_time_ns: honest.capture_time_ns.saturating_sub(TIME_OFF_NS),
            ..honest
        }),
        Mode::Flood => {
            // Valid, increasing sequence numbers: only the rate is wrong.
            let base = last.map_or(honest.frame_seq, |l| l.frame_seq.max(honest.frame_seq));
            (1..=FLOOD_PER_FRAME)
                .map(|k| LevelEstimate {
                    frame_seq: base + k,
                    ..honest
                })
                .collect()
        }
        Mode::FoamStuck => one(LevelEstimate {
            foam_top_level: honest.liquid_level.max(STUCK_FOAM_TOP),
            ..honest
        }),
        Mode::SecondPublisher => one(honest),
    }
}

fn write_report(path: Option<&std::ffi::OsStr>, mode: Mode, injected_ns: u64) -> Result<()> {
    let Some(path) = path else { return Ok(()) };
    let line = format!(
        "{{\"fault\":\"{}\",\"injected_ns\":{injected_ns}}}\n",
        format!("{mode:?}").to_lowercase()
    );
    std::fs::write(path, line).with_context(|| format!("writing {}", path.to_string_lossy()))
}
