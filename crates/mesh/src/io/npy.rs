//! NumPy `.npy` (format 1.0/2.0, little-endian f64 / f32 / i64 / i32, C order) and `.npz`
//! (uncompressed zip of `.npy` members, as written by `numpy.savez`) reading and writing.
//! Writes are atomic (temporary file + rename).

use std::path::Path;

use crate::error::{MeshError, Result};
use crate::io::atomic_write;

/// A dense n-dimensional f64 array in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// Shape (empty for a scalar).
    pub shape: Vec<usize>,
    /// Values in C order; `data.len()` = product of `shape`.
    pub data: Vec<f64>,
}

impl NpyArray {
    /// Wraps data, checking the length against the shape.
    #[track_caller]
    pub fn new(shape: Vec<usize>, data: Vec<f64>) -> Self {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "NpyArray: data length does not match shape {shape:?}"
        );
        Self { shape, data }
    }
    /// Rows and columns of a 2-D array (a 1-D array is one column).
    pub fn dims2(&self) -> Option<(usize, usize)> {
        match self.shape.as_slice() {
            [n] => Some((*n, 1)),
            [r, c] => Some((*r, *c)),
            _ => None,
        }
    }
}

/// Encodes an array as `.npy` bytes (format 1.0, `<f8`, C order).
pub fn encode_npy(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let shape_str = match shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_str}, }}");
    // Pad so that magic(6) + version(2) + len(2) + header + '\n' is a multiple of 64.
    let total = 10 + header.len() + 1;
    let pad = (64 - total % 64) % 64;
    header.push_str(&" ".repeat(pad));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 8);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Decodes `.npy` bytes; `what` names the source in errors.
pub fn decode_npy(bytes: &[u8], what: &Path) -> Result<NpyArray> {
    let err = |m: &str| MeshError::parse(what, format!("npy: {m}"));
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(err("missing \\x93NUMPY magic (not a .npy file)"));
    }
    let major = bytes[6];
    let (hlen, hstart) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(err("truncated header"));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(err(&format!("unsupported format version {v}"))),
    };
    if bytes.len() < hstart + hlen {
        return Err(err("truncated header"));
    }
    let header = std::str::from_utf8(&bytes[hstart..hstart + hlen])
        .map_err(|_| err("header is not UTF-8"))?;
    let descr = dict_value(header, "descr").ok_or_else(|| err("header has no 'descr'"))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(header, "fortran_order")
        .ok_or_else(|| err("header has no 'fortran_order'"))?
        .starts_with("True");
    let shape_s = dict_value(header, "shape").ok_or_else(|| err("header has no 'shape'"))?;
    let shape: Vec<usize> = shape_s
        .trim_matches(|c| c == '(' || c == ')')
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| err("bad shape")))
        .collect::<Result<_>>()?;
    let count = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| {
            err(&format!(
                "shape {shape:?} has more elements than memory can address"
            ))
        })?;
    let body = &bytes[hstart + hlen..];
    let (size, conv): (usize, fn(&[u8]) -> f64) = match descr {
        "<f8" | "=f8" | "f8" => (8, |b| f64::from_le_bytes(b.try_into().unwrap())),
        "<f4" | "=f4" => (4, |b| f32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<i8" | "=i8" => (8, |b| i64::from_le_bytes(b.try_into().unwrap()) as f64),
        "<i4" | "=i4" => (4, |b| i32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<u4" | "=u4" => (4, |b| u32::from_le_bytes(b.try_into().unwrap()) as f64),
        "<u8" | "=u8" => (8, |b| u64::from_le_bytes(b.try_into().unwrap()) as f64),
        d => {
            return Err(err(&format!(
                "unsupported dtype {d} (expected little-endian f8, f4, i8, i4, u8 or u4)"
            )));
        }
    };
    let need = count.checked_mul(size);
    if need.is_none_or(|n| body.len() < n) {
        return Err(err(&format!(
            "truncated data: shape {shape:?} needs {} bytes, file has {}",
            need.map_or_else(|| format!("more than {}", usize::MAX), |n| n.to_string()),
            body.len()
        )));
    }
    let mut data: Vec<f64> = body[..count * size].chunks_exact(size).map(conv).collect();
    if fortran && shape.len() >= 2 {
        // Convert column-major to row-major (2-D only; higher ranks are rare here).
        if shape.len() != 2 {
            return Err(err("Fortran-order arrays of rank > 2 are not supported"));
        }
        let (r, c) = (shape[0], shape[1]);
        let mut t = vec![0.0; count];
        for i in 0..r {
            for j in 0..c {
                t[i * c + j] = data[j * r + i];
            }
        }
        data = t;
    }
    Ok(NpyArray { shape, data })
}

fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let k1 = format!("'{key}'");
    let pos = header.find(&k1)? + k1.len();
    let rest = header[pos..].trim_start().strip_prefix(':')?.trim_start();
    if rest.starts_with('(') {
        let end = rest.find(')')?;
        Some(&rest[..=end])
    } else {
        let end = rest.find(',').unwrap_or(rest.len());
        Some(rest[..end].trim())
    }
}

/// Writes a `.npy` file atomically.
pub fn write_npy(path: impl AsRef<Path>, shape: &[usize], data: &[f64]) -> Result<()> {
    atomic_write(path.as_ref(), &encode_npy(shape, data))
}

/// Reads a `.npy` file as f64.
pub fn read_npy(path: impl AsRef<Path>) -> Result<NpyArray> {
    let p = path.as_ref();
    let bytes = std::fs::read(p).map_err(|e| MeshError::io(p, e))?;
    decode_npy(&bytes, p)
}

/// Writes an uncompressed `.npz` (zip, method "stored") holding the named arrays, atomically.
pub fn write_npz(path: impl AsRef<Path>, arrays: &[(&str, &[usize], &[f64])]) -> Result<()> {
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, shape, data) in arrays {
        let body = encode_npy(shape, data);
        let fname = format!("{name}.npy");
        let crc = crc32(&body);
        let offset = out.len() as u32;
        let size = body.len() as u32;
        // Local file header.
        out.extend_from_slice(&0x04034b50u32.to_le_bytes());
        out.extend_from_slice(&20u16.to_le_bytes()); // version needed
        out.extend_from_slice(&0u16.to_le_bytes()); // flags
        out.extend_from_slice(&0u16.to_le_bytes()); // method: stored
        out.extend_from_slice(&0u16.to_le_bytes()); // time
        out.extend_from_slice(&0x21u16.to_le_bytes()); // date (1980-01-01)
        out.extend_from_slice(&crc.to_le_bytes());
        out.extend_from_slice(&size.to_le_bytes());
        out.extend_from_slice(&size.to_le_bytes());
        out.extend_from_slice(&(fname.len() as u16).to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(fname.as_bytes());
        out.extend_from_slice(&body);
        // Central directory entry.
        central.extend_from_slice(&0x02014b50u32.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes());
        central.extend_from_slice(&20u16.to_le_bytes());
        central.extend_from_slice(&0u16.to_le_bytes());
        central.extend_from_slice(&0u16.to_le_bytes());
        central.extend_from_slice(&0u16.to_le_bytes());
        central.extend_from_slice(&0x21u16.to_le_bytes());
        central.extend_from_slice(&crc.to_le_bytes());
        central.extend_from_slice(&size.to_le_bytes());
        central.extend_from_slice(&size.to_le_bytes());
        central.extend_from_slice(&(fname.len() as u16).to_le_bytes());
        central.extend_from_slice(&[0u8; 8]); // extra len, comment len, disk, internal attr
        central.extend_from_slice(&0u32.to_le_bytes()); // external attr
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(fname.as_bytes());
    }
    let cd_offset = out.len() as u32;
    let cd_size = central.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x06054b50u32.to_le_bytes());
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&(arrays.len() as u16).to_le_bytes());
    out.extend_from_slice(&cd_size.to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    atomic_write(path.as_ref(), &out)
}

/// Reads an `.npz` written without compression (`numpy.savez`); compressed members
/// (`numpy.savez_compressed`) give an error saying so.
pub fn read_npz(path: impl AsRef<Path>) -> Result<Vec<(String, NpyArray)>> {
    let p = path.as_ref();
    let bytes = std::fs::read(p).map_err(|e| MeshError::io(p, e))?;
    let err = |m: String| MeshError::parse(p, format!("npz: {m}"));
    let mut pos = 0usize;
    let mut out = Vec::new();
    while pos + 30 <= bytes.len()
        && u32::from_le_bytes(bytes[pos..pos + 4].try_into().unwrap()) == 0x04034b50
    {
        let rd16 = |o: usize| u16::from_le_bytes([bytes[pos + o], bytes[pos + o + 1]]) as usize;
        let rd32 = |o: usize| u32::from_le_bytes(bytes[pos + o..pos + o + 4].try_into().unwrap());
        let flags = rd16(6);
        let method = rd16(8);
        let csize = rd32(18) as usize;
        let nlen = rd16(26);
        let xlen = rd16(28);
        if method != 0 {
            return Err(err(format!(
                "member uses compression method {method}; save with numpy.savez (uncompressed)"
            )));
        }
        if flags & 0x08 != 0 {
            return Err(err(
                "streamed zip members (data descriptor) are not supported".into(),
            ));
        }
        let name_start = pos + 30;
        if name_start + nlen + xlen + csize > bytes.len() {
            return Err(err("truncated archive".into()));
        }
        let name = String::from_utf8_lossy(&bytes[name_start..name_start + nlen]).into_owned();
        let data_start = name_start + nlen + xlen;
        let arr = decode_npy(&bytes[data_start..data_start + csize], p)?;
        out.push((name.trim_end_matches(".npy").to_string(), arr));
        pos = data_start + csize;
    }
    if out.is_empty() {
        return Err(err("no members found (not a zip archive?)".into()));
    }
    Ok(out)
}

fn crc32(data: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (i, t) in table.iter_mut().enumerate() {
        let mut c = i as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB88320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
        *t = c;
    }
    let mut crc = 0xFFFFFFFFu32;
    for &b in data {
        crc = table[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}
