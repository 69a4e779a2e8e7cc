//! rt-control as a process, ticked from the test over iceoryx2 as the
//! robot ticks it: a request that fails validation is answered with
//! `InvalidRequest` under its id, not dropped.

use iceoryx2::prelude::*;
use shared_types::services::{wait_wakeup, wake_sim};
use shared_types::{
    ArmState, FixedName, Instance, Outcome, PourRequest, Stage, Validate, LAYOUT_VERSION, NS_PER_MS,
};
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use tests::cell::{bin, instance};

/// Stops the child when the test ends, passed or not.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child's pid has no memory effects.
        unsafe {
            libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM);
        }
        let _ = self.0.wait();
    }
}

fn state(tick: u64) -> ArmState {
    ArmState {
        layout_version: LAYOUT_VERSION,
        faults: 0,
        tick,
        time_ns: tick * NS_PER_MS,
        q_rad: [0.0; 7],
        dq_rad_s: [0.0; 7],
        q_cmd_rad: [0.0; 7],
        lost_commands: 0,
        reserved: 0,
    }
}

#[test]
fn rt_control_invalid_request_is_answered_works() {
    shared_types::services::quiet_iceoryx2_log();
    let name = instance("invalid-request");
    let cell = Instance::new(&name).expect("instance");
    let node = cell.node("robot").expect("node");
    let state_topic = cell.arm_state(&node).expect("arm state");
    let request_topic = cell.pour_requests(&node).expect("requests");
    let states = state_topic.publisher_builder().create().expect("publisher");
    let requests = request_topic
        .publisher_builder()
        .create()
        .expect("publisher");
    let statuses = cell
        .controller_status(&node)
        .expect("status")
        .subscriber_builder()
        .create()
        .expect("subscriber");
    let wake_rt = cell
        .wake_rt_control(&node)
        .expect("wake")
        .notifier_builder()
        .create()
        .expect("notifier");
    let wake_me = cell
        .wake_sim(&node)
        .expect("wake")
        .listener_builder()
        .create()
        .expect("listener");
    let _rt = Running(
        Command::new(bin("rt-control"))
            .args(["--instance", &name])
            .spawn()
            .expect("rt-control"),
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    while state_topic.dynamic_config().number_of_subscribers() == 0
        || request_topic.dynamic_config().number_of_subscribers() == 0
    {
        assert!(Instant::now() < deadline, "rt-control did not connect");
        std::thread::sleep(Duration::from_millis(5));
    }
    let coke = FixedName::new("coke").expect("name");
    let bad = PourRequest::pour(7, 3.0, coke, coke);
    assert!(bad.validate().is_err(), "the request must be invalid");
    requests.send_copy(bad).expect("send");

    let mut answer = None;
    for tick in 0..2_000u64 {
        states.send_copy(state(tick)).expect("state");
        wake_rt.notify().expect("wake");
        let _ = wait_wakeup(&wake_me, Duration::from_millis(200)).expect("wait");
        let _ = wake_sim::COMMAND;
        while let Some(s) = statuses.receive().expect("status") {
            if s.validate().is_ok() && s.request_id == 7 {
                answer = Some(*s);
            }
        }
        if answer.is_some_and(|s| s.stage() == Some(Stage::Finished)) {
            break;
        }
    }
    let answer = answer.expect("rt-control answered request 7");
    assert_eq!(answer.stage(), Some(Stage::Finished), "{answer:?}");
    assert_eq!(
        answer.outcome(),
        Some(Outcome::InvalidRequest),
        "{answer:?}"
    );
}
