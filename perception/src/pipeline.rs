//! What every frame goes through, whatever its source (pour-sim over
//! iceoryx2, a folder, a camera): the camera-fault check, then the
//! estimator, built on the first good frame with the camera's intrinsics.

use crate::container::Intrinsics;
use crate::{frame_check, Estimator, FrameCheck, Rgb8};
use shared_types::LevelEstimate;

/// A frame whose source reports no focal length, and none was given.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("frame {frame_seq} reports no focal length and none was given (--focal-px)")]
pub struct NoFocalLength {
    pub frame_seq: u64,
}

/// The camera fault check and the estimator, one frame at a time.
#[derive(Debug)]
pub struct FramePipeline {
    estimator: Option<Estimator>,
    frame_check: FrameCheck,
    /// Overrides the focal length the frames report.
    focal_px: Option<f32>,
}

impl FramePipeline {
    /// `focal_px` overrides the focal length each frame reports.
    pub fn new(focal_px: Option<f32>) -> FramePipeline {
        FramePipeline {
            estimator: None,
            frame_check: FrameCheck::new(),
            focal_px,
        }
    }

    /// The estimate for one frame; `reported` are the intrinsics the source
    /// reports for it (a focal length of 0: none).
    pub fn estimate(
        &mut self,
        image: &Rgb8,
        frame_seq: u64,
        capture_time_ns: u64,
        reported: Intrinsics,
    ) -> Result<LevelEstimate, NoFocalLength> {
        let verdict = self.frame_check.check(image);
        if verdict.onset {
            if let Some(line) = verdict.onset_line(frame_seq, capture_time_ns) {
                eprintln!("{line}");
            }
        }
        if let Some(fault) = verdict.fault {
            // Nothing to measure in; the estimator keeps its reference for
            // when the camera comes back.
            return Ok(frame_check::fault_estimate(
                fault,
                frame_seq,
                capture_time_ns,
            ));
        }
        let estimator = match &mut self.estimator {
            Some(e) => e,
            None => {
                let focal_px = self.focal_px.unwrap_or(reported.focal_px);
                if focal_px <= 0.0 {
                    return Err(NoFocalLength { frame_seq });
                }
                self.estimator
                    .insert(Estimator::new().with_intrinsics(Intrinsics {
                        focal_px,
                        ..reported
                    }))
            }
        };
        Ok(estimator.estimate(image, frame_seq, capture_time_ns))
    }
}
