//! Orientation operators of Ren et al. 2018 in the reduced basis, R_f = Ψ† ⟨n × ∇f, ∇·⟩ Ψ, and
//! the multiplication operators O_f = Ψ† diag(f) Ψ of descriptor commutativity (Nogneng &
//! Ovsjanikov 2017), as used by the estimation terms of [`super::FmapEstimateOptions`].

use faer::Mat;

use crate::basis::LaplaceBasis;
use crate::dense::matmul_tn;
use noniso_mesh::TriMesh;

/// Per-mesh data of the orientation operators: face normals and areas, the face gradients of
/// the basis functions and their face averages.
pub(crate) struct OrientationPrep {
    normals: Vec<[f64; 3]>,
    areas: Vec<f64>,
    grad: noniso_mesh::SparseMat,
    /// ∇ψ_b on each face: rows 3f..3f+3, k columns.
    grad_psi: Mat<f64>,
    /// A_face · mean of ψ_a over the face corners (F × k).
    avg_psi: Mat<f64>,
}

impl OrientationPrep {
    pub(crate) fn new(m: &TriMesh, b: &LaplaceBasis) -> Self {
        let grad = noniso_mesh::operators::face_gradient(m);
        let grad_psi = crate::dense::sparse_times_dense(&grad, b.evecs.as_ref());
        let areas = m.face_areas().to_vec();
        let avg_psi = Mat::<f64>::from_fn(m.n_faces(), b.k(), |f, a| {
            let t = m.faces()[f];
            areas[f] * t.iter().map(|&v| b.evecs[(v as usize, a)]).sum::<f64>() / 3.0
        });
        Self {
            normals: noniso_mesh::geometry::face_normals(m),
            areas,
            grad,
            grad_psi,
            avg_psi,
        }
    }

    /// R_f (k × k): (R_f)_{ab} = Σ_faces A_face · avg(ψ_a) · ⟨n × ∇f, ∇ψ_b⟩, the reduced form of
    /// g ↦ ⟨n × ∇f, ∇g⟩ tested against ψ_a.
    pub(crate) fn operator(&self, f: &[f64]) -> Mat<f64> {
        let gf = noniso_mesh::operators::spmv(&self.grad, f);
        let nf = self.areas.len();
        let k = self.grad_psi.ncols();
        let s = Mat::<f64>::from_fn(nf, k, |face, bb| {
            let g = [gf[3 * face], gf[3 * face + 1], gf[3 * face + 2]];
            let x = noniso_mesh::geometry::cross(self.normals[face], g);
            (0..3)
                .map(|d| x[d] * self.grad_psi[(3 * face + d, bb)])
                .sum()
        });
        matmul_tn(self.avg_psi.as_ref(), s.as_ref())
    }
}

/// O_f = Ψ† diag(f) Ψ = Ψᵀ A diag(f) Ψ (k × k): multiplication by f in the reduced basis.
pub(crate) fn multiplication_operator(b: &LaplaceBasis, f: &[f64]) -> Mat<f64> {
    let af = Mat::<f64>::from_fn(b.n_vertices(), b.k(), |i, j| {
        b.mass[i] * f[i] * b.evecs[(i, j)]
    });
    matmul_tn(b.evecs.as_ref(), af.as_ref())
}

/// The orientation operator of a function f in the reduced basis (k × k):
/// (R_f)_{ab} = Σ_faces A_face · avg(ψ_a) · ⟨n × ∇f, ∇ψ_b⟩ (Ren et al. 2018), as used by
/// [`FmapEstimateOptions::orient_mu`](crate::fmap::FmapEstimateOptions::orient_mu).
///
/// # Panics
/// If `f` or the basis does not have one entry per vertex of `mesh`.
#[track_caller]
pub fn orientation_operator(mesh: &TriMesh, basis: &LaplaceBasis, f: &[f64]) -> Mat<f64> {
    assert_eq!(
        f.len(),
        mesh.n_vertices(),
        "orientation_operator: f has the wrong length"
    );
    assert_eq!(
        basis.n_vertices(),
        mesh.n_vertices(),
        "orientation_operator: basis does not fit the mesh"
    );
    OrientationPrep::new(mesh, basis).operator(f)
}
