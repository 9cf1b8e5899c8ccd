//! Cumulative-curve plots of several methods (the error graphs of thesis §3.4 and §4.5) as SVG
//! (with axes, ticks, labels and a legend; no font files needed) and PNG (axes, grid, curves
//! and legend swatches, no text), plus Markdown and CSV tables.

use std::fmt::Write as _;
use std::path::Path;

use noniso_mesh::io::atomic_write;

use crate::curve::Curve;
use crate::error::{EvalError, Result};
use crate::report::EvalReport;

/// One labelled curve of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label (method name).
    pub label: String,
    /// The curve.
    pub curve: Curve,
}

impl Series {
    /// A labelled curve.
    pub fn new(label: impl Into<String>, curve: Curve) -> Self {
        Self {
            label: label.into(),
            curve,
        }
    }
}

/// Plot layout.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct PlotOptions {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Width in pixels (default 640).
    pub width: u32,
    /// Height in pixels (default 480).
    pub height: u32,
    /// y values are fractions shown as percentages (default true).
    pub percent: bool,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            title: "Geodesic error".into(),
            x_label: "geodesic error / sqrt(area)".into(),
            y_label: "% correspondences".into(),
            width: 640,
            height: 480,
            percent: true,
        }
    }
}

impl PlotOptions {
    /// Options with the given title and x label.
    pub fn titled(title: impl Into<String>, x_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            ..Self::default()
        }
    }
}

/// Colours of the series, in order (cycled).
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];

const LEFT: f64 = 64.0;
const RIGHT: f64 = 170.0;
const TOP: f64 = 36.0;
const BOTTOM: f64 = 52.0;

/// Mapping from data to pixel coordinates.
#[derive(Debug, Clone, Copy)]
struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    px0: f64,
    px1: f64,
    py0: f64,
    py1: f64,
}

impl Frame {
    /// Fractions (`percent`) are plotted on [0, 1]; other values on [min(0, data), 1.05·max].
    fn new(series: &[Series], w: u32, h: u32, percent: bool) -> Self {
        let mut x0 = f64::INFINITY;
        let mut x1 = f64::NEG_INFINITY;
        for s in series {
            for &t in &s.curve.thresholds {
                x0 = x0.min(t);
                x1 = x1.max(t);
            }
        }
        if x1.partial_cmp(&x0) != Some(std::cmp::Ordering::Greater) {
            (x0, x1) = (0.0, 1.0);
        }
        let (mut y0, mut y1) = (0.0, 1.0);
        if !percent {
            let vals = series
                .iter()
                .flat_map(|s| s.curve.fractions.iter())
                .filter(|v| v.is_finite());
            let (lo, hi) = vals.fold((0.0f64, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
            if hi > lo {
                (y0, y1) = (lo, lo + 1.05 * (hi - lo));
            }
        }
        Self {
            x0,
            x1,
            y0,
            y1,
            px0: LEFT,
            px1: (w as f64 - RIGHT).max(LEFT + 10.0),
            py0: (h as f64 - BOTTOM).max(TOP + 10.0),
            py1: TOP,
        }
    }
    fn x(&self, v: f64) -> f64 {
        self.px0 + (v - self.x0) / (self.x1 - self.x0) * (self.px1 - self.px0)
    }
    fn y(&self, f: f64) -> f64 {
        let t = ((f - self.y0) / (self.y1 - self.y0)).clamp(0.0, 1.0);
        self.py0 + t * (self.py1 - self.py0)
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn tick_label(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// An SVG document plotting the curves: x from the smallest to the largest threshold, y from 0
/// to 1 (or 0–100 %), 5 ticks per axis, grid, one polyline per series and a legend.
pub fn curves_svg(series: &[Series], opts: &PlotOptions) -> String {
    let (w, h) = (opts.width, opts.height);
    let fr = Frame::new(series, w, h, opts.percent);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    for k in 0..=5 {
        let t = k as f64 / 5.0;
        let xv = fr.x0 + t * (fr.x1 - fr.x0);
        let yv = fr.y0 + t * (fr.y1 - fr.y0);
        let (px, py) = (fr.x(xv), fr.y(yv));
        let _ = writeln!(
            s,
            r##"<line x1="{px:.2}" y1="{:.2}" x2="{px:.2}" y2="{:.2}" stroke="#dddddd"/>"##,
            fr.py0, fr.py1
        );
        let _ = writeln!(
            s,
            r##"<line x1="{:.2}" y1="{py:.2}" x2="{:.2}" y2="{py:.2}" stroke="#dddddd"/>"##,
            fr.px0, fr.px1
        );
        let _ = writeln!(
            s,
            r#"<text x="{px:.2}" y="{:.2}" text-anchor="middle">{}</text>"#,
            fr.py0 + 16.0,
            tick_label(xv)
        );
        let yl = if opts.percent {
            tick_label(100.0 * t)
        } else {
            tick_label(yv)
        };
        let _ = writeln!(
            s,
            r#"<text x="{:.2}" y="{:.2}" text-anchor="end">{yl}</text>"#,
            fr.px0 - 6.0,
            py + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="none" stroke="black"/>"#,
        fr.px0,
        fr.py1,
        fr.px1 - fr.px0,
        fr.py0 - fr.py1
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle" font-size="14">{}</text>"#,
        0.5 * (fr.px0 + fr.px1),
        TOP - 12.0,
        xml_escape(&opts.title)
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.2}" y="{:.2}" text-anchor="middle">{}</text>"#,
        0.5 * (fr.px0 + fr.px1),
        h as f64 - 12.0,
        xml_escape(&opts.x_label)
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(16 {:.2}) rotate(-90)" text-anchor="middle">{}</text>"#,
        0.5 * (fr.py0 + fr.py1),
        xml_escape(&opts.y_label)
    );
    for (i, se) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let pts: Vec<String> = se
            .curve
            .thresholds
            .iter()
            .zip(&se.curve.fractions)
            .map(|(&x, &f)| format!("{:.2},{:.2}", fr.x(x), fr.y(f)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline class="series" fill="none" stroke="rgb({},{},{})" stroke-width="2" points="{}"/>"#,
            c[0],
            c[1],
            c[2],
            pts.join(" ")
        );
        let ly = TOP + 10.0 + 20.0 * i as f64;
        let lx = fr.px1 + 12.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx:.2}" y1="{ly:.2}" x2="{:.2}" y2="{ly:.2}" stroke="rgb({},{},{})" stroke-width="3"/>"#,
            lx + 22.0,
            c[0],
            c[1],
            c[2]
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.2}" y="{:.2}">{}</text>"#,
            lx + 28.0,
            ly + 4.0,
            xml_escape(&se.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Canvas {
    fn dot(&mut self, x: i64, y: i64, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                let (xx, yy) = (x + dx, y + dy);
                if xx >= 0 && yy >= 0 && (xx as usize) < self.w && (yy as usize) < self.h {
                    self.px[yy as usize * self.w + xx as usize] = c;
                }
            }
        }
    }
    /// A line of half-width `r` pixels, by stepping along its longer axis.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), r: i64, c: [u8; 3]) {
        let n = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let x = a.0 + t * (b.0 - a.0);
            let y = a.1 + t * (b.1 - a.1);
            self.dot(x.floor() as i64, y.floor() as i64, r, c);
        }
    }
}

/// A PNG of the same plot as [`curves_svg`] without text: grid, frame, curves (3 px wide) and
/// legend swatches in the series colours ([`PALETTE`]).
pub fn curves_png(series: &[Series], opts: &PlotOptions) -> Result<Vec<u8>> {
    let (w, h) = (opts.width as usize, opts.height as usize);
    let fr = Frame::new(series, opts.width, opts.height, opts.percent);
    let mut cv = Canvas {
        w,
        h,
        px: vec![[255; 3]; w * h],
    };
    for k in 0..=5 {
        let t = k as f64 / 5.0;
        let px = fr.x(fr.x0 + t * (fr.x1 - fr.x0));
        let py = fr.y(fr.y0 + t * (fr.y1 - fr.y0));
        cv.line((px, fr.py0), (px, fr.py1), 0, [221; 3]);
        cv.line((fr.px0, py), (fr.px1, py), 0, [221; 3]);
    }
    for (a, b) in [
        ((fr.px0, fr.py0), (fr.px1, fr.py0)),
        ((fr.px0, fr.py1), (fr.px1, fr.py1)),
        ((fr.px0, fr.py0), (fr.px0, fr.py1)),
        ((fr.px1, fr.py0), (fr.px1, fr.py1)),
    ] {
        cv.line(a, b, 0, [0; 3]);
    }
    for (i, se) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = se
            .curve
            .thresholds
            .iter()
            .zip(&se.curve.fractions)
            .map(|(&x, &f)| (fr.x(x), fr.y(f)))
            .collect();
        for win in pts.windows(2) {
            cv.line(win[0], win[1], 1, c);
        }
        if pts.len() == 1 {
            cv.dot(pts[0].0 as i64, pts[0].1 as i64, 1, c);
        }
        let ly = TOP + 10.0 + 20.0 * i as f64;
        cv.line((fr.px1 + 12.0, ly), (fr.px1 + 34.0, ly), 1, c);
    }
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, opts.width, opts.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc
            .write_header()
            .map_err(|e| EvalError::Png(e.to_string()))?;
        let data: Vec<u8> = cv.px.iter().flatten().copied().collect();
        wr.write_image_data(&data)
            .map_err(|e| EvalError::Png(e.to_string()))?;
        wr.finish().map_err(|e| EvalError::Png(e.to_string()))?;
    }
    Ok(buf)
}

/// Writes [`curves_svg`] atomically.
pub fn write_curves_svg(
    path: impl AsRef<Path>,
    series: &[Series],
    opts: &PlotOptions,
) -> Result<()> {
    atomic_write(path.as_ref(), curves_svg(series, opts).as_bytes())?;
    Ok(())
}

/// Writes [`curves_png`] atomically.
pub fn write_curves_png(
    path: impl AsRef<Path>,
    series: &[Series],
    opts: &PlotOptions,
) -> Result<()> {
    atomic_write(path.as_ref(), &curves_png(series, opts)?)?;
    Ok(())
}

/// The curves as CSV in long format: `method,threshold,fraction`, one line per point.
pub fn curves_csv(series: &[Series]) -> String {
    let mut s = String::from("method,threshold,fraction\n");
    for se in series {
        for (t, f) in se.curve.thresholds.iter().zip(&se.curve.fractions) {
            let _ = writeln!(s, "{},{t},{f}", csv_field(&se.label));
        }
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// A simple table rendered as Markdown or CSV.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column headers.
    pub headers: Vec<String>,
    /// Rows of cells (each as many as the headers).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// GitHub-flavoured Markdown (pipes in cells escaped).
    pub fn to_markdown(&self) -> String {
        let esc = |c: &String| c.replace('|', "\\|");
        let mut s = String::new();
        let _ = writeln!(
            s,
            "| {} |",
            self.headers.iter().map(esc).collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(s, "|{}", " --- |".repeat(self.headers.len()));
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} |",
                r.iter().map(esc).collect::<Vec<_>>().join(" | ")
            );
        }
        s
    }

    /// CSV (RFC 4180 quoting).
    pub fn to_csv(&self) -> String {
        let mut s = String::new();
        let line = |cells: &[String]| {
            cells
                .iter()
                .map(|c| csv_field(c))
                .collect::<Vec<_>>()
                .join(",")
        };
        let _ = writeln!(s, "{}", line(&self.headers));
        for r in &self.rows {
            let _ = writeln!(s, "{}", line(r));
        }
        s
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.4}"),
        Some(_) => "inf".into(),
        None => "-".into(),
    }
}

/// A summary table of several methods' reports: geodesic error (mean, symmetry-aware mean),
/// conformal and area distortion (mean), mean-curvature error, coverage, reversibility (RMS),
/// segmentation compatibility.
pub fn summary_table(reports: &[(String, &EvalReport)]) -> Table {
    let headers = [
        "method",
        "geodesic_error.mean",
        "geodesic_error.sym_mean",
        "conformal_distortion.mean",
        "area_distortion.mean",
        "mean_curvature_error",
        "coverage",
        "reversibility.rms",
        "segmentation_compatibility",
    ]
    .map(String::from)
    .to_vec();
    let rows = reports
        .iter()
        .map(|(name, r)| {
            vec![
                name.clone(),
                fmt_opt(r.geodesic_error.as_ref().map(|g| g.mean)),
                fmt_opt(r.geodesic_error.as_ref().and_then(|g| g.sym_mean)),
                fmt_opt(Some(r.conformal_distortion.mean)),
                fmt_opt(Some(r.area_distortion.mean)),
                fmt_opt(Some(r.mean_curvature_error)),
                fmt_opt(Some(r.coverage)),
                fmt_opt(r.reversibility.as_ref().map(|x| x.rms)),
                fmt_opt(r.segmentation_compatibility),
            ]
        })
        .collect();
    Table { headers, rows }
}
