//! `perception analyze IMAGE...`: levels in still images, one answer per
//! image (a JSON line with `--json`), with or without an empty-container
//! reference and a container mask.

use crate::analyze::{analyze, Analysis};
use crate::analyze_reference::analyze_with_reference;
use crate::container::Intrinsics;
use crate::image_file::{read_image, read_mask, OwnedImage};
use crate::overlay;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `perception analyze`.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// PNG or JPEG images, or folders of them (taken in name order).
    #[arg(required = true, value_name = "IMAGE")]
    pub images: Vec<PathBuf>,
    /// The same view with the container empty: the levels are then measured
    /// against it (by the in-cell estimator where it finds the container,
    /// else in the vessel `analyze` finds, row by row).
    #[arg(long, value_name = "EMPTY")]
    pub reference: Option<PathBuf>,
    /// The container's region (white = container; an outline is filled),
    /// of the image's size.
    #[arg(long, value_name = "MASK")]
    pub container_mask: Option<PathBuf>,
    /// The camera's focal length, px (used with `--reference`; default a
    /// D435's for the image's width).
    #[arg(long, value_name = "F")]
    pub focal_px: Option<f32>,
    /// Draw what was found over the image into this PNG (a folder when
    /// several images are given: one `<name>.png` each).
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
    /// One JSON object per image, one a line.
    #[arg(long)]
    pub json: bool,
}

/// One image's answer as printed.
#[derive(Debug, serde::Serialize)]
struct Answer<'a> {
    file: String,
    container_present: bool,
    container_transparent: bool,
    container_box: Option<[u32; 4]>,
    liquid_level_pct: Option<f32>,
    foam_top_pct: Option<f32>,
    confidence: f32,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// Runs the command, writing answers to `out`; `Ok(false)` when an image
/// could not be read (its answer says why), `Err` only for the arguments
/// themselves (a folder that cannot be listed, a bad reference).
pub fn run(args: &AnalyzeArgs, out: &mut impl Write) -> anyhow::Result<bool> {
    let files = expand(&args.images)?;
    let reference = match &args.reference {
        Some(path) => Some(
            read_image(path).map_err(|e| anyhow::anyhow!("--reference {}: {e}", path.display()))?,
        ),
        None => None,
    };
    let many = files.len() > 1;
    let mut all_read = true;
    for file in &files {
        let name = file.display().to_string();
        let result = read_image(file)
            .map_err(|e| e.to_string())
            .and_then(|image| {
                let analysis = one(args, &image, reference.as_ref())?;
                Ok((image, analysis))
            });
        match result {
            Ok((image, analysis)) => {
                if let Some(path) = overlay_path(args, file, many) {
                    overlay::write_png(&overlay::draw(&image, &analysis), &path)
                        .map_err(|e| anyhow::anyhow!("--overlay {}: {e}", path.display()))?;
                }
                print(out, args.json, &name, &analysis, None)?;
            }
            Err(why) => {
                all_read = false;
                print(out, args.json, &name, &Analysis::default(), Some(why))?;
            }
        }
    }
    Ok(all_read)
}

/// Analyses one image: against the reference when there is one.
fn one(
    args: &AnalyzeArgs,
    image: &OwnedImage,
    reference: Option<&OwnedImage>,
) -> Result<Analysis, String> {
    let mask = match &args.container_mask {
        Some(path) => Some(
            read_mask(path, image.width, image.height)
                .map_err(|e| format!("--container-mask {}: {e}", path.display()))?,
        ),
        None => None,
    };
    let Some(reference) = reference else {
        return Ok(analyze(&image.view(), mask.as_ref()));
    };
    if (reference.width, reference.height) != (image.width, image.height) {
        return Err(format!(
            "the reference is {}x{} px, the image {}x{} px",
            reference.width, reference.height, image.width, image.height
        ));
    }
    let camera = Intrinsics {
        focal_px: args
            .focal_px
            .unwrap_or_else(|| Intrinsics::d435(image.width, image.height).focal_px),
        ..Intrinsics::d435(image.width, image.height)
    };
    Ok(analyze_with_reference(
        &image.view(),
        &reference.view(),
        mask.as_ref(),
        camera,
    ))
}

fn print(
    out: &mut impl Write,
    json: bool,
    file: &str,
    a: &Analysis,
    error: Option<String>,
) -> anyhow::Result<()> {
    if json {
        let answer = Answer {
            file: file.to_string(),
            container_present: a.container_present,
            container_transparent: a.container_transparent,
            container_box: a.container_box,
            liquid_level_pct: a.liquid_level_pct.map(|l| (l * 10.0).round() / 10.0),
            foam_top_pct: a.foam_top_pct.map(|l| (l * 10.0).round() / 10.0),
            confidence: (a.confidence * 100.0).round() / 100.0,
            reason: a.reason.as_deref(),
            error,
        };
        writeln!(out, "{}", serde_json::to_string(&answer)?)?;
    } else if let Some(error) = error {
        writeln!(out, "{file}: {error}")?;
    } else {
        let level = a
            .liquid_level_pct
            .map_or("no level".to_string(), |l| format!("level {l:.1} %"));
        let box_text = a
            .container_box
            .map_or("no container".to_string(), |b| format!("container {b:?}"));
        let reason = a
            .reason
            .as_deref()
            .map_or(String::new(), |r| format!(" ({r})"));
        writeln!(
            out,
            "{file}: {box_text}, {level}, confidence {:.2}{reason}",
            a.confidence
        )?;
    }
    Ok(())
}

/// Files named, folders' PNG and JPEG files in name order.
fn expand(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for path in paths {
        if path.is_dir() {
            let mut inside: Vec<PathBuf> = std::fs::read_dir(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
                .filter_map(|entry| entry.ok().map(|e| e.path()))
                .filter(|p| is_image_name(p))
                .collect();
            inside.sort();
            files.extend(inside);
        } else {
            files.push(path.clone());
        }
    }
    Ok(files)
}

fn is_image_name(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

/// Where this image's overlay goes: the path itself for one image, a file
/// in that folder for several.
fn overlay_path(args: &AnalyzeArgs, file: &Path, many: bool) -> Option<PathBuf> {
    let path = args.overlay.as_ref()?;
    if !many {
        return Some(path.clone());
    }
    let stem = file
        .file_stem()
        .map_or_else(|| "image".into(), |s| s.to_os_string());
    let mut name = stem;
    name.push(".png");
    Some(path.join(name))
}
