//! The query hierarchy of one pass: queries partitioned by midpoint planes,
//! [`super::FANOUT_LEVELS`] binary levels collapsed into each node, built
//! once per pass before any block runs.

use super::{FANOUT_LEVELS, MAX_CHILDREN};
use crate::geometry::Aabb;
use crate::photons::Reach;
use crate::{Query, SearchParams};
use glam::Vec4;

/// Cost of moving one photon record one level down, in pair tests (the
/// unit of a leaf's brute force), for [`split_pays`].
///
/// 0.35 makes the tree about as fine as the photons of a pass can use: 1.7–2.4
/// pairs tested per pair in range on the built-in scenes' passes, where 4
/// (a tree that stops as soon as a split could not pay for four tests per
/// record moved) left 3.4–72; the finer tree's extra node visits are what
/// the larger blocks ([`super::BLOCK`]) pay for.
pub(super) const MOVE_COST: f32 = 0.35;

/// Deepest node (a guard: midpoint splits halve a box, so only degenerate
/// floating-point inputs come near it).
const MAX_DEPTH: u32 = 96;

/// Nodes of at least this many queries build their children's subtrees in
/// parallel (the tree is built once per pass, before any block can start).
const PARALLEL_BUILD_QUERIES: usize = 4096;

/// One node of the query hierarchy.
#[derive(Clone, Debug)]
pub(super) struct Node {
    /// Its query box grown by the largest radius of its queries: the
    /// photons it keeps.
    pub(super) reach: Reach,
    /// Its children, `nodes[children]` (empty for a leaf).
    pub(super) children: std::ops::Range<u32>,
    /// Its queries, `order[queries]`.
    pub(super) queries: std::ops::Range<u32>,
    /// Levels below the root (in collapsed levels).
    pub(super) depth: u32,
}

impl Node {
    pub(super) fn is_leaf(&self) -> bool {
        self.children.is_empty()
    }

    pub(super) fn query_count(&self) -> usize {
        (self.queries.end - self.queries.start) as usize
    }
}

/// The query hierarchy of one pass.
pub(super) struct Tree {
    pub(super) nodes: Vec<Node>,
    /// Query indices, each node's a contiguous range.
    pub(super) order: Vec<u32>,
    /// The queries in that order: a leaf reads its queries once per block,
    /// from consecutive memory instead of a cache miss each.
    pub(super) queries: Vec<Query>,
}

/// Whether splitting a node of `n` queries whose query box has longest
/// extent `e` can pay for itself with photons spread evenly over its reach
/// (radius `r`): each child keeps the fraction `f = (e/2 + 2r) / (e + 2r)`
/// of them, so the split trades `n·(1 − f)` fewer pair tests per photon for
/// `2f` record moves.
pub(super) fn split_pays(n: usize, e: f32, r: f32) -> bool {
    let f = (0.5 * e + 2.0 * r) / (e + 2.0 * r);
    n as f32 * (1.0 - f) > 2.0 * f * MOVE_COST
}

/// A query as the tree build moves it: its position and radius beside its
/// index, so that partitioning and bounding a node's queries stream through
/// memory instead of gathering each position by index.
#[derive(Clone, Copy, Debug)]
struct Item {
    p: [f32; 3],
    r: f32,
    q: u32,
}

/// The box of a set of queries and the largest radius among them: what
/// its reach is grown from.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bounds {
    aabb: Aabb,
    r: f32,
}

impl Bounds {
    const EMPTY: Bounds = Bounds {
        aabb: Aabb::EMPTY,
        r: f32::NEG_INFINITY,
    };
}

/// The bounds of `items`.
fn bounds_of(items: &[Item]) -> Bounds {
    Bounds {
        aabb: Aabb::of_points(items.iter().map(|i| i.p)),
        r: items.iter().fold(f32::NEG_INFINITY, |m, i| m.max(i.r)),
    }
}

/// Reorders `items` so that those with coordinate `< plane` on `axis` come
/// first and returns how many they are, with the boxes of the two sides;
/// never 0 or `len` for two or more items (a plane that leaves a side
/// empty falls back to the median, as [`crate::geometry::partition`]: the
/// same two sets as there, in another order, which no result depends on).
/// Branch-free, through `tmp` (as long as `items`): every item is written
/// at the running end of both sides (the low side from the front, the high
/// from the back) and only its own side's end advances; each side's box is
/// taken as the items are copied back, one side after the other (session
/// 15: growing both boxes by the item or by nothing, with four selects per
/// item, made the build 28% of spot-room pass 1024 ×1's time with the fine
/// tree; the copy with the boxes took the search 0.93–0.995×). With the
/// positions carried along and no allocation per node (the pieces below
/// are arrays), the tree build took 3.8–4.8 ms against 4.4–5.5 ms on
/// cornell-box and spot-room ×1 (2 threads, session 13; most of it had
/// been branches mispredicted on the side, gathers of positions by index
/// and a heap allocation per level).
fn partition(items: &mut [Item], tmp: &mut [Item], axis: usize, plane: f32) -> (usize, Bounds, Bounds) {
    let n = items.len();
    let (mut wl, mut wh) = (0usize, n);
    for it in items.iter() {
        let left = it.p[axis] < plane;
        tmp[wl] = *it;
        tmp[wh - 1] = *it;
        wl += usize::from(left);
        wh -= usize::from(!left);
    }
    if wl == 0 || wl == n {
        let mid = n / 2;
        items.select_nth_unstable_by(mid, |a, b| a.p[axis].total_cmp(&b.p[axis]).then(a.q.cmp(&b.q)));
        let (l, h) = items.split_at(mid);
        return (mid, bounds_of(l), bounds_of(h));
    }
    // The radius rides in the fourth lane: its maximum is the side's
    // largest radius, at no extra cost.
    let copy = |dst: &mut [Item], src: &[Item]| {
        let (mut min, mut max) = (Vec4::INFINITY, Vec4::NEG_INFINITY);
        for (d, it) in dst.iter_mut().zip(src) {
            *d = *it;
            let p = Vec4::new(it.p[0], it.p[1], it.p[2], it.r);
            min = min.min(p);
            max = max.max(p);
        }
        Bounds {
            aabb: Aabb {
                min: min.truncate().to_array(),
                max: max.truncate().to_array(),
            },
            r: max.w,
        }
    };
    let (il, ih) = items.split_at_mut(wl);
    let (tl, th) = tmp.split_at(wl);
    let lo = copy(il, tl);
    let hi = copy(ih, th);
    (wl, lo, hi)
}

struct Builder<'a> {
    params: &'a SearchParams,
    nodes: Vec<Node>,
}

impl Builder<'_> {
    /// Whether a node of these queries (box and largest radius `bounds`)
    /// is a leaf: the leaf extent and the cost of a split measured in
    /// that radius (with one radius per pass, the pass's: the tree is the
    /// one of a global radius).
    fn is_leaf(&self, n: usize, bounds: &Bounds, depth: u32) -> bool {
        let (_, e) = bounds.aabb.longest_axis();
        let p = self.params;
        n <= 1
            || e <= 0.0
            || depth >= MAX_DEPTH
            || (n <= p.leaf_queries && e <= p.leaf_extent * bounds.r)
            || !split_pays(n, e, bounds.r)
    }

    /// Builds the node of queries `items` (positions `base..` of the whole
    /// order), bounds `bounds`, with its subtree.
    fn build(&mut self, items: &mut [Item], tmp: &mut [Item], base: u32, bounds: Bounds, depth: u32) -> Node {
        let n = items.len() as u32;
        let mut node = Node {
            reach: Reach::of(&bounds.aabb.grown_conservatively(bounds.r)),
            children: 0..0,
            queries: base..base + n,
            depth,
        };
        if self.is_leaf(items.len(), &bounds, depth) {
            return node;
        }
        // The pieces FANOUT_LEVELS binary levels down (a piece that is a
        // leaf stops splitting): (start, length, box).
        let mut pieces = [(0usize, 0usize, Bounds::EMPTY); MAX_CHILDREN];
        pieces[0] = (0, items.len(), bounds);
        let mut count = 1;
        for level in 0..FANOUT_LEVELS {
            let mut next = [(0usize, 0usize, Bounds::EMPTY); MAX_CHILDREN];
            let mut w = 0;
            for &(s, len, b) in &pieces[..count] {
                if level > 0 && self.is_leaf(len, &b, depth) {
                    next[w] = (s, len, b);
                    w += 1;
                    continue;
                }
                let (axis, _) = b.aabb.longest_axis();
                let (k, blo, bhi) = partition(
                    &mut items[s..s + len],
                    &mut tmp[s..s + len],
                    axis,
                    b.aabb.midpoint(axis),
                );
                next[w] = (s, k, blo);
                next[w + 1] = (s + k, len - k, bhi);
                w += 2;
            }
            pieces = next;
            count = w;
        }
        let first = self.nodes.len();
        self.nodes.extend(std::iter::repeat_n(node.clone(), count));
        if items.len() >= PARALLEL_BUILD_QUERIES && rayon::current_num_threads() > 1 {
            // The children's subtrees built in parallel, each into a node
            // list of its own, then appended (their child ranges moved).
            use rayon::prelude::*;
            let mut slices = Vec::with_capacity(count);
            let (mut rest, mut rest_tmp) = (items, tmp);
            for &(s, len, b) in &pieces[..count] {
                let (head, tail) = rest.split_at_mut(len);
                let (head_tmp, tail_tmp) = rest_tmp.split_at_mut(len);
                slices.push((head, head_tmp, base + s as u32, b));
                rest = tail;
                rest_tmp = tail_tmp;
            }
            let params = self.params;
            let built: Vec<(Node, Vec<Node>)> = slices
                .into_par_iter()
                .map(|(slice, slice_tmp, at, b)| {
                    let mut sub = Builder {
                        params,
                        nodes: Vec::new(),
                    };
                    let child = sub.build(slice, slice_tmp, at, b, depth + 1);
                    (child, sub.nodes)
                })
                .collect();
            for (i, (mut child, sub)) in built.into_iter().enumerate() {
                let offset = self.nodes.len() as u32;
                let moved = |n: &mut Node| {
                    if !n.is_leaf() {
                        n.children = n.children.start + offset..n.children.end + offset;
                    }
                };
                moved(&mut child);
                self.nodes.extend(sub.into_iter().map(|mut n| {
                    moved(&mut n);
                    n
                }));
                self.nodes[first + i] = child;
            }
        } else {
            for (i, &(s, len, b)) in pieces[..count].iter().enumerate() {
                let child = self.build(
                    &mut items[s..s + len],
                    &mut tmp[s..s + len],
                    base + s as u32,
                    b,
                    depth + 1,
                );
                self.nodes[first + i] = child;
            }
        }
        node.children = first as u32..(first + count) as u32;
        node
    }
}

impl Tree {
    /// Builds the hierarchy of `queries`.
    pub(super) fn build(queries: &[Query], params: &SearchParams) -> Self {
        let mut items: Vec<Item> = queries
            .iter()
            .enumerate()
            .map(|(i, q)| Item {
                p: q.position,
                r: q.radius,
                q: i as u32,
            })
            .collect();
        let mut b = Builder {
            params,
            nodes: Vec::new(),
        };
        let bounds = bounds_of(&items);
        // The root first.
        b.nodes.push(Node {
            reach: Reach::of(&Aabb::EMPTY),
            children: 0..0,
            queries: 0..0,
            depth: 0,
        });
        let mut tmp = items.clone();
        let root = b.build(&mut items, &mut tmp, 0, bounds, 0);
        b.nodes[0] = root;
        let order: Vec<u32> = items.iter().map(|i| i.q).collect();
        let queries = order.iter().map(|&q| queries[q as usize]).collect();
        Tree {
            nodes: b.nodes,
            order,
            queries,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The build's branch-free partition puts the same queries on each side
    /// as the index partition every other form uses (median fallback
    /// included), and its boxes and largest radii are those of the two
    /// sides.
    #[test]
    fn partition_matches_the_index_partition_and_bounds_each_side() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for n in [2usize, 3, 17, 256, 1000] {
            for case in 0..3 {
                // Case 1: many equal coordinates; case 2: all equal (the
                // plane leaves a side empty, so the median is taken).
                let positions: Vec<[f32; 3]> = (0..n)
                    .map(|_| match case {
                        0 => [rng.random(), rng.random(), rng.random()],
                        1 => [rng.random_range(0..4) as f32, rng.random(), 0.5],
                        _ => [0.25, rng.random(), 0.5],
                    })
                    .collect();
                let (axis, plane) = (0, 0.5);
                let mut order: Vec<u32> = (0..n as u32).collect();
                let k0 = crate::geometry::partition(&positions, &mut order, axis, plane);
                let mut items: Vec<Item> = positions
                    .iter()
                    .enumerate()
                    .map(|(i, &p)| Item {
                        p,
                        r: 0.01 * (1 + i % 7) as f32,
                        q: i as u32,
                    })
                    .collect();
                let mut tmp = items.clone();
                let (k, lo, hi) = partition(&mut items, &mut tmp, axis, plane);
                assert_eq!(k, k0, "n = {n}, case {case}");
                let sorted = |mut v: Vec<u32>| {
                    v.sort_unstable();
                    v
                };
                let sides = |v: &[Item]| sorted(v.iter().map(|i| i.q).collect());
                assert_eq!(
                    sides(&items[..k]),
                    sorted(order[..k].to_vec()),
                    "n = {n}, case {case}"
                );
                assert_eq!(
                    sides(&items[k..]),
                    sorted(order[k..].to_vec()),
                    "n = {n}, case {case}"
                );
                assert_eq!(lo, bounds_of(&items[..k]), "n = {n}, case {case}");
                assert_eq!(hi, bounds_of(&items[k..]), "n = {n}, case {case}");
            }
        }
    }
}
