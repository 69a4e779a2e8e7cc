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
    /// The writer thread ended without saying why (it panicked).
    #[error("--record: the writer thread stopped")]
    WriterGone,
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

/// Frames queued for the writer thread at most (about 7 MB at 640x480,
/// an eighth of a second at 60 Hz): room for a slow write or two; when it
/// is full the frame loop waits for the disk rather than lose a frame.
const QUEUE_FRAMES: usize = 8;

/// A frame copied out, waiting for its estimate.
struct Kept {
    pixels: Vec<u8>,
    size: (usize, usize),
    seq: u64,
    camera: Intrinsics,
}

/// One frame to write, with its estimate.
struct Job {
    frame: Kept,
    estimate: LevelEstimate,
}

/// Writes a recording. The frame is copied out of shared memory before the
/// estimate is published; after it, the copy goes to a writer thread
/// through a bounded queue, so the frame loop never waits on the disk
/// (unless the queue is full: then it waits, and no frame is lost). A
/// write error ends the writer; the next [`Recorder::write`] or
/// [`Recorder::finish`] returns it.
#[derive(Debug)]
pub struct Recorder {
    /// The frame kept by [`Recorder::keep`], not yet queued.
    kept: Option<Kept>,
    jobs: Option<crossbeam_channel::Sender<Job>>,
    /// Buffers the writer has finished with, for the next frames (no
    /// allocation per frame once the queue has filled once).
    spare: crossbeam_channel::Receiver<Vec<u8>>,
    writer: Option<std::thread::JoinHandle<Result<(), RecordError>>>,
}

impl std::fmt::Debug for Kept {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Kept(frame {})", self.seq)
    }
}

impl std::fmt::Debug for Job {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Job(frame {})", self.frame.seq)
    }
}

impl Recorder {
    /// Creates `dir` (and its parents) and the estimates' file, and starts
    /// the writer thread.
    pub fn create(dir: &Path) -> Result<Recorder, RecordError> {
        let io = |source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let file = std::fs::File::create(dir.join(ESTIMATES_FILE)).map_err(io)?;
        let (jobs, queued) = crossbeam_channel::bounded::<Job>(QUEUE_FRAMES);
        // One more than the queue: the writer's own buffer in hand.
        let (give_back, spare) = crossbeam_channel::bounded(QUEUE_FRAMES + 1);
        let mut files = Files {
            dir: dir.to_path_buf(),
            camera_written: false,
            estimates: std::io::BufWriter::new(file),
        };
        let writer = std::thread::Builder::new()
            .name("perception-record".into())
            .spawn(move || {
                for job in queued {
                    files.write(&job)?;
                    // The loop may have stopped taking buffers back: then
                    // this one is simply freed.
                    let _ = give_back.try_send(job.frame.pixels);
                }
                Ok(())
            })
            .map_err(io)?;
        Ok(Recorder {
            kept: None,
            jobs: Some(jobs),
            spare,
            writer: Some(writer),
        })
    }

    /// Copies the frame (its buffer may be shared memory, soon reused).
    pub fn keep(&mut self, image: &Rgb8, frame_seq: u64, camera: Intrinsics) {
        let mut pixels = self.spare.try_recv().unwrap_or_default();
        pixels.clear();
        pixels.extend_from_slice(image.pixels_in_use());
        self.kept = Some(Kept {
            pixels,
            size: (image.width, image.height),
            seq: frame_seq,
            camera,
        });
    }

    /// Queues the kept frame and its estimate for the writer; an error the
    /// writer met on an earlier frame.
    pub fn write(&mut self, estimate: &LevelEstimate) -> Result<(), RecordError> {
        let Some(frame) = self.kept.take() else {
            return Ok(());
        };
        let job = Job {
            frame,
            estimate: *estimate,
        };
        let sent = self
            .jobs
            .as_ref()
            .is_some_and(|jobs| jobs.send(job).is_ok());
        if sent {
            return Ok(());
        }
        // The writer has stopped: it met an error, which it returns.
        self.finish()?;
        Err(RecordError::WriterGone)
    }

    /// Waits for every queued frame to be written; the writer's error, if
    /// it met one.
    pub fn finish(&mut self) -> Result<(), RecordError> {
        self.jobs = None;
        match self.writer.take().map(std::thread::JoinHandle::join) {
            None => Ok(()),
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(RecordError::WriterGone),
        }
    }
}

impl Drop for Recorder {
    /// Writes what is still queued (a loop that ended on an error has not
    /// called `finish`); an error then is said, as nothing can return it.
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            eprintln!("perception: {e}");
        }
    }
}

/// The writer thread's files.
struct Files {
    dir: PathBuf,
    camera_written: bool,
    estimates: std::io::BufWriter<std::fs::File>,
}

impl Files {
    /// Writes one frame as a PNG, the camera's file with the first, and
    /// the estimate's line.
    fn write(&mut self, job: &Job) -> Result<(), RecordError> {
        let Job { frame, estimate } = job;
        let path = self.dir.join(format!("frame_{:08}.png", frame.seq));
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
            &frame.pixels,
            frame.size.0 as u32,
            frame.size.1 as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|source| RecordError::Png { path, source })?;
        let io = |source| RecordError::Io {
            path: self.dir.clone(),
            source,
        };
        if !self.camera_written {
            let c = frame.camera;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pour-record-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn frame(seq: u64) -> Vec<u8> {
        (0..8 * 6 * 3).map(|i| (i as u64 + seq) as u8).collect()
    }

    fn record(recorder: &mut Recorder, seq: u64) -> Result<(), RecordError> {
        let pixels = frame(seq);
        let image = Rgb8::new(8, 6, &pixels).expect("sized");
        recorder.keep(&image, seq, Intrinsics::d435(8, 6));
        recorder.write(&LevelEstimate::empty(seq, 0))
    }

    /// More frames than the queue holds, written as fast as they come: the
    /// loop waits when the queue is full, and every frame and estimate is
    /// on disk after `finish`, the very pixels.
    #[test]
    fn recorder_queue_loses_nothing_works() {
        let dir = scratch_dir("all");
        let mut recorder = Recorder::create(&dir).expect("created");
        let frames = 5 * QUEUE_FRAMES as u64;
        for seq in 0..frames {
            record(&mut recorder, seq).expect("queued");
        }
        recorder.finish().expect("written");
        let estimates = read_estimates(&dir).expect("read");
        assert_eq!(estimates.len() as u64, frames);
        for (seq, e) in estimates.iter().enumerate() {
            assert_eq!(e.frame_seq, seq as u64);
            let png = image::open(dir.join(format!("frame_{seq:08}.png"))).expect("a PNG");
            assert_eq!(png.to_rgb8().into_raw(), frame(seq as u64));
        }
        assert!(dir.join(CAMERA_FILE).is_file());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The folder gone mid-recording: the writer's error comes back from a
    /// later `write` or from `finish`, never swallowed. Whether the estimates'
    /// file or a frame's PNG fails first depends on where the writer thread
    /// is when the folder goes (it once failed under load on a PNG).
    #[test]
    fn recorder_write_error_reported_fails() {
        let dir = scratch_dir("gone");
        let mut recorder = Recorder::create(&dir).expect("created");
        record(&mut recorder, 0).expect("queued");
        std::fs::remove_dir_all(&dir).expect("removed");
        let mut error = None;
        for seq in 1..10 * QUEUE_FRAMES as u64 {
            if let Err(e) = record(&mut recorder, seq) {
                error = Some(e);
                break;
            }
        }
        let error = error.or_else(|| recorder.finish().err());
        assert!(
            matches!(
                error,
                Some(RecordError::Io { .. } | RecordError::Png { .. })
            ),
            "{error:?}"
        );
    }
}
