//! `noniso classify train|eval DATASET_DIR`: the GWCNN pipeline (thesis §5.2–5.4). A dataset is
//! a folder of meshes and a labels file (`path class` per line, paths relative to the folder;
//! default `DATASET_DIR/labels.txt`). `train` samples each shape (§5.2.2), computes GC / CF /
//! WKS features, optionally learns the grid metric D0 with the Siamese hinge loss (§5.3), maps
//! every shape to a k-channel 32 × 32 image and trains the CNN; the model (.npz) records the
//! training shapes, so `eval` scores the held-out ones (accuracy, retrieval mAP).
//!
//! `--representation gi` trains the same CNN on geometry images instead (the GI baseline of
//! Table 5.1, `noniso_gwcnn::geometry_image`): per-vertex features of genus-0 meshes on an
//! oriented spherical parametrization; no sampling and no metric learning.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_gw::{Feature, SamplingOptions};
use noniso_gwcnn::dataset::{Dataset, stratified_split};
use noniso_gwcnn::geometry_image::GeometryImageOptions;
use noniso_gwcnn::metrics::confusion;
use noniso_gwcnn::pipeline::{
    DistanceKind, GeometryImageShape, GridKind, GwcnnModel, GwcnnOptions, MetricLearning,
    PrepOptions, PreparedShape, Representation, Stage, predict, predict_geometry_images,
    prepare_geometry_images, prepare_shapes, score, train_geometry_images, train_gwcnn,
};
use serde_json::json;

use crate::util::{CliError, print_json, progress};

/// Arguments of `noniso classify`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Sub,
}

/// `train` or `eval`.
#[derive(Debug, clap::Subcommand)]
pub enum Sub {
    /// Train GWCNN on a labelled dataset and save the model.
    Train(TrainArgs),
    /// Score a saved model on a labelled dataset (by default the shapes it was not trained on).
    Eval(EvalArgs),
}

/// Dataset location flags.
#[derive(Debug, clap::Args)]
pub struct DataFlags {
    /// Dataset folder (mesh paths in the labels file are relative to it).
    pub dataset_dir: PathBuf,
    /// Labels file (`path class` per line); default DATASET_DIR/labels.txt.
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// Repair bow-tie vertices / duplicate faces instead of rejecting such meshes.
    #[arg(long)]
    pub repair: bool,
    /// Print a JSON report on stdout.
    #[arg(long)]
    pub json: bool,
}

impl DataFlags {
    fn dataset(&self) -> Result<Dataset, CliError> {
        let labels = self
            .labels
            .clone()
            .unwrap_or_else(|| self.dataset_dir.join("labels.txt"));
        Ok(Dataset::read(&self.dataset_dir, labels)?)
    }
}

/// Arguments of `noniso classify train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub data: DataFlags,
    /// Output model (.npz).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Image representation: gw (GW images through the metric alignment layer, §5.2) or gi
    /// (geometry images of genus-0 meshes, Table 5.1's baseline).
    #[arg(long, default_value = "gw")]
    pub representation: String,
    /// Fraction of each class used for training (stratified; the rest is held out for eval).
    /// 1 = train on every shape.
    #[arg(long, default_value_t = 0.5)]
    pub train_fraction: f64,
    /// Seed of the split and of the training (point sampling always uses seed 0, as `eval` does).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Points sampled per shape (§5.2.2: about 1000; GW only).
    #[arg(long, default_value_t = 1000)]
    pub points: usize,
    /// Point features, comma separated, from gc (Gaussian curvature), cf (conformal factor),
    /// wks (first WKS entry) (§5.4: all three).
    #[arg(long, default_value = "gc,cf,wks")]
    pub features: String,
    /// Distances between samples: geodesic (5-NN Dijkstra, §5.2.2) or euclidean (GW only).
    #[arg(long, default_value = "geodesic")]
    pub distance: String,
    /// Common domain: distorted (α_x = 1.1, α_y = 1.2, §5.3) or augmented (plain grid with
    /// dihedral augmentation, Table 5.2). With gi: augmented = train with the dihedral
    /// augmentation, distorted = without.
    #[arg(long, default_value = "distorted")]
    pub grid: String,
    /// Grid (image) side √n0 (§5.2.2: 32).
    #[arg(long, default_value_t = 32)]
    pub side: usize,
    /// Siamese metric-learning epochs (§5.4: 100); 0 = keep the grid metric. [default: 100
    /// for gw; gi has no metric to learn]
    #[arg(long)]
    pub siamese_epochs: Option<usize>,
    /// Hinge margin m of (5.3); default: the mean image distance between classes (GW only).
    #[arg(long)]
    pub margin: Option<f64>,
    /// Largest change of a D0 entry per Siamese step (GW only).
    #[arg(long, default_value_t = 1e-3)]
    pub siamese_lr: f64,
    /// CNN epochs (§5.4: 200).
    #[arg(long, default_value_t = 200)]
    pub epochs: usize,
    /// CNN mini-batch size.
    #[arg(long, default_value_t = 16)]
    pub batch_size: usize,
    /// Adam learning rate of the CNN.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
}

/// Arguments of `noniso classify eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub data: DataFlags,
    /// Model written by `noniso classify train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Score every shape of the dataset, including the model's training shapes.
    #[arg(long)]
    pub all: bool,
}

fn parse_features(s: &str) -> Result<Vec<Feature>, CliError> {
    s.split(',')
        .map(|t| {
            Feature::parse(t).ok_or_else(|| -> CliError {
                format!("--features: unknown feature `{t}` (use gc, cf, wks)").into()
            })
        })
        .collect()
}

/// (path, name) of the shapes `idx` of a dataset.
fn items(ds: &Dataset, idx: &[usize]) -> Vec<(PathBuf, String)> {
    idx.iter()
        .map(|&i| (ds.shapes[i].path.clone(), ds.shapes[i].name.clone()))
        .collect()
}

fn prepare(
    ds: &Dataset,
    idx: &[usize],
    prep: &PrepOptions,
) -> Result<Vec<PreparedShape>, CliError> {
    let items = items(ds, idx);
    let pb = progress(items.len() as u64, "shapes");
    let out = prepare_shapes(&items, prep, &|d, _| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    Ok(out)
}

/// Runs `noniso classify`.
pub fn run(a: Args) -> Result<ExitCode, CliError> {
    match a.command {
        Sub::Train(t) => run_train(t),
        Sub::Eval(e) => run_eval(e),
    }
}

/// The training shapes of either representation.
enum Prepared {
    Gw(Vec<PreparedShape>),
    Gi(Vec<GeometryImageShape>),
}

fn parse_representation(s: &str) -> Result<Representation, CliError> {
    match s {
        "gw" => Ok(Representation::Gw),
        "gi" => Ok(Representation::GeometryImage),
        o => Err(format!("--representation: `{o}` (use gw or gi)").into()),
    }
}

fn hidden_or(hide: bool, len: usize, what: &'static str) -> indicatif::ProgressBar {
    if hide {
        indicatif::ProgressBar::hidden()
    } else {
        progress(len as u64, what)
    }
}

/// Geometry images of the shapes `idx` of a dataset, with a progress bar.
fn prepare_gi(
    ds: &Dataset,
    idx: &[usize],
    model_features: &noniso_gw::FeatureOptions,
    side: usize,
    repair: bool,
) -> Result<Vec<GeometryImageShape>, CliError> {
    let items = items(ds, idx);
    let mut gi = GeometryImageOptions::default();
    gi.side = side;
    let pb = progress(items.len() as u64, "geometry images");
    let out = prepare_geometry_images(&items, model_features, &gi, repair, &|d, _| {
        pb.set_position(d as u64)
    })?;
    pb.finish_and_clear();
    Ok(out)
}

/// Mean and maximum of a list (JSON object).
fn mean_max(v: impl Iterator<Item = f64> + Clone) -> serde_json::Value {
    let n = v.clone().count().max(1) as f64;
    json!({
        "mean": v.clone().sum::<f64>() / n,
        "max": v.fold(0.0f64, f64::max),
    })
}

fn run_train(a: TrainArgs) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[("--labels", a.data.labels.as_deref())],
        &[("-o", Some(a.output.as_path()))],
    )?;
    let t0 = Instant::now();
    let ds = a.data.dataset()?;
    let labels = ds.labels();
    let representation = parse_representation(&a.representation)?;
    let features = parse_features(&a.features)?;
    let distance = match a.distance.as_str() {
        "geodesic" => DistanceKind::Geodesic,
        "euclidean" => DistanceKind::Euclidean,
        o => return Err(format!("--distance: `{o}` (use geodesic or euclidean)").into()),
    };
    let gw = representation == Representation::Gw;
    let grid = match a.grid.as_str() {
        "distorted" => GridKind::Distorted,
        "augmented" => GridKind::Augmented,
        o => return Err(format!("--grid: `{o}` (use distorted or augmented)").into()),
    };
    if gw && a.points < 2 {
        return Err(format!("--points must be at least 2, got {}", a.points).into());
    }
    if !gw && a.margin.is_some() {
        return Err(
            "--margin: the hinge margin belongs to metric learning, which geometry images \
                    (--representation gi) do not have"
                .into(),
        );
    }
    let siamese_epochs = match (representation, a.siamese_epochs) {
        (Representation::Gw, e) => e.unwrap_or(100),
        (Representation::GeometryImage, None | Some(0)) => 0,
        (Representation::GeometryImage, Some(e)) => {
            return Err(format!(
                "--siamese-epochs {e}: metric learning learns the GW grid metric D0; \
                 geometry images (--representation gi) have none"
            )
            .into());
        }
    };
    if !(a.train_fraction > 0.0 && a.train_fraction <= 1.0) {
        return Err(format!(
            "--train-fraction {} must lie in (0, 1] (1 trains on every shape)",
            a.train_fraction
        )
        .into());
    }
    let split_train: Vec<usize> = if a.train_fraction >= 1.0 {
        (0..ds.shapes.len()).collect()
    } else {
        stratified_split(&labels, a.train_fraction, a.seed)?.train
    };
    let train_labels: Vec<usize> = split_train.iter().map(|&i| labels[i]).collect();
    let mut o = GwcnnOptions::default();
    o.grid = grid;
    o.side = a.side;
    o.metric_learning = (siamese_epochs > 0).then_some(MetricLearning {
        epochs: siamese_epochs,
        margin: a.margin,
        learning_rate: a.siamese_lr,
        seed: a.seed,
    });
    o.cnn.seed = a.seed;
    o.train.epochs = a.epochs;
    o.train.batch_size = a.batch_size;
    o.train.learning_rate = a.lr;
    o.train.seed = a.seed;
    let names: Vec<String> = features.iter().map(|f| f.name().to_string()).collect();
    // Check the architecture against --side now, not after minutes of preprocessing.
    let mut cfg = o.cnn.clone();
    cfg.in_channels = names.len();
    cfg.side = a.side;
    cfg.num_classes = ds.classes.len();
    if ds.classes.len() < 2 {
        return Err(format!(
            "the dataset has {} class ({:?}): a classifier needs at least 2 labelled classes (check --labels)",
            ds.classes.len(),
            ds.classes
        )
        .into());
    }
    noniso_gwcnn::cnn::Cnn::new(cfg)
        .map_err(|e| -> CliError { format!("--side {}: {e}", a.side).into() })?;
    // Preprocess first, then show the training bars (they would overlap the preprocessing one).
    let tp = Instant::now();
    let prepared = match representation {
        Representation::Gw => {
            let mut prep = PrepOptions::default();
            prep.sampling = SamplingOptions::with_n(a.points);
            prep.features.features = features.clone();
            prep.distance = distance;
            prep.repair = a.data.repair;
            Prepared::Gw(prepare(&ds, &split_train, &prep)?)
        }
        Representation::GeometryImage => {
            let mut fo = noniso_gw::FeatureOptions::default();
            fo.features = features.clone();
            Prepared::Gi(prepare_gi(&ds, &split_train, &fo, a.side, a.data.repair)?)
        }
    };
    let prep_s = tp.elapsed().as_secs_f64();
    // Bars go to stderr and hide themselves off a terminal, so --json output stays clean.
    let pb_s = hidden_or(siamese_epochs == 0, siamese_epochs, "metric");
    let pb_c = progress(a.epochs as u64, "classifier");
    // The GW maps of the training shapes (once for the automatic margin, once for the
    // classifier's images): a fresh bar for each pass, cleared when the next stage reports
    // (the parallel mapping may report its counts slightly out of order).
    let mut pb_m: Option<indicatif::ProgressBar> = None;
    let mut on_stage = |s| match s {
        Stage::Mapping(d, n) => {
            let bar = pb_m.get_or_insert_with(|| progress(n as u64, "mapping"));
            bar.set_position(bar.position().max(d as u64));
        }
        Stage::Siamese(e, _, l) => {
            if let Some(b) = pb_m.take() {
                b.finish_and_clear();
            }
            pb_s.set_position(e as u64 + 1);
            pb_s.set_message(format!("loss {l:.3}"));
        }
        Stage::Classifier(e, _, l, acc) => {
            if let Some(b) = pb_m.take() {
                b.finish_and_clear();
            }
            pb_c.set_position(e as u64 + 1);
            pb_c.set_message(format!("loss {l:.3}, train acc {acc:.2}"));
        }
    };
    let (model, report, gi_quality) = match &prepared {
        Prepared::Gw(shapes) => {
            let refs: Vec<&PreparedShape> = shapes.iter().collect();
            let (m, r) = train_gwcnn(&refs, &train_labels, &ds.classes, &names, &o, &mut on_stage)?;
            (m, r, None)
        }
        Prepared::Gi(shapes) => {
            let refs: Vec<&GeometryImageShape> = shapes.iter().collect();
            let (m, r) = train_geometry_images(
                &refs,
                &train_labels,
                &ds.classes,
                &names,
                &o,
                &mut on_stage,
            )?;
            let q = json!({
                "flipped_faces_fraction": mean_max(shapes.iter().map(|s| s.flipped_fraction)),
                "area_distortion": mean_max(shapes.iter().map(|s| s.area_distortion)),
            });
            (m, r, Some(q))
        }
    };
    if let Some(b) = pb_m.take() {
        b.finish_and_clear();
    }
    pb_s.finish_and_clear();
    pb_c.finish_and_clear();
    model.save(&a.output)?;
    let total = t0.elapsed().as_secs_f64();
    if a.data.json {
        print_json(&json!({
            "command": "classify train",
            "representation": representation.name(),
            "dataset": {
                "dir": a.data.dataset_dir,
                "shapes": ds.shapes.len(),
                "classes": ds.classes,
                "class_sizes": ds.class_sizes(),
            },
            "train_shapes": model.train_names.len(),
            "features": names,
            "points": gw.then_some(a.points),
            "distance": gw.then_some(&a.distance),
            "grid": { "kind": a.grid, "side": a.side },
            "augmentation": if grid == GridKind::Augmented { "dihedral" } else { "none" },
            "geometry_images": gi_quality,
            "metric_learning": gw.then(|| json!({
                "epochs": siamese_epochs,
                "margin": report.margin,
                "losses": report.siamese_losses,
                "kept_epoch": report.siamese_kept_epoch,
            })),
            "classifier": {
                "epochs": a.epochs,
                "parameters": model.cnn.num_parameters(),
                "final_loss": report.cnn.epoch_loss.last(),
                "final_train_accuracy": report.cnn.epoch_accuracy.last(),
            },
            "model": a.output,
            "timings": {
                "prepare_s": prep_s,
                "metric_learning_s": gw.then_some(report.siamese_s),
                "mapping_s": gw.then_some(report.mapping_s),
                "classifier_s": report.cnn_s,
                "total_s": total,
            },
        }));
    } else {
        println!(
            "trained on {} of {} shapes ({} classes, {} images); final training loss {:.4}, accuracy {:.3}; model {} ({:.1} s)",
            model.train_names.len(),
            ds.shapes.len(),
            ds.classes.len(),
            representation.name(),
            report.cnn.epoch_loss.last().copied().unwrap_or(f64::NAN),
            report
                .cnn
                .epoch_accuracy
                .last()
                .copied()
                .unwrap_or(f64::NAN),
            a.output.display(),
            total
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn run_eval(a: EvalArgs) -> Result<ExitCode, CliError> {
    let t0 = Instant::now();
    let model = GwcnnModel::load(&a.model)?;
    let ds = a.data.dataset()?;
    // Map dataset classes onto the model's classes by name.
    let mut labels = Vec::with_capacity(ds.shapes.len());
    for s in &ds.shapes {
        let c = &ds.classes[s.class];
        let m = model
            .classes
            .iter()
            .position(|x| x == c)
            .ok_or_else(|| -> CliError {
                format!(
                    "shape {} has class `{c}`, which the model does not know (its classes: {})",
                    s.name,
                    model.classes.join(", ")
                )
                .into()
            })?;
        labels.push(m);
    }
    let all: Vec<usize> = (0..ds.shapes.len()).collect();
    let test: Vec<usize> = if a.all {
        all.clone()
    } else {
        all.iter()
            .copied()
            .filter(|&i| !model.train_names.contains(&ds.shapes[i].name))
            .collect()
    };
    if test.is_empty() {
        return Err("no test shapes: every shape of the dataset was used for training (pass --all to score them anyway)".into());
    }
    // Retrieval ranks every shape of the dataset, so all of them are mapped.
    let pred = match model.representation {
        Representation::Gw => {
            let mut prep = PrepOptions::default();
            prep.sampling = SamplingOptions::with_n(model.points);
            prep.features = model.feature_options()?;
            prep.distance = model.distance;
            prep.repair = a.data.repair;
            let shapes = prepare(&ds, &all, &prep)?;
            let refs: Vec<&PreparedShape> = shapes.iter().collect();
            let pb = progress(refs.len() as u64, "mapping");
            let pred = predict(&model, &refs, &|d, _| pb.set_position(d as u64))?;
            pb.finish_and_clear();
            pred
        }
        Representation::GeometryImage => {
            let fo = model.feature_options()?;
            let shapes = prepare_gi(&ds, &all, &fo, model.side, a.data.repair)?;
            let refs: Vec<&GeometryImageShape> = shapes.iter().collect();
            predict_geometry_images(&model, &refs)?
        }
    };
    let sc = score(&pred, &labels, &test, &all);
    let tp: Vec<usize> = test.iter().map(|&i| pred.classes[i]).collect();
    let tt: Vec<usize> = test.iter().map(|&i| labels[i]).collect();
    let conf = confusion(&tp, &tt, model.classes.len());
    let total = t0.elapsed().as_secs_f64();
    if a.data.json {
        let per: Vec<_> = test
            .iter()
            .map(|&i| {
                json!({
                    "shape": ds.shapes[i].name,
                    "class": model.classes[labels[i]],
                    "predicted": model.classes[pred.classes[i]],
                })
            })
            .collect();
        print_json(&json!({
            "command": "classify eval",
            "model": a.model,
            "representation": model.representation.name(),
            "classes": model.classes,
            "n_test": sc.n_test,
            "accuracy": sc.accuracy,
            "retrieval": {
                "map": sc.map,
                "descriptor_dim": pred.dim,
                "database": "all dataset shapes except the query",
            },
            "confusion": { "rows": "true class", "columns": "predicted class", "matrix": conf },
            "predictions": per,
            "timings": { "total_s": total },
        }));
    } else {
        println!(
            "{} test shapes: accuracy {:.3}, retrieval mAP {:.3} ({:.1} s)",
            sc.n_test, sc.accuracy, sc.map, total
        );
        for &i in &test {
            if pred.classes[i] != labels[i] {
                println!(
                    "  {}: {} predicted as {}",
                    ds.shapes[i].name, model.classes[labels[i]], model.classes[pred.classes[i]]
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
