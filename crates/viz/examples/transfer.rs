//! Texture- and normal-transfer pictures of a published map between two meshes, plus textured
//! OBJ and GLB exports of both, for a visual check.
//!
//! `cargo run --release -p noniso-viz --example transfer -- SRC.off TGT.off MAP [one-based: 0|1] OUT_DIR`

use std::path::PathBuf;

use noniso_mesh::VertexMap;
use noniso_mesh::io::read_mesh;
use noniso_viz::*;

fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 5 {
        return Err("usage: transfer SRC TGT MAP ONE_BASED(0|1) OUT_DIR".into());
    }
    let src = read_mesh(&a[0])?;
    let tgt = read_mesh(&a[1])?;
    let offset: u32 = a[3].parse()?;
    let text = std::fs::read_to_string(&a[2])?;
    let targets: Vec<u32> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.trim().parse::<f64>().map(|v| v as u32 - offset))
        .collect::<std::result::Result<_, _>>()?;
    let map = VertexMap::new(targets, &src, &tgt)?;
    let out = PathBuf::from(&a[4]);
    std::fs::create_dir_all(&out)?;
    let t = std::time::Instant::now();
    let mut opts = RenderOptions::new(500, 500, View::Front);
    if std::env::var_os("Z_UP").is_some() {
        opts.frame = Frame::z_up();
    }
    let tex = Checkerboard::default();
    texture_transfer_image(&map, &src, &tgt, &tex, &opts)?.write_png(out.join("texture.png"))?;
    println!("texture transfer: {:.2} s", t.elapsed().as_secs_f64());
    normal_transfer_image(&map, &src, &tgt, &opts)?.write_png(out.join("normals.png"))?;
    let mut side = opts.clone();
    side.view = View::Custom {
        yaw: 45.0,
        pitch: 20.0,
    };
    texture_transfer_image(&map, &src, &tgt, &tex, &side)?
        .write_png(out.join("texture_side.png"))?;
    let uv2 = planar_uv(&tgt);
    let uv1 = pull_back_uv(&map, &src, &tgt, &uv2)?;
    let img = tex.to_image(1024);
    write_textured_obj(out.join("target.obj"), &tgt, &uv2, &img)?;
    write_textured_obj(out.join("source.obj"), &src, &uv1, &img)?;
    write_gltf(out.join("source.glb"), &src, &uv1, &img)?;
    write_gltf(out.join("target.gltf"), &tgt, &uv2, &img)?;
    println!(
        "wrote {} ({:.2} s)",
        out.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
