//! A job's subtree run depth-first on its thread's scratch: each node's
//! records split into its children's lists level by level, and each leaf's
//! (or early leaf's) photons handed with its queries to the [`Accumulate`].

use super::lists::List;
use super::split::split_into;
use super::tree::{Node, Tree};
use super::{Accumulate, Context, Record};
use crate::photons::with_leaf;
use crate::LeafStats;
use std::cell::RefCell;

/// A node whose photons in this block times its queries are at most this
/// many is brute-forced as a leaf for the block.
///
/// Two: almost never. With the fine tree a share brute-forced above the
/// leaves tests a photon against many queries it cannot reach (256 pairs
/// made the early brute force 53 of spot-room pass 1024 ×16's 72 tests
/// per hit with the coarse tree).
const EARLY_LEAF_PAIRS: usize = 2;

/// A task's lists, per level of its current path: `levels[d][c]` holds
/// child `c`'s list of the node being split at depth `d`. Reused from node
/// to node and block to block (a list's memory is reserved, not touched,
/// beyond what it holds).
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) levels: Vec<Vec<List>>,
    /// The photon index of each place in the current job's list.
    pub(super) map: Vec<u32>,
}

thread_local! {
    /// The scratch of the job this thread runs (a job does not nest).
    pub(super) static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Whether a node's share of a block stops at it: a leaf, or a node whose
/// share is so small that testing it against all the node's queries costs
/// less than pushing it down.
pub(super) fn stops(node: &Node, len: usize) -> bool {
    node.is_leaf() || len * node.query_count() <= EARLY_LEAF_PAIRS
}

/// Splits a share of `nodes[index]` (not a leaf), given as consecutive
/// `pieces`, into its children's lists, taken from `scratch` at the node's
/// depth: the caller puts them back when done.
fn split_children(tree: &Tree, index: u32, pieces: &[&[Record]], levels: &mut Vec<Vec<List>>) -> Vec<List> {
    let d = tree.nodes[index as usize].depth as usize;
    if levels.len() <= d {
        levels.resize_with(d + 1, Vec::new);
    }
    let mut lists = std::mem::take(&mut levels[d]);
    split_into(tree, index, pieces, |_, r| *r, &mut lists);
    lists
}

/// Pushes one block's photons within `nodes[index]`'s reach (`list`) down
/// its subtree, sequentially; `acc` are the accumulators of the node's
/// queries.
pub(super) fn descend<L: Accumulate>(
    ctx: &Context<'_, L>,
    index: u32,
    pieces: &[&[Record]],
    acc: &mut [L::Acc],
    levels: &mut Vec<Vec<List>>,
    map: &[u32],
) -> LeafStats {
    let len: usize = pieces.iter().map(|p| p.len()).sum();
    if len == 0 {
        return LeafStats::default();
    }
    let tree = ctx.tree;
    let node = &tree.nodes[index as usize];
    let mut stats = LeafStats {
        nodes: 1,
        max_depth: node.depth,
        ..LeafStats::default()
    };
    if stops(node, len) {
        stats.leaves = 1;
        stats.leaf_photons = len as u64;
        let queries = &tree.queries[node.queries.start as usize..node.queries.end as usize];
        let first = node.queries.start as usize;
        with_leaf(pieces, map, |photons| {
            ctx.leaf.run(first, queries, acc, photons, &mut stats)
        });
        return stats;
    }
    let d = node.depth as usize;
    let lists = split_children(tree, index, pieces, levels);
    // Each child's accumulators: consecutive ranges of the node's.
    let mut rest = acc;
    for (c, l) in node.children.clone().zip(&lists) {
        let (mine, r) = rest.split_at_mut(tree.nodes[c as usize].query_count());
        rest = r;
        stats.merge(&descend(ctx, c, &[l.records()], mine, levels, map));
    }
    levels[d] = lists;
    stats
}
