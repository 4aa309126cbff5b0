//! The breadth-first form of the simultaneous search, scheduled from the
//! host: the node queue and the backend trait.
//!
//! Each level runs the kernels of [`simppm_search::twins::bfs`] over all active nodes at
//! once. A node's queries and photons are contiguous ranges of flat element
//! buffers, so the per-element kernels cut every node into tiles of WG
//! elements: one huge node (the root) fills every workgroup, and segmented
//! scans carry each node across the tiles it spans (this is the chunking of
//! large nodes). Leaves are cut into chunks of WG queries (work items) for
//! the radiance kernel.
//!
//! Between levels the host reads back six counters ([`simppm_search::twins::bfs::column`]
//! totals) and nothing else: they size the next level's buffers. When the
//! next level would not fit the memory budget, the frontier is split into
//! two batches of nodes that are searched one after the other (depth first
//! over batches); a single node that alone cannot fit turns its children
//! into leaves. Either way the answer is the same.
//!
//! The same schedule runs on every [`Backend`]: [`CpuBackend`] (the kernels'
//! CPU twins) here, and the Vulkan backend in `simppm-vulkan`.
//!
//! The crate in files by role: [`kernels`] (the level kernel table),
//! [`backend`] (the device trait), `queue` (the node queue and batching),
//! `levels` (one level's steps), [`observe`] (test observers), [`cpu`] (the
//! CPU backend).

pub mod backend;
pub mod cpu;
pub mod kernels;
mod levels;
pub mod observe;
mod queue;
#[cfg(test)]
mod tests;

pub use backend::Backend;
pub use cpu::CpuBackend;
pub use kernels::{LevelKernel, ELEMENT_WORKGROUP, RADIANCE_PHOTONS, RADIANCE_WORKGROUP};
pub use observe::Snapshot;

use levels::*;
use queue::search_group;
use simppm_search::lobe::{self, Lobe};
use simppm_search::twins::bfs::{PHOTON_ELEMENT_WORDS, QUERY_ELEMENT_WORDS};
use simppm_search::{Photon, Query, SearchParams, SearchStats};

/// Parameters of a breadth-first search.
#[derive(Clone, Debug, PartialEq)]
pub struct BfsParams {
    /// Radius, leaf size and stall rule (the same terminate rule as the
    /// recursive search; `parallel_min_queries` is not used).
    pub search: SearchParams,
    /// Bytes of device buffers the search may hold at once; `None` takes the
    /// backend's default.
    pub memory_budget: Option<u64>,
}

impl BfsParams {
    /// Default tuning for `radius`.
    pub fn new(radius: f32) -> Self {
        Self {
            search: SearchParams::new(radius),
            memory_budget: None,
        }
    }
}

/// The result of a breadth-first search.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BfsOutput {
    /// Per-query radiance, in query order.
    pub radiance: Vec<[f32; 3]>,
    /// Per-query photons in range.
    pub hits: Vec<u32>,
    /// Counters (`nodes` counts active nodes and leaves over all levels).
    pub stats: SearchStats,
    /// Levels run (batches of one level count once each).
    pub levels: u32,
    /// Times a frontier was split into batches to fit the budget.
    pub batches: u32,
    /// Times a single node's children were made leaves to fit the budget.
    pub forced_leaves: u32,
    /// (query group, photon group) searches run because the inputs exceed
    /// one binding of the device (0 when they fit).
    pub groups: u32,
    /// Most bytes of search buffers held at once (the schedule's own count).
    pub peak_bytes: u64,
}

/// The breadth-first search of every query against every photon on
/// `backend`.
pub fn search<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> Result<BfsOutput, B::Error> {
    search_with(backend, queries, None, photons, params, None)
}

/// [`search`] with an observer that receives every buffer of every level,
/// read back between the steps (slow: for the conformance tests that compare
/// backends level by level).
pub fn search_observed<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
    observer: &mut dyn FnMut(Snapshot<'_>),
) -> Result<BfsOutput, B::Error> {
    search_with(backend, queries, None, photons, params, Some(observer))
}

/// [`search`] for glossy query locations: query `i` weighs each photon in
/// range by its BSDF `lobes[i]` in the leaves ([`simppm_search::lobe`]:
/// the radiance kernel's [`simppm_search::twins::bfs::mode::WEIGHTED`]), the sums those of
/// [`simppm_search::weighted_radiance`] with [`Lobe::weight`]. The lobe
/// records ([`simppm_search::lobe::WORDS`] words a query) stay on the
/// device for the whole search, outside the memory budget's frontiers
/// like the query normals.
///
/// # Panics
/// If `lobes` and `queries` differ in length.
pub fn search_weighted<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    lobes: &[Lobe],
    photons: &[Photon],
    params: &BfsParams,
) -> Result<BfsOutput, B::Error> {
    assert_eq!(queries.len(), lobes.len(), "one lobe per glossy query");
    search_with(backend, queries, Some(lobes), photons, params, None)
}

fn search_with<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    lobes: Option<&[Lobe]>,
    photons: &[Photon],
    params: &BfsParams,
    mut observer: Option<&mut dyn FnMut(Snapshot<'_>)>,
) -> Result<BfsOutput, B::Error> {
    let r = params.search.radius;
    let mut out = BfsOutput {
        radiance: vec![[0.0; 3]; queries.len()],
        hits: vec![0; queries.len()],
        stats: SearchStats {
            queries: queries.len() as u64,
            photons: photons.len() as u64,
            ..SearchStats::default()
        },
        ..BfsOutput::default()
    };
    if queries.is_empty() || photons.is_empty() || !(r > 0.0 && r.is_finite()) {
        return Ok(out);
    }
    let max_words = (backend.max_buffer_bytes() / 4).max(64);
    // Groups that keep every binding within the device's limit: queries
    // (at most 4 words each in any buffer) and photons (a node's children
    // hold at most twice its photons, 4 words each). Each query's answer is
    // independent of the other queries, and a query sums its photons in
    // ascending index order across photon groups as within one (its sum
    // carries over), so groups change no bit of the result.
    let query_words = if lobes.is_some() {
        QUERY_ELEMENT_WORDS.max(lobe::WORDS)
    } else {
        QUERY_ELEMENT_WORDS
    };
    let q_group = usize::try_from(max_words / query_words as u64).unwrap_or(usize::MAX);
    let p_group = usize::try_from(max_words / (2 * PHOTON_ELEMENT_WORDS as u64)).unwrap_or(usize::MAX);
    let mut sched = Schedule {
        budget: params.memory_budget.unwrap_or_else(|| backend.default_budget()),
        max_words,
        r,
        search: &params.search,
        step: 0,
        query_base: 0,
        photon_base: 0,
    };
    let flat = |f: &dyn Fn(usize) -> [u32; 4], n: usize| -> Vec<u32> { (0..n).flat_map(f).collect() };
    for (g, qs) in queries.chunks(q_group).enumerate() {
        let base = g * q_group;
        let acc = Accumulators {
            q_normal: backend.upload(
                "query normals",
                &flat(&|i| to_words(qs[i].normal, qs[i].depth_limit), qs.len()),
            )?,
            // Each query's flux sum starts at zero beside its own radius
            // (the fourth word, which the radiance kernel reads).
            sums: backend.upload(
                "flux sums",
                &flat(&|i| [0, 0, 0, qs[i].radius.to_bits()], qs.len()),
            )?,
            hits: backend.upload("hits", &vec![0u32; qs.len()])?,
            tested: backend.upload("pairs tested", &vec![0u32; qs.len()])?,
            lobes: match lobes {
                Some(l) => backend.upload("lobes", lobe::words(&l[base..base + qs.len()]))?,
                None => backend.upload("lobes (none)", &[0u32; 4])?,
            },
            weighted: lobes.is_some(),
        };
        for (h, ps) in photons.chunks(p_group).enumerate() {
            sched.query_base = base;
            sched.photon_base = h * p_group;
            if queries.len() > q_group || photons.len() > p_group {
                out.groups += 1;
            }
            search_group(backend, qs, ps, &acc, &mut sched, &mut out, &mut observer)?;
        }
        let sums = backend.read(&acc.sums, 0, 4 * qs.len())?;
        let hits = backend.read(&acc.hits, 0, qs.len())?;
        let tested = backend.read(&acc.tested, 0, qs.len())?;
        for (i, q) in qs.iter().enumerate() {
            let f = |k: usize| f32::from_bits(sums[4 * i + k]);
            out.radiance[base + i] = simppm_search::radiance_of(q, [f(0), f(1), f(2)]);
            out.hits[base + i] = hits[i];
            out.stats.pairs_in_range += u64::from(hits[i]);
            out.stats.pairs_tested += u64::from(tested[i]);
        }
    }
    Ok(out)
}
