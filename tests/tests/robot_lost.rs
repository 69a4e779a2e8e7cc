//! The robot (pour-sim) lost mid-pour with no launcher to stop the others:
//! rt-control notices its clock has stopped and stops (exit status 3, its
//! last status `robot_lost`), and perception notices its camera is gone
//! and stops (exit status 3). The cell is run by hand here, as a robot
//! deployment might run it.

use shared_types::{FixedName, Instance, Outcome, PourRequest, Stage, Validate};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tests::cell::{bin, instance};

fn spawn(name: &str, args: &[&str]) -> Child {
    Command::new(bin(name))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {name}: {e}"))
}

/// Waits up to `within` for `child` to exit; its exit code (`None`: a
/// signal, or still running, then killed).
fn exit_code(child: &mut Child, within: Duration) -> Option<i32> {
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return status.code();
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

#[test]
fn robot_lost_mid_pour_stops_rt_control_and_perception_fails_safely() {
    shared_types::services::quiet_iceoryx2_log();
    let name = instance("robot-lost");
    let args = ["--instance", name.as_str()];
    let mut control = spawn("rt-control", &args);
    let mut perception = spawn("perception", &args);
    let mut sim = spawn("pour-sim", &["--instance", &name, "--realtime"]);

    let cell = Instance::new(&name).expect("instance");
    let node = cell.node("robot-lost-test").expect("node");
    let requests = cell
        .pour_requests(&node)
        .expect("requests")
        .publisher_builder()
        .create()
        .expect("publisher");
    let status = cell
        .controller_status(&node)
        .expect("status")
        .subscriber_builder()
        .create()
        .expect("subscriber");
    let name_of = |s: &str| FixedName::new(s).expect("short name");
    let request = PourRequest::pour(1, 0.6, name_of("coke"), name_of("cup"));

    // Ask until the controller takes it up, then wait for the pour.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut pouring = false;
    while !pouring && Instant::now() < deadline {
        requests.send_copy(request).expect("request");
        std::thread::sleep(Duration::from_millis(50));
        while let Some(s) = status.receive().expect("status") {
            pouring |= s.validate().is_ok()
                && s.request_id == 1
                && matches!(s.stage(), Some(Stage::Pouring | Stage::HoldForFoam));
        }
    }
    assert!(pouring, "the pour never started");
    let _ = sim.kill();
    let _ = sim.wait();

    let control_code = exit_code(&mut control, Duration::from_secs(3));
    let mut last = None;
    while let Some(s) = status.receive().expect("status") {
        if s.validate().is_ok() {
            last = Some(*s);
        }
    }
    let perception_code = exit_code(&mut perception, Duration::from_secs(10));
    let stderr = |c: Child| {
        c.wait_with_output()
            .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
            .unwrap_or_default()
    };
    let (control_err, perception_err) = (stderr(control), stderr(perception));
    assert_eq!(control_code, Some(3), "rt-control: {control_err}");
    assert!(control_err.contains("clock stopped"), "{control_err}");
    let last = last.expect("a last status");
    assert_eq!(last.outcome(), Some(Outcome::RobotLost), "{last:?}");
    assert_eq!(perception_code, Some(3), "perception: {perception_err}");
    assert!(perception_err.contains("camera"), "{perception_err}");
}
