//! The sending peer ("perception", and the camera for frames): `pour bench
//! ipc --peer-of PID`, started by the receiver. It sleeps between samples,
//! stamps each one with CLOCK_MONOTONIC just before it goes out, and never
//! spins.

use super::wire::{self, EstimatePath, FramePath, RunNames};
use super::{BenchIpcError, Config, CONNECT_WAIT, FRAME_WARMUP, WARMUP};
use iceoryx2::prelude::*;
use shared_types::services::{quiet_iceoryx2_log, CAMERA_FRAMES};
use shared_types::CameraFrame;
use shared_types::ServiceError;
use std::io::Write;
use std::os::unix::net::{UnixDatagram, UnixStream};
use std::time::{Duration, Instant};

type Publisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;
type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;

/// Time from the end of the connection to the first sample, for the
/// receiver to get into its loop.
const LEAD: Duration = Duration::from_millis(20);

/// The sender's ports, opened before the first sample.
struct Ports {
    estimates: Publisher<shared_types::LevelEstimate>,
    wake_rt_control: Notifier,
    frames: Publisher<CameraFrame>,
    wake_perception: Notifier,
    uds: UnixDatagram,
    uds_poll: UnixDatagram,
    frame_stream: UnixStream,
    /// The socket's frame, written in place before each send.
    frame_bytes: Vec<u8>,
}

/// Sends every sample of the run whose receiver is `receiver_pid`.
pub fn run(config: &Config, receiver_pid: u32) -> Result<(), BenchIpcError> {
    quiet_iceoryx2_log();
    let names = RunNames::new(receiver_pid)?;
    let node = names.instance.node("perception")?;
    let estimate_topic = names.instance.level_estimates(&node)?;
    let wake_rt_topic = names.instance.wake_rt_control(&node)?;
    let frame_topic = names.instance.camera_frames(&node, CAMERA_FRAMES)?;
    let wake_perception_topic = names.instance.wake_perception(&node)?;
    let estimates = estimate_topic
        .publisher_builder()
        .create()
        .map_err(ServiceError::from)?;
    let wake_rt_control = wake_rt_topic
        .notifier_builder()
        .create()
        .map_err(ServiceError::from)?;
    let frames = frame_topic
        .publisher_builder()
        .create()
        .map_err(ServiceError::from)?;
    let wake_perception = wake_perception_topic
        .notifier_builder()
        .create()
        .map_err(ServiceError::from)?;

    // Barrier: frames keep no history, so the receiver must be there first
    // (it is: it opened everything before it started this process).
    let connected = || {
        estimate_topic.dynamic_config().number_of_subscribers() >= 1
            && frame_topic.dynamic_config().number_of_subscribers() >= 1
            && wake_rt_topic.dynamic_config().number_of_listeners() >= 1
            && wake_perception_topic.dynamic_config().number_of_listeners() >= 1
    };
    let deadline = Instant::now() + CONNECT_WAIT;
    while !connected() {
        if Instant::now() > deadline {
            return Err(BenchIpcError::ConnectTimeout);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // The datagram sockets first: the receiver unlinks every socket file
    // once the stream is accepted.
    let uds = connect_datagram(&names.estimate_socket())?;
    let uds_poll = connect_datagram(&names.estimate_poll_socket())?;
    let frame_stream =
        UnixStream::connect(names.frame_socket()).map_err(BenchIpcError::io("connecting"))?;
    let mut ports = Ports {
        estimates,
        wake_rt_control,
        frames,
        wake_perception,
        uds,
        uds_poll,
        frame_stream,
        frame_bytes: vec![0; wire::FRAME_WIRE_BYTES],
    };

    let estimates_total = (WARMUP + config.samples) as u64 * EstimatePath::ALL.len() as u64;
    let slot_rate_hz = config.rate_hz * EstimatePath::ALL.len() as f64;
    let start = Instant::now() + LEAD;
    for seq in 0..estimates_total {
        sleep_until(start + Duration::from_secs_f64(seq as f64 / slot_rate_hz));
        ports.send_estimate(seq)?;
    }

    let frames_total = (FRAME_WARMUP + config.samples) as u64 * FramePath::ALL.len() as u64;
    let slot_rate_hz = config.frame_rate_hz * FramePath::ALL.len() as f64;
    let start = Instant::now() + LEAD;
    for seq in 0..frames_total {
        sleep_until(start + Duration::from_secs_f64(seq as f64 / slot_rate_hz));
        ports.send_frame(seq)?;
    }
    Ok(())
}

impl Ports {
    /// Estimate `seq` on its path, stamped just before it goes out.
    fn send_estimate(&mut self, seq: u64) -> Result<(), BenchIpcError> {
        let path = EstimatePath::of(seq);
        let estimate = wire::estimate(seq, wire::monotonic_ns());
        match path {
            EstimatePath::Iceoryx2 | EstimatePath::Iceoryx2Poll => {
                self.estimates
                    .send_copy(estimate)
                    .map_err(BenchIpcError::Send)?;
                // A poller needs no wake-up.
                if path == EstimatePath::Iceoryx2 {
                    self.wake_rt_control
                        .notify()
                        .map_err(BenchIpcError::Notify)?;
                }
            }
            EstimatePath::Uds | EstimatePath::UdsPoll => {
                let mut bytes = [0; wire::ESTIMATE_BYTES];
                wire::encode_estimate(&estimate, &mut bytes);
                let socket = if path == EstimatePath::Uds {
                    &self.uds
                } else {
                    &self.uds_poll
                };
                socket.send(&bytes).map_err(BenchIpcError::io("sending"))?;
            }
        }
        Ok(())
    }

    /// Frame `seq` on its path. The pixels are written first (in the loaned
    /// sample, or in the socket's buffer), then the frame is stamped and
    /// goes out.
    fn send_frame(&mut self, seq: u64) -> Result<(), BenchIpcError> {
        let pixel = wire::pixel_value(seq);
        match FramePath::of(seq) {
            FramePath::Iceoryx2 => {
                let mut sample = self.frames.loan_uninit().map_err(BenchIpcError::Loan)?;
                // SAFETY: the loaned payload is writable memory for one
                // CameraFrame; init_in_place writes every header field and
                // returns the 640x480x3 pixel bytes, all written here. The
                // unused tail is never read.
                let mut sample = unsafe {
                    let pixels = CameraFrame::init_in_place(
                        sample.payload_mut().as_mut_ptr(),
                        &wire::frame_header(seq, 0),
                    )
                    .ok_or(BenchIpcError::FrameTooLarge)?;
                    pixels.fill(pixel);
                    sample.assume_init()
                };
                sample.payload_mut().capture_time_ns = wire::monotonic_ns();
                sample.send().map_err(BenchIpcError::Send)?;
                self.wake_perception
                    .notify()
                    .map_err(BenchIpcError::Notify)?;
            }
            FramePath::Uds => {
                let (header, pixels) = self.frame_bytes.split_at_mut(wire::FRAME_HEADER_BYTES);
                pixels.fill(pixel);
                let mut head = [0; wire::FRAME_HEADER_BYTES];
                wire::encode_frame_header(
                    &wire::frame_header(seq, wire::monotonic_ns()),
                    &mut head,
                );
                header.copy_from_slice(&head);
                self.frame_stream
                    .write_all(&self.frame_bytes)
                    .map_err(BenchIpcError::io("sending a frame"))?;
            }
        }
        Ok(())
    }
}

fn connect_datagram(path: &std::path::Path) -> Result<UnixDatagram, BenchIpcError> {
    let socket = UnixDatagram::unbound().map_err(BenchIpcError::io("creating a socket"))?;
    socket
        .connect(path)
        .map_err(BenchIpcError::io("connecting"))?;
    Ok(socket)
}

fn sleep_until(due: Instant) {
    let now = Instant::now();
    if due > now {
        std::thread::sleep(due - now);
    }
}
