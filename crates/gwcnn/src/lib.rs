//! # noniso-gwcnn
//!
//! The classification half of GWCNN (thesis §5.3–5.4): a small convolutional network on the
//! k-channel images produced by the metric alignment layer of `noniso-gw`, trained with
//! softmax cross-entropy, l1/l2 regularization and weight decay; its penultimate layer is the
//! retrieval descriptor (mean average precision). Kept out of `noniso-gw` so the GW core stays
//! light.

pub mod cnn;
pub mod dataset;
pub mod error;
pub mod geometry_image;
pub mod metrics;
pub mod pipeline;

pub use error::{CnnError, Result};
