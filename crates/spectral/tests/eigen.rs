//! Accuracy tests of the Laplace–Beltrami eigensolver on generated meshes with analytic spectra.

use faer::Mat;
use noniso_mesh::TriMesh;
use noniso_mesh::fixtures::icosphere;
use noniso_spectral::eigen::EigenMethod;
use noniso_spectral::{EigenOptions, LaplaceBasis, generalized_eigen};

fn lanczos_opts() -> EigenOptions {
    let mut o = EigenOptions::default();
    o.dense_threshold = 0;
    o
}

/// Sphere spectrum l(l+1)/r² with multiplicity 2l+1, first k values.
fn sphere_spectrum(k: usize, r: f64) -> Vec<f64> {
    let mut v = Vec::new();
    let mut l = 0usize;
    while v.len() < k {
        for _ in 0..(2 * l + 1) {
            v.push((l * (l + 1)) as f64 / (r * r));
        }
        l += 1;
    }
    v.truncate(k);
    v
}

fn check_pairs(mesh: &TriMesh, b: &LaplaceBasis) {
    let w = noniso_mesh::operators::cotan_laplacian(mesh);
    let n = mesh.n_vertices();
    let k = b.k();
    // A-orthonormality.
    let g = Mat::<f64>::from_fn(k, k, |i, j| {
        (0..n)
            .map(|r| b.evecs[(r, i)] * b.mass[r] * b.evecs[(r, j)])
            .sum()
    });
    let e = (&g - Mat::<f64>::identity(k, k)).norm_max();
    assert!(e < 1e-9, "A-orthonormality error {e}");
    // Residuals against W directly.
    let wphi =
        noniso_mesh::operators::spmv(&w, &(0..n).map(|r| b.evecs[(r, k - 1)]).collect::<Vec<_>>());
    let mut s = 0.0;
    for r in 0..n {
        let d = wphi[r] - b.evals[k - 1] * b.mass[r] * b.evecs[(r, k - 1)];
        s += d * d / b.mass[r];
    }
    let area: f64 = b.mass.iter().sum();
    assert!(
        s.sqrt() / (b.evals[k - 1] * area + 1.0) < 1e-8,
        "residual of the last pair"
    );
    for i in 1..k {
        assert!(b.evals[i] >= b.evals[i - 1], "ascending");
    }
}

#[test]
fn sphere_eigenvalues_and_multiplicities() {
    // 25 = 1 + 3 + 5 + 7 + 9 eigenvalues, l = 0..4.
    let k = 25;
    let exact = sphere_spectrum(k, 1.0);
    let mut errs = Vec::new();
    for sub in [3u32, 4] {
        let mesh = icosphere(sub);
        let (b, info) = LaplaceBasis::compute(&mesh, k, &lanczos_opts()).unwrap();
        assert_eq!(info.method, EigenMethod::ShiftInvertLanczos);
        assert!(info.success, "{info:?}");
        assert!(info.inertia_check.unwrap().passed);
        check_pairs(&mesh, &b);
        assert!(b.evals[0].abs() < 1e-9);
        let err = (1..k)
            .map(|i| (b.evals[i] - exact[i]).abs() / exact[i])
            .fold(0.0f64, f64::max);
        // Multiplicities: within each l-cluster the spread is far below the gap to the next.
        let mut start = 0;
        for l in 0..5usize {
            let m = 2 * l + 1;
            let cl = &b.evals[start..start + m];
            let spread = cl[m - 1] - cl[0];
            if start + m < k {
                let gap = b.evals[start + m] - cl[m - 1];
                assert!(spread < 0.1 * gap, "l = {l}: spread {spread} gap {gap}");
            }
            start += m;
        }
        errs.push(err);
    }
    // Subdivision 3 (642 vertices): a few percent; error shrinks ~4x per subdivision.
    assert!(errs[0] < 0.05, "{errs:?}");
    assert!(
        errs[1] < errs[0] / 3.0,
        "error must shrink under refinement: {errs:?}"
    );
}

#[test]
fn lanczos_matches_dense_solver() {
    let mesh = noniso_mesh::fixtures::bumpy_sphere(3, 0.15);
    let k = 40;
    let (bl, il) = LaplaceBasis::compute(&mesh, k, &lanczos_opts()).unwrap();
    let mut dense = EigenOptions::default();
    dense.dense_threshold = usize::MAX;
    let (bd, id) = LaplaceBasis::compute(&mesh, k, &dense).unwrap();
    assert_eq!(il.method, EigenMethod::ShiftInvertLanczos);
    assert_eq!(id.method, EigenMethod::Dense);
    for i in 0..k {
        let rel = (bl.evals[i] - bd.evals[i]).abs() / (bd.evals[i].abs() + 1.0);
        assert!(
            rel < 1e-10,
            "eigenvalue {i}: {} vs {}",
            bl.evals[i],
            bd.evals[i]
        );
    }
    // Subspace of the first 30 (a clear gap is needed for subspace comparison).
    let kk = 30;
    let n = mesh.n_vertices();
    let c = Mat::<f64>::from_fn(kk, kk, |i, j| {
        (0..n)
            .map(|r| bl.evecs[(r, i)] * bl.mass[r] * bd.evecs[(r, j)])
            .sum()
    });
    let sv = c.singular_values().unwrap();
    let min_cos = sv.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(min_cos > 1.0 - 1e-8, "min subspace cosine {min_cos}");
}

#[test]
fn two_components_give_two_zero_eigenvalues() {
    let a = icosphere(3);
    let off = a.n_vertices() as u32;
    let mut v = a.vertices().to_vec();
    v.extend(
        a.vertices()
            .iter()
            .map(|p| [p[0] * 2.0 + 5.0, p[1] * 2.0, p[2] * 2.0]),
    );
    let mut f = a.faces().to_vec();
    f.extend(
        a.faces()
            .iter()
            .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
    );
    let mesh = TriMesh::new(v, f).unwrap();
    let (b, info) = LaplaceBasis::compute(&mesh, 10, &lanczos_opts()).unwrap();
    assert!(info.success, "{info:?}");
    assert!(
        b.evals[0].abs() < 1e-9 && b.evals[1].abs() < 1e-9,
        "{:?}",
        b.evals
    );
    assert!(b.evals[2] > 0.1, "{:?}", b.evals);
    // Sphere of radius 2 gives 2/4 = 0.5 (x3) before radius 1's 2 (x3).
    for i in 2..5 {
        assert!((b.evals[i] - 0.5).abs() < 0.03, "{:?}", b.evals);
    }
    check_pairs(&mesh, &b);
}

#[test]
fn npz_round_trip_and_projection() {
    let mesh = icosphere(2);
    let (b, _) = LaplaceBasis::compute(&mesh, 12, &EigenOptions::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("noniso-spectral-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("basis.npz");
    b.save_npz(&p).unwrap();
    let c = LaplaceBasis::load_npz(&p).unwrap();
    assert_eq!(b.evals, c.evals);
    assert_eq!(b.mass, c.mass);
    assert_eq!((&b.evecs - &c.evecs).norm_max(), 0.0);
    // project ∘ reconstruct = identity on coefficients; truncate keeps the prefix.
    let coef = Mat::<f64>::from_fn(12, 2, |i, j| (i as f64 + 1.0) * (j as f64 - 0.5));
    let f = b.reconstruct(coef.as_ref());
    let back = b.project(f.as_ref());
    assert!((&back - &coef).norm_max() < 1e-10);
    let t = b.truncate(5);
    assert_eq!(t.k(), 5);
    assert_eq!(t.evals[..], b.evals[..5]);
    // A coordinate function on the unit sphere lies in the l = 1 space (indices 1..4).
    let x: Vec<f64> = mesh.vertices().iter().map(|p| p[0]).collect();
    let cx = b.project_vec(&x);
    let inside: f64 = cx[1..4].iter().map(|c| c * c).sum();
    let total: f64 = cx.iter().map(|c| c * c).sum();
    assert!(inside / total > 0.999, "{cx:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_is_a_typed_error() {
    let mesh = icosphere(1);
    let w = noniso_mesh::operators::cotan_laplacian(&mesh);
    let mut mass = mesh.vertex_dual_areas().to_vec();
    mass[3] = 0.0;
    let e = generalized_eigen(&w, &mass, 4, &EigenOptions::default()).unwrap_err();
    assert!(e.to_string().contains("mass entry 3"), "{e}");
    let e = generalized_eigen(&w, &mass[..5], 4, &EigenOptions::default()).unwrap_err();
    assert!(e.to_string().contains("mass"), "{e}");
    let good = mesh.vertex_dual_areas().to_vec();
    let e = generalized_eigen(&w, &good, 1000, &EigenOptions::default()).unwrap_err();
    assert!(e.to_string().contains("1000"), "{e}");
}

#[test]
fn single_vector_lanczos_finds_all_copies_of_repeated_eigenvalues() {
    // Single-vector Lanczos (block size 1, only 3 extra vectors) on the symmetric icosphere:
    // every copy of the repeated eigenvalues must be found, and the Sylvester count must agree.
    let mesh = icosphere(3);
    let k = 9; // 1 + 3 + 5
    let mut o = lanczos_opts();
    o.block_size = Some(1);
    o.extra = Some(3);
    o.max_rescues = 8;
    let (b, info) = LaplaceBasis::compute(&mesh, k, &o).unwrap();
    let mut dense = EigenOptions::default();
    dense.dense_threshold = usize::MAX;
    let (bd, _) = LaplaceBasis::compute(&mesh, k, &dense).unwrap();
    assert!(info.success, "{info:?}");
    for i in 0..k {
        assert!(
            (b.evals[i] - bd.evals[i]).abs() < 1e-8 * (bd.evals[i] + 1.0),
            "{:?} vs {:?} ({info:?})",
            b.evals,
            bd.evals
        );
    }
    let c = info.inertia_check.unwrap();
    assert!(c.passed && c.computed_below >= k);
    assert_eq!(c.inertia.negative, c.computed_below);
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let mesh = noniso_mesh::fixtures::bumpy_sphere(3, 0.1);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| LaplaceBasis::compute(&mesh, 20, &lanczos_opts()).unwrap().0)
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.evals, b.evals);
    assert_eq!((&a.evecs - &b.evecs).norm_max(), 0.0);
}

#[test]
fn non_convergence_is_reported_in_info_not_as_an_error() {
    let mesh = icosphere(3);
    let mut o = lanczos_opts();
    o.max_restarts = 0;
    o.basis_size = Some(60);
    o.block_size = Some(4);
    let (b, info) = LaplaceBasis::compute(&mesh, 40, &o).unwrap();
    assert!(!info.success, "{info:?}");
    assert_eq!(b.k(), 40);
    assert!(info.converged < 40);
    assert_eq!(info.residuals.len(), 40);
}

/// W is positive semi-definite with exactly one zero eigenvalue per connected component, on
/// every generated fixture, by Sylvester's law of inertia (an LBLᵀ of W − τA): at τ slightly
/// below 0 no eigenvalue lies below τ (no negative eigenvalue at all, however small its
/// eigenvector's share of a random vector), and at τ between 0 and λ₂ exactly one per component
/// does. Random quadratic forms, which large eigenvalues dominate, cannot show either.
#[test]
fn cotangent_laplacian_is_psd_by_inertia_on_every_fixture() {
    use noniso_spectral::factor::{SymbolicPattern, inertia, shifted_matrix};
    for (name, m) in noniso_mesh::fixtures::all_meshes() {
        let w = noniso_mesh::operators::cotan_laplacian(&m);
        let a = m.vertex_dual_areas();
        // λ₂ of the unit-area mesh is O(1); scale the shifts by the mesh's area.
        let s = m.total_area();
        let b = LaplaceBasis::compute(&m, 2, &EigenOptions::default())
            .unwrap()
            .0;
        let lambda2 = b.evals[1];
        for (tau, expected) in [(-1e-9 / s, 0usize), (0.5 * lambda2, m.n_components())] {
            let k = shifted_matrix(&w, a, tau);
            let pat = SymbolicPattern::new(&k).unwrap();
            let i = inertia(&pat, &k, faer::Par::Seq);
            assert_eq!(i.zero, 0, "{name}: pivot breakdown at τ = {tau}");
            assert_eq!(
                i.negative, expected,
                "{name}: eigenvalues below τ = {tau} (λ₂ = {lambda2})"
            );
        }
    }
}
