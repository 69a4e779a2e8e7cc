//! What both ends of `pour bench ipc` agree on: the run's names, the
//! clock, the order of the samples, and the bytes a socket carries.

use shared_types::{FrameHeader, Instance, LevelEstimate, ServiceError, LAYOUT_VERSION};
use std::path::PathBuf;

/// Width of the benchmark's camera frame (a D435 colour stream at VGA).
pub const FRAME_WIDTH: u32 = 640;
/// Height of the benchmark's camera frame.
pub const FRAME_HEIGHT: u32 = 480;
/// Pixel bytes of one frame (RGB8).
pub const FRAME_PIXEL_BYTES: usize = FRAME_WIDTH as usize * FRAME_HEIGHT as usize * 3;

/// Bytes of a LevelEstimate on the socket: its fields, in their order.
pub const ESTIMATE_BYTES: usize = 48;
/// Bytes of a frame's header on the socket, before its pixels.
pub const FRAME_HEADER_BYTES: usize = 40;
/// Bytes of one frame on the socket.
pub const FRAME_WIRE_BYTES: usize = FRAME_HEADER_BYTES + FRAME_PIXEL_BYTES;

const _: () = assert!(std::mem::size_of::<LevelEstimate>() == ESTIMATE_BYTES);

/// The four ways a LevelEstimate travels, in the order they take turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatePath {
    /// iceoryx2, the receiver blocks on the wake-up event.
    Iceoryx2,
    /// Unix datagram socket, the receiver blocks in `recv`.
    Uds,
    /// iceoryx2, the receiver spins on `receive`.
    Iceoryx2Poll,
    /// Unix datagram socket, the receiver spins on a non-blocking `recv`.
    UdsPoll,
}

impl EstimatePath {
    /// Every path, in turn order.
    pub const ALL: [EstimatePath; 4] = [
        EstimatePath::Iceoryx2,
        EstimatePath::Uds,
        EstimatePath::Iceoryx2Poll,
        EstimatePath::UdsPoll,
    ];

    /// The path of estimate number `seq`: the paths take turns.
    pub fn of(seq: u64) -> EstimatePath {
        Self::ALL[(seq % Self::ALL.len() as u64) as usize]
    }
}

/// The two ways a frame travels, in the order they take turns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FramePath {
    /// iceoryx2: loaned uninitialised, written in place, wake-up event.
    Iceoryx2,
    /// Unix stream socket, blocking write and read.
    Uds,
}

impl FramePath {
    /// Every path, in turn order.
    pub const ALL: [FramePath; 2] = [FramePath::Iceoryx2, FramePath::Uds];

    /// The path of frame number `seq`.
    pub fn of(seq: u64) -> FramePath {
        Self::ALL[(seq % Self::ALL.len() as u64) as usize]
    }
}

/// The names of one run, derived from the receiver's pid, so that two runs
/// never meet.
#[derive(Debug, Clone)]
pub struct RunNames {
    pub instance: Instance,
    /// Private directory (0700) of the run's socket files.
    pub socket_dir: PathBuf,
}

impl RunNames {
    /// The names of the run whose receiver has process id `pid`.
    pub fn new(pid: u32) -> Result<RunNames, ServiceError> {
        Ok(RunNames {
            instance: Instance::new(&format!("bench-ipc-{pid}"))?,
            socket_dir: std::env::temp_dir().join(format!("pour-bench-ipc-{pid}")),
        })
    }

    /// The datagram socket the receiver blocks on.
    pub fn estimate_socket(&self) -> PathBuf {
        self.socket_dir.join("estimate.sock")
    }

    /// The datagram socket the receiver polls.
    pub fn estimate_poll_socket(&self) -> PathBuf {
        self.socket_dir.join("estimate-poll.sock")
    }

    /// The stream socket frames travel on.
    pub fn frame_socket(&self) -> PathBuf {
        self.socket_dir.join("frame.sock")
    }
}

/// CLOCK_MONOTONIC, ns: one clock for both processes of this machine.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec we own; CLOCK_MONOTONIC
    // always exists on Linux, so it cannot fail.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The estimate the sender sends as number `seq`, stamped `sent_ns`: what
/// perception publishes for a frame with a transparent container in it.
pub fn estimate(seq: u64, sent_ns: u64) -> LevelEstimate {
    LevelEstimate {
        flags: LevelEstimate::FLAG_LEVEL_VALID | LevelEstimate::FLAG_FOAM_SEEN,
        liquid_level: 0.55,
        foam_top_level: 0.6,
        confidence: 0.9,
        container_present: true,
        container_transparent: true,
        ..LevelEstimate::empty(seq, sent_ns)
    }
}

/// The header of frame number `seq`, stamped `sent_ns`.
pub fn frame_header(seq: u64, sent_ns: u64) -> FrameHeader {
    FrameHeader {
        width: FRAME_WIDTH,
        height: FRAME_HEIGHT,
        focal_px: 615.0,
        cx_px: FRAME_WIDTH as f32 / 2.0,
        cy_px: FRAME_HEIGHT as f32 / 2.0,
        seq,
        capture_time_ns: sent_ns,
    }
}

/// The value every pixel byte of frame `seq` carries, checked on arrival.
pub fn pixel_value(seq: u64) -> u8 {
    (seq % 251) as u8
}

/// Writes `e` field by field, in its own order and native byte order (both
/// ends are on this machine).
pub fn encode_estimate(e: &LevelEstimate, out: &mut [u8; ESTIMATE_BYTES]) {
    let mut w = Writer { out, at: 0 };
    w.put(&e.layout_version.to_ne_bytes());
    w.put(&e.flags.to_ne_bytes());
    w.put(&e.frame_seq.to_ne_bytes());
    w.put(&e.capture_time_ns.to_ne_bytes());
    w.put(&e.liquid_level.to_ne_bytes());
    w.put(&e.foam_top_level.to_ne_bytes());
    w.put(&e.confidence.to_ne_bytes());
    w.put(&e.processing_time_us.to_ne_bytes());
    w.put(&[
        u8::from(e.container_present),
        u8::from(e.container_transparent),
    ]);
    w.put(&e.reserved);
}

/// Reads what [`encode_estimate`] wrote; `None` when a flag byte is neither
/// 0 nor 1.
pub fn decode_estimate(bytes: &[u8; ESTIMATE_BYTES]) -> Option<LevelEstimate> {
    let mut r = Reader { bytes, at: 0 };
    Some(LevelEstimate {
        layout_version: u32::from_ne_bytes(r.take()),
        flags: u32::from_ne_bytes(r.take()),
        frame_seq: u64::from_ne_bytes(r.take()),
        capture_time_ns: u64::from_ne_bytes(r.take()),
        liquid_level: f32::from_ne_bytes(r.take()),
        foam_top_level: f32::from_ne_bytes(r.take()),
        confidence: f32::from_ne_bytes(r.take()),
        processing_time_us: u32::from_ne_bytes(r.take()),
        container_present: flag(r.take::<1>()[0])?,
        container_transparent: flag(r.take::<1>()[0])?,
        reserved: r.take(),
    })
}

/// Writes a frame's header (with the layout version) in `CameraFrame`'s
/// field order.
pub fn encode_frame_header(h: &FrameHeader, out: &mut [u8; FRAME_HEADER_BYTES]) {
    let mut w = Writer { out, at: 0 };
    w.put(&LAYOUT_VERSION.to_ne_bytes());
    w.put(&h.width.to_ne_bytes());
    w.put(&h.height.to_ne_bytes());
    w.put(&h.focal_px.to_ne_bytes());
    w.put(&h.seq.to_ne_bytes());
    w.put(&h.capture_time_ns.to_ne_bytes());
    w.put(&h.cx_px.to_ne_bytes());
    w.put(&h.cy_px.to_ne_bytes());
}

/// Reads what [`encode_frame_header`] wrote, with its layout version.
pub fn decode_frame_header(bytes: &[u8; FRAME_HEADER_BYTES]) -> (u32, FrameHeader) {
    let mut r = Reader { bytes, at: 0 };
    let layout = u32::from_ne_bytes(r.take());
    let width = u32::from_ne_bytes(r.take());
    let height = u32::from_ne_bytes(r.take());
    let focal_px = f32::from_ne_bytes(r.take());
    let seq = u64::from_ne_bytes(r.take());
    let capture_time_ns = u64::from_ne_bytes(r.take());
    let cx_px = f32::from_ne_bytes(r.take());
    let cy_px = f32::from_ne_bytes(r.take());
    let header = FrameHeader {
        width,
        height,
        focal_px,
        cx_px,
        cy_px,
        seq,
        capture_time_ns,
    };
    (layout, header)
}

fn flag(byte: u8) -> Option<bool> {
    match byte {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    }
}

struct Writer<'a, const N: usize> {
    out: &'a mut [u8; N],
    at: usize,
}

impl<const N: usize> Writer<'_, N> {
    fn put(&mut self, bytes: &[u8]) {
        self.out[self.at..self.at + bytes.len()].copy_from_slice(bytes);
        self.at += bytes.len();
    }
}

struct Reader<'a, const N: usize> {
    bytes: &'a [u8; N],
    at: usize,
}

impl<const N: usize> Reader<'_, N> {
    fn take<const K: usize>(&mut self) -> [u8; K] {
        let mut field = [0; K];
        field.copy_from_slice(&self.bytes[self.at..self.at + K]);
        self.at += K;
        field
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Validate;

    #[test]
    fn estimate_round_trip_works() {
        let sent = estimate(41, 123_456_789);
        assert!(sent.validate().is_ok());
        let mut bytes = [0; ESTIMATE_BYTES];
        encode_estimate(&sent, &mut bytes);
        assert_eq!(decode_estimate(&bytes), Some(sent));
    }

    #[test]
    fn estimate_bad_flag_byte_fails() {
        let mut bytes = [0; ESTIMATE_BYTES];
        encode_estimate(&estimate(1, 2), &mut bytes);
        bytes[40] = 7;
        assert_eq!(decode_estimate(&bytes), None);
    }

    #[test]
    fn frame_header_round_trip_works() {
        let sent = frame_header(9, 77);
        let mut bytes = [0; FRAME_HEADER_BYTES];
        encode_frame_header(&sent, &mut bytes);
        assert_eq!(decode_frame_header(&bytes), (LAYOUT_VERSION, sent));
    }

    #[test]
    fn paths_take_turns_works() {
        assert_eq!(EstimatePath::of(0), EstimatePath::Iceoryx2);
        assert_eq!(EstimatePath::of(5), EstimatePath::Uds);
        assert_eq!(FramePath::of(3), FramePath::Uds);
    }
}
