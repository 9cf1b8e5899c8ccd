//! `cargo xtask data check`: load and validate every mesh under the data directory.

use std::path::{Path, PathBuf};
use std::time::Instant;

use noniso_mesh::io::{MeshFormat, read_raw};
use noniso_mesh::validate::MeshOptions;

/// The data directory: `$NONISO_DATA` or `../shared/data` relative to the workspace root.
pub fn data_root() -> PathBuf {
    match std::env::var_os("NONISO_DATA") {
        Some(p) => PathBuf::from(p),
        None => crate::pyenv::workspace_root()
            .join("..")
            .join("shared")
            .join("data"),
    }
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, out);
        } else if MeshFormat::from_path(&p).is_some() {
            out.push(p);
        }
    }
}

/// Header counts for OFF files (vertices, faces) to compare with what was read.
fn off_header_counts(p: &Path) -> Option<(usize, usize)> {
    let text = std::fs::read_to_string(p).ok()?;
    let mut it = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(str::split_whitespace);
    let _ = it.next()?;
    Some((it.next()?.parse().ok()?, it.next()?.parse().ok()?))
}

pub fn check(args: &[&str]) -> Result<(), String> {
    let root = match args {
        [] => data_root(),
        [p] => PathBuf::from(p),
        _ => return Err("usage: cargo xtask data check [DIR]".into()),
    };
    if !root.is_dir() {
        return Err(format!(
            "data directory {} not found (set NONISO_DATA)",
            root.display()
        ));
    }
    let mut files = Vec::new();
    collect(&root, &mut files);
    if files.is_empty() {
        return Err(format!("no mesh files under {}", root.display()));
    }
    let t0 = Instant::now();
    let opts = MeshOptions::default();
    let mut failures = Vec::new();
    let mut unclean = 0usize;
    println!(
        "{:<44} {:>7} {:>7} {:>5} {:>5} {:>5} {:>9}  problems",
        "mesh", "verts", "faces", "comp", "bnd", "genus", "load_ms"
    );
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap_or(f).display().to_string();
        let t = Instant::now();
        let raw = match read_raw(f) {
            Ok(r) => r,
            Err(e) => {
                println!("{rel:<44} READ ERROR: {e}");
                failures.push(rel);
                continue;
            }
        };
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if let Some((nv, nf)) = off_header_counts(f).filter(|_| rel.ends_with(".off"))
            && (nv != raw.vertices.len() || nf > raw.faces.len())
        {
            {
                println!(
                    "{rel:<44} COUNT MISMATCH: header {nv} v / {nf} f, read {} v / {} f",
                    raw.vertices.len(),
                    raw.faces.len()
                );
                failures.push(rel.clone());
            }
        }
        let report = raw.report(&opts);
        let problems: Vec<String> = report
            .problems()
            .iter()
            .map(|(n, c)| format!("{c} {n}"))
            .collect();
        let (nc, nb, genus) = match raw
            .clone()
            .into_mesh(&MeshOptions::repairing().with_inconsistent_orientation(true))
        {
            Ok((m, _)) => (
                m.n_components().to_string(),
                m.boundary_loops().len().to_string(),
                m.genus().to_string(),
            ),
            Err(_) => ("-".into(), "-".into(), "-".into()),
        };
        if !problems.is_empty() {
            unclean += 1;
        }
        if !report.is_acceptable(&MeshOptions::repairing()) {
            failures.push(rel.clone());
        }
        println!(
            "{rel:<44} {:>7} {:>7} {nc:>5} {nb:>5} {genus:>5} {ms:>9.1}  {}",
            raw.vertices.len(),
            raw.faces.len(),
            if problems.is_empty() {
                "ok".to_string()
            } else {
                problems.join(", ")
            }
        );
    }
    println!(
        "\n{} files, {} with reported problems, {} not loadable (even with repair), {:.1} s",
        files.len(),
        unclean,
        failures.len(),
        t0.elapsed().as_secs_f64()
    );
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} files failed: {}",
            failures.len(),
            failures.join(", ")
        ))
    }
}
