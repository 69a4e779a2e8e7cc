//! Validation of every received sample, in one place: layout version,
//! NaN and range of every field, known flag bits, and sequence order.
//! A process reads a sample, calls `validate`, and uses it only on `Ok`.

use crate::level::{LEVEL_MAX, LEVEL_MIN, LIQUID_LEVEL_MAX};
use crate::{
    ArmCommand, ArmState, ControllerStatus, LevelEstimate, Outcome, PourRequest, ScaleReading,
    Stage,
};
use crate::{CameraFrame, LAYOUT_VERSION};

/// Why a received sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum InvalidSample {
    /// Built from another version of the contracts.
    #[error("layout version {found}, expected {}", LAYOUT_VERSION)]
    LayoutVersion { found: u32 },
    /// A float field is NaN or infinite.
    #[error("field {0} is not finite")]
    NotFinite(&'static str),
    /// A field is outside its allowed range.
    #[error("field {0} is out of range")]
    OutOfRange(&'static str),
    /// Flag or enum bits this layout version does not define.
    #[error("field {0} has undefined bits or values")]
    Undefined(&'static str),
    /// The sequence number or time did not increase.
    #[error("sequence went backwards or repeated")]
    OutOfSequence,
}

/// A message that can be checked on arrival.
pub trait Validate {
    /// `Ok` when every field is usable.
    fn validate(&self) -> Result<(), InvalidSample>;
}

fn layout(found: u32) -> Result<(), InvalidSample> {
    if found == LAYOUT_VERSION {
        Ok(())
    } else {
        Err(InvalidSample::LayoutVersion { found })
    }
}

fn finite_in(name: &'static str, value: f32, min: f32, max: f32) -> Result<(), InvalidSample> {
    if !value.is_finite() {
        Err(InvalidSample::NotFinite(name))
    } else if value < min || value > max {
        Err(InvalidSample::OutOfRange(name))
    } else {
        Ok(())
    }
}

fn finite_joints(name: &'static str, values: &[f64], limit: f64) -> Result<(), InvalidSample> {
    for v in values {
        if !v.is_finite() {
            return Err(InvalidSample::NotFinite(name));
        }
        if v.abs() > limit {
            return Err(InvalidSample::OutOfRange(name));
        }
    }
    Ok(())
}

impl Validate for LevelEstimate {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        if self.flags & !LevelEstimate::FLAGS_KNOWN != 0 {
            return Err(InvalidSample::Undefined("flags"));
        }
        finite_in(
            "liquid_level",
            self.liquid_level,
            LEVEL_MIN,
            LIQUID_LEVEL_MAX,
        )?;
        finite_in("foam_top_level", self.foam_top_level, LEVEL_MIN, LEVEL_MAX)?;
        finite_in("confidence", self.confidence, 0.0, 1.0)?;
        if self.foam_top_level < self.liquid_level {
            return Err(InvalidSample::OutOfRange("foam_top_level"));
        }
        if self.level_valid() && !self.container_present {
            return Err(InvalidSample::OutOfRange("flags"));
        }
        Ok(())
    }
}

impl Validate for PourRequest {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        let kind = self.kind().ok_or(InvalidSample::Undefined("kind"))?;
        if self.request_id == 0 {
            return Err(InvalidSample::OutOfRange("request_id"));
        }
        if kind == crate::RequestKind::CalibrationStep {
            // Past upright and short of the joint's range; the controller
            // checks it against its own largest tilt.
            finite_in("hold_tilt_rad", self.hold_tilt_rad, 0.0, 3.2)?;
        }
        if kind != crate::RequestKind::Abort {
            if kind == crate::RequestKind::Pour {
                if !self.target_level.is_finite() {
                    return Err(InvalidSample::NotFinite("target_level"));
                }
                if self.target_level <= 0.0 || self.target_level > 1.0 {
                    return Err(InvalidSample::OutOfRange("target_level"));
                }
            }
            if self.drink.as_str().is_none() {
                return Err(InvalidSample::Undefined("drink"));
            }
            if self.container.as_str().is_none() {
                return Err(InvalidSample::Undefined("container"));
            }
        }
        Ok(())
    }
}

impl Validate for ControllerStatus {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        Stage::from_u32(self.stage).ok_or(InvalidSample::Undefined("stage"))?;
        Outcome::from_u32(self.outcome).ok_or(InvalidSample::Undefined("outcome"))?;
        finite_in("tilt_rad", self.tilt_rad, -4.0, 4.0)?;
        finite_in("tilt_goal_rad", self.tilt_goal_rad, -4.0, 4.0)?;
        finite_in("liquid_level", self.liquid_level, LEVEL_MIN, LEVEL_MAX)?;
        finite_in("foam_top_level", self.foam_top_level, LEVEL_MIN, LEVEL_MAX)?;
        finite_in("poured_volume_ml", self.poured_volume_ml, -1.0, 10_000.0)?;
        finite_in("model_poured_ml", self.model_poured_ml, -1.0, 10_000.0)?;
        finite_in(
            "liquid_level_now",
            self.liquid_level_now,
            LEVEL_MIN,
            LEVEL_MAX,
        )?;
        finite_in("estimate_age_ms", self.estimate_age_ms, 0.0, f32::MAX)?;
        finite_in("pour_time_ms", self.pour_time_ms, 0.0, f32::MAX)?;
        finite_in("max_tilt_rad", self.max_tilt_rad, -4.0, 4.0)?;
        let t = &self.timing;
        for (name, v) in [
            ("timing.compute_p50_us", t.compute_p50_us),
            ("timing.compute_p99_us", t.compute_p99_us),
            ("timing.compute_max_us", t.compute_max_us),
            ("timing.period_p99_us", t.period_p99_us),
            ("timing.period_max_us", t.period_max_us),
            ("timing.estimate_age_p99_ms", t.estimate_age_p99_ms),
            ("timing.estimate_age_max_ms", t.estimate_age_max_ms),
        ] {
            finite_in(name, v, 0.0, f32::MAX)?;
        }
        if self.flags & !ControllerStatus::FLAGS_KNOWN != 0 {
            return Err(InvalidSample::Undefined("flags"));
        }
        crate::Fault::from_u32(self.fault).ok_or(InvalidSample::Undefined("fault"))?;
        Ok(())
    }
}

/// No Panda joint goes past +-3.1 rad; a value beyond is garbage.
const JOINT_ABS_MAX_RAD: f64 = 3.2;
const JOINT_ABS_MAX_RAD_S: f64 = 10.0;

impl Validate for ArmState {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        if self.faults & !ArmState::FAULTS_KNOWN != 0 {
            return Err(InvalidSample::Undefined("faults"));
        }
        finite_joints("q_rad", &self.q_rad, JOINT_ABS_MAX_RAD)?;
        finite_joints("dq_rad_s", &self.dq_rad_s, JOINT_ABS_MAX_RAD_S)?;
        finite_joints("q_cmd_rad", &self.q_cmd_rad, JOINT_ABS_MAX_RAD)
    }
}

impl Validate for ArmCommand {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        finite_joints("q_rad", &self.q_rad, JOINT_ABS_MAX_RAD)
    }
}

impl Validate for ScaleReading {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        finite_in("mass_g", self.mass_g, -100.0, 100_000.0)?;
        finite_in("density_g_ml", self.density_g_ml, 0.1, 10.0)?;
        for (name, v) in [
            ("truth_volume_ml", self.truth_volume_ml),
            ("truth_can_ml", self.truth_can_ml),
            ("truth_in_flight_ml", self.truth_in_flight_ml),
            ("truth_spill_ml", self.truth_spill_ml),
            ("truth_dribble_ml", self.truth_dribble_ml),
        ] {
            finite_in(name, v, -1.0, 100_000.0)?;
        }
        finite_in("truth_level", self.truth_level, LEVEL_MIN, LEVEL_MAX)?;
        finite_in(
            "truth_foam_top_level",
            self.truth_foam_top_level,
            LEVEL_MIN,
            100.0,
        )?;
        finite_in("truth_tilt_rad", self.truth_tilt_rad, -4.0, 4.0)?;
        if !self.truth_scale_level.is_finite() {
            return Err(InvalidSample::NotFinite("truth_scale_level"));
        }
        Ok(())
    }
}

impl Validate for CameraFrame {
    fn validate(&self) -> Result<(), InvalidSample> {
        layout(self.layout_version)?;
        if self.width == 0 || self.width as usize > crate::FRAME_MAX_WIDTH {
            return Err(InvalidSample::OutOfRange("width"));
        }
        if self.height == 0 || self.height as usize > crate::FRAME_MAX_HEIGHT {
            return Err(InvalidSample::OutOfRange("height"));
        }
        // 0 means "not reported"; anything else must be a usable lens.
        if self.focal_px != 0.0 {
            finite_in("focal_px", self.focal_px, 10.0, 10_000.0)?;
        }
        finite_in("cx_px", self.cx_px, 0.0, self.width as f32)?;
        finite_in("cy_px", self.cy_px, 0.0, self.height as f32)?;
        Ok(())
    }
}

/// Refuses a sequence number that does not increase (a restarted or rogue
/// publisher, or a replayed sample). The first sample is always accepted.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceCheck {
    last: Option<u64>,
}

impl SequenceCheck {
    /// A check that has seen nothing yet.
    pub const fn new() -> SequenceCheck {
        SequenceCheck { last: None }
    }

    /// `Ok` and remembers `seq` when it is newer than the last one accepted.
    pub fn accept(&mut self, seq: u64) -> Result<(), InvalidSample> {
        match self.last {
            Some(last) if seq <= last => Err(InvalidSample::OutOfSequence),
            _ => {
                self.last = Some(seq);
                Ok(())
            }
        }
    }

    /// The last sequence number accepted.
    pub fn last(&self) -> Option<u64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FixedName;

    fn estimate() -> LevelEstimate {
        LevelEstimate::seen(1, 1_000_000, 0.4, 0.45)
    }

    #[test]
    fn level_estimate_good_works() {
        assert_eq!(estimate().validate(), Ok(()));
    }

    #[test]
    fn level_estimate_nan_fails() {
        let e = LevelEstimate {
            liquid_level: f32::NAN,
            ..estimate()
        };
        assert_eq!(e.validate(), Err(InvalidSample::NotFinite("liquid_level")));
    }

    #[test]
    fn level_estimate_range_fails() {
        let e = LevelEstimate {
            liquid_level: 3.0,
            foam_top_level: 3.0,
            ..estimate()
        };
        assert_eq!(e.validate(), Err(InvalidSample::OutOfRange("liquid_level")));
        let e = LevelEstimate {
            foam_top_level: 0.1,
            ..estimate()
        };
        assert_eq!(
            e.validate(),
            Err(InvalidSample::OutOfRange("foam_top_level"))
        );
        let e = LevelEstimate {
            container_present: false,
            ..estimate()
        };
        assert_eq!(e.validate(), Err(InvalidSample::OutOfRange("flags")));
    }

    #[test]
    fn level_estimate_layout_version_fails() {
        let e = LevelEstimate {
            layout_version: 99,
            ..estimate()
        };
        assert_eq!(
            e.validate(),
            Err(InvalidSample::LayoutVersion { found: 99 })
        );
    }

    #[test]
    fn level_estimate_unknown_flag_fails() {
        let e = LevelEstimate {
            flags: 1 << 20,
            ..estimate()
        };
        assert_eq!(e.validate(), Err(InvalidSample::Undefined("flags")));
    }

    #[test]
    fn pour_request_target_range_fails() {
        let name = FixedName::new("coke").unwrap();
        assert_eq!(PourRequest::pour(1, 0.6, name, name).validate(), Ok(()));
        for bad in [0.0, -0.2, 1.01, f32::NAN] {
            assert!(
                PourRequest::pour(1, bad, name, name).validate().is_err(),
                "{bad}"
            );
        }
        assert!(PourRequest::pour(0, 0.5, name, name).validate().is_err());
        let mut r = PourRequest::pour(1, 0.5, name, name);
        r.kind = 77;
        assert_eq!(r.validate(), Err(InvalidSample::Undefined("kind")));
        assert_eq!(PourRequest::abort(3).validate(), Ok(()));
        let step = PourRequest::calibration_step(4, 1.2, name, name);
        assert_eq!(step.validate(), Ok(()));
        let backwards = PourRequest::calibration_step(4, -0.1, name, name);
        assert_eq!(
            backwards.validate(),
            Err(InvalidSample::OutOfRange("hold_tilt_rad"))
        );
        let nan = PourRequest::calibration_step(4, f32::NAN, name, name);
        assert_eq!(
            nan.validate(),
            Err(InvalidSample::NotFinite("hold_tilt_rad"))
        );
    }

    #[test]
    fn arm_state_nan_fails() {
        let mut s = ArmState {
            layout_version: LAYOUT_VERSION,
            faults: 0,
            tick: 1,
            time_ns: 1_000_000,
            q_rad: [0.0; 7],
            dq_rad_s: [0.0; 7],
            q_cmd_rad: [0.0; 7],
            lost_commands: 0,
            reserved: 0,
        };
        assert_eq!(s.validate(), Ok(()));
        s.q_rad[6] = f64::INFINITY;
        assert_eq!(s.validate(), Err(InvalidSample::NotFinite("q_rad")));
        s.q_rad[6] = 5.0;
        assert_eq!(s.validate(), Err(InvalidSample::OutOfRange("q_rad")));
    }

    #[test]
    fn controller_status_undefined_stage_fails() {
        let s = ControllerStatus {
            layout_version: LAYOUT_VERSION,
            stage: 42,
            request_id: 1,
            time_ns: 0,
            outcome: 0,
            tilt_rad: 0.0,
            tilt_goal_rad: 0.0,
            liquid_level: 0.0,
            foam_top_level: 0.0,
            poured_volume_ml: 0.0,
            estimate_age_ms: 0.0,
            pour_time_ms: 0.0,
            flags: 0,
            max_tilt_rad: 0.0,
            fault: 0,
            liquid_level_now: 0.0,
            fault_time_ns: 0,
            timing: crate::CycleTiming::default(),
            model_poured_ml: 0.0,
            reserved: 0,
        };
        assert_eq!(s.validate(), Err(InvalidSample::Undefined("stage")));
        assert_eq!(ControllerStatus { stage: 3, ..s }.validate(), Ok(()));
    }

    #[test]
    fn sequence_check_repeat_fails() {
        let mut check = SequenceCheck::new();
        assert_eq!(check.accept(5), Ok(()));
        assert_eq!(check.accept(6), Ok(()));
        assert_eq!(check.accept(6), Err(InvalidSample::OutOfSequence));
        assert_eq!(check.accept(2), Err(InvalidSample::OutOfSequence));
        assert_eq!(check.last(), Some(6));
    }
}
