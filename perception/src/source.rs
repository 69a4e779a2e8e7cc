//! Where the perception process's frames come from (`--source`): pour-sim
//! over iceoryx2 (the cell, `node::run`), a folder of numbered images
//! played at a rate, or a V4L2 camera (cargo feature `v4l`). Every source's
//! frames go through the same `FramePipeline` and out on the same
//! estimate service.

use crate::container::Intrinsics;
use crate::image_file::{read_image, ImageFileError, OwnedImage};
use crate::record::{RecordedCamera, CAMERA_FILE};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// A frame source, as named on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceSpec {
    /// `iceoryx2`: pour-sim's (or a camera driver's) frames in shared memory.
    Iceoryx2,
    /// `dir:PATH`: the PNG or JPEG files of a folder, in name order.
    Dir(PathBuf),
    /// `v4l:DEVICE`: a V4L2 camera (`/dev/video0`).
    V4l(PathBuf),
}

impl FromStr for SourceSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<SourceSpec, String> {
        match s.split_once(':') {
            None if s == "iceoryx2" => Ok(SourceSpec::Iceoryx2),
            Some(("dir", path)) if !path.is_empty() => Ok(SourceSpec::Dir(path.into())),
            Some(("v4l", path)) if !path.is_empty() => Ok(SourceSpec::V4l(path.into())),
            _ => Err(format!(
                "{s:?}: not a source (iceoryx2, dir:PATH, v4l:DEVICE)"
            )),
        }
    }
}

/// Why a source gave no frame.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: no PNG or JPEG files")]
    Empty { path: PathBuf },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        source: ImageFileError,
    },
    #[error("{path}: {why}")]
    Camera { path: PathBuf, why: String },
}

/// One frame from a source.
#[derive(Debug, Clone)]
pub struct SourceFrame {
    pub image: OwnedImage,
    pub seq: u64,
    /// The intrinsics the source reports (a focal length of 0: none).
    pub intrinsics: Intrinsics,
}

/// Frames one after the other; `None` once the source has no more.
pub trait FrameSource {
    fn next_frame(&mut self) -> Result<Option<SourceFrame>, SourceError>;
}

/// A folder of numbered images (`frame_00000042.png`: frame 42; a file
/// without digits takes its place in name order), with the intrinsics of
/// its `camera.json` when it has one (a recording's).
#[derive(Debug)]
pub struct DirSource {
    files: Vec<(u64, PathBuf)>,
    next: usize,
    camera: Option<RecordedCamera>,
}

impl DirSource {
    pub fn open(dir: &Path) -> Result<DirSource, SourceError> {
        let io = |source| SourceError::Io {
            path: dir.to_path_buf(),
            source,
        };
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(io)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
                })
            })
            .collect();
        names.sort();
        if names.is_empty() {
            return Err(SourceError::Empty {
                path: dir.to_path_buf(),
            });
        }
        let files = names
            .into_iter()
            .enumerate()
            .map(|(i, p)| (number_in(&p).unwrap_or(i as u64), p))
            .collect();
        let camera = std::fs::read_to_string(dir.join(CAMERA_FILE))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        Ok(DirSource {
            files,
            next: 0,
            camera,
        })
    }

    /// Frames in the folder.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

/// The last run of digits in a file's stem.
fn number_in(path: &Path) -> Option<u64> {
    let stem = path.file_stem()?.to_str()?;
    let end = stem.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = stem[..end]
        .rfind(|c: char| !c.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem[start..end].parse().ok()
}

impl FrameSource for DirSource {
    fn next_frame(&mut self) -> Result<Option<SourceFrame>, SourceError> {
        let Some((seq, path)) = self.files.get(self.next).cloned() else {
            return Ok(None);
        };
        self.next += 1;
        let image = read_image(&path).map_err(|source| SourceError::Image { path, source })?;
        let intrinsics = match self.camera {
            Some(c) => Intrinsics {
                focal_px: c.focal_px,
                cx_px: c.cx_px,
                cy_px: c.cy_px,
            },
            None => Intrinsics {
                focal_px: 0.0,
                cx_px: image.width as f32 / 2.0,
                cy_px: image.height as f32 / 2.0,
            },
        };
        Ok(Some(SourceFrame {
            image,
            seq,
            intrinsics,
        }))
    }
}

#[cfg(feature = "v4l")]
pub use camera::V4lSource;

#[cfg(feature = "v4l")]
mod camera {
    //! A V4L2 camera, 640x480, YUYV or RGB (a RealSense D435's colour
    //! stream is a UVC device that offers both).

    use super::{FrameSource, SourceError, SourceFrame};
    use crate::container::Intrinsics;
    use crate::image_file::OwnedImage;
    use std::path::{Path, PathBuf};
    use v4l::buffer::Type;
    use v4l::io::traits::CaptureStream;
    use v4l::video::Capture;

    const WIDTH: u32 = 640;
    const HEIGHT: u32 = 480;
    /// Buffers the driver fills in turn.
    const BUFFERS: u32 = 4;

    pub struct V4lSource {
        path: PathBuf,
        stream: v4l::io::mmap::Stream<'static>,
        yuyv: bool,
        seq: u64,
    }

    impl std::fmt::Debug for V4lSource {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("V4lSource")
                .field("path", &self.path)
                .finish()
        }
    }

    impl V4lSource {
        pub fn open(path: &Path) -> Result<V4lSource, SourceError> {
            let fail = |why: String| SourceError::Camera {
                path: path.to_path_buf(),
                why,
            };
            let device = v4l::Device::with_path(path).map_err(|e| fail(e.to_string()))?;
            let mut format = device.format().map_err(|e| fail(e.to_string()))?;
            format.width = WIDTH;
            format.height = HEIGHT;
            format.fourcc = v4l::FourCC::new(b"YUYV");
            let mut set = device
                .set_format(&format)
                .map_err(|e| fail(e.to_string()))?;
            if set.fourcc != v4l::FourCC::new(b"YUYV") {
                format.fourcc = v4l::FourCC::new(b"RGB3");
                set = device
                    .set_format(&format)
                    .map_err(|e| fail(e.to_string()))?;
            }
            if (set.width, set.height) != (WIDTH, HEIGHT) {
                return Err(fail(format!(
                    "gives {}x{}, not {WIDTH}x{HEIGHT}",
                    set.width, set.height
                )));
            }
            let yuyv = set.fourcc == v4l::FourCC::new(b"YUYV");
            if !yuyv && set.fourcc != v4l::FourCC::new(b"RGB3") {
                return Err(fail(format!("offers {} (YUYV or RGB3 needed)", set.fourcc)));
            }
            // The device lives as long as the process reads it.
            let device: &'static v4l::Device = Box::leak(Box::new(device));
            let stream = v4l::io::mmap::Stream::with_buffers(device, Type::VideoCapture, BUFFERS)
                .map_err(|e| fail(e.to_string()))?;
            Ok(V4lSource {
                path: path.to_path_buf(),
                stream,
                yuyv,
                seq: 0,
            })
        }
    }

    /// YUYV (BT.601, limited range) to packed RGB8.
    fn yuyv_to_rgb(yuyv: &[u8], rgb: &mut Vec<u8>) {
        rgb.clear();
        for px in yuyv.chunks_exact(4) {
            let (y0, u, y1, v) = (px[0], px[1], px[2], px[3]);
            for y in [y0, y1] {
                let c = 1.164 * (f32::from(y) - 16.0);
                let d = f32::from(u) - 128.0;
                let e = f32::from(v) - 128.0;
                let clamp = |x: f32| x.round().clamp(0.0, 255.0) as u8;
                rgb.extend_from_slice(&[
                    clamp(c + 1.596 * e),
                    clamp(c - 0.392 * d - 0.813 * e),
                    clamp(c + 2.017 * d),
                ]);
            }
        }
    }

    impl FrameSource for V4lSource {
        fn next_frame(&mut self) -> Result<Option<SourceFrame>, SourceError> {
            let (data, _meta) = self.stream.next().map_err(|e| SourceError::Camera {
                path: self.path.clone(),
                why: e.to_string(),
            })?;
            let mut pixels = Vec::with_capacity((WIDTH * HEIGHT * 3) as usize);
            if self.yuyv {
                yuyv_to_rgb(data, &mut pixels);
            } else {
                pixels.extend_from_slice(data);
            }
            pixels.resize((WIDTH * HEIGHT * 3) as usize, 0);
            self.seq += 1;
            Ok(Some(SourceFrame {
                image: OwnedImage {
                    width: WIDTH as usize,
                    height: HEIGHT as usize,
                    pixels,
                },
                seq: self.seq,
                // A UVC camera does not report its intrinsics here: the
                // D435's nominal ones unless --focal-px.
                intrinsics: Intrinsics::d435(WIDTH as usize, HEIGHT as usize),
            }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn source_spec_parses_works() {
        assert_eq!("iceoryx2".parse(), Ok(SourceSpec::Iceoryx2));
        assert_eq!("dir:frames".parse(), Ok(SourceSpec::Dir("frames".into())));
        assert_eq!(
            "v4l:/dev/video0".parse(),
            Ok(SourceSpec::V4l("/dev/video0".into()))
        );
        assert!("dir:".parse::<SourceSpec>().is_err());
        assert!("camera".parse::<SourceSpec>().is_err());
    }

    #[test]
    fn number_in_name_works() {
        assert_eq!(number_in(Path::new("frame_00000042.png")), Some(42));
        assert_eq!(number_in(Path::new("a7b12.jpg")), Some(12));
        assert_eq!(number_in(Path::new("glass.png")), None);
    }
}
