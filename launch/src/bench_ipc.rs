//! `pour bench ipc`: one-way latency between two processes of this
//! machine, iceoryx2 against a Unix socket, in the same run.
//!
//! The receiver (this process, node `rt-control`) opens everything, then
//! starts the sender (`pour bench ipc --peer-of PID`, node `perception`),
//! which sends, at a fixed rate and taking turns, a LevelEstimate on four
//! paths: iceoryx2 (`Instance::level_estimates`) woken by the
//! `wake/rt-control` event, a Unix datagram socket with a blocking `recv`,
//! and both again with the receiver spinning instead of blocking. Then a
//! 640x480 RGB frame on two paths: iceoryx2 (`Instance::camera_frames`,
//! loaned uninitialised and written in place, woken by `wake/perception`)
//! and a Unix stream socket (a 921,600-byte frame fits no datagram).
//!
//! Each sample carries its CLOCK_MONOTONIC send time; the receiver takes
//! the clock when the sample is in hand and records the difference in an
//! HDR histogram. The sender always sleeps between samples; in the polling
//! paths only the receiver spins (two spinning processes on 2 cores starve
//! each other).

mod receiver;
mod sender;
mod wire;

/// CLOCK_MONOTONIC, ns (the clock `pour bench rt` keeps its deadlines on too).
pub use wire::monotonic_ns;

use crate::supervisor::{self, Cell, SupervisorError};
use hdrhistogram::Histogram;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use serde::ser::{Serialize, SerializeMap, Serializer};
use shared_types::services::quiet_iceoryx2_log;
use shared_types::{InvalidSample, ServiceError};
use std::process::{ExitCode, ExitStatus};
use std::time::{Duration, Instant};
use wire::{EstimatePath, FramePath, RunNames};

/// Samples per path unless told: about 21 s in all.
pub const DEFAULT_SAMPLES: usize = 5000;
/// Estimates a second on each path unless told: half a controller's 1 kHz
/// tick, so that the four paths take turns every 0.5 ms and a slow sample
/// rarely runs into the next.
pub const DEFAULT_RATE_HZ: f64 = 500.0;
/// Frames a second on each path unless told: the two paths take turns
/// every 1 ms, twice what the socket's two 921,600-byte copies take here
/// at the median.
pub const DEFAULT_FRAME_RATE_HZ: f64 = 500.0;
/// Most samples per path (a run of about an hour and a half).
pub const MAX_SAMPLES: usize = 10_000_000;
/// Highest estimate rate a path (the four take turns at four times it).
pub const MAX_RATE_HZ: f64 = 20_000.0;
/// Highest frame rate a path.
pub const MAX_FRAME_RATE_HZ: f64 = 1000.0;

/// Estimates per path sent before the counted ones (page faults, caches,
/// first wake-ups) and not counted.
pub(crate) const WARMUP: usize = 100;
/// Frames per path sent before the counted ones: every chunk of the frame
/// service's segment is written once.
pub(crate) const FRAME_WARMUP: usize = 32;
/// How long the sender may take to start and connect.
pub(crate) const CONNECT_WAIT: Duration = Duration::from_secs(10);
/// Longest wait for one sample before looking at the sender.
pub(crate) const SAMPLE_WAIT: Duration = Duration::from_secs(2);
/// Largest latency a histogram holds (larger ones count as this), ns.
const HISTOGRAM_MAX_NS: u64 = 60_000_000_000;

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Counted samples per path (estimates and frames alike).
    pub samples: usize,
    /// Estimates a second on each path.
    pub rate_hz: f64,
    /// Frames a second on each path.
    pub frame_rate_hz: f64,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            samples: DEFAULT_SAMPLES,
            rate_hz: DEFAULT_RATE_HZ,
            frame_rate_hz: DEFAULT_FRAME_RATE_HZ,
        }
    }
}

impl Config {
    /// `Ok` when every value is inside its range.
    pub fn validate(&self) -> Result<(), BenchIpcError> {
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return Err(BenchIpcError::InvalidConfig("--samples must be 1-10000000"));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return Err(BenchIpcError::InvalidConfig(
                "--rate-hz must be above 0 and at most 20000",
            ));
        }
        if !(self.frame_rate_hz > 0.0 && self.frame_rate_hz <= MAX_FRAME_RATE_HZ) {
            return Err(BenchIpcError::InvalidConfig(
                "--frame-rate-hz must be above 0 and at most 1000",
            ));
        }
        Ok(())
    }
}

/// Why the benchmark could not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum BenchIpcError {
    /// A command-line value is out of its range.
    #[error("{0}")]
    InvalidConfig(&'static str),
    /// An iceoryx2 service or port could not be set up.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The sender could not be found or started.
    #[error(transparent)]
    Supervisor(#[from] SupervisorError),
    /// A histogram could not be created.
    #[error("cannot create a histogram: {0:?}")]
    Histogram(hdrhistogram::CreationError),
    /// A socket operation failed.
    #[error("{what}: {source}")]
    Io {
        what: &'static str,
        source: std::io::Error,
    },
    /// iceoryx2 could not loan a sample.
    #[error("cannot loan a sample: {0:?}")]
    Loan(LoanError),
    /// iceoryx2 could not send a sample.
    #[error("cannot send a sample: {0:?}")]
    Send(SendError),
    /// iceoryx2 could not receive a sample.
    #[error("cannot receive a sample: {0:?}")]
    Receive(ReceiveError),
    /// A wake-up event could not be sent.
    #[error("cannot notify: {0:?}")]
    Notify(NotifierNotifyError),
    /// Waiting on a wake-up event failed.
    #[error("cannot wait for a wake-up: {0:?}")]
    Wait(ListenerWaitError),
    /// A signal ended a wait.
    #[error("interrupted")]
    Interrupted,
    /// The other process did not connect in time.
    #[error("the other process did not connect within {} s", CONNECT_WAIT.as_secs())]
    ConnectTimeout,
    /// No sample came for [`SAMPLE_WAIT`] though the sender runs.
    #[error("no sample for {} s from the sender", SAMPLE_WAIT.as_secs())]
    Timeout,
    /// The sender ended before its last sample, or failed.
    #[error("the sender ended early ({})", supervisor::describe(*.0))]
    PeerExited(ExitStatus),
    /// A sample failed validation.
    #[error("sample {seq} refused: {why}")]
    Invalid { seq: u64, why: InvalidSample },
    /// A sample came out of turn (one was lost or repeated).
    #[error("sample {found} came where {expected} was due")]
    OutOfSequence { expected: u64, found: u64 },
    /// A datagram that is not one encoded LevelEstimate.
    #[error("a datagram of {bytes} bytes that is no LevelEstimate")]
    BadDatagram { bytes: usize },
    /// A frame whose size or pixels are not what was sent.
    #[error("frame {seq} arrived damaged")]
    CorruptFrame { seq: u64 },
    /// The benchmark's frame exceeds the frame contract.
    #[error("the benchmark frame exceeds the frame contract's maximum")]
    FrameTooLarge,
}

impl BenchIpcError {
    /// Wraps a socket error with what was being done.
    pub(crate) fn io(what: &'static str) -> impl Fn(std::io::Error) -> BenchIpcError + Copy {
        move |source| BenchIpcError::Io { what, source }
    }
}

/// Latency figures of one path, us.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// The floor: the path's own cost with no scheduling delay in it.
    pub min_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Percentiles {
    fn of(histogram: &Histogram<u64>) -> Percentiles {
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            min_us: us(histogram.min()),
            p50_us: us(histogram.value_at_quantile(0.5)),
            p99_us: us(histogram.value_at_quantile(0.99)),
            p999_us: us(histogram.value_at_quantile(0.999)),
            max_us: us(histogram.max()),
        }
    }
}

/// What `pour bench ipc` reports. The JSON fields are an interface: add,
/// never rename or drop.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures {
    pub config: Config,
    /// The 1-minute load average before and after the run (`None`:
    /// /proc/loadavg unreadable).
    pub load_average_1m: (Option<f64>, Option<f64>),
    /// Share of this machine's CPU time the hypervisor took (steal) during
    /// the run, % (`None`: /proc/stat unreadable).
    pub steal_pct: Option<f64>,
    /// By [`EstimatePath::ALL`] order.
    pub estimates: [Percentiles; 4],
    /// By [`FramePath::ALL`] order.
    pub frames: [Percentiles; 2],
}

/// JSON name prefixes of the estimate paths, by [`EstimatePath::ALL`].
const ESTIMATE_KEYS: [&str; 4] = ["iceoryx2", "uds", "iceoryx2_poll", "uds_poll"];
/// JSON name prefixes of the frame paths, by [`FramePath::ALL`].
const FRAME_KEYS: [&str; 2] = ["frame_iceoryx2", "frame_uds"];
/// Table labels of the estimate paths.
const ESTIMATE_LABELS: [&str; 4] = [
    "estimate, iceoryx2, event wake-up",
    "estimate, Unix datagram, blocking recv",
    "estimate, iceoryx2, receiver spins",
    "estimate, Unix datagram, receiver spins",
];
/// Table labels of the frame paths.
const FRAME_LABELS: [&str; 2] = [
    "frame, iceoryx2 zero copy, event wake-up",
    "frame, Unix stream, blocking read",
];

impl Serialize for Figures {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("samples", &self.config.samples)?;
        map.serialize_entry("rate_hz", &self.config.rate_hz)?;
        map.serialize_entry("frame_rate_hz", &self.config.frame_rate_hz)?;
        map.serialize_entry("warmup_samples", &WARMUP)?;
        map.serialize_entry("frame_warmup_samples", &FRAME_WARMUP)?;
        map.serialize_entry("frame_bytes", &wire::FRAME_PIXEL_BYTES)?;
        map.serialize_entry("estimate_socket", "unix datagram")?;
        map.serialize_entry("frame_socket", "unix stream")?;
        map.serialize_entry("polling_spins", "receiver")?;
        map.serialize_entry("load_average_1m_start", &self.load_average_1m.0)?;
        map.serialize_entry("load_average_1m_end", &self.load_average_1m.1)?;
        map.serialize_entry("steal_pct", &self.steal_pct)?;
        let paths = ESTIMATE_KEYS
            .iter()
            .zip(&self.estimates)
            .chain(FRAME_KEYS.iter().zip(&self.frames));
        for (key, p) in paths {
            map.serialize_entry(&format!("{key}_min_us"), &p.min_us)?;
            map.serialize_entry(&format!("{key}_p50_us"), &p.p50_us)?;
            map.serialize_entry(&format!("{key}_p99_us"), &p.p99_us)?;
            map.serialize_entry(&format!("{key}_p999_us"), &p.p999_us)?;
            map.serialize_entry(&format!("{key}_max_us"), &p.max_us)?;
        }
        map.end()
    }
}

impl Figures {
    /// The figures for a person: a row per path and the socket's p99
    /// against iceoryx2's.
    pub fn table(&self) -> String {
        let c = &self.config;
        let load = |l: Option<f64>| l.map_or("?".to_string(), |l| format!("{l:.2}"));
        let mut out = format!(
            "pour bench ipc: {} samples a path (after {WARMUP} and {FRAME_WARMUP} not counted), \
             estimates at {} Hz a path, {}x{} RGB frames ({} B) at {} Hz a path; \
             load average {} -> {}, CPU time stolen by the hypervisor {}\n\n",
            c.samples,
            c.rate_hz,
            wire::FRAME_WIDTH,
            wire::FRAME_HEIGHT,
            wire::FRAME_PIXEL_BYTES,
            c.frame_rate_hz,
            load(self.load_average_1m.0),
            load(self.load_average_1m.1),
            self.steal_pct
                .map_or("?".to_string(), |s| format!("{s:.1} %")),
        );
        out.push_str(&format!(
            "{:<42} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            "one-way latency, us", "min", "p50", "p99", "p99.9", "max"
        ));
        let rows = ESTIMATE_LABELS
            .iter()
            .zip(&self.estimates)
            .chain(FRAME_LABELS.iter().zip(&self.frames));
        for (label, p) in rows {
            out.push_str(&format!(
                "{label:<42} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2}\n",
                p.min_us, p.p50_us, p.p99_us, p.p999_us, p.max_us
            ));
        }
        let ratio = |socket: &Percentiles, iceoryx2: &Percentiles| socket.p99_us / iceoryx2.p99_us;
        out.push_str(&format!(
            "\np99, socket / iceoryx2: blocking {:.1}x, receiver spinning {:.1}x, frame {:.1}x\n\
             (polling: only the receiver spins; the sender sleeps between samples)\n",
            ratio(&self.estimates[1], &self.estimates[0]),
            ratio(&self.estimates[3], &self.estimates[2]),
            ratio(&self.frames[1], &self.frames[0]),
        ));
        out
    }
}

/// `pour bench ipc`: the receiver and its report, or (`peer_of`) the
/// sender of the receiver with that pid. One line on stderr on failure.
pub fn cli(config: Config, json: bool, peer_of: Option<u32>) -> ExitCode {
    if let Some(pid) = peer_of {
        return match sender::run(&config, pid) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("pour bench ipc (sender): {e}");
                ExitCode::from(2)
            }
        };
    }
    match run(&config) {
        Ok(figures) if json => match serde_json::to_string(&figures) {
            Ok(text) => {
                println!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("pour: cannot write JSON: {e}");
                ExitCode::FAILURE
            }
        },
        Ok(figures) => {
            print!("{}", figures.table());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pour: bench ipc: {e}");
            ExitCode::from(2)
        }
    }
}

/// Runs the benchmark: starts the sender, receives every sample, returns
/// the figures.
pub fn run(config: &Config) -> Result<Figures, BenchIpcError> {
    config.validate()?;
    quiet_iceoryx2_log();
    let load_start = load_average_1m();
    let cpu_start = cpu_time();
    let names = RunNames::new(std::process::id())?;
    let node = names.instance.node("rt-control")?;
    let socket_dir = receiver::SocketDir::create(&names)?;
    let mut ports = receiver::Ports::open(&node, &names)?;
    let mut estimate_histograms = histograms::<4>()?;
    let mut frame_histograms = histograms::<2>()?;

    let mut peer = Cell::default();
    let pour = supervisor::sibling(&supervisor::binary_dir(), "pour")?;
    let args = [
        "bench".to_string(),
        "ipc".to_string(),
        format!("--samples={}", config.samples),
        format!("--rate-hz={}", config.rate_hz),
        format!("--frame-rate-hz={}", config.frame_rate_hz),
        format!("--peer-of={}", std::process::id()),
    ];
    peer.spawn("sender", &pour, &args)?;
    let deadline = Instant::now() + CONNECT_WAIT;
    while !ports.accept()? {
        if let Some((_, status)) = peer.exited() {
            return Err(BenchIpcError::PeerExited(status));
        }
        if Instant::now() > deadline {
            return Err(BenchIpcError::ConnectTimeout);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // Connected sockets no longer need their files: nothing is left behind
    // from here on, whatever ends the run.
    drop(socket_dir);

    let warm = (WARMUP * EstimatePath::ALL.len()) as u64;
    let total = warm + (config.samples * EstimatePath::ALL.len()) as u64;
    for seq in 0..total {
        let path = EstimatePath::of(seq);
        let arrival = ports.estimate(path).map_err(|e| blame_peer(e, &mut peer))?;
        record(&mut estimate_histograms, path as usize, seq, warm, arrival)?;
    }
    let warm = (FRAME_WARMUP * FramePath::ALL.len()) as u64;
    let total = warm + (config.samples * FramePath::ALL.len()) as u64;
    for seq in 0..total {
        let path = FramePath::of(seq);
        let arrival = ports.frame(path).map_err(|e| blame_peer(e, &mut peer))?;
        record(&mut frame_histograms, path as usize, seq, warm, arrival)?;
    }
    wait_for_exit(&mut peer)?;

    Ok(Figures {
        config: *config,
        load_average_1m: (load_start, load_average_1m()),
        steal_pct: steal_pct(cpu_start, cpu_time()),
        estimates: estimate_histograms.each_ref().map(Percentiles::of),
        frames: frame_histograms.each_ref().map(Percentiles::of),
    })
}

fn histograms<const N: usize>() -> Result<[Histogram<u64>; N], BenchIpcError> {
    let one =
        Histogram::new_with_bounds(1, HISTOGRAM_MAX_NS, 3).map_err(BenchIpcError::Histogram)?;
    Ok(std::array::from_fn(|_| one.clone()))
}

/// Counts `arrival` (sample `seq`) on path `path` once past the warm-up.
fn record(
    histograms: &mut [Histogram<u64>],
    path: usize,
    seq: u64,
    warm: u64,
    arrival: receiver::Arrival,
) -> Result<(), BenchIpcError> {
    if arrival.seq != seq {
        return Err(BenchIpcError::OutOfSequence {
            expected: seq,
            found: arrival.seq,
        });
    }
    if seq >= warm {
        histograms[path].saturating_record(arrival.received_ns.saturating_sub(arrival.sent_ns));
    }
    Ok(())
}

/// A timeout is the sender's failure when it has exited.
fn blame_peer(e: BenchIpcError, peer: &mut Cell) -> BenchIpcError {
    match (e, peer.exited()) {
        (BenchIpcError::Timeout, Some((_, status))) => BenchIpcError::PeerExited(status),
        (e, _) => e,
    }
}

/// Waits for the sender to end after its last sample; it must succeed.
fn wait_for_exit(peer: &mut Cell) -> Result<(), BenchIpcError> {
    let deadline = Instant::now() + CONNECT_WAIT;
    loop {
        match peer.exited() {
            Some((_, status)) if status.success() => return Ok(()),
            Some((_, status)) => return Err(BenchIpcError::PeerExited(status)),
            None if Instant::now() > deadline => return Err(BenchIpcError::Timeout),
            None => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

/// The 1-minute load average of this machine.
fn load_average_1m() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

/// This machine's CPU time so far, all CPUs: (total, stolen), ticks.
fn cpu_time() -> Option<(u64, u64)> {
    let text = std::fs::read_to_string("/proc/stat").ok()?;
    let fields: Vec<u64> = text
        .lines()
        .next()?
        .split_whitespace()
        .skip(1)
        .map(|f| f.parse().ok())
        .collect::<Option<_>>()?;
    // user nice system idle iowait irq softirq steal (guest time is
    // already inside user and nice).
    let steal = *fields.get(7)?;
    Some((fields.iter().take(8).sum(), steal))
}

/// Steal between two readings of [`cpu_time`], % of all CPU time.
fn steal_pct(start: Option<(u64, u64)>, end: Option<(u64, u64)>) -> Option<f64> {
    let ((total0, steal0), (total1, steal1)) = (start?, end?);
    let total = total1.checked_sub(total0).filter(|&t| t > 0)?;
    Some(100.0 * steal1.saturating_sub(steal0) as f64 / total as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_default_valid_works() {
        assert!(Config::default().validate().is_ok());
    }

    #[test]
    fn config_out_of_range_fails() {
        let bad = [
            Config {
                samples: 0,
                ..Config::default()
            },
            Config {
                rate_hz: f64::NAN,
                ..Config::default()
            },
            Config {
                frame_rate_hz: 0.0,
                ..Config::default()
            },
        ];
        for config in bad {
            assert!(matches!(
                config.validate(),
                Err(BenchIpcError::InvalidConfig(_))
            ));
        }
    }

    #[test]
    fn percentiles_ordered_works() {
        let mut h = histograms::<1>().unwrap();
        for ns in 1..=10_000u64 {
            h[0].saturating_record(ns * 100);
        }
        let p = Percentiles::of(&h[0]);
        assert!(
            p.min_us <= p.p50_us
                && p.p50_us <= p.p99_us
                && p.p99_us <= p.p999_us
                && p.p999_us <= p.max_us
        );
        assert!((p.p50_us - 500.0).abs() < 1.0);
    }
}
