//! # noniso-refine
//!
//! Refinement of maps between non-isometric shapes. This crate holds the map-level methods of
//! the thesis "Non Isometric Shape Correspondence" (D. Ezuz):
//! - [`dnd`]: deblurring of functional maps into precise maps and denoising of pointwise maps
//!   (chapter 2, Ezuz & Ben-Chen 2017), with its ICP and ZoomOut loops and the bidirectional
//!   consistency variant;
//! - [`fmap`]: the functional-map conversions DND needs (C12 from a map, nearest-neighbour
//!   recoveries).

pub mod dnd;
pub mod error;
pub mod fmap;

pub use dnd::{DndInfo, DndOptions, DndResult, Recovery, deblur, denoise};
pub use error::{RefineError, Result};
