//! The canonical domain Σ0 of the metric alignment layer: a distorted √n0 × √n0 grid and its
//! max-normalized Euclidean metric D0 (thesis §5.3, initialization of D0; §5.2.2).

use faer::Mat;

/// Options of the distorted grid (§5.3).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct GridOptions {
    /// Grid side √n0; 32 in all experiments (§5.2.2).
    pub side: usize,
    /// Row stretch α_x of x_distorted = x (1 + (α_x − 1) y); 1.1 (§5.3).
    pub alpha_x: f64,
    /// Column stretch α_y of y_distorted = y (1 + (α_y − 1) x); 1.2 (§5.3).
    pub alpha_y: f64,
}

impl Default for GridOptions {
    fn default() -> Self {
        Self {
            side: 32,
            alpha_x: 1.1,
            alpha_y: 1.2,
        }
    }
}

/// Distorted grid points. Point `i = row · side + col` (row-major image layout, the layout of
/// the images f0 reshaped to side × side) has initial coordinates x = col/(side−1),
/// y = row/(side−1) in \[0, 1\]² and is moved to (x (1 + (α_x − 1) y), y (1 + (α_y − 1) x)).
pub fn distorted_grid_points(o: &GridOptions) -> Vec<[f64; 2]> {
    let s = o.side.max(1);
    let h = if s > 1 { 1.0 / (s - 1) as f64 } else { 0.0 };
    let mut p = Vec::with_capacity(s * s);
    for row in 0..s {
        for col in 0..s {
            let (x, y) = (col as f64 * h, row as f64 * h);
            p.push([
                x * (1.0 + (o.alpha_x - 1.0) * y),
                y * (1.0 + (o.alpha_y - 1.0) * x),
            ]);
        }
    }
    p
}

/// D0 (Euclidean distances between the distorted grid points, divided by their maximum) and
/// the uniform measure μ0 = 1/n0.
pub fn grid_metric(o: &GridOptions) -> (Mat<f64>, Vec<f64>) {
    let p = distorted_grid_points(o);
    let n0 = p.len();
    let mut d = Mat::from_fn(n0, n0, |i, j| {
        ((p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2)).sqrt()
    });
    crate::shapes::max_normalize(&mut d);
    (d, vec![1.0 / n0 as f64; n0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_follow_the_distortion_formula() {
        let o = GridOptions::default();
        let p = distorted_grid_points(&o);
        assert_eq!(p.len(), 1024);
        // (x, y) = (1, 1) → (1.1, 1.2); (1, 0) → (1, 0); (0, 1) → (0, 1).
        let last = p[1023];
        assert!((last[0] - 1.1).abs() < 1e-15 && (last[1] - 1.2).abs() < 1e-15);
        assert_eq!(p[31], [1.0, 0.0]);
        assert_eq!(p[31 * 32], [0.0, 1.0]);
        let (d, mu0) = grid_metric(&o);
        assert!((mu0.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // The largest distance is the diagonal (0,0)-(1.1,1.2), normalized to 1.
        assert!((d[(0, 1023)] - 1.0).abs() < 1e-15);
        // Not symmetric under the x <-> y reflection any more.
        assert!((d[(0, 31)] - d[(0, 31 * 32)]).abs() < 1e-15);
        assert!((d[(31, 1023)] - d[(31 * 32, 1023)]).abs() > 1e-3);
    }
}
