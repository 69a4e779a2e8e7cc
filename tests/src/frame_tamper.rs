//! What the `frame-tamper` binary (`src/bin/frame_tamper.rs`) does to the
//! camera, as its environment asks, and the report it leaves: shared by
//! the binary and the tests that read its report, so both agree.
//!
//! The tamperer sits between pour-sim's camera and perception, outside the
//! product: perception reads the service the tamperer publishes
//! (`--camera-service`), nothing in either knows it is there.

use std::path::{Path, PathBuf};

/// The fault to inject: `freeze`, `black`, `saturate` or `stop` (unset or
/// `none`: relay every frame as it is).
pub const FAULT_ENV: &str = "POUR_FRAME_FAULT";
/// Frames relayed as they are before the fault starts (default
/// [`DEFAULT_AFTER_FRAMES`]).
pub const AFTER_FRAMES_ENV: &str = "POUR_FRAME_FAULT_AFTER_FRAMES";
/// File the injection is written to ([`Injection`]), if set.
pub const REPORT_ENV: &str = "POUR_FRAME_FAULT_REPORT";
/// 300 frames: 5 s at 60 Hz, mid-pour for a 60 % coke pour.
pub const DEFAULT_AFTER_FRAMES: u64 = 300;
/// The camera service the tamperer publishes under, and perception reads.
pub const TAMPERED_FRAMES: &str = "camera/tampered";

/// A camera fault, as the tamperer makes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFault {
    /// The last good image again and again, with new sequence numbers and
    /// times (a driver resending its last buffer).
    Freeze,
    /// Every pixel 0 (lens covered, sensor dead).
    Black,
    /// Every pixel 255 (a flash into the lens, exposure run away).
    Saturate,
    /// No more frames (a cable pulled): neither frames nor wake-ups.
    Stop,
}

impl FrameFault {
    /// Every fault.
    pub const ALL: [FrameFault; 4] = [
        FrameFault::Freeze,
        FrameFault::Black,
        FrameFault::Saturate,
        FrameFault::Stop,
    ];

    /// The name in [`FAULT_ENV`].
    pub fn name(self) -> &'static str {
        match self {
            FrameFault::Freeze => "freeze",
            FrameFault::Black => "black",
            FrameFault::Saturate => "saturate",
            FrameFault::Stop => "stop",
        }
    }

    /// The fault named `name`; `Ok(None)` for `none`.
    pub fn parse(name: &str) -> Result<Option<FrameFault>, TamperError> {
        if name == "none" {
            return Ok(None);
        }
        FrameFault::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .map(Some)
            .ok_or_else(|| TamperError::UnknownFault(name.to_string()))
    }
}

/// Why the tamperer's environment or report cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TamperError {
    #[error("{FAULT_ENV}={0}: not one of none, freeze, black, saturate, stop")]
    UnknownFault(String),
    #[error("{AFTER_FRAMES_ENV}={0}: not a whole number of frames of at least 1")]
    BadAfterFrames(String),
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("{0}: not an injection report ({1})")]
    BadReport(PathBuf, &'static str),
}

/// What the environment asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultPlan {
    /// `None`: a plain relay.
    pub fault: Option<FrameFault>,
    /// Frames relayed as they are first.
    pub after_frames: u64,
    pub report: Option<PathBuf>,
}

impl FaultPlan {
    /// The plan in this process's environment.
    pub fn from_env() -> Result<FaultPlan, TamperError> {
        let var = |name| std::env::var(name).ok().filter(|v| !v.is_empty());
        FaultPlan::from_vars(
            var(FAULT_ENV).as_deref(),
            var(AFTER_FRAMES_ENV).as_deref(),
            var(REPORT_ENV).map(PathBuf::from),
        )
    }

    /// The plan for these values of the three variables.
    pub fn from_vars(
        fault: Option<&str>,
        after_frames: Option<&str>,
        report: Option<PathBuf>,
    ) -> Result<FaultPlan, TamperError> {
        let fault = fault.map_or(Ok(None), FrameFault::parse)?;
        // At least one good frame: a freeze repeats the last one.
        let after_frames = match after_frames {
            None => DEFAULT_AFTER_FRAMES,
            Some(text) => text
                .parse::<u64>()
                .ok()
                .filter(|&n| n >= 1)
                .ok_or_else(|| TamperError::BadAfterFrames(text.to_string()))?,
        };
        Ok(FaultPlan {
            fault,
            after_frames,
            report,
        })
    }
}

/// The first tampered frame: when the fault started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    pub fault: FrameFault,
    /// Its sequence number.
    pub seq: u64,
    /// Its capture time on the robot's clock, ns.
    pub capture_time_ns: u64,
}

impl Injection {
    /// Writes the report (`key=value` lines).
    pub fn write(&self, path: &Path) -> Result<(), TamperError> {
        let text = format!(
            "fault={}\nseq={}\ncapture_time_ns={}\n",
            self.fault.name(),
            self.seq,
            self.capture_time_ns
        );
        std::fs::write(path, text).map_err(|e| TamperError::Io(path.to_path_buf(), e))
    }

    /// Reads a report [`Injection::write`] wrote.
    pub fn read(path: &Path) -> Result<Injection, TamperError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| TamperError::Io(path.to_path_buf(), e))?;
        let bad = |why| TamperError::BadReport(path.to_path_buf(), why);
        let value = |key: &str| {
            text.lines()
                .find_map(|line| line.strip_prefix(key)?.strip_prefix('='))
        };
        let fault = FrameFault::parse(value("fault").ok_or_else(|| bad("no fault"))?)
            .ok()
            .flatten()
            .ok_or_else(|| bad("an unknown fault"))?;
        let number = |key, why| {
            value(key)
                .and_then(|v| v.parse::<u64>().ok())
                .ok_or_else(|| bad(why))
        };
        Ok(Injection {
            fault,
            seq: number("seq", "no seq")?,
            capture_time_ns: number("capture_time_ns", "no capture_time_ns")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_plan_from_vars_works() {
        let plan = FaultPlan::from_vars(Some("freeze"), Some("12"), None).unwrap();
        assert_eq!(plan.fault, Some(FrameFault::Freeze));
        assert_eq!(plan.after_frames, 12);
        let relay = FaultPlan::from_vars(None, None, None).unwrap();
        assert_eq!(relay.fault, None);
        assert_eq!(relay.after_frames, DEFAULT_AFTER_FRAMES);
        assert_eq!(FrameFault::parse("none").unwrap(), None);
        for f in FrameFault::ALL {
            assert_eq!(FrameFault::parse(f.name()).unwrap(), Some(f));
        }
    }

    #[test]
    fn fault_plan_bad_vars_fails() {
        assert!(matches!(
            FaultPlan::from_vars(Some("melt"), None, None),
            Err(TamperError::UnknownFault(_))
        ));
        for after in ["0", "-3", "ten"] {
            assert!(matches!(
                FaultPlan::from_vars(Some("black"), Some(after), None),
                Err(TamperError::BadAfterFrames(_))
            ));
        }
    }

    #[test]
    fn injection_report_round_trip_works() {
        let path = std::env::temp_dir().join(format!("tamper-report-{}", std::process::id()));
        let injection = Injection {
            fault: FrameFault::Saturate,
            seq: 300,
            capture_time_ns: 5_000_000_000,
        };
        injection.write(&path).unwrap();
        let read = Injection::read(&path);
        std::fs::write(&path, "fault=saturate\n").unwrap();
        let partial = Injection::read(&path);
        let _ = std::fs::remove_file(&path);
        assert_eq!(read.unwrap(), injection);
        assert!(matches!(partial, Err(TamperError::BadReport(..))));
    }
}
