//! How the control cycle keeps time: compute time per tick, the period
//! between ticks, the age of the estimate in use, and the ticks the robot
//! did not get a command for. Recorded every tick into histograms
//! allocated once (`hdrhistogram` with fixed bounds: recording never
//! allocates), summarised into [`CycleTiming`] for the status.

use hdrhistogram::Histogram;
use shared_types::CycleTiming;

/// Longest compute time or period told apart, ns; longer ones count as
/// this (10 ms is ten missed ticks).
const LONGEST_NS: u64 = 10_000_000;
/// Oldest estimate age told apart, us (10 s: far past any deadline).
const OLDEST_AGE_US: u64 = 10_000_000;
/// Two significant digits: 1 % resolution, and a quantile read costs a
/// few microseconds (done after the command is out).
const SIGNIFICANT_DIGITS: u8 = 2;

/// Why the statistics could not be set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cannot set up the cycle's histograms")]
pub struct StatsSetupError;

/// The cycle's timing since the process started.
#[derive(Debug, Clone)]
pub struct CycleStats {
    compute_ns: Histogram<u64>,
    period_ns: Histogram<u64>,
    estimate_age_us: Histogram<u64>,
    deadline_misses: u64,
    /// The robot's lost-in-a-row count at the last tick.
    lost_in_a_row: u32,
}

impl CycleStats {
    /// Allocates every histogram, before the loop.
    pub fn new() -> Result<CycleStats, StatsSetupError> {
        let histogram = |high: u64| {
            Histogram::new_with_bounds(1, high, SIGNIFICANT_DIGITS).map_err(|_| StatsSetupError)
        };
        Ok(CycleStats {
            compute_ns: histogram(LONGEST_NS)?,
            period_ns: histogram(LONGEST_NS)?,
            estimate_age_us: histogram(OLDEST_AGE_US)?,
            deadline_misses: 0,
            lost_in_a_row: 0,
        })
    }

    /// One tick: its compute time and the period since the last tick's
    /// state arrived (`None` for the first), ns.
    pub fn tick(&mut self, compute_ns: u64, period_ns: Option<u64>) {
        self.compute_ns.saturating_record(compute_ns.max(1));
        if let Some(period) = period_ns {
            self.period_ns.saturating_record(period.max(1));
        }
    }

    /// The age of the estimate the controller used this tick, robot clock ns.
    pub fn estimate_age(&mut self, age_ns: u64) {
        self.estimate_age_us
            .saturating_record((age_ns / 1_000).max(1));
    }

    /// The robot's count of commands lost in a row, from this tick's state:
    /// every rise is a deadline the controller missed.
    pub fn robot_lost(&mut self, lost_in_a_row: u32) {
        if lost_in_a_row > self.lost_in_a_row {
            self.deadline_misses += u64::from(lost_in_a_row - self.lost_in_a_row);
        } else if lost_in_a_row > 0 && lost_in_a_row < self.lost_in_a_row {
            // The run ended and a new one began between two states.
            self.deadline_misses += u64::from(lost_in_a_row);
        }
        self.lost_in_a_row = lost_in_a_row;
    }

    /// Ticks the robot got no command for, so far.
    pub fn deadline_misses(&self) -> u64 {
        self.deadline_misses
    }

    /// The summary for the status (zeros before the first tick).
    pub fn timing(&self) -> CycleTiming {
        let us = |h: &Histogram<u64>, q: f64| h.value_at_quantile(q) as f32 / 1_000.0;
        let ms = |h: &Histogram<u64>, q: f64| h.value_at_quantile(q) as f32 / 1_000.0;
        CycleTiming {
            compute_p50_us: us(&self.compute_ns, 0.5),
            compute_p99_us: us(&self.compute_ns, 0.99),
            compute_max_us: self.compute_ns.max() as f32 / 1_000.0,
            period_p99_us: us(&self.period_ns, 0.99),
            period_max_us: self.period_ns.max() as f32 / 1_000.0,
            estimate_age_p99_ms: ms(&self.estimate_age_us, 0.99),
            estimate_age_max_ms: self.estimate_age_us.max() as f32 / 1_000.0,
            deadline_misses: u32::try_from(self.deadline_misses).unwrap_or(u32::MAX),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycle_stats_percentiles_works() {
        let mut stats = CycleStats::new().unwrap();
        assert_eq!(stats.timing(), CycleTiming::default());
        for k in 0..1000u64 {
            // 1-10 us of compute, a 1 ms period, 40 ms old estimates.
            stats.tick(1_000 + k * 9, Some(1_000_000));
            stats.estimate_age(40_000_000);
        }
        let t = stats.timing();
        assert!((t.compute_p50_us - 5.5).abs() < 0.1, "{t:?}");
        assert!((t.compute_max_us - 10.0).abs() < 0.1, "{t:?}");
        assert!((t.period_p99_us - 1000.0).abs() < 10.0, "{t:?}");
        assert!((t.estimate_age_p99_ms - 40.0).abs() < 0.5, "{t:?}");
    }

    #[test]
    fn cycle_stats_counts_lost_commands_works() {
        let mut stats = CycleStats::new().unwrap();
        for lost in [0, 1, 2, 0, 0, 3, 1, 0] {
            stats.robot_lost(lost);
        }
        // 1, 2 (two), then 3 (three), then a new run of 1: six.
        assert_eq!(stats.deadline_misses(), 6);
        assert_eq!(stats.timing().deadline_misses, 6);
    }

    #[test]
    fn cycle_stats_out_of_range_saturates_works() {
        let mut stats = CycleStats::new().unwrap();
        stats.tick(u64::MAX, Some(0));
        let t = stats.timing();
        assert!(t.compute_max_us >= 9_000.0, "{t:?}");
    }
}
