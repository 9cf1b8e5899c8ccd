//! Cumulative curves (thesis §3.4.1, §4.5.1, after Kim et al. 2011): the fraction of rows
//! (points, vertices or triangles) whose value is at most x, for x on a grid.

use serde::Serialize;

/// A cumulative curve: `fractions[k]` = fraction of the values ≤ `thresholds[k]`. Non-finite
/// values (unmatched points, degenerate triangles) count in the total but never below a
/// threshold.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Curve {
    /// Grid of x values (increasing).
    pub thresholds: Vec<f64>,
    /// Fraction of values ≤ each threshold, in [0, 1].
    pub fractions: Vec<f64>,
}

/// `n` evenly spaced values from `lo` to `hi` inclusive (`n ≥ 2`; `n = 1` gives `[lo]`).
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo],
        _ => (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect(),
    }
}

impl Curve {
    /// The cumulative curve of `values` on `thresholds` (sorted internally; O((n + k) log n)).
    pub fn cumulative(values: &[f64], thresholds: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        let total = values.len().max(1) as f64;
        let fractions = thresholds
            .iter()
            .map(|&t| v.partition_point(|&x| x <= t) as f64 / total)
            .collect();
        Self {
            thresholds: thresholds.to_vec(),
            fractions,
        }
    }

    /// The curve of all rows of several sets pooled: per threshold, the mean of the sets'
    /// fractions weighted by their row counts. `None` without rows, or when the sets' grids
    /// differ.
    pub fn pooled(curves: &[(usize, &Curve)]) -> Option<Curve> {
        let (_, first) = curves.first()?;
        let total: usize = curves.iter().map(|c| c.0).sum();
        if total == 0 || curves.iter().any(|c| c.1.thresholds != first.thresholds) {
            return None;
        }
        let fractions = (0..first.thresholds.len())
            .map(|j| {
                curves
                    .iter()
                    .map(|(n, c)| c.fractions[j] * *n as f64)
                    .sum::<f64>()
                    / total as f64
            })
            .collect();
        Some(Curve {
            thresholds: first.thresholds.clone(),
            fractions,
        })
    }

    /// Area under the curve divided by the x range (1 for a perfect map, 0 when nothing is
    /// below the largest threshold), by the trapezoid rule.
    pub fn normalized_area(&self) -> f64 {
        let t = &self.thresholds;
        if t.len() < 2 || t[t.len() - 1] <= t[0] {
            return self.fractions.first().copied().unwrap_or(0.0);
        }
        let mut s = 0.0;
        for k in 1..t.len() {
            s += 0.5 * (self.fractions[k] + self.fractions[k - 1]) * (t[k] - t[k - 1]);
        }
        s / (t[t.len() - 1] - t[0])
    }
}

/// Mean of the finite values (NaN when there is none).
pub fn finite_mean(values: &[f64]) -> f64 {
    let (s, n) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Median of the values with non-finite values sorted last (so more than half unmatched gives
/// +inf); NaN for an empty slice.
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v: Vec<f64> = values
        .iter()
        .map(|&x| if x.is_nan() { f64::INFINITY } else { x })
        .collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cumulative_counts_against_brute_force() {
        let vals = [0.3, 0.1, f64::INFINITY, 0.2, 0.2, f64::NAN, 0.0];
        let t = linspace(0.0, 0.4, 9);
        let c = Curve::cumulative(&vals, &t);
        for (k, &x) in t.iter().enumerate() {
            let brute = vals.iter().filter(|&&v| v <= x).count() as f64 / vals.len() as f64;
            assert_eq!(c.fractions[k], brute, "threshold {x}");
        }
        assert_eq!(c.fractions[0], 1.0 / 7.0);
        assert_eq!(*c.fractions.last().unwrap(), 5.0 / 7.0);
    }

    #[test]
    fn area_of_step_curves() {
        let t = linspace(0.0, 1.0, 11);
        assert!((Curve::cumulative(&[0.0; 4], &t).normalized_area() - 1.0).abs() < 1e-15);
        assert_eq!(Curve::cumulative(&[2.0; 4], &t).normalized_area(), 0.0);
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[1.0, f64::NAN, 2.0, 4.0]), 3.0);
        assert!((finite_mean(&[1.0, f64::INFINITY, 3.0]) - 2.0).abs() < 1e-15);
    }
}
