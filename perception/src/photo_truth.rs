//! Levels read by eye on real photographs (`truth.json` beside them, as in
//! `../shared/photos`), and `analyze` measured against them: the suite's
//! photo test and `examples/photos.rs` share this.

use crate::analyze::{analyze, Analysis, ContainerMask};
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
