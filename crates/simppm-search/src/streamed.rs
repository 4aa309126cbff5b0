//! The recursive search with photons streamed through it in blocks: the
//! renderer's CPU path.
//!
//! Algorithm 1 of the seed as [`crate::recursive`] runs it, with its two
//! halves separated in time. The query half (partition the set by a plane,
//! recurse) depends on the queries alone, so it runs **once per pass**: it
//! builds the hierarchy (each node its query range and its query box grown
//! by r). The photon half (clip the node's photons to each child's reach,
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
//!   split down to subtrees holding at most a [`JOBS_PER_THREAD`]-th of a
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
//! keep nearly all its photons (see [`split_pays`]).

use crate::geometry::Aabb;
use crate::photons::{with_leaf, LeafPhotons, Reach};
use crate::{LeafStats, SearchParams, SearchStats};
use crate::{Photon, Query};
use glam::Vec4;
use std::cell::RefCell;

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
/// tree ([`MOVE_COST`]) needs: against the coarse tree at 128K it took
/// 1.03–1.32× the time with 256K blocks and 0.96–1.06× with 512K where a
/// pass has several blocks (docs/ARCHITECTURE.md). Memory follows the
/// block; with the block-level lists in chunks ([`Chunked`]) 512K stays
/// within twice the grid peer's.
pub const BLOCK: usize = 1 << 19;

/// Binary levels of the query partition collapsed into one node: a node's
/// children are its descendants this many levels down, so one pass over a
/// node's photons writes the lists of up to 2^FANOUT_LEVELS children.
pub const FANOUT_LEVELS: u32 = 2;

/// Cost of moving one photon record one level down, in pair tests (the
/// unit of a leaf's brute force), for [`split_pays`].
///
/// 0.35 makes the tree about as fine as the photons of a pass can use: 1.7–2.4
/// pairs tested per pair in range on the built-in scenes' passes, where 4
/// (a tree that stops as soon as a split could not pay for four tests per
/// record moved) left 3.4–72; the finer tree's extra node visits are what
/// the larger blocks ([`BLOCK`]) pay for.
const MOVE_COST: f32 = 0.35;

/// Deepest node (a guard: midpoint splits halve a box, so only degenerate
/// floating-point inputs come near it).
const MAX_DEPTH: u32 = 96;

/// Jobs per thread per block: a block's work is cut into subtrees of at
/// most `block / (JOBS_PER_THREAD · threads)` photons, shared out by rayon.
const JOBS_PER_THREAD: usize = 8;

/// A node whose photons in this block times its queries are at most this
/// many is brute-forced as a leaf for the block.
///
/// Two: almost never. With the fine tree a share brute-forced above the
/// leaves tests a photon against many queries it cannot reach (256 pairs
/// made the early brute force 53 of spot-room pass 1024 ×16's 72 tests
/// per hit with the coarse tree).
const EARLY_LEAF_PAIRS: usize = 2;

/// Nodes of at least this many queries build their children's subtrees in
/// parallel (the tree is built once per pass, before any block can start).
const PARALLEL_BUILD_QUERIES: usize = 4096;

/// Most children of a node (four: one SIMD lane each in the split).
const MAX_CHILDREN: usize = 1 << FANOUT_LEVELS;
const _: () = assert!(MAX_CHILDREN <= 4);

/// One node of the query hierarchy.
#[derive(Clone, Debug)]
struct Node {
    /// Its query box grown by r: the photons it keeps.
    reach: Reach,
    /// Its children, `nodes[children]` (empty for a leaf).
    children: std::ops::Range<u32>,
    /// Its queries, `order[queries]`.
    queries: std::ops::Range<u32>,
    /// Levels below the root (in collapsed levels).
    depth: u32,
}

impl Node {
    fn is_leaf(&self) -> bool {
        self.children.is_empty()
    }

    fn query_count(&self) -> usize {
        (self.queries.end - self.queries.start) as usize
    }
}

/// The query hierarchy of one pass.
struct Tree {
    nodes: Vec<Node>,
    /// Query indices, each node's a contiguous range.
    order: Vec<u32>,
    /// The queries in that order: a leaf reads its queries once per block,
    /// from consecutive memory instead of a cache miss each.
    queries: Vec<Query>,
}

/// Whether splitting a node of `n` queries whose query box has longest
/// extent `e` can pay for itself with photons spread evenly over its reach
/// (radius `r`): each child keeps the fraction `f = (e/2 + 2r) / (e + 2r)`
/// of them, so the split trades `n·(1 − f)` fewer pair tests per photon for
/// `2f` record moves.
fn split_pays(n: usize, e: f32, r: f32) -> bool {
    let f = (0.5 * e + 2.0 * r) / (e + 2.0 * r);
    n as f32 * (1.0 - f) > 2.0 * f * MOVE_COST
}

/// A query as the tree build moves it: its position beside its index, so
/// that partitioning and bounding a node's queries stream through memory
/// instead of gathering each position by index.
#[derive(Clone, Copy, Debug)]
struct Item {
    p: [f32; 3],
    q: u32,
}

/// The box of `items`.
fn bounds_of(items: &[Item]) -> Aabb {
    Aabb::of_points(items.iter().map(|i| i.p))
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
fn partition(items: &mut [Item], tmp: &mut [Item], axis: usize, plane: f32) -> (usize, Aabb, Aabb) {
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
    let copy = |dst: &mut [Item], src: &[Item]| {
        let (mut min, mut max) = (Vec4::INFINITY, Vec4::NEG_INFINITY);
        for (d, it) in dst.iter_mut().zip(src) {
            *d = *it;
            let p = Vec4::new(it.p[0], it.p[1], it.p[2], 0.0);
            min = min.min(p);
            max = max.max(p);
        }
        Aabb {
            min: min.truncate().to_array(),
            max: max.truncate().to_array(),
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
    /// Whether a node of these queries (box `bounds`) is a leaf.
    fn is_leaf(&self, n: usize, bounds: &Aabb, depth: u32) -> bool {
        let (_, e) = bounds.longest_axis();
        let p = self.params;
        n <= 1
            || e <= 0.0
            || depth >= MAX_DEPTH
            || (n <= p.leaf_queries && e <= p.leaf_extent_limit())
            || !split_pays(n, e, p.radius)
    }

    /// Builds the node of queries `items` (positions `base..` of the whole
    /// order), box `bounds`, with its subtree.
    fn build(&mut self, items: &mut [Item], tmp: &mut [Item], base: u32, bounds: Aabb, depth: u32) -> Node {
        let n = items.len() as u32;
        let mut node = Node {
            reach: Reach::of(&bounds.grown_conservatively(self.params.radius)),
            children: 0..0,
            queries: base..base + n,
            depth,
        };
        if self.is_leaf(items.len(), &bounds, depth) {
            return node;
        }
        // The pieces FANOUT_LEVELS binary levels down (a piece that is a
        // leaf stops splitting): (start, length, box).
        let mut pieces = [(0usize, 0usize, Aabb::EMPTY); MAX_CHILDREN];
        pieces[0] = (0, items.len(), bounds);
        let mut count = 1;
        for level in 0..FANOUT_LEVELS {
            let mut next = [(0usize, 0usize, Aabb::EMPTY); MAX_CHILDREN];
            let mut w = 0;
            for &(s, len, b) in &pieces[..count] {
                if level > 0 && self.is_leaf(len, &b, depth) {
                    next[w] = (s, len, b);
                    w += 1;
                    continue;
                }
                let (axis, _) = b.longest_axis();
                let (k, blo, bhi) = partition(
                    &mut items[s..s + len],
                    &mut tmp[s..s + len],
                    axis,
                    b.midpoint(axis),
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
    fn build(queries: &[Query], params: &SearchParams) -> Self {
        let mut items: Vec<Item> = queries
            .iter()
            .enumerate()
            .map(|(i, q)| Item {
                p: q.position,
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

/// Read-only state of one search.
struct Context<'a, L> {
    tree: &'a Tree,
    leaf: &'a L,
}

/// One record per photon: `[x, y, z, index as f32 bits]`.
type Record = [f32; 4];

/// A task's lists, per level of its current path: `levels[d][c]` holds
/// child `c`'s list of the node being split at depth `d`. Reused from node
/// to node and block to block (a list's memory is reserved, not touched,
/// beyond what it holds).
#[derive(Default)]
struct Scratch {
    levels: Vec<Vec<List>>,
    /// The photon index of each place in the current job's list.
    map: Vec<u32>,
}

/// A list of records under reuse: its buffer only grows (it is written
/// past the end of what is kept, so it is never shrunk and re-initialised),
/// and `len` records of it are the list.
#[derive(Default)]
struct List {
    buf: Vec<Record>,
    len: usize,
}

impl List {
    fn records(&self) -> &[Record] {
        &self.buf[..self.len]
    }
}

thread_local! {
    /// The scratch of the job this thread runs (a job does not nest).
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Runs the streamed search; returns each query's accumulator (query order)
/// and the statistics. `nodes`, `leaves` and `leaf_photons` count visits
/// summed over the blocks.
pub(crate) fn search<L: Accumulate>(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
    leaf: &L,
) -> (Vec<L::Acc>, SearchStats) {
    let mut stats = SearchStats {
        queries: queries.len() as u64,
        photons: photons.len() as u64,
        ..SearchStats::default()
    };
    let mut result = vec![L::Acc::default(); queries.len()];
    if queries.is_empty() || photons.is_empty() || params.radius <= 0.0 || !params.radius.is_finite() {
        return (result, stats);
    }
    let tree = Tree::build(queries, params);
    let ctx = Context { tree: &tree, leaf };
    let mut acc = vec![L::Acc::default(); queries.len()];
    let mut total = LeafStats::default();
    let block = params.block_photons.max(1);
    let threads = rayon::current_num_threads();
    // Jobs small enough for the threads to share a block's work evenly.
    // (Also on one thread: a job is what a leaf may defer to its end.)
    let job_photons = (block / (JOBS_PER_THREAD * threads)).max(1);
    // Each block is split and searched by all threads; the next block
    // starts once it is done, so every query sums its photons in order.
    let mut prep = Prepared::default();
    for (b, p) in photons.chunks(block).enumerate() {
        total.merge(&prep.run(&ctx, p, (b * block) as u32, job_photons, threads, &mut acc));
    }
    for (q, a) in tree.order.iter().zip(acc) {
        result[*q as usize] = a;
    }
    stats.absorb(&total);
    (result, stats)
}

/// One block split down to its jobs, ready to run.
#[derive(Default)]
struct Prepared {
    /// Per piece of the block (one per thread), its photons in each of the
    /// root's children's reaches: `pieces[t][c]`. The pieces are split in
    /// parallel; a child's list is its pieces' lists one after the other
    /// (still ascending: the pieces are consecutive runs of the block).
    pieces: Vec<Vec<Chunked>>,
    /// Per child of the root (or the root alone, where it is a leaf), the
    /// subtrees its share is cut into, in tree order.
    parts: Vec<Part>,
    /// The chunks of the block-level lists.
    pool: ChunkPool,
}

/// One child of the root's share of a block, split down to its jobs.
#[derive(Default)]
struct Part {
    /// The jobs, each with its records.
    jobs: Vec<Job>,
}

/// Records per chunk of a block-level list (64 KiB), and the room a chunk
/// has past them for one run of a split (see [`split_chunked`]).
const CHUNK: usize = 4096;
const CHUNK_ROOM: usize = CHUNK + SPLIT_RUN;

/// A block-level list: the root split's, the frontier's and the jobs'
/// (the lists above the jobs, about a block's records in all), in
/// fixed-size chunks from the search's pool, each chunk with its count.
/// A chunk goes back to the pool as soon as the split reading it is past
/// it or its job has run, so the block-level lists hold what is alive
/// (plus less than a chunk per list) whatever their memory held before;
/// one buffer per list, reused from node to node and block to block, grew
/// to the largest share it ever held, and each job's records were copied
/// once more into an arena (docs/ARCHITECTURE.md).
#[derive(Default)]
struct Chunked {
    chunks: Vec<(Box<[Record]>, usize)>,
    len: usize,
}

impl Chunked {
    /// The records, chunk by chunk, in order.
    fn pieces(&self) -> impl Iterator<Item = &[Record]> {
        self.chunks.iter().map(|(c, n)| &c[..*n])
    }

    /// Gives the chunks back to `pool`, leaving the list empty.
    fn release(&mut self, pool: &ChunkPool) {
        pool.give(self.chunks.drain(..).map(|(c, _)| c));
        self.len = 0;
    }

    /// Makes room for one run of a split ([`SPLIT_RUN`] records) in the
    /// last chunk and returns it and its count.
    fn room(&mut self, pool: &ChunkPool) -> (&mut [Record], &mut usize) {
        if self.chunks.last().is_none_or(|(_, n)| *n >= CHUNK) {
            self.chunks.push((pool.take(), 0));
        }
        let (c, n) = self.chunks.last_mut().expect("a chunk");
        (&mut c[..], n)
    }
}

/// Chunks not in use, shared by the threads.
#[derive(Default)]
struct ChunkPool(std::sync::Mutex<Vec<Box<[Record]>>>);

impl ChunkPool {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Box<[Record]>>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn take(&self) -> Box<[Record]> {
        self.lock()
            .pop()
            .unwrap_or_else(|| vec![[0.0; 4]; CHUNK_ROOM].into_boxed_slice())
    }

    fn give(&self, chunks: impl Iterator<Item = Box<[Record]>>) {
        self.lock().extend(chunks);
    }
}

/// A subtree's share of one block, run as one task: `nodes[node]` with the
/// records of `list` (the list its parent's split wrote, taken over as it
/// is: no copy).
struct Job {
    node: u32,
    list: Chunked,
}

impl Prepared {
    /// Searches `block` (first photon index `base`) on up to `threads`
    /// threads: the block is split into the root's children in pieces
    /// (one per thread), then each child's share is split down to its jobs
    /// and its jobs run, the children in parallel and their jobs too (a
    /// child's jobs touch only its queries, so no child waits for another).
    /// `acc` holds every query's accumulator in tree order.
    fn run<L: Accumulate>(
        &mut self,
        ctx: &Context<'_, L>,
        block: &[Photon],
        base: u32,
        job_photons: usize,
        threads: usize,
        acc: &mut [L::Acc],
    ) -> LeafStats {
        use rayon::prelude::*;
        let tree = ctx.tree;
        let root = &tree.nodes[0];
        let pool = &self.pool;
        let record = |at: usize| {
            move |i: usize, p: &Photon| {
                let [x, y, z] = p.position;
                [x, y, z, f32::from_bits(base + (at + i) as u32)]
            }
        };
        if root.is_leaf() {
            self.parts.resize_with(1, Part::default);
            let part = &mut self.parts[0];
            // The root's job: the block's photons within its reach.
            let mut list = Chunked::default();
            split_chunked::<1, Photon>(
                &[block],
                record(0),
                &[root.reach],
                std::slice::from_mut(&mut list),
                pool,
            );
            if list.len > 0 {
                part.jobs.push(Job { node: 0, list });
            } else {
                list.release(pool);
            }
            let stats = run_jobs(ctx, part, acc, 0);
            part.recycle(pool);
            return stats;
        }
        // The block split straight into the root's children (their reaches
        // lie inside the root's, so clipping to the root first would only
        // copy the block once more), a piece per thread.
        let piece = block.len().div_ceil(threads.max(1)).max(1);
        let k = root.children.len();
        self.pieces.resize_with(block.len().div_ceil(piece), Vec::new);
        self.pieces
            .par_iter_mut()
            .zip(block.par_chunks(piece))
            .enumerate()
            .for_each(|(t, (lists, items))| {
                lists.resize_with(k, Chunked::default);
                split_into_chunked(tree, 0, &[items], record(t * piece), lists, pool);
            });
        // Each child's accumulators: consecutive ranges.
        let children = root.children.clone();
        let mut shares = Vec::with_capacity(children.len());
        let mut rest = acc;
        for c in children.clone() {
            let (mine, r) = rest.split_at_mut(tree.nodes[c as usize].query_count());
            shares.push(mine);
            rest = r;
        }
        // Per child, its pieces' lists (their chunks given back once the
        // child's share is split).
        let mut split: Vec<Vec<Chunked>> = (0..k).map(|_| Vec::with_capacity(self.pieces.len())).collect();
        for lists in &mut self.pieces {
            for (c, l) in lists.drain(..).enumerate() {
                split[c].push(l);
            }
        }
        self.parts.resize_with(children.len(), Part::default);
        let mut stats = self
            .parts
            .par_iter_mut()
            .zip(children)
            .zip(shares)
            .zip(split)
            .map(|(((part, child), share), lists)| {
                let mut stats = LeafStats::default();
                frontier(ctx, child, lists, job_photons, pool, &mut stats, &mut part.jobs);
                let first = tree.nodes[child as usize].queries.start as usize;
                stats.merge(&run_jobs(ctx, part, share, first));
                part.recycle(pool);
                stats
            })
            .reduce(LeafStats::default, |mut a, b| {
                a.merge(&b);
                a
            });
        stats.nodes += 1;
        stats
    }
}

impl Part {
    /// Gives the jobs' chunks back.
    fn recycle(&mut self, pool: &ChunkPool) {
        for mut j in self.jobs.drain(..) {
            j.list.release(pool);
        }
    }
}

/// Splits a share of a block of `nodes[index]`, given as consecutive
/// lists, down to the jobs: subtrees whose share is at most `job_photons`
/// records (or that stop there), appended in tree order (their query
/// ranges ascending). A job keeps the chunks its parent's split wrote (no
/// copy), and each chunk of a list being split goes back to the pool as
/// soon as it has been read, so that its children's lists reuse it: a
/// block's lists hold about one block's records at any time.
fn frontier<L: Accumulate>(
    ctx: &Context<'_, L>,
    index: u32,
    lists: Vec<Chunked>,
    job_photons: usize,
    pool: &ChunkPool,
    stats: &mut LeafStats,
    jobs: &mut Vec<Job>,
) {
    let len: usize = lists.iter().map(|l| l.len).sum();
    if len == 0 {
        for mut l in lists {
            l.release(pool);
        }
        return;
    }
    let node = &ctx.tree.nodes[index as usize];
    if len <= job_photons || stops(node, len) {
        let mut list = Chunked::default();
        for l in lists {
            list.chunks.extend(l.chunks);
            list.len += l.len;
        }
        jobs.push(Job { node: index, list });
        return;
    }
    stats.nodes += 1;
    stats.max_depth = stats.max_depth.max(node.depth);
    let mut children: Vec<Chunked> = node.children.clone().map(|_| Chunked::default()).collect();
    for mut l in lists {
        for (chunk, n) in l.chunks.drain(..) {
            split_into_chunked(ctx.tree, index, &[&chunk[..n]], |_, r| *r, &mut children, pool);
            pool.give(std::iter::once(chunk));
        }
    }
    for (c, list) in node.children.clone().zip(children) {
        frontier(ctx, c, vec![list], job_photons, pool, stats, jobs);
    }
}

/// Runs a part's jobs in parallel; `acc` holds the accumulators of the
/// queries from tree position `first` on, in tree order.
fn run_jobs<L: Accumulate>(
    ctx: &Context<'_, L>,
    part: &mut Part,
    acc: &mut [L::Acc],
    first: usize,
) -> LeafStats {
    use rayon::prelude::*;
    // Each job's accumulators: disjoint ranges, in order.
    let mut work = Vec::with_capacity(part.jobs.len());
    let mut rest = acc;
    let mut at = first;
    for job in &mut part.jobs {
        let q = &ctx.tree.nodes[job.node as usize].queries;
        let (_, r) = rest.split_at_mut(q.start as usize - at);
        let (mine, r) = r.split_at_mut((q.end - q.start) as usize);
        rest = r;
        at = q.end as usize;
        work.push((job, mine));
    }
    let run = |(job, mine): (&mut Job, &mut [L::Acc])| {
        SCRATCH.with(|s| {
            let s = &mut *s.borrow_mut();
            // The records carry their places in the job's list from here
            // on (the leaves' per-photon arrays are the job's size, not the
            // block's), the photon indices kept in the map.
            s.map.clear();
            for (chunk, n) in &mut job.list.chunks {
                for r in &mut chunk[..*n] {
                    s.map.push(r[3].to_bits());
                    r[3] = f32::from_bits(s.map.len() as u32 - 1);
                }
            }
            ctx.leaf.start(s.map.len());
            let pieces: Vec<&[Record]> = job.list.pieces().collect();
            let Scratch { levels, map } = s;
            let stats = descend(ctx, job.node, &pieces, mine, levels, map);
            let node = &ctx.tree.nodes[job.node as usize];
            let q = node.queries.start as usize..node.queries.end as usize;
            ctx.leaf.finish(q.start, &ctx.tree.queries[q], mine);
            stats
        })
    };
    if work.len() == 1 {
        return work.into_iter().map(run).next().unwrap_or_default();
    }
    work.into_par_iter()
        .map(run)
        .reduce(LeafStats::default, |mut a, b| {
            a.merge(&b);
            a
        })
}

/// Whether a node's share of a block stops at it: a leaf, or a node whose
/// share is so small that testing it against all the node's queries costs
/// less than pushing it down.
fn stops(node: &Node, len: usize) -> bool {
    node.is_leaf() || len * node.query_count() <= EARLY_LEAF_PAIRS
}

/// Up to four boxes as the lanes of SIMD vectors (lane `k` box `k`; lanes
/// past the boxes empty), to test a record against all of them at once.
struct Lanes {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
}

impl Lanes {
    fn of(boxes: &[Reach]) -> Self {
        let mut lo = [[f32::INFINITY; 4]; 3];
        let mut hi = [[f32::NEG_INFINITY; 4]; 3];
        for (k, b) in boxes.iter().enumerate() {
            let (min, max) = b.corners();
            for a in 0..3 {
                lo[a][k] = min[a];
                hi[a][k] = max[a];
            }
        }
        Self {
            lo: lo.map(Vec4::from_array),
            hi: hi.map(Vec4::from_array),
        }
    }

    /// Bit `k`: whether the record lies in box `k` (closed, as
    /// [`Reach::contains`]).
    #[inline(always)]
    fn mask(&self, r: &Record) -> u32 {
        let (x, y, z) = (Vec4::splat(r[0]), Vec4::splat(r[1]), Vec4::splat(r[2]));
        let m = x.cmpge(self.lo[0])
            & x.cmple(self.hi[0])
            & y.cmpge(self.lo[1])
            & y.cmple(self.hi[1])
            & z.cmpge(self.lo[2])
            & z.cmple(self.hi[2]);
        m.bitmask()
    }
}

/// Writes to `out[k]` the records of `pieces` (one after the other) inside
/// `boxes[k]`, in order; `record(i, item)` is the record of the `i`-th item
/// of its piece. Branch-free within a run of [`SPLIT_RUN`] records: every
/// record is stored at each list's running end, which advances past those
/// kept (the write positions stay in registers). Before each run the lists
/// grow to hold it, so a list's buffer is touched only about as far as it
/// keeps records (resident memory follows what the lists hold, not the room
/// a list could need).
fn split<const K: usize, T>(
    pieces: &[&[T]],
    record: impl Fn(usize, &T) -> Record,
    boxes: &[Reach],
    out: &mut [List],
) {
    let lanes = Lanes::of(boxes);
    let out: &mut [List; K] = out.try_into().expect("K lists");
    let mut w = [0usize; K];
    for items in pieces {
        for (c, run) in items.chunks(SPLIT_RUN).enumerate() {
            for (o, &w) in out.iter_mut().zip(&w) {
                let need = w + run.len();
                if o.buf.len() < need {
                    o.buf.resize(need, [0.0; 4]);
                }
            }
            let bufs: [&mut [Record]; K] = out.each_mut().map(|o| &mut o.buf[..]);
            for (j, item) in run.iter().enumerate() {
                let r = record(c * SPLIT_RUN + j, item);
                let m = lanes.mask(&r);
                for k in 0..K {
                    bufs[k][w[k]] = r;
                    w[k] += ((m >> k) & 1) as usize;
                }
            }
        }
    }
    for (o, w) in out.iter_mut().zip(w) {
        o.len = w;
    }
}

/// [`split`] into block-level lists: before each run of [`SPLIT_RUN`]
/// records every list's last chunk has room for the whole run (a chunk
/// holding [`CHUNK`] or more is closed and a new one started), so the run
/// is written branch-free as in [`split`].
fn split_chunked<const K: usize, T>(
    pieces: &[&[T]],
    record: impl Fn(usize, &T) -> Record,
    boxes: &[Reach],
    out: &mut [Chunked],
    pool: &ChunkPool,
) {
    let lanes = Lanes::of(boxes);
    let out: &mut [Chunked; K] = out.try_into().expect("K lists");
    for items in pieces {
        for (c, run) in items.chunks(SPLIT_RUN).enumerate() {
            let mut rooms = out.each_mut().map(|o| o.room(pool));
            let mut w = [0usize; K];
            for (w, r) in w.iter_mut().zip(&rooms) {
                *w = *r.1;
            }
            for (j, item) in run.iter().enumerate() {
                let r = record(c * SPLIT_RUN + j, item);
                let m = lanes.mask(&r);
                for k in 0..K {
                    rooms[k].0[w[k]] = r;
                    w[k] += ((m >> k) & 1) as usize;
                }
            }
            let mut added = [0usize; K];
            for ((r, &w), a) in rooms.iter_mut().zip(&w).zip(&mut added) {
                *a = w - *r.1;
                *r.1 = w;
            }
            for (o, a) in out.iter_mut().zip(added) {
                o.len += a;
            }
        }
    }
}

/// [`split_into`] to block-level lists.
fn split_into_chunked<T>(
    tree: &Tree,
    index: u32,
    pieces: &[&[T]],
    record: impl Fn(usize, &T) -> Record + Copy,
    lists: &mut [Chunked],
    pool: &ChunkPool,
) {
    let node = &tree.nodes[index as usize];
    let children = &tree.nodes[node.children.start as usize..node.children.end as usize];
    let mut reaches = [Reach::of(&Aabb::EMPTY); MAX_CHILDREN];
    for (r, c) in reaches.iter_mut().zip(children) {
        *r = c.reach;
    }
    match children.len() {
        2 => split_chunked::<2, T>(pieces, record, &reaches[..2], &mut lists[..2], pool),
        3 => split_chunked::<3, T>(pieces, record, &reaches[..3], &mut lists[..3], pool),
        4 => split_chunked::<4, T>(pieces, record, &reaches[..4], &mut lists[..4], pool),
        _ => unreachable!("a node has at most {MAX_CHILDREN} children"),
    }
}

/// Records split between two checks of the lists' room (see [`split`]).
const SPLIT_RUN: usize = 256;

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

/// Writes to `lists[c]` the items of `pieces` (through `record`, see
/// [`split`]) inside child `c`'s reach of `nodes[index]` (not a leaf).
fn split_into<T>(
    tree: &Tree,
    index: u32,
    pieces: &[&[T]],
    record: impl Fn(usize, &T) -> Record + Copy,
    lists: &mut Vec<List>,
) {
    let node = &tree.nodes[index as usize];
    let children = &tree.nodes[node.children.start as usize..node.children.end as usize];
    let k = children.len();
    let mut reaches = [Reach::of(&Aabb::EMPTY); MAX_CHILDREN];
    for (r, c) in reaches.iter_mut().zip(children) {
        *r = c.reach;
    }
    if lists.len() < k {
        lists.resize_with(k, List::default);
    }
    match k {
        2 => split::<2, T>(pieces, record, &reaches[..2], &mut lists[..2]),
        3 => split::<3, T>(pieces, record, &reaches[..3], &mut lists[..3]),
        4 => split::<4, T>(pieces, record, &reaches[..4], &mut lists[..4]),
        _ => unreachable!("a node has at most {MAX_CHILDREN} children"),
    }
}

/// Pushes one block's photons within `nodes[index]`'s reach (`list`) down
/// its subtree, sequentially; `acc` are the accumulators of the node's
/// queries.
fn descend<L: Accumulate>(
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The build's branch-free partition puts the same queries on each side
    /// as the index partition every other form uses (median fallback
    /// included), and its boxes are those of the two sides.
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
                    .map(|(i, &p)| Item { p, q: i as u32 })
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
