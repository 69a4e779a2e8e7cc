//! Saves the frames perception estimated, with their estimates, into a
//! folder that `--source dir:` replays: `frame_<seq>.png` (lossless, so a
//! replay sees the very pixels), `camera.json` (the intrinsics the source
//! reported) and `estimates.jsonl` (one estimate a line, as published).

use crate::container::Intrinsics;
use crate::Rgb8;
use shared_types::LevelEstimate;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The estimates' file in a recording.
pub const ESTIMATES_FILE: &str = "estimates.jsonl";
/// The intrinsics' file in a recording.
pub const CAMERA_FILE: &str = "camera.json";

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("--record {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("--record {path}: {source}")]
    Png {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// One estimate as recorded.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordedEstimate {
    pub frame_seq: u64,
    pub flags: u32,
    pub liquid_level: f32,
    pub foam_top_level: f32,
    pub confidence: f32,
    pub container_present: bool,
    pub container_transparent: bool,
}

impl RecordedEstimate {
    pub fn of(e: &LevelEstimate) -> RecordedEstimate {
        RecordedEstimate {
            frame_seq: e.frame_seq,
            flags: e.flags,
            liquid_level: e.liquid_level,
            foam_top_level: e.foam_top_level,
            confidence: e.confidence,
            container_present: e.container_present,
            container_transparent: e.container_transparent,
        }
    }
}

/// The intrinsics as recorded.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordedCamera {
    pub focal_px: f32,
    pub cx_px: f32,
    pub cy_px: f32,
}

/// Writes a recording; the frame is copied out of shared memory before the
/// estimate is published and written after, so the cell never waits on
/// the disk.
#[derive(Debug)]
pub struct Recorder {
    dir: PathBuf,
    pixels: Vec<u8>,
    size: (usize, usize),
    seq: u64,
    camera: Option<Intrinsics>,
    camera_written: bool,
    estimates: std::io::BufWriter<std::fs::File>,
}

impl Recorder {
    /// Creates `dir` (and its parents) and the estimates' file.
    pub fn create(dir: &Path) -> Result<Recorder, RecordError> {
        let io = |source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let file = std::fs::File::create(dir.join(ESTIMATES_FILE)).map_err(io)?;
        Ok(Recorder {
            dir: dir.to_path_buf(),
            pixels: Vec::new(),
            size: (0, 0),
            seq: 0,
            camera: None,
            camera_written: false,
            estimates: std::io::BufWriter::new(file),
        })
    }

    /// Copies the frame (its buffer may be shared memory, soon reused).
    pub fn keep(&mut self, image: &Rgb8, frame_seq: u64, camera: Intrinsics) {
        self.pixels.clear();
        self.pixels.extend_from_slice(image.pixels_in_use());
        self.size = (image.width, image.height);
        self.seq = frame_seq;
        self.camera = Some(camera);
    }

    /// Writes the kept frame and its estimate.
    pub fn write(&mut self, estimate: &LevelEstimate) -> Result<(), RecordError> {
        let path = self.dir.join(format!("frame_{:08}.png", self.seq));
        let file = std::fs::File::create(&path).map_err(|source| RecordError::Io {
            path: path.clone(),
            source,
        })?;
        // Fast compression: a 640x480 frame in a few ms, lossless all the same.
        let encoder = image::codecs::png::PngEncoder::new_with_quality(
            std::io::BufWriter::new(file),
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Sub,
        );
        image::ImageEncoder::write_image(
            encoder,
            &self.pixels,
            self.size.0 as u32,
            self.size.1 as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|source| RecordError::Png { path, source })?;
        let io = |source| RecordError::Io {
            path: self.dir.clone(),
            source,
        };
        if let (false, Some(c)) = (self.camera_written, self.camera) {
            let camera = RecordedCamera {
                focal_px: c.focal_px,
                cx_px: c.cx_px,
                cy_px: c.cy_px,
            };
            let text = serde_json::to_string(&camera).map_err(|e| io(e.into()))?;
            std::fs::write(self.dir.join(CAMERA_FILE), text).map_err(io)?;
            self.camera_written = true;
        }
        let line =
            serde_json::to_string(&RecordedEstimate::of(estimate)).map_err(|e| io(e.into()))?;
        writeln!(self.estimates, "{line}").map_err(io)?;
        self.estimates.flush().map_err(io)
    }
}

/// The estimates of a recording, in order.
pub fn read_estimates(dir: &Path) -> Result<Vec<RecordedEstimate>, RecordError> {
    let path = dir.join(ESTIMATES_FILE);
    let text = std::fs::read_to_string(&path).map_err(|source| RecordError::Io {
        path: path.clone(),
        source,
    })?;
    text.lines()
        .map(|l| {
            serde_json::from_str(l).map_err(|e| RecordError::Io {
                path: path.clone(),
                source: e.into(),
            })
        })
        .collect()
}
