//! The Laplace–Beltrami basis of a mesh: the first k eigenpairs of W φ = λ A φ (weak cotangent
//! Laplacian, lumped mass), A-orthonormal, with projection and reconstruction of functions
//! (the spectral representation used by functional maps, thesis §2.1.2) and `.npz` I/O.

use std::path::Path;

use faer::{Mat, MatRef};

use crate::eigen::{EigenInfo, EigenOptions, generalized_eigen};
use crate::error::{Result, SpectralError};
use noniso_mesh::TriMesh;
use noniso_mesh::io::npy::{read_npz, write_npz};

/// First k Laplace–Beltrami eigenpairs of a mesh.
#[derive(Debug, Clone)]
pub struct LaplaceBasis {
    /// Eigenvalues λ_1 ≤ … ≤ λ_k (λ_1 = 0 for a connected closed mesh).
    pub evals: Vec<f64>,
    /// Eigenvectors Ψ (#V × k), A-orthonormal: Ψᵀ A Ψ = I.
    pub evecs: Mat<f64>,
    /// Lumped mass (vertex dual areas) A, #V.
    pub mass: Vec<f64>,
}

impl LaplaceBasis {
    /// Computes the first `k` eigenpairs of the mesh's cotangent Laplacian with the lumped
    /// mass; returns the basis and the solver's convergence information.
    ///
    /// # Errors
    /// See [`generalized_eigen`].
    pub fn compute(mesh: &TriMesh, k: usize, opts: &EigenOptions) -> Result<(Self, EigenInfo)> {
        let w = noniso_mesh::operators::cotan_laplacian(mesh);
        let mass = mesh.vertex_dual_areas().to_vec();
        let out = generalized_eigen(&w, &mass, k, opts)?;
        Ok((
            Self {
                evals: out.evals,
                evecs: out.evecs,
                mass,
            },
            out.info,
        ))
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.evecs.nrows()
    }

    /// Number of basis functions k.
    pub fn k(&self) -> usize {
        self.evecs.ncols()
    }

    /// Ψᵀ A (k × #V), the pseudo-inverse Ψ⁺ of the thesis (§2.1.2).
    pub fn pinv(&self) -> Mat<f64> {
        Mat::from_fn(self.k(), self.n_vertices(), |i, j| {
            self.evecs[(j, i)] * self.mass[j]
        })
    }

    /// Spectral coefficients Ψᵀ A f of functions f (#V × m) → (k × m).
    ///
    /// # Panics
    /// If `f` does not have #V rows.
    #[track_caller]
    pub fn project(&self, f: MatRef<'_, f64>) -> Mat<f64> {
        assert_eq!(f.nrows(), self.n_vertices(), "project: f must have #V rows");
        let af = Mat::<f64>::from_fn(f.nrows(), f.ncols(), |i, j| self.mass[i] * f[(i, j)]);
        crate::dense::matmul_tn(self.evecs.as_ref(), af.as_ref())
    }

    /// Spectral coefficients of one function.
    #[track_caller]
    pub fn project_vec(&self, f: &[f64]) -> Vec<f64> {
        let m = MatRef::from_column_major_slice(f, f.len(), 1);
        let c = self.project(m);
        (0..self.k()).map(|i| c[(i, 0)]).collect()
    }

    /// Functions Ψ c from coefficients c (k × m) → (#V × m).
    ///
    /// # Panics
    /// If `c` does not have k rows.
    #[track_caller]
    pub fn reconstruct(&self, c: MatRef<'_, f64>) -> Mat<f64> {
        assert_eq!(c.nrows(), self.k(), "reconstruct: c must have k rows");
        crate::dense::matmul(self.evecs.as_ref(), c)
    }

    /// The basis restricted to its first `k` functions.
    ///
    /// # Panics
    /// If `k` exceeds the current size.
    #[track_caller]
    pub fn truncate(&self, k: usize) -> Self {
        assert!(k <= self.k(), "truncate: k = {k} > {}", self.k());
        Self {
            evals: self.evals[..k].to_vec(),
            evecs: self.evecs.as_ref().subcols(0, k).to_owned(),
            mass: self.mass.clone(),
        }
    }

    /// Writes `evals` (k), `evecs` (#V × k, C order) and `mass` (#V) to an `.npz` file readable
    /// by `numpy.load` (atomic write).
    pub fn save_npz(&self, path: impl AsRef<Path>) -> Result<()> {
        let (n, k) = (self.n_vertices(), self.k());
        let mut ev = Vec::with_capacity(n * k);
        for i in 0..n {
            for j in 0..k {
                ev.push(self.evecs[(i, j)]);
            }
        }
        write_npz(
            path,
            &[
                ("evals", &[k], &self.evals),
                ("evecs", &[n, k], &ev),
                ("mass", &[n], &self.mass),
            ],
        )?;
        Ok(())
    }

    /// Reads a basis written by [`LaplaceBasis::save_npz`] (or by numpy with the same arrays).
    pub fn load_npz(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let arrays = read_npz(path)?;
        let get = |name: &str| {
            arrays
                .iter()
                .find(|(k, _)| k == name || k == &format!("{name}.npy"))
                .map(|(_, a)| a)
                .ok_or_else(|| SpectralError::File {
                    path: path.to_path_buf(),
                    message: format!("missing array '{name}'"),
                })
        };
        let evals = get("evals")?;
        let evecs = get("evecs")?;
        let mass = get("mass")?;
        let bad = |message: String| SpectralError::File {
            path: path.to_path_buf(),
            message,
        };
        if evals.shape.len() != 1 {
            return Err(bad(format!(
                "'evals' must be 1-D, has shape {:?}",
                evals.shape
            )));
        }
        let k = evals.shape[0];
        let (n, kk) = match evecs.shape.as_slice() {
            [n, kk] => (*n, *kk),
            s => return Err(bad(format!("'evecs' must be 2-D, has shape {s:?}"))),
        };
        if kk != k {
            return Err(bad(format!(
                "'evecs' has {kk} columns but 'evals' has {k} entries"
            )));
        }
        if mass.shape != [n] {
            return Err(bad(format!(
                "'mass' has shape {:?} but 'evecs' has {n} rows",
                mass.shape
            )));
        }
        if let Some(i) = mass.data.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
            return Err(bad(format!(
                "'mass' entry {i} is {} (vertex areas must be positive and finite)",
                mass.data[i]
            )));
        }
        for (name, a) in [("evals", evals), ("evecs", evecs)] {
            if let Some(i) = a.data.iter().position(|x| !x.is_finite()) {
                return Err(bad(format!(
                    "'{name}' entry {i} is {} (not finite)",
                    a.data[i]
                )));
            }
        }
        if k == 0 {
            return Err(bad("the basis has no eigenpairs (k = 0)".into()));
        }
        let data = &evecs.data;
        Ok(Self {
            evals: evals.data.clone(),
            evecs: Mat::from_fn(n, k, |i, j| data[i * k + j]),
            mass: mass.data.clone(),
        })
    }
}
