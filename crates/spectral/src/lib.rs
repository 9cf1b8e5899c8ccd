//! # noniso-spectral
pub mod basis;
pub mod dense;
pub mod eigen;
pub mod error;
pub mod factor;
pub mod lanczos;
pub mod op;
pub use basis::LaplaceBasis;
pub use eigen::{EigenInfo, EigenOptions, GeneralizedEigen, generalized_eigen};
pub use error::{Result, SpectralError};
