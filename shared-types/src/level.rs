//! LevelEstimate: what perception saw in one camera frame.

use iceoryx2::prelude::*;

/// Lowest level an estimate may carry, fraction of container height: the
/// bottom (perception clamps to it; validation refuses anything lower).
pub const LEVEL_MIN: f32 = 0.0;
/// Highest level an estimate may carry: a head may stand above the rim for
/// a moment before it spills, never much more than a third of the height
/// (perception clamps to it; validation refuses anything higher).
pub const LEVEL_MAX: f32 = 1.4;
/// Highest liquid level an estimate may carry: liquid cannot stand above
/// the rim (it spills); a little above is a meniscus or a read on the lip.
/// A "liquid at 120 %" is garbage, not a full glass.
pub const LIQUID_LEVEL_MAX: f32 = 1.05;

/// One estimate per camera frame, published by perception.
///
/// Levels are fractions of the container's inner height (0 = bottom, 1 =
/// rim), as the paper reports them.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::LevelEstimate")]
pub struct LevelEstimate {
    pub layout_version: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Sequence number of the camera frame this estimate is from.
    pub frame_seq: u64,
    /// Capture time of that frame on the robot clock, ns.
    pub capture_time_ns: u64,
    /// Liquid surface, fraction of container height.
    pub liquid_level: f32,
    /// Top of the foam, fraction of container height; `>= liquid_level`.
    pub foam_top_level: f32,
    /// 0..1: how much perception trusts this estimate.
    pub confidence: f32,
    /// Time perception spent on this frame, us.
    pub processing_time_us: u32,
    /// A container was found in the frame.
    pub container_present: bool,
    /// The container is transparent (its contents can be seen).
    pub container_transparent: bool,
    pub reserved: [u8; 6],
}

impl LevelEstimate {
    /// The levels were measured (a container with a reference was seen).
    pub const FLAG_LEVEL_VALID: u32 = 1 << 0;
    /// Foam was seen above the liquid.
    pub const FLAG_FOAM_SEEN: u32 = 1 << 1;
    /// Part of the container was hidden (the falling stream, a hand).
    pub const FLAG_OCCLUDED: u32 = 1 << 2;
    /// No empty-container reference yet: levels are not valid.
    pub const FLAG_NO_REFERENCE: u32 = 1 << 3;
    /// The camera delivered the same image again and again (a real sensor
    /// never does: its noise changes every frame). Levels are not valid.
    pub const FLAG_CAMERA_FROZEN: u32 = 1 << 4;
    /// The image is black (lens covered, light off, sensor dead).
    pub const FLAG_CAMERA_DARK: u32 = 1 << 5;
    /// The image is saturated (a flash, exposure run away).
    pub const FLAG_CAMERA_SATURATED: u32 = 1 << 6;
    /// The camera-fault bits.
    pub const FLAGS_CAMERA_FAULT: u32 =
        Self::FLAG_CAMERA_FROZEN | Self::FLAG_CAMERA_DARK | Self::FLAG_CAMERA_SATURATED;
    /// Every flag this layout version defines.
    pub const FLAGS_KNOWN: u32 = 0b111_1111;

    /// An estimate that says "nothing seen" for a frame.
    pub fn empty(frame_seq: u64, capture_time_ns: u64) -> LevelEstimate {
        LevelEstimate {
            layout_version: crate::LAYOUT_VERSION,
            flags: 0,
            frame_seq,
            capture_time_ns,
            liquid_level: 0.0,
            foam_top_level: 0.0,
            confidence: 0.0,
            processing_time_us: 0,
            container_present: false,
            container_transparent: false,
            reserved: [0; 6],
        }
    }

    /// A valid estimate of a transparent container seen at these levels
    /// (confidence 0.9): what a stand-in perception (a bench, a test, a
    /// fault injector) sends.
    pub fn seen(
        frame_seq: u64,
        capture_time_ns: u64,
        liquid_level: f32,
        foam_top_level: f32,
    ) -> LevelEstimate {
        LevelEstimate {
            flags: Self::FLAG_LEVEL_VALID,
            liquid_level,
            foam_top_level,
            confidence: 0.9,
            container_present: true,
            container_transparent: true,
            ..LevelEstimate::empty(frame_seq, capture_time_ns)
        }
    }

    /// True when the levels may be used for control.
    pub fn level_valid(&self) -> bool {
        self.flags & Self::FLAG_LEVEL_VALID != 0
    }

    /// The camera fault this estimate reports, if any.
    pub fn camera_fault(&self) -> Option<crate::Fault> {
        if self.flags & Self::FLAG_CAMERA_FROZEN != 0 {
            Some(crate::Fault::CameraFrozen)
        } else if self.flags & Self::FLAG_CAMERA_DARK != 0 {
            Some(crate::Fault::CameraDark)
        } else if self.flags & Self::FLAG_CAMERA_SATURATED != 0 {
            Some(crate::Fault::CameraSaturated)
        } else {
            None
        }
    }

    /// True when foam was seen on the liquid (a thin head may show as
    /// `foam_top_level == liquid_level`: the liquid under it is not seen).
    pub fn foam_seen(&self) -> bool {
        self.flags & Self::FLAG_FOAM_SEEN != 0
    }
}
