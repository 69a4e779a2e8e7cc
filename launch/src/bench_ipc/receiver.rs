//! The receiving end ("rt-control", and perception for frames): every
//! port and socket opened before the sender starts, and one receive
//! function per path, each taking CLOCK_MONOTONIC the moment the sample is
//! in hand.

use super::wire::{self, EstimatePath, FramePath, RunNames};
use super::{BenchIpcError, SAMPLE_WAIT};
use iceoryx2::prelude::*;
use shared_types::services::{wait_wakeup, Woken, CAMERA_FRAMES};
use shared_types::ServiceError;
use shared_types::{CameraFrame, LevelEstimate, Validate};
use std::io::{ErrorKind, Read};
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::net::{UnixDatagram, UnixListener, UnixStream};
use std::path::PathBuf;
use std::time::Instant;

type Subscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;
type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// Spins between two looks at the clock while polling.
const SPINS_PER_CLOCK_LOOK: u32 = 1024;

/// One received sample: what the sender stamped and when it arrived.
#[derive(Debug, Clone, Copy)]
pub struct Arrival {
    pub seq: u64,
    pub sent_ns: u64,
    pub received_ns: u64,
}

/// The run's socket files in their private directory; removed on drop.
pub struct SocketDir {
    files: [PathBuf; 3],
    dir: PathBuf,
}

impl SocketDir {
    /// Creates the directory (0700: no other user can connect).
    pub fn create(names: &RunNames) -> Result<SocketDir, BenchIpcError> {
        // Named after this pid: anything there was left by a dead process.
        let _ = std::fs::remove_dir_all(&names.socket_dir);
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&names.socket_dir)
            .map_err(BenchIpcError::io("creating the socket directory"))?;
        Ok(SocketDir {
            files: [
                names.estimate_socket(),
                names.estimate_poll_socket(),
                names.frame_socket(),
            ],
            dir: names.socket_dir.clone(),
        })
    }
}

impl Drop for SocketDir {
    fn drop(&mut self) {
        for file in &self.files {
            let _ = std::fs::remove_file(file);
        }
        let _ = std::fs::remove_dir(&self.dir);
    }
}

/// The receiver's ports, opened before the sender starts.
pub struct Ports {
    estimates: Subscriber<LevelEstimate>,
    wake_rt_control: Listener,
    frames: Subscriber<CameraFrame>,
    wake_perception: Listener,
    uds: UnixDatagram,
    uds_poll: UnixDatagram,
    frame_listener: UnixListener,
    frame_stream: Option<UnixStream>,
    /// The socket's frame, read in place.
    frame_bytes: Vec<u8>,
}

impl Ports {
    /// Opens the project's services as rt-control (estimates) and
    /// perception (frames) do, and binds the sockets in `dir`.
    pub fn open(node: &Node<ipc::Service>, names: &RunNames) -> Result<Ports, BenchIpcError> {
        let instance = &names.instance;
        let estimates = instance
            .level_estimates(node)?
            .subscriber_builder()
            .create()
            .map_err(ServiceError::from)?;
        let wake_rt_control = instance
            .wake_rt_control(node)?
            .listener_builder()
            .create()
            .map_err(ServiceError::from)?;
        let frames = instance
            .camera_frames(node, CAMERA_FRAMES)?
            .subscriber_builder()
            .create()
            .map_err(ServiceError::from)?;
        let wake_perception = instance
            .wake_perception(node)?
            .listener_builder()
            .create()
            .map_err(ServiceError::from)?;
        let bind = BenchIpcError::io("binding a socket");
        let uds = UnixDatagram::bind(names.estimate_socket()).map_err(bind)?;
        uds.set_read_timeout(Some(SAMPLE_WAIT))
            .map_err(BenchIpcError::io("setting a timeout"))?;
        let uds_poll = UnixDatagram::bind(names.estimate_poll_socket()).map_err(bind)?;
        uds_poll
            .set_nonblocking(true)
            .map_err(BenchIpcError::io("setting a socket non-blocking"))?;
        let frame_listener = UnixListener::bind(names.frame_socket()).map_err(bind)?;
        frame_listener
            .set_nonblocking(true)
            .map_err(BenchIpcError::io("setting a socket non-blocking"))?;
        Ok(Ports {
            estimates,
            wake_rt_control,
            frames,
            wake_perception,
            uds,
            uds_poll,
            frame_listener,
            frame_stream: None,
            frame_bytes: vec![0; wire::FRAME_WIRE_BYTES],
        })
    }

    /// Takes the sender's frame stream, if it has connected: the last thing
    /// it does before its first sample.
    pub fn accept(&mut self) -> Result<bool, BenchIpcError> {
        match self.frame_listener.accept() {
            Ok((stream, _)) => {
                stream
                    .set_nonblocking(false)
                    .map_err(BenchIpcError::io("setting a socket blocking"))?;
                stream
                    .set_read_timeout(Some(SAMPLE_WAIT))
                    .map_err(BenchIpcError::io("setting a timeout"))?;
                self.frame_stream = Some(stream);
                Ok(true)
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(false),
            Err(e) => Err(BenchIpcError::io("accepting the frame stream")(e)),
        }
    }

    /// The next estimate, which comes on `path`.
    pub fn estimate(&mut self, path: EstimatePath) -> Result<Arrival, BenchIpcError> {
        let deadline = Instant::now() + SAMPLE_WAIT;
        let (estimate, received_ns) = match path {
            EstimatePath::Iceoryx2 => {
                receive_woken(&self.estimates, &self.wake_rt_control, deadline, |s| *s)?
            }
            EstimatePath::Iceoryx2Poll => {
                let subscriber = &self.estimates;
                spin(deadline, || {
                    let sample = subscriber.receive().map_err(BenchIpcError::Receive)?;
                    Ok(sample.map(|s| (wire::monotonic_ns(), *s)))
                })
                .map(|(received_ns, estimate)| (estimate, received_ns))?
            }
            EstimatePath::Uds => {
                let mut bytes = [0; wire::ESTIMATE_BYTES];
                let n = self.uds.recv(&mut bytes).map_err(|e| match e.kind() {
                    ErrorKind::WouldBlock | ErrorKind::TimedOut => BenchIpcError::Timeout,
                    _ => BenchIpcError::io("receiving")(e),
                })?;
                let received_ns = wire::monotonic_ns();
                (decode(&bytes, n)?, received_ns)
            }
            EstimatePath::UdsPoll => {
                let mut bytes = [0; wire::ESTIMATE_BYTES];
                let socket = &self.uds_poll;
                let (received_ns, n) = spin(deadline, || match socket.recv(&mut bytes) {
                    Ok(n) => Ok(Some((wire::monotonic_ns(), n))),
                    Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
                    Err(e) => Err(BenchIpcError::io("receiving")(e)),
                })?;
                (decode(&bytes, n)?, received_ns)
            }
        };
        estimate.validate().map_err(|why| BenchIpcError::Invalid {
            seq: estimate.frame_seq,
            why,
        })?;
        Ok(Arrival {
            seq: estimate.frame_seq,
            sent_ns: estimate.capture_time_ns,
            received_ns,
        })
    }

    /// The next frame, which comes on `path`; its pixels are checked after
    /// the arrival time is taken.
    pub fn frame(&mut self, path: FramePath) -> Result<Arrival, BenchIpcError> {
        let deadline = Instant::now() + SAMPLE_WAIT;
        match path {
            FramePath::Iceoryx2 => {
                let (sample, received_ns) =
                    receive_woken(&self.frames, &self.wake_perception, deadline, |s| s)?;
                let frame: &CameraFrame = &sample;
                frame.validate().map_err(|why| BenchIpcError::Invalid {
                    seq: frame.seq,
                    why,
                })?;
                check_frame(frame.seq, (frame.width, frame.height), frame.pixels())?;
                Ok(Arrival {
                    seq: frame.seq,
                    sent_ns: frame.capture_time_ns,
                    received_ns,
                })
            }
            FramePath::Uds => {
                let stream = self
                    .frame_stream
                    .as_mut()
                    .ok_or(BenchIpcError::ConnectTimeout)?;
                stream
                    .read_exact(&mut self.frame_bytes)
                    .map_err(|e| match e.kind() {
                        ErrorKind::WouldBlock | ErrorKind::TimedOut => BenchIpcError::Timeout,
                        _ => BenchIpcError::io("receiving a frame")(e),
                    })?;
                let received_ns = wire::monotonic_ns();
                let (head, pixels) = self.frame_bytes.split_at(wire::FRAME_HEADER_BYTES);
                let mut bytes = [0; wire::FRAME_HEADER_BYTES];
                bytes.copy_from_slice(head);
                let (layout, header) = wire::decode_frame_header(&bytes);
                if layout != shared_types::LAYOUT_VERSION {
                    return Err(BenchIpcError::Invalid {
                        seq: header.seq,
                        why: shared_types::InvalidSample::LayoutVersion { found: layout },
                    });
                }
                check_frame(header.seq, (header.width, header.height), pixels)?;
                Ok(Arrival {
                    seq: header.seq,
                    sent_ns: header.capture_time_ns,
                    received_ns,
                })
            }
        }
    }
}

/// Receives from `subscriber`, blocking on `wake` between looks, as the
/// cell's processes do; `take` turns the sample into what is returned.
fn receive_woken<T: std::fmt::Debug + ZeroCopySend, R>(
    subscriber: &Subscriber<T>,
    wake: &Listener,
    deadline: Instant,
    take: impl Fn(iceoryx2::sample::Sample<ipc::Service, T, ()>) -> R,
) -> Result<(R, u64), BenchIpcError> {
    loop {
        if let Some(sample) = subscriber.receive().map_err(BenchIpcError::Receive)? {
            let received_ns = wire::monotonic_ns();
            return Ok((take(sample), received_ns));
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(BenchIpcError::Timeout);
        }
        if wait_wakeup(wake, left).map_err(BenchIpcError::Wait)? == Woken::Interrupted {
            return Err(BenchIpcError::Interrupted);
        }
    }
}

/// Calls `attempt` until it yields, spinning in between (a poller's loop);
/// looks at the clock only every [`SPINS_PER_CLOCK_LOOK`] attempts.
fn spin<R>(
    deadline: Instant,
    mut attempt: impl FnMut() -> Result<Option<R>, BenchIpcError>,
) -> Result<R, BenchIpcError> {
    let mut spins = 0u32;
    loop {
        if let Some(r) = attempt()? {
            return Ok(r);
        }
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(SPINS_PER_CLOCK_LOOK) && Instant::now() > deadline {
            return Err(BenchIpcError::Timeout);
        }
        std::hint::spin_loop();
    }
}

fn decode(bytes: &[u8; wire::ESTIMATE_BYTES], n: usize) -> Result<LevelEstimate, BenchIpcError> {
    if n != wire::ESTIMATE_BYTES {
        return Err(BenchIpcError::BadDatagram { bytes: n });
    }
    wire::decode_estimate(bytes).ok_or(BenchIpcError::BadDatagram { bytes: n })
}

/// The frame is the benchmark's size and every pixel byte checked (first
/// and last) carries the frame's value.
fn check_frame(seq: u64, (width, height): (u32, u32), pixels: &[u8]) -> Result<(), BenchIpcError> {
    let value = wire::pixel_value(seq);
    let intact = (width, height) == (wire::FRAME_WIDTH, wire::FRAME_HEIGHT)
        && pixels.len() == wire::FRAME_PIXEL_BYTES
        && pixels.first() == Some(&value)
        && pixels.last() == Some(&value);
    if intact {
        Ok(())
    } else {
        Err(BenchIpcError::CorruptFrame { seq })
    }
}
