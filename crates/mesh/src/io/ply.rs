//! PLY reader (ascii, binary little- and big-endian; `face` lists and Stanford-style `tristrips`
//! with −1 restarts) and binary little-endian writer.

use std::path::Path;

use super::RawMesh;
use crate::error::{MeshError, Result};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    /// `Some(count type)` for list properties.
    list: Option<Scalar>,
    ty: Scalar,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Format {
    Ascii,
    BinLe,
    BinBe,
}

/// Parses PLY bytes. `path` is used in error messages only.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let err = |m: String| MeshError::parse(path, m);
    // Header: lines up to "end_header".
    let mut pos = 0usize;
    let mut lines = Vec::new();
    loop {
        let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(err("truncated header: no end_header line".into()));
        };
        let line = String::from_utf8_lossy(&bytes[pos..pos + nl])
            .trim_end_matches('\r')
            .trim()
            .to_string();
        pos += nl + 1;
        if line == "end_header" {
            break;
        }
        lines.push(line);
        if lines.len() > 10_000 {
            return Err(err(
                "header longer than 10000 lines (not a PLY file?)".into()
            ));
        }
    }
    if lines.first().map(String::as_str) != Some("ply") {
        return Err(err("missing 'ply' magic line".into()));
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    for (i, l) in lines.iter().enumerate().skip(1) {
        let ln = i + 1;
        let t: Vec<&str> = l.split_whitespace().collect();
        match t.first().copied() {
            Some("format") => {
                format = Some(match t.get(1).copied() {
                    Some("ascii") => Format::Ascii,
                    Some("binary_little_endian") => Format::BinLe,
                    Some("binary_big_endian") => Format::BinBe,
                    other => {
                        return Err(err(format!("header line {ln}: unknown format {other:?}")));
                    }
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) = (t.get(1), t.get(2)) else {
                    return Err(err(format!("header line {ln}: malformed element line")));
                };
                let count = count
                    .parse()
                    .map_err(|_| err(format!("header line {ln}: bad element count {count:?}")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| err(format!("header line {ln}: property before any element")))?;
                let bad = || err(format!("header line {ln}: malformed property {l:?}"));
                let p = if t.get(1) == Some(&"list") {
                    Property {
                        list: Some(t.get(2).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?),
                        ty: t.get(3).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?,
                        name: t.get(4).ok_or_else(bad)?.to_string(),
                    }
                } else {
                    Property {
                        list: None,
                        ty: t.get(1).and_then(|s| Scalar::parse(s)).ok_or_else(bad)?,
                        name: t.get(2).ok_or_else(bad)?.to_string(),
                    }
                };
                el.props.push(p);
            }
            Some("comment") | Some("obj_info") | None => {}
            Some(other) => return Err(err(format!("header line {ln}: unknown keyword {other:?}"))),
        }
    }
    let format = format.ok_or_else(|| err("header has no format line".into()))?;
    let body = &bytes[pos..];
    let mut reader: Box<dyn ValueReader> = match format {
        Format::Ascii => Box::new(AsciiReader::new(body)),
        Format::BinLe => Box::new(BinReader {
            b: body,
            pos: 0,
            be: false,
        }),
        Format::BinBe => Box::new(BinReader {
            b: body,
            pos: 0,
            be: true,
        }),
    };
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[i64; 3]> = Vec::new();
    let mut have_vertex = false;
    let mut list = Vec::new();
    for el in &elements {
        let xyz: Vec<Option<usize>> = el
            .props
            .iter()
            .map(|p| match p.name.as_str() {
                "x" => Some(0),
                "y" => Some(1),
                "z" => Some(2),
                _ => None,
            })
            .collect();
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let is_strip = el.name == "tristrips";
        // The index list of a face/tristrips element: `vertex_indices` or `vertex_index`, or
        // else its only list property whatever its name (some writers say `indices`).
        let lists: Vec<&str> = el
            .props
            .iter()
            .filter(|p| p.list.is_some())
            .map(|p| p.name.as_str())
            .collect();
        let index_name: Option<&str> = if lists.contains(&"vertex_indices") {
            Some("vertex_indices")
        } else if lists.contains(&"vertex_index") {
            Some("vertex_index")
        } else if lists.len() == 1 {
            Some(lists[0])
        } else {
            None
        };
        if (is_face || is_strip) && index_name.is_none() {
            return Err(err(format!(
                "{} element has no vertex index list (list properties: {lists:?}; expected `vertex_indices`)",
                el.name
            )));
        }
        let index_name = index_name.unwrap_or("vertex_indices").to_string();
        if is_vertex {
            have_vertex = true;
            // At most what the data can hold (every property takes at least one byte, or two
            // characters in ascii): a header declaring 10^12 vertices must not allocate them.
            vertices.reserve(el.count.min(bytes.len() / 3));
            for (d, name) in ["x", "y", "z"].iter().enumerate() {
                let n = xyz.iter().filter(|&&a| a == Some(d)).count();
                if n != 1 {
                    return Err(err(if n == 0 {
                        format!("vertex element lacks the {name} property")
                    } else {
                        format!("vertex element declares {name} {n} times")
                    }));
                }
            }
            if let Some(pr) = el
                .props
                .iter()
                .find(|pr| pr.list.is_some() && matches!(pr.name.as_str(), "x" | "y" | "z"))
            {
                return Err(err(format!(
                    "vertex property {} is a list; x, y and z must be scalar properties",
                    pr.name
                )));
            }
        }
        for i in 0..el.count {
            let mut p = [0.0; 3];
            for (k, prop) in el.props.iter().enumerate() {
                let ctx = || format!("{} {i} of {}, property {}", el.name, el.count, prop.name);
                if let Some(ct) = prop.list {
                    let n = reader
                        .read(ct)
                        .map_err(|m| err(format!("{}: {m}", ctx())))?;
                    if !(0.0..=1e7).contains(&n) {
                        return Err(err(format!("{}: bad list length {n}", ctx())));
                    }
                    list.clear();
                    for _ in 0..n as usize {
                        list.push(
                            reader
                                .read(prop.ty)
                                .map_err(|m| err(format!("{}: {m}", ctx())))?,
                        );
                    }
                    let is_index = prop.name == index_name;
                    if is_face && is_index {
                        if list.len() < 3 {
                            return Err(err(format!(
                                "face {i} has {} vertices (at least 3 needed)",
                                list.len()
                            )));
                        }
                        let idx: Vec<i64> = list.iter().map(|&x| x as i64).collect();
                        super::triangulate(&vertices, &idx, &mut faces)
                            .map_err(|m| err(format!("face {i}: {m}")))?;
                    } else if is_strip && is_index {
                        strips_to_faces(&list, &mut faces);
                    }
                } else {
                    let v = reader
                        .read(prop.ty)
                        .map_err(|m| err(format!("{}: {m}", ctx())))?;
                    if is_vertex && let Some(d) = xyz[k] {
                        p[d] = v;
                    }
                }
            }
            if is_vertex {
                vertices.push(p);
            }
        }
    }
    if !have_vertex {
        return Err(err("no vertex element".into()));
    }
    Ok(RawMesh { vertices, faces })
}

/// Converts triangle strips (−1 = restart) to faces with alternating orientation; strip
/// triangles that repeat a vertex (the usual degenerate joins) are skipped.
fn strips_to_faces(list: &[f64], faces: &mut Vec<[i64; 3]>) {
    let mut strip: Vec<i64> = Vec::new();
    let flush = |strip: &mut Vec<i64>, faces: &mut Vec<[i64; 3]>| {
        for j in 2..strip.len() {
            let (a, b, c) = if j % 2 == 0 {
                (strip[j - 2], strip[j - 1], strip[j])
            } else {
                (strip[j - 1], strip[j - 2], strip[j])
            };
            if a != b && b != c && a != c {
                faces.push([a, b, c]);
            }
        }
        strip.clear();
    };
    for &x in list {
        let x = x as i64;
        if x < 0 {
            flush(&mut strip, faces);
        } else {
            strip.push(x);
        }
    }
    flush(&mut strip, faces);
}

trait ValueReader {
    fn read(&mut self, t: Scalar) -> std::result::Result<f64, String>;
}

struct BinReader<'a> {
    b: &'a [u8],
    pos: usize,
    be: bool,
}

impl ValueReader for BinReader<'_> {
    fn read(&mut self, t: Scalar) -> std::result::Result<f64, String> {
        let n = t.size();
        if self.pos + n > self.b.len() {
            return Err(format!(
                "truncated binary data at byte {} of the body",
                self.pos
            ));
        }
        let mut buf = [0u8; 8];
        buf[..n].copy_from_slice(&self.b[self.pos..self.pos + n]);
        if self.be {
            buf[..n].reverse();
        }
        self.pos += n;
        Ok(match t {
            Scalar::I8 => buf[0] as i8 as f64,
            Scalar::U8 => buf[0] as f64,
            Scalar::I16 => i16::from_le_bytes([buf[0], buf[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([buf[0], buf[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes(buf[..4].try_into().unwrap()) as f64,
            Scalar::U32 => u32::from_le_bytes(buf[..4].try_into().unwrap()) as f64,
            Scalar::F32 => f32::from_le_bytes(buf[..4].try_into().unwrap()) as f64,
            Scalar::F64 => f64::from_le_bytes(buf),
        })
    }
}

struct AsciiReader<'a> {
    it: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> AsciiReader<'a> {
    fn new(b: &'a [u8]) -> Self {
        // Non-UTF-8 bodies are rejected token by token below.
        let s = std::str::from_utf8(b).unwrap_or("\u{FFFD}");
        Self {
            it: s.split_ascii_whitespace(),
        }
    }
}

impl ValueReader for AsciiReader<'_> {
    fn read(&mut self, _t: Scalar) -> std::result::Result<f64, String> {
        let tok = self.it.next().ok_or("truncated ascii data")?;
        tok.parse::<f64>()
            .map_err(|_| format!("bad number {tok:?} in ascii data"))
    }
}

/// Serializes as binary little-endian PLY (double vertices, int face lists).
pub fn to_ply(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by noniso\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        faces.len()
    );
    let mut out = Vec::with_capacity(header.len() + vertices.len() * 24 + faces.len() * 13);
    out.extend_from_slice(header.as_bytes());
    for v in vertices {
        for x in v {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for f in faces {
        out.push(3);
        for &i in f {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}
