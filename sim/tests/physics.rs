//! Physics of the pour against the closed forms and estimates of
//! PHYSICS.md: liquid kept by a tilted can, flow onset, the initial pour at
//! 55 degrees, stream delay, dribble, foam, overflow, mass conservation, and
//! the cost of a step.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;
use std::time::Instant;

use proptest::prelude::*;
use sim::arm::{Arm, UPRIGHT_Q7_RAD};
use sim::can::{CanGeometry, M3_PER_ML};
use sim::container::Container;
use sim::drink::Drink;
use sim::perturb::Perturbation;
use sim::world::{World, WorldConfig};

/// Counts allocations made by the current thread, so that a test can prove
/// `World::step` allocates nothing while other tests run beside it.
struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above, i.e. from `System`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

const DT_S: f64 = 0.001;

fn drink(name: &str) -> Drink {
    Drink::load(name).unwrap_or_else(|e| panic!("{e}"))
}

fn container(name: &str) -> Option<Container> {
    Container::load(name).unwrap_or_else(|e| panic!("{e}"))
}

fn world_with(can: CanGeometry, drink_name: &str, container_name: &str) -> World {
    let mut config = WorldConfig::new(drink(drink_name), container(container_name));
    config.can = can;
    World::new(config).unwrap_or_else(|e| panic!("{e}"))
}

/// PHYSICS.md: liquid kept by the plain cylinder, by the closed form while
/// the plane meets the far wall and by the segment integral after it meets
/// the bottom (Simpson's rule on a fine grid).
fn retained_closed_form_ml(theta: f64) -> f64 {
    let r = 0.033;
    let h = 0.122;
    let t = theta.tan();
    if h >= 2.0 * r * t {
        return PI * r * r * (h - r * t) / M3_PER_ML;
    }
    let x0 = r - h / t;
    let n = 20_000;
    let step = (r - x0) / n as f64;
    let f = |x: f64| 2.0 * (r * r - x * x).max(0.0).sqrt() * (h - (r - x) * t);
    let mut sum = f(x0) + f(r);
    for i in 1..n {
        let x = x0 + i as f64 * step;
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(x);
    }
    sum * step / 3.0 / M3_PER_ML
}

/// Smallest tilt (0.01 degree steps) at which a full can flows, degrees.
fn flow_start_deg(can: &CanGeometry) -> f64 {
    let full = can.fill_ml * M3_PER_ML;
    (0..9000)
        .map(|i| i as f64 * 0.01)
        .find(|deg| can.outflow_m3_s(deg.to_radians(), full) > 0.0)
        .unwrap_or(f64::NAN)
}

/// Tilts a full can to `deg` at once, holds until the flow has stopped and
/// everything has landed; returns the world.
fn hold_until_stopped(can: CanGeometry, deg: f64) -> World {
    let mut world = world_with(can, "water", "bowl");
    let tilt = deg.to_radians();
    let mut quiet_s = 0.0;
    while world.time_s() < 300.0 {
        world.step(DT_S, tilt);
        if world.outflow_ml_s() < 0.05 && world.in_flight_ml() < 0.01 {
            quiet_s += DT_S;
            if quiet_s > 0.5 {
                break;
            }
        } else {
            quiet_s = 0.0;
        }
    }
    world
}

#[test]
fn plain_cylinder_retained_matches_closed_form_works() {
    let can = CanGeometry::plain_cylinder();
    for tenth in 0..=900 {
        let deg = tenth as f64 * 0.1;
        let theta = f64::to_radians(deg);
        let got = can.retained_ml(theta);
        let want = if tenth == 900 {
            0.0
        } else {
            retained_closed_form_ml(theta)
        };
        // The closed form is not clamped at the top: compare below the rim.
        let want = want.min(can.capacity_ml());
        assert!((got - want).abs() < 0.5, "{deg} deg: {got} ml vs {want} ml");
    }
}

#[test]
fn plain_cylinder_flow_start_and_55_deg_works() {
    let can = CanGeometry::plain_cylinder();
    let start = flow_start_deg(&can);
    let kept = can.retained_ml(55f64.to_radians());
    eprintln!("plain cylinder: flow starts at {start:.2} deg, keeps {kept:.1} ml at 55 deg");
    assert!((27.0..=31.0).contains(&start), "{start}");
    assert!((250.0..=262.0).contains(&kept), "{kept}");
    // The plane reaches the bottom at about 61.6 degrees.
    let bottom = f64::atan(0.122 / 0.066).to_degrees();
    assert!((bottom - 61.6).abs() < 0.1);
}

#[test]
fn soda_can_flow_start_works() {
    let can = CanGeometry::soda_can();
    let start = flow_start_deg(&can);
    let kept = can.retained_ml(55f64.to_radians());
    eprintln!("soda can: flow starts at {start:.2} deg, keeps {kept:.1} ml at 55 deg");
    assert!((25.0..=35.0).contains(&start), "{start}");
    // A lip inside the rim keeps more than the plain cylinder.
    assert!(kept > CanGeometry::plain_cylinder().retained_ml(55f64.to_radians()));
}

#[test]
fn soda_can_hold_at_55_deg_delivers_works() {
    let world = hold_until_stopped(CanGeometry::soda_can(), 55.0);
    let delivered = world.initial_ml() - world.can_ml();
    eprintln!(
        "soda can at 55 deg: {delivered:.1} ml out in {:.1} s, {:.1} ml in the container, {:.2} ml dribbled",
        world.time_s(),
        world.cup_liquid_ml(),
        world.spill().dribble_ml
    );
    assert!((60.0..=130.0).contains(&delivered), "{delivered}");
    // The tail of the hold is a trickle, part of which runs down the can.
    assert!(world.cup_liquid_ml() > 0.8 * delivered);
}

#[test]
fn plain_cylinder_hold_at_55_deg_delivers_works() {
    let can = CanGeometry::plain_cylinder();
    let world = hold_until_stopped(can, 55.0);
    let delivered = world.initial_ml() - world.can_ml();
    let expected = can.fill_ml - can.retained_ml(55f64.to_radians());
    eprintln!(
        "plain cylinder at 55 deg: {delivered:.1} ml out in {:.1} s (retained law: {expected:.1} ml)",
        world.time_s()
    );
    // The weir's tail is slow: a ml or two still stands over the lip when
    // the flow falls below 0.05 ml/s.
    assert!(
        delivered <= expected && delivered > expected - 3.0,
        "{delivered} vs {expected}"
    );
}

#[test]
fn retained_volume_past_90_deg_works() {
    for can in [CanGeometry::plain_cylinder(), CanGeometry::soda_can()] {
        let mut last = f64::INFINITY;
        for deg in (0..=120).map(f64::from) {
            let kept = can.retained_ml(deg.to_radians());
            assert!(kept <= last + 1e-9, "{deg}: {kept} after {last}");
            assert!(kept >= 0.0);
            last = kept;
        }
    }
    assert!(CanGeometry::plain_cylinder().retained_ml(120f64.to_radians()) < 1e-9);
    // The soda can's lip is inside the rim: past 90 degrees a little stays in
    // the shoulder beyond it.
    let shoulder = CanGeometry::soda_can().retained_ml(120f64.to_radians());
    eprintln!("soda can keeps {shoulder:.2} ml at 120 deg");
    assert!(shoulder < 5.0, "{shoulder}");
}

#[test]
fn stream_keeps_arriving_after_stop_works() {
    let mut world = world_with(CanGeometry::soda_can(), "water", "cup");
    let tilt = 70f64.to_radians();
    for _ in 0..1500 {
        world.step(DT_S, tilt);
    }
    let fall = world.stream().fall_height_m;
    assert!((0.05..=0.16).contains(&fall), "{fall}");
    let in_flight = world.in_flight_ml();
    assert!(in_flight > 1.0, "{in_flight}");
    let cup_at_stop = world.cup_liquid_ml();
    // Upright: no more leaves, what was in flight still lands.
    let mut ticks = 0;
    while world.in_flight_ml() > 0.0 {
        world.step(DT_S, 0.0);
        ticks += 1;
    }
    let flight_s = (2.0 * fall / 9.81).sqrt();
    assert!(
        (ticks as f64 * DT_S - flight_s).abs() < 0.02,
        "{ticks} ticks vs {flight_s} s"
    );
    assert!((world.cup_liquid_ml() - cup_at_stop - in_flight).abs() < 1e-9);
}

#[test]
fn slow_stream_dribbles_fast_does_not_works() {
    // Just past the onset the stream is a trickle: most of it runs down the can.
    let mut slow = world_with(CanGeometry::soda_can(), "water", "cup");
    let start = flow_start_deg(&CanGeometry::soda_can());
    for _ in 0..20_000 {
        slow.step(DT_S, (start + 0.3).to_radians());
    }
    let out = slow.initial_ml() - slow.can_ml();
    assert!(out > 0.1, "{out}");
    assert!(
        slow.spill().dribble_ml > 0.5 * out,
        "{:?} of {out}",
        slow.spill()
    );
    // A full stream: a fraction of a percent.
    let mut fast = world_with(CanGeometry::soda_can(), "water", "bowl");
    for _ in 0..2000 {
        fast.step(DT_S, 90f64.to_radians());
    }
    let out = fast.initial_ml() - fast.can_ml();
    assert!(
        fast.spill().dribble_ml < 0.01 * out,
        "{:?} of {out}",
        fast.spill()
    );
}

#[test]
fn no_container_everything_is_spill_works() {
    let mut world = world_with(CanGeometry::soda_can(), "coke", "none");
    for _ in 0..5000 {
        world.step(DT_S, 80f64.to_radians());
    }
    for _ in 0..500 {
        world.step(DT_S, 0.0);
    }
    let out = world.initial_ml() - world.can_ml();
    assert!(out > 100.0);
    assert!((world.spill_ml() - out).abs() < 1e-9);
    assert_eq!(world.scale_g(), 0.0);
    assert_eq!(world.foam_ml(), 0.0);
}

#[test]
fn removed_container_spills_and_zeroes_scale_works() {
    let mut world = world_with(CanGeometry::soda_can(), "water", "cup");
    for _ in 0..3000 {
        world.step(DT_S, 75f64.to_radians());
    }
    let before = world.spill_ml();
    world.set_container_present(false);
    assert_eq!(world.scale_g(), 0.0);
    for _ in 0..500 {
        world.step(DT_S, 75f64.to_radians());
    }
    assert!(world.spill().missed_ml > before + 5.0);
    world.set_container_present(true);
    assert!((world.scale_g() - world.cup_liquid_ml() * world.density_g_ml()).abs() < 1e-9);
}

#[test]
fn coke_foam_head_up_to_half_works() {
    // A fast pour (about 50 ml/s) of about 100 ml.
    let mut world = world_with(CanGeometry::soda_can(), "coke", "cup");
    let mut peak_ratio: f64 = 0.0;
    for _ in 0..2500 {
        world.step(DT_S, 95f64.to_radians());
        if world.cup_liquid_ml() > 50.0 {
            peak_ratio = peak_ratio.max(world.foam_ml() / world.cup_liquid_ml());
        }
        assert!(world.foam_top_m() >= world.liquid_height_m());
    }
    eprintln!(
        "coke: foam up to {:.0} % of the liquid; {:.0} ml foam on {:.0} ml after {:.1} s, fall {:.3} m",
        peak_ratio * 100.0,
        world.foam_ml(),
        world.cup_liquid_ml(),
        world.time_s(),
        world.stream().fall_height_m
    );
    assert!((0.15..=0.6).contains(&peak_ratio), "{peak_ratio}");
    // It settles in seconds.
    for _ in 0..15_000 {
        world.step(DT_S, 0.0);
    }
    assert!(world.foam_ml() < 1.0, "{}", world.foam_ml());
}

#[test]
fn beer_foam_outlasts_coke_works() {
    let foam_after = |name: &str| {
        let mut world = world_with(CanGeometry::soda_can(), name, "cup");
        for _ in 0..2500 {
            world.step(DT_S, 95f64.to_radians());
        }
        for _ in 0..20_000 {
            world.step(DT_S, 0.0);
        }
        world.foam_ml()
    };
    let beer = foam_after("beer");
    let coke = foam_after("coke");
    assert!(beer > 20.0 && coke < 0.1, "beer {beer}, coke {coke}");
    assert!(foam_after("water") < 1e-9);
}

#[test]
fn overflow_spills_foam_first_works() {
    let small = Container::new(
        "small",
        &[[0.0, 30.0], [60.0, 30.0]],
        1.5,
        3.0,
        true,
        [0; 3],
        &[],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut config = WorldConfig::new(drink("beer"), Some(small));
    config.perturbation = Perturbation::nominal();
    let mut world = World::new(config).unwrap_or_else(|e| panic!("{e}"));
    let cap = world.container().map_or(0.0, Container::capacity_ml);
    let mut first_overflow = None;
    for _ in 0..8000 {
        world.step(DT_S, 100f64.to_radians());
        let occupied = world.cup_bulk_ml() + world.foam_ml();
        assert!(occupied <= cap + 1e-6, "{occupied} > {cap}");
        if first_overflow.is_none() && world.spill().overflow_ml > 0.0 {
            first_overflow = Some((world.cup_bulk_ml(), world.foam_ml()));
        }
    }
    let (bulk, foam) = first_overflow.unwrap_or((f64::NAN, f64::NAN));
    // Foam reached the rim while the liquid was well below it.
    assert!(
        foam > 10.0 && bulk < cap - 10.0,
        "bulk {bulk}, foam {foam}, cap {cap}"
    );
    assert!((world.total_ml() - world.initial_ml()).abs() < 1e-6);
}

#[test]
fn perturbation_is_deterministic_works() {
    let run = |seed: u64| {
        let mut config = WorldConfig::new(drink("coke"), container("cup"));
        config.perturbation = Perturbation::draw(seed);
        let mut world = World::new(config).unwrap_or_else(|e| panic!("{e}"));
        for k in 0..4000 {
            world.step(
                DT_S,
                (40.0 + 50.0 * (k as f64 * 1e-3).sin().abs()).to_radians(),
            );
        }
        (
            world.can_ml(),
            world.cup_liquid_ml(),
            world.foam_ml(),
            world.spill_ml(),
        )
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
    assert_eq!(run(0), {
        let mut world = world_with(CanGeometry::soda_can(), "coke", "cup");
        for k in 0..4000 {
            world.step(
                DT_S,
                (40.0 + 50.0 * (k as f64 * 1e-3).sin().abs()).to_radians(),
            );
        }
        (
            world.can_ml(),
            world.cup_liquid_ml(),
            world.foam_ml(),
            world.spill_ml(),
        )
    });
}

#[test]
fn arm_drives_a_pour_works() {
    let mut arm = Arm::new();
    let mut world = world_with(CanGeometry::soda_can(), "coke", "cup");
    // A smooth ramp to 60 degrees over 2 s, well inside joint 7's limits.
    let target = 60f64.to_radians();
    for k in 1..=4000 {
        let s = (k as f64 / 2000.0).min(1.0);
        let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        arm.command(UPRIGHT_Q7_RAD + target * p);
        world.step(DT_S, arm.tilt_rad());
    }
    assert_eq!(arm.fault_bits(), 0);
    assert!((arm.tilt_rad() - target).abs() < 1e-6);
    assert!(world.cup_liquid_ml() > 30.0);
}

#[test]
fn arm_fault_bits_match_shared_types_works() {
    use shared_types::ArmState;
    assert_eq!(
        sim::arm::FAULT_POSITION_LIMIT,
        ArmState::FAULT_POSITION_LIMIT
    );
    assert_eq!(
        sim::arm::FAULT_VELOCITY_LIMIT,
        ArmState::FAULT_VELOCITY_LIMIT
    );
    assert_eq!(
        sim::arm::FAULT_ACCELERATION_LIMIT,
        ArmState::FAULT_ACCELERATION_LIMIT
    );
    assert_eq!(sim::arm::FAULT_JERK_LIMIT, ArmState::FAULT_JERK_LIMIT);
    assert_eq!(sim::arm::FAULT_COMMUNICATION, ArmState::FAULT_COMMUNICATION);
    assert_eq!(sim::arm::POUR_JOINT, shared_types::POUR_JOINT);
}

#[test]
fn step_does_not_allocate_works() {
    let mut world = world_with(CanGeometry::soda_can(), "beer", "cup");
    let before = ALLOCATIONS.with(Cell::get);
    for k in 0..20_000 {
        let tilt = (30.0 + 80.0 * ((k as f64) * 2e-4).sin().abs()).to_radians();
        world.step(DT_S, tilt);
        if k == 9000 {
            world.set_container_present(false);
        }
        if k == 10_000 {
            world.set_container_present(true);
        }
    }
    let after = ALLOCATIONS.with(Cell::get);
    assert_eq!(after - before, 0);
}

#[test]
fn step_cost_is_small_works() {
    let mut world = world_with(CanGeometry::soda_can(), "coke", "cup");
    // Warm up into a steady pour, then time one simulated second, mid-pour.
    for _ in 0..1000 {
        world.step(DT_S, 70f64.to_radians());
    }
    let mut best_us = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        for k in 0..1000 {
            world.step(DT_S, (70.0 + 5.0 * (k as f64 * 0.01).sin()).to_radians());
        }
        best_us = best_us.min(start.elapsed().as_secs_f64() * 1e6 / 1000.0);
    }
    eprintln!("World::step: {best_us:.3} us per step (best of 5 simulated seconds)");
    assert!(best_us < 20.0, "{best_us} us");
}

/// A tilt program: segments of (duration, tilt), and a tick at which the
/// container is taken away and one at which it comes back.
fn program() -> impl Strategy<Value = (Vec<(u32, f64)>, u32, u32, usize, usize)> {
    (
        prop::collection::vec((1u32..1500, -0.2f64..2.1), 1..10),
        0u32..12_000,
        0u32..12_000,
        0usize..5,
        0usize..4,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mass_is_conserved_works((segments, away, back, d, c) in program(), seed in 0u64..1000) {
        let drinks = ["coke", "mtn-dew", "sprite", "water", "beer"];
        let containers = ["cup", "measuring-cup", "bowl", "none"];
        let mut config = WorldConfig::new(drink(drinks[d]), container(containers[c]));
        config.perturbation = Perturbation::draw(seed);
        let mut world = World::new(config).unwrap_or_else(|e| panic!("{e}"));
        let initial = world.initial_ml();
        let mut tick = 0u32;
        let mut last = 0.0f64;
        for (ticks, tilt) in segments {
            for _ in 0..ticks {
                // Ramp toward each segment's tilt (at most 2 rad/s), as an arm would.
                last += (tilt - last).clamp(-0.002, 0.002);
                world.step(DT_S, last);
                tick += 1;
                if tick == away {
                    world.set_container_present(false);
                }
                if tick == back {
                    world.set_container_present(true);
                }
                prop_assert!(world.can_ml() >= 0.0 && world.cup_liquid_ml() >= 0.0);
                prop_assert!(world.foam_ml() >= 0.0 && world.in_flight_ml() >= -1e-9);
            }
        }
        let total = world.can_ml() + world.in_flight_ml() + world.cup_liquid_ml() + world.spill_ml();
        prop_assert!((total - initial).abs() < 0.1, "total {} vs {}", total, initial);
        prop_assert!((total - initial).abs() < 1e-6, "rounding {}", total - initial);
    }
}
