//! The shared benchmark datasets (faust_5k, tosca_iso_5k, tosca_noniso_5k; BCICP layout, thesis
//! §3.4 and §4.5): path conventions, a [`Pair`] loader with ground truth and published maps, and
//! [`check_dataset`], which validates every file of the datasets found under a data root.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use noniso_mesh::TriMesh;
use noniso_mesh::io::read_mesh;
use serde::Serialize;

use crate::error::{EvalError, Result};
use crate::geodesic_error::GroundTruth;
use crate::map_points::MapPoints;
use crate::readers::{IndexBase, read_map, read_seg, read_test_pairs, read_vts};

/// One of the shared remeshed datasets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Dataset {
    /// FAUST subjects 0–7, remeshed to ~5k vertices (dense ground truth through 5000 rows).
    Faust5k,
    /// TOSCA isometric classes, remeshed (ground truth within a class).
    ToscaIso5k,
    /// TOSCA gorilla / man / woman, remeshed (900 sparse ground-truth rows across classes).
    ToscaNoniso5k,
}

impl Dataset {
    /// All datasets.
    pub const ALL: [Dataset; 3] = [
        Dataset::Faust5k,
        Dataset::ToscaIso5k,
        Dataset::ToscaNoniso5k,
    ];

    /// Directory name under the data root.
    pub fn dir_name(self) -> &'static str {
        match self {
            Dataset::Faust5k => "faust_5k",
            Dataset::ToscaIso5k => "tosca_iso_5k",
            Dataset::ToscaNoniso5k => "tosca_noniso_5k",
        }
    }

    /// Parses a directory name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|d| d.dir_name() == name)
    }
}

/// The data root: `$NONISO_DATA` when set, else `../shared/data` relative to the current
/// directory when it exists (a run from the workspace root), else `../shared/data` relative to
/// this workspace's root as seen at compile time.
pub fn data_root() -> PathBuf {
    if let Some(p) = std::env::var_os("NONISO_DATA").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let rel = Path::new("..").join("shared").join("data");
    if rel.is_dir() {
        return rel;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("..")
        .join("..")
        .join("shared")
        .join("data")
}

/// File layout of one dataset under a data root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DatasetPaths {
    /// `<root>/<dataset>`.
    pub dir: PathBuf,
    /// Which dataset.
    pub dataset: Dataset,
}

impl DatasetPaths {
    /// The layout of `dataset` under `root`.
    pub fn new(root: impl AsRef<Path>, dataset: Dataset) -> Self {
        Self {
            dir: root.as_ref().join(dataset.dir_name()),
            dataset,
        }
    }
    /// `vtx_5k/NAME.off`.
    pub fn mesh(&self, name: &str) -> PathBuf {
        self.dir.join("vtx_5k").join(format!("{name}.off"))
    }
    /// `vtx_5k/corres/NAME.vts` (1-based ground-truth rows).
    pub fn vts(&self, name: &str) -> PathBuf {
        self.dir
            .join("vtx_5k")
            .join("corres")
            .join(format!("{name}.vts"))
    }
    /// `vtx_5k/corres/NAME.sym.vts` (mirrored ground truth).
    pub fn sym_vts(&self, name: &str) -> PathBuf {
        self.dir
            .join("vtx_5k")
            .join("corres")
            .join(format!("{name}.sym.vts"))
    }
    /// `vtx_5k/maps/METHOD/A_B.map`.
    pub fn map(&self, method: &str, a: &str, b: &str) -> PathBuf {
        self.dir
            .join("vtx_5k")
            .join("maps")
            .join(method)
            .join(format!("{a}_{b}.map"))
    }
    /// `vtx_5k/segmentation/A_B.X.seg.{sym,nonsym}`: labels on shape X for the pair (A, B).
    pub fn seg(&self, a: &str, b: &str, on: &str, symmetric: bool) -> PathBuf {
        let kind = if symmetric { "sym" } else { "nonsym" };
        self.dir
            .join("vtx_5k")
            .join("segmentation")
            .join(format!("{a}_{b}.{on}.seg.{kind}"))
    }
    /// `test_pairs.txt`.
    pub fn test_pairs(&self) -> PathBuf {
        self.dir.join("test_pairs.txt")
    }
    /// Names of the published map methods (sub-directories of `vtx_5k/maps`), sorted.
    pub fn map_methods(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.dir.join("vtx_5k").join("maps"))
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter(|e| e.path().is_dir())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }
    /// Shape names (mesh files in `vtx_5k`), sorted.
    pub fn shapes(&self) -> Result<Vec<String>> {
        let d = self.dir.join("vtx_5k");
        let rd = std::fs::read_dir(&d).map_err(|e| EvalError::io(&d, e))?;
        let mut v: Vec<String> = rd
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "off"))
            .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
            .collect();
        v.sort();
        Ok(v)
    }
}

/// A source/target pair of a dataset with its sparse ground truth (T(A.vts\[i\]) = B.vts\[i\], and
/// the mirrored B.sym.vts when present).
#[derive(Debug)]
pub struct Pair {
    /// File layout.
    pub paths: DatasetPaths,
    /// Source shape name (A).
    pub source_name: String,
    /// Target shape name (B).
    pub target_name: String,
    /// Source mesh M1.
    pub source: TriMesh,
    /// Target mesh M2.
    pub target: TriMesh,
    /// Ground truth rows, 0-based, with the symmetric target rows when available.
    pub ground_truth: GroundTruth,
}

fn must_exist(path: &Path, what: &str) -> Result<()> {
    if path.exists() {
        Ok(())
    } else {
        Err(EvalError::Missing {
            path: path.to_path_buf(),
            what: what.into(),
        })
    }
}

impl Pair {
    /// Loads meshes and ground truth of the pair (`source`, `target`) of `dataset` under `root`.
    pub fn load(
        root: impl AsRef<Path>,
        dataset: Dataset,
        source: &str,
        target: &str,
    ) -> Result<Self> {
        let paths = DatasetPaths::new(root, dataset);
        for (p, w) in [
            (paths.mesh(source), "source mesh"),
            (paths.mesh(target), "target mesh"),
            (paths.vts(source), "source ground truth"),
            (paths.vts(target), "target ground truth"),
        ] {
            must_exist(&p, w)?;
        }
        let m1 = read_mesh(paths.mesh(source))?;
        let m2 = read_mesh(paths.mesh(target))?;
        let g1 = read_vts(paths.vts(source), Some(m1.n_vertices()))?;
        let g2 = read_vts(paths.vts(target), Some(m2.n_vertices()))?;
        if g1.len() != g2.len() {
            return Err(EvalError::RowCount {
                path: paths.vts(target),
                got: g2.len(),
                expected: g1.len(),
                what: format!("as many rows as {}", paths.vts(source).display()),
            });
        }
        let mut gt = GroundTruth::sparse(g1, g2)?;
        let sym = paths.sym_vts(target);
        if sym.exists() {
            let s = read_vts(&sym, Some(m2.n_vertices()))?;
            if s.len() != gt.len() {
                return Err(EvalError::RowCount {
                    path: sym,
                    got: s.len(),
                    expected: gt.len(),
                    what: "as many rows as the ground truth".into(),
                });
            }
            gt = gt.with_symmetric(s)?;
        }
        Ok(Self {
            paths,
            source_name: source.into(),
            target_name: target.into(),
            source: m1,
            target: m2,
            ground_truth: gt,
        })
    }

    /// Methods with a published map for this pair.
    pub fn map_methods(&self) -> Vec<String> {
        self.paths
            .map_methods()
            .into_iter()
            .filter(|m| {
                self.paths
                    .map(m, &self.source_name, &self.target_name)
                    .exists()
            })
            .collect()
    }

    /// The published map of `method` as 0-based rows (`None` = unmatched), with the method's
    /// index base ([`IndexBase::for_map_method`]) and checked against both meshes.
    pub fn load_map_rows(&self, method: &str) -> Result<Vec<Option<u32>>> {
        let p = self.paths.map(method, &self.source_name, &self.target_name);
        must_exist(&p, "published map")?;
        read_map(
            &p,
            IndexBase::for_map_method(method),
            Some(self.source.n_vertices()),
            Some(self.target.n_vertices()),
        )
    }

    /// The published map of `method` the other way, target → source (`B_A.map`), when the
    /// dataset has it (tosca_noniso_5k publishes both directions of its test pairs).
    pub fn load_reverse_map_rows(&self, method: &str) -> Result<Vec<Option<u32>>> {
        let p = self.paths.map(method, &self.target_name, &self.source_name);
        must_exist(&p, "published reverse map")?;
        read_map(
            &p,
            IndexBase::for_map_method(method),
            Some(self.target.n_vertices()),
            Some(self.source.n_vertices()),
        )
    }

    /// The published map of `method` as surface points on the target.
    pub fn load_map(&self, method: &str) -> Result<MapPoints> {
        MapPoints::from_rows(&self.load_map_rows(method)?, &self.target)
    }

    /// Segmentation labels on the source and on the target for this pair, when present.
    pub fn segmentations(&self, symmetric: bool) -> Result<Option<(Vec<i64>, Vec<i64>)>> {
        let (a, b) = (&self.source_name, &self.target_name);
        let p1 = self.paths.seg(a, b, a, symmetric);
        let p2 = self.paths.seg(a, b, b, symmetric);
        if !p1.exists() || !p2.exists() {
            return Ok(None);
        }
        Ok(Some((
            read_seg(&p1, Some(self.source.n_vertices()))?,
            read_seg(&p2, Some(self.target.n_vertices()))?,
        )))
    }
}

/// What [`check_dataset`] found in one dataset.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DatasetCheck {
    /// Dataset directory name.
    pub dataset: String,
    /// Meshes read and validated.
    pub meshes: usize,
    /// Vertex counts (min, max) of the meshes.
    pub vertex_range: (usize, usize),
    /// Ground-truth files read (`.vts` and `.sym.vts`).
    pub vts_files: usize,
    /// Rows of each ground-truth file (they must all agree).
    pub vts_rows: usize,
    /// Test pairs listed.
    pub test_pairs: usize,
    /// Map files read per method.
    pub maps: BTreeMap<String, usize>,
    /// Unmatched (NaN) rows per method, over all its maps.
    pub unmatched_rows: BTreeMap<String, usize>,
    /// Smallest index value seen in the raw files of each method (0 confirms a 0-based method).
    pub min_raw_index: BTreeMap<String, i64>,
    /// Segmentation files read.
    pub seg_files: usize,
}

/// Validates every dataset found under `root`: each mesh loads and passes validation; every
/// `.vts` and `.sym.vts` is in range for its mesh and all have the same row count; the test
/// pairs name existing shapes; every published map has one row per source vertex and indices in
/// range in its method's index base (BIM 0-based, others 1-based, checked against the smallest
/// raw index seen); every segmentation file has one label per vertex. Returns one report per
/// dataset present; the first problem found is an error naming the file and line.
pub fn check_dataset(root: impl AsRef<Path>) -> Result<Vec<DatasetCheck>> {
    let root = root.as_ref();
    must_exist(root, "data root (set NONISO_DATA)")?;
    let mut out = Vec::new();
    for ds in Dataset::ALL {
        let paths = DatasetPaths::new(root, ds);
        if !paths.dir.is_dir() {
            continue;
        }
        let mut rep = DatasetCheck {
            dataset: ds.dir_name().into(),
            vertex_range: (usize::MAX, 0),
            ..Default::default()
        };
        let shapes = paths.shapes()?;
        let mut nv: HashMap<String, usize> = HashMap::new();
        let mut rows: Option<(usize, PathBuf)> = None;
        for s in &shapes {
            let m = read_mesh(paths.mesh(s))?;
            let n = m.n_vertices();
            rep.meshes += 1;
            rep.vertex_range = (rep.vertex_range.0.min(n), rep.vertex_range.1.max(n));
            nv.insert(s.clone(), n);
            for p in [paths.vts(s), paths.sym_vts(s)] {
                if !p.exists() {
                    continue;
                }
                let v = read_vts(&p, Some(n))?;
                rep.vts_files += 1;
                match &rows {
                    None => rows = Some((v.len(), p.clone())),
                    Some((r, first)) if *r != v.len() => {
                        return Err(EvalError::RowCount {
                            path: p,
                            got: v.len(),
                            expected: *r,
                            what: format!("as many rows as {}", first.display()),
                        });
                    }
                    _ => {}
                }
            }
        }
        rep.vts_rows = rows.map_or(0, |r| r.0);
        let tp = paths.test_pairs();
        if tp.exists() {
            let pairs = read_test_pairs(&tp)?;
            for (i, (a, b)) in pairs.iter().enumerate() {
                for s in [a, b] {
                    if !nv.contains_key(s) {
                        return Err(EvalError::parse(
                            &tp,
                            i + 1,
                            format!("shape {s:?} has no mesh {}", paths.mesh(s).display()),
                        ));
                    }
                }
            }
            rep.test_pairs = pairs.len();
        }
        for method in paths.map_methods() {
            let dir = paths.dir.join("vtx_5k").join("maps").join(&method);
            let rd = std::fs::read_dir(&dir).map_err(|e| EvalError::io(&dir, e))?;
            let mut files: Vec<PathBuf> = rd
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "map"))
                .collect();
            files.sort();
            let base = IndexBase::for_map_method(&method);
            let mut min_raw = i64::MAX;
            for f in &files {
                let stem = f
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                let (a, b) = split_pair_name(&stem, &nv).ok_or_else(|| EvalError::Missing {
                    path: f.clone(),
                    what: "map file named A_B.map with A and B shapes of the dataset".into(),
                })?;
                let r = read_map(f, base, Some(nv[&a]), Some(nv[&b]))?;
                *rep.unmatched_rows.entry(method.clone()).or_insert(0) +=
                    r.iter().filter(|x| x.is_none()).count();
                if let Some(m) = r.iter().flatten().min() {
                    min_raw = min_raw.min(*m as i64 + base.offset());
                }
            }
            if min_raw != i64::MAX {
                rep.min_raw_index.insert(method.clone(), min_raw);
            }
            rep.maps.insert(method, files.len());
        }
        let sd = paths.dir.join("vtx_5k").join("segmentation");
        if sd.is_dir() {
            let rd = std::fs::read_dir(&sd).map_err(|e| EvalError::io(&sd, e))?;
            let mut files: Vec<PathBuf> = rd.filter_map(|e| e.ok()).map(|e| e.path()).collect();
            files.sort();
            for f in files {
                let name = f
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                // A_B.X.seg.{sym,nonsym}
                let on = name.split('.').nth(1).unwrap_or_default().to_string();
                let n = *nv.get(&on).ok_or_else(|| EvalError::Missing {
                    path: f.clone(),
                    what: format!("segmentation of shape {on:?}, which has no mesh"),
                })?;
                read_seg(&f, Some(n))?;
                rep.seg_files += 1;
            }
        }
        if rep.meshes == 0 {
            rep.vertex_range = (0, 0);
        }
        out.push(rep);
    }
    Ok(out)
}

/// Splits "A_B" into two known shape names (names may themselves contain underscores).
fn split_pair_name(stem: &str, shapes: &HashMap<String, usize>) -> Option<(String, String)> {
    stem.match_indices('_').find_map(|(i, _)| {
        let (a, b) = (&stem[..i], &stem[i + 1..]);
        (shapes.contains_key(a) && shapes.contains_key(b)).then(|| (a.to_string(), b.to_string()))
    })
}
