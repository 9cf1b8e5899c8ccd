//! `noniso match` and `noniso batch` end to end on generated fixture pairs: the maps written,
//! the JSON fields, repaired meshes with maps in the file's ids, a batch that resumes after a
//! killed run without redoing finished pairs or keeping half-written ones, and shards that
//! together cover every pair once.

use std::path::{Path, PathBuf};
use std::process::Command;

use noniso_mesh::fixtures;
use noniso_mesh::io::{maps, write_mesh};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_noniso"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("noniso-match-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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

/// The sphere pair's meshes, landmarks and ground truth (as a vertex map) in `d`.
fn sphere_files(d: &Path) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let pair = fixtures::sphere_pair(3, 14, 28);
    let (s, t, l, g) = (
        d.join("src.off"),
        d.join("tgt.off"),
        d.join("lm.txt"),
        d.join("gt.vmap"),
    );
    write_mesh(&pair.source, &s).unwrap();
    write_mesh(&pair.target, &t).unwrap();
    let mut text = String::new();
    for v in [0u32, 70, 150, 300, 420, 600, 640, 200] {
        let w = pair.ground_truth.points[v as usize].nearest_corner_vertex(&pair.target);
        text += &format!("{v} {w}\n");
    }
    std::fs::write(&l, text).unwrap();
    maps::write_vertex_map(&g, &pair.ground_truth.to_vertex_map(&pair.target), false).unwrap();
    (s, t, l, g)
}

fn geodesic_mean(src: &Path, tgt: &Path, map: &Path, gt: &Path, extra: &[&str]) -> f64 {
    let v = json(
        &bin()
            .arg("eval")
            .arg(src)
            .arg(tgt)
            .arg("--map")
            .arg(map)
            .arg("--gt")
            .arg(gt)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap(),
    );
    v["geodesic_error"]["mean"].as_f64().unwrap()
}

#[test]
fn match_writes_a_precise_map_and_its_reverse_with_a_self_describing_report() {
    let d = dir("match");
    let (s, t, l, g) = sphere_files(&d);
    let (o, r) = (d.join("m12.precise"), d.join("m21.precise"));
    let v = json(
        &bin()
            .arg("match")
            .arg(&s)
            .arg(&t)
            .arg("--landmarks")
            .arg(&l)
            .args(["--k", "40", "--dnd-k1", "40", "--dnd-k2", "30", "-o"])
            .arg(&o)
            .arg("--reverse-output")
            .arg(&r)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(v["methods"], "zoomout,dnd");
    assert_eq!(v["init"]["kind"], "landmarks");
    assert_eq!(v["output_kind"], "precise");
    assert_eq!(v["stages"][0]["method"], "zoomout");
    assert_eq!(v["stages"][0]["k1"], 40);
    assert_eq!(v["stages"][1]["output"], "precise");
    assert!(v["timings"]["total_s"].as_f64().unwrap() > 0.0);
    assert!(v["reverse"].is_array());
    let text = std::fs::read_to_string(&o).unwrap();
    assert!(text.starts_with(maps::PRECISE_HEADER));
    assert!(
        std::fs::read_to_string(&r)
            .unwrap()
            .starts_with(maps::PRECISE_HEADER)
    );
    let e = geodesic_mean(&s, &t, &o, &g, &[]);
    let constant = d.join("zero.vmap");
    std::fs::write(&constant, "0\n".repeat(642)).unwrap();
    let e0 = geodesic_mean(&s, &t, &constant, &g, &[]);
    assert!(e < 0.15 * e0, "match error {e}, constant map {e0}");
    // A method chain with a typo is refused with the known names.
    let out = bin()
        .arg("match")
        .arg(&s)
        .arg(&t)
        .args(["--method", "zoomout,dnn", "-o"])
        .arg(d.join("never.map"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        msg.contains("\"dnn\"") && msg.contains("zoomout, dnd, icp"),
        "{msg}"
    );
    assert!(!d.join("never.map").exists());
}

/// A target with a fin, a pinched vertex, an unreferenced vertex and a floating speck: refused
/// without --repair (with the flag named), matched with it, the map written in the file's ids
/// (one row per file vertex of the source, images among the file's target vertices), and the
/// ground truth indexed by the file read through the same ids.
#[test]
fn repair_runs_on_broken_files_and_writes_maps_in_the_files_ids() {
    let d = dir("repair");
    let pair = fixtures::ellipsoid_pair(3, 14, 28, [1.4, 1.0, 0.7]);
    let s = d.join("src.off");
    write_mesh(&pair.source, &s).unwrap();
    // The target file: the mesh, plus an unreferenced vertex, a floating tetrahedron, and a
    // fin triangle (present twice, opposite orientations) hanging off edge (f0, f1).
    let tm = &pair.target;
    let n = tm.n_vertices();
    let f0 = tm.faces()[0];
    let mut text = format!("OFF\n{} {} 0\n", n + 6, tm.n_faces() + 6);
    for p in tm.vertices() {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    let a = tm.vertices()[f0[0] as usize];
    text += &format!("{} {} {}\n", a[0] * 1.3, a[1] * 1.3, a[2] * 1.3); // n: fin apex
    text += "9 9 9\n"; // n+1: unreferenced
    for q in [
        [5.0, 5.0, 5.0],
        [5.2, 5.0, 5.0],
        [5.0, 5.2, 5.0],
        [5.0, 5.0, 5.2],
    ] {
        text += &format!("{} {} {}\n", q[0], q[1], q[2]); // n+2..n+5: speck
    }
    for f in tm.faces() {
        text += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    text += &format!("3 {} {} {n}\n3 {n} {} {}\n", f0[0], f0[1], f0[1], f0[0]);
    let sp = n + 2;
    for f in [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] {
        text += &format!("3 {} {} {}\n", sp + f[0], sp + f[1], sp + f[2]);
    }
    let t = d.join("broken.off");
    std::fs::write(&t, text).unwrap();
    let g = d.join("gt.vmap");
    maps::write_vertex_map(&g, &pair.ground_truth.to_vertex_map(tm), false).unwrap();
    // Landmarks in the files' ids (the target file's first n vertices are the mesh's).
    let l = d.join("lm.txt");
    let lm: String = [0u32, 90, 200, 333, 500, 610]
        .iter()
        .map(|&v| {
            format!(
                "{v} {}\n",
                pair.ground_truth.points[v as usize].nearest_corner_vertex(tm)
            )
        })
        .collect();
    std::fs::write(&l, lm).unwrap();
    let o = d.join("m.vmap");
    let run = |repair: bool| {
        let mut c = bin();
        c.arg("match").arg(&s).arg(&t).arg("--landmarks").arg(&l);
        c.args(["--method", "zoomout", "--k", "30"]);
        if repair {
            c.arg("--repair");
        }
        c.arg("-o").arg(&o).arg("--json").output().unwrap()
    };
    let out = run(false);
    assert_eq!(out.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        msg.contains("broken.off") && msg.contains("--repair"),
        "{msg}"
    );
    let v = json(&run(true));
    let rep = v["repair"]["target"].as_str().unwrap();
    assert!(rep.contains("set aside 1") && rep.contains("fin"), "{rep}");
    let m = maps::read_vertex_map(&o, false, None).unwrap();
    assert_eq!(m.targets.len(), pair.source.n_vertices());
    assert!(
        m.targets.iter().all(|&x| (x as usize) < n),
        "images are mesh vertices of the file"
    );
    let e = geodesic_mean(&s, &t, &o, &g, &["--repair"]);
    assert!(e < 0.05, "error through the repaired target {e}");
}

fn batch_pairs(d: &Path) -> PathBuf {
    let shapes = [
        ("a", fixtures::ellipsoid(2, [1.5, 1.0, 0.6])),
        ("b", fixtures::ellipsoid(2, [1.3, 1.0, 0.7])),
        ("c", fixtures::bumpy_sphere(2, 0.1)),
    ];
    let mut list = String::from("source,target\n");
    for (n, m) in &shapes {
        write_mesh(m, d.join(format!("{n}.off"))).unwrap();
    }
    for (a, _) in &shapes {
        for (b, _) in &shapes {
            if a != b {
                list += &format!("{a}.off,{b}.off\n");
            }
        }
    }
    let p = d.join("pairs.csv");
    std::fs::write(&p, list).unwrap();
    p
}

fn batch(list: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .arg("batch")
        .arg(list)
        .arg("--out")
        .arg(out)
        .args(["--method", "zoomout", "--k", "20", "--k0", "10", "--json"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn batch_resumes_after_a_killed_run_and_shards_cover_every_pair_once() {
    let d = dir("batch");
    let list = batch_pairs(&d);
    let out = d.join("out");
    // A killed run: start it, kill it once the first report exists.
    let mut child = bin()
        .arg("batch")
        .arg(&list)
        .arg("--out")
        .arg(&out)
        .args(["--method", "zoomout", "--k", "20", "--k0", "10"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let reports = out.join("reports");
    let finished = || -> Vec<String> {
        std::fs::read_dir(&reports)
            .map(|r| {
                r.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| !n.starts_with('.'))
                    .collect()
            })
            .unwrap_or_default()
    };
    let t = std::time::Instant::now();
    while finished().is_empty() && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let _ = child.kill();
    let _ = child.wait();
    let finished = finished();
    assert!(!finished.is_empty());
    // Damage the state the way a kill between the two writes would: one map without its
    // report, and a leftover temporary file.
    std::fs::write(out.join("maps").join(".x.map.999.tmp"), "half").unwrap();
    let v = json(&batch(&list, &out, &[]));
    assert_eq!(v["pairs"], 6);
    assert_eq!(v["failed"], 0);
    assert_eq!(
        v["skipped"].as_u64().unwrap() as usize,
        finished.len(),
        "finished pairs are not redone"
    );
    assert!(!out.join("maps").join(".x.map.999.tmp").exists());
    // Now remove one report (a kill after its map was written): only that pair is redone.
    std::fs::remove_file(reports.join("a__b.json")).unwrap();
    let v = json(&batch(&list, &out, &[]));
    assert_eq!(
        (v["ran"].as_u64(), v["skipped"].as_u64()),
        (Some(1), Some(5))
    );
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(table.lines().count(), 7, "{table}");
    assert!(table.lines().skip(1).all(|l| l.contains(",ok,")), "{table}");
    // Shards 1/2 and 2/2 cover every pair once; merge joins them.
    let (o1, o2) = (d.join("s1"), d.join("s2"));
    let v1 = json(&batch(&list, &o1, &["--shard", "1/2"]));
    let v2 = json(&batch(&list, &o2, &["--shard", "2/2", "--jobs", "2"]));
    assert_eq!(
        v1["pairs"].as_u64().unwrap() + v2["pairs"].as_u64().unwrap(),
        6
    );
    let names = |o: &Path| -> Vec<String> {
        std::fs::read_dir(o.join("maps"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect()
    };
    let (n1, n2) = (names(&o1), names(&o2));
    assert!(n1.iter().all(|n| !n2.contains(n)), "{n1:?} / {n2:?}");
    assert_eq!(n1.len() + n2.len(), 6);
    let merged = d.join("merged");
    let m = json(
        &bin()
            .args(["batch", "merge"])
            .arg(&o1)
            .arg(&o2)
            .arg("--out")
            .arg(&merged)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!((m["pairs"].as_u64(), m["ok"].as_u64()), (Some(6), Some(6)));
    assert!(merged.join("results.csv").exists());
    // Bad shard specifications are refused.
    let bad = batch(&list, &d.join("bad"), &["--shard", "3/2"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("I/N"));
    // The joint stages' flags are shared with `noniso match` and checked the same way, before
    // any output exists.
    let bad = batch(&list, &d.join("bad"), &["--elastic-degenerate", "1"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--elastic-degenerate"));
    assert!(!d.join("bad").exists());
}

/// `noniso rhm` from landmarks writes both precise maps with a JSON history, and refuses
/// inconsistent inputs (a reverse map without --map, one output named twice, a map of the wrong
/// length) with a clear error and no output.
#[test]
fn rhm_writes_both_maps_and_refuses_inconsistent_inputs() {
    let d = dir("rhm");
    let (s, t, l, g) = sphere_files(&d);
    let (o, r) = (d.join("r12.precise"), d.join("r21.precise"));
    let v = json(
        &bin()
            .arg("rhm")
            .arg(&s)
            .arg(&t)
            .arg("--landmarks")
            .arg(&l)
            .args(["--iterations", "60", "--samples", "150", "-o"])
            .arg(&o)
            .arg("--reverse-out")
            .arg(&r)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(v["init"], "landmarks");
    assert_eq!(v["history"].as_array().unwrap().len(), 60);
    assert!(v["history"][59]["e_reversibility"].as_f64().unwrap() > 0.0);
    assert!(v["timings"]["total_s"].as_f64().unwrap() > 0.0);
    for f in [&o, &r] {
        assert!(
            std::fs::read_to_string(f)
                .unwrap()
                .starts_with(maps::PRECISE_HEADER)
        );
    }
    let e = geodesic_mean(&s, &t, &o, &g, &[]);
    assert!(e < 0.1, "rhm error {e}");
    // The map into the other direction as --map: wrong length, named.
    let out = bin()
        .arg("rhm")
        .arg(&s)
        .arg(&t)
        .arg("--map")
        .arg(&r)
        .arg("-o")
        .arg(d.join("x12"))
        .arg("--reverse-out")
        .arg(d.join("x21"))
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && msg.contains("rows"), "{msg}");
    let out = bin()
        .arg("rhm")
        .arg(&s)
        .arg(&t)
        .arg("--landmarks")
        .arg(&l)
        .arg("-o")
        .arg(d.join("same"))
        .arg("--reverse-out")
        .arg(d.join("same"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("same file"));
    let out = bin()
        .arg("rhm")
        .arg(&s)
        .arg(&t)
        .arg("--reverse")
        .arg(&r)
        .arg("-o")
        .arg(d.join("y12"))
        .arg("--reverse-out")
        .arg(d.join("y21"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    for f in ["x12", "x21", "same", "y12", "y21"] {
        assert!(!d.join(f).exists(), "{f} written");
    }
}

/// `noniso elastic` from a perturbed map and its nearest-neighbour inverse: both precise maps
/// and the deformed source are written, the map gets better, the JSON history says what each
/// outer iteration did; mismatched inputs are refused with a clear error, and a failed run
/// leaves an existing output untouched and no temporary file behind.
#[test]
fn elastic_improves_a_perturbed_map_and_refuses_mismatched_inputs() {
    let d = dir("elastic");
    let (s, t, _l, g) = sphere_files(&d);
    let pair = fixtures::sphere_pair(3, 14, 28);
    let noisy = fixtures::ring_noise(&pair.ground_truth, &pair.target, 2, 11);
    let inv = noniso_refine::problem::nearest_inverse(
        &noniso_mesh::PointwiseMap::Precise(noisy.clone()),
        &pair.source,
        &pair.target,
    )
    .unwrap();
    let (p12, p21) = (d.join("start12.precise"), d.join("start21.vmap"));
    maps::write_precise_map(&p12, &noisy, &pair.target).unwrap();
    maps::write_vertex_map(&p21, &inv, false).unwrap();
    let (o, r, v12) = (
        d.join("e12.precise"),
        d.join("e21.precise"),
        d.join("v12.obj"),
    );
    // `noniso elastic SRC TGT --map P12 --reverse P21`, the rest to be added.
    let elastic_cmd = || {
        let mut c = bin();
        c.arg("elastic")
            .arg(&s)
            .arg(&t)
            .arg("--map")
            .arg(&p12)
            .arg("--reverse")
            .arg(&p21);
        c
    };
    let v = json(
        &elastic_cmd()
            .args(["--iterations", "40", "-o"])
            .arg(&o)
            .arg("--reverse-out")
            .arg(&r)
            .arg("--deformed-out")
            .arg(&v12)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(v["model"], "bijective");
    let h = v["history"].as_array().unwrap();
    assert!(!h.is_empty() && h.len() <= 40);
    assert!(h[0]["forward"]["lbfgs_iterations"].as_u64().unwrap() > 0);
    assert!(h[0]["reverse"]["membrane"].as_f64().unwrap() > 0.0);
    assert!(v["timings"]["total_s"].as_f64().unwrap() > 0.0);
    assert_eq!(v["parameters"]["alpha"].as_f64(), Some(20.0));
    assert_eq!(v["parameters"]["degenerate"].as_f64(), Some(1e-3));
    let (before, after) = (
        geodesic_mean(&s, &t, &p12, &g, &[]),
        geodesic_mean(&s, &t, &o, &g, &[]),
    );
    assert!(after < 0.7 * before, "geodesic error {before} → {after}");
    // The deformed source is a mesh noniso reads, with M1's connectivity.
    let info = bin().arg("info").arg(&v12).output().unwrap();
    assert!(info.status.success());
    assert!(
        String::from_utf8_lossy(&info.stdout).contains(&format!("faces {}", pair.source.n_faces()))
    );
    // The injective model needs no reverse map.
    let oi = d.join("i12.precise");
    let vi = json(
        &bin()
            .arg("elastic")
            .arg(&s)
            .arg(&t)
            .arg("--map")
            .arg(&p12)
            .args(["--injective", "--iterations", "5", "--eta", "0.01", "-o"])
            .arg(&oi)
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(vi["model"], "injective");
    assert!(vi["history"][0]["reverse"].is_null());
    // Mismatched inputs: the reverse map given as the forward one (wrong length, named), with an
    // existing output that must survive untouched.
    std::fs::write(d.join("keep"), "old contents").unwrap();
    let out = bin()
        .arg("elastic")
        .arg(&s)
        .arg(&t)
        .arg("--map")
        .arg(&r)
        .arg("--reverse")
        .arg(&o)
        .arg("-o")
        .arg(d.join("keep"))
        .arg("--reverse-out")
        .arg(d.join("x21"))
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && msg.contains("rows"), "{msg}");
    assert_eq!(
        std::fs::read_to_string(d.join("keep")).unwrap(),
        "old contents"
    );
    // A degenerate threshold that is no fraction of an area is refused, naming the flag, by
    // `noniso elastic` and by the elastic stage of `noniso match`; the output is kept.
    let refused = |cmd: &mut std::process::Command, flag: &str| {
        let out = cmd.arg("-o").arg(d.join("keep")).output().unwrap();
        let msg = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.code() == Some(2) && msg.contains(flag), "{msg}");
        assert_eq!(
            std::fs::read_to_string(d.join("keep")).unwrap(),
            "old contents"
        );
    };
    refused(
        elastic_cmd()
            .arg("--degenerate=nan")
            .arg("--reverse-out")
            .arg(d.join("x21")),
        "--degenerate",
    );
    refused(
        bin().arg("match").arg(&s).arg(&t).args([
            "--method",
            "zoomout,rhm,elastic",
            "--elastic-degenerate",
            "1.5",
        ]),
        "--elastic-degenerate",
    );
    // The bijective model without a reverse map; an output naming an input; two outputs alike.
    let out = bin()
        .arg("elastic")
        .arg(&s)
        .arg(&t)
        .arg("--map")
        .arg(&p12)
        .arg("-o")
        .arg(d.join("y12"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = bin()
        .arg("elastic")
        .arg(&s)
        .arg(&t)
        .arg("--map")
        .arg(&p12)
        .arg("--reverse")
        .arg(&p21)
        .arg("-o")
        .arg(&p12)
        .arg("--reverse-out")
        .arg(d.join("z21"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        std::fs::read_to_string(&p12)
            .unwrap()
            .starts_with(maps::PRECISE_HEADER)
    );
    let out = bin()
        .arg("elastic")
        .arg(&s)
        .arg(&t)
        .arg("--map")
        .arg(&p12)
        .arg("--reverse")
        .arg(&p21)
        .arg("-o")
        .arg(d.join("w"))
        .arg("--reverse-out")
        .arg(d.join("w"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("same file"));
    for f in ["x21", "y12", "z21", "w"] {
        assert!(!d.join(f).exists(), "{f} written");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
