//! A bounding volume hierarchy over triangles: binned SAH build of a binary
//! tree, collapsed into 4-wide nodes whose four boxes one SIMD slab test
//! checks; stack traversal nearest box first; Möller–Trumbore tests on
//! precomputed edges.

use glam::{Vec3, Vec4};

/// Number of SAH bins per axis.
const BINS: usize = 32;
/// Leaves hold at most this many triangles.
const MAX_LEAF: usize = 4;
/// Cost of a node traversal relative to one triangle test.
const TRAVERSAL_COST: f32 = 2.0;
/// Below this depth the build splits by SAH; deeper it splits at the median,
/// so no tree is deeper than `SAH_DEPTH + log2(triangles)`.
const SAH_DEPTH: usize = 48;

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

/// Up to four triangles of one leaf in SIMD layout; unused lanes are
/// degenerate (zero edges) and never hit.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
struct Packet {
    v0: [Vec4; 3],
    e1: [Vec4; 3],
    e2: [Vec4; 3],
    id: [u32; 4],
}

impl Packet {
    fn new(tris: &[TriangleData]) -> Self {
        let mut p = Packet {
            v0: [Vec4::ZERO; 3],
            e1: [Vec4::ZERO; 3],
            e2: [Vec4::ZERO; 3],
            id: [u32::MAX; 4],
        };
        for (lane, t) in tris.iter().enumerate() {
            for k in 0..3 {
                p.v0[k][lane] = t.v0[k];
                p.e1[k][lane] = t.e1[k];
                p.e2[k][lane] = t.e2[k];
            }
            p.id[lane] = t.id;
        }
        p
    }

    /// Möller–Trumbore on four triangles at once: the nearest hit in
    /// (t_min, t_max) as (t, lane, u, v).
    #[inline(always)]
    fn intersect(
        &self,
        o: &[Vec4; 3],
        d: &[Vec4; 3],
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, usize, f32, f32)> {
        let cross = |a: &[Vec4; 3], b: &[Vec4; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let dot = |a: &[Vec4; 3], b: &[Vec4; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let p = cross(d, &self.e2);
        let det = dot(&self.e1, &p);
        let inv_det = det.recip();
        let s = [o[0] - self.v0[0], o[1] - self.v0[1], o[2] - self.v0[2]];
        let u = dot(&s, &p) * inv_det;
        let q = cross(&s, &self.e1);
        let v = dot(d, &q) * inv_det;
        let t = dot(&self.e2, &q) * inv_det;
        let ok = det.abs().cmpgt(Vec4::splat(1e-20))
            & u.cmpge(Vec4::ZERO)
            & v.cmpge(Vec4::ZERO)
            & (u + v).cmple(Vec4::ONE)
            & t.cmpgt(Vec4::splat(t_min))
            & t.cmplt(Vec4::splat(t_max));
        let mask = ok.bitmask();
        if mask == 0 {
            return None;
        }
        let t = t.to_array();
        let mut best = None::<usize>;
        for lane in 0..4 {
            if mask & (1 << lane) != 0 && best.is_none_or(|b| t[lane] < t[b]) {
                best = Some(lane);
            }
        }
        best.map(|l| (t[l], l, u[l], v[l]))
    }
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

/// A 4-wide node: the boxes of up to four children in SIMD-friendly layout.
/// A lane is an inner child, a leaf packet or empty (inverted box, never hit).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node4 {
    /// `bounds[0]` the minima, `bounds[1]` the maxima, per axis, per lane.
    bounds: [[Vec4; 3]; 2],
    /// Per lane: node index, or packet index with [`LEAF_BIT`] set.
    child: [u32; 4],
    /// Bit `i` set: lane `i` holds a child.
    lanes: u32,
}

const _: () = assert!(std::mem::size_of::<Node4>() == 128);

/// The hierarchy: built binary with SAH, then collapsed to 4-wide nodes so
/// that one SIMD slab test covers four boxes.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node4>,
    packets: Vec<Packet>,
    /// The whole scene is one leaf (few triangles): its packet.
    root_leaf: Option<u32>,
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
        let mut binary = Vec::with_capacity(2 * items.len().max(1));
        binary.push(Node {
            min: [0.0; 3],
            index: 0,
            max: [0.0; 3],
            count: 0,
        });
        if !items.is_empty() {
            let n = items.len();
            build_node(&mut binary, 0, &mut items, 0, n, 0);
        }
        let triangles: Vec<TriangleData> = items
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
        let mut nodes = Vec::with_capacity(binary.len() / 2 + 1);
        let mut packets = Vec::with_capacity(triangles.len() / 2 + 1);
        let mut root_leaf = None;
        if !items.is_empty() {
            let root = &binary[0];
            if root.count > 0 {
                root_leaf = Some(0);
                packets.push(Packet::new(
                    &triangles[root.index as usize..(root.index + root.count) as usize],
                ));
            } else {
                collapse(&binary, &triangles, 0, &mut nodes, &mut packets);
            }
        }
        Self {
            nodes,
            packets,
            root_leaf,
        }
    }

    /// Number of 4-wide nodes (for statistics).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The closest hit with `t` in (t_min, t_max), if any.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_far = t_max;
        let (o, d) = (splat3(origin), splat3(dir));
        self.traverse(origin, dir, t_min, &mut t_far, |packet, t_far| {
            if let Some((t, lane, u, v)) = packet.intersect(&o, &d, t_min, *t_far) {
                *t_far = t;
                best = Some(Hit {
                    t,
                    triangle: packet.id[lane],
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
        let (o, d) = (splat3(origin), splat3(dir));
        self.traverse(origin, dir, t_min, &mut t_far, |packet, t_far| {
            hit = packet.intersect(&o, &d, t_min, *t_far).is_some();
            hit
        });
        hit
    }

    /// Visits the triangles of every leaf the ray reaches, nearer boxes
    /// first; `visit` may shorten `t_far` and returns true to stop.
    #[inline]
    fn traverse(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_min: f32,
        t_far: &mut f32,
        mut visit: impl FnMut(&Packet, &mut f32) -> bool,
    ) {
        if let Some(p) = self.root_leaf {
            visit(&self.packets[p as usize], t_far);
            return;
        }
        if self.nodes.is_empty() {
            return;
        }
        // Zero direction components become tiny ones, so that slab
        // distances stay finite (never 0 · ∞).
        let safe = |c: f32| if c.abs() < 1e-30 { 1e-30f32.copysign(c) } else { c };
        let inv = Vec3::new(1.0 / safe(dir.x), 1.0 / safe(dir.y), 1.0 / safe(dir.z));
        let (ix, iy, iz) = (Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z));
        let (ox, oy, oz) = (
            Vec4::splat(origin.x),
            Vec4::splat(origin.y),
            Vec4::splat(origin.z),
        );
        // Which bound is the near plane on each axis (0: min, 1: max).
        let (nx, ny, nz) = (
            usize::from(inv.x < 0.0),
            usize::from(inv.y < 0.0),
            usize::from(inv.z < 0.0),
        );
        let t_lo = Vec4::splat(t_min);
        let mut stack = Stack::new();
        let mut child = 0u32;
        'traverse: loop {
            'descend: {
                if child & LEAF_BIT != 0 {
                    if visit(&self.packets[(child & !LEAF_BIT) as usize], t_far) {
                        return;
                    }
                    break 'descend;
                }
                let n = &self.nodes[child as usize];
                let near = ((n.bounds[nx][0] - ox) * ix)
                    .max((n.bounds[ny][1] - oy) * iy)
                    .max(((n.bounds[nz][2] - oz) * iz).max(t_lo));
                let far = ((n.bounds[1 - nx][0] - ox) * ix)
                    .min((n.bounds[1 - ny][1] - oy) * iy)
                    .min(((n.bounds[1 - nz][2] - oz) * iz).min(Vec4::splat(*t_far)));
                let mask = near.cmple(far).bitmask() & n.lanes;
                if mask == 0 {
                    break 'descend;
                }
                if mask.count_ones() == 1 {
                    let lane = mask.trailing_zeros() as usize;
                    child = n.child[lane];
                    continue 'traverse;
                }
                let near = near.to_array();
                if mask.count_ones() == 2 {
                    // The common case: go to the nearer, stack the farther.
                    let a = mask.trailing_zeros() as usize;
                    let b = (31 - mask.leading_zeros()) as usize;
                    let (first, second) = if near[a] <= near[b] { (a, b) } else { (b, a) };
                    stack.push(n.child[second], near[second]);
                    child = n.child[first];
                    continue 'traverse;
                }
                // Three or four boxes hit: go to the nearest, stack the
                // others farthest first.
                let mut lanes = [(0.0f32, 0usize); 4];
                let mut k = 0;
                for lane in 0..4 {
                    if mask & (1 << lane) != 0 {
                        lanes[k] = (near[lane], lane);
                        k += 1;
                    }
                }
                let lanes = &mut lanes[..k];
                for i in 1..lanes.len() {
                    let mut j = i;
                    while j > 0 && lanes[j - 1].0 < lanes[j].0 {
                        lanes.swap(j - 1, j);
                        j -= 1;
                    }
                }
                let (last, rest) = lanes.split_last().unwrap_or((&(0.0, 0), &[]));
                for &(t, lane) in rest {
                    stack.push(n.child[lane], t);
                }
                child = n.child[last.1];
                continue 'traverse;
            }
            // Pop the nearest stacked entry still in reach.
            loop {
                let Some((c, t)) = stack.pop() else {
                    return;
                };
                if t <= *t_far {
                    child = c;
                    break;
                }
            }
        }
    }
}

/// The traversal stack: a small inline array (cheap to set up per ray) that
/// spills to the heap only for unusually deep trees. An entry is a child
/// reference (as in [`Node4::child`]) with its entry distance.
struct Stack {
    inline: [(u32, f32); 32],
    len: usize,
    spill: Vec<(u32, f32)>,
}

const LEAF_BIT: u32 = 1 << 31;

impl Stack {
    #[inline(always)]
    fn new() -> Self {
        Self {
            inline: [(0, 0.0); 32],
            len: 0,
            spill: Vec::new(),
        }
    }

    #[inline(always)]
    fn push(&mut self, child: u32, t: f32) {
        let e = (child, t);
        if self.len < self.inline.len() {
            self.inline[self.len] = e;
            self.len += 1;
        } else {
            self.spill.push(e);
        }
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, f32)> {
        match self.spill.pop() {
            Some(e) => Some(e),
            None if self.len > 0 => {
                self.len -= 1;
                Some(self.inline[self.len])
            }
            None => None,
        }
    }
}

/// Appends the 4-wide node for binary inner node `at` (and its subtree) to
/// `out`; returns its index. The four lanes are found by opening, among the
/// current children, the inner one with the largest surface area.
fn collapse(
    binary: &[Node],
    triangles: &[TriangleData],
    at: usize,
    out: &mut Vec<Node4>,
    packets: &mut Vec<Packet>,
) -> u32 {
    let mut lanes: Vec<usize> = vec![binary[at].index as usize, binary[at].index as usize + 1];
    while lanes.len() < 4 {
        let open = lanes
            .iter()
            .enumerate()
            .filter(|(_, &c)| binary[c].count == 0)
            .max_by(|(_, &a), (_, &b)| half_area(&binary[a]).total_cmp(&half_area(&binary[b])))
            .map(|(i, _)| i);
        let Some(i) = open else { break };
        let c = lanes.swap_remove(i);
        lanes.push(binary[c].index as usize);
        lanes.push(binary[c].index as usize + 1);
    }
    let me = out.len();
    out.push(Node4 {
        bounds: [[Vec4::INFINITY; 3], [Vec4::NEG_INFINITY; 3]],
        child: [0; 4],
        lanes: (1 << lanes.len()) - 1,
    });
    for (lane, &c) in lanes.iter().enumerate() {
        let b = &binary[c];
        let child = if b.count > 0 {
            packets.push(Packet::new(
                &triangles[b.index as usize..(b.index + b.count) as usize],
            ));
            (packets.len() as u32 - 1) | LEAF_BIT
        } else {
            collapse(binary, triangles, c, out, packets)
        };
        let n = &mut out[me];
        for k in 0..3 {
            n.bounds[0][k][lane] = b.min[k];
            n.bounds[1][k][lane] = b.max[k];
        }
        n.child[lane] = child;
    }
    me as u32
}

fn half_area(n: &Node) -> f32 {
    let e = Vec3::from(n.max) - Vec3::from(n.min);
    e.x * e.y + e.y * e.z + e.z * e.x
}

fn splat3(v: Vec3) -> [Vec4; 3] {
    [Vec4::splat(v.x), Vec4::splat(v.y), Vec4::splat(v.z)]
}

#[cfg(test)]
impl TriangleData {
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
