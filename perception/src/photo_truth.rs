//! Levels read by eye on real photographs (`truth.json` beside them, as in
//! `../shared/photos`), and `analyze` measured against them: the suite's
//! photo test and `examples/photos.rs` share this.

use crate::analyze::{analyze, Analysis, ContainerMask};
use crate::analyze_reference::analyze_with_reference;
use crate::container::Intrinsics;
use crate::image_file::{read_image, ImageFileError, OwnedImage};
use std::path::{Path, PathBuf};

/// One photo's truth (`truth.json`: one object per photo).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Truth {
    pub file: String,
    /// `[x0, y0, x1, y1]`, px in the saved image.
    pub vessel_box: [usize; 4],
    pub level_pct: f32,
}

/// Why the truth could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a truth list: {source}")]
    Parse {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        source: ImageFileError,
    },
}

/// One photo measured.
#[derive(Debug, Clone)]
pub struct Measured {
    pub truth: Truth,
    pub image: OwnedImage,
    pub analysis: Analysis,
}

impl Measured {
    /// Found minus truth, points of %; `None` when no level was found.
    pub fn error_pct(&self) -> Option<f32> {
        self.analysis
            .liquid_level_pct
            .map(|found| found - self.truth.level_pct)
    }
}

/// Reads `dir/truth.json`.
pub fn read_truth(dir: &Path) -> Result<Vec<Truth>, TruthError> {
    let path = dir.join("truth.json");
    let text = std::fs::read_to_string(&path).map_err(|source| TruthError::Read {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| TruthError::Parse { path, source })
}

/// Analyses every photo of `dir/truth.json`, without a mask or with one
/// drawn from its `vessel_box`.
pub fn measure_all(dir: &Path, with_mask: bool) -> Result<Vec<Measured>, TruthError> {
    read_truth(dir)?
        .into_iter()
        .map(|truth| {
            let path = dir.join(&truth.file);
            let image = read_image(&path).map_err(|source| TruthError::Image { path, source })?;
            let mask = with_mask
                .then(|| ContainerMask::from_box(image.width, image.height, truth.vessel_box));
            let analysis = analyze(&image.view(), mask.as_ref());
            Ok(Measured {
                truth,
                image,
                analysis,
            })
        })
        .collect()
}

/// The empty reference a photo is given, for lack of a real one (none of
/// the photos has its empty glass).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StandIn {
    /// The photo itself: nothing differs, so the reference is not empty.
    Itself,
    /// The photo with the glass's inside painted over, row by row, with
    /// the background beside `vessel_box`: a glass that shows the
    /// background unchanged (no tint, no refraction), empty.
    PaintedEmpty,
}

/// Analyses every photo of `dir/truth.json` against a stand-in for its
/// empty reference, without a mask.
pub fn measure_all_against(dir: &Path, stand_in: StandIn) -> Result<Vec<Measured>, TruthError> {
    read_truth(dir)?
        .into_iter()
        .map(|truth| {
            let path = dir.join(&truth.file);
            let image = read_image(&path).map_err(|source| TruthError::Image { path, source })?;
            let reference = match stand_in {
                StandIn::Itself => image.clone(),
                StandIn::PaintedEmpty => painted_empty(&image, truth.vessel_box),
            };
            let camera = Intrinsics::d435(image.width, image.height);
            let analysis = analyze_with_reference(&image.view(), &reference.view(), None, camera);
            Ok(Measured {
                truth,
                image,
                analysis,
            })
        })
        .collect()
}

/// `image` with the inside of `vessel_box` (clear of its walls) painted
/// with each row's background beside the box (per channel, the median of
/// a strip either side).
pub fn painted_empty(image: &OwnedImage, vessel_box: [usize; 4]) -> OwnedImage {
    /// The walls: this share of the box's width in from each side is kept.
    const WALL_SHARE: f32 = 0.08;
    /// The strips beside the box: from this share of its width out ...
    const BESIDE_FROM_SHARE: f32 = 0.04;
    /// ... to this one.
    const BESIDE_TO_SHARE: f32 = 0.15;
    let [x0, y0, x1, y1] = vessel_box;
    let (w, h) = (image.width, image.height);
    let width = x1.saturating_sub(x0) as f32;
    let at = |share: f32| (share * width) as usize;
    let beside: Vec<usize> = (x0.saturating_sub(at(BESIDE_TO_SHARE))
        ..x0.saturating_sub(at(BESIDE_FROM_SHARE)))
        .chain((x1 + at(BESIDE_FROM_SHARE)).min(w)..(x1 + at(BESIDE_TO_SHARE)).min(w))
        .collect();
    let mut out = image.clone();
    for y in y0..y1.min(h) {
        let colour: [u8; 3] = [0, 1, 2].map(|c| {
            let mut v: Vec<u8> = beside
                .iter()
                .map(|&x| image.pixels[(y * w + x) * 3 + c])
                .collect();
            v.sort_unstable();
            v.get(v.len() / 2).copied().unwrap_or(0)
        });
        for x in (x0 + at(WALL_SHARE)).min(w)..x1.saturating_sub(at(WALL_SHARE)).min(w) {
            out.pixels[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&colour);
        }
    }
    out
}

/// Mean and worst |error|, points of %; a photo without a level counts as
/// 100 points off.
pub fn summary(measured: &[Measured]) -> (f32, f32) {
    let errors: Vec<f32> = measured
        .iter()
        .map(|m| m.error_pct().map_or(100.0, f32::abs))
        .collect();
    let mean = errors.iter().sum::<f32>() / errors.len().max(1) as f32;
    (mean, errors.iter().copied().fold(0.0, f32::max))
}
