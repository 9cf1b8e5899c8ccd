//! OFF reader and writer (Geomview Object File Format; `OFF`, `COFF`, `NOFF`, `CNOFF` headers,
//! `#` comments, polygons fan-triangulated).

use std::fmt::Write as _;
use std::path::Path;

use super::RawMesh;
use crate::error::{MeshError, Result};

/// Parses OFF text. `path` is used in error messages only.
pub fn parse_off(text: &str, path: &Path) -> Result<RawMesh> {
    let mut tokens = Tokens::new(text);
    let err = |line: usize, m: String| MeshError::parse(path, format!("line {line}: {m}"));
    let (head, line) = tokens
        .next()
        .ok_or_else(|| err(1, "empty file (expected an OFF header)".into()))?;
    let head_up = head.to_ascii_uppercase();
    if !head_up.ends_with("OFF") {
        return Err(err(line, format!("expected an OFF header, found {head:?}")));
    }
    if !matches!(
        head_up.as_str(),
        "OFF" | "COFF" | "NOFF" | "CNOFF" | "NCOFF" | "STOFF"
    ) {
        return Err(err(line, format!("unsupported OFF variant {head:?}")));
    }
    let mut count = |what: &str| -> Result<usize> {
        let (t, l) = tokens
            .next()
            .ok_or_else(|| err(line, format!("truncated header: missing {what} count")))?;
        t.parse::<usize>()
            .map_err(|_| err(l, format!("bad {what} count {t:?}")))
    };
    let nv = count("vertex")?;
    let nf = count("face")?;
    let _ne = count("edge")?;
    // Reserve no more than the file can hold (a vertex line takes at least 6 bytes, a face
    // line at least 8): a header declaring 10^12 elements must not allocate for them.
    let mut vertices = Vec::with_capacity(nv.min(text.len() / 6));
    let mut faces = Vec::with_capacity(nf.min(text.len() / 8));
    // Vertex lines: read the line's first 3 numbers, ignore the rest (colours, normals).
    for i in 0..nv {
        let Some((first, l)) = tokens.next() else {
            return Err(err(
                tokens.line,
                format!("truncated file: expected {nv} vertices, found {i}"),
            ));
        };
        let mut xyz = [0.0; 3];
        let rest = tokens.rest_of_line();
        let mut it = std::iter::once(first).chain(rest.split_whitespace());
        for (d, x) in xyz.iter_mut().enumerate() {
            let t = it
                .next()
                .ok_or_else(|| err(l, format!("vertex {i} has {d} coordinates, expected 3")))?;
            *x = parse_f64(t).ok_or_else(|| err(l, format!("vertex {i}: bad number {t:?}")))?;
        }
        vertices.push(xyz);
    }
    for f in 0..nf {
        let Some((first, l)) = tokens.next() else {
            return Err(err(
                tokens.line,
                format!("truncated file: expected {nf} faces, found {f}"),
            ));
        };
        let k: usize = first
            .parse()
            .map_err(|_| err(l, format!("face {f}: bad vertex count {first:?}")))?;
        let rest = tokens.rest_of_line();
        let mut it = rest.split_whitespace();
        let mut idx = Vec::with_capacity(k.min(rest.len() / 2 + 1));
        for c in 0..k {
            let t = it
                .next()
                .ok_or_else(|| err(l, format!("face {f} lists {c} of its {k} vertex indices")))?;
            idx.push(
                t.parse::<i64>()
                    .map_err(|_| err(l, format!("face {f}: bad vertex index {t:?}")))?,
            );
        }
        if k < 3 {
            return Err(err(
                l,
                format!("face {f} has {k} vertices (at least 3 needed)"),
            ));
        }
        super::triangulate(&vertices, &idx, &mut faces)
            .map_err(|m| err(l, format!("face {f}: {m}")))?;
    }
    Ok(RawMesh { vertices, faces })
}

pub(crate) fn parse_f64(t: &str) -> Option<f64> {
    t.parse::<f64>().ok()
}

/// Whitespace tokenizer that tracks line numbers and skips `#` comments.
struct Tokens<'a> {
    lines: std::str::Lines<'a>,
    cur: &'a str,
    line: usize,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            lines: text.lines(),
            cur: "",
            line: 0,
        }
    }
    fn next(&mut self) -> Option<(&'a str, usize)> {
        loop {
            let s = self.cur.trim_start();
            if !s.is_empty() && !s.starts_with('#') {
                let end = s.find(char::is_whitespace).unwrap_or(s.len());
                self.cur = &s[end..];
                return Some((&s[..end], self.line));
            }
            self.cur = self.lines.next()?;
            self.line += 1;
            if let Some(p) = self.cur.find('#') {
                self.cur = &self.cur[..p];
            }
        }
    }
    fn rest_of_line(&mut self) -> &'a str {
        std::mem::take(&mut self.cur)
    }
}

/// Serializes vertices and faces as OFF text.
pub fn to_off(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> String {
    let mut s = String::with_capacity(vertices.len() * 40 + faces.len() * 24);
    let _ = writeln!(s, "OFF\n{} {} 0", vertices.len(), faces.len());
    for v in vertices {
        let _ = writeln!(s, "{} {} {}", v[0], v[1], v[2]);
    }
    for f in faces {
        let _ = writeln!(s, "3 {} {} {}", f[0], f[1], f[2]);
    }
    s
}
