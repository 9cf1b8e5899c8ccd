//! Estimation of a functional map from corresponding descriptors (§2.3.1): descriptor
//! preservation plus Laplacian commutativity, row separable and solved exactly; optional
//! descriptor-operator commutativity (Nogneng & Ovsjanikov 2017) and orientation-preserving
//! (Ren et al. 2018) terms, minimized by conjugate gradients from the separable solution.

use faer::{Mat, MatRef};

use super::map::FunctionalMap;
use super::orientation::{OrientationPrep, multiplication_operator};
use crate::basis::LaplaceBasis;
use crate::dense::{matmul, matmul_tn};
use crate::error::{Result, SpectralError};
use noniso_mesh::TriMesh;

/// Options of [`estimate_from_descriptors`] (pyFM's defaults).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct FmapEstimateOptions {
    /// Weight of descriptor preservation ½‖C12 B2 − B1‖²_F, B_i = Ψi† F_i. Default 1e-1.
    pub descr_mu: f64,
    /// Weight of Laplacian commutativity ½ Σ_ij C_ij² D_ij / ‖D‖_F, D_ij = (λ̂1_i − λ̂2_j)²
    /// with λ̂ the eigenvalues of the shapes scaled to unit area. Default 1e-3.
    pub lap_mu: f64,
    /// Scale every descriptor column to unit A-norm (the same factor on both shapes, from M1).
    /// Default true.
    pub normalize: bool,
    /// Weight of descriptor-operator commutativity (Nogneng & Ovsjanikov 2017)
    /// ½ Σ_f ‖C12 O2_f − O1_f C12‖²_F with O_f = Ψ† diag(f) Ψ, the multiplication by descriptor
    /// f in the reduced basis. Default 0: §2.3.1 uses WKS and the landmark WKM "without any
    /// additional constraints" (pyFM's `fit` default is 1). When positive the energy is no
    /// longer row separable and is minimized by conjugate gradients from the separable solution.
    pub descr_comm_mu: f64,
    /// Use every `descr_comm_stride`-th descriptor for the commutativity and orientation terms
    /// (a cheaper approximation; pyFM's `fit` builds the operators of every descriptor it
    /// keeps). Default 5, as the automatic start.
    pub descr_comm_stride: usize,
    /// Weight of the orientation-preserving term (Ren et al. 2018) ½ Σ_f ‖C12 R2_f − R1_f C12‖²_F
    /// with R_f = Ψ† ⟨n × ∇f, ∇·⟩ Ψ, the derivative along the rotated descriptor gradient
    /// (same descriptor subsampling as the commutativity term). Default 0 (pyFM's default is
    /// 0 too). Needs the meshes: use [`estimate_from_descriptors_on_meshes`]; negative values
    /// ask for orientation-reversing maps (intrinsic symmetries).
    pub orient_mu: f64,
    /// Fix the first column of C12 to what every pointwise map gives: constants map to
    /// constants, C12 e0 = ±√(A1/A2) e0 (as pyFM's `fit` does). Without it the descriptor term
    /// shrinks the constant coefficient (0.69 instead of 1 on a FAUST pair) and the map drifts.
    /// Default true.
    pub fix_constant: bool,
}

impl Default for FmapEstimateOptions {
    fn default() -> Self {
        Self {
            descr_mu: 1e-1,
            lap_mu: 1e-3,
            normalize: true,
            descr_comm_mu: 0.0,
            descr_comm_stride: 5,
            orient_mu: 0.0,
            fix_constant: true,
        }
    }
}

/// Estimates C12 (k1 × k2) from corresponding descriptors F1 (#V1 × d) and F2 (#V2 × d) by
/// minimizing descriptor preservation plus Laplacian commutativity. The energy is separable
/// in the rows of C12: row i solves (μ_d B2 B2ᵀ + μ_l diag(D_i·)) c_i = μ_d B2 b1_i, solved
/// exactly by Cholesky.
///
/// # Errors
/// If the descriptor matrices do not fit the bases or have different column counts.
pub fn estimate_from_descriptors(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    estimate_impl(b1, b2, None, f1, f2, opts)
}

/// [`estimate_from_descriptors`] with the meshes, which the orientation-preserving term
/// ([`FmapEstimateOptions::orient_mu`]) needs for descriptor gradients and face normals.
///
/// # Errors
/// As [`estimate_from_descriptors`], and if a mesh does not fit its basis.
pub fn estimate_from_descriptors_on_meshes(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    m1: &TriMesh,
    m2: &TriMesh,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    for (m, b, w) in [(m1, b1, "source"), (m2, b2, "target")] {
        if m.n_vertices() != b.n_vertices() {
            return Err(SpectralError::Shape {
                what: format!("{w} mesh"),
                expected: format!("{} vertices (its basis)", b.n_vertices()),
                got: format!("{} vertices", m.n_vertices()),
            });
        }
    }
    estimate_impl(b1, b2, Some((m1, m2)), f1, f2, opts)
}

fn estimate_impl(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    meshes: Option<(&TriMesh, &TriMesh)>,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    if opts.orient_mu != 0.0 && meshes.is_none() {
        return Err(SpectralError::Shape {
            what: "orientation term".into(),
            expected: "the meshes (estimate_from_descriptors_on_meshes)".into(),
            got: "bases only".into(),
        });
    }
    if f1.nrows() != b1.n_vertices() || f2.nrows() != b2.n_vertices() || f1.ncols() != f2.ncols() {
        return Err(SpectralError::Shape {
            what: "descriptors".into(),
            expected: format!("{} × d and {} × d", b1.n_vertices(), b2.n_vertices()),
            got: format!(
                "{} × {} and {} × {}",
                f1.nrows(),
                f1.ncols(),
                f2.nrows(),
                f2.ncols()
            ),
        });
    }
    let d = f1.ncols();
    // Each descriptor column scaled to unit A-norm on M1, and by the same factor on M2: a
    // descriptor f1 = f2 ∘ T keeps that relation (a per-shape norm, as pyFM's preprocess
    // uses, breaks it for maps that do not preserve area; measured: 8 FAUST/TOSCA pairs gave
    // the same mean error after ZoomOut either way, and the landmark-WKM fixture of
    // tests/fmap.rs lost its ZoomOut gain with per-shape norms).
    let scale: Vec<f64> = (0..d)
        .map(|j| {
            if !opts.normalize {
                return 1.0;
            }
            let s: f64 = (0..f1.nrows())
                .map(|i| b1.mass[i] * f1[(i, j)].powi(2))
                .sum();
            if s > 0.0 { 1.0 / s.sqrt() } else { 1.0 }
        })
        .collect();
    let g1 = Mat::<f64>::from_fn(f1.nrows(), d, |i, j| f1[(i, j)] * scale[j]);
    let g2 = Mat::<f64>::from_fn(f2.nrows(), d, |i, j| f2[(i, j)] * scale[j]);
    let bb1 = b1.project(g1.as_ref()); // k1 × d
    let bb2 = b2.project(g2.as_ref()); // k2 × d
    let (k1, k2) = (b1.k(), b2.k());
    // Eigenvalues of the unit-area shapes, so the commutativity term is scale invariant.
    let (a1, a2): (f64, f64) = (b1.mass.iter().sum(), b2.mass.iter().sum());
    let dmat = Mat::<f64>::from_fn(k1, k2, |i, j| (b1.evals[i] * a1 - b2.evals[j] * a2).powi(2));
    let dn = dmat.norm_l2().max(1e-300);
    let gram = matmul_tn(bb2.transpose(), bb2.transpose()); // k2 × k2 = B2 B2ᵀ
    let rhs = matmul_tn(bb2.transpose(), bb1.transpose()); // k2 × k1 = B2 B1ᵀ
    let mut c = Mat::<f64>::zeros(k1, k2);
    // The constant coefficient: ψ0 = ±1/√A on each shape, and C12 ψ2,0 = √(A1/A2) ψ1,0.
    let c00 = {
        let sgn = |b: &LaplaceBasis| {
            (0..b.n_vertices())
                .map(|i| b.evecs[(i, 0)])
                .sum::<f64>()
                .signum()
        };
        sgn(b1) * sgn(b2) * (a1 / a2).sqrt()
    };
    // With the first column fixed, each row solves for its entries 1..k2 (offset `f0`).
    let f0 = usize::from(opts.fix_constant);
    for i in 0..k1 {
        let v0 = if i == 0 { c00 } else { 0.0 };
        let m = Mat::<f64>::from_fn(k2 - f0, k2 - f0, |a, b| {
            let (a, b) = (a + f0, b + f0);
            opts.descr_mu * gram[(a, b)]
                + if a == b {
                    opts.lap_mu * dmat[(i, a)] / dn
                } else {
                    0.0
                }
        });
        let r = Mat::<f64>::from_fn(k2 - f0, 1, |a, _| {
            let a = a + f0;
            opts.descr_mu * rhs[(a, i)]
                - if f0 == 1 {
                    opts.descr_mu * gram[(a, 0)] * v0
                } else {
                    0.0
                }
        });
        let sol = match m.llt(faer::Side::Lower) {
            Ok(l) => faer::prelude::Solve::solve(&l, &r),
            Err(_) => {
                // Singular (e.g. the constant row with too few descriptors): least squares via
                // a tiny ridge.
                let mr = Mat::<f64>::from_fn(k2, k2, |a, b| {
                    m[(a, b)] + if a == b { 1e-12 } else { 0.0 }
                });
                let l = mr
                    .llt(faer::Side::Lower)
                    .map_err(|e| SpectralError::Factorization {
                        what: format!("descriptor system of row {i}"),
                        message: format!("{e:?}"),
                    })?;
                faer::prelude::Solve::solve(&l, &r)
            }
        };
        for a in 0..k2 - f0 {
            c[(i, a + f0)] = sol[(a, 0)];
        }
        if f0 == 1 {
            c[(i, 0)] = v0;
        }
    }
    let stride = opts.descr_comm_stride.max(1);
    let column =
        |g: &Mat<f64>, j: usize| -> Vec<f64> { (0..g.nrows()).map(|i| g[(i, j)]).collect() };
    let mut ops: Vec<(Mat<f64>, Mat<f64>, f64)> = Vec::new();
    if opts.descr_comm_mu > 0.0 {
        for j in (0..d).step_by(stride) {
            ops.push((
                multiplication_operator(b1, &column(&g1, j)),
                multiplication_operator(b2, &column(&g2, j)),
                opts.descr_comm_mu,
            ));
        }
    }
    if let (true, Some((m1, m2))) = (opts.orient_mu != 0.0, meshes) {
        let (p1, p2) = (OrientationPrep::new(m1, b1), OrientationPrep::new(m2, b2));
        let mu = opts.orient_mu.abs();
        let sign = opts.orient_mu.signum();
        for j in (0..d).step_by(stride) {
            let o1 = p1.operator(&column(&g1, j));
            let o2 = p2.operator(&column(&g2, j)) * faer::Scale(sign);
            ops.push((o1, o2, mu));
        }
    }
    if !ops.is_empty() {
        let lap = Mat::<f64>::from_fn(k1, k2, |i, j| opts.lap_mu * dmat[(i, j)] / dn);
        c = commutativity_cg(
            &c,
            &gram,
            &rhs,
            &lap,
            &ops,
            opts.descr_mu,
            opts.fix_constant,
        )?;
    }
    Ok(FunctionalMap { c12: c })
}

/// Hessian of the full energy applied to C: μd C B2B2ᵀ + Λ∘C + Σ_f μ_f [R_f O2ᵀ − O1ᵀ R_f] with
/// R_f = C O2_f − O1_f C (the gradient of ½ Σ_f μ_f ‖R_f‖²).
fn hessian_apply(
    c: &Mat<f64>,
    gram: &Mat<f64>,
    lap: &Mat<f64>,
    ops: &[(Mat<f64>, Mat<f64>, f64)],
    mu_d: f64,
) -> Mat<f64> {
    // gram = B2 B2ᵀ (k2 × k2, symmetric).
    let mut h = matmul(c.as_ref(), gram.as_ref()) * faer::Scale(mu_d);
    for i in 0..c.nrows() {
        for j in 0..c.ncols() {
            h[(i, j)] += lap[(i, j)] * c[(i, j)];
        }
    }
    for (o1, o2, mu) in ops {
        let r = matmul(c.as_ref(), o2.as_ref()) - matmul(o1.as_ref(), c.as_ref());
        let g = matmul(r.as_ref(), o2.transpose()) - matmul(o1.transpose(), r.as_ref());
        h += g * faer::Scale(*mu);
    }
    h
}

/// Minimizes the quadratic energy with the commutativity term by conjugate gradients (the
/// Hessian is symmetric positive semi-definite), starting from the separable solution `c0`.
fn commutativity_cg(
    c0: &Mat<f64>,
    gram: &Mat<f64>,
    rhs: &Mat<f64>,
    lap: &Mat<f64>,
    ops: &[(Mat<f64>, Mat<f64>, f64)],
    mu_d: f64,
    fixed_col0: bool,
) -> Result<Mat<f64>> {
    let b = rhs.transpose().to_owned() * faer::Scale(mu_d); // k1 × k2 = μd B1 B2ᵀ
    // With the first column fixed, CG runs on the other columns (the projected operator).
    let mask = |m: &mut Mat<f64>| {
        if fixed_col0 {
            for i in 0..m.nrows() {
                m[(i, 0)] = 0.0;
            }
        }
    };
    let dotm = |x: &Mat<f64>, y: &Mat<f64>| -> f64 {
        (0..x.ncols())
            .map(|j| (0..x.nrows()).map(|i| x[(i, j)] * y[(i, j)]).sum::<f64>())
            .sum()
    };
    let mut x = c0.clone();
    let mut r = &b - hessian_apply(&x, gram, lap, ops, mu_d);
    mask(&mut r);
    let mut p = r.clone();
    let mut rr = dotm(&r, &r);
    let bnorm = dotm(&b, &b).sqrt().max(1e-300);
    for _ in 0..(4 * x.nrows() * x.ncols()).max(100) {
        if rr.sqrt() <= 1e-10 * bnorm {
            break;
        }
        let mut hp = hessian_apply(&p, gram, lap, ops, mu_d);
        mask(&mut hp);
        let php = dotm(&p, &hp);
        if php.is_nan() || php <= 0.0 {
            break;
        }
        let alpha = rr / php;
        x += &p * faer::Scale(alpha);
        r -= &hp * faer::Scale(alpha);
        let rr_new = dotm(&r, &r);
        p = &r + &p * faer::Scale(rr_new / rr);
        rr = rr_new;
    }
    if x.has_nan() {
        return Err(SpectralError::Factorization {
            what: "descriptor-commutativity system".into(),
            message: "conjugate gradients produced NaN".into(),
        });
    }
    Ok(x)
}
