//! `cargo run --release -p sim --example contact_sheet -- docs/contact-sheet.png`:
//! what perception faces, mid-pour with the arm in view: one row per
//! camera, one column per drink and container, each frame from a scripted
//! pour (the can tips to 60 degrees over 2 s, holds, tips on to 85) at the
//! time its column names, on evaluation seeds (1000 and up), halved to
//! 320 x 240 so that the sheet stays small.

use std::path::PathBuf;

use anyhow::{anyhow, Context, Result};
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, scene_of, CameraConfig, Renderer};
use sim::world::{World, WorldConfig};

/// Drink, container and the sim time of the frame, s.
const COLUMNS: [(&str, &str, f64); 4] = [
    ("sprite", "cup", 3.0),
    ("coke", "cup", 5.5),
    ("beer", "measuring-cup", 7.0),
    ("mtn-dew", "bowl", 4.0),
];
/// The first seed shown: an evaluation seed.
const SEED: u64 = 1000;

/// The scripted tilt at `t_s`, rad: as `cargo bench -p sim`'s.
fn tilt_at(t_s: f64) -> f64 {
    let deg = match t_s {
        t if t < 2.0 => 30.0 * t,
        t if t < 6.0 => 60.0,
        t if t < 8.0 => 60.0 + 12.5 * (t - 6.0),
        _ => 85.0,
    };
    deg.to_radians()
}

/// The frame of `drink` pouring into `container` seen by `camera` at
/// `at_s`, RGB8, with its size.
fn frame(
    camera: &CameraConfig,
    drink: &str,
    container: &str,
    at_s: f64,
    seed: u64,
) -> Result<(Vec<u8>, usize, usize)> {
    let drink = Drink::load(drink).map_err(|e| anyhow!("{e}"))?;
    let container = Container::load(container)
        .map_err(|e| anyhow!("{e}"))?
        .ok_or_else(|| anyhow!("no container"))?;
    let look = container_look(&container);
    let mut world =
        World::new(WorldConfig::new(drink, Some(container))).map_err(|e| anyhow!("{e}"))?;
    let mut renderer = Renderer::new(camera, Some(&look), seed);
    let mut pixels = vec![0u8; renderer.frame_bytes()];
    let ticks = (at_s * 1000.0) as u64;
    // Frames at 60 Hz, so the bubbles, ripple and light move as in a run.
    for tick in 0..=ticks {
        world.step(1e-3, tilt_at(tick as f64 * 1e-3));
        if tick % 17 == 0 || tick == ticks {
            renderer.render(&scene_of(&world), &mut pixels);
        }
    }
    let (w, h) = renderer.size();
    Ok((pixels, w, h))
}

fn main() -> Result<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "docs/contact-sheet.png".into()),
    );
    let (tile_w, tile_h) = (320usize, 240usize);
    let rows = CameraConfig::list();
    let mut sheet = image::RgbImage::new(
        (tile_w * COLUMNS.len()) as u32,
        (tile_h * rows.len()) as u32,
    );
    for (row, name) in rows.iter().enumerate() {
        for (col, (drink, container, at_s)) in COLUMNS.iter().enumerate() {
            let seed = SEED + (row * COLUMNS.len() + col) as u64;
            let camera = CameraConfig::load(name)
                .map_err(|e| anyhow!("{e}"))?
                .perturbed(seed);
            let (pixels, w, h) = frame(&camera, drink, container, *at_s, seed)?;
            // Halved: each tile pixel the mean of a 2 x 2 block.
            for y in 0..tile_h.min(h / 2) {
                for x in 0..tile_w.min(w / 2) {
                    let mut rgb = [0u32; 3];
                    for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                        let i = ((2 * y + dy) * w + 2 * x + dx) * 3;
                        for c in 0..3 {
                            rgb[c] += u32::from(pixels[i + c]);
                        }
                    }
                    sheet.put_pixel(
                        (col * tile_w + x) as u32,
                        (row * tile_h + y) as u32,
                        image::Rgb(rgb.map(|v| (v / 4) as u8)),
                    );
                }
            }
        }
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    sheet
        .save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}
