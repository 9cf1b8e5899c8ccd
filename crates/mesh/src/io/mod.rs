//! Mesh and array file I/O: OBJ, OFF, PLY (ascii, binary little/big endian) and glTF/GLB
//! readers; OBJ, OFF and PLY writers; NumPy `.npy`/`.npz`. Every write is atomic.

pub mod npy;

use std::io::Write;
use std::path::Path;

use crate::error::{MeshError, Result};

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, flushed and
/// renamed over the destination, so a failure never leaves a half-written file.
///
/// Only regular files (and new paths) get the temp-and-rename:
/// - `-` writes to standard output;
/// - a symbolic link is followed, and the file it points at is replaced atomically (the link
///   stays a link);
/// - a FIFO or a character device (`/dev/stdout`, `/dev/null`, a pipe) is written in place;
/// - a directory, block device or socket is refused with an error naming it.
///
/// Temporary files `.NAME.PID.tmp` left beside `path` by killed runs (PID no longer running,
/// checked through `/proc` where it exists) are removed on the next write to `path`; elsewhere
/// they may be deleted by hand.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    if path.as_os_str() == "-" {
        let mut out = std::io::stdout().lock();
        return out
            .write_all(bytes)
            .and_then(|()| out.flush())
            .map_err(|e| MeshError::io(path, e));
    }
    let resolved = resolve_link(path)?;
    let path = resolved.as_path();
    if let Ok(m) = std::fs::metadata(path)
        && !m.is_file()
    {
        return write_special(path, &m, bytes);
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| MeshError::io(path, std::io::Error::other("not a file path")))?;
    let name = name.to_string_lossy();
    remove_stale_temps(dir, &name);
    let tmp = dir.join(format!(".{}.{}.tmp", name, std::process::id()));
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(MeshError::io(path, e));
    }
    Ok(())
}

/// The file a (chain of) symbolic link(s) finally names, or `path` itself. A dangling link
/// resolves to the path it points at, which is then created.
fn resolve_link(path: &Path) -> Result<std::path::PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let t = std::fs::read_link(&p).map_err(|e| MeshError::io(&p, e))?;
                p = if t.is_absolute() {
                    t
                } else {
                    p.parent().unwrap_or(Path::new(".")).join(t)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(MeshError::io(
        path,
        std::io::Error::other("too many levels of symbolic links"),
    ))
}

/// Writes to an existing path that is not a regular file: in place for FIFOs and character
/// devices, refused otherwise.
fn write_special(path: &Path, m: &std::fs::Metadata, bytes: &[u8]) -> Result<()> {
    let refuse = |what: &str| {
        Err(MeshError::io(
            path,
            std::io::Error::other(format!(
                "is a {what}; name a regular file (or `-` for standard output)"
            )),
        ))
    };
    if m.is_dir() {
        return refuse("directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_block_device() {
            return refuse("block device");
        }
        if t.is_socket() {
            return refuse("socket");
        }
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| MeshError::io(path, e))?;
    f.write_all(bytes)
        .and_then(|()| f.flush())
        .map_err(|e| MeshError::io(path, e))
}

/// Removes `.NAME.PID.tmp` files in `dir` whose process is gone (only where `/proc` exists).
fn remove_stale_temps(dir: &Path, name: &str) {
    let proc = Path::new("/proc/self");
    if !proc.exists() {
        return;
    }
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let f = e.file_name();
        let f = f.to_string_lossy();
        let Some(pid) = f
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".tmp"))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Triangulates the polygon `idx` (vertex indices into `vertices`) into `faces`: a triangle
/// as is; a convex polygon as a fan from its first corner; a concave simple polygon by ear
/// clipping in the plane of its Newell normal. A self-intersecting polygon is refused. Polygons
/// whose corners are not all known yet (indices out of range) or that have no area are
/// fan-triangulated and left to validation, which names the problem.
pub(crate) fn triangulate(
    vertices: &[[f64; 3]],
    idx: &[i64],
    faces: &mut Vec<[i64; 3]>,
) -> std::result::Result<(), String> {
    let k = idx.len();
    let fan = |faces: &mut Vec<[i64; 3]>| {
        for c in 1..k - 1 {
            faces.push([idx[0], idx[c], idx[c + 1]]);
        }
    };
    if k <= 3 {
        fan(faces);
        return Ok(());
    }
    let Some(p) = idx
        .iter()
        .map(|&i| {
            usize::try_from(i)
                .ok()
                .and_then(|i| vertices.get(i).copied())
        })
        .collect::<Option<Vec<[f64; 3]>>>()
    else {
        fan(faces);
        return Ok(());
    };
    let mut n = [0.0; 3];
    for i in 0..k {
        let (a, b) = (p[i], p[(i + 1) % k]);
        n[0] += (a[1] - b[1]) * (a[2] + b[2]);
        n[1] += (a[2] - b[2]) * (a[0] + b[0]);
        n[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    // A self-intersecting polygon (a bow-tie) can have a zero Newell normal: take the plane
    // of its largest corner triangle instead, so the simplicity test below still runs.
    let len = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let scale: f64 = (1..k)
        .map(|i| len(crate::geometry::sub(p[i], p[0])))
        .fold(0.0, f64::max);
    if len(n) <= 1e-12 * scale * scale {
        for i in 1..k {
            for j in i + 1..k {
                let c = crate::geometry::cross(
                    crate::geometry::sub(p[i], p[0]),
                    crate::geometry::sub(p[j], p[0]),
                );
                if len(c) > len(n) {
                    n = c;
                }
            }
        }
    }
    let ax = (0..3)
        .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .expect("3 axes");
    if n[ax] == 0.0 || !n[ax].is_finite() {
        fan(faces);
        return Ok(());
    }
    // 2-D coordinates in which the polygon runs counter-clockwise.
    let (u, v) = ((ax + 1) % 3, (ax + 2) % 3);
    let sign = n[ax].signum();
    let q: Vec<[f64; 2]> = p.iter().map(|x| [x[u], sign * x[v]]).collect();
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Simple: no two non-adjacent edges meet.
    let seg_hit = |a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]| {
        let (d1, d2) = (cross(a, b, c), cross(a, b, d));
        let (d3, d4) = (cross(c, d, a), cross(c, d, b));
        let on = |o: [f64; 2], x: [f64; 2], y: [f64; 2], dd: f64| {
            dd == 0.0
                && o[0].min(x[0]) <= y[0]
                && y[0] <= o[0].max(x[0])
                && o[1].min(x[1]) <= y[1]
                && y[1] <= o[1].max(x[1])
        };
        ((d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d2 != 0.0)
            || on(a, b, c, d1)
            || on(a, b, d, d2)
            || on(c, d, a, d3)
            || on(c, d, b, d4)
    };
    for i in 0..k {
        for j in i + 2..k {
            if i == 0 && j == k - 1 {
                continue;
            }
            if seg_hit(q[i], q[(i + 1) % k], q[j], q[(j + 1) % k]) {
                return Err(format!(
                    "polygon of {k} vertices is not simple (edges {i} and {j} cross); split it into triangles"
                ));
            }
        }
    }
    if (0..k).all(|i| cross(q[i], q[(i + 1) % k], q[(i + 2) % k]) >= 0.0) {
        fan(faces);
        return Ok(());
    }
    // Ear clipping.
    let mut rest: Vec<usize> = (0..k).collect();
    while rest.len() > 3 {
        let m = rest.len();
        let ear = (0..m).find(|&e| {
            let (a, b, c) = (rest[(e + m - 1) % m], rest[e], rest[(e + 1) % m]);
            cross(q[a], q[b], q[c]) > 0.0
                && rest.iter().all(|&x| {
                    x == a
                        || x == b
                        || x == c
                        || !(cross(q[a], q[b], q[x]) >= 0.0
                            && cross(q[b], q[c], q[x]) >= 0.0
                            && cross(q[c], q[a], q[x]) >= 0.0)
                })
        });
        let Some(e) = ear else {
            return Err(format!(
                "polygon of {k} vertices could not be triangulated (no ear left); split it into triangles"
            ));
        };
        let (a, b, c) = (rest[(e + m - 1) % m], rest[e], rest[(e + 1) % m]);
        faces.push([idx[a], idx[b], idx[c]]);
        rest.remove(e);
    }
    faces.push([idx[rest[0]], idx[rest[1]], idx[rest[2]]]);
    Ok(())
}

pub mod gltf;
pub mod loaded;
pub mod maps;
pub mod obj;
pub mod off;
pub mod ply;

use crate::trimesh::{RepairLog, TriMesh};
use crate::validate::{MeshOptions, ValidationReport};

/// Vertices and faces as read from a file, before validation (indices may be out of range).
#[derive(Debug, Clone, Default)]
pub struct RawMesh {
    /// Positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (polygons already fan-triangulated), 0-based, possibly invalid.
    pub faces: Vec<[i64; 3]>,
}

impl RawMesh {
    /// Validation report with `opts`.
    pub fn report(&self, opts: &MeshOptions) -> ValidationReport {
        ValidationReport::check(&self.vertices, &self.faces, opts)
    }
    /// Validates into a [`TriMesh`].
    pub fn into_mesh(self, opts: &MeshOptions) -> Result<(TriMesh, RepairLog)> {
        TriMesh::with_options(self.vertices, &self.faces, opts)
    }
}

/// Mesh file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ.
    Obj,
    /// Object File Format.
    Off,
    /// Polygon File Format (ascii or binary).
    Ply,
    /// glTF JSON.
    Gltf,
    /// Binary glTF.
    Glb,
}

impl MeshFormat {
    /// Format from a file extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "obj" => MeshFormat::Obj,
            "off" => MeshFormat::Off,
            "ply" => MeshFormat::Ply,
            "gltf" => MeshFormat::Gltf,
            "glb" => MeshFormat::Glb,
            _ => return None,
        })
    }
}

/// Reads the raw arrays of a mesh file (format from the extension, or sniffed from the
/// content when the extension is unknown).
pub fn read_raw(path: impl AsRef<Path>) -> Result<RawMesh> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| MeshError::io(path, e))?;
    if bytes.is_empty() {
        return Err(MeshError::parse(path, "empty file"));
    }
    let fmt = MeshFormat::from_path(path).or_else(|| sniff(&bytes));
    let text = || {
        std::str::from_utf8(&bytes).map_err(|e| {
            MeshError::parse(
                path,
                format!(
                    "not a text file (invalid UTF-8 at byte {})",
                    e.valid_up_to()
                ),
            )
        })
    };
    match fmt {
        Some(MeshFormat::Off) => off::parse_off(text()?, path),
        Some(MeshFormat::Obj) => obj::parse_obj(text()?, path),
        Some(MeshFormat::Ply) => ply::parse_ply(&bytes, path),
        Some(MeshFormat::Gltf) | Some(MeshFormat::Glb) => gltf::parse_gltf(&bytes, path),
        None => Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }
}

fn sniff(bytes: &[u8]) -> Option<MeshFormat> {
    if bytes.starts_with(b"ply") {
        Some(MeshFormat::Ply)
    } else if bytes.starts_with(b"glTF") {
        Some(MeshFormat::Glb)
    } else if bytes.starts_with(b"OFF") || bytes.starts_with(b"COFF") || bytes.starts_with(b"NOFF")
    {
        Some(MeshFormat::Off)
    } else {
        None
    }
}

/// Reads and validates a mesh with the default (strict) options.
pub fn read_mesh(path: impl AsRef<Path>) -> Result<TriMesh> {
    Ok(read_mesh_with(path, &MeshOptions::default())?.0)
}

/// Reads and validates a mesh with explicit options, returning what was repaired.
pub fn read_mesh_with(path: impl AsRef<Path>, opts: &MeshOptions) -> Result<(TriMesh, RepairLog)> {
    let path = path.as_ref();
    let raw = read_raw(path)?;
    raw.into_mesh(opts).map_err(|e| name_mesh_error(path, e))
}

/// A construction error of the mesh read from `path`, as a parse error naming the file (and
/// saying so when repair would mend the problem).
pub(crate) fn name_mesh_error(path: &Path, e: MeshError) -> MeshError {
    match e {
        MeshError::Invalid(r) => {
            let hint = if r.is_acceptable(&MeshOptions::repairing()) {
                " (repairable: `--repair`, MeshOptions::repairing(), drops duplicate faces and fins, splits pinched vertices and drops unreferenced vertices)"
            } else {
                ""
            };
            MeshError::Parse {
                path: path.to_path_buf(),
                message: format!("invalid mesh: {r}{hint}"),
            }
        }
        MeshError::IndexOutOfRange {
            face,
            vertex,
            n_vertices,
        } => MeshError::Parse {
            path: path.to_path_buf(),
            message: format!(
                "face {face} references vertex {vertex} but the mesh has {n_vertices} vertices"
            ),
        },
        MeshError::NonFinite { vertex, coords } => MeshError::Parse {
            path: path.to_path_buf(),
            message: format!("vertex {vertex} has a non-finite coordinate {coords:?}"),
        },
        MeshError::Empty { vertices, faces } => MeshError::Parse {
            path: path.to_path_buf(),
            message: format!("mesh is empty: {vertices} vertices, {faces} faces"),
        },
        e @ MeshError::CoordinateOverflow { .. } => MeshError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        },
        other => other,
    }
}

/// Writes a mesh atomically in the format given by the extension (.obj, .off, .ply).
pub fn write_mesh(mesh: &TriMesh, path: impl AsRef<Path>) -> Result<()> {
    let path = path.as_ref();
    let bytes = match MeshFormat::from_path(path) {
        Some(MeshFormat::Obj) => {
            obj::to_obj(mesh.vertices(), mesh.faces(), None, None).into_bytes()
        }
        Some(MeshFormat::Off) => off::to_off(mesh.vertices(), mesh.faces()).into_bytes(),
        Some(MeshFormat::Ply) => ply::to_ply(mesh.vertices(), mesh.faces()),
        _ => {
            return Err(MeshError::UnsupportedFormat {
                path: path.to_path_buf(),
            });
        }
    };
    atomic_write(path, &bytes)
}
