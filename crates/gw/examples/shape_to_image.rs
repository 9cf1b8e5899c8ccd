//! §5.2.2 end to end on one mesh: even sampling, 5-NN Dijkstra distances, features (Gaussian
//! curvature, conformal factor), metric alignment layer (50 + 5 GW iterations) and the
//! backward pass; writes the 2 × 32 × 32 images as .npy and prints timings.
//!
//! `cargo run --release -p noniso-gw --example shape_to_image -- [MESH] [N] [OUT.npy]`
//! (default mesh: `$NONISO_DATA/tosca_iso_5k/vtx_5k/cat0.off`, data default `../shared/data`).

use std::time::Instant;

use faer::Mat;
use noniso_gw::{
    LayerInput, LayerOptions, MetricAlignmentLayer, SamplingOptions, sample_shape, shape_features,
    standardize_features,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = std::env::var("NONISO_DATA").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").to_string()
    });
    let mesh_path = args
        .first()
        .cloned()
        .unwrap_or(format!("{data}/tosca_iso_5k/vtx_5k/cat0.off"));
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let out = args.get(2).cloned().unwrap_or("gw_images.npy".into());
    let mesh = noniso_mesh::io::read_mesh(&mesh_path)?;
    let mesh = mesh.scaled_to_unit_area().0;
    println!(
        "{mesh_path}: {} vertices, {} faces",
        mesh.n_vertices(),
        mesh.n_faces()
    );
    let t = Instant::now();
    let shape = sample_shape(&mesh, &SamplingOptions::with_n(n))?;
    println!(
        "sampling (10n samples, k-means) + 5-NN Dijkstra: {:.2} s, {} points, geodesic diameter {:.3}",
        t.elapsed().as_secs_f64(),
        shape.points.len(),
        shape.d_scale
    );
    let t = Instant::now();
    let mut feats = vec![shape_features(&mesh, &shape)?];
    standardize_features(&mut feats);
    println!("features (GC, CF): {:.2} s", t.elapsed().as_secs_f64());
    let layer = MetricAlignmentLayer::new(LayerOptions::default());
    let x = LayerInput {
        d: shape.d.as_ref(),
        mu: &shape.mu,
        features: feats[0].as_ref(),
    };
    let t = Instant::now();
    let st = layer.initial_state(&x)?;
    println!(
        "initial map (50 GW iterations): {:.2} s",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let o = layer.forward(&x, &st)?;
    println!(
        "forward (5 warm-started iterations): {:.2} s, {} Sinkhorn sweeps",
        t.elapsed().as_secs_f64(),
        o.info.sinkhorn_iterations
    );
    let t = Instant::now();
    let g = layer.backward(
        &o,
        Mat::<f64>::from_fn(1024, 2, |i, c| (i % 7) as f64 - c as f64).as_ref(),
    )?;
    println!(
        "backward to dL/dD0: {:.2} s (max |grad| {:.3e})",
        t.elapsed().as_secs_f64(),
        g.d_d0_sym
            .col_iter()
            .flat_map(|c| c.iter().map(|v| v.abs()).collect::<Vec<_>>())
            .fold(0.0, f64::max)
    );
    let side = layer.side();
    let mut data = Vec::with_capacity(2 * side * side);
    for c in 0..2 {
        let img = o.channel(side, c);
        for r in 0..side {
            for q in 0..side {
                data.push(img[(r, q)]);
            }
        }
    }
    noniso_mesh::io::npy::write_npy(&out, &[2, side, side], &data)?;
    println!("wrote {out} (2 x {side} x {side})");
    Ok(())
}
