//! Fault: what went wrong, as the controller names it in its status, so
//! that the operator's line and `--json` say which fault ended a pour (the
//! outcome says only which kind).

use crate::InvalidSample;

/// The first fault the controller saw in the current request (`None` while
/// there is none). Carried as `u32` in `ControllerStatus::fault`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    None = 0,
    /// An estimate built from another layout version.
    EstimateLayout = 1,
    /// An estimate with a NaN or infinite field.
    EstimateNotFinite = 2,
    /// An estimate with a field outside its range (a level below 0 or far
    /// above the rim, foam below the liquid).
    EstimateOutOfRange = 3,
    /// An estimate with flag bits this layout does not define.
    EstimateUndefined = 4,
    /// An estimate whose frame sequence went backwards or repeated.
    EstimateOutOfSequence = 5,
    /// An estimate of a frame captured after the robot's present time.
    EstimateFromFuture = 6,
    /// An estimate of a frame older than the estimate deadline on arrival.
    EstimateTooOld = 7,
    /// Estimates arriving far faster than the camera's frame rate.
    EstimateFlood = 8,
    /// Estimates from a second publisher during a pour.
    SecondEstimatePublisher = 9,
    /// Perception saw the same image again and again (a frozen camera).
    CameraFrozen = 10,
    /// Perception saw a black image.
    CameraDark = 11,
    /// Perception saw a saturated (white) image.
    CameraSaturated = 12,
    /// The robot's clock stopped: no tick within the clock deadline.
    RobotClockLost = 13,
    /// The robot stopped on a reflex (its fault bits in the arm state).
    RobotReflex = 14,
}

impl Fault {
    /// Every fault, by value.
    pub const ALL: [Fault; 15] = [
        Fault::None,
        Fault::EstimateLayout,
        Fault::EstimateNotFinite,
        Fault::EstimateOutOfRange,
        Fault::EstimateUndefined,
        Fault::EstimateOutOfSequence,
        Fault::EstimateFromFuture,
        Fault::EstimateTooOld,
        Fault::EstimateFlood,
        Fault::SecondEstimatePublisher,
        Fault::CameraFrozen,
        Fault::CameraDark,
        Fault::CameraSaturated,
        Fault::RobotClockLost,
        Fault::RobotReflex,
    ];

    /// The fault for a raw value; `None` for one this layout does not define.
    pub fn from_u32(value: u32) -> Option<Fault> {
        Fault::ALL.get(value as usize).copied()
    }

    /// The fault a refused estimate stands for.
    pub fn of_estimate(why: InvalidSample) -> Fault {
        match why {
            InvalidSample::LayoutVersion { .. } => Fault::EstimateLayout,
            InvalidSample::NotFinite(_) => Fault::EstimateNotFinite,
            InvalidSample::OutOfRange(_) => Fault::EstimateOutOfRange,
            InvalidSample::Undefined(_) => Fault::EstimateUndefined,
            InvalidSample::OutOfSequence => Fault::EstimateOutOfSequence,
        }
    }

    /// The name used in `--json` (`none` or the fault).
    pub fn name(self) -> &'static str {
        match self {
            Fault::None => "none",
            Fault::EstimateLayout => "estimate_layout",
            Fault::EstimateNotFinite => "estimate_not_finite",
            Fault::EstimateOutOfRange => "estimate_out_of_range",
            Fault::EstimateUndefined => "estimate_undefined_bits",
            Fault::EstimateOutOfSequence => "estimate_out_of_sequence",
            Fault::EstimateFromFuture => "estimate_from_future",
            Fault::EstimateTooOld => "estimate_too_old",
            Fault::EstimateFlood => "estimate_flood",
            Fault::SecondEstimatePublisher => "second_estimate_publisher",
            Fault::CameraFrozen => "camera_frozen",
            Fault::CameraDark => "camera_dark",
            Fault::CameraSaturated => "camera_saturated",
            Fault::RobotClockLost => "robot_clock_lost",
            Fault::RobotReflex => "robot_reflex",
        }
    }

    /// One line for the operator.
    pub fn describe(self) -> &'static str {
        match self {
            Fault::None => "no fault",
            Fault::EstimateLayout => "an estimate from another layout version",
            Fault::EstimateNotFinite => "an estimate with a NaN or infinite level",
            Fault::EstimateOutOfRange => "an estimate with a level out of range",
            Fault::EstimateUndefined => "an estimate with undefined flag bits",
            Fault::EstimateOutOfSequence => {
                "estimates whose frame sequence went backwards or repeated"
            }
            Fault::EstimateFromFuture => "an estimate of a frame from the future",
            Fault::EstimateTooOld => "an estimate of a frame older than the deadline",
            Fault::EstimateFlood => "estimates far faster than the camera's frame rate",
            Fault::SecondEstimatePublisher => "estimates from a second publisher",
            Fault::CameraFrozen => "the camera image froze (the same image again and again)",
            Fault::CameraDark => "the camera image went black",
            Fault::CameraSaturated => "the camera image saturated",
            Fault::RobotClockLost => "the robot's clock stopped",
            Fault::RobotReflex => "the robot stopped on a reflex",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_values_round_trip_works() {
        for f in Fault::ALL {
            assert_eq!(Fault::from_u32(f as u32), Some(f));
        }
        assert_eq!(Fault::from_u32(Fault::ALL.len() as u32), None);
        let mut names: Vec<_> = Fault::ALL.iter().map(|f| f.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Fault::ALL.len(), "names are unique");
    }
}
