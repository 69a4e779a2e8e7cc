//! `Frames`: what perception has shown so far. Takes each new estimate in
//! once, keeps the newest frame's kind and the runs of frames without a
//! container or with an opaque one, and feeds valid levels to the
//! [`LevelEstimator`] and the [`LevelFilter`]; the controller acts on the
//! one its `level_source` names.

use crate::config::{ControllerConfig, LevelSource};
use crate::level_estimator::{LevelEstimator, LevelNow};
use crate::level_filter::{LevelFilter, LevelFit};
use shared_types::{LevelEstimate, NS_PER_MS};

/// What the newest camera frame showed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FrameKind {
    /// No frame yet.
    None,
    /// A transparent container with a valid level.
    Valid,
    NoContainer,
    Opaque,
    /// A transparent container without a valid level (no reference yet).
    NoLevel,
}

#[derive(Debug, Clone)]
pub(super) struct Frames {
    source: LevelSource,
    estimator: LevelEstimator,
    filter: LevelFilter,
    newest_seq: Option<u64>,
    newest_capture_ns: Option<u64>,
    newest_kind: FrameKind,
    /// The newest estimate the level source took.
    last_valid: Option<LevelEstimate>,
    /// Capture time of the newest estimate that shows perception alive:
    /// taken, refused only because the can had not poured yet, or unsure
    /// (`FrameVerdict::Unsure`) a while.
    last_alive_ns: Option<u64>,
    /// The same, unsure frames left out: the levels may be acted on.
    last_fresh_ns: Option<u64>,
    /// Capture time of the first frame of the current run without container.
    absent_since_ns: Option<u64>,
    /// Capture time of the first frame of the current run of opaque frames.
    opaque_since_ns: Option<u64>,
}

impl Frames {
    /// Nothing seen yet.
    pub fn new(config: &ControllerConfig) -> Frames {
        Frames {
            source: config.level_source,
            estimator: LevelEstimator::new(config.estimator, config.can),
            filter: LevelFilter::new(config.filter_window_ms),
            newest_seq: None,
            newest_capture_ns: None,
            newest_kind: FrameKind::None,
            last_valid: None,
            last_alive_ns: None,
            last_fresh_ns: None,
            absent_since_ns: None,
            opaque_since_ns: None,
        }
    }

    /// The present tick, with the can commanded to `tilt_cmd_rad` since the
    /// last one: the estimator predicts its levels to it.
    pub fn tick(&mut self, now: u64, tilt_cmd_rad: f64) {
        self.estimator.tick(now, tilt_cmd_rad);
    }

    /// A new pour: the estimator's can model starts full.
    pub fn new_pour(&mut self) {
        self.estimator.new_pour();
    }

    /// Takes a frame in if it is new (a higher `frame_seq`); valid levels go
    /// to the estimator and the filter. A lower `frame_seq` captured after
    /// the newest frame is a restarted perception: both start again from
    /// it, so a perception restart never blocks the controller.
    pub fn ingest(&mut self, e: &LevelEstimate) {
        let restarted = self.newest_seq.is_some_and(|seq| e.frame_seq < seq)
            && self
                .newest_capture_ns
                .is_some_and(|c| e.capture_time_ns > c);
        if restarted {
            self.filter.clear();
            self.estimator.clear();
        } else if self.newest_seq.is_some_and(|seq| e.frame_seq <= seq) {
            return;
        }
        self.newest_seq = Some(e.frame_seq);
        self.newest_capture_ns = Some(e.capture_time_ns);
        let kind = if !e.container_present {
            FrameKind::NoContainer
        } else if !e.container_transparent {
            FrameKind::Opaque
        } else if !e.level_valid() {
            FrameKind::NoLevel
        } else {
            FrameKind::Valid
        };
        self.newest_kind = kind;
        if kind == FrameKind::NoContainer {
            self.absent_since_ns.get_or_insert(e.capture_time_ns);
        } else {
            self.absent_since_ns = None;
        }
        if kind == FrameKind::Opaque {
            self.opaque_since_ns.get_or_insert(e.capture_time_ns);
        } else {
            self.opaque_since_ns = None;
        }
        if kind == FrameKind::Valid {
            let (liquid, foam) = (f64::from(e.liquid_level), f64::from(e.foam_top_level));
            let fitted = self
                .filter
                .push(e.frame_seq, e.capture_time_ns, liquid, foam);
            let verdict =
                self.estimator
                    .frame(e.capture_time_ns, liquid, foam, f64::from(e.confidence));
            let (taken, alive, fresh) = match self.source {
                LevelSource::Estimator => (verdict.taken(), verdict.alive(), verdict.fresh()),
                LevelSource::Fit => (fitted, fitted, fitted),
            };
            if taken {
                self.last_valid = Some(*e);
            }
            if alive {
                self.last_alive_ns = Some(e.capture_time_ns);
            }
            if fresh {
                self.last_fresh_ns = Some(e.capture_time_ns);
            }
        }
    }

    /// The levels at `now` from the level source; `None` before the first
    /// valid frame (or since a perception restart).
    pub fn level(&self, now: u64) -> Option<LevelNow> {
        match self.source {
            LevelSource::Estimator => self.estimator.now(),
            LevelSource::Fit => self.filter.fit().map(|fit| fit.now(now)),
        }
    }

    /// The level filter's current fit.
    pub fn fit(&self) -> Option<LevelFit> {
        self.filter.fit()
    }

    /// The level estimator.
    pub fn estimator(&self) -> &LevelEstimator {
        &self.estimator
    }

    /// What the newest frame showed.
    pub fn newest_kind(&self) -> FrameKind {
        self.newest_kind
    }

    /// Capture time of the newest frame, valid or not.
    pub fn newest_capture_ns(&self) -> Option<u64> {
        self.newest_capture_ns
    }

    /// Since when the frames show no container (`None`: the newest shows one).
    pub fn absent_since_ns(&self) -> Option<u64> {
        self.absent_since_ns
    }

    /// Since when the frames show an opaque container.
    pub fn opaque_since_ns(&self) -> Option<u64> {
        self.opaque_since_ns
    }

    /// The newest estimate the filter took (the status's levels).
    pub fn last_valid(&self) -> Option<LevelEstimate> {
        self.last_valid
    }

    /// Age of the newest estimate that showed perception alive (taken,
    /// refused only because the can had not poured, or unsure a while:
    /// [`crate::level_estimator::FrameVerdict::alive`]),
    /// ns; `None` if no valid one ever arrived.
    pub fn valid_age_ns(&self, now: u64) -> Option<u64> {
        self.last_valid?;
        self.last_alive_ns.map(|t| now.saturating_sub(t))
    }

    /// The newest estimate the levels may be acted on (alive, not unsure)
    /// is at most `fresh_ms` old.
    pub fn fresh(&self, now: u64, fresh_ms: u64) -> bool {
        self.last_valid.is_some()
            && self
                .last_fresh_ns
                .is_some_and(|t| now.saturating_sub(t) <= fresh_ms * NS_PER_MS)
    }

    /// Perception saw foam too thin to see the liquid under it (it then
    /// reports both levels at the foam's top).
    pub fn thin_head_seen(&self) -> bool {
        self.last_valid
            .is_some_and(|e| e.foam_seen() && e.foam_top_level <= e.liquid_level)
    }
}
