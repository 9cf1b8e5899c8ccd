//! Micro-benchmark of the block Gram–Schmidt products.
use faer::{Accum, Mat, Par};
fn main() {
    let n = 5000;
    for &(m, b) in &[(600usize, 16usize), (600, 32), (300, 16)] {
        let v = Mat::<f64>::from_fn(n, m, |i, j| ((i * 7 + j * 13) % 101) as f64);
        let w = Mat::<f64>::from_fn(n, b, |i, j| ((i * 3 + j) % 17) as f64);
        for par in [Par::Seq, Par::rayon(2)] {
            let mut c = Mat::<f64>::zeros(m, b);
            let t = std::time::Instant::now();
            for _ in 0..10 {
                faer::linalg::matmul::matmul(c.as_mut(), Accum::Replace, v.transpose(), w.as_ref(), 1.0, par);
            }
            let t1 = t.elapsed().as_secs_f64() / 10.0;
            let mut w2 = w.clone();
            let t = std::time::Instant::now();
            for _ in 0..10 {
                faer::linalg::matmul::matmul(w2.as_mut(), Accum::Add, v.as_ref(), c.as_ref(), -1.0, par);
            }
            let t2 = t.elapsed().as_secs_f64() / 10.0;
            let gf = 2.0 * n as f64 * m as f64 * b as f64 / 1e9;
            println!("m={m} b={b} {par:?}: VtW {:.2} GF/s, VC {:.2} GF/s", gf / t1, gf / t2);
        }
    }
}
