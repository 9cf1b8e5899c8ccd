//! The GWCNN classifier (thesis §5.3, Fig. 5.6; training as in §5.4), hand-written in f64.
//!
//! # Architecture (our reading of Fig. 5.6)
//!
//! The figure shows "a stack of convolutional layers, batch normalization, ReLU and dropout
//! layers" ending in fully connected layers whose penultimate output is the retrieval
//! descriptor. We realise it as follows, for a `k`-channel `side × side` input
//! ([`CnnConfig::in_channels`], [`CnnConfig::side`]):
//!
//! ```text
//! for each c in channels (default [16, 32, 64]):
//!     Conv 3×3 (c filters, padding 1, stride 1, with bias)
//!     BatchNorm2d (training: batch statistics; inference: running mean / variance,
//!                  momentum 0.1, eps 1e-5; learnable γ, β)
//!     ReLU
//!     MaxPool 2×2 (stride 2)
//! flatten                        (channels.last() × (side / 2^L)² values)
//! Dropout(p)
//! Linear(→ hidden, default 128)
//! ReLU                           ← the penultimate descriptor (returned by `predict`)
//! Dropout(p)
//! Linear(→ num_classes)          ← logits; loss = mean softmax cross-entropy
//! ```
//!
//! `side` must be divisible by `2^L`, `L = channels.len()`. Dropout is "inverted" (kept
//! activations are scaled by `1 / (1 − p)` in training, identity at inference). The running
//! variance is updated with the unbiased batch variance, the normalisation uses the biased one
//! (as in PyTorch). The convolution bias is kept although the following batch normalisation
//! cancels it (its gradient is zero up to rounding).
//!
//! # Implementation
//!
//! Convolutions are done per image by im2col + GEMM (`faer::linalg::matmul::matmul`), the
//! batch is split over rayon workers in a fixed number of chunks whose weight gradients are
//! summed in a fixed order, so results do not depend on the thread count. Weights are He
//! initialised (`N(0, 2 / fan_in)`) from [`CnnConfig::seed`]; biases and β start at 0, γ at 1.
//!
//! Training ([`train`]) is Adam (β = 0.9 / 0.999) on mean cross-entropy plus
//! `l1 Σ|w| + l2 Σw²` over the weights (conv kernels and the two linear matrices, not biases or
//! batch-norm parameters), with decoupled weight decay (AdamW) on the same weights; the thesis
//! values (§5.4) are the defaults of [`TrainOptions`].
//!
//! Flat parameter order (see [`Cnn::parameter_layout`]): for each conv layer `l`
//! `conv{l}.weight [c_out, c_in, 3, 3]`, `conv{l}.bias`, `bn{l}.gamma`, `bn{l}.beta`; then
//! `fc1.weight [hidden, flat]`, `fc1.bias`, `fc2.weight [num_classes, hidden]`, `fc2.bias`.
//! [`Cnn::to_named_arrays`] additionally stores `bn{l}.running_mean` and `bn{l}.running_var`.

use crate::error::{CnnError, Result};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Batch-normalisation epsilon.
pub const BN_EPS: f64 = 1e-5;
/// Batch-normalisation running-statistics momentum (`running = (1 − m) running + m batch`).
pub const BN_MOMENTUM: f64 = 0.1;
const ADAM_BETA1: f64 = 0.9;
const ADAM_BETA2: f64 = 0.999;
const ADAM_EPS: f64 = 1e-8;
/// Number of chunks a batch is split into for the parallel gradient reduction (fixed so the
/// summation order, hence the result, does not depend on the number of threads).
const REDUCE_CHUNKS: usize = 8;

/// Network hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CnnConfig {
    /// Number of input channels (features), `k`.
    pub in_channels: usize,
    /// Image side (images are `side × side`).
    pub side: usize,
    /// Number of classes (≥ 2).
    pub num_classes: usize,
    /// Output channels of the convolution blocks.
    pub channels: Vec<usize>,
    /// Width of the penultimate fully connected layer (the descriptor size).
    pub hidden: usize,
    /// Dropout probability in `[0, 1)`.
    pub dropout: f64,
    /// Seed of the He initialisation.
    pub seed: u64,
}

impl Default for CnnConfig {
    fn default() -> Self {
        Self {
            in_channels: 3,
            side: 32,
            num_classes: 2,
            channels: vec![16, 32, 64],
            hidden: 128,
            dropout: 0.5,
            seed: 0,
        }
    }
}

/// l1 / l2 penalty on the weights: `loss += l1 Σ|w| + l2 Σ w²`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Regularization {
    /// l1 weight.
    pub l1: f64,
    /// l2 weight.
    pub l2: f64,
}

/// Training-time data augmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Augment {
    /// Images are used as given.
    #[default]
    None,
    /// Each training image gets a random one of the 8 symmetries of the square each epoch
    /// (all channels transformed the same way); see [`dihedral`].
    Dihedral,
}

/// Options of [`train`]; defaults are the thesis values (§5.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[non_exhaustive]
pub struct TrainOptions {
    /// Number of epochs (200).
    pub epochs: usize,
    /// Mini-batch size (16).
    pub batch_size: usize,
    /// Adam learning rate (1e-3; β = 0.9 / 0.999).
    pub learning_rate: f64,
    /// l1 regularization weight (1e-4).
    pub l1: f64,
    /// l2 regularization weight (1e-5).
    pub l2: f64,
    /// Decoupled (AdamW) weight decay on the weights (1e-5).
    pub weight_decay: f64,
    /// Data augmentation.
    pub augment: Augment,
    /// Seed of shuffling, dropout and augmentation.
    pub seed: u64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            epochs: 200,
            batch_size: 16,
            learning_rate: 1e-3,
            l1: 1e-4,
            l2: 1e-5,
            weight_decay: 1e-5,
            augment: Augment::None,
            seed: 0,
        }
    }
}

/// Per-epoch training statistics.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainHistory {
    /// Mean training objective (cross-entropy + l1/l2 penalty) over the epoch's batches,
    /// weighted by batch size.
    pub epoch_loss: Vec<f64>,
    /// Training accuracy (training mode: batch statistics, dropout on).
    pub epoch_accuracy: Vec<f64>,
    /// Mean cross-entropy alone (without the penalty).
    pub epoch_data_loss: Vec<f64>,
}

/// One learnable array in the flat parameter order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamInfo {
    /// Array name (as in [`Cnn::to_named_arrays`]).
    pub name: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Whether it is a weight (regularized, decayed) rather than a bias / BN parameter.
    pub is_weight: bool,
}

/// Output of [`batch_norm_train`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchNormOutput {
    /// Normalised, scaled and shifted values (same layout as the input).
    pub y: Vec<f64>,
    /// Batch mean per channel.
    pub mean: Vec<f64>,
    /// Biased batch variance per channel.
    pub var: Vec<f64>,
}

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
struct LayerGeom {
    cin: usize,
    cout: usize,
    /// Input (= conv output) side; the pooled side is `side / 2`.
    side: usize,
}

impl LayerGeom {
    fn plane(&self) -> usize {
        self.side * self.side
    }
    fn k(&self) -> usize {
        self.cin * 9
    }
    fn in_len(&self) -> usize {
        self.cin * self.plane()
    }
    fn out_len(&self) -> usize {
        self.cout * self.plane()
    }
    fn pooled_len(&self) -> usize {
        self.cout * (self.side / 2) * (self.side / 2)
    }
}

#[derive(Clone)]
struct ConvParams {
    w: Vec<f64>,
    b: Vec<f64>,
    gamma: Vec<f64>,
    beta: Vec<f64>,
}

#[derive(Clone)]
struct LinParams {
    w: Vec<f64>,
    b: Vec<f64>,
}

#[derive(Clone)]
struct Params {
    conv: Vec<ConvParams>,
    fc1: LinParams,
    fc2: LinParams,
}

impl Params {
    /// Arrays in flat order (must match [`Cnn::parameter_layout`]).
    fn slices(&self) -> Vec<&[f64]> {
        let mut v: Vec<&[f64]> = Vec::with_capacity(4 * self.conv.len() + 4);
        for c in &self.conv {
            v.push(&c.w);
            v.push(&c.b);
            v.push(&c.gamma);
            v.push(&c.beta);
        }
        v.push(&self.fc1.w);
        v.push(&self.fc1.b);
        v.push(&self.fc2.w);
        v.push(&self.fc2.b);
        v
    }

    fn slices_mut(&mut self) -> Vec<&mut [f64]> {
        let mut v: Vec<&mut [f64]> = Vec::with_capacity(4 * self.conv.len() + 4);
        for c in &mut self.conv {
            v.push(&mut c.w);
            v.push(&mut c.b);
            v.push(&mut c.gamma);
            v.push(&mut c.beta);
        }
        v.push(&mut self.fc1.w);
        v.push(&mut self.fc1.b);
        v.push(&mut self.fc2.w);
        v.push(&mut self.fc2.b);
        v
    }

    fn flatten(&self) -> Vec<f64> {
        self.slices().concat()
    }

    fn len(&self) -> usize {
        self.slices().iter().map(|s| s.len()).sum()
    }

    /// Weight arrays only (conv kernels, fc1.w, fc2.w).
    fn weights(&self) -> Vec<&[f64]> {
        let mut v: Vec<&[f64]> = self.conv.iter().map(|c| c.w.as_slice()).collect();
        v.push(&self.fc1.w);
        v.push(&self.fc2.w);
        v
    }

    fn weights_mut(&mut self) -> Vec<&mut [f64]> {
        let mut v: Vec<&mut [f64]> = self.conv.iter_mut().map(|c| c.w.as_mut_slice()).collect();
        v.push(&mut self.fc1.w);
        v.push(&mut self.fc2.w);
        v
    }
}

#[derive(Clone)]
struct RunningStats {
    mean: Vec<f64>,
    var: Vec<f64>,
}

/// Activations of one conv block (`channels × side × side`, index `(c·side + row)·side + col`).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMap {
    /// Channels.
    pub channels: usize,
    /// Spatial side (the block's input resolution; pooling follows).
    pub side: usize,
    /// Values after batch norm and ReLU.
    pub data: Vec<f64>,
}

/// The GWCNN classifier; see the module documentation for the architecture.
#[derive(Clone)]
pub struct Cnn {
    cfg: CnnConfig,
    layers: Vec<LayerGeom>,
    flat_dim: usize,
    params: Params,
    running: Vec<RunningStats>,
}

impl std::fmt::Debug for Cnn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cnn")
            .field("cfg", &self.cfg)
            .field("num_parameters", &self.num_parameters())
            .finish_non_exhaustive()
    }
}

fn invalid(what: &'static str, reason: impl Into<String>) -> CnnError {
    CnnError::InvalidArgument {
        what,
        reason: reason.into(),
    }
}

/// Standard normal sample (Box–Muller).
fn normal(rng: &mut SmallRng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn he_init(rng: &mut SmallRng, len: usize, fan_in: usize) -> Vec<f64> {
    let std = (2.0 / fan_in as f64).sqrt();
    (0..len).map(|_| std * normal(rng)).collect()
}

fn validate_config(cfg: &CnnConfig) -> Result<(Vec<LayerGeom>, usize)> {
    if cfg.in_channels == 0 {
        return Err(invalid("in_channels", "must be at least 1"));
    }
    if cfg.side == 0 {
        return Err(invalid("side", "must be at least 1"));
    }
    if cfg.num_classes < 2 {
        return Err(invalid(
            "num_classes",
            format!("must be at least 2, got {}", cfg.num_classes),
        ));
    }
    if cfg.hidden == 0 {
        return Err(invalid("hidden", "must be at least 1"));
    }
    if !(cfg.dropout.is_finite() && (0.0..1.0).contains(&cfg.dropout)) {
        return Err(invalid(
            "dropout",
            format!("must be in [0, 1), got {}", cfg.dropout),
        ));
    }
    if let Some(i) = cfg.channels.iter().position(|&c| c == 0) {
        return Err(invalid("channels", format!("channels[{i}] is 0")));
    }
    let nl = cfg.channels.len();
    u32::try_from(nl)
        .ok()
        .and_then(|s| 1usize.checked_shl(s))
        .filter(|&d| d <= cfg.side && cfg.side.is_multiple_of(d))
        .ok_or_else(|| {
            invalid(
                "side",
                format!(
                    "{} is not divisible by 2^{nl} (one 2×2 max-pool per conv block)",
                    cfg.side
                ),
            )
        })?;
    let too_big = || invalid("config", "network size overflows usize");
    let mut layers = Vec::with_capacity(nl);
    let mut cin = cfg.in_channels;
    let mut side = cfg.side;
    for &cout in &cfg.channels {
        // Make sure every buffer size computed later fits.
        side.checked_mul(side)
            .and_then(|p| p.checked_mul(cin.max(cout)))
            .and_then(|p| p.checked_mul(9))
            .ok_or_else(too_big)?;
        layers.push(LayerGeom { cin, cout, side });
        cin = cout;
        side /= 2;
    }
    let flat_dim = side
        .checked_mul(side)
        .and_then(|p| p.checked_mul(cin))
        .ok_or_else(too_big)?;
    flat_dim.checked_mul(cfg.hidden).ok_or_else(too_big)?;
    cfg.hidden
        .checked_mul(cfg.num_classes)
        .ok_or_else(too_big)?;
    Ok((layers, flat_dim))
}

fn check_finite(what: &'static str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(CnnError::NonFinite {
            what,
            at: format!("index {i}"),
        }),
        None => Ok(()),
    }
}

fn check_reg(reg: &Regularization) -> Result<()> {
    for (name, v) in [("l1", reg.l1), ("l2", reg.l2)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(
                "regularization",
                format!("{name} must be finite and ≥ 0, got {v}"),
            ));
        }
    }
    Ok(())
}

impl Cnn {
    /// A freshly (He-)initialised network.
    ///
    /// # Errors
    /// [`CnnError::InvalidArgument`] for an invalid configuration (zero sizes, fewer than two
    /// classes, dropout outside `[0, 1)`, `side` not divisible by `2^channels.len()`).
    pub fn new(cfg: CnnConfig) -> Result<Self> {
        let (layers, flat_dim) = validate_config(&cfg)?;
        let mut rng = SmallRng::seed_from_u64(cfg.seed);
        let conv = layers
            .iter()
            .map(|g| ConvParams {
                w: he_init(&mut rng, g.cout * g.k(), g.k()),
                b: vec![0.0; g.cout],
                gamma: vec![1.0; g.cout],
                beta: vec![0.0; g.cout],
            })
            .collect();
        let fc1 = LinParams {
            w: he_init(&mut rng, cfg.hidden * flat_dim, flat_dim),
            b: vec![0.0; cfg.hidden],
        };
        let fc2 = LinParams {
            w: he_init(&mut rng, cfg.num_classes * cfg.hidden, cfg.hidden),
            b: vec![0.0; cfg.num_classes],
        };
        let running = layers
            .iter()
            .map(|g| RunningStats {
                mean: vec![0.0; g.cout],
                var: vec![1.0; g.cout],
            })
            .collect();
        Ok(Self {
            cfg,
            layers,
            flat_dim,
            params: Params { conv, fc1, fc2 },
            running,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CnnConfig {
        &self.cfg
    }

    /// Number of learnable scalars (running statistics excluded).
    pub fn num_parameters(&self) -> usize {
        self.params.len()
    }

    /// Number of values of one input image (`in_channels · side²`).
    pub fn image_len(&self) -> usize {
        self.cfg.in_channels * self.cfg.side * self.cfg.side
    }

    /// Size of the flattened output of the last convolution block (input of `fc1`).
    pub fn flat_dim(&self) -> usize {
        self.flat_dim
    }

    /// Names, shapes and kinds of the learnable arrays, in flat-parameter order.
    pub fn parameter_layout(&self) -> Vec<ParamInfo> {
        let info = |name: String, shape: Vec<usize>, is_weight: bool| ParamInfo {
            name,
            shape,
            is_weight,
        };
        let mut v = Vec::with_capacity(4 * self.layers.len() + 4);
        for (l, g) in self.layers.iter().enumerate() {
            v.push(info(
                format!("conv{l}.weight"),
                vec![g.cout, g.cin, 3, 3],
                true,
            ));
            v.push(info(format!("conv{l}.bias"), vec![g.cout], false));
            v.push(info(format!("bn{l}.gamma"), vec![g.cout], false));
            v.push(info(format!("bn{l}.beta"), vec![g.cout], false));
        }
        let (h, k) = (self.cfg.hidden, self.cfg.num_classes);
        v.push(info("fc1.weight".into(), vec![h, self.flat_dim], true));
        v.push(info("fc1.bias".into(), vec![h], false));
        v.push(info("fc2.weight".into(), vec![k, h], true));
        v.push(info("fc2.bias".into(), vec![k], false));
        v
    }

    /// All learnable parameters concatenated in the order of [`Cnn::parameter_layout`].
    pub fn flat_parameters(&self) -> Vec<f64> {
        self.params.flatten()
    }

    /// Sets all learnable parameters from a flat vector (order of [`Cnn::parameter_layout`]).
    ///
    /// # Errors
    /// [`CnnError::Shape`] for a wrong length, [`CnnError::NonFinite`] for NaN / ∞.
    pub fn set_flat_parameters(&mut self, p: &[f64]) -> Result<()> {
        let n = self.num_parameters();
        if p.len() != n {
            return Err(CnnError::Shape {
                what: "flat parameters",
                got: p.len().to_string(),
                expected: n.to_string(),
            });
        }
        check_finite("flat parameters", p)?;
        let mut off = 0;
        for s in self.params.slices_mut() {
            let len = s.len();
            s.copy_from_slice(&p[off..off + len]);
            off += len;
        }
        Ok(())
    }

    /// Named arrays (name, shape, data) of every parameter and batch-norm running statistic.
    pub fn to_named_arrays(&self) -> Vec<(String, Vec<usize>, Vec<f64>)> {
        let mut out = Vec::with_capacity(6 * self.layers.len() + 4);
        let layout = self.parameter_layout();
        let slices = self.params.slices();
        let nl = self.layers.len();
        for l in 0..nl {
            for j in 0..4 {
                let i = 4 * l + j;
                out.push((
                    layout[i].name.clone(),
                    layout[i].shape.clone(),
                    slices[i].to_vec(),
                ));
            }
            let c = self.layers[l].cout;
            out.push((
                format!("bn{l}.running_mean"),
                vec![c],
                self.running[l].mean.clone(),
            ));
            out.push((
                format!("bn{l}.running_var"),
                vec![c],
                self.running[l].var.clone(),
            ));
        }
        for i in 4 * nl..layout.len() {
            out.push((
                layout[i].name.clone(),
                layout[i].shape.clone(),
                slices[i].to_vec(),
            ));
        }
        out
    }

    /// Rebuilds a network from [`Cnn::to_named_arrays`] output (extra arrays are ignored).
    ///
    /// # Errors
    /// Invalid `cfg`; [`CnnError::InvalidArgument`] naming a missing or mis-shaped array, or a
    /// negative running variance; [`CnnError::NonFinite`] for NaN / ∞ values.
    pub fn from_named_arrays(
        cfg: CnnConfig,
        arrays: &[(String, Vec<usize>, Vec<f64>)],
    ) -> Result<Self> {
        let mut cnn = Self::new(cfg)?;
        let expected = cnn.to_named_arrays();
        let mut values = Vec::with_capacity(expected.len());
        for (name, shape, _) in &expected {
            let (_, got_shape, data) = arrays
                .iter()
                .find(|(n, _, _)| n == name)
                .ok_or_else(|| invalid("model arrays", format!("missing array '{name}'")))?;
            if got_shape != shape {
                return Err(invalid(
                    "model arrays",
                    format!("array '{name}' has shape {got_shape:?}, expected {shape:?}"),
                ));
            }
            let len: usize = shape.iter().product();
            if data.len() != len {
                return Err(invalid(
                    "model arrays",
                    format!(
                        "array '{name}' has {} values, its shape {shape:?} needs {len}",
                        data.len()
                    ),
                ));
            }
            if let Some(i) = data.iter().position(|x| !x.is_finite()) {
                return Err(CnnError::NonFinite {
                    what: "model array",
                    at: format!("{name}[{i}]"),
                });
            }
            if name.ends_with(".running_var") && data.iter().any(|&x| x < 0.0) {
                return Err(invalid(
                    "model arrays",
                    format!("array '{name}' has a negative variance"),
                ));
            }
            values.push(data.as_slice());
        }
        let nl = cnn.layers.len();
        let mut it = values.into_iter();
        let mut dsts: Vec<&mut Vec<f64>> = Vec::with_capacity(expected.len());
        for (c, r) in cnn.params.conv.iter_mut().zip(cnn.running.iter_mut()) {
            dsts.push(&mut c.w);
            dsts.push(&mut c.b);
            dsts.push(&mut c.gamma);
            dsts.push(&mut c.beta);
            dsts.push(&mut r.mean);
            dsts.push(&mut r.var);
        }
        dsts.push(&mut cnn.params.fc1.w);
        dsts.push(&mut cnn.params.fc1.b);
        dsts.push(&mut cnn.params.fc2.w);
        dsts.push(&mut cnn.params.fc2.b);
        debug_assert_eq!(dsts.len(), 6 * nl + 4);
        for d in dsts {
            let src = it.next().unwrap_or(&[]);
            d.copy_from_slice(src);
        }
        Ok(cnn)
    }

    fn check_images(&self, images: &[f64], n: usize) -> Result<()> {
        let per = self.image_len();
        let c = self.cfg.in_channels;
        let s = self.cfg.side;
        if n.checked_mul(per) != Some(images.len()) {
            return Err(CnnError::Shape {
                what: "images",
                got: images.len().to_string(),
                expected: format!("{n} × {c} × {s} × {s} = {}", n.saturating_mul(per)),
            });
        }
        if let Some(i) = images.iter().position(|x| !x.is_finite()) {
            let (img, rest) = (i / per, i % per);
            let (ch, rest) = (rest / (s * s), rest % (s * s));
            return Err(CnnError::NonFinite {
                what: "images",
                at: format!(
                    "image {img}, channel {ch}, row {}, col {}",
                    rest / s,
                    rest % s
                ),
            });
        }
        Ok(())
    }

    fn check_labels(&self, labels: &[usize]) -> Result<()> {
        let k = self.cfg.num_classes;
        if let Some(i) = labels.iter().position(|&l| l >= k) {
            return Err(invalid(
                "labels",
                format!("label {} at index {i} is out of range 0..{k}", labels[i]),
            ));
        }
        Ok(())
    }

    /// Inference mode (running BN statistics, no dropout). `images`: `n × in_channels × side
    /// × side`, row-major per image (index `((i*C + c)*side + row)*side + col`). Returns
    /// (logits `n × num_classes` row-major, descriptors `n × hidden` row-major).
    ///
    /// # Errors
    /// [`CnnError::Shape`] for a wrong buffer length, [`CnnError::NonFinite`] for NaN / ∞.
    pub fn predict(&self, images: &[f64], n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
        self.check_images(images, n)?;
        let (h, k) = (self.cfg.hidden, self.cfg.num_classes);
        let per = self.image_len();
        let mut logits = vec![0.0; n * k];
        let mut desc = vec![0.0; n * h];
        logits
            .par_chunks_mut(k)
            .zip(desc.par_chunks_mut(h))
            .zip(images.par_chunks(per))
            .for_each(|((lo, de), img)| self.infer_one(img, lo, de));
        Ok((logits, desc))
    }

    /// Predicted class (argmax of the logits) of each image.
    ///
    /// # Errors
    /// As [`Cnn::predict`].
    pub fn classify(&self, images: &[f64], n: usize) -> Result<Vec<usize>> {
        let (logits, _) = self.predict(images, n)?;
        Ok(logits.chunks(self.cfg.num_classes).map(argmax).collect())
    }

    /// Inference-mode outputs of every conv block after batch norm and ReLU, before pooling
    /// (what Fig. 5.9 pulls back to the shapes): one [`FeatureMap`] per block, for one image
    /// (`in_channels × side × side`).
    ///
    /// # Errors
    /// As [`Cnn::predict`] for a single image.
    pub fn feature_maps(&self, image: &[f64]) -> Result<Vec<FeatureMap>> {
        self.check_images(image, 1)?;
        let mut x = image.to_vec();
        let mut out = Vec::with_capacity(self.layers.len());
        for l in 0..self.layers.len() {
            let (z, pooled) = self.infer_block(l, &x);
            let g = &self.layers[l];
            out.push(FeatureMap {
                channels: g.cout,
                side: g.side,
                data: z,
            });
            x = pooled;
        }
        Ok(out)
    }

    /// Inference through conv block `l`: (activations after BN + ReLU, pooled output).
    fn infer_block(&self, l: usize, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let g = &self.layers[l];
        let p = &self.params.conv[l];
        let mut col = vec![0.0; g.k() * g.plane()];
        let mut z = vec![0.0; g.out_len()];
        conv_forward_image(&p.w, &p.b, g, x, &mut col, &mut z);
        let r = &self.running[l];
        bn_inference_inplace(
            &mut z,
            1,
            g.cout,
            g.plane(),
            &p.gamma,
            &p.beta,
            &r.mean,
            &r.var,
        );
        for v in &mut z {
            *v = v.max(0.0);
        }
        let mut pooled = vec![0.0; g.pooled_len()];
        let mut arg = vec![0usize; g.pooled_len()];
        maxpool_forward(&z, g.cout, g.side, &mut pooled, &mut arg);
        (z, pooled)
    }

    fn infer_one(&self, img: &[f64], logits: &mut [f64], desc: &mut [f64]) {
        let mut x = img.to_vec();
        for l in 0..self.layers.len() {
            x = self.infer_block(l, &x).1;
        }
        let (f, h, k) = (self.flat_dim, self.cfg.hidden, self.cfg.num_classes);
        linear_forward(&x, 1, f, &self.params.fc1, h, desc);
        for v in desc.iter_mut() {
            *v = v.max(0.0);
        }
        linear_forward(desc, 1, h, &self.params.fc2, k, logits);
    }

    /// Training-mode loss and gradient for a batch (`labels.len()` images) with a given
    /// dropout seed: returns (mean cross-entropy + regularization, gradient in flat-parameter
    /// order). Does not change the running statistics.
    ///
    /// # Errors
    /// Empty batch, wrong buffer length, labels out of range, non-finite pixels, negative or
    /// non-finite regularization weights.
    pub fn loss_and_gradient(
        &self,
        images: &[f64],
        labels: &[usize],
        dropout_seed: u64,
        reg: &Regularization,
    ) -> Result<(f64, Vec<f64>)> {
        self.check_batch(images, labels)?;
        check_reg(reg)?;
        let out = self.forward_backward(images, labels, dropout_seed, reg);
        Ok((out.loss, out.grad.flatten()))
    }

    fn check_batch(&self, images: &[f64], labels: &[usize]) -> Result<()> {
        if labels.is_empty() {
            return Err(invalid("batch", "no images"));
        }
        self.check_images(images, labels.len())?;
        self.check_labels(labels)
    }

    /// Training-mode forward and backward pass (inputs already validated).
    fn forward_backward(
        &self,
        images: &[f64],
        labels: &[usize],
        dropout_seed: u64,
        reg: &Regularization,
    ) -> BatchOutcome {
        let n = labels.len();
        let (fdim, h, k) = (self.flat_dim, self.cfg.hidden, self.cfg.num_classes);

        // ---- forward: conv blocks ----
        let mut caches: Vec<LayerCache> = Vec::with_capacity(self.layers.len());
        let mut x = images.to_vec();
        for (l, g) in self.layers.iter().enumerate() {
            let p = &self.params.conv[l];
            let z = conv_forward_batch(&p.w, &p.b, g, &x, n);
            let bn = bn_train_forward(&z, n, g.cout, g.plane(), &p.gamma, &p.beta);
            drop(z);
            let a: Vec<f64> = bn.y.iter().map(|v| v.max(0.0)).collect();
            let mut pooled = vec![0.0; n * g.pooled_len()];
            let mut arg = vec![0usize; n * g.pooled_len()];
            maxpool_forward(&a, n * g.cout, g.side, &mut pooled, &mut arg);
            caches.push(LayerCache {
                input: std::mem::replace(&mut x, pooled),
                bn,
                arg,
            });
        }

        // ---- forward: classifier head ----
        let p = self.cfg.dropout;
        let (mask1, mask2) = if p > 0.0 {
            let mut rng = SmallRng::seed_from_u64(dropout_seed);
            let scale = 1.0 / (1.0 - p);
            let mut draw = |len: usize| -> Vec<f64> {
                (0..len)
                    .map(|_| if rng.random::<f64>() < p { 0.0 } else { scale })
                    .collect()
            };
            let m1 = draw(n * fdim);
            let m2 = draw(n * h);
            (Some(m1), Some(m2))
        } else {
            (None, None)
        };
        let f = x;
        let fd = match &mask1 {
            Some(m) => f.iter().zip(m).map(|(a, b)| a * b).collect(),
            None => f,
        };
        let mut hpre = vec![0.0; n * h];
        linear_forward(&fd, n, fdim, &self.params.fc1, h, &mut hpre);
        let mut gd: Vec<f64> = hpre.iter().map(|v| v.max(0.0)).collect();
        if let Some(m) = &mask2 {
            for (a, b) in gd.iter_mut().zip(m) {
                *a *= b;
            }
        }
        let mut logits = vec![0.0; n * k];
        linear_forward(&gd, n, h, &self.params.fc2, k, &mut logits);

        // ---- loss ----
        let mut data_loss = 0.0;
        let mut correct = 0;
        let mut dlogits = vec![0.0; n * k];
        let inv_n = 1.0 / n as f64;
        for i in 0..n {
            let row = &logits[i * k..(i + 1) * k];
            let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let lse = mx + row.iter().map(|&v| (v - mx).exp()).sum::<f64>().ln();
            data_loss += lse - row[labels[i]];
            if argmax(row) == labels[i] {
                correct += 1;
            }
            let drow = &mut dlogits[i * k..(i + 1) * k];
            for j in 0..k {
                drow[j] = (row[j] - lse).exp() * inv_n;
            }
            drow[labels[i]] -= inv_n;
        }
        data_loss *= inv_n;
        let mut penalty = 0.0;
        for w in self.params.weights() {
            for &v in w {
                penalty += reg.l1 * v.abs() + reg.l2 * v * v;
            }
        }

        // ---- backward: head ----
        let mut grad = Params {
            conv: Vec::with_capacity(self.layers.len()),
            fc1: LinParams {
                w: vec![0.0; h * fdim],
                b: vec![0.0; h],
            },
            fc2: LinParams {
                w: vec![0.0; k * h],
                b: vec![0.0; k],
            },
        };
        let mut dgd = vec![0.0; n * h];
        linear_backward(
            &dlogits,
            &gd,
            n,
            h,
            k,
            &self.params.fc2,
            &mut grad.fc2,
            Some(&mut dgd),
        );
        // dropout 2 and ReLU
        for i in 0..n * h {
            let m = mask2.as_ref().map_or(1.0, |m| m[i]);
            dgd[i] = if hpre[i] > 0.0 { dgd[i] * m } else { 0.0 };
        }
        let dh = dgd;
        let mut dpool = if self.layers.is_empty() {
            None
        } else {
            Some(vec![0.0; n * fdim])
        };
        linear_backward(
            &dh,
            &fd,
            n,
            fdim,
            h,
            &self.params.fc1,
            &mut grad.fc1,
            dpool.as_deref_mut(),
        );
        if let (Some(d), Some(m)) = (dpool.as_mut(), &mask1) {
            for (a, b) in d.iter_mut().zip(m) {
                *a *= b;
            }
        }

        // ---- backward: conv blocks ----
        let mut conv_grads: Vec<ConvParams> = Vec::with_capacity(self.layers.len());
        let mut bn_stats = Vec::with_capacity(self.layers.len());
        for l in (0..self.layers.len()).rev() {
            let g = &self.layers[l];
            let c = &caches[l];
            let p = &self.params.conv[l];
            let dp = dpool.take().unwrap_or_default();
            let mut dy = vec![0.0; n * g.out_len()];
            for (j, &a) in c.arg.iter().enumerate() {
                dy[a] += dp[j];
            }
            for (d, &y) in dy.iter_mut().zip(&c.bn.y) {
                if y <= 0.0 {
                    *d = 0.0;
                }
            }
            let (dz, dgamma, dbeta) = bn_train_backward(&dy, &c.bn, n, g.cout, g.plane(), &p.gamma);
            drop(dy);
            let (dw, db, dx) = conv_backward_batch(&p.w, g, &c.input, &dz, n, l > 0);
            conv_grads.push(ConvParams {
                w: dw,
                b: db,
                gamma: dgamma,
                beta: dbeta,
            });
            dpool = dx;
        }
        conv_grads.reverse();
        grad.conv = conv_grads;
        for (l, c) in caches.iter().enumerate() {
            let m = (n * self.layers[l].plane()) as f64;
            let unbias = if m > 1.0 { m / (m - 1.0) } else { 1.0 };
            bn_stats.push((
                c.bn.mean.clone(),
                c.bn.var.iter().map(|v| v * unbias).collect::<Vec<f64>>(),
            ));
        }

        // ---- regularization gradient ----
        if reg.l1 != 0.0 || reg.l2 != 0.0 {
            let ws = self.params.weights();
            for (gw, w) in grad.weights_mut().into_iter().zip(ws) {
                for (gv, &v) in gw.iter_mut().zip(w) {
                    let sign = if v > 0.0 {
                        1.0
                    } else if v < 0.0 {
                        -1.0
                    } else {
                        0.0
                    };
                    *gv += reg.l1 * sign + 2.0 * reg.l2 * v;
                }
            }
        }

        BatchOutcome {
            loss: data_loss + penalty,
            data_loss,
            grad,
            bn_stats,
            correct,
        }
    }

    fn update_running(&mut self, stats: &[(Vec<f64>, Vec<f64>)]) {
        for (r, (mean, var)) in self.running.iter_mut().zip(stats) {
            for (rm, &m) in r.mean.iter_mut().zip(mean) {
                *rm = (1.0 - BN_MOMENTUM) * *rm + BN_MOMENTUM * m;
            }
            for (rv, &v) in r.var.iter_mut().zip(var) {
                *rv = (1.0 - BN_MOMENTUM) * *rv + BN_MOMENTUM * v;
            }
        }
    }
}

struct LayerCache {
    input: Vec<f64>,
    bn: BnTrain,
    arg: Vec<usize>,
}

struct BatchOutcome {
    loss: f64,
    data_loss: f64,
    grad: Params,
    /// Per conv layer: batch mean and unbiased batch variance.
    bn_stats: Vec<(Vec<f64>, Vec<f64>)>,
    correct: usize,
}

fn argmax(row: &[f64]) -> usize {
    let mut best = 0;
    for (j, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = j;
        }
    }
    best
}

// ---------------------------------------------------------------------------------------------
// Kernels
// ---------------------------------------------------------------------------------------------

fn rm(s: &[f64], rows: usize, cols: usize) -> MatRef<'_, f64> {
    MatRef::from_row_major_slice(s, rows, cols)
}

/// `dst (rows × cols, row-major) (=|+=) lhs · rhs`.
fn gemm(
    dst: &mut [f64],
    rows: usize,
    cols: usize,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    accum: Accum,
) {
    matmul(
        MatMut::from_row_major_slice_mut(dst, rows, cols),
        accum,
        lhs,
        rhs,
        1.0,
        Par::Seq,
    );
}

/// im2col of one `cin × s × s` image for a 3×3 kernel with padding 1: `col` is
/// `(cin·9) × (s·s)` row-major, row `ci·9 + ky·3 + kx`.
fn im2col(x: &[f64], cin: usize, s: usize, col: &mut [f64]) {
    let p = s * s;
    for ci in 0..cin {
        let xc = &x[ci * p..(ci + 1) * p];
        for ky in 0..3 {
            for kx in 0..3 {
                let row = &mut col[(ci * 9 + ky * 3 + kx) * p..(ci * 9 + ky * 3 + kx + 1) * p];
                for r in 0..s {
                    let dst = &mut row[r * s..(r + 1) * s];
                    let rr = r + ky;
                    if rr < 1 || rr > s {
                        dst.fill(0.0);
                        continue;
                    }
                    let src = &xc[(rr - 1) * s..rr * s];
                    for c in 0..s {
                        let cc = c + kx;
                        dst[c] = if cc >= 1 && cc <= s { src[cc - 1] } else { 0.0 };
                    }
                }
            }
        }
    }
}

/// Adjoint of [`im2col`]: `dx = col2im(dcol)` (overwrites `dx`).
fn col2im(col: &[f64], cin: usize, s: usize, dx: &mut [f64]) {
    let p = s * s;
    dx.fill(0.0);
    for ci in 0..cin {
        let xc = &mut dx[ci * p..(ci + 1) * p];
        for ky in 0..3 {
            for kx in 0..3 {
                let row = &col[(ci * 9 + ky * 3 + kx) * p..(ci * 9 + ky * 3 + kx + 1) * p];
                for r in 0..s {
                    let rr = r + ky;
                    if rr < 1 || rr > s {
                        continue;
                    }
                    let src = &row[r * s..(r + 1) * s];
                    let dst = &mut xc[(rr - 1) * s..rr * s];
                    for c in 0..s {
                        let cc = c + kx;
                        if cc >= 1 && cc <= s {
                            dst[cc - 1] += src[c];
                        }
                    }
                }
            }
        }
    }
}

fn conv_forward_image(
    w: &[f64],
    b: &[f64],
    g: &LayerGeom,
    x: &[f64],
    col: &mut [f64],
    z: &mut [f64],
) {
    let (k, p) = (g.k(), g.plane());
    im2col(x, g.cin, g.side, col);
    gemm(
        z,
        g.cout,
        p,
        rm(w, g.cout, k),
        rm(col, k, p),
        Accum::Replace,
    );
    for (co, zc) in z.chunks_mut(p).enumerate() {
        for v in zc {
            *v += b[co];
        }
    }
}

fn conv_forward_batch(w: &[f64], b: &[f64], g: &LayerGeom, x: &[f64], n: usize) -> Vec<f64> {
    let mut z = vec![0.0; n * g.out_len()];
    z.par_chunks_mut(g.out_len())
        .zip(x.par_chunks(g.in_len()))
        .for_each_init(
            || vec![0.0; g.k() * g.plane()],
            |col, (zi, xi)| conv_forward_image(w, b, g, xi, col, zi),
        );
    z
}

/// Weight / bias gradients of a conv layer, and the input gradient if `need_dx`.
fn conv_backward_batch(
    w: &[f64],
    g: &LayerGeom,
    input: &[f64],
    dz: &[f64],
    n: usize,
    need_dx: bool,
) -> (Vec<f64>, Vec<f64>, Option<Vec<f64>>) {
    let (k, p, cout) = (g.k(), g.plane(), g.cout);
    let (in_len, out_len) = (g.in_len(), g.out_len());
    let chunk = n.div_ceil(REDUCE_CHUNKS).max(1);
    let nchunks = n.div_ceil(chunk);
    let mut dx = if need_dx {
        Some(vec![0.0; n * in_len])
    } else {
        None
    };
    let work = |ci: usize, mut dxc: Option<&mut [f64]>| -> (Vec<f64>, Vec<f64>) {
        let mut dw = vec![0.0; cout * k];
        let mut db = vec![0.0; cout];
        let mut col = vec![0.0; k * p];
        let mut dcol = if dxc.is_some() {
            vec![0.0; k * p]
        } else {
            Vec::new()
        };
        let (i0, i1) = (ci * chunk, ((ci + 1) * chunk).min(n));
        for i in i0..i1 {
            let xi = &input[i * in_len..(i + 1) * in_len];
            let dzi = &dz[i * out_len..(i + 1) * out_len];
            im2col(xi, g.cin, g.side, &mut col);
            gemm(
                &mut dw,
                cout,
                k,
                rm(dzi, cout, p),
                rm(&col, k, p).transpose(),
                Accum::Add,
            );
            for (co, dzc) in dzi.chunks(p).enumerate() {
                db[co] += dzc.iter().sum::<f64>();
            }
            if let Some(d) = dxc.as_deref_mut() {
                gemm(
                    &mut dcol,
                    k,
                    p,
                    rm(w, cout, k).transpose(),
                    rm(dzi, cout, p),
                    Accum::Replace,
                );
                col2im(
                    &dcol,
                    g.cin,
                    g.side,
                    &mut d[(i - i0) * in_len..(i - i0 + 1) * in_len],
                );
            }
        }
        (dw, db)
    };
    let parts: Vec<(Vec<f64>, Vec<f64>)> = match dx.as_mut() {
        Some(d) => d
            .par_chunks_mut(chunk * in_len)
            .enumerate()
            .map(|(ci, dxc)| work(ci, Some(dxc)))
            .collect(),
        None => (0..nchunks)
            .into_par_iter()
            .map(|ci| work(ci, None))
            .collect(),
    };
    let mut dw = vec![0.0; cout * k];
    let mut db = vec![0.0; cout];
    for (pw, pb) in parts {
        for (a, b) in dw.iter_mut().zip(&pw) {
            *a += b;
        }
        for (a, b) in db.iter_mut().zip(&pb) {
            *a += b;
        }
    }
    (dw, db, dx)
}

struct BnTrain {
    xhat: Vec<f64>,
    y: Vec<f64>,
    mean: Vec<f64>,
    /// Biased batch variance.
    var: Vec<f64>,
    inv_std: Vec<f64>,
}

/// Batch norm with batch statistics over `n × plane` values per channel; `z` is
/// `n × ch × plane`.
fn bn_train_forward(
    z: &[f64],
    n: usize,
    ch: usize,
    plane: usize,
    gamma: &[f64],
    beta: &[f64],
) -> BnTrain {
    let m = (n * plane) as f64;
    let mut mean = vec![0.0; ch];
    let mut var = vec![0.0; ch];
    for i in 0..n {
        for c in 0..ch {
            mean[c] += z[(i * ch + c) * plane..(i * ch + c + 1) * plane]
                .iter()
                .sum::<f64>();
        }
    }
    for v in &mut mean {
        *v /= m;
    }
    for i in 0..n {
        for c in 0..ch {
            var[c] += z[(i * ch + c) * plane..(i * ch + c + 1) * plane]
                .iter()
                .map(|&v| (v - mean[c]) * (v - mean[c]))
                .sum::<f64>();
        }
    }
    for v in &mut var {
        *v /= m;
    }
    let inv_std: Vec<f64> = var.iter().map(|v| 1.0 / (v + BN_EPS).sqrt()).collect();
    let mut xhat = vec![0.0; z.len()];
    let mut y = vec![0.0; z.len()];
    for i in 0..n {
        for c in 0..ch {
            let r = (i * ch + c) * plane..(i * ch + c + 1) * plane;
            for ((xh, yy), &v) in xhat[r.clone()].iter_mut().zip(&mut y[r.clone()]).zip(&z[r]) {
                *xh = (v - mean[c]) * inv_std[c];
                *yy = gamma[c] * *xh + beta[c];
            }
        }
    }
    BnTrain {
        xhat,
        y,
        mean,
        var,
        inv_std,
    }
}

/// Returns (dz, dγ, dβ) from dy.
fn bn_train_backward(
    dy: &[f64],
    bn: &BnTrain,
    n: usize,
    ch: usize,
    plane: usize,
    gamma: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let m = (n * plane) as f64;
    let mut sum_dy = vec![0.0; ch];
    let mut sum_dyx = vec![0.0; ch];
    for i in 0..n {
        for c in 0..ch {
            let r = (i * ch + c) * plane..(i * ch + c + 1) * plane;
            for (&d, &x) in dy[r.clone()].iter().zip(&bn.xhat[r]) {
                sum_dy[c] += d;
                sum_dyx[c] += d * x;
            }
        }
    }
    let mut dz = vec![0.0; dy.len()];
    for i in 0..n {
        for c in 0..ch {
            let r = (i * ch + c) * plane..(i * ch + c + 1) * plane;
            let s = gamma[c] * bn.inv_std[c] / m;
            for ((o, &d), &x) in dz[r.clone()]
                .iter_mut()
                .zip(&dy[r.clone()])
                .zip(&bn.xhat[r])
            {
                *o = s * (m * d - sum_dy[c] - x * sum_dyx[c]);
            }
        }
    }
    (dz, sum_dyx, sum_dy)
}

fn bn_inference_inplace(
    z: &mut [f64],
    n: usize,
    ch: usize,
    plane: usize,
    gamma: &[f64],
    beta: &[f64],
    mean: &[f64],
    var: &[f64],
) {
    for i in 0..n {
        for c in 0..ch {
            let s = gamma[c] / (var[c] + BN_EPS).sqrt();
            let t = beta[c] - s * mean[c];
            for v in &mut z[(i * ch + c) * plane..(i * ch + c + 1) * plane] {
                *v = s * *v + t;
            }
        }
    }
}

/// 2×2 / stride-2 max pooling of `planes` planes `s × s`; `arg` gets the index (into `a`) of
/// each maximum (first one on ties).
fn maxpool_forward(a: &[f64], planes: usize, s: usize, out: &mut [f64], arg: &mut [usize]) {
    let h = s / 2;
    for pl in 0..planes {
        let base = pl * s * s;
        for r in 0..h {
            for c in 0..h {
                let mut best = base + 2 * r * s + 2 * c;
                for idx in [best + 1, best + s, best + s + 1] {
                    if a[idx] > a[best] {
                        best = idx;
                    }
                }
                let o = pl * h * h + r * h + c;
                out[o] = a[best];
                arg[o] = best;
            }
        }
    }
}

/// `out (n × nout) = x (n × nin) · Wᵀ + b`.
fn linear_forward(x: &[f64], n: usize, nin: usize, p: &LinParams, nout: usize, out: &mut [f64]) {
    gemm(
        out,
        n,
        nout,
        rm(x, n, nin),
        rm(&p.w, nout, nin).transpose(),
        Accum::Replace,
    );
    for row in out.chunks_mut(nout) {
        for (v, b) in row.iter_mut().zip(&p.b) {
            *v += b;
        }
    }
}

/// Gradients of a linear layer given `dout (n × nout)` and its input `x (n × nin)`.
fn linear_backward(
    dout: &[f64],
    x: &[f64],
    n: usize,
    nin: usize,
    nout: usize,
    p: &LinParams,
    grad: &mut LinParams,
    dx: Option<&mut [f64]>,
) {
    gemm(
        &mut grad.w,
        nout,
        nin,
        rm(dout, n, nout).transpose(),
        rm(x, n, nin),
        Accum::Replace,
    );
    grad.b.fill(0.0);
    for row in dout.chunks(nout) {
        for (g, d) in grad.b.iter_mut().zip(row) {
            *g += d;
        }
    }
    if let Some(dx) = dx {
        gemm(
            dx,
            n,
            nin,
            rm(dout, n, nout),
            rm(&p.w, nout, nin),
            Accum::Replace,
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Public kernels (the same code paths the network uses; exposed for testing and reuse)
// ---------------------------------------------------------------------------------------------

fn check_len(what: &'static str, v: &[f64], expected: usize, desc: String) -> Result<()> {
    if v.len() != expected {
        return Err(CnnError::Shape {
            what,
            got: v.len().to_string(),
            expected: desc,
        });
    }
    Ok(())
}

fn checked_size(dims: &[usize]) -> Result<usize> {
    dims.iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| invalid("size", "overflows usize"))
}

/// 3×3 convolution (cross-correlation, padding 1, stride 1, with bias) of one image
/// `in_channels × side × side`; `weight` is `out_channels × in_channels × 3 × 3`, `bias` has
/// `out_channels` values. Returns `out_channels × side × side`. Uses the network's
/// im2col + GEMM path.
///
/// # Errors
/// [`CnnError::Shape`] for inconsistent lengths, [`CnnError::InvalidArgument`] for zero sizes.
pub fn conv3x3(
    input: &[f64],
    in_channels: usize,
    side: usize,
    weight: &[f64],
    bias: &[f64],
    out_channels: usize,
) -> Result<Vec<f64>> {
    if in_channels == 0 || side == 0 || out_channels == 0 {
        return Err(invalid("conv3x3", "sizes must be positive"));
    }
    let in_len = checked_size(&[in_channels, side, side])?;
    let out_len = checked_size(&[out_channels, side, side])?;
    checked_size(&[in_channels, 9, side, side])?;
    check_len(
        "conv input",
        input,
        in_len,
        format!("{in_channels} × {side} × {side}"),
    )?;
    check_len(
        "conv weight",
        weight,
        checked_size(&[out_channels, in_channels, 9])?,
        format!("{out_channels} × {in_channels} × 3 × 3"),
    )?;
    check_len("conv bias", bias, out_channels, out_channels.to_string())?;
    let g = LayerGeom {
        cin: in_channels,
        cout: out_channels,
        side,
    };
    let mut col = vec![0.0; g.k() * g.plane()];
    let mut z = vec![0.0; out_len];
    conv_forward_image(weight, bias, &g, input, &mut col, &mut z);
    Ok(z)
}

/// 2×2 / stride-2 max pooling of `channels × side × side` (side even) → `channels × side/2 ×
/// side/2`.
///
/// # Errors
/// [`CnnError::Shape`] for a wrong length, [`CnnError::InvalidArgument`] for an odd side.
pub fn max_pool2x2(input: &[f64], channels: usize, side: usize) -> Result<Vec<f64>> {
    if side == 0 || !side.is_multiple_of(2) {
        return Err(invalid(
            "side",
            format!("must be even and positive, got {side}"),
        ));
    }
    let len = checked_size(&[channels, side, side])?;
    check_len(
        "pool input",
        input,
        len,
        format!("{channels} × {side} × {side}"),
    )?;
    let h = side / 2;
    let mut out = vec![0.0; channels * h * h];
    let mut arg = vec![0usize; channels * h * h];
    maxpool_forward(input, channels, side, &mut out, &mut arg);
    Ok(out)
}

/// Training-mode batch normalisation of `x` (`n × channels × plane`) with batch statistics
/// (biased variance, eps [`BN_EPS`]).
///
/// # Errors
/// [`CnnError::Shape`] for inconsistent lengths, [`CnnError::InvalidArgument`] for an empty
/// batch.
pub fn batch_norm_train(
    x: &[f64],
    n: usize,
    channels: usize,
    plane: usize,
    gamma: &[f64],
    beta: &[f64],
) -> Result<BatchNormOutput> {
    if n == 0 || plane == 0 {
        return Err(invalid("batch_norm", "empty batch"));
    }
    let len = checked_size(&[n, channels, plane])?;
    check_len("bn input", x, len, format!("{n} × {channels} × {plane}"))?;
    check_len("bn gamma", gamma, channels, channels.to_string())?;
    check_len("bn beta", beta, channels, channels.to_string())?;
    let bn = bn_train_forward(x, n, channels, plane, gamma, beta);
    Ok(BatchNormOutput {
        y: bn.y,
        mean: bn.mean,
        var: bn.var,
    })
}

/// Inference-mode batch normalisation of `x` (`n × channels × plane`) with given running
/// statistics: `γ (x − mean) / sqrt(var + eps) + β`.
///
/// # Errors
/// [`CnnError::Shape`] for inconsistent lengths, [`CnnError::InvalidArgument`] for a negative
/// variance.
pub fn batch_norm_inference(
    x: &[f64],
    n: usize,
    channels: usize,
    plane: usize,
    gamma: &[f64],
    beta: &[f64],
    running_mean: &[f64],
    running_var: &[f64],
) -> Result<Vec<f64>> {
    let len = checked_size(&[n, channels, plane])?;
    check_len("bn input", x, len, format!("{n} × {channels} × {plane}"))?;
    for (what, v) in [
        ("bn gamma", gamma),
        ("bn beta", beta),
        ("bn running mean", running_mean),
        ("bn running var", running_var),
    ] {
        check_len(what, v, channels, channels.to_string())?;
    }
    if running_var.iter().any(|&v| v < 0.0) {
        return Err(invalid("running_var", "negative variance"));
    }
    let mut y = x.to_vec();
    bn_inference_inplace(
        &mut y,
        n,
        channels,
        plane,
        gamma,
        beta,
        running_mean,
        running_var,
    );
    Ok(y)
}

/// Source pixel of output pixel `(r, c)` under symmetry `t` (see [`dihedral`]).
fn dihedral_src(t: usize, s: usize, r: usize, c: usize) -> (usize, usize) {
    let (mut r, mut c) = (r, c);
    for _ in 0..t % 4 {
        (r, c) = (c, s - 1 - r);
    }
    if t >= 4 {
        c = s - 1 - c;
    }
    (r, c)
}

fn dihedral_into(image: &[f64], channels: usize, s: usize, t: usize, out: &mut Vec<f64>) {
    let p = s * s;
    for ch in 0..channels {
        let src = &image[ch * p..(ch + 1) * p];
        for r in 0..s {
            for c in 0..s {
                let (sr, sc) = dihedral_src(t, s, r, c);
                out.push(src[sr * s + sc]);
            }
        }
    }
}

/// Symmetry `t ∈ 0..8` of the square applied to every channel of one `channels × side ×
/// side` image: `t = 4f + q` means "mirror left–right if `f = 1`, then rotate by `q` quarter
/// turns counter-clockwise" (`t = 0` is the identity, `t = 1` is `out[r][c] = in[c][side−1−r]`).
///
/// # Errors
/// [`CnnError::InvalidArgument`] for `t ≥ 8`, [`CnnError::Shape`] for a wrong length.
pub fn dihedral(image: &[f64], channels: usize, side: usize, t: usize) -> Result<Vec<f64>> {
    if t >= 8 {
        return Err(invalid("dihedral transform", format!("{t} is not in 0..8")));
    }
    let len = checked_size(&[channels, side, side])?;
    check_len("image", image, len, format!("{channels} × {side} × {side}"))?;
    let mut out = Vec::with_capacity(len);
    dihedral_into(image, channels, side, t, &mut out);
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Training
// ---------------------------------------------------------------------------------------------

fn check_options(opts: &TrainOptions) -> Result<()> {
    if opts.batch_size == 0 {
        return Err(invalid("batch_size", "must be at least 1"));
    }
    if !(opts.learning_rate.is_finite() && opts.learning_rate > 0.0) {
        return Err(invalid(
            "learning_rate",
            format!("must be finite and > 0, got {}", opts.learning_rate),
        ));
    }
    for (what, v) in [
        ("l1", opts.l1),
        ("l2", opts.l2),
        ("weight_decay", opts.weight_decay),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(what, format!("must be finite and ≥ 0, got {v}")));
        }
    }
    Ok(())
}

/// Trains `cnn` on `labels.len()` images (layout as in [`Cnn::predict`]) with Adam, l1/l2
/// regularization and decoupled weight decay. Each epoch shuffles the data, runs mini-batches
/// in training mode (updating the batch-norm running statistics) and then calls
/// `progress(epoch, &history)` with the 0-based epoch index.
///
/// # Errors
/// Invalid options, empty data, wrong buffer length, labels out of range, non-finite pixels;
/// [`CnnError::NonFinite`] if the loss diverges (the network is then left at its last finite
/// state).
pub fn train(
    cnn: &mut Cnn,
    images: &[f64],
    labels: &[usize],
    opts: &TrainOptions,
    progress: &mut dyn FnMut(usize, &TrainHistory),
) -> Result<TrainHistory> {
    check_options(opts)?;
    cnn.check_batch(images, labels)?;
    let n = labels.len();
    let per = cnn.image_len();
    let (c, s) = (cnn.cfg.in_channels, cnn.cfg.side);
    let is_weight: Vec<bool> = cnn
        .parameter_layout()
        .iter()
        .flat_map(|info| {
            let len: usize = info.shape.iter().product();
            std::iter::repeat_n(info.is_weight, len)
        })
        .collect();
    let reg = Regularization {
        l1: opts.l1,
        l2: opts.l2,
    };
    let np = cnn.num_parameters();
    let mut params = cnn.flat_parameters();
    let mut m1 = vec![0.0; np];
    let mut m2 = vec![0.0; np];
    let mut step: i32 = 0;
    let mut rng = SmallRng::seed_from_u64(opts.seed);
    let mut order: Vec<usize> = (0..n).collect();
    let mut history = TrainHistory::default();
    let lr = opts.learning_rate;
    let decay = 1.0 - lr * opts.weight_decay;
    for epoch in 0..opts.epochs {
        order.shuffle(&mut rng);
        let (mut sum_loss, mut sum_data, mut correct) = (0.0, 0.0, 0usize);
        let mut bx: Vec<f64> = Vec::with_capacity(opts.batch_size.min(n) * per);
        let mut by: Vec<usize> = Vec::with_capacity(opts.batch_size.min(n));
        for (bi, batch) in order.chunks(opts.batch_size).enumerate() {
            bx.clear();
            by.clear();
            for &i in batch {
                let img = &images[i * per..(i + 1) * per];
                match opts.augment {
                    Augment::None => bx.extend_from_slice(img),
                    Augment::Dihedral => {
                        let t = rng.random_range(0..8usize);
                        dihedral_into(img, c, s, t, &mut bx);
                    }
                }
                by.push(labels[i]);
            }
            let seed: u64 = rng.random();
            let out = cnn.forward_backward(&bx, &by, seed, &reg);
            let grad = out.grad.flatten();
            if !out.loss.is_finite() || grad.iter().any(|g| !g.is_finite()) {
                return Err(CnnError::NonFinite {
                    what: "training loss / gradient",
                    at: format!("epoch {epoch}, batch {bi}"),
                });
            }
            cnn.update_running(&out.bn_stats);
            step = step.saturating_add(1);
            let bc1 = 1.0 - ADAM_BETA1.powi(step);
            let bc2 = 1.0 - ADAM_BETA2.powi(step);
            for j in 0..np {
                if is_weight[j] {
                    params[j] *= decay;
                }
                let g = grad[j];
                m1[j] = ADAM_BETA1 * m1[j] + (1.0 - ADAM_BETA1) * g;
                m2[j] = ADAM_BETA2 * m2[j] + (1.0 - ADAM_BETA2) * g * g;
                params[j] -= lr * (m1[j] / bc1) / ((m2[j] / bc2).sqrt() + ADAM_EPS);
            }
            let mut off = 0;
            for sl in cnn.params.slices_mut() {
                let len = sl.len();
                sl.copy_from_slice(&params[off..off + len]);
                off += len;
            }
            let b = batch.len() as f64;
            sum_loss += out.loss * b;
            sum_data += out.data_loss * b;
            correct += out.correct;
        }
        history.epoch_loss.push(sum_loss / n as f64);
        history.epoch_data_loss.push(sum_data / n as f64);
        history.epoch_accuracy.push(correct as f64 / n as f64);
        progress(epoch, &history);
    }
    Ok(history)
}
