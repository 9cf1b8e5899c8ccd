//! Colour maps for scalar fields on meshes (error maps, distortion maps, descriptors).

/// A colour map from [0, 1] to RGB in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum ColorMap {
    /// Perceptually uniform dark blue → green → yellow (piecewise-linear approximation of
    /// matplotlib's viridis through five anchor colours).
    #[default]
    Viridis,
    /// Diverging blue → white → red, for signed fields centred on zero.
    CoolWarm,
    /// Black → white.
    Gray,
}

const VIRIDIS: [[f64; 3]; 5] = [
    [0.267, 0.005, 0.329],
    [0.229, 0.322, 0.546],
    [0.128, 0.567, 0.551],
    [0.369, 0.789, 0.383],
    [0.993, 0.906, 0.144],
];
const COOLWARM: [[f64; 3]; 3] = [
    [0.230, 0.299, 0.754],
    [0.865, 0.865, 0.865],
    [0.706, 0.016, 0.150],
];

fn piecewise(table: &[[f64; 3]], t: f64) -> [f64; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (table.len() - 1) as f64;
    let i = (s.floor() as usize).min(table.len() - 2);
    let f = s - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    [
        a[0] + f * (b[0] - a[0]),
        a[1] + f * (b[1] - a[1]),
        a[2] + f * (b[2] - a[2]),
    ]
}

impl ColorMap {
    /// Colour of `t` in [0, 1] (clamped; NaN maps to the low end).
    pub fn color(self, t: f64) -> [f64; 3] {
        match self {
            ColorMap::Viridis => piecewise(&VIRIDIS, t),
            ColorMap::CoolWarm => piecewise(&COOLWARM, t),
            ColorMap::Gray => {
                let g = if t.is_finite() {
                    t.clamp(0.0, 1.0)
                } else {
                    0.0
                };
                [g, g, g]
            }
        }
    }
}

/// Per-vertex colours of a scalar field: values are mapped linearly from `range` (default: the
/// finite min and max of `values`) to [0, 1] and then through `map`. Non-finite values are grey.
pub fn scalar_colors(values: &[f64], map: ColorMap, range: Option<(f64, f64)>) -> Vec<[f64; 3]> {
    let (lo, hi) = range.unwrap_or_else(|| {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for &v in values.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if lo > hi { (0.0, 1.0) } else { (lo, hi) }
    });
    let span = if hi > lo { hi - lo } else { 1.0 };
    values
        .iter()
        .map(|&v| {
            if v.is_finite() {
                map.color((v - lo) / span)
            } else {
                [0.5, 0.5, 0.5]
            }
        })
        .collect()
}
