//! `LevelFilter`: level, foam top and rate from the last camera frames.
//!
//! Perception is slow (30-60 Hz), late (tens of ms) and noisy (a pixel row is
//! about 0.3 % of a cup). The filter keeps the newest estimates in a fixed
//! ring ordered by capture time and fits a least-squares line over the last
//! `window` of them: the line's value at the newest capture is the level, its
//! slope the rate. Between frames the controller predicts the level at the
//! present tick from that line, which also undoes the perception latency.
//!
//! Levels are fractions of the container height, rates fractions per
//! second; nothing here knows millilitres.

use crate::level_estimator::LevelNow;
use shared_types::NS_PER_MS;

/// Estimates the ring holds: a 0.3 s window at 60 Hz needs 18, a 1 s
/// window 60; older ones are dropped as new ones come.
pub const LEVEL_FILTER_CAPACITY: usize = 64;

const NS_PER_S: f64 = 1e9;

/// One accepted estimate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sample {
    capture_time_ns: u64,
    liquid_level: f64,
    foam_top_level: f64,
}

/// The line fitted through the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelFit {
    /// Capture time of the newest estimate, robot clock, ns.
    pub capture_time_ns: u64,
    /// Fitted liquid level at that time, fraction of container height.
    pub liquid_level: f64,
    /// Fitted foam top at that time, fraction of container height.
    pub foam_top_level: f64,
    /// Slope of the liquid level, fraction of container height per second.
    pub rate_per_s: f64,
    /// Slope of the foam top, fraction of container height per second.
    pub foam_rate_per_s: f64,
    /// Estimates in the window.
    pub samples: usize,
}

impl LevelFit {
    /// Liquid level extrapolated to `now_ns`. A falling rate is read as
    /// noise (liquid does not leave the cup during a pour), so only a rising
    /// one is extrapolated: the prediction never lags the truth because of it.
    pub fn liquid_at(&self, now_ns: u64) -> f64 {
        self.liquid_level + self.rate_per_s.max(0.0) * self.age_s(now_ns)
    }

    /// Foam top extrapolated to `now_ns` the same way, never below the liquid.
    pub fn foam_top_at(&self, now_ns: u64) -> f64 {
        let foam = self.foam_top_level + self.foam_rate_per_s.max(0.0) * self.age_s(now_ns);
        foam.max(self.liquid_at(now_ns))
    }

    /// The levels at `now_ns` as the controller acts on them.
    pub fn now(&self, now_ns: u64) -> LevelNow {
        LevelNow {
            capture_time_ns: self.capture_time_ns,
            liquid_level: self.liquid_at(now_ns),
            foam_top_level: self.foam_top_at(now_ns),
            rate_per_s: self.rate_per_s,
            foam_rate_per_s: self.foam_rate_per_s,
            liquid_at_capture: self.liquid_level,
            samples: self.samples,
        }
    }

    fn age_s(&self, now_ns: u64) -> f64 {
        now_ns.saturating_sub(self.capture_time_ns) as f64 / NS_PER_S
    }
}

/// Least-squares level filter over a fixed ring of estimates.
#[derive(Debug, Clone)]
pub struct LevelFilter {
    window_ns: u64,
    ring: [Sample; LEVEL_FILTER_CAPACITY],
    /// Index of the newest sample.
    newest: usize,
    len: usize,
    newest_seq: Option<u64>,
    fit: Option<LevelFit>,
    /// High outliers refused in a row (see `push`).
    high: HighOutliers,
}

/// An estimate further than this from the fit's prediction (fraction of
/// container height) is an outlier: perception misread one frame (the
/// stream, a splash). A level cannot jump that far in one frame period.
pub const OUTLIER_LEVEL: f64 = 0.06;
/// Outliers refused in a row, all agreeing with each other, before the
/// filter believes them (the level really is elsewhere: the fit starts
/// again). Outliers that disagree are refused for good, and the estimate
/// ages toward the controller's deadline.
pub const OUTLIERS_BEFORE_RESTART: u32 = 3;

/// High outliers refused in a row, and the newest of them: a level that
/// jumped up for real shows as [`OUTLIERS_BEFORE_RESTART`] of them that
/// agree with each other (within [`OUTLIER_LEVEL`]). Shared by the
/// least-squares filter and the level estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HighOutliers {
    in_row: u32,
    levels: [f64; OUTLIERS_BEFORE_RESTART as usize],
}

impl HighOutliers {
    pub(crate) const fn new() -> HighOutliers {
        HighOutliers {
            in_row: 0,
            levels: [0.0; OUTLIERS_BEFORE_RESTART as usize],
        }
    }

    /// Refuses `level` as a high outlier; true when it and the ones
    /// before it agree: the level is really there, start again on it.
    pub(crate) fn refuse(&mut self, level: f64) -> bool {
        self.levels.rotate_left(1);
        self.levels[self.levels.len() - 1] = level;
        self.in_row += 1;
        self.in_row >= OUTLIERS_BEFORE_RESTART
            && self
                .levels
                .iter()
                .all(|v| (v - level).abs() <= OUTLIER_LEVEL)
    }

    /// A level was taken: the streak is over.
    pub(crate) fn clear(&mut self) {
        self.in_row = 0;
    }
}

impl LevelFilter {
    /// An empty filter fitting over the last `window_ms` of capture time.
    pub fn new(window_ms: u64) -> LevelFilter {
        LevelFilter {
            window_ns: window_ms.saturating_mul(NS_PER_MS),
            ring: [Sample::default(); LEVEL_FILTER_CAPACITY],
            newest: 0,
            len: 0,
            newest_seq: None,
            fit: None,
            high: HighOutliers::new(),
        }
    }

    /// Forgets every estimate.
    pub fn clear(&mut self) {
        self.len = 0;
        self.newest_seq = None;
        self.fit = None;
    }

    /// Adds the estimate of frame `frame_seq`; `false` (and nothing changes)
    /// when it is not newer than the newest one, by sequence or capture time.
    pub fn push(
        &mut self,
        frame_seq: u64,
        capture_time_ns: u64,
        liquid_level: f64,
        foam_top_level: f64,
    ) -> bool {
        if let Some(last) = self.newest_seq {
            if frame_seq <= last || capture_time_ns < self.ring[self.newest].capture_time_ns {
                return false;
            }
        }
        if let Some(fit) = self.fit {
            let predicted = fit.liquid_at(capture_time_ns);
            if liquid_level < predicted - OUTLIER_LEVEL {
                // While pouring a level never drops: a low outlier is a
                // misread, however often it repeats (a container that went
                // away is the container check's business, not this one's).
                self.newest_seq = Some(frame_seq);
                return false;
            }
            if liquid_level > predicted + OUTLIER_LEVEL {
                if !self.high.refuse(liquid_level) {
                    self.newest_seq = Some(frame_seq);
                    return false;
                }
                self.len = 0;
            }
        }
        self.high.clear();
        self.newest = if self.len == 0 {
            0
        } else {
            (self.newest + 1) % LEVEL_FILTER_CAPACITY
        };
        self.ring[self.newest] = Sample {
            capture_time_ns,
            liquid_level,
            foam_top_level: foam_top_level.max(liquid_level),
        };
        self.len = (self.len + 1).min(LEVEL_FILTER_CAPACITY);
        self.newest_seq = Some(frame_seq);
        self.fit = Some(self.refit());
        true
    }

    /// The current fit; `None` before the first estimate.
    pub fn fit(&self) -> Option<LevelFit> {
        self.fit
    }

    /// Sequence number of the newest estimate.
    pub fn newest_seq(&self) -> Option<u64> {
        self.newest_seq
    }

    fn refit(&self) -> LevelFit {
        let newest = self.ring[self.newest];
        // Sums over the window, time relative to the newest capture (s).
        let (mut n, mut st, mut stt, mut sy, mut sty, mut sf, mut stf) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut count = 0;
        for back in 0..self.len {
            let i = (self.newest + LEVEL_FILTER_CAPACITY - back) % LEVEL_FILTER_CAPACITY;
            let s = self.ring[i];
            let age_ns = newest.capture_time_ns - s.capture_time_ns;
            if age_ns > self.window_ns {
                break;
            }
            let t = -(age_ns as f64) / NS_PER_S;
            n += 1.0;
            st += t;
            stt += t * t;
            sy += s.liquid_level;
            sty += t * s.liquid_level;
            sf += s.foam_top_level;
            stf += t * s.foam_top_level;
            count += 1;
        }
        let denom = n * stt - st * st;
        // Samples closer together than ~1 ms carry no slope information.
        let (rate, foam_rate) = if count >= 2 && denom > n * n * 1e-6 {
            ((n * sty - st * sy) / denom, (n * stf - st * sf) / denom)
        } else {
            (0.0, 0.0)
        };
        let (liquid, foam) = if count >= 2 {
            ((sy - rate * st) / n, (sf - foam_rate * st) / n)
        } else {
            (newest.liquid_level, newest.foam_top_level)
        };
        LevelFit {
            capture_time_ns: newest.capture_time_ns,
            liquid_level: liquid,
            foam_top_level: foam.max(liquid),
            rate_per_s: rate,
            foam_rate_per_s: foam_rate,
            samples: count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_filter_fits_a_line_works() {
        let mut f = LevelFilter::new(300);
        // 0.2 + 0.05/s, frames every 16.7 ms.
        for k in 0..40u64 {
            let t_ns = 1_000_000_000 + k * 16_700_000;
            let level = 0.2 + 0.05 * (k as f64 * 0.0167);
            assert!(f.push(k + 1, t_ns, level, level + 0.1));
        }
        let fit = f.fit().unwrap();
        assert!((fit.rate_per_s - 0.05).abs() < 1e-9, "{fit:?}");
        assert!((fit.liquid_level - (0.2 + 0.05 * 39.0 * 0.0167)).abs() < 1e-9);
        assert!((fit.foam_top_level - fit.liquid_level - 0.1).abs() < 1e-9);
        // 0.3 s window at 16.7 ms: 18 frames.
        assert_eq!(fit.samples, 18);
        let later = fit.capture_time_ns + 100_000_000;
        assert!((fit.liquid_at(later) - fit.liquid_level - 0.005).abs() < 1e-9);
    }

    #[test]
    fn level_filter_old_frame_fails() {
        let mut f = LevelFilter::new(300);
        assert!(f.push(5, 100, 0.3, 0.3));
        assert!(!f.push(5, 200, 0.9, 0.9));
        assert!(!f.push(4, 300, 0.9, 0.9));
        assert!(!f.push(6, 50, 0.9, 0.9));
        assert_eq!(f.fit().unwrap().liquid_level, 0.3);
        assert_eq!(f.newest_seq(), Some(5));
    }

    #[test]
    fn level_filter_ring_wraps_works() {
        let mut f = LevelFilter::new(10_000);
        for k in 0..(3 * LEVEL_FILTER_CAPACITY as u64) {
            f.push(k + 1, k * 10_000_000, 0.5, 0.5);
        }
        let fit = f.fit().unwrap();
        assert_eq!(fit.samples, LEVEL_FILTER_CAPACITY);
        assert!((fit.liquid_level - 0.5).abs() < 1e-12);
        assert!(fit.rate_per_s.abs() < 1e-9);
    }

    #[test]
    fn level_filter_falling_rate_is_not_extrapolated_works() {
        let mut f = LevelFilter::new(300);
        f.push(1, 0, 0.5, 0.5);
        f.push(2, 20_000_000, 0.49, 0.49);
        let fit = f.fit().unwrap();
        assert!(fit.rate_per_s < 0.0);
        assert_eq!(fit.liquid_at(1_000_000_000), fit.liquid_level);
    }
}
