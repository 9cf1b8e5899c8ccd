//! The pipeline on fixture pairs with exact ground truth: landmarks → ZoomOut → DND reaches the
//! error floor of the exact map rounded to vertices; the automatic (descriptor-only) start finds
//! the right map on a pair without symmetries; the reverse run and the reports are consistent.

use noniso_match::{MatchOptions, Stage, prepare, run};
use noniso_mesh::fixtures::{self, FixturePair};
use noniso_mesh::{PointwiseMap, PreciseMap, TriMesh};
use noniso_refine::Init;

/// Mean distance in R³ between the images of `map` and of the exact ground truth, ÷ √area.
fn mean_err(map: &PointwiseMap, pair: &FixturePair) -> f64 {
    let t = &pair.target;
    let a = map.to_precise(t).images(t);
    let b = pair.ground_truth.images(t);
    let s: f64 = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    s / a.len() as f64 / t.total_area().sqrt()
}

fn landmarks(pair: &FixturePair, n: usize) -> Vec<(u32, u32)> {
    let src = &pair.source;
    noniso_mesh::sampling::farthest_point_sampling(
        src,
        n,
        0,
        noniso_mesh::sampling::SamplingMetric::Geodesic,
    )
    .into_iter()
    .map(|v| {
        (
            v,
            pair.ground_truth.points[v as usize].nearest_corner_vertex(&pair.target),
        )
    })
    .collect()
}

fn opts() -> MatchOptions {
    let mut o = MatchOptions::default();
    o.k = 40;
    o.dnd = o.dnd.with_k(40, 30);
    o
}

/// The error of the exact map rounded to the nearest target vertex: what any vertex map
/// reaches at best, and what a precise map must beat.
fn rounding_floor(pair: &FixturePair) -> f64 {
    let v = PointwiseMap::Vertex(pair.ground_truth.to_vertex_map(&pair.target));
    mean_err(&v, pair)
}

/// On an isometric pair with different tessellations (the ellipsoid twice), landmarks →
/// ZoomOut reaches the floor of the exact map rounded to vertices and DND goes below it (a
/// precise map); on the non-isometric pairs ZoomOut's fixed point stays above it and DND does
/// not raise the error (printed, not asserted beyond that).
#[test]
fn landmarks_then_zoomout_and_dnd_reach_the_rounding_floor() {
    let o = opts();
    let chain = Stage::parse_chain("zoomout,dnd").unwrap();
    for (pair, isometric) in [
        (fixtures::ellipsoid_pair(3, 20, 40, [1.4, 1.0, 0.7]), true),
        (fixtures::sphere_pair(3, 20, 40), false),
        (fixtures::disk_pair(12, 16), false),
    ] {
        let init = Init::Landmarks(landmarks(&pair, 16));
        let (p, _) = prepare(&pair.source, &pair.target, &init, &o).unwrap();
        let r = run(&p, &init, &chain, &o, &mut |_| {}).unwrap();
        let floor = rounding_floor(&pair);
        let (e_zo, e_dnd) = (mean_err(&r.stage_maps[0], &pair), mean_err(&r.map12, &pair));
        let constant = PointwiseMap::Vertex(noniso_mesh::VertexMap {
            targets: vec![0; pair.source.n_vertices()],
        });
        eprintln!(
            "{}: rounding floor {floor:.4}, zoomout {e_zo:.4}, zoomout+dnd {e_dnd:.4}, constant map {:.4}",
            pair.name,
            mean_err(&constant, &pair)
        );
        assert!(matches!(r.map12, PointwiseMap::Precise(_)));
        assert!(e_dnd <= e_zo * 1.001, "{}: DND raised the error", pair.name);
        if isometric {
            assert!(e_zo < 1.2 * floor, "zoomout {e_zo} vs floor {floor}");
            assert!(e_dnd < 0.5 * floor, "zoomout+dnd {e_dnd} vs floor {floor}");
        }
        assert_eq!(r.report.stages.len(), 2);
        assert_eq!(r.report.stages[0].k1, 40);
        assert_eq!(r.report.stages[0].recoveries, 21);
    }
}

#[test]
fn the_automatic_start_finds_the_right_map_on_an_asymmetric_pair() {
    let pair = fixtures::asymmetric_pair(3, 20, 40);
    let o = opts();
    let (p, _) = prepare(&pair.source, &pair.target, &Init::Automatic, &o).unwrap();
    let chain = Stage::parse_chain("zoomout,dnd").unwrap();
    let r = run(&p, &Init::Automatic, &chain, &o, &mut |_| {}).unwrap();
    let floor = rounding_floor(&pair);
    let e = mean_err(&r.map12, &pair);
    // Without the orientation and commutativity terms the same start falls into a wrong map.
    let mut plain = o.clone();
    plain.auto.estimate.orient_mu = 0.0;
    plain.auto.estimate.descr_comm_mu = 0.0;
    let rp = run(&p, &Init::Automatic, &chain, &plain, &mut |_| {}).unwrap();
    let ep = mean_err(&rp.map12, &pair);
    eprintln!(
        "asymmetric pair: floor {floor:.4}, automatic {e:.4}, without the operator terms {ep:.4}"
    );
    assert!(e < 1.5 * floor, "automatic {e} vs floor {floor}");
    assert!(
        ep > 3.0 * e,
        "the operator terms should matter here ({ep} vs {e})"
    );
    assert_eq!(r.report.init.kind, "automatic");
    assert_eq!(r.report.init.k, Some(20));
}

#[test]
fn the_reverse_chain_maps_back_and_the_report_serializes() {
    let pair = fixtures::sphere_pair(3, 16, 32);
    let mut o = opts();
    o.reverse = true;
    let init = Init::Landmarks(landmarks(&pair, 12));
    let (p, _) = prepare(&pair.source, &pair.target, &init, &o).unwrap();
    let r = run(
        &p,
        &init,
        &Stage::parse_chain("zoomout,dnd").unwrap(),
        &o,
        &mut |_| {},
    )
    .unwrap();
    let m21 = r.map21.as_ref().expect("reverse map");
    assert_eq!(m21.len(), pair.target.n_vertices());
    // Round trip M1 → M2 → M1: most vertices come back close to where they started.
    let p12: PreciseMap = r.map12.to_precise(&pair.target);
    let p21: PreciseMap = m21.to_precise(&pair.source);
    let back = round_trip(&p12, &p21, &pair.source, &pair.target);
    eprintln!("round trip mean distance ÷ √area: {back:.4}");
    assert!(back < 0.05, "round trip {back}");
    let json = serde_json::to_value(&r.report).unwrap();
    assert_eq!(json["methods"], "zoomout,dnd");
    assert!(json["timings"]["total_s"].as_f64().unwrap() > 0.0);
    assert!(json["reverse"].is_array());
    assert_eq!(json["stages"][1]["output"], "precise");
}

/// Mean |x − P21(P12(x))| ÷ √area over the source vertices, with P21 applied to the image
/// point by barycentric interpolation of the images of the target face's corners.
fn round_trip(p12: &PreciseMap, p21: &PreciseMap, src: &TriMesh, tgt: &TriMesh) -> f64 {
    let img21 = p21.images(src);
    let s: f64 = p12
        .points
        .iter()
        .zip(src.vertices())
        .map(|(sp, x)| {
            let f = tgt.faces()[sp.face as usize];
            let mut y = [0.0; 3];
            for c in 0..3 {
                for d in 0..3 {
                    y[d] += sp.bary[c] * img21[f[c] as usize][d];
                }
            }
            ((y[0] - x[0]).powi(2) + (y[1] - x[1]).powi(2) + (y[2] - x[2]).powi(2)).sqrt()
        })
        .sum();
    s / src.n_vertices() as f64 / src.total_area().sqrt()
}

/// `zoomout,rhm`: RHM runs jointly on both chains' ZoomOut maps and leaves precise maps in
/// both directions that invert each other several times better than ZoomOut's pair, without
/// raising the error; the report records the alternation once.
#[test]
fn rhm_as_a_stage_makes_the_two_directions_reversible() {
    let pair = fixtures::sphere_pair(3, 14, 28);
    let mut o = opts();
    o.reverse = true;
    o.rhm = o.rhm.with_iterations(120);
    o.rhm.embedding.samples = 150;
    let init = Init::Landmarks(landmarks(&pair, 12));
    let (p, _) = prepare(&pair.source, &pair.target, &init, &o).unwrap();
    let chain = Stage::parse_chain("zoomout,rhm").unwrap();
    let r = run(&p, &init, &chain, &o, &mut |_| {}).unwrap();
    let (zo12, zo21) = (&r.stage_maps[0], r.map21.as_ref().unwrap());
    assert!(matches!(r.map12, PointwiseMap::Precise(_)));
    assert!(matches!(zo21, PointwiseMap::Precise(_)));
    // ZoomOut alone both ways, for comparison.
    let z = run(&p, &init, &[Stage::ZoomOut], &o, &mut |_| {}).unwrap();
    let rt = |a: &PointwiseMap, b: &PointwiseMap| {
        round_trip(
            &a.to_precise(&pair.target),
            &b.to_precise(&pair.source),
            &pair.source,
            &pair.target,
        )
    };
    let (rt_zo, rt_rhm) = (rt(&z.map12, z.map21.as_ref().unwrap()), rt(&r.map12, zo21));
    let (e_zo, e_rhm) = (mean_err(zo12, &pair), mean_err(&r.map12, &pair));
    eprintln!(
        "zoomout: error {e_zo:.4}, round trip {rt_zo:.4}; zoomout,rhm: error {e_rhm:.4}, round trip {rt_rhm:.4}"
    );
    assert!(
        rt_rhm < 0.5 * rt_zo,
        "round trip {rt_rhm} vs ZoomOut {rt_zo}"
    );
    assert!(e_rhm < 1.5 * e_zo + 0.01, "error {e_rhm} vs ZoomOut {e_zo}");
    let json = serde_json::to_value(&r.report).unwrap();
    assert_eq!(json["methods"], "zoomout,rhm");
    let st = &json["stages"][1];
    assert_eq!(st["method"], "rhm");
    assert!(st["rhm"]["iterations"].as_u64().unwrap() > 10);
    assert_eq!(json["reverse"][0]["kind"], "rhm");
    let rev = &json["reverse"][1][0];
    assert_eq!(rev["method"], "rhm");
    assert_eq!(rev["seconds"], 0.0);
}

/// Median conformal distortion (over all faces) of a map on the pair.
fn conformal_median(map: &PointwiseMap, pair: &FixturePair) -> f64 {
    let mp = noniso_eval::MapPoints::from_precise(&map.to_precise(&pair.target));
    noniso_eval::conformal_distortion(
        &pair.source,
        &pair.target,
        &mp,
        &noniso_eval::DistortionOptions::default(),
    )
    .unwrap()
    .median
}

/// `zoomout,elastic`: the elastic stage runs jointly from ZoomOut's map and its
/// nearest-neighbour inverse, leaves precise maps in both directions, lowers the conformal
/// distortion of ZoomOut's vertex map several times without raising the error, and records the
/// alternation once.
#[test]
fn elastic_as_a_stage_smooths_the_map_in_both_directions() {
    let pair = fixtures::sphere_pair(3, 14, 28);
    let mut o = opts();
    o.elastic = o.elastic.clone().with_iterations(40).with_beta(
        noniso_refine::elastic::BetaSchedule::Linear {
            start: 1e3,
            end: 2e5,
            ramp: 30,
        },
    );
    let init = Init::Landmarks(landmarks(&pair, 12));
    let (p, _) = prepare(&pair.source, &pair.target, &init, &o).unwrap();
    let chain = Stage::parse_chain("zoomout,elastic").unwrap();
    let r = run(&p, &init, &chain, &o, &mut |_| {}).unwrap();
    let zo = &r.stage_maps[0];
    assert!(matches!(r.map12, PointwiseMap::Precise(_)));
    assert!(matches!(r.map21, Some(PointwiseMap::Precise(_))));
    let (c_zo, c_el) = (
        conformal_median(zo, &pair),
        conformal_median(&r.map12, &pair),
    );
    let (e_zo, e_el) = (mean_err(zo, &pair), mean_err(&r.map12, &pair));
    eprintln!(
        "zoomout: error {e_zo:.4}, conformal {c_zo:.4}; elastic: error {e_el:.4}, conformal {c_el:.4}"
    );
    assert!(c_el < 0.5 * c_zo, "conformal {c_el} vs ZoomOut {c_zo}");
    assert!(e_el < 1.2 * e_zo + 0.005, "error {e_el} vs ZoomOut {e_zo}");
    let json = serde_json::to_value(&r.report).unwrap();
    assert_eq!(json["methods"], "zoomout,elastic");
    let st = &json["stages"][1];
    assert_eq!(st["method"], "elastic");
    assert_eq!(st["elastic"]["model"], "bijective");
    assert!(st["elastic"]["evaluations"].as_u64().unwrap() > 40);
    assert_eq!(json["reverse"][0]["kind"], "elastic");
    // Elastic needs a pointwise start: as the first stage of an automatic chain it is refused.
    let e = run(&p, &Init::Automatic, &[Stage::Elastic], &o, &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("pointwise"), "{e}");
}
