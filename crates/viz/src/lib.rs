//! # noniso-viz
//!
//! Pictures of meshes and maps without a GPU or a window: a software z-buffer rasterizer with
//! headlight Lambert shading ([`render`]), per-vertex colours and colour maps for scalar fields
//! ([`scalar_colors`]), a procedural checkerboard texture, the texture- and normal-transfer
//! visualizations of the thesis (§4.5.1: planar texture coordinates on the target pulled back
//! to the source through a map, [`texture_transfer_image`]) and textured OBJ/MTL and glTF/GLB
//! export ([`write_textured_obj`], [`write_gltf`]) for MeshLab or Blender.
//!
//! ```
//! use noniso_mesh::TriMesh;
//! use noniso_viz::{render, RenderOptions, Shading, View};
//! let mesh = TriMesh::new(
//!     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
//!     vec![[0, 1, 2]],
//! ).unwrap();
//! let img = render(&mesh, &Shading::Uniform([1.0, 0.0, 0.0]), &RenderOptions::new(64, 64, View::Front)).unwrap();
//! assert!(img.count_not([255, 255, 255]) > 1000);
//! ```

pub mod camera;
pub mod colormap;
pub mod error;
pub mod export;
pub mod image;
pub mod raster;
pub mod texture;
pub mod transfer;

pub use camera::{Camera, Frame, View};
pub use colormap::{ColorMap, scalar_colors};
pub use error::{Result, VizError};
pub use export::{encode_glb, encode_gltf, write_gltf, write_textured_obj};
pub use image::{Image, to_rgb8};
pub use raster::{RenderOptions, Shading, render, render_with_camera};
pub use texture::{Checkerboard, Texture};
pub use transfer::{
    PullBack, normal_colors, normal_transfer_image, planar_uv, principal_plane, pull_back_normals,
    pull_back_uv, texture_transfer_image, write_texture_transfer,
};
