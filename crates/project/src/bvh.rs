//! Ball tree (a BVH of bounding spheres) in R^k for any k chosen at run time, over vertices or
//! faces of an embedded mesh; used to find candidate faces and nearest vertices without
//! scanning the whole mesh (§2.2.3, App. A.2).
//!
//! Spheres rather than boxes: a sphere costs k + 1 numbers and one distance per test whatever
//! k is. Nodes are split top-down along the direction joining two far-apart primitive centres
//! (a dimension-free "ball tree" split), at the median, so the tree adapts to the intrinsic
//! dimension of the embedded surface (two) rather than to k.

/// One node. Internal nodes have `count == 0`; their left child is the next node in the array
/// and their right child is `right`. Leaves hold `order[start .. start + count]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub radius: f64,
    pub start: u32,
    pub count: u32,
    pub right: u32,
}

/// A ball tree over primitives, each the convex hull of `m` embedded vertices (m = 1 for
/// vertices, 3 for faces).
#[derive(Debug, Clone)]
pub(crate) struct BallTree {
    pub k: usize,
    pub nodes: Vec<Node>,
    /// Node centres, `nodes.len() × k`.
    pub centers: Vec<f64>,
    /// Primitive ids in leaf order.
    pub order: Vec<u32>,
}

struct Builder<'a> {
    k: usize,
    m: usize,
    coords: &'a [f64],
    prim_vertices: &'a [u32],
    prim_centers: Vec<f64>,
    leaf_size: usize,
    order: Vec<u32>,
    nodes: Vec<Node>,
    centers: Vec<f64>,
    keys: Vec<(f64, u32)>,
}

impl BallTree {
    /// Builds the tree over the primitives `ids`, primitive `p` being the hull of vertices
    /// `prim_vertices[p*m .. p*m + m]` of the row-major `coords` (k columns).
    pub fn build(
        k: usize,
        coords: &[f64],
        prim_vertices: &[u32],
        m: usize,
        ids: Vec<u32>,
        leaf_size: usize,
    ) -> Self {
        let n_prims = prim_vertices.len() / m;
        let mut prim_centers = vec![0.0; n_prims * k];
        for &p in &ids {
            let p = p as usize;
            let c = &mut prim_centers[p * k..(p + 1) * k];
            for &v in &prim_vertices[p * m..(p + 1) * m] {
                let row = &coords[v as usize * k..(v as usize + 1) * k];
                for (ci, &x) in c.iter_mut().zip(row) {
                    *ci += x;
                }
            }
            for ci in c.iter_mut() {
                *ci /= m as f64;
            }
        }
        let n = ids.len();
        let mut b = Builder {
            k,
            m,
            coords,
            prim_vertices,
            prim_centers,
            leaf_size: leaf_size.max(1),
            order: ids,
            nodes: Vec::with_capacity(2 * n / leaf_size.max(1) + 1),
            centers: Vec::new(),
            keys: Vec::new(),
        };
        if n > 0 {
            b.build_range(0, n);
        }
        BallTree {
            k,
            nodes: b.nodes,
            centers: b.centers,
            order: b.order,
        }
    }

    /// Lower bound on the distance from `p` to anything inside node `i`, squared.
    #[inline]
    pub fn lower_bound_sq(&self, i: usize, p: &[f64]) -> f64 {
        let c = &self.centers[i * self.k..(i + 1) * self.k];
        let d = crate::point_triangle::sq_dist(p, c).sqrt() - self.nodes[i].radius;
        if d > 0.0 { d * d } else { 0.0 }
    }
}

impl Builder<'_> {
    fn center_of(&self, p: u32) -> &[f64] {
        let p = p as usize;
        &self.prim_centers[p * self.k..(p + 1) * self.k]
    }

    fn build_range(&mut self, lo: usize, hi: usize) -> u32 {
        let k = self.k;
        // Centre = mean of the primitive centres; radius = farthest primitive corner.
        let mut c = vec![0.0; k];
        for i in lo..hi {
            let pc = self.center_of(self.order[i]);
            for (cj, &x) in c.iter_mut().zip(pc) {
                *cj += x;
            }
        }
        let inv = 1.0 / (hi - lo) as f64;
        for cj in c.iter_mut() {
            *cj *= inv;
        }
        let mut r2: f64 = 0.0;
        for i in lo..hi {
            let p = self.order[i] as usize;
            for &v in &self.prim_vertices[p * self.m..(p + 1) * self.m] {
                let row = &self.coords[v as usize * k..(v as usize + 1) * k];
                r2 = r2.max(crate::point_triangle::sq_dist(row, &c));
            }
        }
        // Inflate by a few ulps so rounding never puts a corner outside its sphere.
        let radius = r2.sqrt() * (1.0 + 4.0 * f64::EPSILON);
        let idx = self.nodes.len();
        self.nodes.push(Node {
            radius,
            start: lo as u32,
            count: (hi - lo) as u32,
            right: 0,
        });
        self.centers.extend_from_slice(&c);
        if hi - lo <= self.leaf_size {
            return idx as u32;
        }
        // Split direction: from the centre, the farthest primitive p1; from p1, the farthest p2.
        let far = |b: &Self, from: &[f64]| -> usize {
            let mut best = (lo, -1.0);
            for i in lo..hi {
                let d = crate::point_triangle::sq_dist(b.center_of(b.order[i]), from);
                if d > best.1 {
                    best = (i, d);
                }
            }
            best.0
        };
        let p1 = far(self, &c);
        let c1 = self.center_of(self.order[p1]).to_vec();
        let p2 = far(self, &c1);
        let dir: Vec<f64> = self
            .center_of(self.order[p2])
            .iter()
            .zip(&c1)
            .map(|(a, b)| a - b)
            .collect();
        if dir.iter().all(|&x| x == 0.0) {
            // All centres coincide: keep them in one (oversized) leaf.
            return idx as u32;
        }
        let mut keys = std::mem::take(&mut self.keys);
        keys.clear();
        for i in lo..hi {
            let id = self.order[i];
            let key: f64 = self.center_of(id).iter().zip(&dir).map(|(a, b)| a * b).sum();
            keys.push((key, id));
        }
        let mid = (hi - lo) / 2;
        keys.select_nth_unstable_by(mid, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (i, &(_, id)) in keys.iter().enumerate() {
            self.order[lo + i] = id;
        }
        self.keys = keys;
        self.nodes[idx].count = 0;
        let left = self.build_range(lo, lo + mid);
        debug_assert_eq!(left as usize, idx + 1);
        let right = self.build_range(lo + mid, hi);
        self.nodes[idx].right = right;
        idx as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::SmallRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn spheres_contain_their_primitives_and_leaves_partition() {
        let mut rng = SmallRng::seed_from_u64(5);
        let k = 7;
        let n = 500;
        let coords: Vec<f64> = (0..n * k).map(|_| rng.random_range(-1.0..1.0)).collect();
        let prims: Vec<u32> = (0..300 * 3).map(|_| rng.random_range(0..n as u32)).collect();
        let t = BallTree::build(k, &coords, &prims, 3, (0..300).collect(), 4);
        let mut seen = vec![0; 300];
        // Walk the tree, checking containment of every corner in every ancestor sphere.
        let mut stack = vec![(0usize, Vec::<usize>::new())];
        while let Some((i, anc)) = stack.pop() {
            let nd = t.nodes[i];
            let mut path = anc.clone();
            path.push(i);
            if nd.count > 0 {
                for &p in &t.order[nd.start as usize..(nd.start + nd.count) as usize] {
                    seen[p as usize] += 1;
                    for &v in &prims[p as usize * 3..p as usize * 3 + 3] {
                        let row = &coords[v as usize * k..(v as usize + 1) * k];
                        for &a in &path {
                            assert_eq!(t.lower_bound_sq(a, row), 0.0);
                        }
                    }
                }
            } else {
                stack.push((i + 1, path.clone()));
                stack.push((nd.right as usize, path));
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }
}
