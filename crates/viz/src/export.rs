//! Textured mesh export so renders can be inspected in MeshLab or Blender: Wavefront OBJ with an
//! MTL material and the checkerboard PNG, and glTF 2.0 (`.gltf` JSON with embedded base64
//! buffers, or binary `.glb`) with the texture embedded. Every file is written atomically.

use std::fmt::Write as _;
use std::path::Path;

use noniso_mesh::TriMesh;
use noniso_mesh::geometry::vertex_normals;
use noniso_mesh::io::atomic_write;
use serde_json::json;

use crate::error::{Result, VizError};
use crate::image::Image;

fn check_uv(mesh: &TriMesh, uv: &[[f64; 2]]) -> Result<()> {
    if uv.len() != mesh.n_vertices() {
        return Err(VizError::AttributeLength {
            what: "texture coordinates",
            got: uv.len(),
            expected: mesh.n_vertices(),
            of: "vertices",
        });
    }
    Ok(())
}

/// Writes `obj_path` (positions, texture coordinates, normals, faces `v/vt/vn`), a material
/// file next to it (same stem, `.mtl`) whose diffuse map is `texture`, written as
/// `<stem>_texture.png`. Returns the paths of the MTL and PNG files.
pub fn write_textured_obj(
    obj_path: impl AsRef<Path>,
    mesh: &TriMesh,
    uv: &[[f64; 2]],
    texture: &Image,
) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    check_uv(mesh, uv)?;
    let obj_path = obj_path.as_ref();
    let stem = obj_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into());
    let dir = obj_path.parent().unwrap_or(Path::new(""));
    let mtl_name = format!("{stem}.mtl");
    let png_name = format!("{stem}_texture.png");
    let normals = vertex_normals(mesh);
    let mut s = String::new();
    let _ = writeln!(s, "# noniso-viz textured mesh");
    let _ = writeln!(s, "mtllib {mtl_name}");
    for p in mesh.vertices() {
        let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
    }
    for t in uv {
        let _ = writeln!(s, "vt {} {}", t[0], t[1]);
    }
    for n in &normals {
        let _ = writeln!(s, "vn {} {} {}", n[0], n[1], n[2]);
    }
    let _ = writeln!(s, "usemtl checker");
    for f in mesh.faces() {
        let [a, b, c] = f.map(|i| i + 1);
        let _ = writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
    }
    let mtl = format!(
        "# noniso-viz material\nnewmtl checker\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {png_name}\n"
    );
    let mtl_path = dir.join(&mtl_name);
    let png_path = dir.join(&png_name);
    atomic_write(&png_path, &texture.encode_png()?)?;
    atomic_write(&mtl_path, mtl.as_bytes())?;
    atomic_write(obj_path, s.as_bytes())?;
    Ok((mtl_path, png_path))
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64_encode(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

fn pad4(v: &mut Vec<u8>, byte: u8) {
    while !v.len().is_multiple_of(4) {
        v.push(byte);
    }
}

/// The binary buffer and JSON document of a textured glTF 2.0 scene with one mesh. With
/// `embed_image_in_buffer` the PNG goes into the buffer (for GLB), otherwise it is a data URI.
fn build_gltf(
    mesh: &TriMesh,
    uv: &[[f64; 2]],
    texture: &Image,
    embed_image_in_buffer: bool,
) -> Result<(serde_json::Value, Vec<u8>)> {
    check_uv(mesh, uv)?;
    let normals = vertex_normals(mesh);
    let mut buf: Vec<u8> = Vec::new();
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in mesh.vertices() {
        for k in 0..3 {
            let x = p[k] as f32;
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
            buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    let pos_len = buf.len();
    for n in &normals {
        for k in 0..3 {
            buf.extend_from_slice(&(n[k] as f32).to_le_bytes());
        }
    }
    let nrm_off = pos_len;
    let uv_off = buf.len();
    for t in uv {
        // glTF puts the texture origin at the top-left: t' = 1 − v.
        buf.extend_from_slice(&(t[0] as f32).to_le_bytes());
        buf.extend_from_slice(&((1.0 - t[1]) as f32).to_le_bytes());
    }
    let idx_off = buf.len();
    for f in mesh.faces() {
        for &i in f {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    let idx_len = buf.len() - idx_off;
    let png = texture.encode_png()?;
    let n = mesh.n_vertices();
    let mut buffer_views = vec![
        json!({"buffer": 0, "byteOffset": 0, "byteLength": pos_len, "target": 34962}),
        json!({"buffer": 0, "byteOffset": nrm_off, "byteLength": pos_len, "target": 34962}),
        json!({"buffer": 0, "byteOffset": uv_off, "byteLength": n * 8, "target": 34962}),
        json!({"buffer": 0, "byteOffset": idx_off, "byteLength": idx_len, "target": 34963}),
    ];
    let image = if embed_image_in_buffer {
        pad4(&mut buf, 0);
        let off = buf.len();
        buf.extend_from_slice(&png);
        buffer_views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": png.len()}));
        json!({"bufferView": 4, "mimeType": "image/png"})
    } else {
        json!({"uri": format!("data:image/png;base64,{}", base64_encode(&png))})
    };
    pad4(&mut buf, 0);
    let doc = json!({
        "asset": {"version": "2.0", "generator": "noniso-viz"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "mesh"}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
            "indices": 3,
            "material": 0,
            "mode": 4
        }]}],
        "materials": [{
            "name": "checker",
            "pbrMetallicRoughness": {
                "baseColorTexture": {"index": 0},
                "metallicFactor": 0.0,
                "roughnessFactor": 1.0
            },
            "doubleSided": true
        }],
        "textures": [{"sampler": 0, "source": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        "images": [image],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
             "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5125, "count": mesh.n_faces() * 3, "type": "SCALAR"}
        ],
        "bufferViews": buffer_views,
        "buffers": [{"byteLength": buf.len()}]
    });
    Ok((doc, buf))
}

/// Encodes a textured mesh as a `.gltf` JSON document with the buffer and the PNG embedded as
/// base64 data URIs.
pub fn encode_gltf(mesh: &TriMesh, uv: &[[f64; 2]], texture: &Image) -> Result<Vec<u8>> {
    let (mut doc, buf) = build_gltf(mesh, uv, texture, false)?;
    doc["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64_encode(&buf)
    ));
    serde_json::to_vec_pretty(&doc).map_err(|e| VizError::Options(format!("json: {e}")))
}

/// Encodes a textured mesh as a binary glTF (`.glb`): header, JSON chunk, BIN chunk.
pub fn encode_glb(mesh: &TriMesh, uv: &[[f64; 2]], texture: &Image) -> Result<Vec<u8>> {
    let (doc, buf) = build_gltf(mesh, uv, texture, true)?;
    let mut json_bytes =
        serde_json::to_vec(&doc).map_err(|e| VizError::Options(format!("json: {e}")))?;
    pad4(&mut json_bytes, b' ');
    let total = 12 + 8 + json_bytes.len() + 8 + buf.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&0x4654_6C67u32.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(buf.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&buf);
    Ok(out)
}

/// Writes a textured glTF: binary `.glb` when the path ends in `.glb`, otherwise `.gltf` JSON
/// with embedded data.
pub fn write_gltf(
    path: impl AsRef<Path>,
    mesh: &TriMesh,
    uv: &[[f64; 2]],
    texture: &Image,
) -> Result<()> {
    let path = path.as_ref();
    let glb = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    let bytes = if glb {
        encode_glb(mesh, uv, texture)?
    } else {
        encode_gltf(mesh, uv, texture)?
    };
    atomic_write(path, &bytes)?;
    Ok(())
}
