//! `cargo xtask check pyfm`: our functional-map direction against pyFM's, with pyFM itself.
//! pyFM's `p2p_to_FM(p2p_21, evects1, evects2, A2)` returns FM_12 (k2 × k1), which maps
//! functions on mesh 1 to mesh 2 and comes from a map from mesh 2 to mesh 1. In the thesis's
//! convention (ours) that is C21 = Ψ2ᵀ A2 P21 Ψ1: the check computes both from the same map on a
//! FAUST pair and requires them to agree to 1e-10, and pyFM's recovery of p2p_21 from FM_12 to
//! agree with our nearest-vertex recovery from C21.

use noniso_mesh::VertexMap;
use noniso_mesh::io::npy;
use noniso_spectral::fmap::FunctionalMap;

use crate::pyenv::{run_script, workspace_root};

pub fn run(_args: &[&str]) -> Result<(), String> {
    let root = crate::data::data_root();
    let pair = noniso_eval::Pair::load(
        &root,
        noniso_eval::Dataset::Faust5k,
        "tr_reg_000",
        "tr_reg_001",
    )
    .map_err(|e| e.to_string())?;
    let (m1, _) = pair.source.scaled_to_unit_area();
    let (m2, _) = pair.target.scaled_to_unit_area();
    let (k1, k2) = (30, 20);
    let opts = noniso_spectral::EigenOptions::default();
    let b1 = noniso_spectral::LaplaceBasis::compute(&m1, k1, &opts)
        .map_err(|e| e.to_string())?
        .0;
    let b2 = noniso_spectral::LaplaceBasis::compute(&m2, k2, &opts)
        .map_err(|e| e.to_string())?
        .0;
    // A map from mesh 2 to mesh 1: the reverse ground truth, densified.
    let gt21 = noniso_eval::GroundTruth::sparse(
        pair.ground_truth.target.clone(),
        pair.ground_truth.source.clone(),
    )
    .map_err(|e| e.to_string())?;
    let p2p_21: VertexMap = crate::repro_dnd::dense_gt(&m2, &gt21);
    let c21 =
        FunctionalMap::from_vertex_map(&b2, &b1, &p2p_21.targets).map_err(|e| e.to_string())?;
    let dir = workspace_root().join("target").join("check-pyfm");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let rows = |m: &faer::Mat<f64>| -> Vec<f64> {
        (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
            .collect()
    };
    let w = |n: &str, shape: &[usize], d: &[f64]| {
        npy::write_npy(dir.join(n), shape, d).map_err(|e| e.to_string())
    };
    w("evects1.npy", &[m1.n_vertices(), k1], &rows(&b1.evecs))?;
    w("evects2.npy", &[m2.n_vertices(), k2], &rows(&b2.evecs))?;
    w("A2.npy", &[m2.n_vertices()], &b2.mass)?;
    let p: Vec<f64> = p2p_21.targets.iter().map(|&t| t as f64).collect();
    w("p2p_21.npy", &[p.len()], &p)?;
    run_script("check_pyfm.py", &[dir.display().to_string()])?;
    let fm = npy::read_npy(dir.join("FM_12.npy")).map_err(|e| e.to_string())?;
    if fm.shape != [k2, k1] {
        return Err(format!(
            "pyFM's FM_12 has shape {:?}, expected [{k2}, {k1}]",
            fm.shape
        ));
    }
    let mut max_diff: f64 = 0.0;
    for i in 0..k2 {
        for j in 0..k1 {
            max_diff = max_diff.max((fm.data[i * k1 + j] - c21.c12[(i, j)]).abs());
        }
    }
    println!("pyFM FM_12 (k2 × k1 = {k2} × {k1}) vs our C21: max |difference| = {max_diff:.3e}");
    if max_diff > 1e-10 {
        return Err(format!("pyFM's FM_12 differs from our C21 by {max_diff:e}"));
    }
    // pyFM's default recovery is the eq. (2.6) form (OBCS12), `use_adj=True` is eq. (2.4).
    for (file, ours, what) in [
        (
            "p2p_21_back.npy",
            c21.to_vertex_map_obcs(&b2, &b1),
            "default (eq. 2.6) vs our to_vertex_map_obcs",
        ),
        (
            "p2p_21_adj.npy",
            c21.to_vertex_map(&b2, &b1),
            "use_adj=True (eq. 2.4) vs our to_vertex_map",
        ),
    ] {
        let theirs = npy::read_npy(dir.join(file)).map_err(|e| e.to_string())?;
        let same = ours
            .iter()
            .zip(&theirs.data)
            .filter(|(a, b)| **a as f64 == **b)
            .count();
        println!(
            "p2p_21 recovery, pyFM {what}: agree on {same}/{} vertices",
            ours.len()
        );
        if same < ours.len() * 99 / 100 {
            return Err(format!(
                "{what}: recoveries differ on {} vertices",
                ours.len() - same
            ));
        }
    }
    Ok(())
}
