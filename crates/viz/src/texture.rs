//! Textures sampled through per-vertex texture coordinates: a procedural checkerboard with fine
//! squares (the texture-transfer visualization of thesis §4.5.1, where distortion and flips show
//! as deformed squares) and bilinear sampling of an [`Image`].

use crate::image::Image;

/// Something that gives a colour (channels in [0, 1]) at texture coordinates (u, v); v points
/// up (OBJ convention: v = 0 is the bottom row of an image).
pub trait Texture: Sync {
    /// Colour at `uv`.
    fn sample(&self, uv: [f64; 2]) -> [f64; 3];
}

/// A procedural checkerboard: `squares` squares per unit of u and v, alternating between two
/// colours, with a thin darker line along every `major`-th square boundary so that large-scale
/// rotations and flips are visible too.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Checkerboard {
    /// Squares per unit texture coordinate (default 32: fine enough to show local distortion on
    /// a whole body; planar UVs span [0, 1] along the longer side).
    pub squares: f64,
    /// Colour of the even squares.
    pub color_a: [f64; 3],
    /// Colour of the odd squares.
    pub color_b: [f64; 3],
    /// Every `major`-th square boundary gets a darker accent line; 0 disables it (default 5).
    pub major: u32,
    /// Tint of the quadrant u < 0.5, v < 0.5 (multiplies both colours), so that a mirrored
    /// map shows as a moved tinted quadrant (default a light red).
    pub quadrant_tint: [f64; 3],
}

impl Default for Checkerboard {
    fn default() -> Self {
        Self {
            squares: 32.0,
            color_a: [0.95, 0.95, 0.95],
            color_b: [0.20, 0.35, 0.75],
            major: 5,
            quadrant_tint: [1.0, 0.75, 0.75],
        }
    }
}

impl Checkerboard {
    /// A checkerboard with `squares` squares per unit and the other fields at their defaults.
    pub fn with_squares(squares: f64) -> Self {
        Self {
            squares,
            ..Self::default()
        }
    }

    /// The texture as a `size` × `size` image covering uv ∈ [0, 1]² (row 0 is v = 1).
    pub fn to_image(&self, size: u32) -> Image {
        let mut img = Image::new(size, size, [0; 3]);
        for y in 0..size {
            for x in 0..size {
                let uv = [
                    (x as f64 + 0.5) / size as f64,
                    1.0 - (y as f64 + 0.5) / size as f64,
                ];
                img.set(x as i64, y as i64, crate::image::to_rgb8(self.sample(uv)));
            }
        }
        img
    }
}

impl Texture for Checkerboard {
    fn sample(&self, uv: [f64; 2]) -> [f64; 3] {
        let su = uv[0] * self.squares;
        let sv = uv[1] * self.squares;
        let (iu, iv) = (su.floor() as i64, sv.floor() as i64);
        let mut c = if (iu + iv).rem_euclid(2) == 0 {
            self.color_a
        } else {
            self.color_b
        };
        if self.major > 0 {
            let m = self.major as f64;
            let du = (su / m - (su / m).round()).abs() * m;
            let dv = (sv / m - (sv / m).round()).abs() * m;
            if du < 0.06 || dv < 0.06 {
                c = c.map(|x| x * 0.45);
            }
        }
        if uv[0] < 0.5 && uv[1] < 0.5 {
            c = [
                c[0] * self.quadrant_tint[0],
                c[1] * self.quadrant_tint[1],
                c[2] * self.quadrant_tint[2],
            ];
        }
        c
    }
}

/// Bilinear, repeating sampling of an image (row 0 is v = 1).
impl Texture for Image {
    fn sample(&self, uv: [f64; 2]) -> [f64; 3] {
        let (w, h) = (self.width as f64, self.height as f64);
        let x = uv[0].rem_euclid(1.0) * w - 0.5;
        let y = (1.0 - uv[1].rem_euclid(1.0)) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let px = |xi: f64, yi: f64| {
            let xi = (xi as i64).rem_euclid(self.width as i64) as u32;
            let yi = (yi as i64).rem_euclid(self.height as i64) as u32;
            self.get(xi, yi).map(|c| c as f64 / 255.0)
        };
        let (a, b, c, d) = (
            px(x0, y0),
            px(x0 + 1.0, y0),
            px(x0, y0 + 1.0),
            px(x0 + 1.0, y0 + 1.0),
        );
        let mut out = [0.0; 3];
        for k in 0..3 {
            out[k] =
                (1.0 - fy) * ((1.0 - fx) * a[k] + fx * b[k]) + fy * ((1.0 - fx) * c[k] + fx * d[k]);
        }
        out
    }
}
