//! The process loop's own per-tick work never allocates: the cycle's
//! statistics (recording and the status summary) and the estimates held
//! until the schedule lets them be used, counted by a global allocator
//! over 60 s of ticks.

use rt_control::{CycleStats, PendingEstimates};
use shared_types::{Clock, LevelEstimate, Schedule, NS_PER_MS};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS_COUNTED: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // const-initialised and without a destructor: safe to read inside the
    // allocator, it never allocates itself.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS_COUNTED.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn cycle_bookkeeping_never_allocates_works() {
    let mut stats = CycleStats::new().expect("histograms");
    let schedule = Schedule::new(Clock::Lockstep, 60.0, 25).expect("schedule");
    let mut pending = PendingEstimates::new();
    let mut used = None;
    COUNTING.with(|c| c.set(true));
    for tick in 0..60_000u64 {
        let now_ns = tick * NS_PER_MS;
        if tick.is_multiple_of(17) {
            pending.push(LevelEstimate::empty(tick / 17, now_ns));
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
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCATIONS_COUNTED.load(Ordering::Relaxed), 0);
    assert!(stats.timing().compute_max_us > 1_000.0);
}
