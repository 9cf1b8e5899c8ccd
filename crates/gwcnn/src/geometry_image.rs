//! Geometry images: the baseline of thesis Table 5.1 and Fig. 5.8 (GI, Sinha, Bai & Ramani
//! 2016), our implementation for genus-0 meshes.
//!
//! A closed genus-0 mesh is mapped to the unit sphere, the sphere is unfolded onto the square
//! by the octahedral map, and per-vertex features are binned into a `side × side` image that
//! the same CNN as the GW images classifies (thesis §5.4 compares the two representations).
//!
//! # Steps and the choices we made
//! 1. **Spherical embedding** ([`tutte_sphere`]): one face is removed, its three corners are
//!    fixed on an equilateral triangle and the rest is placed by a Tutte embedding with
//!    cotangent weights clamped to be positive (bijective by Tutte's theorem, close to
//!    harmonic where the cotangents are positive); inverse stereographic projection lifts the
//!    plane to the sphere and a Möbius normalization ([`mobius_balance`]) moves the
//!    area-weighted centroid of the vertices to the centre.
//! 2. **Authalic correction** ([`area_correct`]): Sinha et al. use an authalic
//!    (area-preserving) spherical parametrization. We approximate it by a few steps of
//!    entropic optimal transport on the sphere: the vertices carry their dual areas, the target
//!    is the uniform measure on [`GeometryImageOptions::ot_targets`] Fibonacci points, the cost
//!    the squared chordal distance, and each vertex moves to the (re-normalized) barycentre of
//!    its transport plan row. This equalizes area at the scale of the target spacing, not per
//!    triangle; [`SphericalMap::area_distortion`] reports what remains.
//! 3. **Orientation** ([`intrinsic_frame`]): a geometry image depends on the rotation of the
//!    sphere. We fix it intrinsically: the image's +z (the octahedron's centre) points along
//!    the area-weighted "dipole" Σ a_i φ₁(i) s_i of the first non-constant Laplace–Beltrami
//!    eigenfunction on the sphere, +x along that of φ₂ (orthogonalized); eigenfunction signs
//!    are fixed by positive skewness Σ a_i φ(i)³ > 0. (Sinha et al. augment over rotations
//!    instead; this is our choice, see docs/architecture.md.) For an eigenfunction that is odd
//!    under a symmetry of the shape (e.g. left–right on a bilateral animal) the skewness
//!    vanishes and its sign, hence the image's, is arbitrary: flipping ex turns the image by
//!    180° (u, v → −u, −v), which the dihedral training augmentation covers.
//! 4. **Image** ([`geometry_image`]): octahedral unfolding ([`octahedral_uv`]) of each vertex;
//!    a pixel holds the area-weighted mean of the features of the vertices falling into it,
//!    or, if none does, the features of the vertex nearest (on the sphere) to the pixel
//!    centre's preimage ([`octahedral_point`]).
//!
//! # Example
//! ```
//! use noniso_gwcnn::geometry_image::{GeometryImageOptions, mesh_geometry_image};
//! // An elongated ellipsoid with its height as the one feature channel.
//! let mesh = noniso_mesh::fixtures::ellipsoid(3, [3.0, 1.0, 1.0]);
//! let height: Vec<f64> = mesh.vertices().iter().map(|p| p[2]).collect();
//! let (image, map) = mesh_geometry_image(&mesh, &[height], &GeometryImageOptions::default())?;
//! assert_eq!((image.nrows(), image.ncols()), (32 * 32, 1)); // pixel row·32 + col, channel
//! assert!(map.area_distortion < 0.3); // mean |ln area ratio| per face
//! # Ok::<(), noniso_gwcnn::CnnError>(())
//! ```

use faer::{Mat, Par};
use noniso_mesh::TriMesh;
use noniso_mesh::geometry::{cross, dot, edge_cotan_weights, norm, normalize, sub};
use noniso_spectral::factor::{SparseCholesky, SymbolicPattern};
use noniso_spectral::{EigenOptions, LaplaceBasis};

use crate::error::{CnnError, Result};

/// Options of [`mesh_geometry_image`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct GeometryImageOptions {
    /// Image side (pixels). Default 32, the size of the GW grid (thesis §5.2.2).
    pub side: usize,
    /// Entropic OT steps of the authalic correction (0 = conformal-like embedding only).
    /// Default 6: on TOSCA's 5k-vertex shapes the area distortion stops falling after about 6
    /// steps (david0: 7.87 after the embedding, 4.24, 2.37, 1.39, 0.86, 0.60, 0.51, then
    /// 0.49–0.47), the remainder being below the OT blur.
    pub area_steps: usize,
    /// Entropy ε of each OT step, on squared chordal distances (range [0, 4]). Default 0.01
    /// (blur √ε = 0.1, about the spacing of 1024 points on the unit sphere).
    pub ot_epsilon: f64,
    /// Number of uniform (Fibonacci) target points of the OT steps. Default 1024.
    pub ot_targets: usize,
}

impl Default for GeometryImageOptions {
    fn default() -> Self {
        Self {
            side: 32,
            area_steps: 6,
            ot_epsilon: 0.01,
            ot_targets: 1024,
        }
    }
}

/// A spherical parametrization and its quality.
#[derive(Debug, Clone)]
pub struct SphericalMap {
    /// Unit-sphere position of each vertex.
    pub positions: Vec<[f64; 3]>,
    /// Faces whose spherical image is inverted against the map's overall orientation.
    pub flipped_faces: usize,
    /// Area distortion: surface-area-weighted mean of |ln(r_f)|, r_f = (share of the sphere's
    /// area of face f's image) / (share of the surface area of f). 0 for an authalic map.
    pub area_distortion: f64,
}

/// Unit-sphere point → octahedral square coordinates (u, v) ∈ [−1, 1]²: the upper hemisphere
/// (z ≥ 0) fills the inner diamond |u| + |v| ≤ 1, the lower one is folded out to the corners.
pub fn octahedral_uv(p: [f64; 3]) -> [f64; 2] {
    let s = p[0].abs() + p[1].abs() + p[2].abs();
    let (a, b) = (p[0] / s, p[1] / s);
    if p[2] >= 0.0 {
        [a, b]
    } else {
        [(1.0 - b.abs()) * sign(a), (1.0 - a.abs()) * sign(b)]
    }
}

/// Inverse of [`octahedral_uv`]: square coordinates → unit-sphere point.
pub fn octahedral_point(uv: [f64; 2]) -> [f64; 3] {
    let (u, v) = (uv[0], uv[1]);
    let z = 1.0 - u.abs() - v.abs();
    let (x, y) = if z >= 0.0 {
        (u, v)
    } else {
        ((1.0 - v.abs()) * sign(u), (1.0 - u.abs()) * sign(v))
    };
    normalize([x, y, z])
}

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// Checks that the mesh is a closed, connected genus-0 surface (a geometry image needs one).
fn check_sphere_topology(mesh: &TriMesh) -> Result<()> {
    let (v, comps, loops) = (
        mesh.n_vertices(),
        mesh.n_components(),
        mesh.boundary_loops().len(),
    );
    let euler = mesh.euler_characteristic();
    if comps != 1 || loops != 0 || euler != 2 {
        return Err(CnnError::InvalidArgument {
            what: "mesh for a geometry image",
            reason: format!(
                "needs a closed connected genus-0 surface, got {comps} component(s), {loops} \
                 boundary loop(s), Euler characteristic {euler}"
            ),
        });
    }
    if v < 4 {
        return Err(CnnError::InvalidArgument {
            what: "mesh for a geometry image",
            reason: format!("needs at least 4 vertices, got {v}"),
        });
    }
    Ok(())
}

/// Step 1 of the module docs: Tutte embedding of the mesh minus its largest face onto a
/// triangle, inverse stereographic projection and Möbius balancing.
///
/// # Errors
/// A mesh that is not closed, connected and genus 0; a failed factorization.
pub fn tutte_sphere(mesh: &TriMesh) -> Result<Vec<[f64; 3]>> {
    check_sphere_topology(mesh)?;
    let n = mesh.n_vertices();
    let faces = mesh.faces();
    let areas = mesh.face_areas();
    let punct = (0..faces.len())
        .max_by(|&a, &b| areas[a].total_cmp(&areas[b]))
        .expect("a closed mesh has faces");
    let bnd = faces[punct].map(|x| x as usize);
    // Edge weights (cot α + cot β)/2, clamped positive below; edges in topology order, so
    // the sums below have a fixed order and the embedding is bitwise reproducible.
    let edges = &mesh.topology().edges;
    let w: Vec<((usize, usize), f64)> = edges
        .iter()
        .zip(edge_cotan_weights(mesh))
        .map(|(e, x)| {
            (
                (e[0] as usize, e[1] as usize),
                if x.is_finite() { x } else { 0.0 },
            )
        })
        .collect();
    // Clamp floor relative to the median |w| (robust to needle faces' huge cotangents).
    let mut mags: Vec<f64> = w.iter().map(|(_, x)| x.abs()).collect();
    mags.sort_by(f64::total_cmp);
    let median = mags.get(mags.len() / 2).copied().unwrap_or(1.0);
    let floor = 1e-3 * median.max(f64::MIN_POSITIVE);
    // Interior numbering.
    let mut idx = vec![usize::MAX; n];
    let mut m = 0;
    for (v, slot) in idx.iter_mut().enumerate() {
        if !bnd.contains(&v) {
            *slot = m;
            m += 1;
        }
    }
    let corners = [
        [0.0, 1.0],
        [-(3f64.sqrt()) / 2.0, -0.5],
        [3f64.sqrt() / 2.0, -0.5],
    ];
    let mut diag = vec![0.0; m];
    let mut trip: Vec<faer::sparse::Triplet<usize, usize, f64>> = Vec::with_capacity(2 * w.len());
    let mut rhs = Mat::<f64>::zeros(m, 2);
    for &((i, j), x) in &w {
        let x = x.max(floor);
        let (bi, bj) = (idx[i], idx[j]);
        if bi != usize::MAX {
            diag[bi] += x;
        }
        if bj != usize::MAX {
            diag[bj] += x;
        }
        match (bi != usize::MAX, bj != usize::MAX) {
            (true, true) => {
                trip.push(faer::sparse::Triplet::new(bi.max(bj), bi.min(bj), -x));
            }
            (true, false) | (false, true) => {
                let (int, b) = if bi != usize::MAX { (bi, j) } else { (bj, i) };
                let k = bnd.iter().position(|&q| q == b).expect("boundary vertex");
                rhs[(int, 0)] += x * corners[k][0];
                rhs[(int, 1)] += x * corners[k][1];
            }
            (false, false) => {}
        }
    }
    for (i, d) in diag.iter().enumerate() {
        trip.push(faer::sparse::Triplet::new(i, i, *d));
    }
    let k = faer::sparse::SparseColMat::try_new_from_triplets(m, m, &trip).map_err(|e| {
        CnnError::InvalidArgument {
            what: "Tutte system",
            reason: format!("{e:?}"),
        }
    })?;
    let pattern = std::sync::Arc::new(SymbolicPattern::new(&k)?);
    let chol = SparseCholesky::new(pattern, &k, Par::Seq)?;
    chol.solve_in_place(rhs.as_mut(), Par::Seq);
    let mut pos = vec![[0.0; 3]; n];
    for v in 0..n {
        let (u, vv) = if idx[v] == usize::MAX {
            let k = bnd.iter().position(|&q| q == v).expect("boundary vertex");
            (corners[k][0], corners[k][1])
        } else {
            (rhs[(idx[v], 0)], rhs[(idx[v], 1)])
        };
        let r2 = u * u + vv * vv;
        pos[v] = [
            2.0 * u / (r2 + 1.0),
            2.0 * vv / (r2 + 1.0),
            (r2 - 1.0) / (r2 + 1.0),
        ];
    }
    // The planar orientation may come out mirrored: make faces positively oriented on the
    // sphere (outward normals for an outward-oriented mesh).
    let signed: f64 = faces
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|x| pos[x as usize]);
            dot(a, cross(b, c))
        })
        .sum();
    let mesh_volume: f64 = faces
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|x| mesh.vertices()[x as usize]);
            dot(a, cross(b, c))
        })
        .sum();
    if signed * mesh_volume.signum() < 0.0 {
        for p in &mut pos {
            p[1] = -p[1];
        }
    }
    mobius_balance(&mut pos, mesh.vertex_dual_areas(), 200);
    Ok(pos)
}

/// Möbius normalization: repeatedly applies the sphere automorphism that sends the current
/// weighted centroid c (inside the ball) to the origin, x ↦ ((1 − |c|²)(x − c) − |x − c|² c) /
/// (1 − 2c·x + |c|²), until |c| < 1e-9 or `max_iters` steps.
pub fn mobius_balance(pos: &mut [[f64; 3]], weights: &[f64], max_iters: usize) {
    let wsum: f64 = weights.iter().sum();
    if weights.len() != pos.len() || !(wsum > 0.0 && wsum.is_finite()) {
        // Nothing to balance against (callers pass the mesh's dual areas).
        return;
    }
    for _ in 0..max_iters {
        let mut c = [0.0; 3];
        for (p, &w) in pos.iter().zip(weights) {
            for d in 0..3 {
                c[d] += w * p[d] / wsum;
            }
        }
        let c2 = dot(c, c);
        if c2.sqrt() < 1e-9 {
            break;
        }
        for p in pos.iter_mut() {
            let xc = sub(*p, c);
            let den = 1.0 - 2.0 * dot(c, *p) + c2;
            let xc2 = dot(xc, xc);
            let q = [
                ((1.0 - c2) * xc[0] - xc2 * c[0]) / den,
                ((1.0 - c2) * xc[1] - xc2 * c[1]) / den,
                ((1.0 - c2) * xc[2] - xc2 * c[2]) / den,
            ];
            *p = normalize(q);
        }
    }
}

/// `m` near-uniform points on the unit sphere (Fibonacci lattice).
pub fn fibonacci_sphere(m: usize) -> Vec<[f64; 3]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..m)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / m as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let t = golden * i as f64;
            [r * t.cos(), r * t.sin(), z]
        })
        .collect()
}

/// Step 2 of the module docs: `steps` entropic-OT barycentric moves of the vertices towards
/// the uniform measure on the sphere.
///
/// # Errors
/// Invalid options; a Sinkhorn failure.
pub fn area_correct(pos: &mut [[f64; 3]], weights: &[f64], o: &GeometryImageOptions) -> Result<()> {
    if !(o.ot_epsilon > 0.0 && o.ot_epsilon.is_finite()) || o.ot_targets < 4 {
        return Err(CnnError::InvalidArgument {
            what: "geometry image OT options",
            reason: format!(
                "need ot_epsilon > 0 and ot_targets >= 4, got {} and {}",
                o.ot_epsilon, o.ot_targets
            ),
        });
    }
    let z = fibonacci_sphere(o.ot_targets);
    if weights.len() != pos.len() {
        return Err(CnnError::Shape {
            what: "vertex weights",
            got: weights.len().to_string(),
            expected: format!("{} (one per vertex)", pos.len()),
        });
    }
    // Vertices of zero dual area keep a tiny mass, so the marginal stays positive.
    let mean = weights.iter().sum::<f64>() / weights.len().max(1) as f64;
    let clamped: Vec<f64> = weights.iter().map(|&w| w.max(1e-9 * mean)).collect();
    let wsum: f64 = clamped.iter().sum();
    if !(wsum > 0.0 && wsum.is_finite()) {
        return Err(CnnError::InvalidArgument {
            what: "vertex weights",
            reason: format!("total {wsum} must be finite and > 0"),
        });
    }
    let mu0: Vec<f64> = clamped.iter().map(|w| w / wsum).collect();
    let mu = vec![1.0 / z.len() as f64; z.len()];
    let mut sopts = noniso_gw::SinkhornOptions::with_tol(1e-7);
    sopts.max_iters = 100_000;
    let mut warm: Option<(Vec<f64>, Vec<f64>)> = None;
    for _ in 0..o.area_steps {
        let log_k = Mat::from_fn(pos.len(), z.len(), |i, j| {
            let d = sub(pos[i], z[j]);
            -dot(d, d) / o.ot_epsilon
        });
        let r = noniso_gw::sinkhorn_projection(
            log_k.as_ref(),
            &mu0,
            &mu,
            warm.as_ref().map(|(a, b)| (a.as_slice(), b.as_slice())),
            &sopts,
        )?;
        if !r.info.converged {
            return Err(CnnError::InvalidArgument {
                what: "authalic correction",
                reason: format!(
                    "the OT projection did not converge in {} sweeps (ε = {}); raise ot_epsilon",
                    r.info.iterations, o.ot_epsilon
                ),
            });
        }
        for (i, p) in pos.iter_mut().enumerate() {
            let mut b = [0.0; 3];
            for (j, zj) in z.iter().enumerate() {
                let g = r.gamma[(i, j)] * mu[j];
                for d in 0..3 {
                    b[d] += g * zj[d];
                }
            }
            if norm(b) > 0.0 {
                *p = normalize(b);
            }
        }
        warm = Some((r.log_v, r.log_w));
    }
    Ok(())
}

/// Flipped faces and area distortion of a spherical map (see [`SphericalMap`]).
pub fn spherical_map_quality(mesh: &TriMesh, pos: &[[f64; 3]]) -> (usize, f64) {
    let areas = mesh.face_areas();
    let total: f64 = areas.iter().sum();
    let sph: Vec<f64> = mesh
        .faces()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|x| pos[x as usize]);
            0.5 * dot(a, cross(sub(b, a), sub(c, a)))
        })
        .collect();
    // Inverted relative to the map's overall orientation (which follows the mesh's own).
    let orient = if sph.iter().sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let flipped = sph.iter().filter(|&&s| orient * s <= 0.0).count();
    let stotal: f64 = sph.iter().map(|s| s.abs()).sum();
    let mut dist = 0.0;
    for (s, a) in sph.iter().zip(areas) {
        if *a > 0.0 {
            let r = (s.abs().max(1e-300) / stotal) / (a / total);
            dist += a / total * r.ln().abs();
        }
    }
    (flipped, dist)
}

/// Step 3 of the module docs: rotation (rows = image axes x, y, z) from the dipoles of the
/// first two non-constant Laplace–Beltrami eigenfunctions.
///
/// # Errors
/// Eigensolver failures.
pub fn intrinsic_frame(mesh: &TriMesh, pos: &[[f64; 3]]) -> Result<[[f64; 3]; 3]> {
    let (basis, _) = LaplaceBasis::compute(mesh, 3, &EigenOptions::default())?;
    let a = &basis.mass;
    let dipole = |k: usize| -> [f64; 3] {
        let phi: Vec<f64> = (0..mesh.n_vertices())
            .map(|v| basis.evecs[(v, k)])
            .collect();
        let skew: f64 = phi.iter().zip(a).map(|(p, w)| w * p * p * p).sum();
        let s = if skew < 0.0 { -1.0 } else { 1.0 };
        let mut d = [0.0; 3];
        for ((p, w), x) in phi.iter().zip(a).zip(pos) {
            for c in 0..3 {
                d[c] += s * w * p * x[c];
            }
        }
        d
    };
    let d1 = dipole(1);
    if norm(d1).is_nan() || norm(d1) <= 1e-12 {
        return Err(CnnError::InvalidArgument {
            what: "geometry image orientation",
            reason: "the first eigenfunction's dipole on the sphere vanishes".into(),
        });
    }
    let ez = normalize(d1);
    let d2 = dipole(2);
    let mut ex = sub(
        d2,
        [
            ez[0] * dot(d2, ez),
            ez[1] * dot(d2, ez),
            ez[2] * dot(d2, ez),
        ],
    );
    if norm(ex) < 1e-12 {
        // Degenerate: any axis orthogonal to ez.
        ex = if ez[0].abs() < 0.9 {
            cross(ez, [1.0, 0.0, 0.0])
        } else {
            cross(ez, [0.0, 1.0, 0.0])
        };
    }
    let ex = normalize(ex);
    let ey = cross(ez, ex);
    Ok([ex, ey, ez])
}

/// Step 4 of the module docs: the `side² × k` image (pixel `row·side + col`, row along v,
/// column along u) of per-vertex `features` (one Vec per channel) on a spherical map.
///
/// # Errors
/// Empty or mismatched inputs.
pub fn geometry_image(
    pos: &[[f64; 3]],
    weights: &[f64],
    features: &[Vec<f64>],
    side: usize,
) -> Result<Mat<f64>> {
    let n = pos.len();
    if side == 0 || n == 0 || weights.len() != n || features.iter().any(|f| f.len() != n) {
        return Err(CnnError::Shape {
            what: "geometry image inputs",
            got: format!(
                "side {side}, {n} positions, {} weights, feature lengths {:?}",
                weights.len(),
                features.iter().map(Vec::len).collect::<Vec<_>>()
            ),
            expected: "side >= 1 and one weight and feature value per position".into(),
        });
    }
    let k = features.len();
    let pix = |uv: [f64; 2]| -> usize {
        let c = (((uv[0] + 1.0) * 0.5 * side as f64) as usize).min(side - 1);
        let r = (((uv[1] + 1.0) * 0.5 * side as f64) as usize).min(side - 1);
        r * side + c
    };
    let mut sum = Mat::<f64>::zeros(side * side, k);
    let mut wsum = vec![0.0; side * side];
    for v in 0..n {
        let p = pix(octahedral_uv(pos[v]));
        wsum[p] += weights[v];
        for c in 0..k {
            sum[(p, c)] += weights[v] * features[c][v];
        }
    }
    let mut img = Mat::<f64>::zeros(side * side, k);
    for p in 0..side * side {
        if wsum[p] > 0.0 {
            for c in 0..k {
                img[(p, c)] = sum[(p, c)] / wsum[p];
            }
        } else {
            let (r, col) = (p / side, p % side);
            let q = octahedral_point([
                (col as f64 + 0.5) / side as f64 * 2.0 - 1.0,
                (r as f64 + 0.5) / side as f64 * 2.0 - 1.0,
            ]);
            let best = (0..n)
                .max_by(|&a, &b| dot(pos[a], q).total_cmp(&dot(pos[b], q)))
                .expect("n > 0");
            for c in 0..k {
                img[(p, c)] = features[c][best];
            }
        }
    }
    Ok(img)
}

/// Closes every boundary loop of a connected mesh with a fan around a new vertex at the loop's
/// centroid (oriented consistently with the loop's faces). The original vertices keep their
/// indices; the new ones are appended.
///
/// # Errors
/// A loop whose orientation cannot be read from its faces; an invalid closed mesh.
pub fn close_holes(mesh: &TriMesh) -> Result<TriMesh> {
    let mut verts = mesh.vertices().to_vec();
    let mut faces = mesh.faces().to_vec();
    // Directed edges of the existing faces.
    let mut directed = std::collections::HashSet::with_capacity(3 * faces.len());
    for t in mesh.faces() {
        for c in 0..3 {
            directed.insert((t[c], t[(c + 1) % 3]));
        }
    }
    for (li, lp) in mesh.boundary_loops().iter().enumerate() {
        if lp.len() < 3 {
            return Err(CnnError::InvalidArgument {
                what: "boundary loop",
                reason: format!("loop {li} has {} vertices", lp.len()),
            });
        }
        let forward = directed.contains(&(lp[0], lp[1]));
        if !forward && !directed.contains(&(lp[1], lp[0])) {
            return Err(CnnError::InvalidArgument {
                what: "boundary loop",
                reason: format!("loop {li}: edge ({}, {}) is in no face", lp[0], lp[1]),
            });
        }
        let mut c = [0.0; 3];
        for &v in lp {
            let p = verts[v as usize];
            for d in 0..3 {
                c[d] += p[d] / lp.len() as f64;
            }
        }
        let ci = verts.len() as u32;
        verts.push(c);
        for i in 0..lp.len() {
            let (a, b) = (lp[i], lp[(i + 1) % lp.len()]);
            // The existing face runs a → b (if `forward`), so the new one runs b → a.
            faces.push(if forward { [ci, b, a] } else { [ci, a, b] });
        }
    }
    Ok(TriMesh::new(verts, faces)?)
}

/// Steps 1–3 of the module docs: the oriented spherical parametrization of a mesh. A
/// connected genus-0 mesh with holes is first closed by [`close_holes`] (the added vertices
/// are dropped from the result).
///
/// # Errors
/// As [`tutte_sphere`], [`area_correct`] and [`intrinsic_frame`].
pub fn spherical_parametrization(mesh: &TriMesh, o: &GeometryImageOptions) -> Result<SphericalMap> {
    let closed;
    let work = if !mesh.boundary_loops().is_empty()
        && mesh.n_components() == 1
        && mesh.euler_characteristic() + mesh.boundary_loops().len() as i64 == 2
    {
        closed = close_holes(mesh)?;
        &closed
    } else {
        mesh
    };
    let mut pos = tutte_sphere(work)?;
    area_correct(&mut pos, work.vertex_dual_areas(), o)?;
    let r = intrinsic_frame(work, &pos)?;
    pos.truncate(mesh.n_vertices());
    for p in &mut pos {
        *p = [dot(r[0], *p), dot(r[1], *p), dot(r[2], *p)];
    }
    let (flipped_faces, area_distortion) = spherical_map_quality(mesh, &pos);
    Ok(SphericalMap {
        positions: pos,
        flipped_faces,
        area_distortion,
    })
}

/// The geometry image (`side² × k`) of per-vertex `features` of a genus-0 mesh, and its
/// spherical map.
///
/// # Errors
/// As [`spherical_parametrization`] and [`geometry_image`].
pub fn mesh_geometry_image(
    mesh: &TriMesh,
    features: &[Vec<f64>],
    o: &GeometryImageOptions,
) -> Result<(Mat<f64>, SphericalMap)> {
    let map = spherical_parametrization(mesh, o)?;
    let img = geometry_image(&map.positions, mesh.vertex_dual_areas(), features, o.side)?;
    Ok((img, map))
}

/// [`mesh_geometry_image`] of the mesh's own per-vertex features ([`noniso_gw::vertex_features`]:
/// GC, CF, WKS by default), the input the GI rows of the table5 reproduction use.
///
/// # Errors
/// Feature errors and those of [`mesh_geometry_image`].
pub fn mesh_feature_image(
    mesh: &TriMesh,
    features: &noniso_gw::FeatureOptions,
    o: &GeometryImageOptions,
) -> Result<(Mat<f64>, SphericalMap)> {
    let f = noniso_gw::vertex_features(mesh, features)?;
    mesh_geometry_image(mesh, &f, o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use noniso_mesh::fixtures::{ellipsoid, icosphere, torus};

    fn rot(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
        let [x, y, z] = normalize(axis);
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ]
    }

    fn apply(r: &[[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
        [dot(r[0], p), dot(r[1], p), dot(r[2], p)]
    }

    #[test]
    fn octahedral_map_round_trips_and_puts_the_upper_hemisphere_in_the_diamond() {
        for p in fibonacci_sphere(2000) {
            let uv = octahedral_uv(p);
            assert!(uv[0].abs() <= 1.0 + 1e-12 && uv[1].abs() <= 1.0 + 1e-12);
            if p[2] > 0.0 {
                assert!(uv[0].abs() + uv[1].abs() <= 1.0 + 1e-12);
            } else if p[2] < 0.0 {
                assert!(uv[0].abs() + uv[1].abs() >= 1.0 - 1e-12);
            }
            let q = octahedral_point(uv);
            assert!(norm(sub(p, q)) < 1e-12, "{p:?} -> {uv:?} -> {q:?}");
        }
    }

    #[test]
    fn the_embedding_of_a_round_sphere_is_a_rotation() {
        // A conformal automorphism of the sphere with centred area is a rotation, so the
        // embedding must preserve every angle between vertices, up to discretization; the
        // Tutte boundary forces the first rings around the removed face onto straight edges,
        // so vertices within 0.6 rad of it are left out of the maximum.
        let m = icosphere(3);
        let pos = tutte_sphere(&m).expect("sphere");
        let x = m.vertices();
        let areas = m.face_areas();
        let punct = (0..m.n_faces())
            .max_by(|&a, &b| areas[a].total_cmp(&areas[b]))
            .expect("faces");
        let pc = normalize(m.faces()[punct].iter().fold([0.0; 3], |acc, &v| {
            let p = x[v as usize];
            [acc[0] + p[0], acc[1] + p[1], acc[2] + p[2]]
        }));
        let far: Vec<usize> = (0..x.len())
            .filter(|&i| dot(x[i], pc) < 0.6f64.cos())
            .collect();
        let mut errs = Vec::new();
        for (a, &i) in far.iter().enumerate() {
            for &j in &far[a + 1..] {
                errs.push((dot(pos[i], pos[j]) - dot(x[i], x[j])).abs());
            }
        }
        errs.sort_by(f64::total_cmp);
        let (median, worst) = (errs[errs.len() / 2], errs[errs.len() - 1]);
        // Measured: median 0.012, max 0.083 (icosphere(3)); without the Möbius centring,
        // median 0.99.
        assert!(
            median < 0.015 && worst < 0.1,
            "cosine changes: median {median}, max {worst}"
        );
        let (flipped, dist) = spherical_map_quality(&m, &pos);
        assert_eq!(flipped, 0);
        assert!(dist < 0.1, "area distortion {dist}");
    }

    #[test]
    fn the_embedding_is_injective_on_a_shape_that_is_not_star_shaped() {
        // A banana: radial projection from the centroid folds it, Tutte must not.
        let e = ellipsoid(3, [3.0, 0.5, 0.5]);
        let v: Vec<[f64; 3]> = e
            .vertices()
            .iter()
            .map(|p| [p[0], p[1] + 0.5 * p[0] * p[0], p[2]])
            .collect();
        let m = TriMesh::new(v, e.faces().to_vec()).expect("banana");
        let c = m
            .vertices()
            .iter()
            .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]);
        let c = c.map(|x| x / m.n_vertices() as f64);
        let radial: Vec<[f64; 3]> = m.vertices().iter().map(|p| normalize(sub(*p, c))).collect();
        let (radial_flips, _) = spherical_map_quality(&m, &radial);
        assert!(
            radial_flips > 0,
            "the fixture must defeat radial projection"
        );
        let pos = tutte_sphere(&m).expect("banana");
        let (flipped, _) = spherical_map_quality(&m, &pos);
        assert_eq!(flipped, 0);
    }

    #[test]
    fn the_embedding_is_injective_and_centred_on_an_elongated_ellipsoid() {
        let m = ellipsoid(3, [4.0, 1.0, 0.7]);
        let pos = tutte_sphere(&m).expect("ellipsoid");
        let (flipped, _) = spherical_map_quality(&m, &pos);
        assert_eq!(
            flipped, 0,
            "Tutte + stereographic + Möbius must not invert faces"
        );
        let a = m.vertex_dual_areas();
        let w: f64 = a.iter().sum();
        let mut c = [0.0; 3];
        for (p, wi) in pos.iter().zip(a) {
            for d in 0..3 {
                c[d] += wi * p[d] / w;
            }
        }
        assert!(norm(c) < 1e-6, "area centroid {c:?}");
        for p in &pos {
            assert!((norm(*p) - 1.0).abs() < 1e-12);
        }
        // An inward-oriented copy is embedded with the same (inward) orientation.
        let rev: Vec<[u32; 3]> = m.faces().iter().map(|t| [t[0], t[2], t[1]]).collect();
        let inward = TriMesh::new(m.vertices().to_vec(), rev).expect("reversed");
        let pos = tutte_sphere(&inward).expect("reversed ellipsoid");
        let (flipped, _) = spherical_map_quality(&inward, &pos);
        assert_eq!(flipped, 0);
        let total: f64 = inward
            .faces()
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|x| pos[x as usize]);
                dot(a, cross(b, c))
            })
            .sum();
        assert!(total < 0.0, "orientation must follow the mesh's");
    }

    #[test]
    fn area_correction_brings_an_elongated_ellipsoid_close_to_authalic() {
        let m = ellipsoid(3, [4.0, 1.0, 0.7]);
        let mut pos = tutte_sphere(&m).expect("ellipsoid");
        let (_, before) = spherical_map_quality(&m, &pos);
        area_correct(
            &mut pos,
            m.vertex_dual_areas(),
            &GeometryImageOptions::default(),
        )
        .expect("ot");
        let (flipped, after) = spherical_map_quality(&m, &pos);
        assert!(
            before > 0.4,
            "the conformal map of this ellipsoid distorts area: {before}"
        );
        assert!(after < 0.35 * before, "area distortion {before} -> {after}");
        assert!(flipped < m.n_faces() / 50, "{flipped} flipped faces");
        // The vertex measure pushed to the sphere is near uniform: equal-area octants hold
        // about 1/8 of the surface area each.
        let a = m.vertex_dual_areas();
        let total: f64 = a.iter().sum();
        let mut oct = [0.0; 8];
        for (p, w) in pos.iter().zip(a) {
            let k = usize::from(p[0] > 0.0)
                | usize::from(p[1] > 0.0) << 1
                | usize::from(p[2] > 0.0) << 2;
            oct[k] += w / total;
        }
        for o in oct {
            assert!((o - 0.125).abs() < 0.03, "octant shares {oct:?}");
        }
    }

    #[test]
    fn the_frame_follows_a_rotation_of_the_sphere() {
        let m = ellipsoid(3, [3.0, 2.0, 1.0]);
        let pos = tutte_sphere(&m).expect("ellipsoid");
        let f = intrinsic_frame(&m, &pos).expect("frame");
        let r = rot([0.3, -0.5, 0.8], 1.1);
        let moved: Vec<[f64; 3]> = pos.iter().map(|p| apply(&r, *p)).collect();
        let g = intrinsic_frame(&m, &moved).expect("frame");
        // Aligned coordinates must agree: f·p = g·(R p) for every vertex.
        for (p, q) in pos.iter().zip(&moved) {
            let a = apply(&f, *p);
            let b = apply(&g, *q);
            assert!(norm(sub(a, b)) < 1e-8, "{a:?} vs {b:?}");
        }
        // And the frame is orthonormal and right-handed.
        assert!((dot(f[0], cross(f[1], f[2])) - 1.0).abs() < 1e-12);
    }

    fn pixel_preimage(r: usize, c: usize, side: usize) -> [f64; 3] {
        octahedral_point([
            (c as f64 + 0.5) / side as f64 * 2.0 - 1.0,
            (r as f64 + 0.5) / side as f64 * 2.0 - 1.0,
        ])
    }

    #[test]
    fn an_image_samples_the_feature_at_the_pixel_preimages() {
        let m = icosphere(5);
        let pos = m.vertices().to_vec();
        let f = |p: [f64; 3]| p[2] + 0.5 * p[0] - 0.3 * p[1];
        let feat: Vec<f64> = pos.iter().map(|&p| f(p)).collect();
        let side = 16;
        let img = geometry_image(&pos, m.vertex_dual_areas(), &[feat], side).expect("image");
        let mut worst: f64 = 0.0;
        for r in 0..side {
            for c in 0..side {
                let q = pixel_preimage(r, c, side);
                worst = worst.max((img[(r * side + c, 0)] - f(q)).abs());
            }
        }
        // Bin means sit at the bins' area centroids, within a fraction of a pixel of the
        // centres' preimages; a half-pixel shift or a transposed axis gives errors > 0.1.
        assert!(worst < 0.06, "largest pixel error {worst}");
    }

    #[test]
    fn empty_pixels_take_the_nearest_vertex() {
        let m = icosphere(1);
        let pos = m.vertices().to_vec();
        let feat: Vec<f64> = (0..pos.len()).map(|i| i as f64).collect();
        let side = 24;
        let img = geometry_image(
            &pos,
            m.vertex_dual_areas(),
            std::slice::from_ref(&feat),
            side,
        )
        .expect("image");
        let mut occupied = vec![false; side * side];
        for p in &pos {
            let uv = octahedral_uv(*p);
            let c = (((uv[0] + 1.0) * 0.5 * side as f64) as usize).min(side - 1);
            let r = (((uv[1] + 1.0) * 0.5 * side as f64) as usize).min(side - 1);
            occupied[r * side + c] = true;
        }
        let mut checked = 0;
        for r in 0..side {
            for c in 0..side {
                if occupied[r * side + c] {
                    continue;
                }
                let q = pixel_preimage(r, c, side);
                // The pixel holds some vertex's value (its index), and that vertex is a
                // nearest one to the preimage (ties are possible on this regular mesh).
                let v = img[(r * side + c, 0)] as usize;
                let dmin = pos
                    .iter()
                    .map(|p| norm(sub(*p, q)))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    (norm(sub(pos[v], q)) - dmin).abs() < 1e-12,
                    "pixel ({r}, {c}) took vertex {v}"
                );
                checked += 1;
            }
        }
        assert!(checked > side * side / 2, "{checked} empty pixels");
    }

    #[test]
    fn holes_are_closed_and_other_topologies_are_refused() {
        let s = icosphere(3);
        let keep: Vec<[u32; 3]> = s.faces()[1..].to_vec();
        let holed = TriMesh::new(s.vertices().to_vec(), keep).expect("holed sphere");
        assert_eq!(holed.boundary_loops().len(), 1);
        let closed = close_holes(&holed).expect("close");
        assert_eq!(closed.euler_characteristic(), 2);
        assert!(closed.boundary_loops().is_empty());
        let map = spherical_parametrization(&holed, &GeometryImageOptions::default())
            .expect("holed sphere parametrizes");
        assert_eq!(map.positions.len(), holed.n_vertices());
        let err = tutte_sphere(&torus(2.0, 0.5, 24, 12)).expect_err("torus");
        let msg = err.to_string();
        assert!(
            msg.contains("genus-0") && msg.contains("Euler characteristic 0"),
            "{msg}"
        );
    }
}
