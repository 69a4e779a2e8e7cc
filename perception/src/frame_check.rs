//! Is the camera working? Looked at before the estimator, every frame: a
//! frozen camera (the same image again and again), a black image and a
//! saturated one. None of them shows the liquid, so the frame gets an
//! estimate with the fault's flag and no valid level (the controller ends
//! the pour on it) instead of a level measured in garbage.
//!
//! Frozen is told by the pixels, not the header: a driver that resends its
//! last buffer stamps it with a fresh sequence number and time. A real
//! sensor's noise changes every pixel every frame (the simulator's does
//! too, `sim/src/render/sensor.rs`), so an image bit-identical to the one
//! before never comes from a working camera. A 64-bit fingerprint of the
//! pixels stands for the image: no copy of the last frame is kept.

use crate::Rgb8;
use shared_types::{Fault, LevelEstimate};

/// Frames in a row that repeat the one before, bit for bit, before the
/// camera counts as frozen: the second repeat (three identical images).
/// One repeat could be a driver resending a buffer once; two still catch
/// a frozen camera on the fault's 2nd frame, whose estimate is due 25 ms
/// after its exposure: 42 ms from the fault's start to the controller at
/// 60 Hz, inside the 3 frames (50 ms) allowed. A third would take 58 ms.
pub const FROZEN_REPEATS: u32 = 2;
/// A pixel is black when its brightest channel is at most this, grey
/// levels: a covered lens or a light gone shows the sensor's black level
/// plus its noise (1.5-3 grey levels standard deviation in the camera
/// files), well under 24. Lit, a few lines on the glass come down to 28
/// (every container, drink and camera, perturbed, rendered), but they are
/// a handful of pixels: the share below decides, not one pixel.
pub const BLACK_PIXEL_MAX: u8 = 24;
/// A pixel is saturated when its darkest channel is at least this: clipped
/// (or within noise of it) in all three colours. Lit, glass highlights
/// reach 249 in a handful of pixels; the wall and the table stay far below.
pub const SATURATED_PIXEL_MIN: u8 = 250;
/// Share of the image that must be black (or saturated) for the image to
/// be: nearly all of it. A lit scene is nowhere near it (the table and the
/// wall fill most of the view: the share is 0 on every render in
/// `tests/tests/perception_on_renders.rs`), and a little stray light (a
/// lit edge, hot pixels) does not hide a dark image.
pub const FAULT_SHARE_MIN: f32 = 0.95;
/// The exposure shares are counted on every this many pixels in each
/// direction (1/16 of the image): 19,200 pixels at 640x480 give a share to
/// better than 0.1 %, at a sixteenth of the reads.
pub const SHARE_STRIDE_PX: usize = 4;

/// What the check makes of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The camera fault this frame shows, `None` when it is a usable image.
    pub fault: Option<Fault>,
    /// This frame starts the fault (the frame before had none, or another).
    pub onset: bool,
    /// Share of the sampled pixels that are black, 0..1.
    pub black_share: f32,
    /// Share of the sampled pixels that are saturated, 0..1.
    pub saturated_share: f32,
    /// Frames in a row, this one included, identical to the one before.
    pub repeats: u32,
}

/// The camera's health over the frames, one frame at a time.
#[derive(Debug, Clone, Default)]
pub struct FrameCheck {
    /// Size and fingerprint of the last frame checked.
    previous: Option<(usize, usize, u64)>,
    repeats: u32,
    active: Option<Fault>,
}

impl FrameCheck {
    pub fn new() -> FrameCheck {
        FrameCheck::default()
    }

    /// Looks at `image`, the frame after the last one checked. A black or
    /// saturated image is reported as such even when it also repeats (it
    /// has no noise left to change): that names the cause.
    pub fn check(&mut self, image: &Rgb8) -> Verdict {
        let print = (
            image.width,
            image.height,
            fingerprint(image.pixels_in_use()),
        );
        if self.previous == Some(print) {
            self.repeats = self.repeats.saturating_add(1);
        } else {
            self.repeats = 0;
        }
        self.previous = Some(print);
        let (black_share, saturated_share) = exposure_shares(image);
        let fault = if black_share >= FAULT_SHARE_MIN {
            Some(Fault::CameraDark)
        } else if saturated_share >= FAULT_SHARE_MIN {
            Some(Fault::CameraSaturated)
        } else if self.repeats >= FROZEN_REPEATS {
            Some(Fault::CameraFrozen)
        } else {
            None
        };
        let onset = fault.is_some() && fault != self.active;
        self.active = fault;
        Verdict {
            fault,
            onset,
            black_share,
            saturated_share,
            repeats: self.repeats,
        }
    }
}

impl Verdict {
    /// The operator's line for a fault's onset at frame `seq` captured at
    /// `capture_time_ns`; `None` for a usable image.
    pub fn onset_line(&self, seq: u64, capture_time_ns: u64) -> Option<String> {
        let fault = self.fault?;
        let why = match fault {
            Fault::CameraDark => format!("{:.1} % of the image is black", self.black_share * 100.0),
            Fault::CameraSaturated => format!(
                "{:.1} % of the image is saturated",
                self.saturated_share * 100.0
            ),
            _ => format!(
                "the image is bit-identical to the one before, {} frames in a row",
                self.repeats
            ),
        };
        Some(format!(
            "perception: {} from frame {seq} (captured at {:.3} s): {why}; no levels until it clears",
            fault.name(),
            capture_time_ns as f64 * 1e-9
        ))
    }
}

/// The flag an estimate carries for camera fault `fault` (0 for any other).
pub fn camera_fault_flag(fault: Fault) -> u32 {
    match fault {
        Fault::CameraFrozen => LevelEstimate::FLAG_CAMERA_FROZEN,
        Fault::CameraDark => LevelEstimate::FLAG_CAMERA_DARK,
        Fault::CameraSaturated => LevelEstimate::FLAG_CAMERA_SATURATED,
        _ => 0,
    }
}

/// The estimate for a frame that shows camera fault `fault`: nothing seen,
/// no valid level, the fault's flag.
pub fn fault_estimate(fault: Fault, frame_seq: u64, capture_time_ns: u64) -> LevelEstimate {
    let mut estimate = LevelEstimate::empty(frame_seq, capture_time_ns);
    estimate.flags = camera_fault_flag(fault);
    estimate
}

/// Shares of black and of saturated pixels, on a grid of every
/// [`SHARE_STRIDE_PX`]th pixel.
fn exposure_shares(image: &Rgb8) -> (f32, f32) {
    let row_bytes = image.width * 3;
    let (mut black, mut saturated, mut sampled) = (0u32, 0u32, 0u32);
    for row in image
        .pixels_in_use()
        .chunks_exact(row_bytes)
        .step_by(SHARE_STRIDE_PX)
    {
        // The first pixel of every group of SHARE_STRIDE_PX.
        for group in row.chunks_exact(3 * SHARE_STRIDE_PX) {
            let (r, g, b) = (group[0], group[1], group[2]);
            let (lo, hi) = (r.min(g).min(b), r.max(g).max(b));
            black += u32::from(hi <= BLACK_PIXEL_MAX);
            saturated += u32::from(lo >= SATURATED_PIXEL_MIN);
            sampled += 1;
        }
    }
    if sampled == 0 {
        return (0.0, 0.0);
    }
    let share = |n: u32| n as f32 / sampled as f32;
    (share(black), share(saturated))
}

/// A 64-bit fingerprint of `bytes`: four independent lanes of 8-byte words
/// (the xxHash64 round: multiply, rotate, multiply), folded with the
/// length and mixed. Not for an adversary; two images from a working
/// camera differ in thousands of bytes, and any byte changes the result.
/// Four lanes keep the multiplies in flight: about memory speed.
pub fn fingerprint(bytes: &[u8]) -> u64 {
    const P1: u64 = 0x9E37_79B1_85EB_CA87;
    const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
    const P3: u64 = 0x1656_67B1_9E37_79F9;
    let round = |lane: u64, word: u64| {
        lane.wrapping_add(word.wrapping_mul(P2))
            .rotate_left(31)
            .wrapping_mul(P1)
    };
    let word = |b: &[u8]| {
        let mut w = [0u8; 8];
        w[..b.len().min(8)].copy_from_slice(&b[..b.len().min(8)]);
        u64::from_le_bytes(w)
    };
    let mut lanes = [P1.wrapping_add(P2), P2, 0, P1.wrapping_neg()];
    let mut blocks = bytes.chunks_exact(32);
    for block in &mut blocks {
        for (lane, w) in lanes.iter_mut().zip(block.chunks_exact(8)) {
            *lane = round(*lane, word(w));
        }
    }
    let mut h = lanes[0]
        .rotate_left(1)
        .wrapping_add(lanes[1].rotate_left(7))
        .wrapping_add(lanes[2].rotate_left(12))
        .wrapping_add(lanes[3].rotate_left(18))
        .wrapping_add(bytes.len() as u64);
    for w in blocks.remainder().chunks(8) {
        h = round(h, word(w))
            .rotate_left(27)
            .wrapping_mul(P1)
            .wrapping_add(P3);
    }
    // Avalanche: every input bit reaches every output bit.
    h ^= h >> 33;
    h = h.wrapping_mul(P2);
    h ^= h >> 29;
    h = h.wrapping_mul(P3);
    h ^ (h >> 32)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 160;
    const H: usize = 120;

    /// A lit scene: a mid-grey wall with a dark band (cola in a glass) and
    /// noise that changes with `frame`.
    fn lit(frame: u64) -> Vec<u8> {
        let mut state = frame.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut noise = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 7) as u8
        };
        (0..W * H)
            .flat_map(|i| {
                let x = i % W;
                let base: [u8; 3] = if (60..100).contains(&x) {
                    [40, 20, 10]
                } else {
                    [190, 186, 178]
                };
                base.map(|c| c + noise())
            })
            .collect::<Vec<u8>>()
    }

    fn image(pixels: &[u8]) -> Rgb8<'_> {
        Rgb8::new(W, H, pixels).expect("size")
    }

    #[test]
    fn frame_check_lit_frames_pass_works() {
        let mut check = FrameCheck::new();
        for k in 0..100 {
            let frame = lit(k);
            let v = check.check(&image(&frame));
            assert_eq!(v.fault, None, "frame {k}: {v:?}");
            assert!(v.black_share < 0.05 && v.saturated_share == 0.0, "{v:?}");
        }
    }

    #[test]
    fn frame_check_frozen_within_three_frames_works() {
        let mut check = FrameCheck::new();
        for k in 0..10 {
            assert_eq!(check.check(&image(&lit(k))).fault, None);
        }
        // Frame 10 is frame 9 again, and so on: the fault starts at 10.
        let stuck = lit(9);
        let first = check.check(&image(&stuck));
        assert_eq!(
            (first.fault, first.repeats),
            (None, 1),
            "one repeat is let by"
        );
        let second = check.check(&image(&stuck));
        assert_eq!(second.fault, Some(Fault::CameraFrozen));
        assert!(second.onset);
        let line = second.onset_line(11, 183_000_000).expect("a line");
        assert!(
            line.contains("camera_frozen") && line.contains("frame 11"),
            "{line}"
        );
        for _ in 0..5 {
            let v = check.check(&image(&stuck));
            assert_eq!(v.fault, Some(Fault::CameraFrozen));
            assert!(!v.onset, "one line per onset, not per frame");
        }
        // The camera comes back: the next new image passes.
        assert_eq!(check.check(&image(&lit(20))).fault, None);
    }

    #[test]
    fn frame_check_one_repeat_passes_works() {
        let mut check = FrameCheck::new();
        let a = lit(1);
        check.check(&image(&a));
        assert_eq!(check.check(&image(&a)).fault, None);
        assert_eq!(check.check(&image(&lit(2))).fault, None);
        assert_eq!(check.check(&image(&lit(2))).fault, None);
    }

    #[test]
    fn frame_check_black_at_once_works() {
        let mut check = FrameCheck::new();
        check.check(&image(&lit(0)));
        // A covered lens: the black level and a little noise.
        let covered: Vec<u8> = lit(1).iter().map(|&c| c / 16 + c % 4).collect();
        let v = check.check(&image(&covered));
        assert_eq!(v.fault, Some(Fault::CameraDark), "{v:?}");
        assert!(v.onset);
        // All zeros, again and again: dark, not frozen (the cause).
        let zeros = vec![0u8; W * H * 3];
        for _ in 0..4 {
            let v = check.check(&image(&zeros));
            assert_eq!(v.fault, Some(Fault::CameraDark));
            assert!(!v.onset);
        }
    }

    #[test]
    fn frame_check_saturated_at_once_works() {
        let mut check = FrameCheck::new();
        check.check(&image(&lit(0)));
        let white = vec![255u8; W * H * 3];
        let v = check.check(&image(&white));
        assert_eq!(v.fault, Some(Fault::CameraSaturated), "{v:?}");
        assert!(v.onset);
        assert_eq!(
            check.check(&image(&white)).fault,
            Some(Fault::CameraSaturated)
        );
        // From white to black is a new onset.
        let v = check.check(&image(&vec![0u8; W * H * 3]));
        assert_eq!(v.fault, Some(Fault::CameraDark));
        assert!(v.onset);
    }

    #[test]
    fn frame_check_a_lit_edge_does_not_hide_black_works() {
        // Black but for a lit strip of 1.25 % of the image.
        let mut pixels = vec![2u8; W * H * 3];
        for y in 0..H {
            for x in 0..2 {
                let i = (y * W + x) * 3;
                pixels[i..i + 3].copy_from_slice(&[200, 200, 200]);
            }
        }
        let v = FrameCheck::new().check(&image(&pixels));
        assert_eq!(v.fault, Some(Fault::CameraDark), "{v:?}");
        // Half black is a dark scene, not a dead camera.
        let mut half = lit(3);
        half[..W * H * 3 / 2].fill(0);
        assert_eq!(FrameCheck::new().check(&image(&half)).fault, None);
    }

    #[test]
    fn fault_estimate_carries_its_flag_works() {
        for fault in [
            Fault::CameraFrozen,
            Fault::CameraDark,
            Fault::CameraSaturated,
        ] {
            let e = fault_estimate(fault, 7, 9);
            assert_eq!(e.camera_fault(), Some(fault));
            assert!(!e.level_valid());
            assert_eq!((e.frame_seq, e.capture_time_ns), (7, 9));
            assert_eq!(e.flags & !LevelEstimate::FLAGS_CAMERA_FAULT, 0);
        }
        assert_eq!(camera_fault_flag(Fault::EstimateFlood), 0);
    }

    #[test]
    fn fingerprint_sees_any_byte_works() {
        let frame = lit(5);
        let print = fingerprint(&frame);
        assert_eq!(print, fingerprint(&frame.clone()));
        for i in [0, 1, 31, 32, 1000, frame.len() - 1] {
            let mut changed = frame.clone();
            changed[i] ^= 1;
            assert_ne!(fingerprint(&changed), print, "byte {i}");
        }
        // The tail past the last 32-byte block and the length count too.
        assert_ne!(fingerprint(&frame[..frame.len() - 1]), print);
        assert_ne!(fingerprint(&[0; 33]), fingerprint(&[0; 34]));
    }
}
