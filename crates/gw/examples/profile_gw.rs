//! Profiling helper: entropic GW on random clouds, prints per-iteration Sinkhorn reports.
use faer::Mat;
use noniso_gw::{GwOptions, GwProblem, entropic_gw};
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(250);
    let mut s = 12345u64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let a: Vec<[f64; 3]> = (0..n).map(|_| [rnd(), rnd(), 0.0]).collect();
    let b: Vec<[f64; 3]> = (0..n).map(|_| [rnd(), rnd(), rnd()]).collect();
    let dist = |p: &[[f64; 3]]| {
        let d = Mat::from_fn(n, n, |i, j| {
            ((p[i][0] - p[j][0]).powi(2)
                + (p[i][1] - p[j][1]).powi(2)
                + (p[i][2] - p[j][2]).powi(2))
            .sqrt()
        });
        let m = d
            .col_iter()
            .flat_map(|c| c.iter().copied().collect::<Vec<_>>())
            .fold(0.0, f64::max);
        Mat::from_fn(n, n, |i, j| d[(i, j)] / m)
    };
    let grid = std::env::args().nth(2).is_some_and(|s| s == "grid");
    let iters: usize = std::env::args()
        .nth(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let (d0, d) = (dist(&a), dist(&b));
    let (d0, mu0) = if grid {
        noniso_gw::grid_metric(&noniso_gw::GridOptions::default())
    } else {
        (d0, vec![1.0 / n as f64; n])
    };
    let mu = vec![1.0 / n as f64; n];
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    let o = GwOptions::with(0.005, iters);
    let t = Instant::now();
    let r = entropic_gw(&p, None, &o).unwrap();
    println!("{:.3} s, loss {}", t.elapsed().as_secs_f64(), r.gw_loss);
    for h in &r.info.history {
        println!("{:?} change {:.2e}", h.sinkhorn, h.change);
    }
}
