//! Images from files: PNG and JPEG of any size, as packed RGB8, and the
//! user's container mask.

use crate::analyze::ContainerMask;
use crate::Rgb8;
use std::path::Path;

/// A mask pixel this bright (grey, 0-255) is container.
const MASK_WHITE_GREY: u8 = 128;

/// Why an image could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// The file could not be opened or read.
    #[error("cannot read it: {0}")]
    Read(#[from] std::io::Error),
    /// Its bytes are neither PNG nor JPEG.
    #[error("not a PNG or JPEG image")]
    NotAnImage,
    /// A PNG or JPEG that does not decode.
    #[error("a broken {format} image: {why}")]
    Broken { format: &'static str, why: String },
    /// Too small to hold a container (at most 2 px a side).
    #[error("too small ({width}x{height} px)")]
    TooSmall { width: u32, height: u32 },
    /// The mask's size is not the image's.
    #[error("the mask is {mask_width}x{mask_height} px, the image {width}x{height} px")]
    MaskSize {
        mask_width: usize,
        mask_height: usize,
        width: usize,
        height: usize,
    },
}

/// An image read from a file, RGB8, rows top to bottom, packed.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedImage {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl OwnedImage {
    /// Borrowed view for the detectors.
    pub fn view(&self) -> Rgb8<'_> {
        Rgb8 {
            width: self.width,
            height: self.height,
            pixels: &self.pixels,
        }
    }
}

/// Reads a PNG or JPEG file (told by its bytes, not its name).
pub fn read_image(path: &Path) -> Result<OwnedImage, ImageFileError> {
    decode(&std::fs::read(path)?)
}

/// Decodes PNG or JPEG bytes.
pub fn decode(bytes: &[u8]) -> Result<OwnedImage, ImageFileError> {
    let format = match image::guess_format(bytes) {
        Ok(image::ImageFormat::Png) => image::ImageFormat::Png,
        Ok(image::ImageFormat::Jpeg) => image::ImageFormat::Jpeg,
        _ => return Err(ImageFileError::NotAnImage),
    };
    let name = if format == image::ImageFormat::Png {
        "PNG"
    } else {
        "JPEG"
    };
    let decoded =
        image::load_from_memory_with_format(bytes, format).map_err(|e| ImageFileError::Broken {
            format: name,
            why: e.to_string(),
        })?;
    let rgb = decoded.to_rgb8();
    let (width, height) = rgb.dimensions();
    if width <= 2 || height <= 2 {
        return Err(ImageFileError::TooSmall { width, height });
    }
    Ok(OwnedImage {
        width: width as usize,
        height: height as usize,
        pixels: rgb.into_raw(),
    })
}

/// Reads a mask (white = container) of the image's size; each row's white
/// span is filled, so an outline drawn around the container works too.
pub fn read_mask(
    path: &Path,
    width: usize,
    height: usize,
) -> Result<ContainerMask, ImageFileError> {
    let image = read_image(path)?;
    mask_of(&image, width, height)
}

/// The mask held by an image (white = container), filled row by row.
pub fn mask_of(
    image: &OwnedImage,
    width: usize,
    height: usize,
) -> Result<ContainerMask, ImageFileError> {
    if (image.width, image.height) != (width, height) {
        return Err(ImageFileError::MaskSize {
            mask_width: image.width,
            mask_height: image.height,
            width,
            height,
        });
    }
    let white = |x: usize, y: usize| {
        let i = (y * width + x) * 3;
        let p = &image.pixels[i..i + 3];
        (u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2])) / 3 >= u16::from(MASK_WHITE_GREY)
    };
    let rows = (0..height)
        .map(|y| {
            let first = (0..width).find(|&x| white(x, y))?;
            let last = (0..width).rev().find(|&x| white(x, y))?;
            Some((first, last))
        })
        .collect();
    Ok(ContainerMask {
        width,
        height,
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_garbage_fails() {
        assert!(matches!(
            decode(b"not an image at all"),
            Err(ImageFileError::NotAnImage)
        ));
    }

    #[test]
    fn mask_outline_is_filled_works() {
        let (w, h) = (8, 4);
        let mut pixels = vec![0u8; w * h * 3];
        for x in [2, 5] {
            for c in 0..3 {
                pixels[(w + x) * 3 + c] = 255;
            }
        }
        let image = OwnedImage {
            width: w,
            height: h,
            pixels,
        };
        let mask = mask_of(&image, w, h).expect("same size");
        assert_eq!(mask.rows[1], Some((2, 5)));
        assert_eq!(mask.rows[0], None);
        assert!(matches!(
            mask_of(&image, 9, 4),
            Err(ImageFileError::MaskSize { .. })
        ));
    }
}
