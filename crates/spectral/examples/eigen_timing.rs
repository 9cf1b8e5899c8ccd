//! Times the Laplace–Beltrami eigensolver on a mesh file: `eigen_timing MESH K [BLOCK]`.
use noniso_spectral::{EigenOptions, LaplaceBasis};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: eigen_timing MESH K [BLOCK]");
    let k: usize = args.get(2).map_or(100, |s| s.parse().expect("K"));
    let mesh = noniso_mesh::io::read_mesh(path).expect("mesh");
    let mut opts = EigenOptions::default();
    if let Some(b) = args.get(3) {
        opts.block_size = Some(b.parse().expect("BLOCK"));
    }
    if let Some(m) = args.get(4) {
        opts.basis_size = Some(m.parse().expect("BASIS"));
    }
    let t = std::time::Instant::now();
    let (b, info) = LaplaceBasis::compute(&mesh, k, &opts).expect("eigen");
    let el = t.elapsed().as_secs_f64();
    let maxres = info.residuals.iter().cloned().fold(0.0, f64::max);
    println!(
        "n={} k={k} time={el:.3}s success={} restarts={} apps={} maxres={maxres:.2e} inertia={:?} rescues={} evals={} refinements={}",
        mesh.n_vertices(),
        info.success,
        info.restarts,
        info.applications,
        info.inertia_check,
        info.rescues,
        info.residual_evaluations,
        info.refinements
    );
    println!("{:?}", info.timings);
    println!(
        "evals[..5] = {:?}, last = {}",
        &b.evals[..5],
        b.evals[k - 1]
    );
}
