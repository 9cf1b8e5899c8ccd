//! Exact nearest-neighbour search in R^d by blocked brute force (‖q‖² − 2 q·p + ‖p‖² with
//! GEMM tiles), used to convert functional maps to vertex maps (thesis §2.1.3 and §2.2:
//! vertex-to-vertex maps by nearest neighbour in the spectral embedding).

use faer::{Mat, MatRef};
use rayon::prelude::*;

const QBLOCK: usize = 256;
const PBLOCK: usize = 4096;

/// For every row of `queries` (nq × d), the index of the nearest row of `points` (np × d) in
/// the Euclidean norm and the squared distance. Ties go to the smallest index. Exact;
/// deterministic for any thread count.
///
/// # Panics
/// If the column counts differ or `points` is empty.
#[track_caller]
pub fn nearest_rows(queries: MatRef<'_, f64>, points: MatRef<'_, f64>) -> (Vec<u32>, Vec<f64>) {
    assert_eq!(
        queries.ncols(),
        points.ncols(),
        "nearest_rows: dimension mismatch"
    );
    assert!(points.nrows() > 0, "nearest_rows: no points");
    let (nq, np) = (queries.nrows(), points.nrows());
    let pn: Vec<f64> = (0..np)
        .map(|j| points.row(j).iter().map(|x| x * x).sum())
        .collect();
    let blocks: Vec<usize> = (0..nq.div_ceil(QBLOCK)).collect();
    let res: Vec<(Vec<u32>, Vec<f64>)> = blocks
        .into_par_iter()
        .map(|b| {
            let q0 = b * QBLOCK;
            let ql = QBLOCK.min(nq - q0);
            let q = queries.subrows(q0, ql);
            let qn: Vec<f64> = (0..ql)
                .map(|i| q.row(i).iter().map(|x| x * x).sum())
                .collect();
            let mut best = vec![f64::INFINITY; ql];
            let mut arg = vec![0u32; ql];
            let mut p0 = 0;
            while p0 < np {
                let pl = PBLOCK.min(np - p0);
                let mut g = Mat::<f64>::zeros(ql, pl);
                faer::linalg::matmul::matmul(
                    g.as_mut(),
                    faer::Accum::Replace,
                    q,
                    points.subrows(p0, pl).transpose(),
                    1.0,
                    faer::Par::Seq,
                );
                for j in 0..pl {
                    let col = g.col(j);
                    for i in 0..ql {
                        let d = (qn[i] - 2.0 * col[i] + pn[p0 + j]).max(0.0);
                        if d < best[i] {
                            best[i] = d;
                            arg[i] = (p0 + j) as u32;
                        }
                    }
                }
                p0 += pl;
            }
            (arg, best)
        })
        .collect();
    let mut idx = Vec::with_capacity(nq);
    let mut dist = Vec::with_capacity(nq);
    for (a, d) in res {
        idx.extend(a);
        dist.extend(d);
    }
    (idx, dist)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_naive_search() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / (1u64 << 53) as f64
        };
        let (nq, np, d) = (700, 5000, 7);
        let q = Mat::<f64>::from_fn(nq, d, |_, _| rnd());
        let p = Mat::<f64>::from_fn(np, d, |_, _| rnd());
        let (idx, dist) = nearest_rows(q.as_ref(), p.as_ref());
        for i in (0..nq).step_by(37) {
            let mut bi = 0;
            let mut bd = f64::INFINITY;
            for j in 0..np {
                let dd: f64 = (0..d).map(|c| (q[(i, c)] - p[(j, c)]).powi(2)).sum();
                if dd < bd {
                    bd = dd;
                    bi = j;
                }
            }
            assert_eq!(idx[i] as usize, bi);
            assert!((dist[i] - bd).abs() < 1e-12);
        }
    }
}
