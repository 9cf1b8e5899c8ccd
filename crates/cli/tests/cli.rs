//! The `noniso` binary end to end on the checked-in fixtures: JSON reports carry their named
//! fields, outputs are written, and bad input exits with a message naming the file.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_noniso"))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("noniso-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The member `name` of a read `.npz` archive (panics naming it when absent).
fn npz_member(
    arrays: &[(String, noniso_mesh::io::npy::NpyArray)],
    name: &str,
) -> noniso_mesh::io::npy::NpyArray {
    arrays
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("{name} missing"))
        .1
        .clone()
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

#[test]
fn info_reports_topology_as_json() {
    let v = json(
        &bin()
            .args(["info", "--json"])
            .arg(fixture("torus.off"))
            .output()
            .unwrap(),
    );
    assert_eq!(v["genus"], 1);
    assert_eq!(v["components"], 1);
    assert_eq!(v["valid"], true);
    assert!(v["timings"]["total_s"].as_f64().unwrap() >= 0.0);
}

#[test]
fn bad_input_exits_with_a_message_naming_the_file() {
    let bad =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_input/index_out_of_range.off");
    let out = bin().arg("info").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "invalid mesh -> exit 1");
    let out = bin()
        .args(["dnd"])
        .arg(&bad)
        .arg(&bad)
        .args(["--map", "x", "-o"])
        .arg(tmp("never.precise"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        msg.contains("index_out_of_range.off") && msg.contains("references vertex 9"),
        "{msg}"
    );
    assert!(!tmp("never.precise").exists());
}

#[test]
fn denoise_then_evaluate_a_fixture_pair() {
    let (src, tgt) = (
        fixture("sphere_bulge_source.off"),
        fixture("sphere_bulge_target.off"),
    );
    // The ground truth with every image moved to a vertex 2 rings away (a fixed walk), so
    // that denoising has something to remove.
    let target = noniso_mesh::io::read_mesh(&tgt).unwrap();
    let gt = noniso_mesh::io::maps::read_vertex_map(fixture("sphere_bulge_gt.vmap"), false, None)
        .unwrap();
    let nb = target.vertex_neighbors();
    let noisy_targets: Vec<u32> = gt
        .targets
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let a = nb.of(v as usize);
            let w = a[i % a.len()];
            let b = nb.of(w as usize);
            b[(i / 3) % b.len()]
        })
        .collect();
    let noisy = tmp("noisy.vmap");
    noniso_mesh::io::maps::write_vertex_map(
        &noisy,
        &noniso_mesh::VertexMap {
            targets: noisy_targets,
        },
        false,
    )
    .unwrap();
    let out_map = tmp("denoised.precise");
    let v = json(
        &bin()
            .arg("dnd")
            .arg(&src)
            .arg(&tgt)
            .arg("--map")
            .arg(&noisy)
            .args(["--k1", "40", "--k2", "30", "--json", "-o"])
            .arg(&out_map)
            .output()
            .unwrap(),
    );
    assert_eq!(v["mode"], "denoise");
    assert!(v["timings"]["total_s"].as_f64().unwrap() > 0.0);
    assert!(v["projection"]["fraction_faces_examined"].as_f64().unwrap() < 1.0);
    let text = std::fs::read_to_string(&out_map).unwrap();
    assert!(text.starts_with("# noniso precise-map v1"));
    // Evaluate the denoised map and the vertex-rounded ground truth against the dense ground truth.
    let eval = |map: &Path| {
        json(
            &bin()
                .arg("eval")
                .arg(&src)
                .arg(&tgt)
                .arg("--map")
                .arg(map)
                .arg("--gt")
                .arg(fixture("sphere_bulge_gt.vmap"))
                .arg("--json")
                .output()
                .unwrap(),
        )
    };
    let e = eval(&out_map);
    let g = e["geodesic_error"]["mean"].as_f64().unwrap();
    let en = eval(&noisy);
    let gn = en["geodesic_error"]["mean"].as_f64().unwrap();
    assert!(g < 0.05, "denoised geodesic error {g}");
    assert!(g < 0.8 * gn, "denoising must lower the error: {gn} -> {g}");
    let (c, cn) = (
        e["conformal_distortion"]["median_finite"].as_f64().unwrap(),
        en["conformal_distortion"]["median_finite"]
            .as_f64()
            .unwrap(),
    );
    assert!(
        c < cn,
        "denoising must lower the conformal distortion: {cn} -> {c}"
    );
    let e0 = eval(&fixture("sphere_bulge_gt.vmap"));
    assert_eq!(e0["geodesic_error"]["mean"].as_f64().unwrap(), 0.0);
    // The exact map keeps the orientation; `--json` says so without ground truth.
    let a = e0["orientation_agreement"].as_f64().unwrap();
    assert!(a > 0.9, "orientation agreement of the exact map {a}");
}

#[test]
fn basis_writes_an_npz_with_the_documented_arrays() {
    let out = tmp("basis.npz");
    let v = json(
        &bin()
            .args(["basis"])
            .arg(fixture("icosphere3.off"))
            .args(["-k", "10", "--json", "-o"])
            .arg(&out)
            .output()
            .unwrap(),
    );
    let evals = v["evals"].as_array().unwrap();
    assert_eq!(evals.len(), 10);
    assert!(evals[0].as_f64().unwrap().abs() < 1e-8);
    let arrays = noniso_mesh::io::npy::read_npz(&out).unwrap();
    let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["evals", "evecs", "mass"]);
}

#[test]
fn gw_plan_between_a_shape_and_the_grid() {
    // `noniso gw` on the bumpy sphere (60 samples) against the 8 × 8 grid ...
    let gw = || {
        let mut c = bin();
        c.arg("gw")
            .arg(fixture("bumpy_sphere.off"))
            .args(["--grid", "8", "--points", "60"]);
        c
    };
    // ... for 10 iterations with `extra` flags, its JSON report and plan written to `out`.
    let run = |extra: &[&str], out: &std::path::Path| {
        json(
            &gw()
                .args(["--iterations", "10"])
                .args(extra)
                .args(["--json", "-o"])
                .arg(out)
                .output()
                .unwrap(),
        )
    };
    let out = tmp("plan.npy");
    let v = run(&[], &out);
    assert_eq!(v["n0"], 64);
    assert_eq!(v["n"], 60);
    assert!(v["gw_objective"].as_f64().unwrap().is_finite());
    let plan = noniso_mesh::io::npy::read_npy(&out).unwrap();
    assert_eq!(plan.shape, vec![64, 60]);
    assert!(plan.data.iter().all(|x| x.is_finite() && *x >= 0.0));
    assert!(v["precision"].as_str().unwrap().starts_with("mixed"));
    // The all-f64, fixed-ω run from unextrapolated warm starts reaches the same plan (same
    // fixed points, other path).
    let out64 = tmp("plan64.npy");
    let v64 = run(
        &["--exact-f64", "--omega", "1", "--no-extrapolation"],
        &out64,
    );
    assert_eq!(v64["precision"], "f64");
    assert_eq!(v64["sinkhorn_overrelaxation"], 1.0);
    assert_eq!(v64["extrapolated_potentials"], false);
    assert_eq!(v["extrapolated_potentials"], true);
    // The start's product and one per iteration in f64; the mixed run forms some by f32
    // increments.
    assert_eq!(v64["exact_f64_products"], 11);
    assert!(v["exact_f64_products"].as_u64().unwrap() < 11);
    // --no-extrapolation alone really reaches the solver: same plan, other sweep count.
    let out_nx = tmp("plan_nx.npy");
    let vnx = run(&["--no-extrapolation"], &out_nx);
    assert_ne!(vnx["sinkhorn_iterations"], v["sinkhorn_iterations"]);
    // Relative L1 distance of two written plans to the default one.
    let rel_l1 = |other: &std::path::Path| -> f64 {
        let q = noniso_mesh::io::npy::read_npy(other).unwrap();
        let d: f64 = plan
            .data
            .iter()
            .zip(&q.data)
            .map(|(a, b)| (a - b).abs())
            .sum();
        d / plan.data.iter().sum::<f64>()
    };
    let l1_nx = rel_l1(&out_nx);
    assert!(l1_nx < 1e-6, "relative plan difference {l1_nx}");
    let l1 = rel_l1(&out64);
    assert!(l1 < 1e-6, "relative plan difference {l1}");
    // Out-of-range ω and η are refused with their names.
    for (flag, value, named) in [("--omega", "2.5", "omega"), ("--eta", "0", "--eta")] {
        let bad = gw()
            .args([flag, value, "-o"])
            .arg(tmp("bad.npy"))
            .output()
            .unwrap();
        assert!(!bad.status.success(), "{flag} {value} accepted");
        assert!(String::from_utf8_lossy(&bad.stderr).contains(named));
    }
    // --coupling writes π = [μ0]Γ[μ] of the same run; --samples says what the rows and
    // columns are: grid cells, and surface points given by face + barycentric weights.
    let (outc, samples) = (tmp("coupling.npy"), tmp("samples.npz"));
    let vc = run(
        &["--coupling", "--samples", samples.to_str().unwrap()],
        &outc,
    );
    assert!(vc["plan_kind"].as_str().unwrap().starts_with("coupling"));
    assert!(v["plan_kind"].as_str().unwrap().starts_with("density"));
    let pi = noniso_mesh::io::npy::read_npy(&outc).unwrap();
    let arrays = noniso_mesh::io::npy::read_npz(&samples).unwrap();
    let get = |name: &str| npz_member(&arrays, name);
    let (mu0, mu) = (get("grid_mu"), get("source_mu"));
    assert_eq!(get("grid_positions").shape, vec![64, 2]);
    assert_eq!(mu.shape, vec![60]);
    for i in 0..64 {
        let mut row = 0.0;
        for k in 0..60 {
            let want = mu0.data[i] * plan.data[i * 60 + k] * mu.data[k];
            assert!((pi.data[i * 60 + k] - want).abs() <= 1e-12 * want.max(1e-300));
            row += pi.data[i * 60 + k];
        }
        assert!(
            (row - mu0.data[i]).abs() < 1e-6 * mu0.data[i],
            "row {i}: {row}"
        );
    }
    // Positions are in the frame the CLI works in: the mesh scaled to unit area.
    let mesh = noniso_mesh::io::read_mesh(fixture("bumpy_sphere.off"))
        .unwrap()
        .scaled_to_unit_area()
        .0;
    let (pos, faces, bary) = (
        get("source_positions"),
        get("source_faces"),
        get("source_bary"),
    );
    assert_eq!(
        (pos.shape.clone(), bary.shape.clone()),
        (vec![60, 3], vec![60, 3])
    );
    for k in 0..60 {
        let f = mesh.faces()[faces.data[k] as usize];
        for c in 0..3 {
            let x: f64 = (0..3)
                .map(|j| bary.data[3 * k + j] * mesh.vertices()[f[j] as usize][c])
                .sum();
            assert!((x - pos.data[3 * k + c]).abs() < 1e-9, "sample {k}");
        }
    }
}

#[test]
fn gw_plan_between_two_meshes_with_their_samples() {
    // Mesh target: rows are the target's samples, and --samples describes both sides.
    let (out, samples) = (tmp("plan_mm.npy"), tmp("samples_mm.npz"));
    let v = json(
        &bin()
            .arg("gw")
            .arg(fixture("bumpy_sphere.off"))
            .arg(fixture("ellipsoid.off"))
            .args([
                "--points",
                "50",
                "--iterations",
                "8",
                "--alpha",
                "0.01",
                "--json",
            ])
            .arg("--samples")
            .arg(&samples)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap(),
    );
    assert_eq!((v["n0"].as_u64(), v["n"].as_u64()), (Some(50), Some(50)));
    assert_eq!(v["converged"], true);
    let plan = noniso_mesh::io::npy::read_npy(&out).unwrap();
    let arrays = noniso_mesh::io::npy::read_npz(&samples).unwrap();
    let get = |name: &str| npz_member(&arrays, name);
    let (mu0, mu) = (get("target_mu"), get("source_mu"));
    assert_eq!(get("target_positions").shape, vec![50, 3]);
    assert!(arrays.iter().all(|(n, _)| !n.starts_with("grid")));
    // The density's marginals: Γμ = 1 and Γᵀμ0 = 1 against the written measures.
    for i in 0..50 {
        let r: f64 = (0..50).map(|k| plan.data[i * 50 + k] * mu.data[k]).sum();
        let c: f64 = (0..50).map(|k| plan.data[k * 50 + i] * mu0.data[k]).sum();
        assert!(
            (r - 1.0).abs() < 1e-6 && (c - 1.0).abs() < 1e-6,
            "{i}: {r} {c}"
        );
    }
}

/// A dataset folder of fixture copies `s{i}.off` with their classes in `labels.txt`.
fn classify_dataset(tag: &str, entries: &[(&str, &str)]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("noniso-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut labels = String::new();
    for (i, (mesh, class)) in entries.iter().enumerate() {
        let name = format!("s{i}.off");
        std::fs::copy(fixture(mesh), dir.join(&name)).unwrap();
        labels.push_str(&format!("{name} {class}\n"));
    }
    std::fs::write(dir.join("labels.txt"), labels).unwrap();
    dir
}

/// A dataset folder of distinct generated shapes: blobs (ellipsoids and bumpy spheres, each
/// with its own axes or amplitude) and rings (tori, each with its own radii), so that no test
/// shape is a copy of a training shape.
fn distinct_shapes_dataset(tag: &str) -> std::path::PathBuf {
    use noniso_mesh::fixtures;
    let dir = std::env::temp_dir().join(format!("noniso-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shapes: Vec<(noniso_mesh::TriMesh, &str)> = vec![
        (fixtures::ellipsoid(2, [1.0, 0.8, 0.6]), "blob"),
        (fixtures::ellipsoid(2, [1.2, 1.0, 0.7]), "blob"),
        (fixtures::bumpy_sphere(2, 0.1), "blob"),
        (fixtures::bumpy_sphere(2, 0.2), "blob"),
        (fixtures::torus(1.0, 0.35, 24, 12), "ring"),
        (fixtures::torus(1.0, 0.45, 26, 12), "ring"),
        (fixtures::torus(1.2, 0.3, 28, 10), "ring"),
        (fixtures::torus(0.9, 0.4, 22, 12), "ring"),
    ];
    let mut labels = String::new();
    for (i, (m, class)) in shapes.iter().enumerate() {
        let name = format!("s{i}.off");
        noniso_mesh::io::write_mesh(m, dir.join(&name)).unwrap();
        labels.push_str(&format!("{name} {class}\n"));
    }
    std::fs::write(dir.join("labels.txt"), labels).unwrap();
    dir
}

#[test]
fn classify_train_then_eval_on_a_fixture_dataset() {
    // Two classes, four distinct shapes each; the stratified split holds out two of each.
    let dir = distinct_shapes_dataset("classify");
    let model = dir.join("model.npz");
    let v = json(
        &bin()
            .args(["classify", "train"])
            .arg(&dir)
            .args(["-o"])
            .arg(&model)
            .args([
                "--points",
                "48",
                "--side",
                "8",
                "--features",
                "gc,cf",
                "--siamese-epochs",
                "1",
                "--epochs",
                "60",
                "--json",
            ])
            .output()
            .unwrap(),
    );
    assert_eq!(v["command"], "classify train");
    assert_eq!(v["train_shapes"], 4);
    assert_eq!(v["dataset"]["classes"][1], "ring");
    assert!(v["metric_learning"]["margin"].as_f64().unwrap() > 0.0);
    assert!(v["timings"]["total_s"].as_f64().unwrap() > 0.0);
    assert!(model.is_file());
    let e = json(
        &bin()
            .args(["classify", "eval"])
            .arg(&dir)
            .args(["--model"])
            .arg(&model)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(e["n_test"], 4);
    // Held-out shapes never seen in training, two classes of two each: the majority rate is
    // 0.5, and a classifier that learned nothing cannot beat it.
    let acc = e["accuracy"].as_f64().unwrap();
    assert!(
        acc > 0.5,
        "accuracy {acc} on held-out shapes (majority rate 0.5)"
    );
    assert!(e["retrieval"]["map"].as_f64().unwrap() > 0.0);
    assert_eq!(e["predictions"].as_array().unwrap().len(), 4);
    // Unknown feature and missing labels file: clear errors.
    let out = bin()
        .args(["classify", "train"])
        .arg(&dir)
        .args(["-o", "/dev/null", "--features", "gc,hks"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown feature `hks`"));
    let out = bin()
        .args(["classify", "eval"])
        .arg(dir.join("nowhere"))
        .args(["--model"])
        .arg(&model)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("labels.txt"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn classify_with_geometry_images_trains_evaluates_and_refuses_a_torus() {
    let dir = classify_dataset(
        "classify-gi",
        &[
            ("ellipsoid.off", "long"),
            ("ellipsoid.off", "long"),
            ("ellipsoid.off", "long"),
            ("ellipsoid.off", "long"),
            ("bumpy_sphere.off", "bumpy"),
            ("bumpy_sphere.off", "bumpy"),
            ("bumpy_sphere.off", "bumpy"),
            ("bumpy_sphere.off", "bumpy"),
        ],
    );
    let model = dir.join("gi.npz");
    let v = json(
        &bin()
            .args(["classify", "train"])
            .arg(&dir)
            .args(["-o"])
            .arg(&model)
            .args([
                "--representation",
                "gi",
                "--side",
                "16",
                "--epochs",
                "20",
                "--json",
            ])
            .output()
            .unwrap(),
    );
    assert_eq!(v["representation"], "gi");
    assert_eq!(v["train_shapes"], 4);
    assert!(v["points"].is_null() && v["metric_learning"].is_null());
    assert_eq!(v["augmentation"], "none");
    let flipped = &v["geometry_images"]["flipped_faces_fraction"];
    assert!(flipped["max"].as_f64().unwrap() < 0.05, "{flipped}");
    assert!(
        v["geometry_images"]["area_distortion"]["mean"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    let e = json(
        &bin()
            .args(["classify", "eval"])
            .arg(&dir)
            .args(["--model"])
            .arg(&model)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(e["representation"], "gi");
    assert_eq!(e["n_test"], 4);
    // The two classes are copies of two meshes, so this checks that eval rebuilds the training
    // images and reuses the model, not generalization (crates/gwcnn/tests/gi_pipeline.rs has
    // held-out shapes of varied proportions and orientations).
    assert_eq!(e["accuracy"].as_f64().unwrap(), 1.0);
    let out = bin()
        .args(["classify", "train"])
        .arg(&dir)
        .args([
            "-o",
            "/dev/null",
            "--representation",
            "gi",
            "--siamese-epochs",
            "5",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("metric learning"));
    std::fs::copy(fixture("torus.off"), dir.join("s7.off")).unwrap();
    let out = bin()
        .args(["classify", "train"])
        .arg(&dir)
        .args([
            "-o",
            "/dev/null",
            "--representation",
            "gi",
            "--train-fraction",
            "1",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("s7.off") && err.contains("genus-0"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    // `noniso info MESH | head -0`: the reader is gone before the command prints.
    let mut child = bin()
        .args(["info", "--json"])
        .arg(fixture("torus.off"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        matches!(out.status.code(), Some(0) | Some(141)),
        "exit {:?}: {err}",
        out.status
    );
}

#[test]
fn an_output_naming_an_input_is_refused_and_the_input_kept() {
    let mesh = tmp("in_place.off");
    std::fs::copy(fixture("torus.off"), &mesh).unwrap();
    let before = std::fs::read(&mesh).unwrap();
    let out = bin()
        .args(["basis", "-k", "5", "-o"])
        .arg(&mesh)
        .arg(&mesh)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("also the input MESH"), "{err}");
    assert_eq!(std::fs::read(&mesh).unwrap(), before);
    // The same file through a symbolic link counts too.
    #[cfg(unix)]
    {
        let link = tmp("in_place_link.npz");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&mesh, &link).unwrap();
        let out = bin()
            .args(["basis", "-k", "5", "-o"])
            .arg(&link)
            .arg(&mesh)
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert_eq!(std::fs::read(&mesh).unwrap(), before);
    }
}

#[test]
fn options_that_would_write_unusable_outputs_are_refused() {
    let f = |n: &str| fixture(n);
    let out_path = tmp("never_written.npy");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = bin().args(args).output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    // gw: a 0 × 0 grid and an underflowing α.
    let (ok, err) = run(&[
        &os("gw"),
        f("ellipsoid.off").as_os_str(),
        &os("--grid"),
        &os("0"),
        &os("-o"),
        out_path.as_os_str(),
    ]);
    assert!(!ok && err.contains("--grid 0"), "{err}");
    let (ok, err) = run(&[
        &os("gw"),
        f("ellipsoid.off").as_os_str(),
        &os("--grid"),
        &os("8"),
        &os("--alpha"),
        &os("1e-300"),
        &os("-o"),
        out_path.as_os_str(),
    ]);
    assert!(!ok && err.contains("--alpha"), "{err}");
    // render: a NaN yaw and an image too large to allocate.
    for extra in [["--yaw", "nan"], ["--size", "70000"]] {
        let (ok, err) = run(&[
            &os("render"),
            f("sphere_bulge_source.off").as_os_str(),
            f("sphere_bulge_target.off").as_os_str(),
            &os("--map"),
            f("sphere_bulge_gt.vmap").as_os_str(),
            &os(extra[0]),
            &os(extra[1]),
            &os("-o"),
            tmp("never.png").as_os_str(),
        ]);
        assert!(!ok && err.contains(extra[0]), "{extra:?}: {err}");
    }
    // fmap: a basis with a negative vertex area, and a basis size of 0.
    let basis = tmp("neg_mass.npz");
    let m = noniso_mesh::io::read_mesh(f("sphere_bulge_source.off")).unwrap();
    let n = m.n_vertices();
    let evecs: Vec<f64> = (0..n * 3).map(|i| (i as f64).sin()).collect();
    let mut mass = vec![1.0 / n as f64; n];
    mass[7] = -0.5;
    noniso_mesh::io::npy::write_npz(
        &basis,
        &[
            ("evals", &[3], &[0.0, 1.0, 2.0]),
            ("evecs", &[n, 3], &evecs),
            ("mass", &[n], &mass),
        ],
    )
    .unwrap();
    let (ok, err) = run(&[
        &os("fmap"),
        f("sphere_bulge_source.off").as_os_str(),
        f("sphere_bulge_target.off").as_os_str(),
        &os("--map"),
        f("sphere_bulge_gt.vmap").as_os_str(),
        &os("--k1"),
        &os("3"),
        &os("--k2"),
        &os("3"),
        &os("--basis-src"),
        basis.as_os_str(),
        &os("-o"),
        out_path.as_os_str(),
    ]);
    assert!(!ok && err.contains("'mass' entry 7"), "{err}");
    let (ok, err) = run(&[
        &os("fmap"),
        f("sphere_bulge_source.off").as_os_str(),
        f("sphere_bulge_target.off").as_os_str(),
        &os("--map"),
        f("sphere_bulge_gt.vmap").as_os_str(),
        &os("--k1"),
        &os("0"),
        &os("-o"),
        out_path.as_os_str(),
    ]);
    assert!(!ok && err.contains("at least 1"), "{err}");
    assert!(!out_path.exists());
}

/// A write that fails midway (the file-size limit of `ulimit -f 1` stops it after 1 KiB, with
/// SIGXFSZ ignored so the write returns EFBIG): the command exits with an error naming the file,
/// the previous contents of the output are intact, and no temporary file is left beside it.
#[cfg(unix)]
#[test]
fn a_write_failing_midway_keeps_the_old_output_and_leaves_no_temp() {
    let dir = tmp("midway");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("basis.npz");
    std::fs::write(&out, "old contents").unwrap();
    let script = format!(
        "trap '' XFSZ; ulimit -f 1; exec \"$0\" basis -k 10 -o '{}' '{}'",
        out.display(),
        fixture("icosphere3.off").display()
    );
    let r = Command::new("bash")
        .arg("-c")
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_noniso"))
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "the limited write succeeded: {msg}");
    assert!(msg.contains("basis.npz"), "{msg}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old contents");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "basis.npz")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    // Without the limit the same command replaces the file (so the limit was what failed it).
    let r = bin()
        .args(["basis", "-k", "10", "-o"])
        .arg(&out)
        .arg(fixture("icosphere3.off"))
        .output()
        .unwrap();
    assert!(r.status.success());
    assert!(std::fs::metadata(&out).unwrap().len() > 1024);
}
