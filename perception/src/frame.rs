//! A borrowed RGB8 image and the few pixel reads the detectors need.

/// An RGB8 image, rows top to bottom, packed.
#[derive(Debug, Clone, Copy)]
pub struct Rgb8<'a> {
    pub width: usize,
    pub height: usize,
    pub pixels: &'a [u8],
}

impl<'a> Rgb8<'a> {
    /// `None` when `pixels` is shorter than `width * height * 3`.
    pub fn new(width: usize, height: usize, pixels: &'a [u8]) -> Option<Rgb8<'a>> {
        (pixels.len() >= width * height * 3 && width > 2 && height > 2).then_some(Rgb8 {
            width,
            height,
            pixels,
        })
    }

    /// The image's bytes, `width * height * 3` (the buffer may be longer).
    pub fn pixels_in_use(&self) -> &'a [u8] {
        self.pixels
            .get(..self.width * self.height * 3)
            .unwrap_or(self.pixels)
    }

    /// Red, green and blue at (x, y).
    #[inline]
    pub fn rgb(&self, x: usize, y: usize) -> [f32; 3] {
        let i = (y * self.width + x) * 3;
        [
            f32::from(self.pixels[i]),
            f32::from(self.pixels[i + 1]),
            f32::from(self.pixels[i + 2]),
        ]
    }

    /// Mean of the three channels at (x, y).
    #[inline]
    pub fn grey(&self, x: usize, y: usize) -> f32 {
        let [r, g, b] = self.rgb(x, y);
        (r + g + b) / 3.0
    }
}
