//! glTF 2.0 / GLB reader (triangle primitives of every mesh reachable from the default scene,
//! with node transforms applied; buffers from the GLB blob, `data:` URIs or files beside the
//! asset). Uses the `gltf` crate without its `import` feature, so no image decoder is pulled in.

use std::path::Path;

use super::RawMesh;
use crate::error::{MeshError, Result};

/// Parses glTF JSON or GLB bytes; external buffers are resolved relative to `path`.
pub fn parse_gltf(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let err = |m: String| MeshError::parse(path, m);
    let raw =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| err(format!("glTF: {e}")))?;
    // gltf-json 1.4's validator indexes the accessors of a primitive before checking that
    // they exist (and panics on a dangling index): check those references first.
    let root = raw.document.into_json();
    let n_acc = root.accessors.len();
    for (mi, m) in root.meshes.iter().enumerate() {
        for (pi, prim) in m.primitives.iter().enumerate() {
            let refs = prim
                .attributes
                .values()
                .map(|a| a.value())
                .chain(prim.indices.iter().map(|a| a.value()));
            for a in refs {
                if a >= n_acc {
                    return Err(err(format!(
                        "glTF: mesh {mi} primitive {pi} references accessor {a}, but the file has {n_acc} accessors"
                    )));
                }
            }
        }
    }
    let g = gltf::Gltf {
        document: gltf::Document::from_json(root).map_err(|e| err(format!("glTF: {e}")))?,
        blob: raw.blob,
    };
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in g.document.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                err(format!(
                    "buffer {} refers to a missing GLB BIN chunk",
                    b.index()
                ))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let b64 = rest.split_once(";base64,").map(|(_, d)| d).ok_or_else(|| {
                        err(format!(
                            "buffer {}: only base64 data URIs are supported",
                            b.index()
                        ))
                    })?;
                    base64_decode(b64)
                        .ok_or_else(|| err(format!("buffer {}: invalid base64 data", b.index())))?
                } else {
                    let p = path.parent().unwrap_or(Path::new(".")).join(uri);
                    std::fs::read(&p).map_err(|e| MeshError::io(p, e))?
                }
            }
        };
        if data.len() < b.length() {
            return Err(err(format!(
                "buffer {} holds {} bytes, the asset declares {}",
                b.index(),
                data.len(),
                b.length()
            )));
        }
        buffers.push(data);
    }
    let mut out = RawMesh {
        vertices: Vec::new(),
        faces: Vec::new(),
    };
    let identity = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let roots: Vec<gltf::Node> = match g
        .document
        .default_scene()
        .or_else(|| g.document.scenes().next())
    {
        Some(s) => s.nodes().collect(),
        None => g.document.nodes().collect(),
    };
    let mut stack: Vec<(gltf::Node, [[f64; 4]; 4])> =
        roots.into_iter().map(|n| (n, identity)).collect();
    let mut guard = 0usize;
    while let Some((node, parent)) = stack.pop() {
        guard += 1;
        if guard > 1_000_000 {
            return Err(err("node hierarchy too deep or cyclic".into()));
        }
        let local = node.transform().matrix().map(|c| c.map(|x| x as f64));
        let world = mat_mul(&parent, &local);
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    return Err(err(format!(
                        "mesh {} primitive {}: mode {:?} (only triangle lists are read)",
                        mesh.index(),
                        prim.index(),
                        prim.mode()
                    )));
                }
                let here = format!("mesh {} primitive {}", mesh.index(), prim.index());
                // Check the accessors against their buffers first: the gltf crate's reader
                // returns nothing (or panics on a non-integer index type) when they disagree.
                let check = |a: &gltf::Accessor, what: &str| -> Result<()> {
                    let size = a.size();
                    let view = a.view().ok_or_else(|| {
                        err(format!(
                            "{here}: {what} accessor {} has no buffer view (sparse accessors are not read)",
                            a.index()
                        ))
                    })?;
                    let stride = view.stride().unwrap_or(size);
                    let need = match a.count() {
                        0 => Some(0),
                        c => (c - 1)
                            .checked_mul(stride)
                            .and_then(|x| x.checked_add(size))
                            .and_then(|x| x.checked_add(a.offset())),
                    };
                    if need.is_none_or(|n| n > view.length()) {
                        return Err(err(format!(
                            "{here}: {what} accessor {} declares {} elements, more than its buffer view {} ({} bytes) holds",
                            a.index(),
                            a.count(),
                            view.index(),
                            view.length()
                        )));
                    }
                    let blen = buffers.get(view.buffer().index()).map_or(0, Vec::len);
                    if view
                        .offset()
                        .checked_add(view.length())
                        .is_none_or(|e| e > blen)
                    {
                        return Err(err(format!(
                            "{here}: buffer view {} (bytes {}..+{}) lies outside buffer {} ({blen} bytes)",
                            view.index(),
                            view.offset(),
                            view.length(),
                            view.buffer().index()
                        )));
                    }
                    Ok(())
                };
                if let Some(a) = prim.get(&gltf::Semantic::Positions) {
                    if a.dimensions() != gltf::accessor::Dimensions::Vec3
                        || a.data_type() != gltf::accessor::DataType::F32
                    {
                        return Err(err(format!(
                            "{here}: POSITION accessor {} is {:?} of {:?}; glTF requires VEC3 of float",
                            a.index(),
                            a.dimensions(),
                            a.data_type()
                        )));
                    }
                    check(&a, "POSITION")?;
                }
                if let Some(a) = prim.indices() {
                    use gltf::accessor::DataType as D;
                    if !matches!(a.data_type(), D::U8 | D::U16 | D::U32)
                        || a.dimensions() != gltf::accessor::Dimensions::Scalar
                    {
                        return Err(err(format!(
                            "{here}: index accessor {} is {:?} of {:?}; glTF indices are scalar unsigned byte, short or int",
                            a.index(),
                            a.dimensions(),
                            a.data_type()
                        )));
                    }
                    check(&a, "index")?;
                }
                let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
                let pos: Vec<[f32; 3]> = reader
                    .read_positions()
                    .ok_or_else(|| {
                        err(format!(
                            "mesh {} primitive {} has no POSITION",
                            mesh.index(),
                            prim.index()
                        ))
                    })?
                    .collect();
                let base = out.vertices.len() as i64;
                for p in &pos {
                    let p = [p[0] as f64, p[1] as f64, p[2] as f64];
                    let mut q = [0.0; 3];
                    for (r, qr) in q.iter_mut().enumerate() {
                        *qr = world[0][r] * p[0]
                            + world[1][r] * p[1]
                            + world[2][r] * p[2]
                            + world[3][r];
                    }
                    out.vertices.push(q);
                }
                let idx: Vec<u32> = match reader.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..pos.len() as u32).collect(),
                };
                if !idx.len().is_multiple_of(3) {
                    return Err(err(format!(
                        "mesh {} primitive {}: {} indices is not a multiple of 3",
                        mesh.index(),
                        prim.index(),
                        idx.len()
                    )));
                }
                for t in idx.chunks_exact(3) {
                    out.faces
                        .push([base + t[0] as i64, base + t[1] as i64, base + t[2] as i64]);
                }
            }
        }
        for c in node.children() {
            stack.push((c, world));
        }
    }
    if out.faces.is_empty() {
        return Err(err("no triangle primitives found".into()));
    }
    Ok(out)
}

/// Column-major 4×4 product a·b.
fn mat_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for (j, cj) in c.iter_mut().enumerate() {
        for (i, cij) in cj.iter_mut().enumerate() {
            *cij = (0..4).map(|k| a[k][i] * b[j][k]).sum();
        }
    }
    c
}

/// Standard base64 (RFC 4648) decoding, ignoring whitespace; `None` on invalid input.
pub fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let mut acc = 0u32;
    let mut bits = 0u32;
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => break,
            b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return None,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

/// Standard base64 encoding with padding.
pub fn base64_encode(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for ch in data.chunks(3) {
        let b = [ch[0], *ch.get(1).unwrap_or(&0), *ch.get(2).unwrap_or(&0)];
        let n = ((b[0] as u32) << 16) | ((b[1] as u32) << 8) | b[2] as u32;
        for k in 0..4 {
            if k <= ch.len() {
                s.push(T[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}
