//! The GWCNN pipeline of §5.2.2–5.4: shapes → (D, μ, features) → images on the common domain
//! through the metric alignment layer (optionally with a Siamese-learned D0) → CNN classifier;
//! evaluation by accuracy and retrieval mAP; saving and loading a trained model.
//!
//! Standardization. The thesis normalizes the point features to zero mean and unit variance on
//! the training set (§5.2.2). Because a converged map satisfies Γμ = 1, the image of an affine
//! function of the features is the same affine function of the image,
//! Γ\[μ\](a f + b) = a Γ\[μ\]f + b. [`train_gwcnn`] standardizes the point features with the
//! training statistics before mapping them (the thesis's order); [`predict`] and
//! the reproductions' split loops map the *raw* features and standardize the images with the
//! same statistics, which agrees with it to the Sinkhorn tolerance and lets one set of mapped
//! images serve every train/test split.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::Mat;
use noniso_gw::{
    Feature, FeatureOptions, LayerInput, LayerOptions, MetricAlignmentLayer, SampledShape,
    SamplingOptions, SiameseOptions, hinge_loss, sample_shape, shape_features_with,
    train_siamese_with_progress,
};
use noniso_mesh::MeshOptions;
use noniso_mesh::io::npy::{read_npz, write_npz};
use noniso_mesh::io::read_mesh_with;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::cnn::{Augment, Cnn, CnnConfig, TrainHistory, TrainOptions, train};
use crate::error::{CnnError, Result};
use crate::geometry_image::{GeometryImageOptions, mesh_feature_image};
use crate::metrics::{accuracy, mean_average_precision};

/// Distances between the sampled points (Table 5.3 compares both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DistanceKind {
    /// Dijkstra on the 5-NN graph (§5.2.2).
    Geodesic,
    /// Straight-line distances in R³ (the "Euclidean" rows of Table 5.3).
    Euclidean,
}

/// Preprocessing of one shape (§5.2.2).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct PrepOptions {
    /// Even sampling (n = 1000 points by default).
    pub sampling: SamplingOptions,
    /// Point features (GC, CF, WKS by default).
    pub features: FeatureOptions,
    /// Distance kind (geodesic by default).
    pub distance: DistanceKind,
    /// Repair bow-tie vertices / duplicate faces on load instead of rejecting the mesh.
    pub repair: bool,
}

impl Default for PrepOptions {
    fn default() -> Self {
        Self {
            sampling: SamplingOptions::default(),
            features: FeatureOptions::default(),
            distance: DistanceKind::Geodesic,
            repair: false,
        }
    }
}

/// A shape ready for the layer: max-normalized distances, measure and raw point features.
#[derive(Debug, Clone)]
pub struct PreparedShape {
    /// Name (as in the labels file).
    pub name: String,
    /// D (n × n), max-normalized.
    pub d: Mat<f64>,
    /// μ, total mass 1.
    pub mu: Vec<f64>,
    /// Raw (unstandardized) point features (n × k).
    pub features: Mat<f64>,
    /// Sample positions (for visualizing maps).
    pub positions: Vec<[f64; 3]>,
    /// The samples on the mesh (points, measure, `d_scale`); its `d` is left empty (0 × 0):
    /// the distances live in [`PreparedShape::d`] only, so they are stored once.
    pub sampled: SampledShape,
    /// How `d` was computed.
    pub distance: DistanceKind,
}

impl PreparedShape {
    /// The layer's view of the shape.
    pub fn input(&self) -> LayerInput<'_> {
        LayerInput {
            d: self.d.as_ref(),
            mu: &self.mu,
            features: self.features.as_ref(),
        }
    }
}

/// Loads and prepares one mesh.
///
/// # Errors
/// Mesh reading / validation errors (naming the file), sampling and feature errors.
pub fn prepare_shape(path: &Path, name: &str, o: &PrepOptions) -> Result<PreparedShape> {
    let mopts = if o.repair {
        MeshOptions::repairing()
    } else {
        MeshOptions::default()
    };
    let (mesh, _) = read_mesh_with(path, &mopts)?;
    let mut sampled = sample_shape(&mesh, &o.sampling)?;
    let features = shape_features_with(&mesh, &sampled, &o.features)?;
    let geodesic = std::mem::replace(&mut sampled.d, Mat::new());
    let d = match o.distance {
        DistanceKind::Geodesic => geodesic,
        DistanceKind::Euclidean => noniso_gw::euclidean_distances(&sampled.positions).0,
    };
    Ok(PreparedShape {
        name: name.to_string(),
        d,
        mu: sampled.mu.clone(),
        features,
        positions: sampled.positions.clone(),
        sampled,
        distance: o.distance,
    })
}

/// Prepares several meshes in parallel; `progress(done, total)` is called as shapes finish
/// (from worker threads).
///
/// # Errors
/// The first error of [`prepare_shape`], prefixed by nothing: mesh errors name the file.
pub fn prepare_shapes(
    items: &[(std::path::PathBuf, String)],
    o: &PrepOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<PreparedShape>> {
    let done = AtomicUsize::new(0);
    items
        .par_iter()
        .map(|(p, name)| {
            let r = prepare_shape(p, name, o);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, items.len());
            r
        })
        .collect()
}

/// Per-feature mean and standard deviation of the point features of the training shapes
/// (§5.2.2), applied to images (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (1 where a feature is constant).
    pub std: Vec<f64>,
}

impl Standardizer {
    /// Statistics over all points of `shapes` (each point counts once).
    ///
    /// # Errors
    /// [`CnnError::InvalidArgument`] for no shapes or differing feature counts.
    pub fn fit(shapes: &[&PreparedShape]) -> Result<Self> {
        let rows: Vec<(&str, &Mat<f64>)> = shapes
            .iter()
            .map(|s| (s.name.as_str(), &s.features))
            .collect();
        Self::fit_rows(&rows)
    }

    /// Statistics over all rows of named matrices (points × features, or pixels × channels of
    /// images), each row counting once.
    ///
    /// # Errors
    /// [`CnnError::InvalidArgument`] for no matrices or differing column counts.
    pub fn fit_rows(mats: &[(&str, &Mat<f64>)]) -> Result<Self> {
        let k = mats
            .first()
            .map(|(_, m)| m.ncols())
            .ok_or_else(|| CnnError::InvalidArgument {
                what: "standardizer",
                reason: "no training shapes".into(),
            })?;
        let (mut sum, mut sq, mut cnt) = (vec![0.0; k], vec![0.0; k], 0.0);
        for (name, m) in mats {
            if m.ncols() != k {
                return Err(CnnError::InvalidArgument {
                    what: "standardizer",
                    reason: format!("shape {name} has {} features, expected {k}", m.ncols()),
                });
            }
            for c in 0..k {
                for i in 0..m.nrows() {
                    sum[c] += m[(i, c)];
                }
            }
            cnt += m.nrows() as f64;
        }
        let mean: Vec<f64> = sum.iter().map(|x| x / cnt).collect();
        for (_, m) in mats {
            for c in 0..k {
                for i in 0..m.nrows() {
                    sq[c] += (m[(i, c)] - mean[c]).powi(2);
                }
            }
        }
        let std = sq
            .iter()
            .map(|v| {
                let s = (v / cnt).sqrt();
                if s > 0.0 && s.is_finite() { s } else { 1.0 }
            })
            .collect();
        Ok(Self { mean, std })
    }
    /// (x − mean)/std per column, in place (point features or images alike).
    pub fn apply(&self, m: &mut Mat<f64>) {
        for c in 0..m.ncols().min(self.mean.len()) {
            for i in 0..m.nrows() {
                m[(i, c)] = (m[(i, c)] - self.mean[c]) / self.std[c];
            }
        }
    }
}

/// Which common domain (Table 5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GridKind {
    /// The distorted grid of §5.3 (α_x = 1.1, α_y = 1.2).
    Distorted,
    /// The undistorted grid (α_x = α_y = 1); its symmetries are handled by training the CNN
    /// on all 8 dihedral transforms of each image ("augmented grid", Table 5.2).
    Augmented,
}

/// The image representation a model classifies (thesis Table 5.1 compares the two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Representation {
    /// GW images: the shape's samples mapped onto the grid by the metric alignment layer
    /// (§5.2).
    #[default]
    #[serde(rename = "gw")]
    Gw,
    /// Geometry images ([`crate::geometry_image`], the GI baseline of Table 5.1): per-vertex
    /// features of a genus-0 mesh binned on an oriented spherical parametrization. No
    /// sampling, no D0, no metric learning.
    #[serde(rename = "gi")]
    GeometryImage,
}

impl Representation {
    /// The name used by the CLI, its JSON and the model file: `gw` or `gi`.
    pub fn name(self) -> &'static str {
        match self {
            Representation::Gw => "gw",
            Representation::GeometryImage => "gi",
        }
    }
}

/// A shape's raw (unstandardized) geometry image and the quality of its spherical map.
#[derive(Debug, Clone)]
pub struct GeometryImageShape {
    /// Name (as in the labels file).
    pub name: String,
    /// The image, `side² × k` (pixel `row·side + col`), raw features.
    pub image: Mat<f64>,
    /// Fraction of the mesh's faces inverted on the sphere.
    pub flipped_fraction: f64,
    /// Mean |ln area ratio| of the spherical map ([`crate::geometry_image::SphericalMap::area_distortion`]).
    pub area_distortion: f64,
}

/// Geometry images of several meshes in parallel (per-vertex `features`, image side
/// `gi.side`); `progress(done, total)` is called as shapes finish (from worker threads).
///
/// # Errors
/// Mesh read / validation errors (they name the file); [`CnnError::InFile`] naming the mesh
/// for feature errors and for meshes that are not genus 0 (a geometry image needs a
/// sphere-like surface).
pub fn prepare_geometry_images(
    items: &[(std::path::PathBuf, String)],
    features: &FeatureOptions,
    gi: &GeometryImageOptions,
    repair: bool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<GeometryImageShape>> {
    let mopts = if repair {
        MeshOptions::repairing()
    } else {
        MeshOptions::default()
    };
    let done = AtomicUsize::new(0);
    items
        .par_iter()
        .map(|(path, name)| {
            let in_file = |e: CnnError| CnnError::InFile {
                path: path.clone(),
                source: Box::new(e),
            };
            let (mesh, _) = read_mesh_with(path, &mopts)?;
            let (image, map) = mesh_feature_image(&mesh, features, gi).map_err(in_file)?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, items.len());
            Ok(GeometryImageShape {
                name: name.clone(),
                image,
                flipped_fraction: map.flipped_faces as f64 / mesh.n_faces().max(1) as f64,
                area_distortion: map.area_distortion,
            })
        })
        .collect()
}

/// Layer options for a grid kind and side, with the §5.2.2 GW schedule.
pub fn layer_options(kind: GridKind, side: usize) -> LayerOptions {
    let mut o = LayerOptions::default();
    o.grid.side = side;
    if kind == GridKind::Augmented {
        o.grid.alpha_x = 1.0;
        o.grid.alpha_y = 1.0;
    }
    o
}

/// Images of the shapes' features (raw unless standardized beforehand) with the layer's D0:
/// a fresh initial map (50 GW iterations) followed by one warm pass (5 iterations), as in
/// `siamese_loss`. Parallel over shapes; `progress(done, total)`.
///
/// # Errors
/// Layer errors.
pub fn map_images(
    layer: &MetricAlignmentLayer,
    shapes: &[&PreparedShape],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Mat<f64>>> {
    let inputs: Vec<LayerInput<'_>> = shapes.iter().map(|s| s.input()).collect();
    map_inputs(layer, &inputs, progress)
}

/// [`map_images`] for layer inputs (e.g. standardized features over the shapes' own D, μ).
///
/// # Errors
/// Layer errors.
pub fn map_inputs(
    layer: &MetricAlignmentLayer,
    inputs: &[LayerInput<'_>],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Mat<f64>>> {
    let done = AtomicUsize::new(0);
    inputs
        .par_iter()
        .map(|x| {
            let st = layer.initial_state(x)?;
            let out = layer.forward(x, &st)?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, inputs.len());
            Ok(out.images)
        })
        .collect()
}

/// Packs images (n0 × k each, pixel `row·side + col`) into the CNN's
/// n × k × side × side buffer.
pub fn pack_images(images: &[&Mat<f64>]) -> Vec<f64> {
    let mut out = Vec::new();
    for m in images {
        for c in 0..m.ncols() {
            for p in 0..m.nrows() {
                out.push(m[(p, c)]);
            }
        }
    }
    out
}

/// Siamese metric learning settings (§5.3–5.4).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetricLearning {
    /// Epochs (§5.4: 100).
    pub epochs: usize,
    /// Margin m of (5.3); `None` = the mean image distance between training shapes of
    /// different classes under the initial D0 (§5.4: "approximately the average distance
    /// between pairs from different classes").
    pub margin: Option<f64>,
    /// Largest change of a D0 entry per step (see `SiameseOptions::learning_rate`).
    pub learning_rate: f64,
    /// Seed of the pair permutations.
    pub seed: u64,
}

impl Default for MetricLearning {
    fn default() -> Self {
        Self {
            epochs: 100,
            margin: None,
            learning_rate: 1e-3,
            seed: 0,
        }
    }
}

/// Everything that defines a GWCNN run.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct GwcnnOptions {
    /// Common domain.
    pub grid: GridKind,
    /// Grid side √n0 (§5.2.2: 32).
    pub side: usize,
    /// Siamese metric learning of D0 before the classifier (None: keep the grid metric).
    pub metric_learning: Option<MetricLearning>,
    /// CNN architecture (in_channels, side and num_classes are set from the data).
    pub cnn: CnnConfig,
    /// CNN training (§5.4: 200 epochs, l1 1e-4, l2 1e-5, weight decay 1e-5).
    pub train: TrainOptions,
}

impl Default for GwcnnOptions {
    fn default() -> Self {
        Self {
            grid: GridKind::Distorted,
            side: 32,
            metric_learning: Some(MetricLearning::default()),
            cnn: CnnConfig::default(),
            train: TrainOptions::default(),
        }
    }
}

/// Progress events of [`train_gwcnn`].
#[derive(Debug, Clone, Copy)]
pub enum Stage {
    /// Initial maps for the margin / metric learning: (done, total).
    Mapping(usize, usize),
    /// Siamese epoch finished: (epoch, epochs, mean loss).
    Siamese(usize, usize, f64),
    /// CNN epoch finished: (epoch, epochs, loss, training accuracy).
    Classifier(usize, usize, f64, f64),
}

/// A trained model: preprocessing settings, D0, feature statistics and the CNN.
#[derive(Debug, Clone)]
pub struct GwcnnModel {
    /// GW images or geometry images. For geometry images `points`, `distance` and `d0` are
    /// unused (`grid` only records whether the CNN was trained with the dihedral augmentation).
    pub representation: Representation,
    /// Class names (index = class).
    pub classes: Vec<String>,
    /// Feature names in column order ("gc", "cf", "wks").
    pub features: Vec<String>,
    /// Points sampled per shape.
    pub points: usize,
    /// Distance kind.
    pub distance: DistanceKind,
    /// Grid kind and side.
    pub grid: GridKind,
    /// Grid side.
    pub side: usize,
    /// The learned D0 (None: the grid metric of `grid`).
    pub d0: Option<Mat<f64>>,
    /// Training statistics of the point features.
    pub standardizer: Standardizer,
    /// The classifier.
    pub cnn: Cnn,
    /// Names of the training shapes.
    pub train_names: Vec<String>,
    /// Margin used by the metric learning (if any).
    pub margin: Option<f64>,
}

/// Report of [`train_gwcnn`].
#[derive(Debug, Clone, Default)]
pub struct TrainReport {
    /// Siamese mean loss per epoch (empty without metric learning).
    pub siamese_losses: Vec<f64>,
    /// Epoch whose D0 was kept.
    pub siamese_kept_epoch: Option<usize>,
    /// Margin used.
    pub margin: Option<f64>,
    /// CNN history.
    pub cnn: TrainHistory,
    /// Seconds in the metric learning.
    pub siamese_s: f64,
    /// Seconds mapping the training images.
    pub mapping_s: f64,
    /// Seconds training the CNN.
    pub cnn_s: f64,
}

/// The metric alignment layer of a model (its D0 if learned).
///
/// # Errors
/// If the stored D0 does not match the grid size.
pub fn model_layer(model: &GwcnnModel) -> Result<MetricAlignmentLayer> {
    let mut layer = MetricAlignmentLayer::new(layer_options(model.grid, model.side));
    if let Some(d0) = &model.d0 {
        layer.set_d0(d0.clone())?;
    }
    Ok(layer)
}

/// Mean image distance between shapes of different classes (the automatic margin).
fn mean_cross_class_distance(images: &[Mat<f64>], labels: &[usize]) -> f64 {
    let (mut s, mut c) = (0.0, 0usize);
    for i in 0..images.len() {
        for j in i + 1..images.len() {
            if labels[i] != labels[j] {
                let (l, _, _) = hinge_loss(images[i].as_ref(), images[j].as_ref(), true, 0.0);
                s += l;
                c += 1;
            }
        }
    }
    if c > 0 { s / c as f64 } else { 1.0 }
}

/// At least two shapes, one label per shape, every label a class index.
fn check_training_set(n_shapes: usize, labels: &[usize], n_classes: usize) -> Result<()> {
    if n_shapes != labels.len() || n_shapes < 2 {
        return Err(CnnError::InvalidArgument {
            what: "training set",
            reason: format!(
                "{n_shapes} shapes and {} labels (need >= 2 of each, equal counts)",
                labels.len()
            ),
        });
    }
    if let Some(&l) = labels.iter().find(|&&l| l >= n_classes) {
        return Err(CnnError::InvalidArgument {
            what: "labels",
            reason: format!("label {l} but only {n_classes} classes"),
        });
    }
    Ok(())
}

/// Trains GWCNN on prepared shapes (§5.3): standardize features on the training set, learn D0
/// with the Siamese hinge loss (if enabled), map the training shapes to images, train the CNN.
///
/// # Errors
/// [`CnnError::InvalidArgument`] for mismatched labels / fewer than two classes; layer and
/// CNN errors.
pub fn train_gwcnn(
    shapes: &[&PreparedShape],
    labels: &[usize],
    classes: &[String],
    feature_names: &[String],
    o: &GwcnnOptions,
    progress: &mut (dyn FnMut(Stage) + Send),
) -> Result<(GwcnnModel, TrainReport)> {
    check_training_set(shapes.len(), labels, classes.len())?;
    let standardizer = Standardizer::fit(shapes)?;
    // Standardized features over the shapes' own D and μ (no copy of the n × n distances).
    let std_features: Vec<Mat<f64>> = shapes
        .iter()
        .map(|s| {
            let mut f = s.features.clone();
            standardizer.apply(&mut f);
            f
        })
        .collect();
    let inputs: Vec<LayerInput<'_>> = shapes
        .iter()
        .zip(&std_features)
        .map(|(s, f)| LayerInput {
            d: s.d.as_ref(),
            mu: &s.mu,
            features: f.as_ref(),
        })
        .collect();
    let mut layer = MetricAlignmentLayer::new(layer_options(o.grid, o.side));
    let mut report = TrainReport::default();
    let mut margin = None;
    if let Some(ml) = &o.metric_learning {
        let t = std::time::Instant::now();
        let m = match ml.margin {
            Some(m) => m,
            None => {
                let prog = std::sync::Mutex::new(&mut *progress);
                let imgs = map_inputs(&layer, &inputs, &|d, n| {
                    if let Ok(mut p) = prog.lock() {
                        (*p)(Stage::Mapping(d, n));
                    }
                })?;
                mean_cross_class_distance(&imgs, labels)
            }
        };
        margin = Some(m);
        let mut so = SiameseOptions::default();
        so.margin = m;
        so.learning_rate = ml.learning_rate;
        so.epochs = ml.epochs;
        so.seed = ml.seed;
        let epochs = ml.epochs;
        let h = train_siamese_with_progress(&mut layer, &inputs, labels, &so, &mut |e, l| {
            progress(Stage::Siamese(e, epochs, l))
        })?;
        report.siamese_losses = h.epoch_losses;
        report.siamese_kept_epoch = Some(h.kept_epoch);
        report.siamese_s = t.elapsed().as_secs_f64();
    }
    report.margin = margin;
    let t = std::time::Instant::now();
    let images = {
        let prog = std::sync::Mutex::new(&mut *progress);
        map_inputs(&layer, &inputs, &|d, n| {
            if let Ok(mut p) = prog.lock() {
                (*p)(Stage::Mapping(d, n));
            }
        })?
    };
    report.mapping_s = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let (cnn, hist) = train_classifier(&images, labels, classes.len(), o, progress)?;
    report.cnn = hist;
    report.cnn_s = t.elapsed().as_secs_f64();
    let learned = o.metric_learning.is_some();
    let model = GwcnnModel {
        representation: Representation::Gw,
        classes: classes.to_vec(),
        features: feature_names.to_vec(),
        points: shapes[0].mu.len(),
        distance: shapes[0].distance,
        grid: o.grid,
        side: o.side,
        d0: learned.then(|| layer.d0().to_owned()),
        standardizer,
        cnn,
        train_names: shapes.iter().map(|s| s.name.clone()).collect(),
        margin,
    };
    Ok((model, report))
}

/// Trains the CNN on (already standardized) images; the augmented grid uses the dihedral
/// augmentation.
///
/// # Errors
/// CNN errors.
pub fn train_classifier(
    images: &[Mat<f64>],
    labels: &[usize],
    n_classes: usize,
    o: &GwcnnOptions,
    progress: &mut (dyn FnMut(Stage) + Send),
) -> Result<(Cnn, TrainHistory)> {
    let k = images.first().map_or(0, |m| m.ncols());
    let mut cfg = o.cnn.clone();
    cfg.in_channels = k;
    cfg.side = o.side;
    cfg.num_classes = n_classes;
    let mut cnn = Cnn::new(cfg)?;
    let refs: Vec<&Mat<f64>> = images.iter().collect();
    let buf = pack_images(&refs);
    let mut topts = o.train.clone();
    if o.grid == GridKind::Augmented {
        topts.augment = Augment::Dihedral;
    }
    let epochs = topts.epochs;
    let hist = train(
        &mut cnn,
        &buf,
        labels,
        &topts,
        &mut |e, h: &TrainHistory| {
            progress(Stage::Classifier(
                e,
                epochs,
                h.epoch_loss.last().copied().unwrap_or(f64::NAN),
                h.epoch_accuracy.last().copied().unwrap_or(f64::NAN),
            ))
        },
    )?;
    Ok((cnn, hist))
}

/// Trains the CNN on geometry images (the GI rows of Table 5.1) and returns a model of
/// [`Representation::GeometryImage`]. The images are standardized per channel with the mean
/// and standard deviation over all pixels of the training images (each pixel once: on a
/// near-authalic parametrization a pixel stands for about equal surface area, so this is close
/// to the area-weighted statistics of the features); the CNN, its training and
/// `o.grid == Augmented` (the dihedral augmentation) are as for GW images.
///
/// # Errors
/// [`CnnError::InvalidArgument`] for mismatched labels, fewer than two shapes, images of another
/// side than `o.side`, or metric learning requested (it needs the GW layer); CNN errors.
pub fn train_geometry_images(
    shapes: &[&GeometryImageShape],
    labels: &[usize],
    classes: &[String],
    feature_names: &[String],
    o: &GwcnnOptions,
    progress: &mut (dyn FnMut(Stage) + Send),
) -> Result<(GwcnnModel, TrainReport)> {
    check_training_set(shapes.len(), labels, classes.len())?;
    if o.metric_learning.is_some() {
        return Err(CnnError::InvalidArgument {
            what: "options",
            reason: "metric learning learns the GW layer's D0; geometry images have none \
                     (set metric_learning to None)"
                .into(),
        });
    }
    check_images(shapes, o.side, feature_names.len())?;
    let rows: Vec<(&str, &Mat<f64>)> = shapes.iter().map(|s| (s.name.as_str(), &s.image)).collect();
    let standardizer = Standardizer::fit_rows(&rows)?;
    let images: Vec<Mat<f64>> = shapes
        .iter()
        .map(|s| {
            let mut m = s.image.clone();
            standardizer.apply(&mut m);
            m
        })
        .collect();
    let t = std::time::Instant::now();
    let (cnn, hist) = train_classifier(&images, labels, classes.len(), o, progress)?;
    let report = TrainReport {
        cnn: hist,
        cnn_s: t.elapsed().as_secs_f64(),
        ..TrainReport::default()
    };
    let model = GwcnnModel {
        representation: Representation::GeometryImage,
        classes: classes.to_vec(),
        features: feature_names.to_vec(),
        points: 0,
        distance: DistanceKind::Geodesic,
        grid: o.grid,
        side: o.side,
        d0: None,
        standardizer,
        cnn,
        train_names: shapes.iter().map(|s| s.name.clone()).collect(),
        margin: None,
    };
    Ok((model, report))
}

/// Every image is `side² × channels`.
fn check_images(shapes: &[&GeometryImageShape], side: usize, channels: usize) -> Result<()> {
    for s in shapes {
        if s.image.nrows() != side * side || s.image.ncols() != channels {
            return Err(CnnError::Shape {
                what: "geometry image",
                got: format!("{} × {} for {}", s.image.nrows(), s.image.ncols(), s.name),
                expected: format!("{} × {channels} (side {side})", side * side),
            });
        }
    }
    Ok(())
}

/// Runs a [`Representation::GeometryImage`] model on raw geometry images (standardizes with the
/// model's statistics, classifies).
///
/// # Errors
/// A GW model; images of the wrong side or channel count; CNN errors.
pub fn predict_geometry_images(
    model: &GwcnnModel,
    shapes: &[&GeometryImageShape],
) -> Result<Predictions> {
    if model.representation != Representation::GeometryImage {
        return Err(CnnError::InvalidArgument {
            what: "model",
            reason: "it classifies GW images: use `predict` on prepared shapes".into(),
        });
    }
    check_images(shapes, model.side, model.features.len())?;
    let images: Vec<Mat<f64>> = shapes
        .iter()
        .map(|s| {
            let mut m = s.image.clone();
            model.standardizer.apply(&mut m);
            m
        })
        .collect();
    predict_images(&model.cnn, &images)
}

/// Predictions and retrieval descriptors of a model for prepared shapes.
#[derive(Debug, Clone)]
pub struct Predictions {
    /// Predicted class per shape.
    pub classes: Vec<usize>,
    /// Penultimate-layer descriptors, row-major (shapes × dim).
    pub descriptors: Vec<f64>,
    /// Descriptor length.
    pub dim: usize,
}

/// Runs a [`Representation::Gw`] model on shapes (maps them with the model's D0, standardizes,
/// classifies).
///
/// # Errors
/// A geometry-image model, feature-count mismatch, layer and CNN errors.
pub fn predict(
    model: &GwcnnModel,
    shapes: &[&PreparedShape],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Predictions> {
    if model.representation != Representation::Gw {
        return Err(CnnError::InvalidArgument {
            what: "model",
            reason: "it classifies geometry images: use `predict_geometry_images`".into(),
        });
    }
    for s in shapes {
        if s.features.ncols() != model.features.len() {
            return Err(CnnError::Shape {
                what: "shape features",
                got: format!("{} columns for {}", s.features.ncols(), s.name),
                expected: format!("{} ({})", model.features.len(), model.features.join(", ")),
            });
        }
    }
    let layer = model_layer(model)?;
    let mut images = map_images(&layer, shapes, progress)?;
    for m in &mut images {
        model.standardizer.apply(m);
    }
    predict_images(&model.cnn, &images)
}

/// Classifies standardized images.
///
/// # Errors
/// CNN errors.
pub fn predict_images(cnn: &Cnn, images: &[Mat<f64>]) -> Result<Predictions> {
    let refs: Vec<&Mat<f64>> = images.iter().collect();
    let buf = pack_images(&refs);
    let (logits, desc) = cnn.predict(&buf, images.len())?;
    let c = cnn.config().num_classes;
    let classes = (0..images.len())
        .map(|i| {
            let row = &logits[i * c..(i + 1) * c];
            (0..c)
                .max_by(|&a, &b| row[a].total_cmp(&row[b]))
                .unwrap_or(0)
        })
        .collect();
    Ok(Predictions {
        classes,
        dim: cnn.config().hidden,
        descriptors: desc,
    })
}

/// Accuracy and mAP of predictions.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Scores {
    /// Fraction of correctly classified test shapes.
    pub accuracy: f64,
    /// Retrieval mAP: every test shape queries all other shapes of `database`.
    pub map: f64,
    /// Test shapes.
    pub n_test: usize,
}

/// Scores on `test` (indices into `pred`/`labels`), retrieval against `database`.
pub fn score(pred: &Predictions, labels: &[usize], test: &[usize], database: &[usize]) -> Scores {
    let p: Vec<usize> = test.iter().map(|&i| pred.classes[i]).collect();
    let t: Vec<usize> = test.iter().map(|&i| labels[i]).collect();
    let (map, _) = mean_average_precision(&pred.descriptors, pred.dim, labels, test, database);
    Scores {
        accuracy: accuracy(&p, &t),
        map,
        n_test: test.len(),
    }
}

#[derive(Serialize, Deserialize)]
struct Meta {
    format: String,
    /// Absent in models written before geometry images were added: those are GW models.
    #[serde(default)]
    representation: Representation,
    classes: Vec<String>,
    features: Vec<String>,
    points: usize,
    distance: DistanceKind,
    grid: GridKind,
    side: usize,
    learned_d0: bool,
    standardizer: Standardizer,
    cnn: CnnConfig,
    train_names: Vec<String>,
    margin: Option<f64>,
}

/// GW models. Builds before geometry images read these and ignore `representation`.
const MODEL_FORMAT: &str = "noniso-gwcnn-model/1";
/// Geometry-image models: a new format name, so that older builds refuse them instead of
/// running them as GW models.
const MODEL_FORMAT_GI: &str = "noniso-gwcnn-model/2";

impl GwcnnModel {
    /// Feature options matching the model's feature list.
    ///
    /// # Errors
    /// An unknown feature name.
    pub fn feature_options(&self) -> Result<FeatureOptions> {
        let feats = self
            .features
            .iter()
            .map(|n| {
                Feature::parse(n).ok_or_else(|| CnnError::InvalidArgument {
                    what: "model feature",
                    reason: format!("unknown feature `{n}`"),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let mut f = FeatureOptions::default();
        f.features = feats;
        Ok(f)
    }

    /// Writes the model as an uncompressed `.npz` (atomically): `meta_json` (the UTF-8 bytes of
    /// a JSON header as a float array), `d0` (if learned) and `cnn/<param>` arrays.
    ///
    /// # Errors
    /// I/O errors.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let meta = Meta {
            format: match self.representation {
                Representation::Gw => MODEL_FORMAT,
                Representation::GeometryImage => MODEL_FORMAT_GI,
            }
            .into(),
            representation: self.representation,
            classes: self.classes.clone(),
            features: self.features.clone(),
            points: self.points,
            distance: self.distance,
            grid: self.grid,
            side: self.side,
            learned_d0: self.d0.is_some(),
            standardizer: self.standardizer.clone(),
            cnn: self.cnn.config().clone(),
            train_names: self.train_names.clone(),
            margin: self.margin,
        };
        let json = serde_json::to_string(&meta).expect("serializable");
        let bytes: Vec<f64> = json.bytes().map(f64::from).collect();
        let mut names: Vec<String> = vec!["meta_json".into()];
        let mut shapes: Vec<Vec<usize>> = vec![vec![bytes.len()]];
        let mut datas: Vec<Vec<f64>> = vec![bytes];
        if let Some(d0) = &self.d0 {
            let n = d0.nrows();
            // Row-major (C order) as numpy expects.
            let mut v = Vec::with_capacity(n * n);
            for i in 0..n {
                for j in 0..n {
                    v.push(d0[(i, j)]);
                }
            }
            names.push("d0".into());
            shapes.push(vec![n, n]);
            datas.push(v);
        }
        for (n, s, d) in self.cnn.to_named_arrays() {
            names.push(format!("cnn/{n}"));
            shapes.push(s);
            datas.push(d);
        }
        let arrays: Vec<(&str, &[usize], &[f64])> = names
            .iter()
            .zip(&shapes)
            .zip(&datas)
            .map(|((n, s), d)| (n.as_str(), s.as_slice(), d.as_slice()))
            .collect();
        write_npz(path, &arrays)?;
        Ok(())
    }

    /// Reads a model written by [`GwcnnModel::save`].
    ///
    /// # Errors
    /// [`CnnError::Parse`] naming the file for a missing / malformed header or array.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let perr = |reason: String| CnnError::Parse {
            path: path.to_path_buf(),
            line: 0,
            reason,
        };
        let arrays = read_npz(path)?;
        let get = |name: &str| arrays.iter().find(|(n, _)| n == name).map(|(_, a)| a);
        let meta = get("meta_json")
            .ok_or_else(|| perr("no `meta_json` array: not a noniso GWCNN model file".into()))?;
        let bytes: Vec<u8> = meta
            .data
            .iter()
            .map(|&x| {
                if (0.0..=255.0).contains(&x) && x.fract() == 0.0 {
                    Ok(x as u8)
                } else {
                    Err(perr(format!("`meta_json` holds the non-byte value {x}")))
                }
            })
            .collect::<Result<_>>()?;
        let text = String::from_utf8(bytes).map_err(|e| perr(format!("`meta_json`: {e}")))?;
        let meta: Meta =
            serde_json::from_str(&text).map_err(|e| perr(format!("`meta_json`: {e}")))?;
        let expected = match meta.representation {
            Representation::Gw => MODEL_FORMAT,
            Representation::GeometryImage => MODEL_FORMAT_GI,
        };
        if meta.format != expected {
            return Err(perr(format!(
                "format `{}` with representation `{}`, this build reads `{MODEL_FORMAT}` (GW) \
                 and `{MODEL_FORMAT_GI}` (geometry images)",
                meta.format,
                meta.representation.name()
            )));
        }
        let d0 = if meta.learned_d0 {
            let a = get("d0").ok_or_else(|| {
                perr("the header says D0 was learned but there is no `d0` array".into())
            })?;
            let n0 = meta.side * meta.side;
            if a.shape != [n0, n0] {
                return Err(perr(format!(
                    "`d0` has shape {:?}, expected [{n0}, {n0}]",
                    a.shape
                )));
            }
            Some(Mat::from_fn(n0, n0, |i, j| a.data[i * n0 + j]))
        } else {
            None
        };
        let cnn_arrays: Vec<(String, Vec<usize>, Vec<f64>)> = arrays
            .iter()
            .filter_map(|(n, a)| {
                n.strip_prefix("cnn/")
                    .map(|s| (s.to_string(), a.shape.clone(), a.data.clone()))
            })
            .collect();
        let cnn = Cnn::from_named_arrays(meta.cnn.clone(), &cnn_arrays)
            .map_err(|e| perr(format!("classifier weights: {e}")))?;
        Ok(Self {
            representation: meta.representation,
            classes: meta.classes,
            features: meta.features,
            points: meta.points,
            distance: meta.distance,
            grid: meta.grid,
            side: meta.side,
            d0,
            standardizer: meta.standardizer,
            cnn,
            train_names: meta.train_names,
            margin: meta.margin,
        })
    }
}
