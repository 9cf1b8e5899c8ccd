//! Readers and writers: round trips through OBJ/OFF/PLY, PLY ascii and big-endian, tristrips,
//! glTF with a data-URI buffer and GLB, `.npy`/`.npz`, and that writes are atomic.

use noniso_mesh::TriMesh;
use noniso_mesh::fixtures;
use noniso_mesh::io::{self, npy};

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("noniso-io-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn same(a: &TriMesh, b: &TriMesh, tol: f64) {
    assert_eq!(a.faces(), b.faces());
    assert_eq!(a.n_vertices(), b.n_vertices());
    for (p, q) in a.vertices().iter().zip(b.vertices()) {
        for d in 0..3 {
            assert!((p[d] - q[d]).abs() <= tol, "{p:?} vs {q:?}");
        }
    }
}

#[test]
fn obj_off_ply_round_trip_exactly() {
    let m = fixtures::bumpy_sphere(2, 0.1);
    for ext in ["obj", "off", "ply"] {
        let p = tmp(&format!("rt.{ext}"));
        io::write_mesh(&m, &p).unwrap();
        let r = io::read_mesh(&p).unwrap();
        same(&m, &r, 0.0);
    }
}

fn ply_header(fmt: &str, nv: usize, faces_elem: &str) -> String {
    format!(
        "ply\nformat {fmt} 1.0\ncomment test\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n{faces_elem}end_header\n"
    )
}

#[test]
fn ply_ascii_big_endian_and_tristrips() {
    let pts = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ];
    // ascii with a quad (fan-triangulated) and an extra vertex property.
    let mut s = ply_header(
        "ascii",
        4,
        "element face 1\nproperty list uchar int vertex_indices\n",
    );
    for p in &pts {
        s += &format!("{} {} {} 255\n", p[0], p[1], p[2]);
    }
    s += "4 0 1 3 2\n";
    let pa = tmp("a.ply");
    std::fs::write(&pa, s).unwrap();
    let a = io::read_mesh(&pa).unwrap();
    assert_eq!(a.faces(), &[[0, 1, 3], [0, 3, 2]]);
    // binary big endian, same quad as a tristrip 0 1 2 3 with a -1 restart then nothing.
    let mut b = ply_header(
        "binary_big_endian",
        4,
        "element tristrips 1\nproperty list int int vertex_indices\n",
    )
    .into_bytes();
    for p in &pts {
        for x in p {
            b.extend_from_slice(&x.to_be_bytes());
        }
        b.push(7);
    }
    b.extend_from_slice(&5i32.to_be_bytes());
    for i in [0i32, 1, 2, 3, -1] {
        b.extend_from_slice(&i.to_be_bytes());
    }
    let pb = tmp("b.ply");
    std::fs::write(&pb, b).unwrap();
    let m = io::read_mesh(&pb).unwrap();
    // Strip 0 1 2 3 -> (0 1 2), (2 1 3) with alternating orientation: consistent normals.
    assert_eq!(m.faces(), &[[0, 1, 2], [2, 1, 3]]);
    assert_eq!(m.vertices()[3], [1.0, 1.0, 0.0]);
    assert!(m.report().inconsistent_orientation.is_empty());
}

fn gltf_json(buffer_uri: &str, len: usize, nv: usize, idx_off: usize, nidx: usize) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
"nodes":[{{"mesh":0,"translation":[10,0,0]}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
"buffers":[{{"byteLength":{len}{buffer_uri}}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{pl}}},{{"buffer":0,"byteOffset":{idx_off},"byteLength":{il}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{nv},"type":"VEC3","min":[0,0,0],"max":[1,1,1]}},
{{"bufferView":1,"componentType":5125,"count":{nidx},"type":"SCALAR"}}]}}"#,
        pl = nv * 12,
        il = nidx * 4
    )
}

#[test]
fn gltf_data_uri_and_glb() {
    let m = fixtures::icosphere(1);
    let mut buf = Vec::new();
    for p in m.vertices() {
        for x in p {
            buf.extend_from_slice(&(*x as f32).to_le_bytes());
        }
    }
    let idx_off = buf.len();
    for f in m.faces() {
        for i in f {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    let uri = format!(
        r#","uri":"data:application/octet-stream;base64,{}""#,
        io::gltf::base64_encode(&buf)
    );
    let json = gltf_json(&uri, buf.len(), m.n_vertices(), idx_off, 3 * m.n_faces());
    let p = tmp("t.gltf");
    std::fs::write(&p, &json).unwrap();
    let g = io::read_mesh(&p).unwrap();
    let shifted = m.map_vertices(|v| [v[0] + 10.0, v[1], v[2]]).unwrap();
    same(&shifted, &g, 1e-6);
    // GLB: JSON chunk + BIN chunk.
    let mut json = gltf_json("", buf.len(), m.n_vertices(), idx_off, 3 * m.n_faces()).into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    while buf.len() % 4 != 0 {
        buf.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + buf.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(&(buf.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&buf);
    let p = tmp("t.glb");
    std::fs::write(&p, &glb).unwrap();
    same(&shifted, &io::read_mesh(&p).unwrap(), 1e-6);
}

#[test]
fn npy_npz_round_trip_and_reject_bad() {
    let data: Vec<f64> = (0..12).map(|i| i as f64 * 0.5 - 1.0).collect();
    let p = tmp("a.npy");
    npy::write_npy(&p, &[3, 4], &data).unwrap();
    let a = npy::read_npy(&p).unwrap();
    assert_eq!(a.shape, vec![3, 4]);
    assert_eq!(a.data, data);
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(bytes.len() % 64, (12 * 8) % 64, "header padded to 64 bytes");
    let z = tmp("b.npz");
    npy::write_npz(
        &z,
        &[("evals", &[3], &data[..3]), ("evecs", &[2, 6], &data)],
    )
    .unwrap();
    let r = npy::read_npz(&z).unwrap();
    assert_eq!(r[0].0, "evals");
    assert_eq!(r[1].1.shape, vec![2, 6]);
    assert_eq!(r[1].1.data, data);
    // Truncated data is an error naming the problem.
    let t = tmp("t.npy");
    std::fs::write(&t, &bytes[..bytes.len() - 8]).unwrap();
    let e = npy::read_npy(&t).unwrap_err().to_string();
    assert!(e.contains("truncated data"), "{e}");
}

#[test]
fn failed_write_leaves_previous_file_intact() {
    let m = fixtures::icosphere(1);
    let p = tmp("atomic/keep.off");
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    io::write_mesh(&m, &p).unwrap();
    let before = std::fs::read(&p).unwrap();
    // Writing into a directory that does not exist fails and touches nothing else.
    let bad = tmp("no/such/dir/x.off");
    assert!(io::write_mesh(&m, &bad).is_err());
    assert_eq!(std::fs::read(&p).unwrap(), before);
    // Unknown extension is refused before anything is written.
    assert!(io::write_mesh(&m, tmp("atomic/x.stl")).is_err());
    assert!(!tmp("atomic/x.stl").exists());
    let leftovers: Vec<_> = std::fs::read_dir(p.parent().unwrap())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[cfg(unix)]
#[test]
fn a_symlink_output_replaces_its_target_and_stays_a_link() {
    let dir = tmp("links");
    std::fs::create_dir_all(&dir).unwrap();
    let real = dir.join("real.npy");
    let link = dir.join("link.npy");
    let _ = std::fs::remove_file(&link);
    npy::write_npy(&real, &[1], &[1.0]).unwrap();
    std::os::unix::fs::symlink("real.npy", &link).unwrap();
    npy::write_npy(&link, &[2], &[2.0, 3.0]).unwrap();
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(npy::read_npy(&real).unwrap().data, vec![2.0, 3.0]);
}

#[cfg(unix)]
#[test]
fn a_fifo_output_is_written_in_place() {
    let dir = tmp("fifo");
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("pipe");
    let _ = std::fs::remove_file(&fifo);
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success();
    assert!(ok, "mkfifo failed");
    let reader = {
        let f = fifo.clone();
        std::thread::spawn(move || std::fs::read(f).unwrap())
    };
    io::atomic_write(&fifo, b"hello").unwrap();
    assert_eq!(reader.join().unwrap(), b"hello");
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
}

#[cfg(unix)]
#[test]
fn a_character_device_output_is_written_in_place_not_replaced() {
    use std::os::unix::fs::FileTypeExt;
    // A null device made in a temporary folder (never a system path). mknod needs root;
    // without it the check runs on the FIFO test above only.
    let dir = tmp("dev");
    std::fs::create_dir_all(&dir).unwrap();
    let node = dir.join("null");
    let _ = std::fs::remove_file(&node);
    let made = std::process::Command::new("mknod")
        .arg(&node)
        .args(["c", "1", "3"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !made {
        eprintln!("mknod not permitted here; the character-device case is not exercised");
        return;
    }
    io::atomic_write(&node, b"data").unwrap();
    assert!(
        std::fs::metadata(&node)
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

#[test]
fn a_directory_output_is_refused_and_stale_temps_are_cleaned() {
    let dir = tmp("outdir");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let e = io::atomic_write(&dir.join("sub"), b"x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("directory"), "{e}");
    // A leftover of a killed run (a PID that cannot be running) goes on the next write.
    let stale = dir.join(".out.bin.4294967294.tmp");
    std::fs::write(&stale, b"partial").unwrap();
    io::atomic_write(&dir.join("out.bin"), b"full").unwrap();
    if std::path::Path::new("/proc/self").exists() {
        assert!(!stale.exists());
    }
    assert_eq!(std::fs::read(dir.join("out.bin")).unwrap(), b"full");
}

#[test]
fn a_concave_polygon_is_triangulated_inside_itself() {
    // The arrow-head quad (0,0) (2,0) (0.5,0.5) (0,2) has area 1; a fan from its first corner
    // (vertex 3) covers 3.
    let p = tmp("concave.off");
    std::fs::write(
        &p,
        "OFF\n4 1 0\n0 0 0\n2 0 0\n0.5 0.5 0\n0 2 0\n4 3 0 1 2\n",
    )
    .unwrap();
    let m = io::read_mesh(&p).unwrap();
    assert_eq!(m.n_faces(), 2);
    assert!((m.total_area() - 1.0).abs() < 1e-12, "{}", m.total_area());
    // The same polygon as an OBJ face and a PLY face.
    let o = tmp("concave.obj");
    std::fs::write(&o, "v 0 0 0\nv 2 0 0\nv 0.5 0.5 0\nv 0 2 0\nf 4 1 2 3\n").unwrap();
    assert!((io::read_mesh(&o).unwrap().total_area() - 1.0).abs() < 1e-12);
    let y = tmp("concave.ply");
    std::fs::write(
        &y,
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n2 0 0\n0.5 0.5 0\n0 2 0\n4 3 0 1 2\n",
    )
    .unwrap();
    assert!((io::read_mesh(&y).unwrap().total_area() - 1.0).abs() < 1e-12);
    // A convex pentagon keeps its fan (same faces as before).
    let c = tmp("pentagon.off");
    std::fs::write(
        &c,
        "OFF\n5 1 0\n1 0 0\n0.309 0.951 0\n-0.809 0.588 0\n-0.809 -0.588 0\n0.309 -0.951 0\n5 0 1 2 3 4\n",
    )
    .unwrap();
    assert_eq!(
        io::read_mesh(&c).unwrap().faces(),
        &[[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    );
}

#[test]
fn map_files_two_columns_refused_mtx_read_back_v2_named() {
    use noniso_mesh::io::maps;
    use noniso_mesh::{PointwiseMap, PreciseMap, SurfacePoint};
    let m = fixtures::icosphere(1);
    let n = m.n_vertices();
    // `i p[i]` per line: refused, naming the line and the fix.
    let two = tmp("two_col.map");
    let text: String = (0..n).map(|i| format!("{i} {}\n", (i * 7) % n)).collect();
    std::fs::write(&two, text).unwrap();
    let e = maps::read_map(&two, &m, &m, false).unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("2 columns"), "{e}");
    // A precise map written as Matrix Market reads back as the same points.
    let pm = PreciseMap {
        points: (0..n)
            .map(|i| {
                let f = (i * 3) % m.n_faces();
                SurfacePoint::new(f as u32, [0.2, 0.3, 0.5])
            })
            .collect(),
    };
    let mtx = tmp("p12.mtx");
    maps::write_precise_map_mtx(&mtx, &pm, &m).unwrap();
    let PointwiseMap::Precise(back) = maps::read_map(&mtx, &m, &m, false).unwrap() else {
        panic!("an .mtx reads as a precise map");
    };
    for (a, b) in pm.images(&m).iter().zip(back.images(&m)) {
        for d in 0..3 {
            assert!((a[d] - b[d]).abs() < 1e-12);
        }
    }
    // A future header version is named, not read as a vertex map.
    let v2 = tmp("v2.precise");
    std::fs::write(
        &v2,
        "# noniso precise-map v2 source_vertices=42\n0 0.2 0.3 0.5\n",
    )
    .unwrap();
    let e = maps::read_map(&v2, &m, &m, false).unwrap_err().to_string();
    assert!(e.contains("unsupported precise-map header"), "{e}");
}

#[test]
fn an_npy_shape_that_overflows_is_an_error() {
    let p = tmp("overflow.npy");
    let header = "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 536870912), }";
    let mut h = header.to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(h.len() as u16).to_le_bytes());
    bytes.extend_from_slice(h.as_bytes());
    bytes.extend_from_slice(&[0u8; 64]);
    std::fs::write(&p, bytes).unwrap();
    let e = npy::read_npy(&p).unwrap_err().to_string();
    assert!(
        e.contains("needs more than") || e.contains("more elements"),
        "{e}"
    );
}

#[test]
fn ply_index_lists_by_another_name_and_landmark_messages_in_file_values() {
    let y = tmp("indices.ply");
    std::fs::write(
        &y,
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
    )
    .unwrap();
    assert_eq!(io::read_mesh(&y).unwrap().n_faces(), 1);
    let m = fixtures::icosphere(1);
    let l = tmp("lm_zero.txt");
    std::fs::write(&l, "1 2\n0 5\n").unwrap();
    let e = io::maps::read_landmarks(&l, true, Some((&m, &m)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 2: landmark (0, 5)") && e.contains("1-based"),
        "{e}"
    );
}
