//! Estimates that have arrived but that the schedule does not yet let the
//! controller use.
//!
//! In lockstep perception works on a frame while the simulator ticks on, so
//! an estimate may arrive before the tick it is due: the controller must
//! see it at its due tick, not at whichever tick perception happened to
//! finish, or a run would depend on the machine's speed. In real time (and
//! on the robot) an estimate is usable as soon as it arrives.
//!
//! A fixed ring, allocated with the controller: pushing into a full ring
//! drops the oldest estimate (a newer one supersedes it anyway) and says so.

use shared_types::{LevelEstimate, Schedule};

/// Estimates held at most: in lockstep one or two frames are under way
/// (latency 25 ms at 60 Hz); more means perception ran far ahead.
pub const PENDING_CAPACITY: usize = 8;

/// Arrived estimates, oldest first, waiting until they are usable.
#[derive(Debug, Clone)]
pub struct PendingEstimates {
    ring: [Option<LevelEstimate>; PENDING_CAPACITY],
    /// Index of the oldest held estimate.
    head: usize,
    len: usize,
}

impl Default for PendingEstimates {
    fn default() -> Self {
        PendingEstimates::new()
    }
}

impl PendingEstimates {
    /// An empty ring.
    pub const fn new() -> PendingEstimates {
        PendingEstimates {
            ring: [None; PENDING_CAPACITY],
            head: 0,
            len: 0,
        }
    }

    /// Estimates held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Holds `estimate` (validated, in sequence). Returns `false` when the
    /// ring was full and its oldest estimate was dropped to make room.
    pub fn push(&mut self, estimate: LevelEstimate) -> bool {
        let mut kept_all = true;
        if self.len == PENDING_CAPACITY {
            self.head = (self.head + 1) % PENDING_CAPACITY;
            self.len -= 1;
            kept_all = false;
        }
        self.ring[(self.head + self.len) % PENDING_CAPACITY] = Some(estimate);
        self.len += 1;
        kept_all
    }

    /// Removes every estimate `schedule` lets the controller use at robot
    /// time `now_ns` and returns the newest of them. Estimates are in
    /// arrival order; one not yet usable holds back those behind it (they
    /// are newer frames, due later). Without a schedule (none published)
    /// everything is usable at once, as in real time.
    pub fn take_usable(
        &mut self,
        schedule: Option<&Schedule>,
        now_ns: u64,
    ) -> Option<LevelEstimate> {
        let mut newest = None;
        while self.len > 0 {
            let Some(oldest) = self.ring[self.head] else {
                break;
            };
            let usable = schedule.is_none_or(|s| s.estimate_usable(oldest.capture_time_ns, now_ns));
            if !usable {
                break;
            }
            self.ring[self.head] = None;
            self.head = (self.head + 1) % PENDING_CAPACITY;
            self.len -= 1;
            newest = Some(oldest);
        }
        newest
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{Clock, NS_PER_MS};

    fn at(seq: u64, capture_ms: u64) -> LevelEstimate {
        LevelEstimate::empty(seq, capture_ms * NS_PER_MS)
    }

    #[test]
    fn lockstep_estimate_waits_for_its_due_tick_works() {
        let s = Schedule::new(Clock::Lockstep, 60.0, 25).unwrap();
        let mut pending = PendingEstimates::new();
        pending.push(at(1, 17));
        pending.push(at(2, 33));
        // Frame 1 is due within tick 42: usable from 43 on.
        assert_eq!(pending.take_usable(Some(&s), 42 * NS_PER_MS), None);
        let got = pending.take_usable(Some(&s), 43 * NS_PER_MS);
        assert_eq!(got.map(|e| e.frame_seq), Some(1));
        assert_eq!(pending.len(), 1);
        // Long after both are due: the newest comes out.
        pending.push(at(3, 50));
        let got = pending.take_usable(Some(&s), 200 * NS_PER_MS);
        assert_eq!(got.map(|e| e.frame_seq), Some(3));
        assert!(pending.is_empty());
    }

    #[test]
    fn realtime_or_no_schedule_estimate_usable_at_once_works() {
        let s = Schedule::new(Clock::Realtime, 60.0, 25).unwrap();
        let mut pending = PendingEstimates::new();
        pending.push(at(1, 17));
        let got = pending.take_usable(Some(&s), 18 * NS_PER_MS);
        assert_eq!(got.map(|e| e.frame_seq), Some(1));
        pending.push(at(2, 33));
        let got = pending.take_usable(None, 0);
        assert_eq!(got.map(|e| e.frame_seq), Some(2));
    }

    #[test]
    fn full_ring_drops_oldest_fails() {
        let s = Schedule::new(Clock::Lockstep, 60.0, 25).unwrap();
        let mut pending = PendingEstimates::new();
        for seq in 0..PENDING_CAPACITY as u64 {
            assert!(pending.push(at(seq, seq)));
        }
        assert!(!pending.push(at(99, 99)));
        assert_eq!(pending.len(), PENDING_CAPACITY);
        // The oldest left is seq 1; seq 0 was dropped.
        let got = pending.take_usable(Some(&s), 27 * NS_PER_MS);
        assert_eq!(got.map(|e| e.frame_seq), Some(1));
    }
}
