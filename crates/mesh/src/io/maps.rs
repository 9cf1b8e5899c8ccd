//! Map files (docs/formats.md): vertex maps (one target vertex per source vertex per line,
//! 0-based by default, 1-based for the published `.map`/`.vts` files), precise maps (header
//! `# noniso precise-map v1 source_vertices=N target_vertices=M target_faces=F`, then one
//! `face w0 w1 w2` line per source vertex), Matrix Market export of P12, and landmark files
//! (`source_vertex target_vertex` per line).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{MeshError, Result};
use crate::io::atomic_write;
use crate::map::{PointwiseMap, PreciseMap, SurfacePoint, VertexMap};
use crate::trimesh::TriMesh;

/// Header prefix that marks a precise-map file.
pub const PRECISE_HEADER: &str = "# noniso precise-map v1";

/// Writes a vertex map (0-based, or 1-based with `one_based`), atomically.
pub fn write_vertex_map(path: impl AsRef<Path>, map: &VertexMap, one_based: bool) -> Result<()> {
    let mut s = String::with_capacity(map.targets.len() * 6);
    let off = one_based as u32;
    for &t in &map.targets {
        let _ = writeln!(s, "{}", t + off);
    }
    atomic_write(path.as_ref(), s.as_bytes())
}

/// Reads a vertex map; `one_based` says how the file counts. Values must be whole numbers.
/// Length and range are checked by [`VertexMap::validate`] against meshes, or here when
/// `expect` gives (source vertices, target vertices).
pub fn read_vertex_map(
    path: impl AsRef<Path>,
    one_based: bool,
    expect: Option<(usize, usize)>,
) -> Result<VertexMap> {
    let p = path.as_ref();
    let text = std::fs::read_to_string(p).map_err(|e| MeshError::io(p, e))?;
    let mut targets = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let t = t.split('#').next().unwrap_or("").trim();
        let cols = t.split_whitespace().count();
        if cols > 1 {
            return Err(MeshError::parse(
                p,
                format!(
                    "line {}: {t:?} has {cols} columns, but a vertex map has one target index per line (row i is source vertex i); for an `i target` table keep only its second column",
                    ln + 1
                ),
            ));
        }
        let v: f64 = t
            .parse()
            .map_err(|_| MeshError::parse(p, format!("line {}: bad vertex index {t:?}", ln + 1)))?;
        if !v.is_finite() || v.fract() != 0.0 {
            return Err(MeshError::parse(
                p,
                format!("line {}: {t:?} is not a vertex index", ln + 1),
            ));
        }
        let v = v as i64 - one_based as i64;
        if v < 0 {
            return Err(MeshError::parse(
                p,
                format!(
                    "line {}: index {t} is below the first vertex ({} -based file)",
                    ln + 1,
                    if one_based { 1 } else { 0 }
                ),
            ));
        }
        if let Some((_, nt)) = expect
            && v as usize >= nt
        {
            return Err(MeshError::parse(
                p,
                format!(
                    "line {}: vertex {v} (0-based) but the target mesh has {nt} vertices",
                    ln + 1
                ),
            ));
        }
        targets.push(v as u32);
    }
    if let Some((ns, _)) = expect
        && targets.len() != ns
    {
        return Err(MeshError::parse(
            p,
            format!(
                "map has {} rows but the source mesh has {ns} vertices",
                targets.len()
            ),
        ));
    }
    Ok(VertexMap { targets })
}

/// Writes a precise map with its header, atomically.
pub fn write_precise_map(path: impl AsRef<Path>, map: &PreciseMap, target: &TriMesh) -> Result<()> {
    let mut s = String::with_capacity(map.points.len() * 64);
    let _ = writeln!(
        s,
        "{PRECISE_HEADER} source_vertices={} target_vertices={} target_faces={}",
        map.points.len(),
        target.n_vertices(),
        target.n_faces()
    );
    for p in &map.points {
        let _ = writeln!(
            s,
            "{} {:e} {:e} {:e}",
            p.face, p.bary[0], p.bary[1], p.bary[2]
        );
    }
    atomic_write(path.as_ref(), s.as_bytes())
}

fn header_field(h: &str, key: &str) -> Option<usize> {
    h.split_whitespace()
        .find_map(|t| t.strip_prefix(key)?.strip_prefix('=')?.parse().ok())
}

fn parse_precise(text: &str, p: &Path) -> Result<PreciseMap> {
    let mut lines = text.lines().enumerate();
    let (_, head) = lines
        .next()
        .ok_or_else(|| MeshError::parse(p, "empty file"))?;
    let n = header_field(head, "source_vertices")
        .ok_or_else(|| MeshError::parse(p, "line 1: precise-map header lacks source_vertices=N"))?;
    let mut points = Vec::with_capacity(n.min(text.len() / 8));
    for (ln, line) in lines {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut it = t.split_whitespace();
        let bad = || {
            MeshError::parse(
                p,
                format!("line {}: expected `face w0 w1 w2`, found {t:?}", ln + 1),
            )
        };
        let face: u32 = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let mut bary = [0.0; 3];
        for w in &mut bary {
            *w = it.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        }
        points.push(SurfacePoint { face, bary });
    }
    if points.len() != n {
        return Err(MeshError::parse(
            p,
            format!(
                "header says {n} source vertices but the file has {} rows (truncated?)",
                points.len()
            ),
        ));
    }
    Ok(PreciseMap { points })
}

/// Reads a precise map (the header is required).
pub fn read_precise_map(path: impl AsRef<Path>) -> Result<PreciseMap> {
    let p = path.as_ref();
    let text = std::fs::read_to_string(p).map_err(|e| MeshError::io(p, e))?;
    if !text.starts_with(PRECISE_HEADER) {
        return Err(MeshError::parse(
            p,
            format!("missing the `{PRECISE_HEADER}` header"),
        ));
    }
    parse_precise(&text, p)
}

/// Reads either kind of map, telling them apart by the precise-map header (whatever the
/// extension), and validates it against the meshes. `one_based` applies to vertex maps.
pub fn read_map(
    path: impl AsRef<Path>,
    source: &TriMesh,
    target: &TriMesh,
    one_based: bool,
) -> Result<PointwiseMap> {
    let p = path.as_ref();
    let text = std::fs::read_to_string(p).map_err(|e| MeshError::io(p, e))?;
    let wrap = |e: MeshError| match e {
        MeshError::Map(m) => MeshError::parse(p, m),
        e => e,
    };
    if text.starts_with(PRECISE_HEADER) {
        let m = parse_precise(&text, p)?;
        m.validate(source, target).map_err(wrap)?;
        Ok(PointwiseMap::Precise(m))
    } else if text.starts_with("%%MatrixMarket") {
        let m = parse_precise_mtx(&text, p, source, target)?;
        m.validate(source, target).map_err(wrap)?;
        Ok(PointwiseMap::Precise(m))
    } else if text.starts_with("# noniso precise-map") {
        Err(MeshError::parse(
            p,
            format!(
                "line 1: unsupported precise-map header {:?} (expected `{PRECISE_HEADER}`)",
                text.lines().next().unwrap_or("")
            ),
        ))
    } else {
        let m = read_vertex_map(
            p,
            one_based,
            Some((source.n_vertices(), target.n_vertices())),
        )?;
        Ok(PointwiseMap::Vertex(m))
    }
}

/// Reads the Matrix Market form of P12 that [`write_precise_map_mtx`] writes: per source row
/// at most three entries, the barycentric weights on target vertices that share a face.
fn parse_precise_mtx(
    text: &str,
    p: &Path,
    source: &TriMesh,
    target: &TriMesh,
) -> Result<PreciseMap> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('%') && !l.trim().is_empty());
    let bad = |ln: usize, m: String| MeshError::parse(p, format!("line {}: {m}", ln + 1));
    let (hl, head) = lines
        .next()
        .ok_or_else(|| MeshError::parse(p, "Matrix Market file without a size line"))?;
    let dims: Vec<usize> = head
        .split_whitespace()
        .map(|t| {
            t.parse()
                .map_err(|_| bad(hl, format!("bad size line {head:?}")))
        })
        .collect::<Result<_>>()?;
    let [rows, cols, _nnz] = dims[..] else {
        return Err(bad(
            hl,
            format!("size line {head:?} is not `rows cols entries`"),
        ));
    };
    if rows != source.n_vertices() || cols != target.n_vertices() {
        return Err(bad(
            hl,
            format!(
                "P12 is {rows} x {cols} but the meshes have {} and {} vertices",
                source.n_vertices(),
                target.n_vertices()
            ),
        ));
    }
    let mut entries: Vec<Vec<(u32, f64)>> = vec![Vec::new(); rows];
    for (ln, line) in lines {
        let t: Vec<&str> = line.split_whitespace().collect();
        let (Some(r), Some(c), Some(v)) = (
            t.first().and_then(|x| x.parse::<usize>().ok()),
            t.get(1).and_then(|x| x.parse::<usize>().ok()),
            t.get(2).and_then(|x| x.parse::<f64>().ok()),
        ) else {
            return Err(bad(
                ln,
                format!("bad entry {line:?} (expected `row col value`)"),
            ));
        };
        if r == 0 || r > rows || c == 0 || c > cols {
            return Err(bad(
                ln,
                format!("entry ({r}, {c}) outside the {rows} x {cols} matrix"),
            ));
        }
        entries[r - 1].push(((c - 1) as u32, v));
    }
    let vf = target.vertex_faces();
    let faces = target.faces();
    let points = entries
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let first = e
                .first()
                .ok_or_else(|| MeshError::parse(p, format!("row {} of P12 has no entry", i + 1)))?;
            let face = vf
                .of(first.0 as usize)
                .iter()
                .copied()
                .find(|&f| e.iter().all(|(c, _)| faces[f as usize].contains(c)))
                .ok_or_else(|| {
                    MeshError::parse(
                        p,
                        format!("row {} of P12: its target vertices share no face", i + 1),
                    )
                })?;
            let mut bary = [0.0; 3];
            for &(c, v) in e {
                let k = faces[face as usize]
                    .iter()
                    .position(|&x| x == c)
                    .expect("checked above");
                bary[k] += v;
            }
            Ok(SurfacePoint::new(face, bary))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(PreciseMap { points })
}

/// Writes P12 as a Matrix Market coordinate file (1-based, real general), atomically.
pub fn write_precise_map_mtx(
    path: impl AsRef<Path>,
    map: &PreciseMap,
    target: &TriMesh,
) -> Result<()> {
    let t = map.triplets(target);
    let mut s = String::with_capacity(t.len() * 32);
    let _ = writeln!(s, "%%MatrixMarket matrix coordinate real general");
    let _ = writeln!(
        s,
        "% noniso precise map P12: row = source vertex, column = target vertex"
    );
    let _ = writeln!(
        s,
        "{} {} {}",
        map.points.len(),
        target.n_vertices(),
        t.len()
    );
    for (r, c, v) in t {
        let _ = writeln!(s, "{} {} {:e}", r + 1, c + 1, v);
    }
    atomic_write(path.as_ref(), s.as_bytes())
}

/// Reads landmark pairs `source_vertex target_vertex` (0-based unless `one_based`), checking
/// the range against the meshes when given.
pub fn read_landmarks(
    path: impl AsRef<Path>,
    one_based: bool,
    meshes: Option<(&TriMesh, &TriMesh)>,
) -> Result<Vec<(u32, u32)>> {
    let p = path.as_ref();
    let text = std::fs::read_to_string(p).map_err(|e| MeshError::io(p, e))?;
    let mut out = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        let v: Vec<i64> = t
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<i64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| {
                MeshError::parse(
                    p,
                    format!("line {}: expected two vertex indices, found {t:?}", ln + 1),
                )
            })?;
        if v.len() != 2 {
            return Err(MeshError::parse(
                p,
                format!("line {}: expected two vertex indices, found {t:?}", ln + 1),
            ));
        }
        let (a, b) = (v[0] - one_based as i64, v[1] - one_based as i64);
        let base = if one_based { "1-based" } else { "0-based" };
        if a < 0 || b < 0 {
            return Err(MeshError::parse(
                p,
                format!(
                    "line {}: landmark ({}, {}) is below the first vertex of a {base} file{}",
                    ln + 1,
                    v[0],
                    v[1],
                    if one_based {
                        " (drop --one-based for a 0-based file)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if let Some((s, tg)) = meshes
            && (a as usize >= s.n_vertices() || b as usize >= tg.n_vertices())
        {
            return Err(MeshError::parse(
                p,
                format!(
                    "line {}: landmark ({}, {}) of a {base} file is out of range (source has {}, target {} vertices){}",
                    ln + 1,
                    v[0],
                    v[1],
                    s.n_vertices(),
                    tg.n_vertices(),
                    if one_based {
                        ""
                    } else {
                        " (pass --one-based for a 1-based file)"
                    }
                ),
            ));
        }
        out.push((a as u32, b as u32));
    }
    if out.is_empty() {
        return Err(MeshError::parse(p, "no landmarks found"));
    }
    Ok(out)
}
