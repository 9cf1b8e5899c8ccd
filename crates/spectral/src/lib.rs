//! # noniso-spectral
pub mod error;
pub mod factor;
pub mod lanczos;
pub mod op;
pub use error::{Result, SpectralError};
