//! Connectivity of a triangle mesh: unique edges, edge/face/vertex adjacency, boundary loops,
//! connected components, Euler characteristic and genus. Built once from the face list.

/// Sentinel for "no face" (boundary side of an edge).
pub const NO_FACE: u32 = u32::MAX;

/// Compressed adjacency lists (CSR): the neighbours of item `i` are
/// `indices[offsets[i]..offsets[i + 1]]`.
#[derive(Debug, Clone, Default)]
pub struct Adjacency {
    /// Start of each item's list; length = items + 1.
    pub offsets: Vec<usize>,
    /// Concatenated lists.
    pub indices: Vec<u32>,
}

impl Adjacency {
    /// The list of item `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }
    /// Alias of [`Adjacency::of`] for vertex-to-face lists.
    #[inline]
    pub fn faces_of(&self, v: usize) -> &[u32] {
        self.of(v)
    }
    /// Number of items.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    /// True when there are no items.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub(crate) fn from_pairs(n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Self {
        let mut counts = vec![0usize; n + 1];
        for (a, _) in pairs.clone() {
            counts[a as usize + 1] += 1;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut indices = vec![0u32; counts[n]];
        for (a, b) in pairs {
            indices[fill[a as usize]] = b;
            fill[a as usize] += 1;
        }
        Adjacency {
            offsets: counts,
            indices,
        }
    }
}

/// Connectivity of a triangle mesh.
#[derive(Debug, Clone)]
pub struct Topology {
    /// Unique undirected edges `[a, b]` with `a < b`, sorted.
    pub edges: Vec<[u32; 2]>,
    /// For each face, the edge opposite each corner: `face_edges[f][c]` joins the two corners
    /// other than `c`.
    pub face_edges: Vec<[u32; 3]>,
    /// For each edge, up to two incident faces (`NO_FACE` where missing); edges with more than
    /// two faces keep the first two and are listed in `non_manifold_edges`.
    pub edge_faces: Vec<[u32; 2]>,
    /// Edges with more than two incident faces.
    pub non_manifold_edges: Vec<u32>,
    /// Interior edges whose two faces traverse them in the same direction.
    pub inconsistent_edges: Vec<u32>,
    /// Faces incident to each vertex.
    pub vertex_faces: Adjacency,
    /// Vertices adjacent to each vertex (sorted).
    pub vertex_neighbors: Adjacency,
    /// Boundary loops as vertex cycles (each loop listed once, in the orientation of its faces).
    pub boundary_loops: Vec<Vec<u32>>,
    /// Connected component id of each face.
    pub face_component: Vec<u32>,
    /// Number of connected components (over faces).
    pub n_components: usize,
}

impl Topology {
    /// Builds the connectivity of `faces` over `n_vertices` vertices. Indices must be in range.
    pub fn build(n_vertices: usize, faces: &[[u32; 3]]) -> Self {
        // Half-edges keyed by undirected edge.
        let mut keys: Vec<(u32, u32, u32, u8)> = Vec::with_capacity(faces.len() * 3);
        for (f, t) in faces.iter().enumerate() {
            for c in 0..3 {
                let a = t[(c + 1) % 3];
                let b = t[(c + 2) % 3];
                keys.push((a.min(b), a.max(b), f as u32, c as u8));
            }
        }
        keys.sort_unstable();
        let mut edges = Vec::with_capacity(faces.len() * 3 / 2 + 1);
        let mut edge_faces: Vec<[u32; 2]> = Vec::with_capacity(edges.capacity());
        let mut face_edges = vec![[0u32; 3]; faces.len()];
        let mut non_manifold_edges = Vec::new();
        let mut inconsistent_edges = Vec::new();
        let mut i = 0;
        while i < keys.len() {
            let (a, b, _, _) = keys[i];
            let mut j = i;
            while j < keys.len() && keys[j].0 == a && keys[j].1 == b {
                j += 1;
            }
            let e = edges.len() as u32;
            edges.push([a, b]);
            let mut ef = [NO_FACE; 2];
            for (k, key) in keys[i..j].iter().enumerate() {
                face_edges[key.2 as usize][key.3 as usize] = e;
                if k < 2 {
                    ef[k] = key.2;
                }
            }
            if j - i > 2 {
                non_manifold_edges.push(e);
            } else if j - i == 2 {
                // Consistent orientation: the two faces traverse a->b in opposite directions.
                let dir = |key: &(u32, u32, u32, u8)| {
                    let t = faces[key.2 as usize];
                    t[(key.3 as usize + 1) % 3] == a
                };
                if dir(&keys[i]) == dir(&keys[i + 1]) {
                    inconsistent_edges.push(e);
                }
            }
            edge_faces.push(ef);
            i = j;
        }

        let vertex_faces = Adjacency::from_pairs(
            n_vertices,
            faces
                .iter()
                .enumerate()
                .flat_map(|(f, t)| t.iter().map(move |&v| (v, f as u32))),
        );
        let mut vertex_neighbors = Adjacency::from_pairs(
            n_vertices,
            edges.iter().flat_map(|&[a, b]| [(a, b), (b, a)]),
        );
        for v in 0..n_vertices {
            let (s, e) = (vertex_neighbors.offsets[v], vertex_neighbors.offsets[v + 1]);
            vertex_neighbors.indices[s..e].sort_unstable();
        }

        // Boundary loops: directed boundary half-edges a->b (as traversed by their face).
        let mut next_on_boundary: std::collections::HashMap<u32, Vec<u32>> = Default::default();
        for (e, ef) in edge_faces.iter().enumerate() {
            if ef[1] == NO_FACE && !non_manifold_edges.contains(&(e as u32)) {
                let f = ef[0] as usize;
                let t = faces[f];
                let [a, b] = edges[e];
                // Find orientation in face f.
                let c = (0..3).find(|&c| face_edges[f][c] == e as u32).unwrap_or(0);
                let (x, y) = (t[(c + 1) % 3], t[(c + 2) % 3]);
                debug_assert!((x == a && y == b) || (x == b && y == a));
                next_on_boundary.entry(x).or_default().push(y);
            }
        }
        let mut boundary_loops = Vec::new();
        let mut starts: Vec<u32> = next_on_boundary.keys().copied().collect();
        starts.sort_unstable();
        for s in starts {
            while let Some(list) = next_on_boundary.get_mut(&s) {
                let Some(mut cur) = list.pop() else { break };
                let mut lp = vec![s];
                let mut guard = 0usize;
                while cur != s && guard <= n_vertices {
                    lp.push(cur);
                    match next_on_boundary.get_mut(&cur).and_then(|l| l.pop()) {
                        Some(n) => cur = n,
                        None => break,
                    }
                    guard += 1;
                }
                boundary_loops.push(lp);
            }
        }

        // Components over faces through shared edges (union-find).
        let mut parent: Vec<u32> = (0..faces.len() as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        // Faces sharing a vertex are in the same component too (vertex-connected).
        for v in 0..n_vertices {
            let fs = vertex_faces.of(v);
            for w in fs.windows(2) {
                let (ra, rb) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
                if ra != rb {
                    parent[ra as usize] = rb;
                }
            }
        }
        let mut comp_id = vec![u32::MAX; faces.len()];
        let mut face_component = vec![0u32; faces.len()];
        let mut n_components = 0usize;
        for f in 0..faces.len() {
            let r = find(&mut parent, f as u32) as usize;
            if comp_id[r] == u32::MAX {
                comp_id[r] = n_components as u32;
                n_components += 1;
            }
            face_component[f] = comp_id[r];
        }

        Topology {
            edges,
            face_edges,
            edge_faces,
            non_manifold_edges,
            inconsistent_edges,
            vertex_faces,
            vertex_neighbors,
            boundary_loops,
            face_component,
            n_components,
        }
    }

    /// Number of unique edges.
    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }

    /// Index of edge `{a, b}`, if it exists.
    pub fn edge_index(&self, a: u32, b: u32) -> Option<u32> {
        let key = [a.min(b), a.max(b)];
        self.edges.binary_search(&key).ok().map(|i| i as u32)
    }

    /// True when edge `e` has only one incident face.
    pub fn is_boundary_edge(&self, e: usize) -> bool {
        self.edge_faces[e][1] == NO_FACE
    }
}
