//! `cargo xtask fuzz [--seconds S] [--seed N]`: a bounded mutation fuzzer over every reader.
//!
//! Seeds are the files of `tests/bad_input/` and `fixtures/` plus inputs generated here (each
//! mesh format, glTF and GLB, maps, landmarks, `.vts`, `.npy`, `.npz`). Each round takes a seed
//! of the reader's kind, mutates it (bit flips, deleted / inserted / duplicated ranges,
//! truncation, a number token replaced by an extreme value, or random bytes), writes it to a
//! file with the reader's extension and reads it back. A read must return an error or a valid
//! value: a panic, a read slower than 5 s, or a single allocation larger than 64 × the input
//! plus 64 MiB fails the run, and the input is kept in `target/fuzz-crashes/` (move it to
//! `tests/bad_input/` with its expected message once fixed).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng, rngs::SmallRng};

use crate::pyenv::workspace_root;

/// Largest single allocation since the last reset (bytes), recorded while [`TRACK`] is set.
pub static MAX_ALLOC: AtomicUsize = AtomicUsize::new(0);
/// Set only during `cargo xtask fuzz`: the benches run with a plain relaxed load per allocation.
pub static TRACK: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn record(size: usize) {
    if TRACK.load(Ordering::Relaxed) {
        MAX_ALLOC.fetch_max(size, Ordering::Relaxed);
    }
}

/// The system allocator, recording the largest single request in [`MAX_ALLOC`].
pub struct Tracking;

#[allow(unsafe_code)]
// SAFETY: every call forwards to the system allocator unchanged; the wrapper only records
// the requested size.
unsafe impl std::alloc::GlobalAlloc for Tracking {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        record(l.size());
        // SAFETY: same layout contract as the caller's.
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        // SAFETY: `p` was allocated by `System` with `l`.
        unsafe { std::alloc::System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: std::alloc::Layout) -> *mut u8 {
        record(l.size());
        // SAFETY: as `alloc`.
        unsafe { std::alloc::System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, new: usize) -> *mut u8 {
        record(new);
        // SAFETY: `p` was allocated by `System` with `l`.
        unsafe { std::alloc::System.realloc(p, l, new) }
    }
}

type ReadFn = fn(&Path) -> Result<(), String>;

struct Reader {
    name: &'static str,
    ext: &'static str,
    read: ReadFn,
    seeds: Vec<Vec<u8>>,
}

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn mesh() -> noniso_mesh::TriMesh {
    noniso_mesh::fixtures::icosphere(1)
}

fn read_mesh(p: &Path) -> Result<(), String> {
    noniso_mesh::io::read_mesh(p).map(|_| ()).map_err(s)
}

fn read_map(p: &Path) -> Result<(), String> {
    let m = mesh();
    noniso_mesh::io::maps::read_map(p, &m, &m, false)
        .map(|_| ())
        .map_err(s)
}

fn read_landmarks(p: &Path) -> Result<(), String> {
    let m = mesh();
    noniso_mesh::io::maps::read_landmarks(p, false, Some((&m, &m)))
        .map(|_| ())
        .map_err(s)
}

fn read_vts(p: &Path) -> Result<(), String> {
    noniso_eval::readers::read_vts(p, Some(42))
        .map(|_| ())
        .map_err(s)
}

fn read_npy(p: &Path) -> Result<(), String> {
    noniso_mesh::io::npy::read_npy(p).map(|_| ()).map_err(s)
}

fn read_npz(p: &Path) -> Result<(), String> {
    noniso_mesh::io::npy::read_npz(p).map(|_| ()).map_err(s)
}

fn read_basis(p: &Path) -> Result<(), String> {
    noniso_spectral::LaplaceBasis::load_npz(p)
        .map(|_| ())
        .map_err(s)
}

fn read_model(p: &Path) -> Result<(), String> {
    noniso_gwcnn::pipeline::GwcnnModel::load(p)
        .map(|_| ())
        .map_err(s)
}

/// Files of `dir` whose name ends with one of `exts`.
fn files(dir: &Path, exts: &[&str]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        let mut paths: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
        paths.sort();
        for p in paths {
            let n = p.to_string_lossy().to_string();
            if exts.iter().any(|e| n.ends_with(e))
                && let Ok(b) = std::fs::read(&p)
            {
                out.push(b);
            }
        }
    }
    out
}

fn generated(tmp: &Path) -> Result<Vec<Reader>, String> {
    let root = workspace_root();
    let bad = root.join("tests").join("bad_input");
    let fix = root.join("fixtures");
    let m = mesh();
    let bytes_of = |name: &str, write: &dyn Fn(&Path) -> Result<(), String>| {
        let p = tmp.join(name);
        write(&p)?;
        std::fs::read(&p).map_err(s)
    };
    let mut off = files(&bad, &[".off"]);
    off.extend(files(&fix, &[".off"]));
    let mut obj = files(&bad, &[".obj"]);
    obj.push(bytes_of("seed.obj", &|p| {
        noniso_mesh::io::write_mesh(&m, p).map_err(s)
    })?);
    let mut ply = files(&bad, &[".ply"]);
    ply.push(bytes_of("seed.ply", &|p| {
        noniso_mesh::io::write_mesh(&m, p).map_err(s)
    })?);
    ply.push(
        String::from_utf8_lossy(&noniso_mesh::io::ply::to_ply(m.vertices(), m.faces()))
            .into_owned()
            .into_bytes(),
    );
    let uv: Vec<[f64; 2]> = m.vertices().iter().map(|p| [p[0], p[1]]).collect();
    let tex = noniso_viz::Image::new(4, 4, [200, 100, 50]);
    let mut gltf = files(&bad, &[".glb", ".gltf"]);
    gltf.push(noniso_viz::encode_glb(&m, &uv, &tex).map_err(s)?);
    let gltf_text = noniso_viz::encode_gltf(&m, &uv, &tex).map_err(s)?;
    let vmap: Vec<u8> = (0..m.n_vertices())
        .map(|i| format!("{}\n", (i * 5) % m.n_vertices()))
        .collect::<String>()
        .into_bytes();
    let precise = bytes_of("seed.precise", &|p| {
        let pm = noniso_mesh::PreciseMap {
            points: (0..m.n_vertices())
                .map(|i| noniso_mesh::SurfacePoint::new((i % m.n_faces()) as u32, [0.2, 0.3, 0.5]))
                .collect(),
        };
        noniso_mesh::io::maps::write_precise_map(p, &pm, &m).map_err(s)
    })?;
    let mtx = bytes_of("seed.mtx", &|p| {
        let pm = noniso_mesh::PreciseMap {
            points: (0..m.n_vertices())
                .map(|i| noniso_mesh::SurfacePoint::new((i % m.n_faces()) as u32, [0.6, 0.3, 0.1]))
                .collect(),
        };
        noniso_mesh::io::maps::write_precise_map_mtx(p, &pm, &m).map_err(s)
    })?;
    let mut maps = files(&fix, &[".vmap", ".precise"]);
    maps.extend([vmap, precise, mtx]);
    let landmarks = vec![b"0 1\n5, 7\n# c\n41 40\n".to_vec()];
    let vts = vec![
        (1..=42)
            .map(|i| format!("{i}\n"))
            .collect::<String>()
            .into_bytes(),
    ];
    let npy = vec![bytes_of("seed.npy", &|p| {
        noniso_mesh::io::npy::write_npy(p, &[3, 2], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).map_err(s)
    })?];
    let n = m.n_vertices();
    let npz = bytes_of("seed.npz", &|p| {
        let evecs: Vec<f64> = (0..n * 3).map(|i| (i as f64).cos()).collect();
        let mass = vec![1.0 / n as f64; n];
        noniso_mesh::io::npy::write_npz(
            p,
            &[
                ("evals", &[3], &[0.0, 1.0, 2.0]),
                ("evecs", &[n, 3], &evecs),
                ("mass", &[n], &mass),
            ],
        )
        .map_err(s)
    })?;
    // A real (untrained) model file, so the model reader's own fields are mutated, not only the
    // container.
    let model = bytes_of("seed_model.npz", &|p| {
        use noniso_gwcnn::cnn::{Cnn, CnnConfig};
        use noniso_gwcnn::pipeline::{
            DistanceKind, GridKind, GwcnnModel, Representation, Standardizer,
        };
        let cnn = Cnn::new(CnnConfig {
            in_channels: 2,
            side: 8,
            num_classes: 2,
            channels: vec![2, 2],
            hidden: 4,
            dropout: 0.0,
            seed: 1,
        })
        .map_err(s)?;
        GwcnnModel {
            representation: Representation::Gw,
            classes: vec!["a".into(), "b".into()],
            features: vec!["gc".into(), "cf".into()],
            points: 16,
            distance: DistanceKind::Geodesic,
            grid: GridKind::Distorted,
            side: 8,
            d0: None,
            standardizer: Standardizer {
                mean: vec![0.0, 1.0],
                std: vec![1.0, 2.0],
            },
            cnn,
            train_names: vec!["x.off".into(), "y.off".into()],
            margin: Some(1.5),
        }
        .save(p)
        .map_err(s)
    })?;
    Ok(vec![
        Reader {
            name: "OFF",
            ext: "off",
            read: read_mesh,
            seeds: off,
        },
        Reader {
            name: "OBJ",
            ext: "obj",
            read: read_mesh,
            seeds: obj,
        },
        Reader {
            name: "PLY (ascii and binary)",
            ext: "ply",
            read: read_mesh,
            seeds: ply,
        },
        Reader {
            name: "GLB",
            ext: "glb",
            read: read_mesh,
            seeds: gltf,
        },
        Reader {
            name: "glTF",
            ext: "gltf",
            read: read_mesh,
            seeds: vec![gltf_text],
        },
        Reader {
            name: "maps (vertex, precise, Matrix Market)",
            ext: "map",
            read: read_map,
            seeds: maps,
        },
        Reader {
            name: "landmarks",
            ext: "txt",
            read: read_landmarks,
            seeds: landmarks,
        },
        Reader {
            name: ".vts",
            ext: "vts",
            read: read_vts,
            seeds: vts,
        },
        Reader {
            name: ".npy",
            ext: "npy",
            read: read_npy,
            seeds: npy,
        },
        Reader {
            name: ".npz",
            ext: "npz",
            read: read_npz,
            seeds: vec![npz.clone()],
        },
        Reader {
            name: "basis .npz",
            ext: "npz",
            read: read_basis,
            seeds: vec![npz.clone()],
        },
        Reader {
            name: "model .npz",
            ext: "npz",
            read: read_model,
            seeds: vec![model, npz],
        },
    ])
}

const EXTREMES: [&str; 10] = [
    "1e308",
    "-1",
    "4294967296",
    "nan",
    "inf",
    "99999999999999999999",
    "0",
    "-0",
    "1e-320",
    "18446744073709551615",
];

fn mutate(seed: &[u8], rng: &mut SmallRng) -> Vec<u8> {
    let mut b = seed.to_vec();
    let rounds = 1 + rng.random_range(0..3);
    for _ in 0..rounds {
        let len = b.len();
        match rng.random_range(0..8) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 if len > 1 => {
                let i = rng.random_range(0..len);
                let j = (i + rng.random_range(1..=len.min(64))).min(len);
                b.drain(i..j);
            }
            2 => {
                let i = rng.random_range(0..=len);
                let n = rng.random_range(1..16);
                let ins: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                b.splice(i..i, ins);
            }
            3 if len > 0 => {
                b.truncate(rng.random_range(0..len));
            }
            4 if len > 1 => {
                let i = rng.random_range(0..len);
                let j = (i + rng.random_range(1..=len.min(256))).min(len);
                let copy = b[i..j].to_vec();
                let at = rng.random_range(0..=b.len());
                b.splice(at..at, copy);
            }
            5 => {
                // Replace the k-th number-like token by an extreme value.
                let text = String::from_utf8_lossy(&b).into_owned();
                let starts: Vec<usize> = text
                    .char_indices()
                    .filter(|&(i, c)| {
                        c.is_ascii_digit()
                            && (i == 0 || !text.as_bytes()[i - 1].is_ascii_alphanumeric())
                    })
                    .map(|(i, _)| i)
                    .collect();
                if !starts.is_empty() {
                    let i = starts[rng.random_range(0..starts.len())];
                    let j = text[i..]
                        .find(|c: char| {
                            !(c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+')
                        })
                        .map_or(text.len(), |k| i + k);
                    let mut t = text.clone();
                    t.replace_range(i..j, EXTREMES[rng.random_range(0..EXTREMES.len())]);
                    b = t.into_bytes();
                }
            }
            6 => {
                let n = rng.random_range(0..512);
                b = (0..n).map(|_| rng.random()).collect();
            }
            _ => {}
        }
    }
    b
}

pub fn run(args: &[&str]) -> Result<(), String> {
    let mut seconds = 60.0f64;
    let mut seed = 1u64;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match *a {
            "--seconds" => {
                seconds = it
                    .next()
                    .and_then(|x| x.parse().ok())
                    .ok_or("--seconds S")?
            }
            "--seed" => seed = it.next().and_then(|x| x.parse().ok()).ok_or("--seed N")?,
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let tmp = std::env::temp_dir().join(format!("noniso-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(s)?;
    let readers = generated(&tmp)?;
    let crashes = workspace_root().join("target").join("fuzz-crashes");
    let per = Duration::from_secs_f64(seconds / readers.len() as f64);
    let mut rng = SmallRng::seed_from_u64(seed);
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    TRACK.store(true, Ordering::Relaxed);
    let mut failures: Vec<String> = Vec::new();
    let mut rows = Vec::new();
    for r in &readers {
        let t0 = Instant::now();
        let (mut tried, mut errors) = (0usize, 0usize);
        let path = tmp.join(format!("input.{}", r.ext));
        while t0.elapsed() < per && !r.seeds.is_empty() {
            let input = if tried < r.seeds.len() {
                r.seeds[tried].clone()
            } else {
                mutate(&r.seeds[rng.random_range(0..r.seeds.len())], &mut rng)
            };
            std::fs::write(&path, &input).map_err(s)?;
            MAX_ALLOC.store(0, Ordering::Relaxed);
            let t = Instant::now();
            let res = std::panic::catch_unwind(|| (r.read)(&path));
            let dt = t.elapsed();
            let peak = MAX_ALLOC.load(Ordering::Relaxed);
            tried += 1;
            let bad = match res {
                Err(_) => Some("panicked".to_string()),
                Ok(_) if dt > Duration::from_secs(5) => {
                    Some(format!("took {:.1} s", dt.as_secs_f64()))
                }
                Ok(_) if peak > 64 * input.len() + (64 << 20) => Some(format!(
                    "allocated {peak} bytes at once for a {}-byte input",
                    input.len()
                )),
                Ok(Err(_)) => {
                    errors += 1;
                    None
                }
                Ok(Ok(())) => None,
            };
            if let Some(why) = bad {
                std::fs::create_dir_all(&crashes).map_err(s)?;
                let keep = crashes.join(format!(
                    "{}-{}.{}",
                    r.name
                        .split_whitespace()
                        .next()
                        .unwrap_or("reader")
                        .trim_matches('.'),
                    failures.len(),
                    r.ext
                ));
                std::fs::write(&keep, &input).map_err(s)?;
                failures.push(format!("{}: {why} ({})", r.name, keep.display()));
            }
        }
        rows.push((r.name, tried, errors));
    }
    TRACK.store(false, Ordering::Relaxed);
    std::panic::set_hook(hook);
    let _ = std::fs::remove_dir_all(&tmp);
    println!("| reader | inputs tried | rejected with an error | accepted |\n|---|---:|---:|---:|");
    for (name, tried, errors) in &rows {
        println!("| {name} | {tried} | {errors} | {} |", tried - errors);
    }
    println!(
        "\n{} inputs in {seconds:.0} s (seed {seed}); failures: {}",
        rows.iter().map(|r| r.1).sum::<usize>(),
        failures.len()
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "fuzz found {} failing inputs:\n  {}",
            failures.len(),
            failures.join("\n  ")
        ))
    }
}
