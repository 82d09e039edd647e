//! Pictures of a result (design §7): mid-plane sections coloured by solid fraction or
//! temperature (like the article's Figs. 2–4), a montage of several times in one
//! PNG, and the casting's surface as a mesh ([`mesh`]).
//!
//! A section is the vertical plane through the metal's centre (the x–z plane in 3-D,
//! the whole section in 2-D). Each pixel shows what the metaball fields say is there:
//! metal (φ_metal ≥ ½, coloured by the field-weighted mean of the chosen quantity),
//! mold (grey), air (pale blue) or nothing (white: the pipe and the cavities).

pub mod chart;
pub mod colour;
pub mod figure;
pub mod mesh;
pub mod section;

pub use figure::{figure, Figure, FigureOptions, Outline};
pub use section::{section, Quantity, SectionOptions};

use std::path::Path;

use crate::PostError;

/// An RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Row-major RGB, top row first.
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> Self {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&fill);
        }
        Image { width, height, rgb }
    }

    pub fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Copies `other` with its top-left corner at (x0, y0).
    pub fn blit(&mut self, other: &Image, x0: usize, y0: usize) {
        for y in 0..other.height {
            for x in 0..other.width {
                self.set(x0 + x, y0 + y, other.get(x, y));
            }
        }
    }

    /// Writes a PNG with text chunks (key, value) describing it.
    pub fn write_png(&self, path: &Path, text: &[(&str, String)]) -> Result<(), PostError> {
        let werr = |e: std::io::Error| PostError::Write {
            path: path.display().to_string(),
            source: e,
        };
        let file = std::fs::File::create(path).map_err(werr)?;
        let mut enc = png::Encoder::new(
            std::io::BufWriter::new(file),
            self.width as u32,
            self.height as u32,
        );
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        for (k, v) in text {
            enc.add_text_chunk(k.to_string(), v.clone())
                .map_err(|e| werr(std::io::Error::other(e)))?;
        }
        let mut w = enc
            .write_header()
            .map_err(|e| werr(std::io::Error::other(e)))?;
        w.write_image_data(&self.rgb)
            .map_err(|e| werr(std::io::Error::other(e)))?;
        w.finish().map_err(|e| werr(std::io::Error::other(e)))
    }
}
