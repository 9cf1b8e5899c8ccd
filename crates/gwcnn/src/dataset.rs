//! Labelled shape collections and train/test splits.
//!
//! A dataset is a folder of meshes plus a labels file: one `path class` pair per line, the path
//! relative to the dataset folder (or absolute), `#` starting a comment, blank lines ignored.
//! `../shared/data/classification/tosca_labels.txt` (100 TOSCA shapes, 11 classes, paths
//! relative to the data directory) is one.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;

use crate::error::{CnnError, Result};

/// One labelled shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabeledShape {
    /// The path as written in the labels file.
    pub name: String,
    /// The resolved path of the mesh.
    pub path: PathBuf,
    /// Class index into [`Dataset::classes`].
    pub class: usize,
}

/// A labelled dataset.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The folder paths are relative to.
    pub root: PathBuf,
    /// Class names, sorted.
    pub classes: Vec<String>,
    /// The shapes, in file order.
    pub shapes: Vec<LabeledShape>,
}

impl Dataset {
    /// Reads a labels file; relative mesh paths are resolved against `root`.
    ///
    /// # Errors
    /// [`CnnError::Io`] if the file cannot be read; [`CnnError::Parse`] naming the line for a
    /// line without a class, a duplicated mesh, a mesh that does not exist, or a file with no
    /// shapes.
    pub fn read(root: impl AsRef<Path>, labels: impl AsRef<Path>) -> Result<Self> {
        let (root, labels) = (root.as_ref(), labels.as_ref());
        let text = std::fs::read_to_string(labels).map_err(|source| CnnError::Io {
            path: labels.to_path_buf(),
            source,
        })?;
        let mut raw: Vec<(String, String, usize)> = Vec::new();
        let mut seen = HashSet::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let perr = |reason: String| CnnError::Parse {
                path: labels.to_path_buf(),
                line: i + 1,
                reason,
            };
            let mut it = line.split_whitespace();
            let name = it.next().expect("non-empty line").to_string();
            let class = it
                .next()
                .ok_or_else(|| perr(format!("`{name}` has no class (expected `path class`)")))?
                .to_string();
            if let Some(extra) = it.next() {
                return Err(perr(format!(
                    "unexpected third field `{extra}` (expected `path class`)"
                )));
            }
            if !seen.insert(name.clone()) {
                return Err(perr(format!("`{name}` is listed twice")));
            }
            let p = root.join(&name);
            if !p.is_file() {
                return Err(perr(format!("mesh {} does not exist", p.display())));
            }
            raw.push((name, class, i + 1));
        }
        if raw.is_empty() {
            return Err(CnnError::Parse {
                path: labels.to_path_buf(),
                line: 0,
                reason: "no shapes listed".into(),
            });
        }
        let classes: Vec<String> = raw
            .iter()
            .map(|r| r.1.clone())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let shapes = raw
            .into_iter()
            .map(|(name, class, _)| LabeledShape {
                path: root.join(&name),
                class: classes.binary_search(&class).expect("class listed"),
                name,
            })
            .collect();
        Ok(Self {
            root: root.to_path_buf(),
            classes,
            shapes,
        })
    }
    /// Class index of every shape.
    pub fn labels(&self) -> Vec<usize> {
        self.shapes.iter().map(|s| s.class).collect()
    }
    /// Number of shapes per class.
    pub fn class_sizes(&self) -> Vec<usize> {
        let mut c = vec![0; self.classes.len()];
        for s in &self.shapes {
            c[s.class] += 1;
        }
        c
    }
}

/// A train/test split (indices into the dataset).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training shapes, ascending.
    pub train: Vec<usize>,
    /// Test shapes, ascending.
    pub test: Vec<usize>,
}

/// Stratified random split: in every class of size s, round(fraction·s) shapes (clamped to
/// [1, s − 1], so each class has at least one training and one test shape when s ≥ 2) go to
/// the training set. The thesis's SHREC'11 splits (10 / 20 and 16 / 20 per class) are the
/// fractions 0.5 and 0.8.
///
/// # Errors
/// [`CnnError::InvalidArgument`] unless 0 < fraction < 1.
pub fn stratified_split(labels: &[usize], fraction: f64, seed: u64) -> Result<Split> {
    if !(fraction > 0.0 && fraction < 1.0) {
        return Err(CnnError::InvalidArgument {
            what: "train fraction",
            reason: format!("must be in (0, 1), got {fraction}"),
        });
    }
    let mut by_class: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, &c) in labels.iter().enumerate() {
        by_class.entry(c).or_default().push(i);
    }
    let mut rng = SmallRng::seed_from_u64(seed);
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for (_, mut idx) in by_class {
        idx.shuffle(&mut rng);
        let s = idx.len();
        let t = if s < 2 {
            s
        } else {
            ((fraction * s as f64).round() as usize).clamp(1, s - 1)
        };
        train.extend_from_slice(&idx[..t]);
        test.extend_from_slice(&idx[t..]);
    }
    train.sort_unstable();
    test.sort_unstable();
    Ok(Split { train, test })
}

/// `count` stratified splits with seeds `seed, seed + 1, …`.
///
/// # Errors
/// As [`stratified_split`].
pub fn repeated_splits(
    labels: &[usize],
    fraction: f64,
    count: usize,
    seed: u64,
) -> Result<Vec<Split>> {
    (0..count as u64)
        .map(|r| stratified_split(labels, fraction, seed.wrapping_add(r)))
        .collect()
}
