//! Service names and QoS: one `open_*` function per service, called by both
//! ends, so publisher and subscriber always ask for the same type, history,
//! buffer and port limits.
//!
//! All names live under `pour/<instance>/`, so that several pours (parallel
//! tests) never meet. Every node is created from the config of
//! [`crate::shm_access`] (this user's private root and prefix, no config
//! file read), by [`Instance::node`].

use crate::shm_access::{self, AccessError};
use crate::{ArmCommand, ArmState, CameraFrame, ControllerStatus, LevelEstimate, PourRequest};
use crate::{ScaleReading, Schedule};
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe};

/// A publish-subscribe service of this project.
pub type Topic<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
/// An event service of this project.
pub type Wakeup = event::PortFactory<ipc::Service>;

/// Longest instance name.
pub const INSTANCE_MAX_LEN: usize = 40;
/// Longest topic name under the instance (`camera/frame`, a driver's own).
pub const TOPIC_MAX_LEN: usize = 64;
/// The camera's frame service under the instance, as pour-sim publishes it
/// and perception reads it unless told another (`--camera-service`: a real
/// camera driver publishes under its own name, a test's frame tamperer
/// under another).
pub const CAMERA_FRAMES: &str = "camera/frame";

/// Event ids on the sim's wake-up service.
pub mod wake_sim {
    /// rt-control published the command for the current tick.
    pub const COMMAND: usize = 1;
    /// perception published the estimate for a frame.
    pub const ESTIMATE: usize = 2;
}

/// Why a service or port could not be set up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ServiceError {
    /// The instance name is empty, too long, or not `[a-z0-9_-]`.
    #[error("instance name must be 1-{INSTANCE_MAX_LEN} characters of a-z, 0-9, '-' or '_'")]
    InvalidInstance,
    /// This user's shared memory is not private (or cannot be made so).
    #[error("shared memory not private: {0}")]
    Access(#[from] AccessError),
    /// A topic name is empty, too long, not `[a-z0-9_-/]`, or has an empty
    /// part (`a//b`, a leading or trailing `/`).
    #[error("topic name '{0}' must be 1-{TOPIC_MAX_LEN} characters of a-z, 0-9, '-', '_' or '/', with no empty part")]
    InvalidTopic(String),
    /// iceoryx2 refused to create the node.
    #[error("cannot create iceoryx2 node: {0:?}")]
    Node(NodeCreationFailure),
    /// A publish-subscribe service could not be opened or created.
    #[error("cannot open service {topic}: {error:?}")]
    Topic {
        topic: String,
        error: PublishSubscribeOpenOrCreateError,
    },
    /// An event service could not be opened or created.
    #[error("cannot open event service {topic}: {error:?}")]
    Event {
        topic: &'static str,
        error: EventOpenOrCreateError,
    },
    /// A publisher could not be created (e.g. another process holds it).
    #[error("cannot create publisher: {0:?}")]
    Publisher(PublisherCreateError),
    /// A subscriber could not be created.
    #[error("cannot create subscriber: {0:?}")]
    Subscriber(SubscriberCreateError),
    /// A notifier could not be created.
    #[error("cannot create notifier: {0:?}")]
    Notifier(NotifierCreateError),
    /// A listener could not be created.
    #[error("cannot create listener: {0:?}")]
    Listener(ListenerCreateError),
}

impl From<PublisherCreateError> for ServiceError {
    fn from(e: PublisherCreateError) -> Self {
        ServiceError::Publisher(e)
    }
}
impl From<SubscriberCreateError> for ServiceError {
    fn from(e: SubscriberCreateError) -> Self {
        ServiceError::Subscriber(e)
    }
}
impl From<NotifierCreateError> for ServiceError {
    fn from(e: NotifierCreateError) -> Self {
        ServiceError::Notifier(e)
    }
}
impl From<ListenerCreateError> for ServiceError {
    fn from(e: ListenerCreateError) -> Self {
        ServiceError::Listener(e)
    }
}

/// The QoS of one publish-subscribe service.
struct Qos {
    history: usize,
    buffer: usize,
    publishers: usize,
    subscribers: usize,
    borrowed: usize,
}

/// How a wait on a wake-up event ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Woken {
    /// Notified, or the timeout passed: look at the samples.
    Look,
    /// A signal (SIGINT, SIGTERM) interrupted the wait: look at termination.
    Interrupted,
}

/// Blocks on `listener` for at most `timeout`. A signal is not an error:
/// it ends the wait with [`Woken::Interrupted`].
pub fn wait_wakeup(
    listener: &iceoryx2::port::listener::Listener<ipc::Service>,
    timeout: std::time::Duration,
) -> Result<Woken, ListenerWaitError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) => Ok(Woken::Look),
        Err(ListenerWaitError::InterruptSignal) => Ok(Woken::Interrupted),
        Err(e) => Err(e),
    }
}

/// Quiets iceoryx2's own log (its info and warnings are not this
/// project's) unless `IOX2_LOG_LEVEL` asks for more.
pub fn quiet_iceoryx2_log() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// One pour cell's namespace in shared memory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instance {
    name: String,
}

impl Instance {
    /// The namespace `pour/<name>/`.
    pub fn new(name: &str) -> Result<Instance, ServiceError> {
        let ok = !name.is_empty()
            && name.len() <= INSTANCE_MAX_LEN
            && name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
        if ok {
            Ok(Instance {
                name: name.to_string(),
            })
        } else {
            Err(ServiceError::InvalidInstance)
        }
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Node name of a process of this instance, e.g. `rt-control@pour`.
    pub fn node_name(&self, role: &str) -> String {
        format!("{role}@{}", self.name)
    }

    /// Creates the node of process `role` (`pour-sim`, `perception`, ...),
    /// from [`shm_access::config`]: only this user may touch what it creates
    /// (checked before, and `/dev/shm` after). Creating a node also removes
    /// what dead nodes left behind.
    pub fn node(&self, role: &str) -> Result<Node<ipc::Service>, ServiceError> {
        let name =
            NodeName::new(&self.node_name(role)).map_err(|_| ServiceError::InvalidInstance)?;
        let config = shm_access::config()?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(config)
            .create::<ipc::Service>()
            .map_err(ServiceError::Node)?;
        shm_access::secure_shm()?;
        Ok(node)
    }

    fn service_name(&self, topic: &str) -> Result<ServiceName, ServiceError> {
        ServiceName::new(&format!("pour/{}/{topic}", self.name))
            .map_err(|_| ServiceError::InvalidInstance)
    }

    fn topic<T: std::fmt::Debug + ZeroCopySend>(
        &self,
        node: &Node<ipc::Service>,
        topic: &str,
        qos: Qos,
    ) -> Result<Topic<T>, ServiceError> {
        node.service_builder(&self.service_name(topic)?)
            .publish_subscribe::<T>()
            .history_size(qos.history)
            .subscriber_max_buffer_size(qos.buffer)
            .subscriber_max_borrowed_samples(qos.borrowed)
            .max_publishers(qos.publishers)
            .max_subscribers(qos.subscribers)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|error| ServiceError::Topic {
                topic: topic.to_string(),
                error,
            })
    }

    fn wakeup(
        &self,
        node: &Node<ipc::Service>,
        topic: &'static str,
    ) -> Result<Wakeup, ServiceError> {
        node.service_builder(&self.service_name(topic)?)
            .event()
            .max_notifiers(4)
            .max_listeners(2)
            .event_id_max_value(8)
            .open_or_create()
            .map_err(|error| ServiceError::Event { topic, error })
    }

    /// Camera frames on topic `service` ([`CAMERA_FRAMES`] from pour-sim),
    /// camera (sim or driver) to perception. Two buffered: a slow reader
    /// gets the newest, never a queue of old frames.
    pub fn camera_frames(
        &self,
        node: &Node<ipc::Service>,
        service: &str,
    ) -> Result<Topic<CameraFrame>, ServiceError> {
        check_topic(service)?;
        let qos = Qos {
            history: 0,
            buffer: 2,
            publishers: 1,
            subscribers: 3,
            borrowed: 2,
        };
        self.topic(node, service, qos)
    }

    /// Level estimates, perception to rt-control (and launch, for reports).
    /// Two publishers are allowed so that a second one is seen and refused
    /// by validation rather than by a setup failure.
    pub fn level_estimates(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<Topic<LevelEstimate>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 256,
            publishers: 2,
            subscribers: 4,
            borrowed: 2,
        };
        self.topic(node, "perception/level", qos)
    }

    /// Arm state, robot (pour-sim) to rt-control, every 1 ms tick.
    pub fn arm_state(&self, node: &Node<ipc::Service>) -> Result<Topic<ArmState>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 4,
            publishers: 1,
            subscribers: 2,
            borrowed: 2,
        };
        self.topic(node, "arm/state", qos)
    }

    /// Joint commands, rt-control to robot (pour-sim), every 1 ms tick.
    pub fn arm_command(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<Topic<ArmCommand>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 4,
            publishers: 2,
            subscribers: 2,
            borrowed: 2,
        };
        self.topic(node, "arm/command", qos)
    }

    /// Pour requests, launch to rt-control.
    pub fn pour_requests(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<Topic<PourRequest>, ServiceError> {
        let qos = Qos {
            history: 4,
            buffer: 8,
            publishers: 2,
            subscribers: 2,
            borrowed: 2,
        };
        self.topic(node, "control/request", qos)
    }

    /// Controller status, rt-control to launch, every 10 ms of robot time.
    pub fn controller_status(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<Topic<ControllerStatus>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 1024,
            publishers: 1,
            subscribers: 3,
            borrowed: 2,
        };
        self.topic(node, "control/status", qos)
    }

    /// Scale readings (and sim ground truth), pour-sim to launch, 100 Hz.
    /// A deep buffer: the launcher picks the reading at an exact time.
    pub fn scale_readings(
        &self,
        node: &Node<ipc::Service>,
    ) -> Result<Topic<ScaleReading>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 4096,
            publishers: 1,
            subscribers: 3,
            borrowed: 2,
        };
        self.topic(node, "sim/scale", qos)
    }

    /// The cell's schedule, from the clock's owner (pour-sim, or the robot
    /// backend) to everyone; one sample, kept for late subscribers.
    pub fn schedule(&self, node: &Node<ipc::Service>) -> Result<Topic<Schedule>, ServiceError> {
        let qos = Qos {
            history: 1,
            buffer: 1,
            publishers: 1,
            subscribers: 4,
            borrowed: 1,
        };
        self.topic(node, "cell/schedule", qos)
    }

    /// Wakes rt-control: a new arm state is there.
    pub fn wake_rt_control(&self, node: &Node<ipc::Service>) -> Result<Wakeup, ServiceError> {
        self.wakeup(node, "wake/rt-control")
    }

    /// Wakes perception: a new frame is there.
    pub fn wake_perception(&self, node: &Node<ipc::Service>) -> Result<Wakeup, ServiceError> {
        self.wakeup(node, "wake/perception")
    }

    /// Wakes pour-sim: a command ([`wake_sim::COMMAND`]) or an estimate
    /// ([`wake_sim::ESTIMATE`]) is there.
    pub fn wake_sim(&self, node: &Node<ipc::Service>) -> Result<Wakeup, ServiceError> {
        self.wakeup(node, "wake/sim")
    }
}

/// A topic name a caller gave (`--camera-service`): the instance's names
/// are `[a-z0-9_-]` parts joined by `/`.
fn check_topic(topic: &str) -> Result<(), ServiceError> {
    let ok = !topic.is_empty()
        && topic.len() <= TOPIC_MAX_LEN
        && topic.split('/').all(|part| {
            !part.is_empty()
                && part
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
        });
    if ok {
        Ok(())
    } else {
        Err(ServiceError::InvalidTopic(topic.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_name_valid_works() {
        assert!(Instance::new("pour").is_ok());
        assert!(Instance::new("test-water_40").is_ok());
    }

    #[test]
    fn instance_name_invalid_fails() {
        assert_eq!(Instance::new(""), Err(ServiceError::InvalidInstance));
        assert_eq!(Instance::new("Pour"), Err(ServiceError::InvalidInstance));
        assert_eq!(Instance::new("a/b"), Err(ServiceError::InvalidInstance));
        assert_eq!(
            Instance::new(&"a".repeat(41)),
            Err(ServiceError::InvalidInstance)
        );
    }

    #[test]
    fn topic_name_valid_works() {
        for topic in [CAMERA_FRAMES, "camera/tampered", "realsense_d435/colour-1"] {
            assert_eq!(check_topic(topic), Ok(()), "{topic}");
        }
    }

    #[test]
    fn topic_name_invalid_fails() {
        let long = "a".repeat(TOPIC_MAX_LEN + 1);
        for topic in [
            "",
            "/camera",
            "camera/",
            "camera//frame",
            "Camera",
            "a b",
            &long,
        ] {
            assert!(
                matches!(check_topic(topic), Err(ServiceError::InvalidTopic(_))),
                "{topic}"
            );
        }
    }

    #[test]
    fn both_ends_open_the_same_services_works() {
        let instance = Instance::new(&format!("st-{}", std::process::id())).unwrap();
        let a = instance.node("a").unwrap();
        let b = instance.node("b").unwrap();
        let pa = instance.level_estimates(&a).unwrap();
        let sb = instance.level_estimates(&b).unwrap();
        let publisher = pa.publisher_builder().create().unwrap();
        let subscriber = sb.subscriber_builder().create().unwrap();
        publisher.send_copy(LevelEstimate::empty(7, 9)).unwrap();
        let sample = subscriber.receive().unwrap().unwrap();
        assert_eq!(sample.frame_seq, 7);
        let frames = instance.camera_frames(&a, CAMERA_FRAMES).unwrap();
        let events = instance.wake_sim(&b).unwrap();
        drop((frames, events));
    }

    /// Every service of a cell with a port at each end, then everything
    /// iceoryx2 made for this user: nothing writable by group or others,
    /// nothing of another user (README "Threat model").
    #[test]
    fn cell_files_private_works() {
        let instance = Instance::new(&format!("sa-{}", std::process::id())).unwrap();
        let a = instance.node("a").unwrap();
        let b = instance.node("b").unwrap();
        assert_eq!(a.config(), shm_access::config().unwrap());
        let estimates = instance.level_estimates(&a).unwrap();
        let status = instance.controller_status(&a).unwrap();
        let wake = instance.wake_rt_control(&a).unwrap();
        let ports = (
            estimates.publisher_builder().create().unwrap(),
            instance
                .level_estimates(&b)
                .unwrap()
                .subscriber_builder()
                .create()
                .unwrap(),
            status.subscriber_builder().create().unwrap(),
            wake.notifier_builder().create().unwrap(),
            instance
                .wake_rt_control(&b)
                .unwrap()
                .listener_builder()
                .create()
                .unwrap(),
        );
        ports.0.send_copy(LevelEstimate::empty(1, 1)).unwrap();
        let files = shm_access::created_files();
        let me = shm_access::euid();
        for suffix in [".service", ".dynamic", ".data", ".event", ".global_mgmt"] {
            assert!(
                files
                    .iter()
                    .any(|c| c.path.to_string_lossy().ends_with(suffix)),
                "no {suffix} file: {files:#?}"
            );
        }
        let bad: Vec<String> = files
            .iter()
            .filter(|c| c.mode & 0o022 != 0 || c.owner_uid != me)
            .map(|c| format!("{:o} uid {} {}", c.mode, c.owner_uid, c.path.display()))
            .collect();
        assert!(bad.is_empty(), "open to others:\n{}", bad.join("\n"));
        drop(ports);
    }
}
