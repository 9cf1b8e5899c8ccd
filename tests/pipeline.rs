//! End-to-end pipeline through the facade on a generated non-isometric pair with exact ground
//! truth: mesh → Laplace bases → functional map of the ground truth → DND deblurring →
//! evaluation, and the same through files (write, read back, evaluate).

use noniso::eval::{EvalInputs, EvalOptions, GroundTruth, MapPoints, evaluate};
use noniso::mesh::{fixtures, io};
use noniso::refine::dnd::{DndOptions, deblur};
use noniso::refine::fmap::{functional_map_from_precise, vertex_map_adjoint};
use noniso::spectral::{EigenOptions, LaplaceBasis};

#[test]
fn ground_truth_functional_map_is_deblurred_into_a_precise_low_distortion_map() {
    let pair = fixtures::sphere_pair(3, 16, 32);
    let (src, _) = pair.source.scaled_to_unit_area();
    let (tgt, _) = pair.target.scaled_to_unit_area();
    let b1 = LaplaceBasis::compute(&src, 60, &EigenOptions::default())
        .unwrap()
        .0;
    let b2 = LaplaceBasis::compute(&tgt, 30, &EigenOptions::default())
        .unwrap()
        .0;
    let c12 = functional_map_from_precise(&pair.ground_truth, &tgt, &b1, &b2, 60, 30).unwrap();
    let dnd = deblur(&c12, &b1, &b2, &tgt, &DndOptions::default()).unwrap();
    let nn = vertex_map_adjoint(&c12, &b1, &b2, &tgt)
        .unwrap()
        .to_precise(&tgt);
    let gt = GroundTruth::dense(&pair.ground_truth.to_vertex_map(&tgt));
    let inputs = EvalInputs {
        ground_truth: Some(&gt),
        ..Default::default()
    };
    let opts = EvalOptions::default();
    let e_dnd = evaluate(
        &src,
        &tgt,
        &MapPoints::from_precise(&dnd.map),
        &inputs,
        &opts,
    )
    .unwrap();
    let e_nn = evaluate(&src, &tgt, &MapPoints::from_precise(&nn), &inputs, &opts).unwrap();
    let e_gt = evaluate(
        &src,
        &tgt,
        &MapPoints::from_precise(&pair.ground_truth),
        &inputs,
        &opts,
    )
    .unwrap();
    let g = |r: &noniso::eval::EvalReport| r.geodesic_error.as_ref().unwrap().mean;
    // The rounded ground truth itself is ~ half an edge from the exact one; DND stays within
    // 1.5x of that floor, and a trivial map (all to one vertex) would score ~0.3.
    assert!(
        g(&e_dnd) < 1.5 * g(&e_gt) + 0.005,
        "dnd {} gt {}",
        g(&e_dnd),
        g(&e_gt)
    );
    assert!(e_dnd.conformal_distortion.median < 0.5 * e_nn.conformal_distortion.median);
    // Through files: the precise map survives a write/read round trip bit for bit.
    let dir = std::env::temp_dir().join(format!("noniso-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("map.precise");
    io::maps::write_precise_map(&p, &dnd.map, &tgt).unwrap();
    let back = io::maps::read_map(&p, &src, &tgt, false)
        .unwrap()
        .to_precise(&tgt);
    assert_eq!(back.points.len(), dnd.map.points.len());
    for (a, b) in back.points.iter().zip(&dnd.map.points) {
        assert_eq!(a.face, b.face);
        for c in 0..3 {
            assert!((a.bary[c] - b.bary[c]).abs() < 1e-15);
        }
    }
}
