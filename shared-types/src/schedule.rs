//! The cell's schedule, written once: the robot's 1 ms tick, camera frames
//! at the camera's rate, perception's latency, and how the clock runs.
//!
//! The clock's owner (pour-sim; later the robot backend) publishes it on
//! the schedule service before its first tick; rt-control reads it to know
//! when an estimate may be used, the launcher to report it, and the
//! in-process twin steps by it. The frame rate comes from the camera file
//! (or the camera driver), the latency from the cell's configuration.
//!
//! Lockstep, frame k: exposed at tick `frame_tick(k)`, handed to perception
//! at once, and used by the controller from the tick after
//! `estimate_due_tick` on, whenever perception actually finished: so
//! perception works on frame k while the simulator ticks and renders
//! frame k+1, and a run is still deterministic under its seed. The
//! simulator never hands perception a second frame before the first one's
//! estimate is in, so perception never has to drop a frame.
//!
//! Real time (simulated or the robot's): the frame is handed over after the
//! camera's latency, perception's own time comes on top, and an estimate is
//! used as soon as it arrives.

use crate::{InvalidSample, Validate, LAYOUT_VERSION, NS_PER_MS};
use iceoryx2::prelude::*;
use std::time::Duration;

/// The robot's control period: a Panda's FCI packet, every 1 ms.
pub const TICK_NS: u64 = NS_PER_MS;

/// From exposure to the estimate, ms, unless the cell says otherwise: a
/// D435 frame reaches the host 15-30 ms after its exposure, and the
/// classical backend takes a few ms more.
pub const DEFAULT_PERCEPTION_LATENCY_MS: u64 = 25;

/// Longest a pour may run in sim time before the launcher gives up (abort,
/// can upright), s: a beer under a long-lived head takes up to four minutes.
pub const MAX_POUR_SIM_S: f64 = 480.0;

/// Longest perception latency a schedule may carry, ms: more is no longer
/// closed-loop pouring.
pub const MAX_PERCEPTION_LATENCY_MS: u64 = 1_000;

/// How the clock runs.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Simulated time, as fast as the cell allows: the simulator waits for
    /// every command and every estimate at the tick it is due.
    Lockstep = 1,
    /// Wall-clock rate: a command that misses its 1 ms is lost, estimates
    /// are used when they arrive (the robot's own clock runs the same way).
    Realtime = 2,
}

impl Clock {
    /// The clock for a raw value; `None` for one this layout does not define.
    pub fn from_u32(value: u32) -> Option<Clock> {
        match value {
            1 => Some(Clock::Lockstep),
            2 => Some(Clock::Realtime),
            _ => None,
        }
    }

    /// Lower-case name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Clock::Lockstep => "lockstep",
            Clock::Realtime => "realtime",
        }
    }
}

/// Why a schedule cannot be run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// The camera's frame rate is outside what the cell can run.
    #[error("frame rate {0} Hz is outside 1-1000 Hz")]
    FrameRate(f64),
    /// The perception latency is beyond closed-loop use.
    #[error("perception latency {0} ms is above {MAX_PERCEPTION_LATENCY_MS} ms")]
    Latency(u64),
}

/// The schedule of one cell. Crosses shared memory as is.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::Schedule")]
pub struct Schedule {
    pub layout_version: u32,
    /// A [`Clock`] as `u32`; read it with [`Schedule::clock`].
    pub clock: u32,
    /// The control period, ns (always [`TICK_NS`] for a Panda).
    pub tick_ns: u64,
    /// Camera frames per second.
    pub frame_rate_hz: f64,
    /// From a frame's exposure until its estimate is published, ns.
    pub perception_latency_ns: u64,
}

impl Schedule {
    /// Lockstep sim waits at most this long (wall) for a tick's command
    /// before counting it lost.
    pub const LOCKSTEP_COMMAND_WAIT: Duration = Duration::from_millis(250);
    /// Lockstep sim waits at most this long (wall) for a frame's estimate
    /// before going on without perception.
    pub const LOCKSTEP_ESTIMATE_WAIT: Duration = Duration::from_secs(2);
    /// Real time: the least a controller gets to answer one tick, even when
    /// the sim runs late (libfranka gives the callback most of a cycle).
    pub const REALTIME_ANSWER_BUDGET: Duration = Duration::from_micros(800);

    /// A schedule at the robot's 1 kHz.
    pub fn new(
        clock: Clock,
        frame_rate_hz: f64,
        perception_latency_ms: u64,
    ) -> Result<Schedule, ScheduleError> {
        if !(frame_rate_hz.is_finite() && (1.0..=1000.0).contains(&frame_rate_hz)) {
            return Err(ScheduleError::FrameRate(frame_rate_hz));
        }
        if perception_latency_ms > MAX_PERCEPTION_LATENCY_MS {
            return Err(ScheduleError::Latency(perception_latency_ms));
        }
        Ok(Schedule {
            layout_version: LAYOUT_VERSION,
            clock: clock as u32,
            tick_ns: TICK_NS,
            frame_rate_hz,
            perception_latency_ns: perception_latency_ms * NS_PER_MS,
        })
    }

    /// The clock; `None` for a value this layout does not define.
    pub fn clock(&self) -> Option<Clock> {
        Clock::from_u32(self.clock)
    }

    /// True in lockstep.
    pub fn lockstep(&self) -> bool {
        self.clock() == Some(Clock::Lockstep)
    }

    /// Robot time of `tick`, ns.
    pub fn time_ns(&self, tick: u64) -> u64 {
        tick * self.tick_ns
    }

    /// Frame period, ms (16.67 at 60 Hz).
    pub fn frame_period_ms(&self) -> f64 {
        1000.0 / self.frame_rate_hz
    }

    /// The tick at which frame `k` is exposed.
    pub fn frame_tick(&self, k: u64) -> u64 {
        (k as f64 * self.frame_period_ms()).round() as u64
    }

    /// Perception latency in whole ticks.
    pub fn latency_ticks(&self) -> u64 {
        self.perception_latency_ns / self.tick_ns
    }

    /// The tick within which the estimate of a frame exposed at
    /// `capture_tick` is published; the controller uses it from the next
    /// tick on. In lockstep the simulator has it in hand by then.
    pub fn estimate_due_tick(&self, capture_tick: u64) -> u64 {
        capture_tick + self.latency_ticks()
    }

    /// The tick at which a frame exposed at `capture_tick` is handed to
    /// perception: at once in lockstep (its latency is the due tick), after
    /// the camera's latency in real time (perception's own time adds to it).
    pub fn frame_handover_tick(&self, capture_tick: u64) -> u64 {
        if self.lockstep() {
            capture_tick
        } else {
            self.estimate_due_tick(capture_tick)
        }
    }

    /// May the controller use, at robot time `now_ns`, an estimate of a frame
    /// captured at `capture_ns` that has arrived? In lockstep only once it is
    /// due, so that a run does not depend on how fast perception was; in
    /// real time as soon as it is there.
    pub fn estimate_usable(&self, capture_ns: u64, now_ns: u64) -> bool {
        !self.lockstep() || capture_ns.saturating_add(self.perception_latency_ns) < now_ns
    }
}

impl Validate for Schedule {
    fn validate(&self) -> Result<(), InvalidSample> {
        if self.layout_version != LAYOUT_VERSION {
            return Err(InvalidSample::LayoutVersion {
                found: self.layout_version,
            });
        }
        self.clock().ok_or(InvalidSample::Undefined("clock"))?;
        if self.tick_ns != TICK_NS {
            return Err(InvalidSample::OutOfRange("tick_ns"));
        }
        if !(self.frame_rate_hz.is_finite() && (1.0..=1000.0).contains(&self.frame_rate_hz)) {
            return Err(InvalidSample::OutOfRange("frame_rate_hz"));
        }
        if self.perception_latency_ns > MAX_PERCEPTION_LATENCY_MS * NS_PER_MS {
            return Err(InvalidSample::OutOfRange("perception_latency_ns"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_at_60_hz_land_on_rounded_ticks_works() {
        let s = Schedule::new(Clock::Lockstep, 60.0, 25).unwrap();
        let ticks: Vec<u64> = (0..4).map(|k| s.frame_tick(k)).collect();
        assert_eq!(ticks, [0, 17, 33, 50]);
        assert_eq!(s.estimate_due_tick(17), 42);
        assert_eq!(s.frame_handover_tick(17), 17);
    }

    #[test]
    fn lockstep_estimate_usable_only_after_due_tick_works() {
        let s = Schedule::new(Clock::Lockstep, 60.0, 25).unwrap();
        let capture = s.time_ns(17);
        assert!(!s.estimate_usable(capture, s.time_ns(42)));
        assert!(s.estimate_usable(capture, s.time_ns(43)));
        let r = Schedule::new(Clock::Realtime, 60.0, 25).unwrap();
        assert!(r.estimate_usable(capture, s.time_ns(18)));
        assert_eq!(r.frame_handover_tick(17), 42);
    }

    #[test]
    fn schedule_out_of_range_fails() {
        assert_eq!(
            Schedule::new(Clock::Lockstep, 0.5, 25),
            Err(ScheduleError::FrameRate(0.5))
        );
        assert!(Schedule::new(Clock::Lockstep, f64::NAN, 25).is_err());
        assert_eq!(
            Schedule::new(Clock::Realtime, 60.0, 5_000),
            Err(ScheduleError::Latency(5_000))
        );
        let mut s = Schedule::new(Clock::Lockstep, 60.0, 25).unwrap();
        assert_eq!(s.validate(), Ok(()));
        s.clock = 9;
        assert_eq!(s.validate(), Err(InvalidSample::Undefined("clock")));
        s.clock = 1;
        s.tick_ns = 2 * TICK_NS;
        assert_eq!(s.validate(), Err(InvalidSample::OutOfRange("tick_ns")));
    }
}
