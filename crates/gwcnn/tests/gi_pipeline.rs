//! The geometry-image pipeline (Table 5.1's GI representation): meshes on disk → geometry
//! images → CNN → saved model → predictions on held-out shapes.

use faer::Mat;
use noniso_gw::FeatureOptions;
use noniso_gwcnn::CnnError;
use noniso_gwcnn::geometry_image::GeometryImageOptions;
use noniso_gwcnn::pipeline::{
    GeometryImageShape, GwcnnModel, GwcnnOptions, MetricLearning, Representation,
    predict_geometry_images, prepare_geometry_images, train_geometry_images,
};
use noniso_mesh::TriMesh;
use noniso_mesh::fixtures::{bumpy_sphere, ellipsoid};
use noniso_mesh::io::npy::{read_npz, write_npz};
use noniso_mesh::io::write_mesh;

/// Rotation by `angle` about a unit-normalized `axis`, applied to every vertex.
fn rotated(m: &TriMesh, axis: [f64; 3], angle: f64) -> TriMesh {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = [axis[0] / n, axis[1] / n, axis[2] / n];
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let r = [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ];
    let v = m
        .vertices()
        .iter()
        .map(|p| {
            [
                r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2],
                r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2],
                r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2],
            ]
        })
        .collect();
    TriMesh::new(v, m.faces().to_vec()).expect("rotated mesh")
}

/// Two classes of genus-0 shapes in arbitrary orientations: elongated ellipsoids (class 0) and
/// bumpy spheres (class 1), seven each with varied proportions; written to `dir`.
fn dataset(dir: &std::path::Path) -> Vec<(std::path::PathBuf, String, usize)> {
    std::fs::create_dir_all(dir).unwrap();
    let mut out = Vec::new();
    for i in 0..7 {
        let f = i as f64;
        let axis = [1.0 + 0.3 * f, -0.5 + 0.2 * f, 0.7 - 0.1 * f];
        for (class, mesh) in [
            (0, ellipsoid(3, [2.2 + 0.2 * f, 1.0, 0.9 + 0.03 * f])),
            (1, bumpy_sphere(3, 0.08 + 0.01 * f)),
        ] {
            let m = rotated(&mesh, axis, 0.4 + 0.7 * f);
            let name = format!("c{class}_{i}.off");
            let path = dir.join(&name);
            write_mesh(&m, &path).unwrap();
            out.push((path, name, class));
        }
    }
    out
}

/// The JSON header of a model file.
fn meta_text(path: &std::path::Path) -> String {
    let arrays = read_npz(path).expect("npz");
    let meta = arrays.iter().find(|(n, _)| n == "meta_json").expect("meta");
    meta.1.data.iter().map(|&b| b as u8 as char).collect()
}

/// Copies a model file with its JSON header replaced.
fn with_meta(src: &std::path::Path, text: &str, dst: &std::path::Path) {
    let mut arrays = read_npz(src).expect("npz");
    let meta = arrays
        .iter_mut()
        .find(|(n, _)| n == "meta_json")
        .expect("meta");
    meta.1.data = text.bytes().map(f64::from).collect();
    meta.1.shape = vec![meta.1.data.len()];
    let owned: Vec<(&str, &[usize], &[f64])> = arrays
        .iter()
        .map(|(n, a)| (n.as_str(), a.shape.as_slice(), a.data.as_slice()))
        .collect();
    write_npz(dst, &owned).expect("write");
}

#[test]
fn geometry_images_train_a_classifier_that_generalizes_and_round_trips() {
    let dir = std::env::temp_dir().join(format!("noniso-gi-pipeline-{}", std::process::id()));
    let data = dataset(&dir);
    let items: Vec<(std::path::PathBuf, String)> = data
        .iter()
        .map(|(p, n, _)| (p.clone(), n.clone()))
        .collect();
    let labels: Vec<usize> = data.iter().map(|d| d.2).collect();
    let gi = GeometryImageOptions::default();
    let shapes =
        prepare_geometry_images(&items, &FeatureOptions::default(), &gi, false, &|_, _| {})
            .expect("geometry images");
    assert_eq!(shapes.len(), 14);
    for s in &shapes {
        assert_eq!(
            (s.image.nrows(), s.image.ncols()),
            (32 * 32, 3),
            "{}",
            s.name
        );
        assert!(
            s.flipped_fraction < 0.05,
            "{}: {}",
            s.name,
            s.flipped_fraction
        );
    }
    // The first three of each class train, the other eight shapes are held out.
    let (train, test): (Vec<usize>, Vec<usize>) = (0..14).partition(|&i| i < 6);
    let tr: Vec<&GeometryImageShape> = train.iter().map(|&i| &shapes[i]).collect();
    let tl: Vec<usize> = train.iter().map(|&i| labels[i]).collect();
    let classes = vec!["long".to_string(), "bumpy".to_string()];
    let names = vec!["gc".to_string(), "cf".to_string(), "wks".to_string()];
    let mut o = GwcnnOptions::default();
    o.metric_learning = None;
    o.train.epochs = 60;
    let (model, report) =
        train_geometry_images(&tr, &tl, &classes, &names, &o, &mut |_| {}).expect("train");
    assert_eq!(model.representation, Representation::GeometryImage);
    assert!(model.d0.is_none());
    assert_eq!(report.cnn.epoch_loss.len(), 60);
    // Standardized on the training images: the statistics are those of their pixels.
    let px: Vec<f64> = tr
        .iter()
        .flat_map(|s| (0..1024).map(|p| s.image[(p, 0)]))
        .collect();
    let mean = px.iter().sum::<f64>() / px.len() as f64;
    assert!((model.standardizer.mean[0] - mean).abs() < 1e-12 * mean.abs().max(1.0));
    let te: Vec<&GeometryImageShape> = test.iter().map(|&i| &shapes[i]).collect();
    let pred = predict_geometry_images(&model, &te).expect("predict");
    let want: Vec<usize> = test.iter().map(|&i| labels[i]).collect();
    // Eight held-out shapes: a classifier that ignores the images gets at most 50 %, one that
    // guesses gets all eight with probability 1/256.
    assert_eq!(pred.classes, want, "held-out predictions");
    // Save / load keeps the representation and the predictions.
    let path = dir.join("gi_model.npz");
    model.save(&path).expect("save");
    let back = GwcnnModel::load(&path).expect("load");
    assert_eq!(back.representation, Representation::GeometryImage);
    let again = predict_geometry_images(&back, &te).expect("predict loaded");
    assert_eq!(again.classes, pred.classes);
    assert_eq!(again.descriptors, pred.descriptors);
    // A GI model refuses the GW entry point, and the GI entry point refuses wrong images.
    let err = noniso_gwcnn::pipeline::predict(&back, &[], &|_, _| {}).unwrap_err();
    assert!(err.to_string().contains("geometry images"), "{err}");
    let small = GeometryImageShape {
        name: "small".into(),
        image: Mat::zeros(16 * 16, 3),
        flipped_fraction: 0.0,
        area_distortion: 0.0,
    };
    let err = predict_geometry_images(&back, &[&small]).unwrap_err();
    assert!(matches!(err, CnnError::Shape { .. }), "{err}");
    // Metric learning has nothing to learn on geometry images.
    let mut with_ml = o.clone();
    with_ml.metric_learning = Some(MetricLearning::default());
    let err = train_geometry_images(&tr, &tl, &classes, &names, &with_ml, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("metric learning"), "{err}");
    // A `/1` file without the representation field (written before it existed) reads as a GW
    // model; a `/1` file claiming geometry images is refused.
    let text = meta_text(&path);
    assert!(
        text.contains("\"format\":\"noniso-gwcnn-model/2\""),
        "{text}"
    );
    let old = text
        .replace("\"representation\":\"gi\",", "")
        .replace("model/2", "model/1");
    assert_ne!(old, text);
    let old_path = dir.join("old_model.npz");
    with_meta(&path, &old, &old_path);
    assert_eq!(
        GwcnnModel::load(&old_path).expect("old").representation,
        Representation::Gw
    );
    let mixed_path = dir.join("mixed_model.npz");
    with_meta(&path, &text.replace("model/2", "model/1"), &mixed_path);
    let err = GwcnnModel::load(&mixed_path).unwrap_err();
    assert!(err.to_string().contains("noniso-gwcnn-model/2"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_torus_is_refused_with_its_file_named() {
    let dir = std::env::temp_dir().join(format!("noniso-gi-torus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ring.off");
    write_mesh(&noniso_mesh::fixtures::torus(1.0, 0.3, 24, 12), &path).unwrap();
    let err = prepare_geometry_images(
        &[(path.clone(), "ring.off".into())],
        &FeatureOptions::default(),
        &GeometryImageOptions::default(),
        false,
        &|_, _| {},
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("ring.off") && msg.contains("genus-0"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}
