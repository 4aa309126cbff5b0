//! The seed's Algorithm 1, depth-first: the reference search and the fast CPU
//! path.
//!
//! ```text
//! Integrate(Q, P):
//!   P' = photons of P inside BBox(Q) grown by r
//!   if Q, P' non-empty:
//!     if Terminate(Q, P'): AddRadiance(Q, P')
//!     else: (Q1, Q2) = Partition(Q); Integrate(Q1, P'); Integrate(Q2, P')
//! ```
//!
//! Nothing is stored between levels but the current sets: each node owns the
//! indices of its photons (a photon within reach of both halves is kept by
//! both: replication), and the query indices of a node are a contiguous slice
//! of one array that the partition reorders in place. Photon index lists stay
//! in ascending order, so a query's sum runs over its photons in index order,
//! exactly as the brute-force oracle does, and the result does not depend on
//! the number of threads.

use crate::geometry::Aabb;
use crate::photons::{LeafPhotons, NodePhotons};
use crate::{LeafStats, SearchParams, SearchStats};
use crate::{Photon, Query};

/// What a leaf does with its queries and photons: the per-query output type
/// and the brute-force pass over every (query, photon) pair of the leaf.
pub(crate) trait Leaf: Sync {
    type Out: Send + Default + Clone;
    /// Handles one leaf. `queries` are the leaf's query indices, `out` the
    /// outputs at the same positions, `photons` the leaf's photons (indices
    /// ascending, with their positions).
    fn run(&self, queries: &[u32], out: &mut [Self::Out], photons: &LeafPhotons, stats: &mut LeafStats);
}

/// Shared, read-only state of one search.
pub(crate) struct Context<'a, L> {
    pub query_positions: Vec<[f32; 3]>,
    pub params: &'a SearchParams,
    pub leaf: L,
}

/// Runs the recursive search over all queries and photons; returns the
/// per-query outputs in query order and the statistics.
pub(crate) fn search<L: Leaf>(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
    leaf: L,
) -> (Vec<L::Out>, SearchStats) {
    let mut stats = SearchStats {
        queries: queries.len() as u64,
        photons: photons.len() as u64,
        ..SearchStats::default()
    };
    let mut result = vec![L::Out::default(); queries.len()];
    if queries.is_empty() || photons.is_empty() || params.radius <= 0.0 || !params.radius.is_finite() {
        return (result, stats);
    }
    let ctx = Context {
        query_positions: queries.iter().map(|q| q.position).collect(),
        params,
        leaf,
    };
    let mut query_order: Vec<u32> = (0..queries.len() as u32).collect();
    let mut out = vec![L::Out::default(); queries.len()];
    let bounds = Aabb::of_points(ctx.query_positions.iter().copied());
    let reach = bounds.grown_conservatively(params.radius);
    let root_photons = NodePhotons::clipped_from(photons, &reach);
    let node = integrate(
        &ctx,
        &mut query_order,
        &mut out,
        Node {
            bounds,
            photons: root_photons,
            parent_photons: photons.len(),
            depth: 0,
            stalled: 0,
        },
    );
    for (q, o) in query_order.iter().zip(out) {
        result[*q as usize] = o;
    }
    stats.absorb(&node);
    (result, stats)
}
struct Node {
    bounds: Aabb,
    photons: NodePhotons,
    parent_photons: usize,
    depth: u32,
    stalled: u32,
}
fn integrate<L: Leaf>(
    ctx: &Context<'_, L>,
    queries: &mut [u32],
    out: &mut [L::Out],
    node: Node,
) -> LeafStats {
    let mut stats = LeafStats::default();
    let Node {
        bounds,
        photons,
        parent_photons,
        depth,
        stalled,
    } = node;
    if queries.is_empty() || photons.len() == 0 {
        return stats;
    }
    stats.nodes = 1;
    stats.max_depth = depth;
    let stalled = if photons.len() == parent_photons && depth > 0 {
        stalled + 1
    } else {
        0
    };
    let (axis, extent) = bounds.longest_axis();
    let terminate = (queries.len() <= ctx.params.leaf_queries && extent <= ctx.params.leaf_extent_limit())
        || extent <= 0.0
        || stalled >= ctx.params.stall_levels;
    if terminate {
        stats.leaves = 1;
        stats.leaf_photons = photons.len() as u64;
        photons.as_leaf(|leaf| ctx.leaf.run(queries, out, leaf, &mut stats));
        return stats;
    }
    let split = partition(ctx, queries, axis, bounds.midpoint(axis));
    let (q_left, q_right) = queries.split_at_mut(split);
    let (o_left, o_right) = out.split_at_mut(split);
    let bounds_of = |qs: &[u32]| Aabb::of_points(qs.iter().map(|&q| ctx.query_positions[q as usize]));
    let (b_left, b_right) = (bounds_of(q_left), bounds_of(q_right));
    let r = ctx.params.radius;
    let (p_left, p_right) = photons.split(&b_left.grown_conservatively(r), &b_right.grown_conservatively(r));
    let n = photons.len();
    drop(photons);
    let child = |bounds, photons| Node {
        bounds,
        photons,
        parent_photons: n,
        depth: depth + 1,
        stalled,
    };
    let (left, right) = (child(b_left, p_left), child(b_right, p_right));
    let (a, b) = if q_left.len() + q_right.len() >= ctx.params.parallel_min_queries {
        rayon::join(
            || integrate(ctx, q_left, o_left, left),
            || integrate(ctx, q_right, o_right, right),
        )
    } else {
        (
            integrate(ctx, q_left, o_left, left),
            integrate(ctx, q_right, o_right, right),
        )
    };
    stats.merge(&a);
    stats.merge(&b);
    stats
}

/// Reorders `queries` so that those with coordinate `< plane` on `axis` come
/// first and returns how many they are. Never returns 0 or `len` for two or
/// more queries: when the plane leaves one side empty (possible only when the
/// extent is a few ulps), it falls back to splitting at the median.
fn partition<L>(ctx: &Context<'_, L>, queries: &mut [u32], axis: usize, plane: f32) -> usize {
    let coord = |q: u32| ctx.query_positions[q as usize][axis];
    let mut left = 0;
    for i in 0..queries.len() {
        if coord(queries[i]) < plane {
            queries.swap(i, left);
            left += 1;
        }
    }
    if left == 0 || left == queries.len() {
        let mid = queries.len() / 2;
        queries.select_nth_unstable_by(mid, |&a, &b| coord(a).total_cmp(&coord(b)).then(a.cmp(&b)));
        return mid;
    }
    left
}
