//! Draws what `analyze` found over the image: the container's box, the
//! rim (blue), the liquid surface (green), a head's top (white), the
//! floor (red), and the level in % in small built-in digits (no font
//! dependency).

use crate::analyze::Analysis;
use crate::image_file::OwnedImage;

/// 3x5 digit glyphs, one row of bits (3 wide) per line; then '.', '%'.
const GLYPHS: [[u8; 5]; 12] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
    [0b000, 0b000, 0b000, 0b000, 0b010],
    [0b101, 0b001, 0b010, 0b100, 0b101],
];
const BOX: [u8; 3] = [255, 255, 0];
const RIM: [u8; 3] = [0, 128, 255];
const SURFACE: [u8; 3] = [0, 255, 0];
const FLOOR: [u8; 3] = [255, 0, 0];
const FOAM: [u8; 3] = [255, 255, 255];

/// A copy of `image` with `analysis` drawn over it.
pub fn draw(image: &OwnedImage, analysis: &Analysis) -> OwnedImage {
    let mut out = image.clone();
    // Lines and digits scale with the image (a 1024 px photo and a 200 px
    // panel both stay readable).
    let thick = (image.width.max(image.height) / 400).max(1);
    if let Some([x0, y0, x1, y1]) = analysis.container_box {
        let (x0, y0, x1, y1) = (x0 as usize, y0 as usize, x1 as usize, y1 as usize);
        hline(&mut out, x0, x1, y0, thick, BOX);
        hline(&mut out, x0, x1, y1, thick, BOX);
        vline(&mut out, x0, y0, y1, thick, BOX);
        vline(&mut out, x1, y0, y1, thick, BOX);
    }
    if let Some(rows) = analysis.rows {
        let (l, r) = (
            rows.left_px.max(0.0) as usize,
            rows.right_px.max(0.0) as usize,
        );
        hline(&mut out, l, r, rows.rim_px as usize, thick, RIM);
        hline(&mut out, l, r, rows.floor_px as usize, thick, FLOOR);
        if let Some(f) = rows.foam_top_px {
            hline(&mut out, l, r, f as usize, thick, FOAM);
        }
        if let Some(s) = rows.surface_px {
            hline(&mut out, l, r, s as usize, thick, SURFACE);
            if let Some(level) = analysis.liquid_level_pct {
                let label = format!("{level:.1}%");
                let scale = (image.height / 120).max(1);
                // Right-aligned inside the vessel, so that it stays in the
                // image when the glass fills it.
                let width = label.len() * 4 * scale;
                let x = r.min(image.width).saturating_sub(width + scale);
                let y = (s as usize).saturating_sub(6 * scale + thick);
                text(&mut out, &label, x, y, scale, SURFACE);
            }
        }
    }
    out
}

fn put(image: &mut OwnedImage, x: usize, y: usize, colour: [u8; 3]) {
    if x < image.width && y < image.height {
        let i = (y * image.width + x) * 3;
        image.pixels[i..i + 3].copy_from_slice(&colour);
    }
}

fn hline(image: &mut OwnedImage, x0: usize, x1: usize, y: usize, thick: usize, colour: [u8; 3]) {
    for yy in y..y + thick {
        for x in x0..=x1 {
            put(image, x, yy, colour);
        }
    }
}

fn vline(image: &mut OwnedImage, x: usize, y0: usize, y1: usize, thick: usize, colour: [u8; 3]) {
    for xx in x..x + thick {
        for y in y0..=y1 {
            put(image, xx, y, colour);
        }
    }
}

fn text(image: &mut OwnedImage, s: &str, x: usize, y: usize, scale: usize, colour: [u8; 3]) {
    for (i, ch) in s.chars().enumerate() {
        let glyph = match ch {
            '0'..='9' => GLYPHS[ch as usize - '0' as usize],
            '.' => GLYPHS[10],
            '%' => GLYPHS[11],
            _ => continue,
        };
        let gx = x + i * 4 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (0b100 >> col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(image, gx + col * scale + dx, y + row * scale + dy, colour);
                        }
                    }
                }
            }
        }
    }
}

/// Writes `image` as a PNG.
pub fn write_png(image: &OwnedImage, path: &std::path::Path) -> Result<(), image::ImageError> {
    image::save_buffer(
        path,
        &image.pixels,
        image.width as u32,
        image.height as u32,
        image::ExtendedColorType::Rgb8,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analyze::VesselRows;

    #[test]
    fn draw_at_image_edges_works() {
        let image = OwnedImage {
            width: 40,
            height: 30,
            pixels: vec![0; 40 * 30 * 3],
        };
        let analysis = Analysis {
            container_present: true,
            container_transparent: true,
            container_box: Some([0, 0, 39, 29]),
            liquid_level_pct: Some(55.5),
            foam_top_pct: None,
            confidence: 0.9,
            reason: None,
            rows: Some(VesselRows {
                left_px: 0.0,
                right_px: 45.0,
                rim_px: 2.0,
                surface_px: Some(15.0),
                foam_top_px: None,
                floor_px: 29.0,
            }),
        };
        let out = draw(&image, &analysis);
        let at = |x: usize, y: usize| &out.pixels[(y * 40 + x) * 3..(y * 40 + x) * 3 + 3];
        assert_eq!(at(20, 15), &SURFACE[..]);
        assert_eq!(at(20, 29), &FLOOR[..]);
        assert_eq!(at(0, 10), &BOX[..]);
    }
}
