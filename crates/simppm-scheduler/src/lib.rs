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

/// The photons in range of each query ([`search_pairs`]), in the layout of
/// a sparse matrix's rows: query `i`'s photon indices are
/// `photons[offsets[i] as usize..offsets[i + 1] as usize]`, in ascending
/// order (the order of [`simppm_search::pairs`] and of the CPU searches'
/// sums).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BfsPairs {
    /// Per query where its photons start, and the total last.
    pub offsets: Vec<u32>,
    /// Photon indices.
    pub photons: Vec<u32>,
    /// The counters of the search (as [`search`]'s).
    pub stats: SearchStats,
}

/// The photons in range of every query (within its own radius), by the
/// breadth-first search on `backend`: a [`search`] counts each query's
/// pairs, then the radiance kernel's [`simppm_search::twins::bfs::mode::PAIRS`]
/// lists them, the queries cut into runs whose pairs fit one binding of
/// the device (a query's photons do not depend on the other queries).
/// What vertex merging weighs on the host (`simppm` `--integrator vcm`).
pub fn search_pairs<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> Result<BfsPairs, B::Error> {
    let counted = search(backend, queries, photons, params)?;
    let mut offsets = Vec::with_capacity(queries.len() + 1);
    let mut total = 0u32;
    for &h in &counted.hits {
        offsets.push(total);
        total += h;
    }
    offsets.push(total);
    let mut out = BfsPairs {
        offsets,
        photons: Vec::with_capacity(total as usize),
        stats: counted.stats,
    };
    let max_words = (backend.max_buffer_bytes() / 4).max(64);
    let q_group = usize::try_from(max_words / QUERY_ELEMENT_WORDS as u64).unwrap_or(usize::MAX);
    let mut a = 0;
    while a < queries.len() {
        // The longest run from `a` within one query group whose pairs fit
        // one binding (one query at least).
        let mut b = a + 1;
        while b < queries.len()
            && b - a < q_group
            && u64::from(out.offsets[b + 1] - out.offsets[a]) <= max_words
        {
            b += 1;
        }
        let base = out.offsets[a];
        let local: Vec<u32> = out.offsets[a..=b].iter().map(|o| o - base).collect();
        // A query alone whose pairs exceed one binding is listed in
        // windows of a binding each.
        let n = local[b - a];
        let step = u32::try_from(max_words).unwrap_or(u32::MAX);
        let mut start = 0u32;
        loop {
            let window = (
                start,
                if b - a == 1 {
                    start.saturating_add(step)
                } else {
                    u32::MAX
                },
            );
            let (_, listed) = search_with(
                backend,
                &queries[a..b],
                None,
                photons,
                params,
                None,
                Some((&local, window)),
            )?;
            out.photons.extend(listed);
            start = window.1;
            if start >= n {
                break;
            }
        }
        a = b;
    }
    Ok(out)
}

/// The breadth-first search of every query against every photon on
/// `backend`.
pub fn search<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> Result<BfsOutput, B::Error> {
    Ok(search_with(backend, queries, None, photons, params, None, None)?.0)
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
    Ok(search_with(backend, queries, None, photons, params, Some(observer), None)?.0)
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
    Ok(search_with(backend, queries, Some(lobes), photons, params, None, None)?.0)
}

/// The words a listing pass writes: its queries' pairs (`offsets`, the
/// total last) within `window`, which is everything but for a query alone.
fn listed_words((offsets, (lo, hi)): (&[u32], (u32, u32)), queries: usize) -> usize {
    let total = offsets[queries];
    (total.min(hi).saturating_sub(lo)) as usize
}

/// The search of [`search`], [`search_weighted`] and (with `list`, the
/// queries' offsets into the pairs, the total last, and the window of
/// each query's pairs to list; one query group) [`search_pairs`]'s
/// listing pass, whose pairs it returns.
fn search_with<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    lobes: Option<&[Lobe]>,
    photons: &[Photon],
    params: &BfsParams,
    mut observer: Option<&mut dyn FnMut(Snapshot<'_>)>,
    list: Option<(&[u32], (u32, u32))>,
) -> Result<(BfsOutput, Vec<u32>), B::Error> {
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
        return Ok((out, Vec::new()));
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
            pair_offsets: backend.upload("pair offsets", list.map_or(&[0; 4], |l| l.0))?,
            pairs: backend.alloc("pairs", list.map_or(1, |l| listed_words(l, qs.len())).max(1))?,
            list: list.is_some(),
            window: list.map_or((0, 0), |l| l.1),
        };
        // Listing: each photon group's photon indices are the group's own;
        // what each query listed in it lies between its counts before and
        // after the group, and is rebased at the end.
        let mut listed_in = Vec::new();
        for (h, ps) in photons.chunks(p_group).enumerate() {
            sched.query_base = base;
            sched.photon_base = h * p_group;
            if queries.len() > q_group || photons.len() > p_group {
                out.groups += 1;
            }
            search_group(backend, qs, ps, &acc, &mut sched, &mut out, &mut observer)?;
            if list.is_some() && photons.len() > p_group {
                listed_in.push(backend.read(&acc.hits, 0, qs.len())?);
            }
        }
        if let Some(l @ (offsets, (lo, _))) = list {
            assert_eq!(qs.len(), queries.len(), "a listing pass is one query group");
            let mut pairs = backend.read(&acc.pairs, 0, listed_words(l, qs.len()))?;
            let mut before = vec![0u32; qs.len()];
            for (h, after) in listed_in.iter().enumerate() {
                let shift = (h * p_group) as u32;
                for i in 0..qs.len() {
                    // Those of the query's pairs numbered before[i] ..
                    // after[i] that the window holds.
                    let (from, to) = (before[i].max(lo), after[i].min(l.1 .1));
                    let o = offsets[i] as usize;
                    for k in from..to.max(from) {
                        pairs[o + (k - lo) as usize] += shift;
                    }
                }
                before.clone_from(after);
            }
            return Ok((out, pairs));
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
    Ok((out, Vec::new()))
}
