//! Readers of the benchmark files (BCICP / Kim et al. 2011 conventions, thesis §3.4, §4.5):
//! `.vts` ground-truth vertex lists (1-based), `.map` vertex maps (0- or 1-based by method,
//! `NaN` rows = no match), `test_pairs.txt` (tab-separated names) and `.seg` per-vertex labels.

use std::path::Path;

use crate::error::{EvalError, Result};

/// Index base of a vertex-index file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum IndexBase {
    /// First vertex is 0.
    Zero,
    /// First vertex is 1 (MATLAB-style; the published `.vts` and most `.map` files).
    One,
}

impl IndexBase {
    /// 0 or 1.
    pub fn offset(self) -> i64 {
        match self {
            IndexBase::Zero => 0,
            IndexBase::One => 1,
        }
    }

    /// Index base of a published map by method directory name: BIM maps (Kim et al. 2011) are
    /// 0-based, all others (WKSini_direct, *_BCICP, PMF_hk, ...) 1-based.
    pub fn for_map_method(method: &str) -> Self {
        if method.eq_ignore_ascii_case("BIM") {
            IndexBase::Zero
        } else {
            IndexBase::One
        }
    }
}

pub(crate) fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| EvalError::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let line = e.as_bytes()[..e.utf8_error().valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        EvalError::parse(path, line, "not valid UTF-8 text")
    })
}

/// Non-empty lines with their 1-based line numbers, trimmed (handles `\r\n` and a missing final
/// newline).
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty())
}

fn parse_index(
    tok: &str,
    path: &Path,
    line: usize,
    base: IndexBase,
    n: Option<usize>,
) -> Result<u32> {
    let value: i64 = match tok.parse::<i64>() {
        Ok(v) => v,
        Err(_) => {
            // Accept integral floats such as "12.0" or "1.2e3" written by MATLAB.
            match tok.parse::<f64>() {
                Ok(f) if f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15 => f as i64,
                _ => {
                    return Err(EvalError::parse(
                        path,
                        line,
                        format!("expected a vertex index, found {tok:?}"),
                    ));
                }
            }
        }
    };
    let idx = value - base.offset();
    let out_of_range = idx < 0 || idx > u32::MAX as i64 || n.is_some_and(|n| idx as usize >= n);
    if out_of_range {
        return Err(EvalError::IndexOutOfRange {
            path: path.to_path_buf(),
            line,
            value,
            base: base.offset() as u32,
            n: n.unwrap_or(u32::MAX as usize),
        });
    }
    Ok(idx as u32)
}

/// Parses the text of a `.vts` file: one 1-based vertex index per line, returned 0-based.
/// With `n_vertices`, every index is checked against the mesh. `path` is only used in errors.
pub fn parse_vts(text: &str, path: &Path, n_vertices: Option<usize>) -> Result<Vec<u32>> {
    data_lines(text)
        .map(|(line, l)| {
            let tok = l.split_whitespace().next().unwrap_or(l);
            parse_index(tok, path, line, IndexBase::One, n_vertices)
        })
        .collect()
}

/// Reads a `.vts` ground-truth file (1-based indices, one per line) as 0-based indices.
pub fn read_vts(path: impl AsRef<Path>, n_vertices: Option<usize>) -> Result<Vec<u32>> {
    let path = path.as_ref();
    parse_vts(&read_text(path)?, path, n_vertices)
}

/// Parses the text of a `.map` file: one target vertex per source vertex, in the given index
/// base; `NaN` rows (no match, as in PMF) become `None`. With `n_source` the row count is
/// checked, with `n_target` every index.
pub fn parse_map(
    text: &str,
    path: &Path,
    base: IndexBase,
    n_source: Option<usize>,
    n_target: Option<usize>,
) -> Result<Vec<Option<u32>>> {
    let rows: Vec<Option<u32>> = data_lines(text)
        .map(|(line, l)| {
            let tok = l.split_whitespace().next().unwrap_or(l);
            if tok.eq_ignore_ascii_case("nan") {
                Ok(None)
            } else {
                parse_index(tok, path, line, base, n_target).map(Some)
            }
        })
        .collect::<Result<_>>()?;
    if let Some(n) = n_source.filter(|&n| rows.len() != n) {
        return Err(EvalError::RowCount {
            path: path.to_path_buf(),
            got: rows.len(),
            expected: n,
            what: "one row per source vertex".into(),
        });
    }
    Ok(rows)
}

/// Reads a `.map` vertex-map file (see [`parse_map`]).
pub fn read_map(
    path: impl AsRef<Path>,
    base: IndexBase,
    n_source: Option<usize>,
    n_target: Option<usize>,
) -> Result<Vec<Option<u32>>> {
    let path = path.as_ref();
    parse_map(&read_text(path)?, path, base, n_source, n_target)
}

/// Parses `test_pairs.txt`: one pair per line, the two shape names separated by a tab (any
/// whitespace is accepted); the last line may lack its newline.
pub fn parse_test_pairs(text: &str, path: &Path) -> Result<Vec<(String, String)>> {
    data_lines(text)
        .map(|(line, l)| {
            let mut it = l.split(['\t', ' ']).filter(|s| !s.is_empty());
            match (it.next(), it.next(), it.next()) {
                (Some(a), Some(b), None) => Ok((a.to_string(), b.to_string())),
                _ => Err(EvalError::parse(
                    path,
                    line,
                    format!("expected two tab-separated shape names, found {l:?}"),
                )),
            }
        })
        .collect()
}

/// Reads a `test_pairs.txt` file (see [`parse_test_pairs`]).
pub fn read_test_pairs(path: impl AsRef<Path>) -> Result<Vec<(String, String)>> {
    let path = path.as_ref();
    parse_test_pairs(&read_text(path)?, path)
}

/// Parses a `.seg` file: one integer part label per vertex. With `n_vertices` the row count is
/// checked.
pub fn parse_seg(text: &str, path: &Path, n_vertices: Option<usize>) -> Result<Vec<i64>> {
    let labels: Vec<i64> = data_lines(text)
        .map(|(line, l)| {
            let tok = l.split_whitespace().next().unwrap_or(l);
            tok.parse::<i64>()
                .ok()
                .or_else(|| {
                    tok.parse::<f64>()
                        .ok()
                        .filter(|f| f.is_finite() && f.fract() == 0.0)
                        .map(|f| f as i64)
                })
                .ok_or_else(|| {
                    EvalError::parse(
                        path,
                        line,
                        format!("expected an integer label, found {tok:?}"),
                    )
                })
        })
        .collect::<Result<_>>()?;
    if let Some(n) = n_vertices.filter(|&n| labels.len() != n) {
        return Err(EvalError::RowCount {
            path: path.to_path_buf(),
            got: labels.len(),
            expected: n,
            what: "one label per vertex".into(),
        });
    }
    Ok(labels)
}

/// Reads a `.seg` label file (see [`parse_seg`]).
pub fn read_seg(path: impl AsRef<Path>, n_vertices: Option<usize>) -> Result<Vec<i64>> {
    let path = path.as_ref();
    parse_seg(&read_text(path)?, path, n_vertices)
}
