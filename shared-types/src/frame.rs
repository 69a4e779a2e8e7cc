//! CameraFrame: one RGB8 image, written in place in shared memory.

use iceoryx2::prelude::*;

/// Widest frame the contract carries (a D435 colour stream at 1280x720).
pub const FRAME_MAX_WIDTH: usize = 1280;
/// Tallest frame the contract carries.
pub const FRAME_MAX_HEIGHT: usize = 720;
/// Pixel bytes the contract carries (RGB8).
pub const FRAME_MAX_BYTES: usize = FRAME_MAX_WIDTH * FRAME_MAX_HEIGHT * 3;

/// An RGB8 frame, rows top to bottom, `width * 3` bytes a row, packed at
/// the start of `pixels`. Too large for the stack: loan it uninitialised
/// and fill it in place (`CameraFrame::init_header` then `pixels_mut`).
#[repr(C)]
#[derive(Debug, ZeroCopySend)]
#[type_name("pour::CameraFrame")]
pub struct CameraFrame {
    pub layout_version: u32,
    pub width: u32,
    pub height: u32,
    /// Focal length the camera reports for this stream (its calibration),
    /// px; perception measures with it unless told otherwise.
    pub focal_px: f32,
    /// Frame counter of the camera, +1 per frame.
    pub seq: u64,
    /// Capture time (middle of exposure) on the robot clock, ns.
    pub capture_time_ns: u64,
    /// Principal point the camera reports, px from the left edge.
    pub cx_px: f32,
    /// Principal point the camera reports, px from the top edge.
    pub cy_px: f32,
    pub pixels: [u8; FRAME_MAX_BYTES],
}

/// What a camera reports about its stream: the calibration a driver
/// gives with its frames (a RealSense's intrinsics, a simulated camera's
/// nominal ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameHeader {
    pub width: u32,
    pub height: u32,
    pub focal_px: f32,
    pub cx_px: f32,
    pub cy_px: f32,
    pub seq: u64,
    pub capture_time_ns: u64,
}

impl CameraFrame {
    /// Bytes of pixel data in use.
    pub fn pixel_bytes(&self) -> usize {
        self.width as usize * self.height as usize * 3
    }

    /// The pixels in use; empty when the header is invalid.
    pub fn pixels(&self) -> &[u8] {
        self.pixels.get(..self.pixel_bytes()).unwrap_or(&[])
    }

    /// Writes the header fields of an uninitialised frame in place and
    /// returns the pixel buffer to fill. `None` when the size exceeds the
    /// contract's maximum.
    ///
    /// # Safety
    /// `frame` must point to writable memory for one `CameraFrame`.
    pub unsafe fn init_in_place<'a>(
        frame: *mut CameraFrame,
        header: &FrameHeader,
    ) -> Option<&'a mut [u8]> {
        let (width, height) = (header.width, header.height);
        let bytes = width as usize * height as usize * 3;
        if width as usize > FRAME_MAX_WIDTH || height as usize > FRAME_MAX_HEIGHT {
            return None;
        }
        // Field by field through raw pointers: no 2.7 MB value on the stack.
        unsafe {
            std::ptr::addr_of_mut!((*frame).layout_version).write(crate::LAYOUT_VERSION);
            std::ptr::addr_of_mut!((*frame).width).write(width);
            std::ptr::addr_of_mut!((*frame).height).write(height);
            std::ptr::addr_of_mut!((*frame).focal_px).write(header.focal_px);
            std::ptr::addr_of_mut!((*frame).seq).write(header.seq);
            std::ptr::addr_of_mut!((*frame).capture_time_ns).write(header.capture_time_ns);
            std::ptr::addr_of_mut!((*frame).cx_px).write(header.cx_px);
            std::ptr::addr_of_mut!((*frame).cy_px).write(header.cy_px);
            let pixels = std::ptr::addr_of_mut!((*frame).pixels) as *mut u8;
            // u8 has no invalid values; the unused tail stays as it was in
            // the segment and is never read.
            Some(std::slice::from_raw_parts_mut(pixels, bytes))
        }
    }
}
