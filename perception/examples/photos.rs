//! Measures `perception analyze` on real photographs against the levels
//! read by eye: `cargo run --release -p perception --example photos --
//! [PHOTOS_DIR] [OVERLAY_DIR]` (default `../shared/photos`). Prints one
//! table without a mask and one with a mask drawn from `vessel_box`, and
//! writes each photo's overlay into OVERLAY_DIR when given.

use perception::overlay;
use perception::photo_truth::{measure_all, measure_all_against, summary, Measured, StandIn};
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args_os().skip(1);
    let dir = args.next().map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/photos"),
        PathBuf::from,
    );
    let overlays = args.next().map(PathBuf::from);
    if let Some(dir) = &overlays {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("photos: {}: {e}", dir.display());
            return ExitCode::FAILURE;
        }
    }
    for with_mask in [false, true] {
        let measured = match measure_all(&dir, with_mask) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("photos: {e}");
                return ExitCode::FAILURE;
            }
        };
        println!(
            "\n{}",
            if with_mask {
                "with a mask from vessel_box"
            } else {
                "no mask, no reference"
            }
        );
        println!("| photo | truth % | found % | error | confidence | reason |");
        println!("|---|---|---|---|---|---|");
        for m in &measured {
            let a = &m.analysis;
            println!(
                "| {} | {:.1} | {} | {} | {:.2} | {} |",
                m.truth.file,
                m.truth.level_pct,
                a.liquid_level_pct.map_or("-".into(), |l| format!("{l:.1}")),
                m.error_pct().map_or("-".into(), |e| format!("{e:+.1}")),
                a.confidence,
                a.reason.as_deref().unwrap_or(""),
            );
            if let Some(dir) = &overlays {
                let suffix = if with_mask { "mask" } else { "nomask" };
                let stem = m
                    .truth
                    .file
                    .rsplit_once('.')
                    .map_or(m.truth.file.as_str(), |s| s.0);
                let path = dir.join(format!("{stem}-{suffix}.png"));
                if let Err(e) = overlay::write_png(&overlay::draw(&m.image, a), &path) {
                    eprintln!("photos: {}: {e}", path.display());
                    return ExitCode::FAILURE;
                }
            }
        }
        let (mean, worst) = summary(&measured);
        println!("mean |error| {mean:.1}, worst {worst:.1} points of %");
    }
    // No photo has its empty glass: `--reference` is checked against two
    // stand-ins (photo_truth::StandIn).
    for stand_in in [StandIn::Itself, StandIn::PaintedEmpty] {
        let measured = match measure_all_against(&dir, stand_in) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("photos: {e}");
                return ExitCode::FAILURE;
            }
        };
        println!("\n--reference: {stand_in:?} (no mask)");
        rows(&measured);
    }
    ExitCode::SUCCESS
}

/// The table's rows, then the mean and worst |error|.
fn rows(measured: &[Measured]) {
    println!("| photo | truth % | found % | error | foam % | confidence | reason |");
    println!("|---|---|---|---|---|---|---|");
    for m in measured {
        let a = &m.analysis;
        println!(
            "| {} | {:.1} | {} | {} | {} | {:.2} | {} |",
            m.truth.file,
            m.truth.level_pct,
            a.liquid_level_pct.map_or("-".into(), |l| format!("{l:.1}")),
            m.error_pct().map_or("-".into(), |e| format!("{e:+.1}")),
            a.foam_top_pct.map_or("-".into(), |l| format!("{l:.1}")),
            a.confidence,
            a.reason.as_deref().unwrap_or(""),
        );
    }
    let (mean, worst) = summary(measured);
    println!("mean |error| {mean:.1}, worst {worst:.1} points of %");
}
