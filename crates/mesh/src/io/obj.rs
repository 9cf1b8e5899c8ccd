//! Wavefront OBJ reader and writer. Only geometry is read: `v` positions and `f` faces
//! (`v`, `v/vt`, `v//vn`, `v/vt/vn` references, negative = relative indices, polygons
//! triangulated, a leading byte-order mark skipped); all objects and groups are merged into one mesh, keeping the file's vertex
//! numbering (so unreferenced vertices are reported rather than silently dropped, which is why
//! this reader is ours and not tobj's).

use std::fmt::Write as _;
use std::path::Path;

use super::RawMesh;
use super::off::parse_f64;
use crate::error::{MeshError, Result};

/// Parses OBJ text. `path` is used in error messages only.
pub fn parse_obj(text: &str, path: &Path) -> Result<RawMesh> {
    let err = |line: usize, m: String| MeshError::parse(path, format!("line {line}: {m}"));
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    let mut idx = Vec::new();
    // A UTF-8 byte-order mark would otherwise hide the first line's keyword.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (ln, raw) in text.lines().enumerate() {
        let ln = ln + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut it = line.split_whitespace();
        let key = it.next();
        if let Some(k) = key
            && k != k.to_ascii_lowercase()
            && matches!(k.to_ascii_lowercase().as_str(), "v" | "f" | "vt" | "vn")
        {
            return Err(err(
                ln,
                format!(
                    "keyword {k:?}: OBJ keywords are lower case (`{}`)",
                    k.to_ascii_lowercase()
                ),
            ));
        }
        match key {
            Some("v") => {
                let mut xyz = [0.0; 3];
                for (d, x) in xyz.iter_mut().enumerate() {
                    let t = it.next().ok_or_else(|| {
                        err(ln, format!("vertex has {d} coordinates, expected 3"))
                    })?;
                    *x = parse_f64(t).ok_or_else(|| err(ln, format!("bad number {t:?}")))?;
                }
                vertices.push(xyz);
            }
            Some("f") => {
                idx.clear();
                for t in it {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| err(ln, format!("bad face vertex reference {t:?}")))?;
                    let i = match i {
                        0 => return Err(err(ln, "face vertex index 0 (OBJ is 1-based)".into())),
                        i if i < 0 => {
                            let r = vertices.len() as i64 + i;
                            if r < 0 {
                                return Err(err(
                                    ln,
                                    format!(
                                        "relative face index {i} reaches before the first vertex ({} vertices defined so far)",
                                        vertices.len()
                                    ),
                                ));
                            }
                            r
                        }
                        i => i - 1,
                    };
                    idx.push(i);
                }
                if idx.len() < 3 {
                    return Err(err(
                        ln,
                        format!("face has {} vertices (at least 3 needed)", idx.len()),
                    ));
                }
                super::triangulate(&vertices, &idx, &mut faces).map_err(|m| err(ln, m))?;
            }
            _ => {}
        }
    }
    if vertices.is_empty() && faces.is_empty() {
        return Err(MeshError::parse(
            path,
            "no vertices or faces found (not an OBJ file?)",
        ));
    }
    Ok(RawMesh { vertices, faces })
}

/// Serializes as OBJ text; optional per-vertex texture coordinates are written as `vt` with
/// `f v/vt` references, and `mtl` adds `mtllib`/`usemtl` lines.
pub fn to_obj(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    uvs: Option<&[[f64; 2]]>,
    mtl: Option<(&str, &str)>,
) -> String {
    let mut s = String::with_capacity(vertices.len() * 40 + faces.len() * 30);
    s.push_str("# written by noniso\n");
    if let Some((lib, name)) = mtl {
        let _ = writeln!(s, "mtllib {lib}\nusemtl {name}");
    }
    for v in vertices {
        let _ = writeln!(s, "v {} {} {}", v[0], v[1], v[2]);
    }
    if let Some(uv) = uvs {
        for t in uv {
            let _ = writeln!(s, "vt {} {}", t[0], t[1]);
        }
    }
    for f in faces {
        if uvs.is_some() {
            let _ = writeln!(
                s,
                "f {a}/{a} {b}/{b} {c}/{c}",
                a = f[0] + 1,
                b = f[1] + 1,
                c = f[2] + 1
            );
        } else {
            let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
        }
    }
    s
}
