//! The GWCNN pipeline end to end on analytic shapes: two classes (elongated ellipsoids and tori)
//! of differently tessellated and proportioned instances, written to a temporary dataset folder
//! with a labels file.

use std::path::{Path, PathBuf};

use noniso_gw::{Feature, SamplingOptions};
use noniso_gwcnn::CnnError;
use noniso_gwcnn::dataset::{Dataset, repeated_splits, stratified_split};
use noniso_gwcnn::pipeline::{
    GridKind, GwcnnModel, GwcnnOptions, MetricLearning, PrepOptions, PreparedShape, predict,
    prepare_shapes, score, train_gwcnn,
};
use noniso_mesh::fixtures::{ellipsoid, torus};
use noniso_mesh::io::write_mesh;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("noniso-gwcnn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 8 ellipsoids ("cigar") and 8 tori ("ring") with varying proportions and resolutions.
fn write_dataset(dir: &Path) {
    let mut labels = String::from("# analytic two-class set\n");
    for i in 0..8 {
        let a = 2.2 + 0.15 * i as f64;
        let m = ellipsoid(2 + (i % 2) as u32, [1.0, 1.0 + 0.05 * i as f64, a]);
        let name = format!("cigar{i}.off");
        write_mesh(&m, dir.join(&name)).unwrap();
        labels.push_str(&format!("{name} cigar\n"));
        let t = torus(
            1.0,
            0.3 + 0.02 * i as f64,
            24 + 2 * (i % 3),
            12 + (i % 2) * 2,
        );
        let name = format!("ring{i}.off");
        write_mesh(&t, dir.join(&name)).unwrap();
        labels.push_str(&format!("{name} ring\n"));
    }
    std::fs::write(dir.join("labels.txt"), labels).unwrap();
}

fn small_prep() -> PrepOptions {
    let mut p = PrepOptions::default();
    p.sampling = SamplingOptions::with_n(64);
    p.features.features = vec![Feature::GaussianCurvature, Feature::ConformalFactor];
    p
}

fn small_options() -> GwcnnOptions {
    let mut o = GwcnnOptions::default();
    o.side = 8;
    o.metric_learning = None;
    o.cnn.channels = vec![8, 16, 16];
    o.cnn.hidden = 16;
    o.train.epochs = 40;
    o.train.batch_size = 4;
    o
}

#[test]
fn gwcnn_separates_ellipsoids_from_tori_and_the_model_round_trips() {
    let dir = temp_dir("two-class");
    write_dataset(&dir);
    let ds = Dataset::read(&dir, dir.join("labels.txt")).unwrap();
    assert_eq!(ds.classes, vec!["cigar".to_string(), "ring".to_string()]);
    assert_eq!(ds.class_sizes(), vec![8, 8]);
    let labels = ds.labels();
    let items: Vec<(PathBuf, String)> = ds
        .shapes
        .iter()
        .map(|s| (s.path.clone(), s.name.clone()))
        .collect();
    let shapes = prepare_shapes(&items, &small_prep(), &|_, _| {}).unwrap();
    assert!(shapes.iter().all(|s| s.features.ncols() == 2));
    let split = stratified_split(&labels, 0.5, 3).unwrap();
    let train: Vec<&PreparedShape> = split.train.iter().map(|&i| &shapes[i]).collect();
    let train_labels: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let names = vec!["gc".to_string(), "cf".to_string()];
    let (model, report) = train_gwcnn(
        &train,
        &train_labels,
        &ds.classes,
        &names,
        &small_options(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(report.cnn.epoch_loss.len(), 40);
    let all: Vec<&PreparedShape> = shapes.iter().collect();
    let pred = predict(&model, &all, &|_, _| {}).unwrap();
    let every: Vec<usize> = (0..shapes.len()).collect();
    let sc = score(&pred, &labels, &split.test, &every);
    // Tori have negative curvature on their inner side, ellipsoids none: the images differ in
    // kind, so every held-out shape must be classified right (chance: 0.5).
    assert_eq!(sc.n_test, 8);
    assert_eq!(sc.accuracy, 1.0, "predictions {:?}", pred.classes);
    assert!(sc.map > 0.9, "mAP {}", sc.map);

    // Save / load: identical predictions; the header records what is needed to reuse it.
    let path = dir.join("model.npz");
    model.save(&path).unwrap();
    let back = GwcnnModel::load(&path).unwrap();
    assert_eq!(back.classes, model.classes);
    assert_eq!(back.features, names);
    assert_eq!(back.train_names, model.train_names);
    assert_eq!(back.standardizer, model.standardizer);
    let pred2 = predict(&back, &all, &|_, _| {}).unwrap();
    assert_eq!(pred2.classes, pred.classes);
    assert_eq!(pred2.descriptors, pred.descriptors);

    // A truncated model file is a clear error, not a panic.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.npz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = GwcnnModel::load(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.npz"), "{e}");
    // A basis file is not a model.
    let other = dir.join("other.npz");
    noniso_mesh::io::npy::write_npz(&other, &[("evals", &[2], &[1.0, 2.0])]).unwrap();
    let e = GwcnnModel::load(&other).unwrap_err().to_string();
    assert!(e.contains("meta_json"), "{e}");
    // Wrong feature count at prediction time.
    let mut p3 = small_prep();
    p3.features.features = vec![Feature::GaussianCurvature];
    let one = prepare_shapes(&items[..1], &p3, &|_, _| {}).unwrap();
    let e = predict(&model, &[&one[0]], &|_, _| {}).unwrap_err();
    assert!(matches!(e, CnnError::Shape { .. }), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn metric_learning_runs_inside_the_pipeline_and_is_saved() {
    let dir = temp_dir("learned");
    write_dataset(&dir);
    let ds = Dataset::read(&dir, dir.join("labels.txt")).unwrap();
    let labels = ds.labels();
    let pick = [0usize, 1, 2, 3, 4, 5];
    let items: Vec<(PathBuf, String)> = pick
        .iter()
        .map(|&i| (ds.shapes[i].path.clone(), ds.shapes[i].name.clone()))
        .collect();
    let shapes = prepare_shapes(&items, &small_prep(), &|_, _| {}).unwrap();
    let refs: Vec<&PreparedShape> = shapes.iter().collect();
    let lab: Vec<usize> = pick.iter().map(|&i| labels[i]).collect();
    let mut o = small_options();
    o.train.epochs = 3;
    o.metric_learning = Some(MetricLearning {
        epochs: 6,
        margin: None,
        learning_rate: 1e-3,
        seed: 1,
    });
    let mut siamese_events = 0;
    let (model, report) = train_gwcnn(
        &refs,
        &lab,
        &ds.classes,
        &["gc".into(), "cf".into()],
        &o,
        &mut |s| {
            if let noniso_gwcnn::pipeline::Stage::Siamese(..) = s {
                siamese_events += 1;
            }
        },
    )
    .unwrap();
    assert_eq!(siamese_events, 6);
    assert_eq!(report.siamese_losses.len(), 6);
    // Learning lowers the contrastive loss (not only "D0 changed"): the per-epoch losses are
    // over random pairs (§5.3) and noisy, so the best later epoch (the D0 that is kept) must be
    // well below the first; the deterministic all-pairs decrease is proven in
    // gw/tests/pipeline.rs (`siamese_training_decreases_the_hinge_loss`).
    let l = &report.siamese_losses;
    let best = l[1..].iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(best < 0.5 * l[0], "Siamese loss did not fall: {l:?}");
    // The automatic margin is the mean image distance between classes: positive.
    assert!(report.margin.unwrap() > 0.0);
    let d0 = model.d0.as_ref().expect("learned D0 stored");
    // D0 moved away from the grid metric but kept its structure.
    let grid = noniso_gw::MetricAlignmentLayer::new(noniso_gwcnn::pipeline::layer_options(
        GridKind::Distorted,
        8,
    ));
    let mut diff = 0.0f64;
    for i in 0..64 {
        assert_eq!(d0[(i, i)], 0.0);
        for j in 0..64 {
            assert_eq!(d0[(i, j)], d0[(j, i)]);
            diff = diff.max((d0[(i, j)] - grid.d0()[(i, j)]).abs());
        }
    }
    assert!(diff > 0.0, "metric learning did not change D0");
    let path = dir.join("m.npz");
    model.save(&path).unwrap();
    let back = GwcnnModel::load(&path).unwrap();
    let bd = back.d0.unwrap();
    for i in 0..64 {
        for j in 0..64 {
            assert_eq!(bd[(i, j)], d0[(i, j)]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn labels_files_are_checked_and_splits_are_stratified() {
    let dir = temp_dir("labels");
    write_dataset(&dir);
    let write = |text: &str| {
        let p = dir.join("bad.txt");
        std::fs::write(&p, text).unwrap();
        p
    };
    let e = Dataset::read(&dir, write("cigar0.off\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.txt:1") && e.contains("no class"), "{e}");
    let e = Dataset::read(&dir, write("cigar0.off a\ncigar0.off a\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.txt:2") && e.contains("twice"), "{e}");
    let e = Dataset::read(&dir, write("# c\nmissing.off a\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.txt:2") && e.contains("does not exist"),
        "{e}"
    );
    let e = Dataset::read(&dir, write("# nothing\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no shapes"), "{e}");
    let e = Dataset::read(&dir, dir.join("nope.txt"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.txt"), "{e}");

    // TOSCA-like class sizes: 3..20.
    let sizes = [11usize, 6, 7, 9, 5, 8, 7, 20, 12, 3, 12];
    let labels: Vec<usize> = sizes
        .iter()
        .enumerate()
        .flat_map(|(c, &n)| std::iter::repeat_n(c, n))
        .collect();
    for frac in [0.5, 0.8] {
        let splits = repeated_splits(&labels, frac, 4, 7).unwrap();
        for sp in &splits {
            let mut seen = vec![false; labels.len()];
            for &i in sp.train.iter().chain(&sp.test) {
                assert!(!seen[i], "index {i} in both sets");
                seen[i] = true;
            }
            assert!(seen.iter().all(|&x| x));
            for (c, &n) in sizes.iter().enumerate() {
                let t = sp.train.iter().filter(|&&i| labels[i] == c).count();
                let want = ((frac * n as f64).round() as usize).clamp(1, n - 1);
                assert_eq!(t, want, "class {c} of size {n}");
            }
        }
        // Different seeds give different splits.
        assert_ne!(splits[0], splits[1]);
    }
    assert!(stratified_split(&labels, 1.0, 0).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Trains on `train` shapes with `labels` and returns the held-out accuracy.
fn held_out_accuracy(shapes: &[PreparedShape], labels: &[usize], classes: &[String]) -> f64 {
    let split = stratified_split(labels, 0.5, 3).unwrap();
    let train: Vec<&PreparedShape> = split.train.iter().map(|&i| &shapes[i]).collect();
    let train_labels: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let (model, _) = train_gwcnn(
        &train,
        &train_labels,
        classes,
        &["gc".into(), "cf".into()],
        &small_options(),
        &mut |_| {},
    )
    .unwrap();
    let all: Vec<&PreparedShape> = shapes.iter().collect();
    let pred = predict(&model, &all, &|_, _| {}).unwrap();
    let every: Vec<usize> = (0..shapes.len()).collect();
    score(&pred, labels, &split.test, &every).accuracy
}

/// A pair of classes that the sign of the curvature does not tell apart: prolate ("cigar") and
/// oblate ("lentil") ellipsoids, both positively curved everywhere, with varying proportions
/// and resolutions; and the control: the same shapes with labels that ignore the geometry
/// (alternating within each class), which no classifier can generalize.
#[test]
fn gwcnn_tells_prolate_from_oblate_ellipsoids_and_not_shuffled_labels() {
    let dir = temp_dir("harder");
    let mut items = Vec::new();
    let mut labels = Vec::new();
    for i in 0..8 {
        let cigar = ellipsoid(
            2 + (i % 2) as u32,
            [1.0, 1.0 + 0.05 * i as f64, 2.0 + 0.15 * i as f64],
        );
        let lentil = ellipsoid(
            2 + ((i + 1) % 2) as u32,
            [1.0, 1.0 - 0.03 * i as f64, 0.35 + 0.03 * i as f64],
        );
        for (m, name, l) in [
            (cigar, format!("cigar{i}.off"), 0usize),
            (lentil, format!("lentil{i}.off"), 1),
        ] {
            write_mesh(&m, dir.join(&name)).unwrap();
            items.push((dir.join(&name), name));
            labels.push(l);
        }
    }
    let shapes = prepare_shapes(&items, &small_prep(), &|_, _| {}).unwrap();
    let classes = vec!["cigar".to_string(), "lentil".to_string()];
    let real = held_out_accuracy(&shapes, &labels, &classes);
    // Geometry-blind labels: within each true class, alternate shapes get label 0 and 1.
    let shuffled: Vec<usize> = (0..labels.len()).map(|k| (k / 2) % 2).collect();
    let control = held_out_accuracy(&shapes, &shuffled, &classes);
    assert!(
        real > 0.75,
        "prolate vs oblate: accuracy {real} (majority rate 0.5)"
    );
    assert!(
        control < real,
        "the shuffled-label control ({control}) matched the real labels ({real})"
    );
    assert!(
        control <= 0.75,
        "geometry-blind labels were learned: {control}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
