//! Simultaneous hierarchical range search for progressive photon mapping.
//!
//! All query locations of a pass are searched at once by divide and conquer
//! over an implicit hierarchy (Algorithm 1 of the seed paper): photons are
//! clipped to each query set's box grown by the largest radius in it (every
//! query carries its own, [`Query::radius`]), the set is split by a
//! plane, photons within reach of both halves are replicated, and the leaves
//! are brute-forced. Nothing in this crate knows about the renderer: it works
//! on the flat [`Query`] and [`Photon`] arrays that the Vulkan search reads.
//!
//! - [`radiance`] / [`pairs`]: the recursive search (reference and fast CPU
//!   path), parallel with rayon near the root.
//! - [`brute_force_radiance`] / [`brute_force_pairs`]: the oracle.

pub mod dump;
mod geometry;
mod layout;
pub mod lobe;
#[cfg(feature = "peers")]
pub mod peers;
mod photons;
mod recursive;
mod streamed;
pub mod twins;

pub use geometry::Aabb;
pub use layout::{
    accepts, accepts_parts, decode_normal, distance_squared, encode_normal, in_range, Photon, Query,
    NORMAL_COS2_MIN,
};

use photons::LeafPhotons;
use recursive::Leaf;
use std::f32::consts::PI;
use streamed::Accumulate;

/// Tuning of the recursive search.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchParams {
    /// The largest search radius of the queries, in scene units (each query
    /// searches with its own, [`Query::radius`]; a pass of one global radius
    /// gives every query this one). The whole-pass and breadth-first forms
    /// grow every query box by it and scale the leaf extent by it; the
    /// streamed form grows each node's box by the largest radius of its own
    /// queries. A query whose radius exceeds it may miss photons in range
    /// in the whole-pass and breadth-first forms.
    pub radius: f32,
    /// Terminate: a node with at most this many queries is a leaf when its
    /// query box is no wider than [`Self::leaf_extent`] radii...
    pub leaf_queries: usize,
    /// ...so that when the radius is small against the spacing of the
    /// queries (late passes, many photons), splitting goes on: a leaf of
    /// `leaf_queries` queries spread over many radii would test far more
    /// pairs than it finds in range. A node of one query has no extent and
    /// is always a leaf.
    pub leaf_extent: f32,
    /// Terminate: a node becomes a leaf once this many levels in a row have
    /// shed no photon (splitting has stopped paying off).
    pub stall_levels: u32,
    /// Nodes with at least this many queries run their two halves in
    /// parallel (the whole-pass form).
    pub parallel_min_queries: usize,
    /// Photons per block of the streamed form ([`radiance`]): its memory is
    /// about this many 16-byte records per level of the current path.
    pub block_photons: usize,
}

impl SearchParams {
    /// The widest query box of a leaf, in scene units: `leaf_extent · radius`
    /// in f32, as every search form computes it.
    pub fn leaf_extent_limit(&self) -> f32 {
        self.leaf_extent * self.radius
    }

    /// Default tuning for radius `radius`.
    pub fn new(radius: f32) -> Self {
        Self {
            radius,
            leaf_queries: 16,
            leaf_extent: 1.25,
            stall_levels: 3,
            parallel_min_queries: 1024,
            block_photons: streamed::BLOCK,
        }
    }
}

/// Statistics of one search.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SearchStats {
    /// Query locations searched.
    pub queries: u64,
    /// Photons searched.
    pub photons: u64,
    /// (query, photon) pairs whose distance was computed.
    pub pairs_tested: u64,
    /// Pairs closer than their query's radius.
    pub pairs_in_range: u64,
    /// Nodes of the implicit hierarchy visited (with a non-empty photon set).
    pub nodes: u64,
    /// Leaves brute-forced.
    pub leaves: u64,
    /// Deepest level reached (the root is level 0).
    pub max_depth: u32,
    /// Photon references summed over all leaves.
    pub leaf_photons: u64,
}

impl SearchStats {
    /// Photon replication factor: photon references held by the leaves per
    /// photon searched (can be below 1 when most photons lie out of reach of
    /// every query).
    pub fn replication(&self) -> f64 {
        if self.photons == 0 {
            0.0
        } else {
            self.leaf_photons as f64 / self.photons as f64
        }
    }

    /// Pairs tested per pair in range (1 is ideal).
    pub fn tests_per_hit(&self) -> f64 {
        if self.pairs_in_range == 0 {
            0.0
        } else {
            self.pairs_tested as f64 / self.pairs_in_range as f64
        }
    }

    /// Adds the counts of another search (of other queries or photons):
    /// totals, and the deeper of the two depths.
    pub fn add(&mut self, other: &SearchStats) {
        self.queries += other.queries;
        self.photons += other.photons;
        self.pairs_tested += other.pairs_tested;
        self.pairs_in_range += other.pairs_in_range;
        self.nodes += other.nodes;
        self.leaves += other.leaves;
        self.max_depth = self.max_depth.max(other.max_depth);
        self.leaf_photons += other.leaf_photons;
    }

    fn absorb(&mut self, s: &LeafStats) {
        self.pairs_tested += s.pairs_tested;
        self.pairs_in_range += s.pairs_in_range;
        self.nodes += s.nodes;
        self.leaves += s.leaves;
        self.max_depth = self.max_depth.max(s.max_depth);
        self.leaf_photons += s.leaf_photons;
    }
}

/// Counters gathered while recursing, merged up the tree.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LeafStats {
    pub pairs_tested: u64,
    pub pairs_in_range: u64,
    pub nodes: u64,
    pub leaves: u64,
    pub max_depth: u32,
    pub leaf_photons: u64,
}

impl LeafStats {
    fn merge(&mut self, o: &LeafStats) {
        self.pairs_tested += o.pairs_tested;
        self.pairs_in_range += o.pairs_in_range;
        self.nodes += o.nodes;
        self.leaves += o.leaves;
        self.max_depth = self.max_depth.max(o.max_depth);
        self.leaf_photons += o.leaf_photons;
    }
}

/// The density estimate's normalisation `1 / (π r²)` for radius `r`.
pub fn kernel_normalization(radius: f32) -> f32 {
    1.0 / (PI * radius * radius)
}

/// The normalisation of query `q`'s estimate: [`kernel_normalization`] of
/// its own radius, or 0 for a radius that finds nothing or everything
/// (not positive, or its square not finite), so that such a query's
/// radiance is 0 rather than not a number.
#[inline]
pub fn query_normalization(q: &Query) -> f32 {
    let r2 = q.radius_squared();
    if r2 > 0.0 && r2.is_finite() {
        kernel_normalization(q.radius)
    } else {
        0.0
    }
}

/// Sums the flux of every photon in range of `q` that it accepts
/// ([`accepts`]), in the order given, returning the sum and the number of
/// photons in range.
#[inline]
fn gather(q: &Query, photons: &[Photon], order: impl Iterator<Item = u32>) -> ([f32; 3], u64) {
    let mut sum = [0.0f32; 3];
    let mut hits = 0u64;
    for p in order {
        let p = &photons[p as usize];
        if in_range(q, p) {
            hits += 1;
            if accepts(q, p) {
                sum[0] += p.flux[0];
                sum[1] += p.flux[1];
                sum[2] += p.flux[2];
            }
        }
    }
    (sum, hits)
}

/// The radiance estimate of `q` from its summed flux and its own kernel
/// normalisation ([`query_normalization`]): every search form ends with it,
/// so they agree bit for bit.
#[inline]
pub fn radiance_of(q: &Query, flux: [f32; 3]) -> [f32; 3] {
    let norm = query_normalization(q);
    [
        q.filter[0] * flux[0] * norm,
        q.filter[1] * flux[1] * norm,
        q.filter[2] * flux[2] * norm,
    ]
}

struct RadianceLeaf<'a> {
    queries: &'a [Query],
    photons: &'a [Photon],
}

impl<'a> RadianceLeaf<'a> {
    fn new(queries: &'a [Query], photons: &'a [Photon]) -> Self {
        Self { queries, photons }
    }
}

impl RadianceLeaf<'_> {
    /// Adds to each of the leaf's queries' flux sums (`sums`, at the
    /// positions of `queries`) the flux of the leaf photons in range that it
    /// accepts, in photon order.
    fn add_flux<'q>(
        &self,
        queries: impl ExactSizeIterator<Item = &'q Query> + Clone,
        sums: &mut [[f32; 3]],
        leaf: &LeafPhotons,
        stats: &mut LeafStats,
    ) {
        let photons = leaf.indices();
        let n = queries.len();
        // Three phases. (1) Every query's leaf photons in range, one list
        // after the other. (2) The direction, decoded normal, depth and
        // flux of each leaf photon in range of any query, gathered once,
        // in ascending order: a photon is typically in range of several of
        // the leaf's queries, the gather by index is a cache miss, and most
        // of a sparse leaf's photons are in range of none (late passes: 1
        // hit per 10-60 photons tested); a loop of nothing but those loads
        // keeps many misses in flight (gathering at a query's first hit
        // waited on each: half of the leaf's time). (3) Each query's sum
        // over its list, in photon order. (Measured alternatives: a
        // spatial order of this data costs more per search than it saves
        // late in a render; a branch-free lane loop is slower than visiting
        // the hits.)
        LEAF_SCRATCH.with(|scratch| {
            let scratch = &mut *scratch.borrow_mut();
            let LeafScratch {
                shading,
                slot,
                hits,
                ends,
            } = scratch;
            ends.clear();
            let w = leaf.hits_of_all(queries.clone(), hits, 0, ends);
            slot.clear();
            slot.resize(photons.len(), u32::MAX);
            for &k in &hits[..w] {
                slot[k as usize] = 0;
            }
            shading.clear();
            for (s, &i) in slot.iter_mut().zip(photons) {
                if *s == 0 {
                    *s = shading.len() as u32;
                    let p = &self.photons[i as usize];
                    shading.push(Shading {
                        direction: p.direction,
                        normal: decode_normal(p.normal),
                        depth: p.depth,
                        flux: p.flux,
                    });
                }
            }
            let mut start = 0usize;
            for ((q, flux), &end) in queries.zip(sums.iter_mut()).zip(ends.iter()) {
                // Same order and arithmetic as `gather` (and `accepts`):
                // bit-identical sums.
                for &k in &hits[start..end as usize] {
                    let p = &shading[slot[k as usize] as usize];
                    if accepts_parts(q.normal, q.depth_limit, p.direction, p.normal, p.depth) {
                        flux[0] += p.flux[0];
                        flux[1] += p.flux[1];
                        flux[2] += p.flux[2];
                    }
                }
                start = end as usize;
            }
            stats.pairs_in_range += w as u64;
        });
        stats.pairs_tested += (n * photons.len()) as u64;
    }
}

impl Leaf for RadianceLeaf<'_> {
    type Out = [f32; 3];
    fn run(&self, queries: &[u32], out: &mut [[f32; 3]], leaf: &LeafPhotons, stats: &mut LeafStats) {
        out.fill([0.0; 3]);
        let qs = queries.iter().map(|&i| &self.queries[i as usize]);
        self.add_flux(qs, out, leaf, stats);
        for (qi, o) in queries.iter().zip(out.iter_mut()) {
            *o = radiance_of(&self.queries[*qi as usize], *o);
        }
    }
}

impl Accumulate for RadianceLeaf<'_> {
    type Acc = [f32; 3];

    /// Finds the leaf's pairs in range and notes which photons' shading
    /// they need; the loads and the sums wait for [`Self::finish`] (see
    /// [`Batch`]).
    fn run(
        &self,
        first: usize,
        queries: &[Query],
        _acc: &mut [[f32; 3]],
        leaf: &LeafPhotons,
        stats: &mut LeafStats,
    ) {
        let photons = leaf.indices();
        BATCH.with(|batch| {
            let b = &mut *batch.borrow_mut();
            let h0 = b.hits_len;
            let ends_at = b.ends.len();
            let w = leaf.hits_of_all(queries.iter(), &mut b.hits, h0, &mut b.ends);
            if w == h0 {
                b.ends.truncate(ends_at);
                return;
            }
            // Each leaf photon in range of any query, its hits renumbered
            // to its place among the batch's loads: a photon that another
            // of the job's leaves needed already keeps that place (the
            // leaves of a job are neighbours, so their reaches share
            // photons: on cornell-box ×1 this halves the loads).
            b.slot.clear();
            b.slot.resize(photons.len(), u32::MAX);
            for &k in &b.hits[h0..w] {
                b.slot[k as usize] = 0;
            }
            let Batch {
                hits,
                slot,
                need,
                seen,
                ..
            } = b;
            for ((s, &i), &at) in slot.iter_mut().zip(photons).zip(leaf.places()) {
                if *s == 0 {
                    let place = &mut seen[at as usize];
                    if *place == 0 {
                        need.push(i);
                        *place = need.len() as u32;
                    }
                    *s = *place - 1;
                }
            }
            for h in &mut hits[h0..w] {
                *h = slot[*h as usize];
            }
            b.hits_len = w;
            b.visits.push(Visit {
                first: first as u32,
                queries: queries.len() as u32,
                ends_at: ends_at as u32,
                hits_at: h0 as u32,
            });
            stats.pairs_in_range += (w - h0) as u64;
        });
        stats.pairs_tested += (queries.len() * photons.len()) as u64;
    }

    fn start(&self, job_len: usize) {
        BATCH.with(|batch| {
            let seen = &mut batch.borrow_mut().seen;
            seen.clear();
            seen.resize(job_len, 0);
        });
    }

    fn finish(&self, first: usize, queries: &[Query], acc: &mut [[f32; 3]]) {
        BATCH.with(|batch| {
            let b = &mut *batch.borrow_mut();
            // The loads, back to back and independent, so that many cache
            // misses are in flight at once.
            let Batch { shading, need, .. } = b;
            shading.clear();
            shading.extend(need.iter().map(|&i| {
                let p = &self.photons[i as usize];
                // Decoded once per load: since a job's leaves share their
                // loads, a loaded photon serves several hits (eight on
                // cornell-box ×1).
                Shading {
                    direction: p.direction,
                    normal: decode_normal(p.normal),
                    depth: p.depth,
                    flux: p.flux,
                }
            }));
            for v in &b.visits {
                let at = v.first as usize - first;
                let qs = &queries[at..at + v.queries as usize];
                let sums = &mut acc[at..at + v.queries as usize];
                let ends = &b.ends[v.ends_at as usize..v.ends_at as usize + v.queries as usize];
                let mut start = v.hits_at as usize;
                for ((q, flux), &end) in qs.iter().zip(sums.iter_mut()).zip(ends) {
                    // Same order and arithmetic as `gather` (and
                    // `accepts`): bit-identical sums.
                    for &s in &b.hits[start..end as usize] {
                        let p = &b.shading[s as usize];
                        if accepts_parts(q.normal, q.depth_limit, p.direction, p.normal, p.depth) {
                            flux[0] += p.flux[0];
                            flux[1] += p.flux[1];
                            flux[2] += p.flux[2];
                        }
                    }
                    start = end as usize;
                }
            }
            b.clear();
        });
    }
}

/// A job's deferred leaf work ([`RadianceLeaf`] in the streamed search):
/// every leaf's pairs in range (as places in `need`), and the photons whose
/// shading they need. Gathering that shading once per job instead of once
/// per leaf keeps the loads (a cache miss each: a block's photon data is
/// larger than a core's L2) together in one loop of nothing else, where
/// they overlap, instead of a few at a time between the leaves' other work.
#[derive(Default)]
struct Batch {
    /// Photon indices whose shading the batch needs, each once (in the
    /// order the leaves first needed them).
    need: Vec<u32>,
    /// Per place in the job's list, the photon's place in `need` plus one,
    /// or 0 (zeroed as the job starts: the job's size, not the block's, so
    /// that it stays in the core's cache).
    seen: Vec<u32>,
    /// Their shading, at the same places (filled by `finish`).
    shading: Vec<Shading>,
    /// Per query of each leaf, its pairs in range as places in `need`;
    /// `hits_len` of it in use.
    hits: Vec<u32>,
    hits_len: usize,
    /// Where each query's list ends in `hits`.
    ends: Vec<u32>,
    /// The leaves.
    visits: Vec<Visit>,
    /// Per photon of the current leaf, its place in `need`.
    slot: Vec<u32>,
}

impl Batch {
    fn clear(&mut self) {
        self.need.clear();
        self.hits_len = 0;
        self.ends.clear();
        self.visits.clear();
    }
}

/// One leaf of a [`Batch`].
struct Visit {
    /// Tree position of its first query.
    first: u32,
    /// Its queries.
    queries: u32,
    /// Its queries' list ends, `ends[ends_at..]`.
    ends_at: u32,
    /// Where its first query's list starts in `hits`.
    hits_at: u32,
}

thread_local! {
    /// The job this thread runs (a job does not nest).
    static BATCH: std::cell::RefCell<Batch> = std::cell::RefCell::new(Batch::default());
}

/// A leaf's working lists.
struct LeafScratch {
    /// Shading of the leaf photons found in range so far.
    shading: Vec<Shading>,
    /// Per leaf photon, its entry in `shading` (`u32::MAX`: not yet).
    slot: Vec<u32>,
    /// The leaf photons in range, query after query.
    hits: Vec<u32>,
    /// Where each query's list ends in `hits`.
    ends: Vec<u32>,
}

/// What a leaf's queries need of one of its photons besides the position.
struct Shading {
    direction: [f32; 3],
    normal: [f32; 3],
    depth: u32,
    flux: [f32; 3],
}

thread_local! {
    /// The current leaf's scratch (a leaf does not recurse: one per thread,
    /// reused).
    static LEAF_SCRATCH: std::cell::RefCell<LeafScratch> = const {
        std::cell::RefCell::new(LeafScratch {
            shading: Vec::new(),
            slot: Vec::new(),
            hits: Vec::new(),
            ends: Vec::new(),
        })
    };
}

/// The leaf of [`weighted_sums`]: the caller's `N` sums per pair in range.
struct WeightedLeaf<'a, W> {
    photons: &'a [Photon],
    weight: &'a W,
}

impl<const N: usize, W: Fn(&Query, &Photon) -> [f32; N] + Sync> Accumulate for WeightedLeaf<'_, W>
where
    [f32; N]: Default,
{
    type Acc = [f32; N];
    fn run(
        &self,
        _first: usize,
        queries: &[Query],
        acc: &mut [[f32; N]],
        leaf: &LeafPhotons,
        stats: &mut LeafStats,
    ) {
        let photons = leaf.indices();
        LEAF_SCRATCH.with(|scratch| {
            let hits = &mut scratch.borrow_mut().hits;
            for (q, sum) in queries.iter().zip(acc.iter_mut()) {
                let count = leaf.hits_into(q.position, q.radius_squared(), hits);
                for &k in &hits[..count] {
                    let w = (self.weight)(q, &self.photons[photons[k as usize] as usize]);
                    for (s, w) in sum.iter_mut().zip(w) {
                        *s += w;
                    }
                }
                stats.pairs_in_range += count as u64;
            }
        });
        stats.pairs_tested += (queries.len() * photons.len()) as u64;
    }
}

struct PairsLeaf<'a> {
    queries: &'a [Query],
}

impl PairsLeaf<'_> {
    /// Appends to each query's list the leaf photons in range, ascending.
    fn add_pairs<'q>(
        &self,
        queries: impl ExactSizeIterator<Item = &'q Query>,
        lists: &mut [Vec<u32>],
        leaf: &LeafPhotons,
        stats: &mut LeafStats,
    ) {
        let photons = leaf.indices();
        let n = queries.len();
        for (q, o) in queries.zip(lists.iter_mut()) {
            let before = o.len();
            leaf.for_each_in_range(q.position, q.radius_squared(), |k| o.push(photons[k]));
            stats.pairs_in_range += (o.len() - before) as u64;
        }
        stats.pairs_tested += (n * photons.len()) as u64;
    }
}

impl Leaf for PairsLeaf<'_> {
    type Out = Vec<u32>;
    fn run(&self, queries: &[u32], out: &mut [Vec<u32>], leaf: &LeafPhotons, stats: &mut LeafStats) {
        let qs = queries.iter().map(|&i| &self.queries[i as usize]);
        self.add_pairs(qs, out, leaf, stats);
    }
}

impl Accumulate for PairsLeaf<'_> {
    type Acc = Vec<u32>;
    fn run(
        &self,
        _first: usize,
        queries: &[Query],
        acc: &mut [Vec<u32>],
        leaf: &LeafPhotons,
        stats: &mut LeafStats,
    ) {
        self.add_pairs(queries.iter(), acc, leaf, stats);
    }
}

/// Per-query radiance by the recursive simultaneous search with photons
/// streamed through it in blocks (the renderer's CPU path):
/// `filter · Σ φp / (π r_q²)` over the photons closer than the query's own
/// radius `r_q` that it accepts ([`accepts`]), summed in photon order (bit for bit
/// [`brute_force_radiance`]). Memory is bounded by the block, not the pass.
pub fn radiance(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
) -> (Vec<[f32; 3]>, SearchStats) {
    let leaf = RadianceLeaf::new(queries, photons);
    let (sums, stats) = streamed::search(queries, photons, params, &leaf);
    if stats.pairs_in_range == 0 {
        // Nothing gathered.
        return (vec![[0.0; 3]; queries.len()], stats);
    }
    let radiance = queries
        .iter()
        .zip(sums)
        .map(|(q, flux)| radiance_of(q, flux))
        .collect();
    (radiance, stats)
}

/// Per-query `filter · Σ weight(q, p) / (π r_q²)` ([`radiance_of`]) over the photons `p` strictly closer
/// than its own radius `r_q` to query `q`, by the streamed recursive search, each query's
/// terms summed in photon order (bit for bit the same sums over
/// [`brute_force_pairs`]). The weight is called in the leaves, once per
/// pair in range, and decides acceptance itself (zero: the photon does not
/// count); the renderer evaluates a glossy BSDF with the photon's direction
/// there ([`lobe::Lobe::weight`]).
pub fn weighted_radiance<W>(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
    weight: &W,
) -> (Vec<[f32; 3]>, SearchStats)
where
    W: Fn(&Query, &Photon) -> [f32; 3] + Sync,
{
    let leaf = WeightedLeaf { photons, weight };
    let (sums, stats) = streamed::search(queries, photons, params, &leaf);
    if stats.pairs_in_range == 0 {
        return (vec![[0.0; 3]; queries.len()], stats);
    }
    let radiance = queries.iter().zip(sums).map(|(q, s)| radiance_of(q, s)).collect();
    (radiance, stats)
}

/// Per-query sums `Σ weight(q, p)` of `N` numbers over the photons `p` in
/// range of query `q`, as [`weighted_radiance`] makes them (the same
/// search, the same order) but neither filtered nor normalized: for a
/// caller that needs more than one sum per pair (vertex merging's
/// estimates under several technique masks, and its count of pairs).
pub fn weighted_sums<const N: usize, W>(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
    weight: &W,
) -> (Vec<[f32; N]>, SearchStats)
where
    W: Fn(&Query, &Photon) -> [f32; N] + Sync,
    [f32; N]: Default,
{
    let leaf = WeightedLeaf { photons, weight };
    streamed::search(queries, photons, params, &leaf)
}

/// [`weighted_sums`] over pairs found elsewhere (the breadth-first search's
/// listing, `simppm_scheduler::search_pairs`): query `i` sums
/// `weight(query, photon)` over `pair_photons[offsets[i]..offsets[i + 1]]`
/// in that order, as the leaves of [`weighted_sums`] sum its photons in
/// range (ascending), so the same pairs give the same bits.
///
/// # Panics
/// If `offsets` is not one longer than `queries`, or indexes past
/// `pair_photons`, or a pair names no photon.
pub fn weighted_sums_of_pairs<const N: usize, W>(
    queries: &[Query],
    photons: &[Photon],
    offsets: &[u32],
    pair_photons: &[u32],
    weight: &W,
) -> Vec<[f32; N]>
where
    W: Fn(&Query, &Photon) -> [f32; N] + Sync,
    [f32; N]: Default,
{
    use rayon::prelude::*;
    assert_eq!(
        offsets.len(),
        queries.len() + 1,
        "one offset per query and the total"
    );
    queries
        .par_iter()
        .enumerate()
        .map(|(i, q)| {
            let mut sum = <[f32; N]>::default();
            for &p in &pair_photons[offsets[i] as usize..offsets[i + 1] as usize] {
                let w = weight(q, &photons[p as usize]);
                for (s, w) in sum.iter_mut().zip(w) {
                    *s += w;
                }
            }
            sum
        })
        .collect()
}

/// Per-query photon indices in range (ascending) by the streamed recursive
/// search: the canonical form that tests compare with [`brute_force_pairs`].
pub fn pairs(queries: &[Query], photons: &[Photon], params: &SearchParams) -> (Vec<Vec<u32>>, SearchStats) {
    let leaf = PairsLeaf { queries };
    streamed::search(queries, photons, params, &leaf)
}

/// [`radiance`] by the recursive search over the whole pass at once: every
/// level clips all the photons the level holds (the tree, stall rule
/// included, that the breadth-first form mirrors node for node).
pub fn whole_pass_radiance(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
) -> (Vec<[f32; 3]>, SearchStats) {
    recursive::search(queries, photons, params, RadianceLeaf::new(queries, photons))
}

/// [`pairs`] by the whole-pass recursive search ([`whole_pass_radiance`]).
pub fn whole_pass_pairs(
    queries: &[Query],
    photons: &[Photon],
    params: &SearchParams,
) -> (Vec<Vec<u32>>, SearchStats) {
    let leaf = PairsLeaf { queries };
    recursive::search(queries, photons, params, leaf)
}

/// Per-query radiance by testing every pair, each query with its own
/// radius: the oracle.
pub fn brute_force_radiance(queries: &[Query], photons: &[Photon]) -> Vec<[f32; 3]> {
    use rayon::prelude::*;
    queries
        .par_iter()
        .map(|q| {
            if !usable_radius(q) {
                return [0.0; 3];
            }
            let (flux, _) = gather(q, photons, 0..photons.len() as u32);
            radiance_of(q, flux)
        })
        .collect()
}

/// Per-query photon indices in range (ascending) by testing every pair,
/// each query with its own radius.
pub fn brute_force_pairs(queries: &[Query], photons: &[Photon]) -> Vec<Vec<u32>> {
    use rayon::prelude::*;
    queries
        .par_iter()
        .map(|q| {
            if !usable_radius(q) {
                return Vec::new();
            }
            (0..photons.len() as u32)
                .filter(|&p| in_range(q, &photons[p as usize]))
                .collect()
        })
        .collect()
}

/// Whether a query's radius can find anything: positive, with a finite
/// square (the searches find nothing for the others).
fn usable_radius(q: &Query) -> bool {
    let r2 = q.radius_squared();
    r2 > 0.0 && r2.is_finite()
}
