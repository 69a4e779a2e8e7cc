//! The process loop's own per-tick work never allocates: the estimate
//! gate (passing and refusing), the cycle's statistics (recording and the
//! status summary) and the estimates held until the schedule lets them be
//! used, counted by a global allocator over 60 s of ticks.

use rt_control::estimate_gate::{EstimateGate, GateLimits};
use rt_control::{CycleStats, PendingEstimates};
use shared_types::{Clock, LevelEstimate, Schedule, NS_PER_MS};

mod counting;

#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

#[test]
fn cycle_bookkeeping_never_allocates_works() {
    let mut stats = CycleStats::new().expect("histograms");
    let schedule = Schedule::new(Clock::Lockstep, 60.0, 25).expect("schedule");
    let limits = GateLimits {
        frame_period_ns: (schedule.frame_period_ms() * 1e6) as u64,
        deadline_ns: 150 * NS_PER_MS,
    };
    let mut gate = EstimateGate::<u8>::new();
    let mut pending = PendingEstimates::new();
    let mut used = None;
    let mut refused = 0;
    counting::counted(|| {
        for tick in 0..60_000u64 {
            let now_ns = tick * NS_PER_MS;
            if tick.is_multiple_of(17) {
                let e = LevelEstimate::empty(tick / 17, now_ns);
                // A second publisher now and then: refused, named, never
                // allocating either.
                let from = u8::from(tick % 1_000 == 0 && tick > 0);
                match gate.check(&e, from, now_ns, limits) {
                    Ok(()) => {
                        pending.push(e);
                    }
                    Err(_) => refused += 1,
                }
            }
            if tick.is_multiple_of(20_000) {
                gate.new_request();
            }
            if let Some(e) = pending.take_usable(Some(&schedule), now_ns) {
                used = Some(e);
            }
            // Wild values too: they saturate, never grow a histogram.
            stats.tick(
                1_000 + (tick % 7) * 300 + tick * 1_000_000 * u64::from(tick == 5),
                Some(1_000_000),
            );
            stats.robot_lost((tick % 50 == 0) as u32);
            if let Some(e) = used {
                stats.estimate_age(now_ns.saturating_sub(e.capture_time_ns));
            }
            if tick.is_multiple_of(10) {
                std::hint::black_box(stats.timing());
            }
        }
    });
    assert_eq!(counting::allocations(), 0);
    assert!(stats.timing().compute_max_us > 1_000.0);
    assert!(refused > 0, "the gate refused nothing");
}
