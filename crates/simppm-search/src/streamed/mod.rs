//! The recursive search with photons streamed through it in blocks: the
//! renderer's CPU path.
//!
//! Algorithm 1 of the seed as [`crate::recursive`] runs it, with its two
//! halves separated in time. The query half (partition the set by a plane,
//! recurse) depends on the queries alone, so it runs **once per pass**: it
//! builds the hierarchy (each node its query range and its query box grown
//! by the largest radius of its queries). The photon half (clip the node's photons to each child's reach,
//! replicating where reaches overlap; brute-force the leaves) then runs
//! **per block** of [`BLOCK`] photons, depth-first down that hierarchy.
//!
//! - **Bounded memory.** What is alive at any time is one block's lists
//!   along the current path (and the waiting siblings'), a few MiB per
//!   thread whatever the photon count; the whole-pass form holds every
//!   photon once per level survived.
//! - **Cache-resident levels.** A block's lists fit in the core's L2/L3, so
//!   the levels below the root move records within the cache instead of
//!   streaming the whole pass through memory once per level.
//! - **Fewer passes.** A node's children are its descendants
//!   [`FANOUT_LEVELS`] binary levels down (up to four): one pass over a
//!   list writes the lists of all of them.
//! - **The same sums.** Blocks run in photon order and each leaf receives a
//!   block's photons in ascending order, so every query's running sum adds
//!   its photons in index order, exactly as the brute-force oracle does:
//!   the result is bit for bit the oracle's whatever the tree, the block
//!   size or the thread count.
//! - **Threads share each block.** The block is cut into one piece per
//!   thread, each split into the root's children's lists on its thread;
//!   then each child's share (its pieces' lists one after the other) is
//!   split down to subtrees holding at most a [`driver::JOBS_PER_THREAD`]-th of a
//!   thread's share (jobs), and its jobs run, each depth-first on its
//!   thread's scratch: the children in parallel and their jobs too, with
//!   no wait between a child's split and its jobs. Jobs own disjoint query
//!   ranges, so no accumulator is shared.
//!
//! Terminate depends on queries only (the whole-pass form also stops a node
//! whose clipping shed no photon three levels in a row; here no photon is
//! known when the tree is built): a node is a leaf when it has few queries
//! within the leaf extent (as in every form), or when splitting it could not
//! pay — its query box so small against r that its children's reaches would
//! keep nearly all its photons (see [`tree::split_pays`]).
//!
//! The module's files, by role (each uses only the ones above it and the
//! items here: [`Accumulate`], the constants shared by the tree and the
//! splits, the read-only [`Context`] and the [`Record`] format):
//!
//! - `tree`: the query hierarchy, built once per pass ([`tree::Tree`]).
//! - `lists`: the records' lists, per-thread ([`lists::List`]) and
//!   block-level in chunks from a shared pool ([`lists::Chunked`]).
//! - `split`: a node's records split into its children's lists, up to four
//!   reaches tested at once.
//! - `leaves`: a job's subtree run depth-first on its thread's scratch, the
//!   leaves handing their photons to the [`Accumulate`].
//! - `driver`: [`search`]: the blocks in order, each split among the threads
//!   down to its jobs, and the jobs run.

mod driver;
mod leaves;
mod lists;
mod split;
mod tree;

pub(crate) use driver::search;

use crate::photons::LeafPhotons;
use crate::{LeafStats, Query};
use tree::Tree;

/// What a leaf does with its queries and one block's photons: adds, in
/// photon order, what each photon in range contributes to each query's
/// accumulator.
pub(crate) trait Accumulate: Sync {
    /// One query's running state (a flux sum, a photon list).
    type Acc: Send + Default + Clone;
    /// Handles one leaf's share of one block. `first` is the position of
    /// the leaf's first query in tree order, `queries` the leaf's queries
    /// (copies in tree order), `acc` their accumulators at the same
    /// positions, `photons` the block's photons within the leaf's reach
    /// (indices ascending). What it adds may be deferred to [`Self::finish`].
    fn run(
        &self,
        first: usize,
        queries: &[Query],
        acc: &mut [Self::Acc],
        photons: &LeafPhotons,
        stats: &mut LeafStats,
    );
    /// Called on the thread that ran a job's leaves once they have all run:
    /// `queries` and `acc` are the job's (from tree position `first` on).
    /// Each query is in at most one of a job's leaves, and jobs of one block
    /// own disjoint queries, so a leaf may defer its sums to here.
    fn finish(&self, _first: usize, _queries: &[Query], _acc: &mut [Self::Acc]) {}
    /// Called on the thread that runs a job before its leaves, with the
    /// length of the job's list (the leaves' photons carry their places in
    /// it: [`LeafPhotons::places`]).
    fn start(&self, _job_len: usize) {}
}

/// Photons per block by default (512K photons: 8 MiB of records at the
/// root; [`SearchParams::block_photons`]). Each node is visited once per
/// block, so larger blocks give each visit more photons, which the fine
/// tree ([`tree::MOVE_COST`]) needs: against the coarse tree at 128K it took
/// 1.03–1.32× the time with 256K blocks and 0.96–1.06× with 512K where a
/// pass has several blocks (docs/ARCHITECTURE.md). Memory follows the
/// block; with the block-level lists in chunks ([`lists::Chunked`]) 512K stays
/// within twice the grid peer's.
pub const BLOCK: usize = 1 << 19;

/// Binary levels of the query partition collapsed into one node: a node's
/// children are its descendants this many levels down, so one pass over a
/// node's photons writes the lists of up to 2^FANOUT_LEVELS children.
pub const FANOUT_LEVELS: u32 = 2;

/// Most children of a node (four: one SIMD lane each in the split).
const MAX_CHILDREN: usize = 1 << FANOUT_LEVELS;
const _: () = assert!(MAX_CHILDREN <= 4);

/// Read-only state of one search.
struct Context<'a, L> {
    tree: &'a Tree,
    leaf: &'a L,
}

/// One record per photon: `[x, y, z, index as f32 bits]`.
type Record = [f32; 4];
