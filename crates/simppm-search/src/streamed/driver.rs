//! The driver: [`search`] builds the tree, then runs the blocks in photon
//! order; each block is split among the threads into the root's children,
//! each child's share split down to its jobs ([`frontier`]) and the jobs run
//! in parallel ([`run_jobs`]).

use super::leaves::{descend, stops, Scratch, SCRATCH};
use super::lists::{ChunkPool, Chunked};
use super::split::{split_chunked, split_into_chunked};
use super::tree::Tree;
use super::{Accumulate, Context, Record};
use crate::{LeafStats, Photon, Query, SearchParams, SearchStats};

/// Jobs per thread per block: a block's work is cut into subtrees of at
/// most `block / (JOBS_PER_THREAD · threads)` photons, shared out by rayon.
const JOBS_PER_THREAD: usize = 8;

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
