//! A bounding volume hierarchy over triangles: binned SAH build, stack
//! traversal with near-child-first ordering and Möller–Trumbore tests on
//! precomputed edges.

use glam::Vec3;

/// Number of SAH bins per axis.
const BINS: usize = 16;
/// Leaves hold at most this many triangles.
const MAX_LEAF: usize = 4;
/// Cost of a node traversal relative to one triangle test.
const TRAVERSAL_COST: f32 = 1.0;
/// Below this depth the build splits by SAH; deeper it splits at the median,
/// so no tree is deeper than `SAH_DEPTH + log2(triangles)` < `STACK_DEPTH`.
const SAH_DEPTH: usize = 48;
const STACK_DEPTH: usize = 96;

#[derive(Clone, Copy, Debug)]
struct Bounds {
    min: Vec3,
    max: Vec3,
}

impl Bounds {
    const EMPTY: Self = Self {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };
    fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    fn union(&mut self, o: &Bounds) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }
    fn half_area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    }
}

/// A node: a box and either two children (`count == 0`: the left child is
/// `index`, the right `index + 1`) or `count` triangles from `index`.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct Node {
    min: [f32; 3],
    index: u32,
    max: [f32; 3],
    count: u32,
}

/// A triangle prepared for intersection.
#[derive(Clone, Copy, Debug)]
struct TriangleData {
    v0: Vec3,
    e1: Vec3,
    e2: Vec3,
    id: u32,
}

/// A ray hit: distance along the ray, triangle index in scene order and the
/// barycentric coordinates of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Index of the triangle in the scene's order.
    pub triangle: u32,
    /// Barycentric weight of vertex 1.
    pub u: f32,
    /// Barycentric weight of vertex 2.
    pub v: f32,
}

/// The hierarchy.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    triangles: Vec<TriangleData>,
}

struct BuildItem {
    bounds: Bounds,
    centroid: Vec3,
    id: u32,
}

impl Bvh {
    /// Builds the hierarchy over triangles given by their three vertices.
    pub fn build(triangles: &[[Vec3; 3]]) -> Self {
        let mut items: Vec<BuildItem> = triangles
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let mut b = Bounds::EMPTY;
                for v in t {
                    b.grow(*v);
                }
                BuildItem {
                    bounds: b,
                    centroid: (b.min + b.max) * 0.5,
                    id: i as u32,
                }
            })
            .collect();
        let mut nodes = Vec::with_capacity(2 * items.len().max(1));
        nodes.push(Node {
            min: [0.0; 3],
            index: 0,
            max: [0.0; 3],
            count: 0,
        });
        if !items.is_empty() {
            let n = items.len();
            build_node(&mut nodes, 0, &mut items, 0, n, 0);
        }
        let triangles = items
            .iter()
            .map(|it| {
                let t = &triangles[it.id as usize];
                TriangleData {
                    v0: t[0],
                    e1: t[1] - t[0],
                    e2: t[2] - t[0],
                    id: it.id,
                }
            })
            .collect();
        Self { nodes, triangles }
    }

    /// Number of nodes (for statistics).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The closest hit with `t` in (t_min, t_max), if any.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_far = t_max;
        self.traverse(origin, dir, t_min, &mut t_far, |tri, t_far| {
            if let Some((t, u, v)) = tri.intersect(origin, dir, t_min, *t_far) {
                *t_far = t;
                best = Some(Hit {
                    t,
                    triangle: tri.id,
                    u,
                    v,
                });
            }
            false
        });
        best
    }

    /// Whether anything is hit with `t` in (t_min, t_max).
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> bool {
        let mut hit = false;
        let mut t_far = t_max;
        self.traverse(origin, dir, t_min, &mut t_far, |tri, t_far| {
            hit = tri.intersect(origin, dir, t_min, *t_far).is_some();
            hit
        });
        hit
    }

    /// Visits the triangles of every leaf the ray reaches, nearer children
    /// first; `visit` may shorten `t_far` and returns true to stop.
    #[inline]
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_min: f32,
        t_far: &mut f32,
        mut visit: impl FnMut(&TriangleData, &mut f32) -> bool,
    ) {
        if self.triangles.is_empty() {
            return;
        }
        let inv = dir.recip();
        let mut stack = [0u32; STACK_DEPTH];
        let mut top = 0usize;
        let mut node = &self.nodes[0];
        if slab(node, origin, inv, t_min, *t_far).is_none() {
            return;
        }
        loop {
            if node.count > 0 {
                let first = node.index as usize;
                for tri in &self.triangles[first..first + node.count as usize] {
                    if visit(tri, t_far) {
                        return;
                    }
                }
            } else {
                let l = node.index as usize;
                let (a, b) = (&self.nodes[l], &self.nodes[l + 1]);
                let ta = slab(a, origin, inv, t_min, *t_far);
                let tb = slab(b, origin, inv, t_min, *t_far);
                match (ta, tb) {
                    (Some(da), Some(db)) => {
                        let (near, far) = if da <= db { (l, l + 1) } else { (l + 1, l) };
                        stack[top] = far as u32;
                        top += 1;
                        node = &self.nodes[near];
                        continue;
                    }
                    (Some(_), None) => {
                        node = a;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = b;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node still in reach.
            loop {
                if top == 0 {
                    return;
                }
                top -= 1;
                let n = &self.nodes[stack[top] as usize];
                if slab(n, origin, inv, t_min, *t_far).is_some() {
                    node = n;
                    break;
                }
            }
        }
    }
}

/// Entry distance of the ray into the node's box, if it enters within range.
#[inline(always)]
fn slab(n: &Node, o: Vec3, inv: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
    let t0 = (Vec3::from(n.min) - o) * inv;
    let t1 = (Vec3::from(n.max) - o) * inv;
    let near = t0.min(t1).max_element().max(t_min);
    let far = t0.max(t1).min_element().min(t_max);
    (near <= far).then_some(near)
}

impl TriangleData {
    #[inline(always)]
    fn intersect(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> Option<(f32, f32, f32)> {
        let p = d.cross(self.e2);
        let det = self.e1.dot(p);
        if det.abs() < 1e-20 {
            return None;
        }
        let inv_det = 1.0 / det;
        let s = o - self.v0;
        let u = s.dot(p) * inv_det;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(self.e1);
        let v = d.dot(q) * inv_det;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = self.e2.dot(q) * inv_det;
        (t > t_min && t < t_max).then_some((t, u, v))
    }
}

/// Builds the subtree for `items[begin..end]` into `nodes[at]`.
fn build_node(
    nodes: &mut Vec<Node>,
    at: usize,
    items: &mut [BuildItem],
    begin: usize,
    end: usize,
    depth: usize,
) {
    let mut bounds = Bounds::EMPTY;
    let mut centroids = Bounds::EMPTY;
    for it in &items[begin..end] {
        bounds.union(&it.bounds);
        centroids.grow(it.centroid);
    }
    let count = end - begin;
    let leaf = |nodes: &mut Vec<Node>| {
        nodes[at] = Node {
            min: bounds.min.into(),
            index: begin as u32,
            max: bounds.max.into(),
            count: count as u32,
        };
    };
    if count <= 1 {
        leaf(nodes);
        return;
    }
    let split = if depth < SAH_DEPTH {
        sah_split(&items[begin..end], &centroids, bounds.half_area())
    } else {
        None
    };
    let mid = match split {
        Some((axis, plane)) => {
            let slice = &mut items[begin..end];
            let mut left = 0;
            for i in 0..slice.len() {
                if slice[i].centroid[axis] < plane {
                    slice.swap(i, left);
                    left += 1;
                }
            }
            begin + left
        }
        None if count <= MAX_LEAF => {
            leaf(nodes);
            return;
        }
        None => {
            // No useful SAH split (all centroids coincide) or too deep: split
            // at the median by count, which halves the depth still possible.
            let axis = (centroids.max - centroids.min).max_position();
            let half = count / 2;
            items[begin..end].select_nth_unstable_by(half, |a, b| {
                a.centroid[axis]
                    .total_cmp(&b.centroid[axis])
                    .then(a.id.cmp(&b.id))
            });
            begin + half
        }
    };
    let mid = if mid == begin || mid == end {
        begin + count / 2
    } else {
        mid
    };
    let left = nodes.len();
    let blank = nodes[at];
    nodes.push(blank);
    nodes.push(blank);
    nodes[at] = Node {
        min: bounds.min.into(),
        index: left as u32,
        max: bounds.max.into(),
        count: 0,
    };
    build_node(nodes, left, items, begin, mid, depth + 1);
    build_node(nodes, left + 1, items, mid, end, depth + 1);
}

/// The best binned SAH split (axis, plane) if it beats making a leaf.
fn sah_split(items: &[BuildItem], centroids: &Bounds, parent_area: f32) -> Option<(usize, f32)> {
    let leaf_cost = items.len() as f32;
    let mut best: Option<(f32, usize, f32)> = None;
    for axis in 0..3 {
        let lo = centroids.min[axis];
        let extent = centroids.max[axis] - lo;
        if extent <= 0.0 {
            continue;
        }
        let scale = BINS as f32 / extent;
        let mut bin_bounds = [Bounds::EMPTY; BINS];
        let mut bin_count = [0usize; BINS];
        for it in items {
            let b = (((it.centroid[axis] - lo) * scale) as usize).min(BINS - 1);
            bin_count[b] += 1;
            bin_bounds[b].union(&it.bounds);
        }
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0usize; BINS];
        let mut acc = Bounds::EMPTY;
        let mut n = 0;
        for b in (1..BINS).rev() {
            acc.union(&bin_bounds[b]);
            n += bin_count[b];
            right_area[b] = acc.half_area();
            right_count[b] = n;
        }
        let mut acc = Bounds::EMPTY;
        let mut n = 0;
        for b in 1..BINS {
            acc.union(&bin_bounds[b - 1]);
            n += bin_count[b - 1];
            if n == 0 || right_count[b] == 0 {
                continue;
            }
            let cost = TRAVERSAL_COST
                + (acc.half_area() * n as f32 + right_area[b] * right_count[b] as f32)
                    / parent_area.max(1e-30);
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, lo + b as f32 / scale));
            }
        }
    }
    match best {
        Some((cost, axis, plane)) if cost < leaf_cost || items.len() > MAX_LEAF => Some((axis, plane)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(tris: &[[Vec3; 3]], o: Vec3, d: Vec3) -> Option<(f32, u32)> {
        let mut best = None;
        for (i, t) in tris.iter().enumerate() {
            let data = TriangleData {
                v0: t[0],
                e1: t[1] - t[0],
                e2: t[2] - t[0],
                id: i as u32,
            };
            if let Some((tt, _, _)) = data.intersect(o, d, 1e-4, f32::INFINITY) {
                if best.is_none_or(|(b, _)| tt < b) {
                    best = Some((tt, i as u32));
                }
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_on_random_triangles() {
        let mut s = 12345u32;
        let mut rnd = || {
            s = crate::sampling::hash32(s);
            s as f32 / u32::MAX as f32
        };
        let tris: Vec<[Vec3; 3]> = (0..2000)
            .map(|_| {
                let c = Vec3::new(rnd(), rnd(), rnd()) * 10.0;
                let mut v = || c + Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                [v(), v(), v()]
            })
            .collect();
        let bvh = Bvh::build(&tris);
        for _ in 0..2000 {
            let o = Vec3::new(rnd(), rnd(), rnd()) * 12.0 - Vec3::ONE;
            let d = (Vec3::new(rnd(), rnd(), rnd()) - Vec3::splat(0.5)).normalize();
            let got = bvh
                .intersect(o, d, 1e-4, f32::INFINITY)
                .map(|h| (h.t, h.triangle));
            assert_eq!(got, brute(&tris, o, d));
            assert_eq!(bvh.occluded(o, d, 1e-4, f32::INFINITY), got.is_some());
        }
    }
}
