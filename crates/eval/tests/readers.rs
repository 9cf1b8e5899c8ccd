//! Reader, dataset-loader and plot tests on small synthetic files in a temporary directory.

mod common;

use std::path::{Path, PathBuf};

use noniso_eval::*;

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("noniso-eval-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
    fn write(&self, rel: &str, text: &str) -> PathBuf {
        let p = self.0.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn vts_is_one_based_and_checked() {
    let p = Path::new("x.vts");
    assert_eq!(
        parse_vts("1\n5\r\n3\n\n", p, Some(5)).unwrap(),
        vec![0, 4, 2]
    );
    let e = parse_vts("1\n6\n", p, Some(5)).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::IndexOutOfRange {
                line: 2,
                value: 6,
                base: 1,
                n: 5,
                ..
            }
        ),
        "{e}"
    );
    // 0 is not a valid 1-based index.
    let e = parse_vts("0\n", p, None).unwrap_err();
    assert!(matches!(
        e,
        EvalError::IndexOutOfRange {
            line: 1,
            value: 0,
            ..
        }
    ));
    let e = parse_vts("2\nabc\n", p, None).unwrap_err().to_string();
    assert!(e.contains("x.vts:2") && e.contains("abc"), "{e}");
    // MATLAB-style integral floats are accepted.
    assert_eq!(parse_vts("2.0\n1e1\n", p, None).unwrap(), vec![1, 9]);
}

#[test]
fn map_index_base_and_nan_rows() {
    let p = Path::new("A_B.map");
    assert_eq!(IndexBase::for_map_method("BIM"), IndexBase::Zero);
    assert_eq!(
        IndexBase::for_map_method("WKSini_direct_BCICP"),
        IndexBase::One
    );
    assert_eq!(
        parse_map("0\n2\n1", p, IndexBase::Zero, Some(3), Some(3)).unwrap(),
        vec![Some(0), Some(2), Some(1)]
    );
    assert_eq!(
        parse_map("1\nNaN\n3\n", p, IndexBase::One, Some(3), Some(3)).unwrap(),
        vec![Some(0), None, Some(2)]
    );
    let e = parse_map("1\n2\n", p, IndexBase::One, Some(3), None).unwrap_err();
    assert!(matches!(
        e,
        EvalError::RowCount {
            got: 2,
            expected: 3,
            ..
        }
    ));
    let e = parse_map("0\n3\n", p, IndexBase::Zero, None, Some(3)).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::IndexOutOfRange {
                line: 2,
                value: 3,
                base: 0,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn test_pairs_and_segmentations() {
    let p = Path::new("test_pairs.txt");
    let pairs = parse_test_pairs("a\tb\r\nc_1\td_2\ne\tf", p).unwrap();
    assert_eq!(
        pairs,
        vec![
            ("a".into(), "b".into()),
            ("c_1".into(), "d_2".into()),
            ("e".into(), "f".into())
        ]
    );
    let e = parse_test_pairs("a\tb\nonly\n", p).unwrap_err().to_string();
    assert!(e.contains("test_pairs.txt:2"), "{e}");
    assert_eq!(
        parse_seg("1\n3\n2\n", Path::new("s"), Some(3)).unwrap(),
        vec![1, 3, 2]
    );
    assert!(parse_seg("1\n", Path::new("s"), Some(3)).is_err());
    assert!(parse_seg("x\n", Path::new("s"), None).is_err());
}

fn off_text(m: &noniso_mesh::TriMesh) -> String {
    let mut s = format!("OFF\n{} {} 0\n", m.n_vertices(), m.n_faces());
    for p in m.vertices() {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in m.faces() {
        s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    s
}

#[test]
fn pair_loader_and_dataset_check() {
    let dir = TempDir::new("dataset");
    let n = 4;
    let a = common::grid(n, n, 1.0, 1.0);
    let b = a.map_vertices(|p| [2.0 * p[0], p[1], 0.0]).unwrap();
    let nv = a.n_vertices();
    let base = "tosca_noniso_5k/vtx_5k";
    dir.write(&format!("{base}/shape_a.off"), &off_text(&a));
    dir.write(&format!("{base}/shape_b.off"), &off_text(&b));
    // Ground truth rows (1-based): vertices 0, 5, 24 correspond to themselves.
    dir.write(&format!("{base}/corres/shape_a.vts"), "1\n6\n25\n");
    dir.write(&format!("{base}/corres/shape_b.vts"), "1\n6\n25\n");
    // Mirrored ground truth on b: (i, j) -> (n - i, j).
    let m = common::mirror(n, n);
    let sym = [0usize, 5, 24]
        .map(|v| (m.targets[v] + 1).to_string())
        .join("\n");
    dir.write(&format!("{base}/corres/shape_a.sym.vts"), &sym);
    dir.write(&format!("{base}/corres/shape_b.sym.vts"), &sym);
    dir.write("tosca_noniso_5k/test_pairs.txt", "shape_a\tshape_b");
    // The identity map, 0-based for BIM and 1-based with a NaN row for PMF_hk.
    let bim: String = (0..nv).map(|v| format!("{v}\n")).collect();
    let pmf: String = (0..nv)
        .map(|v| {
            if v == 7 {
                "NaN\n".to_string()
            } else {
                format!("{}\n", v + 1)
            }
        })
        .collect();
    dir.write(&format!("{base}/maps/BIM/shape_a_shape_b.map"), &bim);
    dir.write(&format!("{base}/maps/PMF_hk/shape_a_shape_b.map"), &pmf);
    let labels: String = (0..nv)
        .map(|v| format!("{}\n", 1 + (v % (n + 1) >= 2) as usize))
        .collect();
    dir.write(
        &format!("{base}/segmentation/shape_a_shape_b.shape_a.seg.nonsym"),
        &labels,
    );
    dir.write(
        &format!("{base}/segmentation/shape_a_shape_b.shape_b.seg.nonsym"),
        &labels,
    );

    let pair = Pair::load(&dir.0, Dataset::ToscaNoniso5k, "shape_a", "shape_b").unwrap();
    assert_eq!(pair.ground_truth.source, vec![0, 5, 24]);
    assert_eq!(
        pair.ground_truth.target_sym.as_ref().unwrap()[0],
        m.targets[0]
    );
    assert_eq!(
        pair.map_methods(),
        vec!["BIM".to_string(), "PMF_hk".to_string()]
    );
    let bim_rows = pair.load_map_rows("BIM").unwrap();
    let pmf_rows = pair.load_map_rows("PMF_hk").unwrap();
    assert_eq!(bim_rows, (0..nv as u32).map(Some).collect::<Vec<_>>());
    for v in 0..nv {
        assert_eq!(pmf_rows[v], if v == 7 { None } else { Some(v as u32) });
    }
    // Identity on a stretched copy: zero geodesic error, conformal distortion 0.5 everywhere.
    let map = pair.load_map("BIM").unwrap();
    let (l1, l2) = pair.segmentations(false).unwrap().unwrap();
    assert!(pair.segmentations(true).unwrap().is_none());
    let r = evaluate(
        &pair.source,
        &pair.target,
        &map,
        &EvalInputs {
            ground_truth: Some(&pair.ground_truth),
            segmentation: Some((&l1, &l2)),
            ..Default::default()
        },
        &EvalOptions::default(),
    )
    .unwrap();
    let g = r.geodesic_error.as_ref().unwrap();
    assert_eq!((g.mean, g.sym_mean), (0.0, Some(0.0)));
    assert!((r.conformal_distortion.mean - 0.5).abs() < 1e-12);
    assert_eq!(r.segmentation_compatibility, Some(1.0));

    // The published-map benchmark over the (single) test pair.
    let sums = benchmark_published_maps(
        &dir.0,
        Dataset::ToscaNoniso5k,
        None,
        &EvalOptions::default(),
    )
    .unwrap();
    assert_eq!(sums.len(), 2);
    assert_eq!((sums[0].method.as_str(), sums[0].pairs), ("BIM", 1));
    assert_eq!(sums[0].geodesic_error.mean, 0.0);
    assert_eq!(sums[1].unmatched, 1);
    assert!((sums[1].conformal_distortion_median - 0.5).abs() < 1e-12);
    assert_eq!(methods_table(&sums).rows.len(), 2);
    assert_eq!(summary_series(&sums, true).len(), 2);

    let checks = check_dataset(&dir.0).unwrap();
    assert_eq!(checks.len(), 1);
    let c = &checks[0];
    assert_eq!(
        (c.meshes, c.vts_files, c.vts_rows, c.test_pairs, c.seg_files),
        (2, 4, 3, 1, 2)
    );
    assert_eq!(c.min_raw_index["BIM"], 0);
    assert_eq!(c.min_raw_index["PMF_hk"], 1);
    assert_eq!(c.unmatched_rows["PMF_hk"], 1);

    // A corrupted map is reported with its file and line.
    let bad: String = (0..nv)
        .map(|v| format!("{}\n", if v == 3 { 99 } else { v }))
        .collect();
    dir.write(&format!("{base}/maps/BIM/shape_a_shape_b.map"), &bad);
    let e = check_dataset(&dir.0).unwrap_err().to_string();
    assert!(
        e.contains("shape_a_shape_b.map:4") && e.contains("99"),
        "{e}"
    );
    // A ground-truth file with a row count different from the others.
    dir.write(&format!("{base}/maps/BIM/shape_a_shape_b.map"), &bim);
    dir.write(&format!("{base}/corres/shape_b.vts"), "1\n6\n");
    assert!(matches!(
        check_dataset(&dir.0).unwrap_err(),
        EvalError::RowCount { .. }
    ));
    assert!(Pair::load(&dir.0, Dataset::ToscaNoniso5k, "shape_a", "shape_b").is_err());
    let e = Pair::load(&dir.0, Dataset::ToscaNoniso5k, "shape_a", "nope").unwrap_err();
    assert!(matches!(e, EvalError::Missing { .. }));
}

#[test]
fn plots_and_tables() {
    let dir = TempDir::new("plots");
    let th = linspace(0.0, 0.25, 26);
    let good = Curve::cumulative(&[0.0, 0.01, 0.02, 0.05], &th);
    let bad = Curve::cumulative(&[0.1, 0.2, 0.3, 0.4], &th);
    let series = vec![Series::new("good <&>", good), Series::new("bad", bad)];
    let o = PlotOptions::default();
    let svg = curves_svg(&series, &o);
    assert_eq!(svg.matches("<polyline class=\"series\"").count(), 2);
    assert!(svg.contains("good &lt;&amp;&gt;"));
    // First series: (0, 0.25) -> left edge at 25 %, last point at the top right.
    let poly = svg.lines().find(|l| l.contains("polyline")).unwrap();
    let pts: Vec<&str> = poly
        .split("points=\"")
        .nth(1)
        .unwrap()
        .trim_end_matches("\"/>")
        .split(' ')
        .collect();
    assert_eq!(pts.len(), 26);
    let xy = |s: &str| -> (f64, f64) {
        let mut it = s.split(',').map(|v| v.parse::<f64>().unwrap());
        (it.next().unwrap(), it.next().unwrap())
    };
    let (x0, y0) = xy(pts[0]);
    let (x1, y1) = xy(pts[25]);
    let (top, bottom) = (36.0, 480.0 - 52.0);
    assert!(
        (x0 - 64.0).abs() < 0.01 && (y0 - (bottom - 0.25 * (bottom - top))).abs() < 0.01,
        "{x0} {y0}"
    );
    assert!(
        (x1 - (640.0 - 170.0)).abs() < 0.01 && (y1 - top).abs() < 0.01,
        "{x1} {y1}"
    );
    // The PNG draws the same curve: the pixel at the first series' last point has its colour.
    let p = dir.0.join("c.png");
    write_curves_png(&p, &series, &o).unwrap();
    write_curves_svg(dir.0.join("c.svg"), &series, &o).unwrap();
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (640, 480));
    let px = |x: f64, y: f64| {
        let i = 3 * (y as usize * 640 + x as usize);
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    assert_eq!(px(x0 + 1.0, y0), plot::PALETTE[0]);
    // The second series' curve is 0 at x = 0 (bottom left) in the second colour.
    assert_eq!(px(66.0, bottom - 1.0), plot::PALETTE[1]);
    let csv = curves_csv(&series);
    assert_eq!(csv.lines().count(), 1 + 52);
    assert!(csv.lines().nth(1).unwrap().starts_with("good <&>,0,0.25"));
    let t = Table {
        headers: vec!["a".into(), "b,c".into()],
        rows: vec![vec!["x|y".into(), "1".into()]],
    };
    assert_eq!(
        t.to_markdown(),
        "| a | b,c |\n| --- | --- |\n| x\\|y | 1 |\n"
    );
    assert_eq!(t.to_csv(), "a,\"b,c\"\nx|y,1\n");
}

/// The real datasets, when present: a quick check of one pair and its published maps (the full
/// scan is `check_dataset`, run by the xtask / the `eval_published` example).
#[test]
#[ignore = "needs the shared data (../shared/data or $NONISO_DATA); .ci/run runs it with --ignored"]
fn real_pair_loads_when_data_is_present() {
    let root = data_root();
    let paths = DatasetPaths::new(&root, Dataset::ToscaNoniso5k);
    assert!(
        paths.test_pairs().exists(),
        "no shared data under {} (set NONISO_DATA)",
        root.display()
    );
    let pairs = read_test_pairs(paths.test_pairs()).unwrap();
    assert_eq!(pairs.len(), 95);
    let (a, b) = &pairs[0];
    let pair = Pair::load(&root, Dataset::ToscaNoniso5k, a, b).unwrap();
    assert_eq!(pair.ground_truth.len(), 900);
    for m in pair.map_methods() {
        let rows = pair.load_map_rows(&m).unwrap();
        assert_eq!(rows.len(), pair.source.n_vertices());
    }
}
