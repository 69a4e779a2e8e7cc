//! `EstimateGate`: every estimate that arrives is checked here before the
//! controller may use it, and a refused one is named as a [`Fault`], in
//! this order: its fields (layout, NaN, range), who sent it (one publisher
//! per request), its frame sequence, its capture time against the robot's
//! present (from the future, too old on arrival), and the rate it comes at
//! against the camera's. Plain data, no allocation; the IPC loop feeds it.

use shared_types::{Fault, LevelEstimate, SequenceCheck, Validate, NS_PER_MS};

/// An estimate's capture time may lead the robot's present by this much
/// (the tick the frame was exposed in), ns.
const FUTURE_SLACK_NS: u64 = NS_PER_MS;
/// More than this many estimates within [`FLOOD_WINDOW_FRAMES`] frame
/// periods is a flood: perception answers each frame once, and a late one
/// catches up on at most the camera's two buffered frames.
const FLOOD_COUNT: usize = 8;
/// The window the flood count is over, in frame periods.
const FLOOD_WINDOW_FRAMES: u64 = 3;

/// Checks arriving estimates; generic over the publisher's identity (the
/// iceoryx2 publisher id in the process, a number in tests).
#[derive(Debug, Clone)]
pub struct EstimateGate<P> {
    sequence: SequenceCheck,
    /// The publisher this request's estimates come from.
    publisher: Option<P>,
    /// Robot clock at the last [`FLOOD_COUNT`] arrivals, a ring.
    arrivals_ns: [u64; FLOOD_COUNT],
    arrived: usize,
}

/// The limits an estimate is checked against, from the cell's schedule and
/// the controller's configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateLimits {
    /// The camera's frame period, ns.
    pub frame_period_ns: u64,
    /// Older than this on arrival is too old (the controller's
    /// `estimate_deadline_ms`), ns.
    pub deadline_ns: u64,
}

impl<P: Copy + PartialEq> Default for EstimateGate<P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<P: Copy + PartialEq> EstimateGate<P> {
    pub fn new() -> Self {
        EstimateGate {
            sequence: SequenceCheck::new(),
            publisher: None,
            arrivals_ns: [0; FLOOD_COUNT],
            arrived: 0,
        }
    }

    /// A new request: whoever publishes next is this request's perception
    /// (a perception restarted between pours is welcome).
    pub fn new_request(&mut self) {
        self.publisher = None;
    }

    /// Checks `estimate` from `publisher`, arriving at robot time `now_ns`.
    /// `Ok` when the controller may use it; else the fault it stands for
    /// (the estimate is then not used).
    pub fn check(
        &mut self,
        estimate: &LevelEstimate,
        publisher: P,
        now_ns: u64,
        limits: GateLimits,
    ) -> Result<(), Fault> {
        estimate.validate().map_err(Fault::of_estimate)?;
        // Who sent it before what it says: a second publisher's estimates
        // also break the first one's sequence.
        match self.publisher {
            Some(p) if p != publisher => return Err(Fault::SecondEstimatePublisher),
            Some(_) => {}
            None => self.publisher = Some(publisher),
        }
        self.sequence
            .accept(estimate.frame_seq)
            .map_err(Fault::of_estimate)?;
        if estimate.capture_time_ns > now_ns.saturating_add(FUTURE_SLACK_NS) {
            return Err(Fault::EstimateFromFuture);
        }
        if now_ns.saturating_sub(estimate.capture_time_ns) > limits.deadline_ns {
            return Err(Fault::EstimateTooOld);
        }
        let oldest = self.arrivals_ns[self.arrived % FLOOD_COUNT];
        self.arrivals_ns[self.arrived % FLOOD_COUNT] = now_ns;
        self.arrived += 1;
        if self.arrived > FLOOD_COUNT
            && now_ns.saturating_sub(oldest) < FLOOD_WINDOW_FRAMES * limits.frame_period_ns
        {
            return Err(Fault::EstimateFlood);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::LAYOUT_VERSION;

    const PERIOD_NS: u64 = 16_666_667;
    const LIMITS: GateLimits = GateLimits {
        frame_period_ns: PERIOD_NS,
        deadline_ns: 150 * NS_PER_MS,
    };

    fn estimate(seq: u64) -> LevelEstimate {
        LevelEstimate::seen(seq, seq * PERIOD_NS, 0.3, 0.3)
    }

    /// Estimate `seq` arriving 25 ms after its capture.
    fn arrive(gate: &mut EstimateGate<u8>, e: &LevelEstimate, from: u8) -> Result<(), Fault> {
        gate.check(e, from, e.capture_time_ns + 25 * NS_PER_MS, LIMITS)
    }

    #[test]
    fn gate_passes_one_estimate_per_frame_works() {
        let mut gate = EstimateGate::new();
        for seq in 1..1000 {
            assert_eq!(arrive(&mut gate, &estimate(seq), 1), Ok(()));
        }
    }

    #[test]
    fn gate_passes_a_late_perception_catching_up_works() {
        let mut gate = EstimateGate::new();
        for seq in 1..100 {
            // Every tenth frame, two arrive in the same tick.
            let now = (seq / 2) * 2 * PERIOD_NS + 40 * NS_PER_MS;
            assert_eq!(gate.check(&estimate(seq), 1, now, LIMITS), Ok(()));
        }
    }

    #[test]
    fn gate_names_each_bad_estimate_fails() {
        let mut gate = EstimateGate::new();
        assert_eq!(arrive(&mut gate, &estimate(10), 1), Ok(()));
        let nan = LevelEstimate {
            liquid_level: f32::NAN,
            ..estimate(11)
        };
        assert_eq!(arrive(&mut gate, &nan, 1), Err(Fault::EstimateNotFinite));
        let negative = LevelEstimate {
            liquid_level: -0.2,
            ..estimate(12)
        };
        assert_eq!(
            arrive(&mut gate, &negative, 1),
            Err(Fault::EstimateOutOfRange)
        );
        let layout = LevelEstimate {
            layout_version: LAYOUT_VERSION + 1,
            ..estimate(13)
        };
        assert_eq!(arrive(&mut gate, &layout, 1), Err(Fault::EstimateLayout));
        assert_eq!(
            arrive(&mut gate, &estimate(9), 1),
            Err(Fault::EstimateOutOfSequence)
        );
        assert_eq!(
            arrive(&mut gate, &estimate(10), 1),
            Err(Fault::EstimateOutOfSequence)
        );
        let e = estimate(20);
        assert_eq!(
            gate.check(&e, 1, e.capture_time_ns - 5 * NS_PER_MS, LIMITS),
            Err(Fault::EstimateFromFuture)
        );
        let e = estimate(21);
        assert_eq!(
            gate.check(&e, 1, e.capture_time_ns + 400 * NS_PER_MS, LIMITS),
            Err(Fault::EstimateTooOld)
        );
        assert_eq!(
            arrive(&mut gate, &estimate(22), 2),
            Err(Fault::SecondEstimatePublisher)
        );
        assert_eq!(arrive(&mut gate, &estimate(23), 1), Ok(()));
    }

    #[test]
    fn gate_flood_fails() {
        let mut gate = EstimateGate::new();
        let now = 100 * PERIOD_NS;
        let verdicts: Vec<_> = (1..=20)
            .map(|seq| {
                let e = LevelEstimate {
                    capture_time_ns: now - NS_PER_MS,
                    ..estimate(seq)
                };
                gate.check(&e, 1, now, LIMITS)
            })
            .collect();
        assert!(verdicts[..FLOOD_COUNT].iter().all(Result::is_ok));
        assert_eq!(verdicts[FLOOD_COUNT], Err(Fault::EstimateFlood));
    }

    #[test]
    fn gate_new_request_takes_a_new_publisher_works() {
        let mut gate = EstimateGate::new();
        assert_eq!(arrive(&mut gate, &estimate(1), 1), Ok(()));
        gate.new_request();
        assert_eq!(arrive(&mut gate, &estimate(2), 7), Ok(()));
        assert_eq!(
            arrive(&mut gate, &estimate(3), 1),
            Err(Fault::SecondEstimatePublisher)
        );
    }
}
