//! The `ControllerStatus` the controller writes every tick.

use super::stage::StageState;
use super::{Controller, Inputs, Outputs};
use shared_types::level::{LEVEL_MAX, LEVEL_MIN};
use shared_types::{ControllerStatus, CycleTiming, LAYOUT_VERSION, NS_PER_MS};

impl Controller {
    /// Every field of `outputs.status`: the levels are the last valid
    /// estimate's (at `Finished`, the final level by vision).
    pub(super) fn write_status(&self, inputs: &Inputs, outputs: &mut Outputs) {
        let (liquid, foam) = self
            .frames
            .last_valid()
            .map_or((0.0, 0.0), |e| (e.liquid_level, e.foam_top_level));
        let age_ms = self
            .frames
            .valid_age_ns(inputs.time_ns)
            .map_or(f32::MAX, |ns| (ns as f64 / NS_PER_MS as f64) as f32);
        let mut flags = 0;
        if self.pour.target_cut {
            flags |= ControllerStatus::FLAG_TARGET_CUT;
        }
        if self.pour.topped_up() {
            flags |= ControllerStatus::FLAG_TOPPED_UP;
        }
        if matches!(
            self.state,
            StageState::Finished {
                level_settled: true
            }
        ) {
            flags |= ControllerStatus::FLAG_LEVEL_SETTLED;
        }
        outputs.status = ControllerStatus {
            layout_version: LAYOUT_VERSION,
            stage: self.state.stage() as u32,
            request_id: self.pour.request_id,
            time_ns: inputs.time_ns,
            outcome: self.pour.outcome as u32,
            tilt_rad: inputs.tilt_rad as f32,
            tilt_goal_rad: self.goal_rad as f32,
            liquid_level: liquid,
            foam_top_level: foam,
            poured_volume_ml: self.can.poured_volume_ml(self.pour.max_tilt_rad) as f32,
            estimate_age_ms: age_ms,
            pour_time_ms: self.pour.pour_time_ms,
            flags,
            max_tilt_rad: self.pour.max_tilt_rad as f32,
            fault: self.pour.fault as u32,
            liquid_level_now: self
                .frames
                .level(inputs.time_ns)
                .map(|l| l.liquid_level as f32)
                .filter(|l| l.is_finite())
                .map_or(liquid, |l| l.clamp(LEVEL_MIN, LEVEL_MAX)),
            fault_time_ns: self.pour.fault_time_ns,
            // The cycle's timing is the process loop's to fill: the
            // controller has no clock of its own.
            timing: CycleTiming::default(),
            model_poured_ml: self.frames.estimator().model_poured_ml() as f32,
            reserved: 0,
        };
    }
}
