//! The bad-input corpus (`tests/bad_input/`): every file must give an error whose message
//! contains the substring listed in `EXPECTED.tsv`, and none may panic.

use std::path::Path;

#[test]
fn every_bad_file_gives_its_documented_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_input");
    let manifest = std::fs::read_to_string(dir.join("EXPECTED.tsv")).expect("manifest");
    let mut checked = 0;
    let mut failures = Vec::new();
    for line in manifest
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let (file, expected) = line.split_once('\t').expect("file<TAB>expected");
        let path = dir.join(file);
        let res = std::panic::catch_unwind(|| noniso_mesh::io::read_mesh(&path));
        match res {
            Err(_) => failures.push(format!("{file}: PANICKED")),
            Ok(Ok(m)) => failures.push(format!("{file}: loaded ({m:?}) but should fail")),
            Ok(Err(e)) => {
                let msg = e.to_string();
                if !msg.contains(expected) {
                    failures.push(format!("{file}: error {msg:?} lacks {expected:?}"));
                }
                if !msg.contains(file) {
                    failures.push(format!("{file}: error {msg:?} does not name the file"));
                }
            }
        }
        checked += 1;
    }
    assert!(checked >= 20, "corpus too small: {checked}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn repair_mode_fixes_what_is_safely_repairable() {
    use noniso_mesh::MeshOptions;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_input");
    let opts = MeshOptions::repairing();
    let (m, log) =
        noniso_mesh::io::read_mesh_with(dir.join("unreferenced_vertex.off"), &opts).unwrap();
    assert_eq!(m.n_vertices(), 4);
    assert_eq!(log.removed_vertices, vec![4]);
    let (m, log) = noniso_mesh::io::read_mesh_with(dir.join("duplicate_face.off"), &opts).unwrap();
    assert_eq!(m.n_faces(), 4);
    assert_eq!(log.removed_faces, vec![4]);
    let (m, log) = noniso_mesh::io::read_mesh_with(dir.join("bowtie_vertex.off"), &opts).unwrap();
    assert_eq!(m.n_vertices(), 6);
    assert_eq!(log.split_vertices, vec![(5, 0)]);
    assert!(m.is_manifold());
    // Non-manifold edges are not repairable.
    assert!(noniso_mesh::io::read_mesh_with(dir.join("non_manifold_edge.off"), &opts).is_err());
}
