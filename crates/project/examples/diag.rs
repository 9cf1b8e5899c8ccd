use noniso_project::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let k: usize = args[1].parse().unwrap();
    let model = args[2].as_str();
    let t = noniso_mesh::io::read_mesh("/work/shared/data/faust_5k/vtx_5k/tr_reg_000.off").unwrap();
    let qm =
        noniso_mesh::io::read_mesh("/work/shared/data/faust_5k/vtx_5k/tr_reg_001.off").unwrap();
    let mut s = 12345u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / (1u64 << 53) as f64
    };
    let diag = 2.0;
    let emb: Vec<([f64; 3], f64)> = (0..k)
        .map(|j| {
            let mut w = [rnd() - 0.5, rnd() - 0.5, rnd() - 0.5];
            let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
            let f = (4.0 * std::f64::consts::PI * (j + 1) as f64 / t.total_area()).sqrt();
            let _ = diag;
            for x in &mut w {
                *x *= f / n;
            }
            (w, std::f64::consts::TAU * rnd())
        })
        .collect();
    let e = |p: &[f64; 3], out: &mut Vec<f64>| {
        for (w, th) in &emb {
            out.push((w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + th).cos());
        }
    };
    let mut coords = Vec::new();
    for v in t.vertices() {
        e(v, &mut coords);
    }
    let mut q = Vec::new();
    let sigma: f64 = args.get(3).map_or(0.0, |x| x.parse().unwrap());
    if model == "pose" {
        for v in qm.vertices() {
            e(v, &mut q);
        }
    } else {
        let nf = t.n_faces();
        for _ in 0..5000 {
            let f = t.faces()[((rnd() * nf as f64) as usize).min(nf - 1)];
            let (mut a, mut b) = (rnd(), rnd());
            if a + b > 1.0 {
                a = 1.0 - a;
                b = 1.0 - b;
            }
            let vs = t.vertices();
            let p: [f64; 3] = std::array::from_fn(|d| {
                vs[f[0] as usize][d] * (1.0 - a - b)
                    + vs[f[1] as usize][d] * a
                    + vs[f[2] as usize][d] * b
            });
            let s0 = q.len();
            e(&p, &mut q);
            for x in &mut q[s0..] {
                let g =
                    (-2.0 * rnd().max(1e-300).ln()).sqrt() * (std::f64::consts::TAU * rnd()).cos();
                *x += sigma * g / (k as f64).sqrt();
            }
        }
    }
    let mesh = EmbeddedMesh::new(t.faces(), coords, k).unwrap();
    let mut variants = vec![
        (FaceMethod::Tree, 4, false),
        (FaceMethod::Tree, 4, true),
        (FaceMethod::Dense, 4, false),
        (FaceMethod::Auto, 4, false),
    ];
    if args.len() > 4 {
        variants = vec![(
            if args[4] == "dense" {
                FaceMethod::Dense
            } else {
                FaceMethod::Tree
            },
            4,
            false,
        )];
    }
    for (fm, leaf, dm) in variants {
        let mut o = ProjectOptions::default();
        o.faces = fm;
        o.face_leaf_size = leaf;
        o.use_delta_min = dm;
        let p = Projector::new(&mesh, &o);
        let mut best = None;
        for _ in 0..3 {
            let r = p.project(&q).unwrap();
            if best.as_ref().map_or(true, |b: &Projection| {
                r.stats.time_total_s < b.stats.time_total_s
            }) {
                best = Some(r);
            }
        }
        let r = best.unwrap();
        let nv = p.nearest_vertices_with_stats(&q).unwrap();
        let md = r.sq_dist.iter().map(|x| x.sqrt()).sum::<f64>() / 5000.0;
        println!(
            "{fm:?}->{:?} leaf {leaf} dm {dm}: build {:.3} total {:.3} nearest {:.3} | ex {:.1} max {} refined {:.1} nodes {:.1} | NV {:.3} {:?} | mean dist {md:.3}",
            r.stats.face_method,
            p.build_time_s(),
            r.stats.time_total_s,
            r.stats.time_nearest_s,
            r.stats.faces_examined_mean,
            r.stats.faces_examined_max,
            r.stats.faces_refined_mean,
            r.stats.nodes_visited_mean,
            nv.time_s,
            nv.method
        );
    }
}
