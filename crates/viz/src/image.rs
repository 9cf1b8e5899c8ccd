//! An 8-bit RGB raster image with PNG encoding/decoding and atomic PNG output.

use std::path::Path;

use crate::error::{Result, VizError};

/// An 8-bit RGB image, rows from top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels, `width * height` entries, row 0 at the top.
    pub pixels: Vec<[u8; 3]>,
}

impl Image {
    /// An image filled with `color`.
    pub fn new(width: u32, height: u32, color: [u8; 3]) -> Self {
        Self {
            width,
            height,
            pixels: vec![color; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y` (row 0 at the top).
    ///
    /// # Panics
    /// If the pixel is outside the image.
    #[track_caller]
    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside image"
        );
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Sets the pixel at column `x`, row `y`; pixels outside the image are ignored.
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u64) < self.width as u64 && (y as u64) < self.height as u64 {
            let w = self.width as usize;
            self.pixels[y as usize * w + x as usize] = c;
        }
    }

    /// Number of pixels that differ from `background`.
    pub fn count_not(&self, background: [u8; 3]) -> usize {
        self.pixels.iter().filter(|p| **p != background).count()
    }

    /// Places images side by side (left to right) on a `background` canvas as tall as the
    /// tallest image.
    pub fn hstack(images: &[&Image], background: [u8; 3]) -> Image {
        let w: u32 = images.iter().map(|i| i.width).sum();
        let h = images.iter().map(|i| i.height).max().unwrap_or(0);
        let mut out = Image::new(w, h, background);
        let mut x0 = 0usize;
        for img in images {
            for y in 0..img.height as usize {
                let src = &img.pixels[y * img.width as usize..(y + 1) * img.width as usize];
                let dst = y * w as usize + x0;
                out.pixels[dst..dst + img.width as usize].copy_from_slice(src);
            }
            x0 += img.width as usize;
        }
        out
    }

    /// Box-filter downsampling by an integer `factor` (used for supersampling).
    ///
    /// # Panics
    /// If `factor` is zero or does not divide both dimensions.
    #[track_caller]
    pub fn downsample(&self, factor: u32) -> Image {
        assert!(
            factor > 0 && self.width.is_multiple_of(factor) && self.height.is_multiple_of(factor),
            "downsample factor {factor} must divide {}x{}",
            self.width,
            self.height
        );
        if factor == 1 {
            return self.clone();
        }
        let (w, h) = (self.width / factor, self.height / factor);
        let mut out = Image::new(w, h, [0; 3]);
        let n = factor * factor;
        for y in 0..h {
            for x in 0..w {
                let mut s = [0u32; 3];
                for dy in 0..factor {
                    for dx in 0..factor {
                        let p = self.get(x * factor + dx, y * factor + dy);
                        for c in 0..3 {
                            s[c] += p[c] as u32;
                        }
                    }
                }
                out.pixels[(y * w + x) as usize] = s.map(|v| ((v + n / 2) / n) as u8);
            }
        }
        out
    }

    /// PNG encoding (8-bit RGB).
    pub fn encode_png(&self) -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut buf, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc
                .write_header()
                .map_err(|e| VizError::Png(e.to_string()))?;
            let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
            w.write_image_data(&data)
                .map_err(|e| VizError::Png(e.to_string()))?;
            w.finish().map_err(|e| VizError::Png(e.to_string()))?;
        }
        Ok(buf)
    }

    /// Writes the image as a PNG file, atomically.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<()> {
        let bytes = self.encode_png()?;
        noniso_mesh::io::atomic_write(path.as_ref(), &bytes)?;
        Ok(())
    }

    /// Decodes an 8-bit RGB or RGBA PNG (alpha is dropped).
    pub fn decode_png(bytes: &[u8]) -> Result<Image> {
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().map_err(|e| VizError::Png(e.to_string()))?;
        let size = reader
            .output_buffer_size()
            .ok_or_else(|| VizError::Png("image too large".into()))?;
        let mut buf = vec![0u8; size];
        let info = reader
            .next_frame(&mut buf)
            .map_err(|e| VizError::Png(e.to_string()))?;
        if info.bit_depth != png::BitDepth::Eight {
            return Err(VizError::Png(format!(
                "unsupported bit depth {:?}",
                info.bit_depth
            )));
        }
        let ch = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            png::ColorType::Grayscale => 1,
            other => return Err(VizError::Png(format!("unsupported colour type {other:?}"))),
        };
        let pixels = buf[..info.buffer_size()]
            .chunks_exact(ch)
            .map(|p| {
                if ch == 1 {
                    [p[0]; 3]
                } else {
                    [p[0], p[1], p[2]]
                }
            })
            .collect();
        Ok(Image {
            width: info.width,
            height: info.height,
            pixels,
        })
    }

    /// Reads a PNG file.
    pub fn read_png(path: impl AsRef<Path>) -> Result<Image> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| {
            VizError::Mesh(noniso_mesh::MeshError::Io {
                path: path.to_path_buf(),
                source: e,
            })
        })?;
        Self::decode_png(&bytes)
    }
}

/// Converts a colour with channels in [0, 1] to 8-bit (clamped, rounded).
#[inline]
pub fn to_rgb8(c: [f64; 3]) -> [u8; 3] {
    c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)
}
