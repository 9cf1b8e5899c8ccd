//! Software z-buffer rasterizer: renders a triangle mesh to an [`Image`] with Lambert headlight
//! shading and a uniform colour, per-vertex colours, or a texture through per-vertex UVs
//! (the texture-transfer renders of thesis §4.5.1).

use noniso_mesh::TriMesh;
use noniso_mesh::geometry::{face_normals, vertex_normals};

use crate::camera::{Camera, Frame, View};
use crate::error::{Result, VizError};
use crate::image::{Image, to_rgb8};
use crate::texture::Texture;
use noniso_mesh::geometry::{dot, normalize};

/// What colours the surface before lighting.
#[derive(Clone, Copy)]
#[non_exhaustive]
pub enum Shading<'a> {
    /// One colour everywhere (channels in [0, 1]).
    Uniform([f64; 3]),
    /// One colour per vertex, interpolated linearly inside faces.
    VertexColors(&'a [[f64; 3]]),
    /// Per-vertex texture coordinates interpolated inside faces and looked up in `texture`.
    Texture {
        /// Texture coordinates of each vertex.
        uv: &'a [[f64; 2]],
        /// The texture.
        texture: &'a dyn Texture,
    },
}

impl std::fmt::Debug for Shading<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Shading::Uniform(c) => f.debug_tuple("Uniform").field(c).finish(),
            Shading::VertexColors(c) => write!(f, "VertexColors({} colours)", c.len()),
            Shading::Texture { uv, .. } => write!(f, "Texture({} uvs)", uv.len()),
        }
    }
}

/// Rendering options.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct RenderOptions {
    /// Image width in pixels (default 512).
    pub width: u32,
    /// Image height in pixels (default 512).
    pub height: u32,
    /// Viewing direction (default front).
    pub view: View,
    /// World frame of the views (default +y up, front camera on +z).
    pub frame: Frame,
    /// Supersampling factor per axis for anti-aliasing; 1 disables it (default 2).
    pub supersample: u32,
    /// Background colour (default white).
    pub background: [u8; 3],
    /// Ambient light fraction: colour × (ambient + (1 − ambient)·|n·d|) with d the viewing
    /// direction (headlight); 1 disables shading (default 0.25).
    pub ambient: f64,
    /// Interpolate vertex normals (smooth shading) instead of using face normals (default true).
    pub smooth: bool,
    /// Relative margin around the fitted mesh on each side (default 0.05).
    pub margin: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 512,
            height: 512,
            view: View::Front,
            frame: Frame::default(),
            supersample: 2,
            background: [255, 255, 255],
            ambient: 0.25,
            smooth: true,
            margin: 0.05,
        }
    }
}

impl RenderOptions {
    /// Options with the given size and view, others at their defaults.
    pub fn new(width: u32, height: u32, view: View) -> Self {
        Self {
            width,
            height,
            view,
            ..Self::default()
        }
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<()> {
    if got != expected {
        return Err(VizError::AttributeLength {
            what,
            got,
            expected,
            of: "vertices",
        });
    }
    Ok(())
}

/// Largest image side (pixels) and supersampled pixel count a render may allocate.
pub const MAX_SIDE: u32 = 16_384;
const MAX_SUPERSAMPLED_PIXELS: u64 = 1 << 28;

fn check_size(width: u32, height: u32, supersample: u32) -> Result<()> {
    let px = u64::from(width) * u64::from(height) * u64::from(supersample).pow(2);
    if width == 0
        || height == 0
        || supersample == 0
        || width > MAX_SIDE
        || height > MAX_SIDE
        || px > MAX_SUPERSAMPLED_PIXELS
    {
        return Err(VizError::Options(format!(
            "image size {width}x{height} with supersample {supersample}: each side must be 1..={MAX_SIDE} and width × height × supersample² at most {MAX_SUPERSAMPLED_PIXELS}"
        )));
    }
    Ok(())
}

/// Renders `mesh` with a camera fitted to its bounding box (see [`Camera::fit`]).
pub fn render(mesh: &TriMesh, shading: &Shading<'_>, opts: &RenderOptions) -> Result<Image> {
    check_size(opts.width, opts.height, opts.supersample)?;
    if let View::Custom { yaw, pitch } = opts.view
        && !(yaw.is_finite() && pitch.is_finite())
    {
        return Err(VizError::Options(format!(
            "view angles must be finite (yaw {yaw}, pitch {pitch})"
        )));
    }
    let cam = Camera::fit_in_frame(
        mesh,
        opts.view,
        opts.frame,
        opts.width,
        opts.height,
        opts.margin,
    );
    render_with_camera(mesh, shading, &cam, opts)
}

/// Renders `mesh` seen by `cam` (the size and view of `opts` are ignored; the camera's are used).
pub fn render_with_camera(
    mesh: &TriMesh,
    shading: &Shading<'_>,
    cam: &Camera,
    opts: &RenderOptions,
) -> Result<Image> {
    let n = mesh.n_vertices();
    match shading {
        Shading::Uniform(_) => {}
        Shading::VertexColors(c) => check_len("vertex colours", c.len(), n)?,
        Shading::Texture { uv, .. } => check_len("texture coordinates", uv.len(), n)?,
    }
    check_size(cam.width, cam.height, opts.supersample)?;
    let ss = opts.supersample.max(1);
    let cam = cam.scaled(ss);
    let (w, h) = (cam.width as usize, cam.height as usize);
    let bg = opts.background.map(|c| c as f64 / 255.0);
    let mut color = vec![bg; w * h];
    let mut depth = vec![f64::INFINITY; w * h];
    let vn = if opts.smooth {
        vertex_normals(mesh)
    } else {
        Vec::new()
    };
    let fnorm = face_normals(mesh);
    let proj: Vec<[f64; 3]> = mesh.vertices().iter().map(|&p| cam.project(p)).collect();
    for (f, t) in mesh.faces().iter().enumerate() {
        let [i0, i1, i2] = t.map(|i| i as usize);
        let (a, b, c) = (proj[i0], proj[i1], proj[i2]);
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if !area.is_finite() || area.abs() < 1e-12 {
            continue;
        }
        let xmin = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let ymin = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let xmax = (a[0].max(b[0]).max(c[0]).ceil() as i64).min(w as i64 - 1);
        let ymax = (a[1].max(b[1]).max(c[1]).ceil() as i64).min(h as i64 - 1);
        if xmax < 0 || ymax < 0 {
            continue;
        }
        let inv = 1.0 / area;
        let eps = -1e-9;
        for y in ymin..=ymax as usize {
            let py = y as f64 + 0.5;
            for x in xmin..=xmax as usize {
                let px = x as f64 + 0.5;
                let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
                let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
                let w2 = 1.0 - w0 - w1;
                if w0 < eps || w1 < eps || w2 < eps {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let k = y * w + x;
                if z >= depth[k] {
                    continue;
                }
                depth[k] = z;
                let bary = [w0, w1, w2];
                let base = match shading {
                    Shading::Uniform(c) => *c,
                    Shading::VertexColors(cols) => {
                        let mut out = [0.0; 3];
                        for j in 0..3 {
                            for d in 0..3 {
                                out[d] += bary[j] * cols[t[j] as usize][d];
                            }
                        }
                        out
                    }
                    Shading::Texture { uv, texture } => {
                        let mut q = [0.0; 2];
                        for j in 0..3 {
                            for d in 0..2 {
                                q[d] += bary[j] * uv[t[j] as usize][d];
                            }
                        }
                        texture.sample(q)
                    }
                };
                let nrm = if opts.smooth {
                    let mut s = [0.0; 3];
                    for j in 0..3 {
                        for d in 0..3 {
                            s[d] += bary[j] * vn[t[j] as usize][d];
                        }
                    }
                    normalize(s)
                } else {
                    fnorm[f]
                };
                let lambert = dot(nrm, cam.forward).abs().min(1.0);
                let amb = opts.ambient.clamp(0.0, 1.0);
                let s = amb + (1.0 - amb) * lambert;
                color[k] = base.map(|v| v * s);
            }
        }
    }
    let big = Image {
        width: cam.width,
        height: cam.height,
        pixels: color.into_iter().map(to_rgb8).collect(),
    };
    Ok(big.downsample(ss))
}
