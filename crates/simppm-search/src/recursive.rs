//! The seed's Algorithm 1, depth-first: the reference search and the fast CPU
//! path.
//!
//! ```text
//! Integrate(Q, P):
//!   P' = photons of P inside BBox(Q) grown by r (the largest query radius, `SearchParams::radius`)
//!   if Q, P' non-empty:
//!     if Terminate(Q, P'): AddRadiance(Q, P')
//!     else: (Q1, Q2) = Partition(Q); Integrate(Q1, P'); Integrate(Q2, P')
//! ```
//!
//! Nothing is stored between levels but the current sets: each node owns its
//! photons (position and index records, in chunks; a photon within reach of
//! both halves is kept by both: replication), and the query indices of a node
//! are a contiguous slice of one array that the partition reorders in place.
//! A parent clips its photons for both children in one pass (for its
//! grandchildren where it can, see [`integrate`]). Photon lists stay in
//! ascending index order, so a query's sum runs over its photons in index
//! order, exactly as the brute-force oracle does, and the result does not
//! depend on the number of threads.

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
    let halves = plan(&ctx, &mut query_order, &bounds);
    let root = Node {
        photons: NodePhotons::clipped_from(photons, &reach),
        halves,
        parent_photons: photons.len(),
        depth: 0,
        stalled: 0,
    };
    let node = integrate(&ctx, &mut query_order, &mut out, root);
    for (q, o) in query_order.iter().zip(out) {
        result[*q as usize] = o;
    }
    stats.absorb(&node);
    (result, stats)
}

/// How a node that is not a leaf by its queries alone splits them: its
/// queries are reordered in place, the first `split` going to the first
/// half.
struct Halves {
    split: usize,
    /// Box of each half's queries.
    bounds: [Aabb; 2],
    /// Each box grown by r: what each half keeps of the node's photons.
    reach: [Aabb; 2],
}

/// Partitions a node's queries (box `bounds`) in two, unless the node is a
/// leaf whatever its photons: at most `leaf_queries` queries within the
/// leaf extent, or all at one point (`None`).
fn plan<L>(ctx: &Context<'_, L>, queries: &mut [u32], bounds: &Aabb) -> Option<Halves> {
    let (axis, extent) = bounds.longest_axis();
    let p = ctx.params;
    if (queries.len() <= p.leaf_queries && extent <= p.leaf_extent_limit()) || extent <= 0.0 {
        return None;
    }
    let split = partition(ctx, queries, axis, bounds.midpoint(axis));
    let (a, b) = queries.split_at(split);
    let bounds_of = |qs: &[u32]| Aabb::of_points(qs.iter().map(|&q| ctx.query_positions[q as usize]));
    let bounds = [bounds_of(a), bounds_of(b)];
    Some(Halves {
        split,
        bounds,
        reach: bounds.map(|b| b.grown_conservatively(p.radius)),
    })
}

/// One node of the implicit hierarchy, as its parent hands it down.
struct Node {
    /// The parent's photons inside this node's query box grown by r.
    photons: NodePhotons,
    /// How the node's queries split (`None`: a leaf by its queries).
    halves: Option<Halves>,
    /// How many photons the parent held.
    parent_photons: usize,
    depth: u32,
    /// Levels in a row above this node whose clipping removed no photon.
    stalled: u32,
}

/// Runs `a` and `b`, in parallel when the node is large enough.
fn join<A: Send, B: Send>(
    parallel: bool,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if parallel {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

/// One call of Integrate.
///
/// A node whose children cannot terminate by stalling (their termination
/// then depends on their queries alone, known before any photon is read)
/// splits its photons **two levels at once**: one pass over its list writes
/// each grandchild's list directly (and the list of a child that is a
/// leaf), only counting the photons of a child that splits. The tree, every
/// node's photon set and the statistics are those of one level at a time;
/// the intermediate lists are never written and read back.
fn integrate<L: Leaf>(
    ctx: &Context<'_, L>,
    queries: &mut [u32],
    out: &mut [L::Out],
    node: Node,
) -> LeafStats {
    let mut stats = LeafStats::default();
    let Node {
        photons,
        halves,
        parent_photons,
        depth,
        stalled,
    } = node;
    if queries.is_empty() || photons.len() == 0 {
        return stats;
    }
    stats.nodes = 1;
    stats.max_depth = depth;
    // Splitting pays off only while the children shed photons: count the
    // levels in a row that clipping removed none.
    let stalled = if photons.len() == parent_photons && depth > 0 {
        stalled + 1
    } else {
        0
    };
    let limit = ctx.params.stall_levels;
    let halves = match halves {
        Some(h) if stalled < limit => h,
        _ => {
            stats.leaves = 1;
            stats.leaf_photons = photons.len() as u64;
            photons.as_leaf(|leaf| ctx.leaf.run(queries, out, leaf, &mut stats));
            return stats;
        }
    };
    let parallel = queries.len() >= ctx.params.parallel_min_queries;
    let n = photons.len();
    let (q_left, q_right) = queries.split_at_mut(halves.split);
    let (o_left, o_right) = out.split_at_mut(halves.split);
    let h_left = plan(ctx, q_left, &halves.bounds[0]);
    let h_right = plan(ctx, q_right, &halves.bounds[1]);
    if stalled + 1 >= limit || (h_left.is_none() && h_right.is_none()) {
        // One level.
        let (p_left, p_right) = photons.split(&halves.reach[0], &halves.reach[1]);
        // The parent's list is not needed below: back to the pool before
        // the children allocate theirs.
        drop(photons);
        let child = |photons, halves| Node {
            photons,
            halves,
            parent_photons: n,
            depth: depth + 1,
            stalled,
        };
        let (left, right) = (child(p_left, h_left), child(p_right, h_right));
        let (a, b) = join(
            parallel,
            || integrate(ctx, q_left, o_left, left),
            || integrate(ctx, q_right, o_right, right),
        );
        stats.merge(&a);
        stats.merge(&b);
        return stats;
    }
    // Two levels: per child, the boxes whose lists are written (a leaf
    // child's own reach; a splitting child's halves' reaches).
    let targets = |reach: &Aabb, h: &Option<Halves>| match h {
        Some(h) => h.reach,
        None => [*reach, Aabb::EMPTY],
    };
    let [(c_left, l_left), (c_right, l_right)] = photons.split_two_levels(
        &halves.reach,
        [
            targets(&halves.reach[0], &h_left),
            targets(&halves.reach[1], &h_right),
        ],
    );
    drop(photons);
    let child = |queries: &mut [u32],
                 out: &mut [L::Out],
                 count: usize,
                 lists: [NodePhotons; 2],
                 h: Option<Halves>| {
        let Some(h) = h else {
            let [own, _] = lists;
            let node = Node {
                photons: own,
                halves: None,
                parent_photons: n,
                depth: depth + 1,
                stalled,
            };
            return integrate(ctx, queries, out, node);
        };
        let mut stats = LeafStats::default();
        if count == 0 {
            return stats;
        }
        // The child, as `integrate` would have handled it (it splits: it
        // has halves, and it cannot have stalled out).
        stats.nodes = 1;
        stats.max_depth = depth + 1;
        let child_stalled = if count == n { stalled + 1 } else { 0 };
        let parallel = queries.len() >= ctx.params.parallel_min_queries;
        let (q_a, q_b) = queries.split_at_mut(h.split);
        let (o_a, o_b) = out.split_at_mut(h.split);
        let h_a = plan(ctx, q_a, &h.bounds[0]);
        let h_b = plan(ctx, q_b, &h.bounds[1]);
        let [p_a, p_b] = lists;
        let grandchild = |photons, halves| Node {
            photons,
            halves,
            parent_photons: count,
            depth: depth + 2,
            stalled: child_stalled,
        };
        let (a, b) = (grandchild(p_a, h_a), grandchild(p_b, h_b));
        let (a, b) = join(
            parallel,
            || integrate(ctx, q_a, o_a, a),
            || integrate(ctx, q_b, o_b, b),
        );
        stats.merge(&a);
        stats.merge(&b);
        stats
    };
    let (a, b) = join(
        parallel,
        || child(q_left, o_left, c_left, l_left, h_left),
        || child(q_right, o_right, c_right, l_right, h_right),
    );
    stats.merge(&a);
    stats.merge(&b);
    stats
}

/// Reorders `queries` at `plane` on `axis` ([`crate::geometry::partition`]).
fn partition<L>(ctx: &Context<'_, L>, queries: &mut [u32], axis: usize, plane: f32) -> usize {
    crate::geometry::partition(&ctx.query_positions, queries, axis, plane)
}
