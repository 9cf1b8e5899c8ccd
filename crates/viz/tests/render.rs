//! Rendering, texture transfer and export tests on scenes with known pictures.

use noniso_mesh::{PreciseMap, SurfacePoint, TriMesh, VertexMap};
use noniso_viz::*;

const WHITE: [u8; 3] = [255, 255, 255];

fn opts(w: u32, h: u32, view: View) -> RenderOptions {
    let mut o = RenderOptions::new(w, h, view);
    o.supersample = 1;
    o.margin = 0.0;
    o.smooth = false;
    o
}

fn triangle() -> TriMesh {
    TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap()
}

/// An n × m grid of the rectangle [0, sx] × [0, sy] in the plane z = 0.
fn grid(n: usize, m: usize, sx: f64, sy: f64) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..=m {
        for i in 0..=n {
            v.push([sx * i as f64 / n as f64, sy * j as f64 / m as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..m {
        for i in 0..n {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh::new(v, f).unwrap()
}

#[test]
fn big_triangle_coverage_and_colour() {
    let img = render(
        &triangle(),
        &Shading::Uniform([1.0, 0.0, 0.0]),
        &opts(100, 100, View::Front),
    )
    .unwrap();
    let covered = img.count_not(WHITE);
    // Half of the 100 x 100 picture, up to the pixels on the diagonal.
    assert!((covered as i64 - 5000).abs() <= 100, "covered {covered}");
    // Facing the camera: |n·d| = 1, so the colour is exactly red.
    assert_eq!(img.get(10, 90), [255, 0, 0]);
    assert_eq!(img.get(90, 10), WHITE);
    // Every covered pixel is red (no shading variation on a flat face seen head-on).
    assert!(img.pixels.iter().all(|p| *p == WHITE || *p == [255, 0, 0]));
}

#[test]
fn back_view_mirrors_the_picture() {
    let img = render(
        &triangle(),
        &Shading::Uniform([0.0, 1.0, 0.0]),
        &opts(100, 100, View::Back),
    )
    .unwrap();
    // Scene (0.045, 0.795) is inside and appears on the right; (0.945, 0.795) is outside.
    assert_eq!(img.get(95, 20), [0, 255, 0]);
    assert_eq!(img.get(5, 20), WHITE);
    let front = render(
        &triangle(),
        &Shading::Uniform([0.0, 1.0, 0.0]),
        &opts(100, 100, View::Front),
    )
    .unwrap();
    assert_eq!(front.get(5, 20), [0, 255, 0]);
    assert_eq!(front.get(95, 20), WHITE);
}

#[test]
fn lambert_headlight_intensity() {
    // Rotate the triangle 60 degrees about the y axis: |n·d| = cos 60° = 1/2.
    let (c, s) = (60f64.to_radians().cos(), 60f64.to_radians().sin());
    let m = triangle()
        .map_vertices(|p| [c * p[0], p[1], -s * p[0]])
        .unwrap();
    let mut o = opts(80, 80, View::Front);
    o.ambient = 0.25;
    let img = render(&m, &Shading::Uniform([1.0, 1.0, 1.0]), &o).unwrap();
    let expected = ((0.25 + 0.75 * 0.5) * 255.0f64).round() as u8;
    // The image is 0.5 wide and 1 high: it spans columns 20..60.
    assert_eq!(img.get(25, 75), [expected; 3]);
    assert_eq!(img.get(5, 75), WHITE);
}

#[test]
fn z_buffer_keeps_the_nearest_surface() {
    // Far square [0,1]^2 at z = 0 (blue) and near small square [0.25,0.75]^2 at z = 1 (red).
    let mut v = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    v.extend([
        [0.25, 0.25, 1.0],
        [0.75, 0.25, 1.0],
        [0.75, 0.75, 1.0],
        [0.25, 0.75, 1.0],
    ]);
    let far = [[0, 1, 2], [0, 2, 3]];
    let near = [[4, 5, 6], [4, 6, 7]];
    let mut cols = vec![[0.0, 0.0, 1.0]; 4];
    cols.extend(vec![[1.0, 0.0, 0.0]; 4]);
    for order in [true, false] {
        let faces: Vec<[u32; 3]> = if order {
            far.iter().chain(near.iter()).copied().collect()
        } else {
            near.iter().chain(far.iter()).copied().collect()
        };
        let m = TriMesh::new(v.clone(), faces).unwrap();
        let img = render(
            &m,
            &Shading::VertexColors(&cols),
            &opts(100, 100, View::Front),
        )
        .unwrap();
        assert_eq!(
            img.get(50, 50),
            [255, 0, 0],
            "near square must win (order {order})"
        );
        assert_eq!(img.get(5, 5), [0, 0, 255]);
        let red = img.pixels.iter().filter(|p| **p == [255, 0, 0]).count();
        assert!((red as i64 - 2500).abs() <= 101, "red {red}");
        // Seen from the back the far square is in front.
        let back = render(
            &m,
            &Shading::VertexColors(&cols),
            &opts(100, 100, View::Back),
        )
        .unwrap();
        assert_eq!(back.get(50, 50), [0, 0, 255]);
    }
}

fn cube() -> TriMesh {
    let v: Vec<[f64; 3]> = (0..8)
        .map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64])
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut f = Vec::new();
    for q in quads {
        f.push([q[0], q[1], q[2]]);
        f.push([q[0], q[2], q[3]]);
    }
    TriMesh::new(v, f).unwrap()
}

#[test]
fn cube_views() {
    let m = cube();
    let img = render(&m, &Shading::Uniform([1.0, 1.0, 1.0]), &{
        let mut o = opts(60, 60, View::Front);
        o.background = [0, 0, 0];
        o
    })
    .unwrap();
    // Front view fills the whole frame with a face seen head-on.
    assert_eq!(img.count_not([0, 0, 0]), 3600);
    assert!(img.pixels.iter().all(|p| *p == [255, 255, 255]));
    // Yaw 45°: two faces at 45°, intensity 0.25 + 0.75 cos 45°; the silhouette is √2 wide, so
    // it spans the picture width and 60 / √2 rows.
    let mut o = opts(
        60,
        60,
        View::Custom {
            yaw: 45.0,
            pitch: 0.0,
        },
    );
    o.background = [0, 0, 0];
    let img = render(&m, &Shading::Uniform([1.0, 1.0, 1.0]), &o).unwrap();
    let e = ((0.25 + 0.75 * std::f64::consts::FRAC_1_SQRT_2) * 255.0).round() as u8;
    assert_eq!(img.get(15, 30), [e; 3]);
    assert_eq!(img.get(45, 30), [e; 3]);
    let lit = img.count_not([0, 0, 0]) as f64;
    assert!((lit - 3600.0 / 2f64.sqrt()).abs() < 61.0, "{lit}");
    // In a z-up frame the front camera is on −y and sees the face y = 0 head-on, with +z up.
    let mut o = opts(40, 40, View::Front);
    o.frame = Frame::z_up();
    let cols: Vec<[f64; 3]> = m.vertices().iter().map(|p| [p[2], 0.0, 0.0]).collect();
    let img = render(&m, &Shading::VertexColors(&cols), &o).unwrap();
    assert!(
        img.get(20, 1)[0] > 240 && img.get(20, 38)[0] < 15,
        "{:?} {:?}",
        img.get(20, 1),
        img.get(20, 38)
    );
    // Side view sees the face x = 1 head-on.
    let img = render(
        &m,
        &Shading::Uniform([0.5, 0.5, 0.5]),
        &opts(40, 40, View::Side),
    )
    .unwrap();
    assert_eq!(img.get(20, 20), [128, 128, 128]);
}

#[test]
fn supersampling_antialiases_edges() {
    // A slanted triangle of half its bounding box's area.
    let tri = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.37, 1.0, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let triangle = || tri.clone();
    let mut o = opts(64, 64, View::Front);
    let hard = render(&triangle(), &Shading::Uniform([0.0, 0.0, 0.0]), &o).unwrap();
    o.supersample = 4;
    let soft = render(&triangle(), &Shading::Uniform([0.0, 0.0, 0.0]), &o).unwrap();
    let distinct = |img: &Image| {
        let mut v: Vec<[u8; 3]> = img.pixels.clone();
        v.sort();
        v.dedup();
        v.len()
    };
    assert_eq!(distinct(&hard), 2);
    assert!(distinct(&soft) > 4, "{}", distinct(&soft));
    // Covered area (in grey levels) is preserved by the box filter: about half the pixels.
    let ink: f64 = soft.pixels.iter().map(|p| 1.0 - p[0] as f64 / 255.0).sum();
    assert!((ink - 2048.0).abs() < 40.0, "ink {ink}");
}

#[test]
fn checkerboard_through_uvs() {
    let m = grid(4, 4, 1.0, 1.0);
    let uv: Vec<[f64; 2]> = m.vertices().iter().map(|p| [p[0], p[1]]).collect();
    let mut tex = Checkerboard::with_squares(2.0);
    tex.major = 0;
    tex.quadrant_tint = [1.0; 3];
    let mut o = opts(100, 100, View::Front);
    o.ambient = 1.0;
    let img = render(
        &m,
        &Shading::Texture {
            uv: &uv,
            texture: &tex,
        },
        &o,
    )
    .unwrap();
    let a = to_rgb8(tex.color_a);
    let b = to_rgb8(tex.color_b);
    assert_eq!(img.get(25, 75), a); // uv (0.25, 0.25)
    assert_eq!(img.get(75, 75), b); // uv (0.75, 0.25)
    assert_eq!(img.get(25, 25), b); // uv (0.25, 0.75)
    assert_eq!(img.get(75, 25), a);
    // The same picture through the texture's image (bilinear sampling at square centres).
    let timg = tex.to_image(64);
    let img2 = render(
        &m,
        &Shading::Texture {
            uv: &uv,
            texture: &timg,
        },
        &o,
    )
    .unwrap();
    assert_eq!(img2.get(25, 75), a);
    assert_eq!(img2.get(75, 75), b);
}

#[test]
fn planar_uv_recovers_plane_coordinates() {
    // A 2 x 1 rectangle rotated into a generic plane: UVs are an isometry of the plane
    // coordinates scaled by 1/2 (the longer side spans [0, 1]).
    let m0 = grid(6, 3, 2.0, 1.0);
    let (a, b) = (0.7f64, 0.4f64);
    let rot = |p: [f64; 3]| {
        let q = [
            a.cos() * p[0] - a.sin() * p[2],
            p[1],
            a.sin() * p[0] + a.cos() * p[2],
        ];
        [
            q[0],
            b.cos() * q[1] - b.sin() * q[2],
            b.sin() * q[1] + b.cos() * q[2],
        ]
    };
    let m = m0
        .map_vertices(|p| {
            let r = rot(p);
            [r[0] + 3.0, r[1] - 1.0, r[2] + 0.5]
        })
        .unwrap();
    let uv = planar_uv(&m);
    let v0 = m0.vertices();
    // The diagonal triangulation tilts the area-weighted principal axes slightly within the
    // plane, so the scale is fixed by the extent along them: check a similarity.
    let dist2 = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let ratio = dist2(uv[0], uv[1]) / dist2([v0[0][0], v0[0][1]], [v0[1][0], v0[1][1]]);
    assert!(ratio > 0.4 && ratio <= 0.5 + 1e-12, "{ratio}");
    for i in 0..uv.len() {
        for j in 0..uv.len() {
            let d_uv = dist2(uv[i], uv[j]);
            let d = dist2([v0[i][0], v0[i][1]], [v0[j][0], v0[j][1]]);
            assert!(
                (d_uv - ratio * d).abs() < 1e-9,
                "{i} {j}: {d_uv} vs {}",
                ratio * d
            );
        }
    }
    let umax = uv.iter().map(|q| q[0].max(q[1])).fold(0.0, f64::max);
    let umin = uv.iter().map(|q| q[0].min(q[1])).fold(1.0, f64::min);
    assert!(
        (umax - 1.0).abs() < 1e-12 && umin.abs() < 1e-12,
        "{umax} {umin}"
    );
    // A flat rectangle with a symmetric triangulation has axes along its sides: exact scale 1/2.
    let sym = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.5, 0.0],
        ],
        vec![[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
    )
    .unwrap();
    let uvs = planar_uv(&sym);
    assert!((dist2(uvs[0], uvs[1]) - 1.0).abs() < 1e-12, "{uvs:?}");
    assert!((dist2(uvs[1], uvs[2]) - 0.5).abs() < 1e-12, "{uvs:?}");
}

#[test]
fn identity_pull_back_reproduces_target_uvs() {
    let m = grid(5, 4, 1.0, 0.8);
    let uv = planar_uv(&m);
    let id = VertexMap::new((0..m.n_vertices() as u32).collect(), &m, &m).unwrap();
    assert_eq!(pull_back_uv(&id, &m, &m, &uv).unwrap(), uv);
    let precise = id.to_precise(&m);
    let back = pull_back_uv(&precise, &m, &m, &uv).unwrap();
    for (p, q) in back.iter().zip(&uv) {
        assert!((p[0] - q[0]).abs() < 1e-15 && (p[1] - q[1]).abs() < 1e-15);
    }
    // A precise map to face centroids gives the mean of the corner UVs.
    let f = m.faces()[3];
    let pm = PreciseMap {
        points: vec![SurfacePoint::new(3, [1.0 / 3.0; 3]); m.n_vertices()],
    };
    let c = pull_back_uv(&pm, &m, &m, &uv).unwrap()[0];
    let want = [0, 1].map(|d| f.iter().map(|&v| uv[v as usize][d]).sum::<f64>() / 3.0);
    assert!((c[0] - want[0]).abs() < 1e-15 && (c[1] - want[1]).abs() < 1e-15);
    // A map that does not fit is an error, not a panic.
    let bad = VertexMap {
        targets: vec![0; 3],
    };
    assert!(pull_back_uv(&bad, &m, &m, &uv).is_err());
}

#[test]
fn texture_transfer_identity_halves_match() {
    let m = grid(8, 8, 1.0, 1.0)
        .map_vertices(|p| [p[0], p[1], 0.2 * (3.0 * p[0]).sin()])
        .unwrap();
    let id = VertexMap::new((0..m.n_vertices() as u32).collect(), &m, &m).unwrap();
    let o = RenderOptions::new(64, 48, View::Front);
    let img = texture_transfer_image(&id, &m, &m, &Checkerboard::default(), &o).unwrap();
    assert_eq!((img.width, img.height), (128, 48));
    for y in 0..48 {
        for x in 0..64 {
            assert_eq!(img.get(x, y), img.get(x + 64, y));
        }
    }
    // A mirrored map (x -> 1 - x) changes the source half.
    let n = 9;
    let mirror: Vec<u32> = (0..m.n_vertices() as u32)
        .map(|v| (v / n) * n + (n - 1 - v % n))
        .collect();
    let mm = VertexMap::new(mirror, &m, &m).unwrap();
    let img2 = texture_transfer_image(&mm, &m, &m, &Checkerboard::default(), &o).unwrap();
    let diff = (0..48)
        .flat_map(|y| (0..64).map(move |x| (x, y)))
        .filter(|&(x, y)| img2.get(x, y) != img2.get(x + 64, y))
        .count();
    assert!(diff > 300, "{diff}");
    let nimg = normal_transfer_image(&id, &m, &m, &o).unwrap();
    assert_eq!(nimg.width, 128);
}

#[test]
fn normal_colours_of_a_plane() {
    let m = grid(2, 2, 1.0, 1.0);
    let id = VertexMap::new((0..m.n_vertices() as u32).collect(), &m, &m).unwrap();
    let n = pull_back_normals(&id, &m, &m).unwrap();
    for c in normal_colors(&n) {
        assert!(
            (c[0] - 0.5).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && (c[2] - 1.0).abs() < 1e-12
        );
    }
}

#[test]
fn wrong_attribute_length_is_an_error() {
    let r = render(
        &triangle(),
        &Shading::VertexColors(&[[1.0; 3]; 2]),
        &RenderOptions::default(),
    );
    assert!(matches!(
        r,
        Err(VizError::AttributeLength {
            got: 2,
            expected: 3,
            ..
        })
    ));
    let mut o = RenderOptions::default();
    o.width = 0;
    assert!(render(&triangle(), &Shading::Uniform([1.0; 3]), &o).is_err());
}

#[test]
fn colour_map_endpoints() {
    let c = scalar_colors(&[2.0, 4.0, f64::NAN, 3.0], ColorMap::Gray, None);
    assert_eq!(c[0], [0.0; 3]);
    assert_eq!(c[1], [1.0; 3]);
    assert_eq!(c[2], [0.5; 3]);
    assert!((c[3][0] - 0.5).abs() < 1e-15);
    let v = scalar_colors(&[0.0, 1.0], ColorMap::Viridis, Some((0.0, 1.0)));
    assert!(v[0][2] > v[0][1] && v[1][0] > 0.9 && v[1][1] > 0.8, "{v:?}");
}

#[test]
fn png_round_trip() {
    let dir = std::env::temp_dir().join(format!("noniso-viz-png-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let img = Checkerboard::default().to_image(32);
    let p = dir.join("c.png");
    img.write_png(&p).unwrap();
    assert_eq!(Image::read_png(&p).unwrap(), img);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn textured_obj_and_gltf_export() {
    let dir = std::env::temp_dir().join(format!("noniso-viz-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let m = grid(3, 2, 1.0, 1.0);
    let uv = planar_uv(&m);
    let tex = Checkerboard::default().to_image(16);
    let obj = dir.join("g.obj");
    let (mtl, png) = write_textured_obj(&obj, &m, &uv, &tex).unwrap();
    let text = std::fs::read_to_string(&obj).unwrap();
    let count = |pre: &str| text.lines().filter(|l| l.starts_with(pre)).count();
    assert_eq!(
        (count("v "), count("vt "), count("vn "), count("f ")),
        (12, 12, 12, 12)
    );
    assert!(text.contains("mtllib g.mtl"));
    assert!(
        std::fs::read_to_string(&mtl)
            .unwrap()
            .contains("map_Kd g_texture.png")
    );
    assert_eq!(Image::read_png(&png).unwrap(), tex);

    for ext in ["gltf", "glb"] {
        let p = dir.join(format!("g.{ext}"));
        write_gltf(&p, &m, &uv, &tex).unwrap();
        let g = gltf::Gltf::open(&p).unwrap();
        let mesh = g.meshes().next().unwrap();
        let prim = mesh.primitives().next().unwrap();
        assert_eq!(prim.indices().unwrap().count(), 36);
        assert_eq!(prim.get(&gltf::Semantic::Positions).unwrap().count(), 12);
        assert_eq!(prim.get(&gltf::Semantic::TexCoords(0)).unwrap().count(), 12);
        assert_eq!(g.images().count(), 1);
        // The workspace's own reader takes it back with the same geometry.
        let back = noniso_mesh::io::read_mesh(&p).unwrap();
        assert_eq!((back.n_vertices(), back.n_faces()), (12, 12));
        for (a, b) in back.vertices().iter().zip(m.vertices()) {
            assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-6));
        }
    }
    let back = noniso_mesh::io::read_mesh(&obj).unwrap();
    assert_eq!((back.n_vertices(), back.n_faces()), (12, 12));
    assert_eq!(export::base64_encode(b"Man"), "TWFu");
    assert_eq!(export::base64_encode(b"Ma"), "TWE=");
    assert_eq!(export::base64_encode(b"M"), "TQ==");
    std::fs::remove_dir_all(&dir).ok();
}

/// Normal transfer onto a curved target: the ellipsoid (axes 2, 1, 0.6) as a UV sphere, mapped
/// from an icosphere tessellation of the same ellipsoid by the exact map; the pulled-back
/// normals must follow the analytic normal (x/a², y/b², z/c²) of the image points, to within the
/// discretization (the mean angle falls with the resolution), and be far from any constant.
#[test]
fn normal_transfer_follows_the_analytic_normals_of_a_curved_target() {
    let axes = [2.0, 1.0, 0.6];
    let mut means = Vec::new();
    for (sub, lat, lon) in [(3, 16, 32), (3, 32, 64)] {
        let p = noniso_mesh::fixtures::ellipsoid_pair(sub, lat, lon, axes);
        let n = pull_back_normals(&p.ground_truth, &p.source, &p.target).unwrap();
        let img = p.ground_truth.images(&p.target);
        let mut sum = 0.0;
        let mut worst: f64 = 0.0;
        let mut spread = [0.0f64; 3];
        for (q, m) in img.iter().zip(&n) {
            let a = [
                q[0] / (axes[0] * axes[0]),
                q[1] / (axes[1] * axes[1]),
                q[2] / (axes[2] * axes[2]),
            ];
            let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            let c = (a[0] * m[0] + a[1] * m[1] + a[2] * m[2]) / l;
            let angle = c.clamp(-1.0, 1.0).acos();
            sum += angle;
            worst = worst.max(angle);
            for d in 0..3 {
                spread[d] = spread[d].max(m[d].abs());
            }
        }
        let mean = sum / n.len() as f64;
        assert!(mean < 0.03, "mean angle {mean} rad");
        assert!(worst < 0.3, "worst angle {worst} rad");
        // Every axis direction occurs: not a constant field.
        assert!(spread.iter().all(|&s| s > 0.95), "{spread:?}");
        means.push(mean);
    }
    // O(h²): halving h divides the mean angle by about 4 (O(h) would give 2).
    assert!(means[1] < 0.4 * means[0], "{means:?}");
}
