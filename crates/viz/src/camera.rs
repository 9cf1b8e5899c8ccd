//! Orthographic cameras fitted to a mesh's bounding box, with standard views (front, side,
//! back, top) and custom yaw/pitch.

use noniso_mesh::TriMesh;

use noniso_mesh::geometry::{cross, dot, normalize, sub};

/// Viewing direction. Angles are in degrees; the front view looks along −z (camera on the +z
/// side), with +y up and +x to the right.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub enum View {
    /// Camera on +z looking along −z.
    #[default]
    Front,
    /// Camera on +x looking along −x (yaw 90°).
    Side,
    /// Camera on −z looking along +z (yaw 180°).
    Back,
    /// Camera above (+y) looking down (pitch 89.9°).
    Top,
    /// Camera rotated from the front view by `yaw` about +y, then raised by `pitch` (clamped to
    /// ±89.9°).
    Custom {
        /// Rotation about the vertical axis, degrees.
        yaw: f64,
        /// Elevation, degrees.
        pitch: f64,
    },
}

impl View {
    /// (yaw, pitch) in degrees.
    pub fn angles(self) -> (f64, f64) {
        match self {
            View::Front => (0.0, 0.0),
            View::Side => (90.0, 0.0),
            View::Back => (180.0, 0.0),
            View::Top => (0.0, 89.9),
            View::Custom { yaw, pitch } => (yaw, pitch.clamp(-89.9, 89.9)),
        }
    }
}

/// The world directions the standard views refer to: `up` is screen-up in the front view and
/// the yaw axis; `toward_camera` points from the scene to the front camera (made orthogonal to
/// `up`). Default: +y up, camera on +z (OBJ/glTF convention); for z-up data (TOSCA, FAUST
/// scans) use [`Frame::z_up`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// World up direction.
    pub up: [f64; 3],
    /// Direction from the scene towards the front camera.
    pub toward_camera: [f64; 3],
}

impl Default for Frame {
    fn default() -> Self {
        Self {
            up: [0.0, 1.0, 0.0],
            toward_camera: [0.0, 0.0, 1.0],
        }
    }
}

impl Frame {
    /// +z up, front camera on −y (Blender's front view).
    pub fn z_up() -> Self {
        Self {
            up: [0.0, 0.0, 1.0],
            toward_camera: [0.0, -1.0, 0.0],
        }
    }
}

/// An orthographic camera: screen x = `scale`·⟨p − center, right⟩ + width/2, screen y =
/// height/2 − `scale`·⟨p − center, up⟩ (row 0 at the top), depth = ⟨p − center, forward⟩
/// (smaller is nearer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Point of the scene at the image centre.
    pub center: [f64; 3],
    /// Unit screen-right direction.
    pub right: [f64; 3],
    /// Unit screen-up direction.
    pub up: [f64; 3],
    /// Unit viewing direction (from the camera into the scene).
    pub forward: [f64; 3],
    /// Pixels per scene unit.
    pub scale: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Camera {
    /// A camera looking in direction `view` at `center` with the given scale, in the default
    /// world frame (+y up, front camera on +z).
    pub fn new(view: View, center: [f64; 3], scale: f64, width: u32, height: u32) -> Self {
        Self::with_frame(view, Frame::default(), center, scale, width, height)
    }

    /// A camera looking in direction `view` (angles relative to `frame`) at `center`.
    pub fn with_frame(
        view: View,
        frame: Frame,
        center: [f64; 3],
        scale: f64,
        width: u32,
        height: u32,
    ) -> Self {
        let (yaw, pitch) = view.angles();
        let (yaw, pitch) = (yaw.to_radians(), pitch.to_radians());
        let u0 = normalize(frame.up);
        let d = dot(frame.toward_camera, u0);
        let t0 = normalize([
            frame.toward_camera[0] - d * u0[0],
            frame.toward_camera[1] - d * u0[1],
            frame.toward_camera[2] - d * u0[2],
        ]);
        let r0 = cross(u0, t0);
        let mut eye = [0.0; 3];
        for k in 0..3 {
            eye[k] = pitch.cos() * (yaw.sin() * r0[k] + yaw.cos() * t0[k]) + pitch.sin() * u0[k];
        }
        let forward = eye.map(|x| -x);
        let right = normalize(cross(forward, u0));
        let up = cross(right, forward);
        Self {
            center,
            right,
            up,
            forward,
            scale,
            width,
            height,
        }
    }

    /// A camera whose image of the mesh fills the picture up to a relative `margin` on each
    /// side (0.05 = 5 %), centred on the projected extent of the vertices.
    pub fn fit(mesh: &TriMesh, view: View, width: u32, height: u32, margin: f64) -> Self {
        Self::fit_in_frame(mesh, view, Frame::default(), width, height, margin)
    }

    /// [`Camera::fit`] with view angles relative to `frame`.
    pub fn fit_in_frame(
        mesh: &TriMesh,
        view: View,
        frame: Frame,
        width: u32,
        height: u32,
        margin: f64,
    ) -> Self {
        let (lo, hi) = mesh.bounding_box();
        let c0 = [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ];
        let mut cam = Self::with_frame(view, frame, c0, 1.0, width, height);
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &p in mesh.vertices() {
            let d = sub(p, c0);
            let (x, y) = (dot(d, cam.right), dot(d, cam.up));
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let (mx, my) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        for k in 0..3 {
            cam.center[k] = c0[k] + mx * cam.right[k] + my * cam.up[k];
        }
        let span_x = (x1 - x0).max(1e-300);
        let span_y = (y1 - y0).max(1e-300);
        let f = 1.0 + 2.0 * margin.max(0.0);
        cam.scale = (width as f64 / (span_x * f)).min(height as f64 / (span_y * f));
        cam
    }

    /// Screen position (x right, y down, in pixels) and depth of a scene point.
    #[inline]
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.center);
        [
            0.5 * self.width as f64 + self.scale * dot(d, self.right),
            0.5 * self.height as f64 - self.scale * dot(d, self.up),
            dot(d, self.forward),
        ]
    }

    /// The same camera for an image `factor` times larger in each dimension.
    pub fn scaled(&self, factor: u32) -> Self {
        Self {
            scale: self.scale * factor as f64,
            width: self.width * factor,
            height: self.height * factor,
            ..*self
        }
    }
}
