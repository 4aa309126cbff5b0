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

use simppm_search::lobe::{self, Lobe};
use simppm_search::twins::bfs::{
    self as level, column, mode, node, push, PHOTON_ELEMENT_WORDS, QUERY_ELEMENT_WORDS,
};
use simppm_search::{kernel_normalization, Photon, Query, SearchParams, SearchStats};
use std::cell::RefCell;
use std::convert::Infallible as Never;

/// The level kernels, by name (`glsl/<name>.comp`) and CPU twin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LevelKernel {
    /// [`level::split`].
    Split,
    /// [`level::query_scatter`].
    QueryScatter,
    /// [`level::photon_flags`].
    PhotonFlags,
    /// [`level::children`].
    Children,
    /// [`level::totals`].
    Totals,
    /// [`level::photon_scatter`].
    PhotonScatter,
    /// [`level::query_compact`].
    QueryCompact,
    /// [`level::node_compact`].
    NodeCompact,
    /// [`level::radiance`].
    Radiance,
    /// [`level::rebase`].
    Rebase,
}

/// Invocations per workgroup of the element kernels.
pub const ELEMENT_WORKGROUP: u32 = 256;
pub use simppm_search::twins::bfs::{RADIANCE_PHOTONS, RADIANCE_WORKGROUP};

impl LevelKernel {
    /// Every level kernel.
    pub const ALL: [LevelKernel; 10] = [
        Self::Split,
        Self::QueryScatter,
        Self::PhotonFlags,
        Self::Children,
        Self::Totals,
        Self::PhotonScatter,
        Self::QueryCompact,
        Self::NodeCompact,
        Self::Radiance,
        Self::Rebase,
    ];

    /// The shader's file stem.
    pub fn name(self) -> &'static str {
        match self {
            Self::Split => "bfs_split",
            Self::QueryScatter => "bfs_query_scatter",
            Self::PhotonFlags => "bfs_photon_flags",
            Self::Children => "bfs_children",
            Self::Totals => "bfs_totals",
            Self::PhotonScatter => "bfs_photon_scatter",
            Self::QueryCompact => "bfs_query_compact",
            Self::NodeCompact => "bfs_node_compact",
            Self::Radiance => "bfs_radiance",
            Self::Rebase => "bfs_rebase",
        }
    }

    /// Storage buffers it binds.
    pub fn bindings(self) -> u32 {
        match self {
            Self::Split => 5,
            Self::QueryScatter => 9,
            Self::PhotonFlags => 8,
            Self::Children => 10,
            Self::Totals => 2,
            Self::PhotonScatter => 11,
            Self::QueryCompact => 6,
            Self::NodeCompact => 4,
            Self::Radiance => 10,
            Self::Rebase => 1,
        }
    }

    /// Invocations per workgroup (specialization constant 0).
    pub fn workgroup(self) -> u32 {
        match self {
            Self::Radiance => RADIANCE_WORKGROUP,
            _ => ELEMENT_WORKGROUP,
        }
    }

    /// The CPU twin.
    pub fn twin(self) -> simppm_search::twins::Twin {
        match self {
            Self::Split => level::split,
            Self::QueryScatter => level::query_scatter,
            Self::PhotonFlags => level::photon_flags,
            Self::Children => level::children,
            Self::Totals => level::totals,
            Self::PhotonScatter => level::photon_scatter,
            Self::QueryCompact => level::query_compact,
            Self::NodeCompact => level::node_compact,
            Self::Radiance => level::radiance,
            Self::Rebase => level::rebase,
        }
    }
}

/// What the schedule needs of a device: buffers of u32 words, the three
/// scan-family drivers and the level kernels.
pub trait Backend {
    /// A device buffer of u32 words.
    type Buffer;
    /// The backend's error.
    type Error: std::error::Error + Send + Sync + 'static;

    /// One line naming the backend and its device.
    fn description(&self) -> String;
    /// A buffer holding `words`.
    fn upload(&mut self, name: &'static str, words: &[u32]) -> Result<Self::Buffer, Self::Error>;
    /// A buffer of `words` words (at least one) whose contents the kernels
    /// will write before reading.
    fn alloc(&mut self, name: &'static str, words: usize) -> Result<Self::Buffer, Self::Error>;
    /// Words `offset .. offset + words` of `buffer`.
    fn read(&mut self, buffer: &Self::Buffer, offset: usize, words: usize) -> Result<Vec<u32>, Self::Error>;
    /// A new buffer with words `offset .. offset + words` of `buffer`.
    fn copy(
        &mut self,
        name: &'static str,
        buffer: &Self::Buffer,
        offset: usize,
        words: usize,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Exclusive scan of the first `n` words.
    fn scan(&mut self, values: &Self::Buffer, n: u32) -> Result<Self::Buffer, Self::Error>;
    /// Exclusive segmented scan of the first `n` words (`heads`: 1 where a
    /// segment starts).
    fn segmented_scan(
        &mut self,
        values: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Box (6 floats) of each of `segments` segments of the first `n` points
    /// (4 words each, xyz first; `heads[0]` must be 1).
    fn segment_boxes(
        &mut self,
        points: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
        segments: u32,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Runs a level kernel on `groups` workgroups.
    fn run(
        &mut self,
        kernel: LevelKernel,
        groups: u32,
        push: &[u32; 8],
        buffers: &[&Self::Buffer],
    ) -> Result<(), Self::Error>;
    /// The memory the search may use when the caller sets no budget.
    fn default_budget(&self) -> u64;
    /// The largest buffer the device can bind.
    fn max_buffer_bytes(&self) -> u64;
}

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

/// One buffer of one level, handed to an observer (test mode).
#[derive(Debug)]
pub struct Snapshot<'a> {
    /// Frontier sequence number (levels and batches in schedule order).
    pub step: u32,
    /// Depth of the children the step produced (the root is depth 0).
    pub depth: u32,
    /// Buffer name.
    pub name: &'static str,
    /// Its words.
    pub words: &'a [u32],
    /// The first query of the step's query group: element and node buffers
    /// hold query indices within the group.
    pub query_base: usize,
    /// The first photon of the step's photon group (photon indices in the
    /// element buffers are within the group).
    pub photon_base: usize,
}

/// A frontier: the active nodes of one level (or of a batch of one).
struct Frontier<B: Backend> {
    nodes: B::Buffer,
    qe: B::Buffer,
    qn: B::Buffer,
    pe: B::Buffer,
    pn: B::Buffer,
    n: u32,
    q: u32,
    p: u32,
    depth: u32,
    mode: u32,
}

impl<B: Backend> Frontier<B> {
    fn bytes(&self) -> u64 {
        frontier_bytes(self.n, self.q, self.p)
    }
}

fn frontier_bytes(n: u32, q: u32, p: u32) -> u64 {
    u64::from(n) * (node::WORDS as u64 * 4) + u64::from(q) * 20 + u64::from(p) * 20
}

/// Scratch bytes of one level's first phase.
fn phase_a_bytes(n: u32, q: u32, p: u32) -> u64 {
    let n = u64::from(n);
    36 * u64::from(q) + 24 * u64::from(p) + n * (4 + 48 + 2 * 48 + 2 * 4 * (column::COUNT as u64 + 1))
}

fn groups_for(n: u32, wg: u32) -> u32 {
    n.div_ceil(wg).max(1)
}

fn to_words(v: [f32; 3], w: u32) -> [u32; 4] {
    [v[0].to_bits(), v[1].to_bits(), v[2].to_bits(), w]
}

/// The breadth-first search of every query against every photon on
/// `backend`. `observer`, when given, receives every buffer of every level
/// (read back; slow, for tests).
pub fn search<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
    observer: Option<&mut dyn FnMut(Snapshot<'_>)>,
) -> Result<BfsOutput, B::Error> {
    search_with(backend, queries, None, photons, params, observer)
}

/// [`search`] for glossy query locations: query `i` weighs each photon in
/// range by its BSDF `lobes[i]` in the leaves ([`simppm_search::lobe`]:
/// the radiance kernel's [`mode::WEIGHTED`]), the sums those of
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
    observer: Option<&mut dyn FnMut(Snapshot<'_>)>,
) -> Result<BfsOutput, B::Error> {
    assert_eq!(queries.len(), lobes.len(), "one lobe per glossy query");
    search_with(backend, queries, Some(lobes), photons, params, observer)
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
    let norm = kernel_normalization(r);
    let flat = |f: &dyn Fn(usize) -> [u32; 4], n: usize| -> Vec<u32> { (0..n).flat_map(f).collect() };
    for (g, qs) in queries.chunks(q_group).enumerate() {
        let base = g * q_group;
        let acc = Accumulators {
            q_normal: backend.upload(
                "query normals",
                &flat(&|i| to_words(qs[i].normal, qs[i].depth_limit), qs.len()),
            )?,
            sums: backend.upload("flux sums", &vec![0u32; 4 * qs.len()])?,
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
            out.radiance[base + i] = simppm_search::radiance_of(q, [f(0), f(1), f(2)], norm);
            out.hits[base + i] = hits[i];
            out.stats.pairs_in_range += u64::from(hits[i]);
            out.stats.pairs_tested += u64::from(tested[i]);
        }
    }
    Ok(out)
}

/// What the schedule carries from one group (and frontier) to the next.
struct Schedule<'a> {
    budget: u64,
    max_words: u64,
    r: f32,
    search: &'a SearchParams,
    step: u32,
    query_base: usize,
    photon_base: usize,
}

/// A query group's buffers that every photon group adds to.
struct Accumulators<B: Backend> {
    q_normal: B::Buffer,
    sums: B::Buffer,
    hits: B::Buffer,
    tested: B::Buffer,
    /// Glossy queries: their lobe records (a placeholder otherwise).
    lobes: B::Buffer,
    /// Whether the queries weigh photons by their lobes.
    weighted: bool,
}

/// The push-constant words every level kernel shares (`glsl/common/bfs.glsl`).
#[derive(Clone, Copy)]
struct PushBase {
    r: f32,
    leaf_queries: u32,
    stall_levels: u32,
}

impl PushBase {
    /// The words for a dispatch over `n` elements in frontier mode `m`.
    fn words(self, n: u32, m: u32) -> [u32; 8] {
        let mut p = [0u32; 8];
        p[push::N] = n;
        p[push::MODE] = m;
        p[push::RADIUS] = self.r.to_bits();
        p[push::LEAF_QUERIES] = self.leaf_queries;
        p[push::STALL_LEVELS] = self.stall_levels;
        p
    }
}

/// A group's photon inputs that only the radiance kernel reads.
struct PhotonInputs<B: Backend> {
    p_dir: B::Buffer,
    p_flux: B::Buffer,
}

/// Phase A of one level: every node's queries partitioned between its
/// children, the children's boxes, each photon's flags and ranks in both
/// children, the child records and the scan of their count columns, with
/// the column totals read back (the only words the host reads). Its three
/// parts are released at three moments, as early as they can be.
struct Partition<B: Backend> {
    /// Needed only within phase A (and by an observer).
    scratch: PartitionScratch<B>,
    /// Needed until the photons are scattered.
    ranks: PhotonRanks<B>,
    /// Needed until the leaves' radiance is summed.
    records: LevelRecords<B>,
}

/// See [`Partition`].
struct PartitionScratch<B: Backend> {
    flags: B::Buffer,
    heads: B::Buffer,
    lrank: B::Buffer,
    heads2: B::Buffer,
    split: B::Buffer,
    boxes: B::Buffer,
}

/// Each photon's flags and ranks in the left and right children.
struct PhotonRanks<B: Backend> {
    fl: B::Buffer,
    frr: B::Buffer,
    rl: B::Buffer,
    rr: B::Buffer,
}

/// The partitioned queries, the child records and their count scan.
struct LevelRecords<B: Backend> {
    qp: B::Buffer,
    qc: B::Buffer,
    children: B::Buffer,
    scan: B::Buffer,
    totals: Vec<u32>,
    largest_leaf: u32,
}

/// Phase B of one level: the next frontier's buffers (active children
/// only), the leaves and their photon lists.
struct NextLevel<B: Backend> {
    pe: B::Buffer,
    pn: B::Buffer,
    leaf_pe: B::Buffer,
    qe: B::Buffer,
    qn: B::Buffer,
    nodes: B::Buffer,
    leaves: B::Buffer,
    n: u32,
    q: u32,
    p: u32,
    leaves_n: u32,
    leaf_p: u32,
    work: u32,
}

/// Whether a frontier must be cut into two batches before its level runs:
/// the level would overrun the budget, or a buffer would exceed a binding.
fn must_split<B: Backend>(fr: &Frontier<B>, held: u64, sched: &Schedule<'_>) -> bool {
    let element_words = PHOTON_ELEMENT_WORDS as u64;
    // The widest per-node buffers of the level: two children of
    // node::WORDS, two boxes of 6 and two count entries per column.
    let node_words = 2 * (node::WORDS.max(6).max(column::COUNT).max(level::leaf::WORDS)) as u64;
    let too_wide = u64::from(fr.p) * 2 * element_words > sched.max_words
        || u64::from(fr.n) * node_words + 1 > sched.max_words;
    fr.n > 1 && (held + fr.bytes() + phase_a_bytes(fr.n, fr.q, fr.p) > sched.budget || too_wide)
}

/// Runs phase A of `fr`'s level. `None`: the next level would not fit and
/// the frontier (of two or more nodes) must be split instead; a single node
/// that cannot fit is rerun with its children forced to be leaves.
fn partition<B: Backend>(
    backend: &mut B,
    fr: &mut Frontier<B>,
    held: u64,
    sched: &Schedule<'_>,
    pb: PushBase,
    out: &mut BfsOutput,
) -> Result<Option<Partition<B>>, B::Error> {
    let (n, q, p) = (fr.n, fr.q, fr.p);
    let children_n = 2 * n;
    let a_bytes = phase_a_bytes(n, q, p);
    let element_words = PHOTON_ELEMENT_WORDS as u64;
    let flags = backend.alloc("left flags", q as usize)?;
    let heads = backend.alloc("query heads", q as usize)?;
    backend.run(
        LevelKernel::Split,
        groups_for(q, ELEMENT_WORKGROUP),
        &pb.words(q, fr.mode),
        &[&fr.nodes, &fr.qe, &fr.qn, &flags, &heads],
    )?;
    let lrank = backend.segmented_scan(&flags, &heads, q)?;
    let qp = backend.alloc("partitioned query elements", QUERY_ELEMENT_WORDS * q as usize)?;
    let qc = backend.alloc("query children", q as usize)?;
    let heads2 = backend.alloc("child heads", q as usize)?;
    let split = backend.alloc("split counts", n as usize)?;
    backend.run(
        LevelKernel::QueryScatter,
        groups_for(q, ELEMENT_WORKGROUP),
        &pb.words(q, fr.mode),
        &[
            &fr.nodes, &fr.qe, &fr.qn, &flags, &lrank, &qp, &qc, &heads2, &split,
        ],
    )?;
    let segments = if fr.mode & mode::ROOT != 0 { 1 } else { children_n };
    let boxes = backend.segment_boxes(&qp, &heads2, q, segments)?;
    // The root level has one segment; give the kernels 2N boxes to bind.
    let boxes = if segments < children_n {
        let mut w = backend.read(&boxes, 0, 6)?;
        w.extend(simppm_search::twins::EMPTY_BOX.iter().map(|v| v.to_bits()));
        backend.upload("child boxes", &w)?
    } else {
        boxes
    };
    let fl = backend.alloc("left photon flags", p as usize)?;
    let frr = backend.alloc("right photon flags", p as usize)?;
    let pheads = backend.alloc("photon heads", p as usize)?;
    backend.run(
        LevelKernel::PhotonFlags,
        groups_for(p, ELEMENT_WORKGROUP),
        &pb.words(p, fr.mode),
        &[&fr.nodes, &split, &fr.pe, &fr.pn, &boxes, &fl, &frr, &pheads],
    )?;
    let rl = backend.segmented_scan(&fl, &pheads, p)?;
    let rr = backend.segmented_scan(&frr, &pheads, p)?;
    loop {
        let children = backend.alloc("children", node::WORDS * children_n as usize)?;
        let counts_len = column::COUNT * children_n as usize + 1;
        let counts = backend.alloc("child counts", counts_len)?;
        let max_leaf = backend.upload("largest leaf", &[0])?;
        let mut pc = pb.words(children_n, fr.mode);
        pc[push::CHILDREN] = children_n;
        pc[push::LEAF_EXTENT] = sched.search.leaf_extent_limit().to_bits();
        backend.run(
            LevelKernel::Children,
            groups_for(children_n, ELEMENT_WORKGROUP),
            &pc,
            &[
                &fr.nodes, &split, &boxes, &fl, &rl, &frr, &rr, &children, &counts, &max_leaf,
            ],
        )?;
        let scan = backend.scan(&counts, counts_len as u32)?;
        let t = backend.alloc("totals", column::COUNT)?;
        let mut pt = pb.words(1, fr.mode);
        pt[push::CHILDREN] = children_n;
        backend.run(LevelKernel::Totals, 1, &pt, &[&scan, &t])?;
        let totals = backend.read(&t, 0, column::COUNT)?;
        let largest_leaf = backend.read(&max_leaf, 0, 1)?[0];
        let next = frontier_bytes(
            totals[column::ACTIVE],
            totals[column::ACTIVE_QUERIES],
            totals[column::ACTIVE_PHOTONS],
        );
        let leaves = u64::from(totals[column::LEAVES]) * 32 + u64::from(totals[column::LEAF_PHOTONS]) * 16;
        let over = held + fr.bytes() + a_bytes + next + leaves > sched.budget
            || u64::from(totals[column::ACTIVE_PHOTONS]) * element_words > sched.max_words
            || u64::from(totals[column::LEAF_PHOTONS]) * element_words > sched.max_words;
        out.peak_bytes = out.peak_bytes.max(held + fr.bytes() + a_bytes + next + leaves);
        if over && fr.mode & mode::FORCE_LEAVES == 0 && totals[column::ACTIVE] > 0 {
            if n > 1 {
                return Ok(None);
            }
            fr.mode |= mode::FORCE_LEAVES;
            out.forced_leaves += 1;
            continue;
        }
        return Ok(Some(Partition {
            scratch: PartitionScratch {
                flags,
                heads,
                lrank,
                heads2,
                split,
                boxes,
            },
            ranks: PhotonRanks { fl, frr, rl, rr },
            records: LevelRecords {
                qp,
                qc,
                children,
                scan,
                totals,
                largest_leaf,
            },
        }));
    }
}

/// Runs phase B of `fr`'s level: photons scattered to the next frontier
/// and the leaves, queries compacted, the active children and the leaves
/// written.
fn next_level<B: Backend>(
    backend: &mut B,
    fr: &Frontier<B>,
    records: &LevelRecords<B>,
    ranks: PhotonRanks<B>,
    pb: PushBase,
) -> Result<NextLevel<B>, B::Error> {
    let (q, p) = (fr.q, fr.p);
    let children_n = 2 * fr.n;
    let t = &records.totals;
    let (next_n, next_q, next_p) = (
        t[column::ACTIVE],
        t[column::ACTIVE_QUERIES],
        t[column::ACTIVE_PHOTONS],
    );
    let (leaves_n, leaf_p, work) = (t[column::LEAVES], t[column::LEAF_PHOTONS], t[column::LEAF_WORK]);
    let pe = backend.alloc("photon elements", PHOTON_ELEMENT_WORDS * next_p as usize)?;
    let pn = backend.alloc("photon nodes", next_p as usize)?;
    let leaf_pe = backend.alloc("leaf photon elements", PHOTON_ELEMENT_WORDS * leaf_p as usize)?;
    let mut ps = pb.words(p, fr.mode);
    ps[push::CHILDREN] = children_n;
    backend.run(
        LevelKernel::PhotonScatter,
        groups_for(p, ELEMENT_WORKGROUP),
        &ps,
        &[
            &fr.pe,
            &fr.pn,
            &ranks.fl,
            &ranks.rl,
            &ranks.frr,
            &ranks.rr,
            &records.children,
            &records.scan,
            &pe,
            &pn,
            &leaf_pe,
        ],
    )?;
    drop(ranks);
    let qe = backend.alloc("query elements", QUERY_ELEMENT_WORDS * next_q as usize)?;
    let qn = backend.alloc("query nodes", next_q as usize)?;
    let mut qs = pb.words(q, fr.mode);
    qs[push::CHILDREN] = children_n;
    backend.run(
        LevelKernel::QueryCompact,
        groups_for(q, ELEMENT_WORKGROUP),
        &qs,
        &[
            &records.qp,
            &records.qc,
            &records.children,
            &records.scan,
            &qe,
            &qn,
        ],
    )?;
    let nodes = backend.alloc("nodes", node::WORDS * next_n as usize)?;
    let leaves = backend.alloc("leaves", level::leaf::WORDS * leaves_n as usize)?;
    backend.run(
        LevelKernel::NodeCompact,
        groups_for(children_n, ELEMENT_WORKGROUP),
        &pb.words(children_n, fr.mode),
        &[&records.children, &records.scan, &nodes, &leaves],
    )?;
    Ok(NextLevel {
        pe,
        pn,
        leaf_pe,
        qe,
        qn,
        nodes,
        leaves,
        n: next_n,
        q: next_q,
        p: next_p,
        leaves_n,
        leaf_p,
        work,
    })
}

/// Adds the leaves' photons to their queries' sums: one dispatch per
/// [`RADIANCE_PHOTONS`] photons of the largest leaf, each continuing the
/// sums of the last.
fn leaf_radiance<B: Backend>(
    backend: &mut B,
    next: &NextLevel<B>,
    records: &LevelRecords<B>,
    acc: &Accumulators<B>,
    inputs: &PhotonInputs<B>,
    pb: PushBase,
    mode: u32,
) -> Result<(), B::Error> {
    if next.work == 0 {
        return Ok(());
    }
    for start in (0..records.largest_leaf).step_by(RADIANCE_PHOTONS as usize) {
        let weighted = if acc.weighted { mode::WEIGHTED } else { 0 };
        let mut pr = pb.words(next.work, mode | weighted);
        pr[push::LEAVES] = next.leaves_n;
        pr[push::PHOTON_START] = start;
        backend.run(
            LevelKernel::Radiance,
            next.work,
            &pr,
            &[
                &next.leaves,
                &records.qp,
                &next.leaf_pe,
                &acc.q_normal,
                &inputs.p_dir,
                &inputs.p_flux,
                &acc.sums,
                &acc.hits,
                &acc.tested,
                &acc.lobes,
            ],
        )?;
    }
    Ok(())
}

/// Hands every buffer of a level's phase A to the observer.
fn observe_partition<B: Backend>(
    backend: &mut B,
    fr: &Frontier<B>,
    part: &Partition<B>,
    sched: &Schedule<'_>,
    obs: &mut dyn FnMut(Snapshot<'_>),
) -> Result<(), B::Error> {
    let (n, q, p) = (fr.n as usize, fr.q as usize, fr.p as usize);
    let children_n = 2 * n;
    let snapshot = |name, words: &[u32], obs: &mut dyn FnMut(Snapshot<'_>)| {
        obs(Snapshot {
            step: sched.step,
            depth: fr.depth,
            name,
            words,
            query_base: sched.query_base,
            photon_base: sched.photon_base,
        });
    };
    let named: [(&'static str, &B::Buffer, usize); 13] = [
        ("left flags", &part.scratch.flags, q),
        ("query heads", &part.scratch.heads, q),
        ("left ranks", &part.scratch.lrank, q),
        ("partitioned query elements", &part.records.qp, 4 * q),
        ("query children", &part.records.qc, q),
        ("child heads", &part.scratch.heads2, q),
        ("split counts", &part.scratch.split, n),
        ("left photon flags", &part.ranks.fl, p),
        ("right photon flags", &part.ranks.frr, p),
        ("left photon ranks", &part.ranks.rl, p),
        ("right photon ranks", &part.ranks.rr, p),
        ("children", &part.records.children, node::WORDS * children_n),
        (
            "child count scan",
            &part.records.scan,
            column::COUNT * children_n + 1,
        ),
    ];
    for (name, buf, len) in named {
        let words = backend.read(buf, 0, len)?;
        snapshot(name, &words, obs);
    }
    // Boxes of empty children are not written by the reduction.
    let mut words = backend.read(&part.scratch.boxes, 0, 6 * children_n)?;
    let cw = backend.read(&part.records.children, 0, node::WORDS * children_n)?;
    for c in 0..children_n {
        if cw[c * node::WORDS + node::Q_CNT] == 0 {
            words[c * 6..c * 6 + 6].fill(0);
        }
    }
    snapshot("child boxes", &words, obs);
    Ok(())
}

/// Hands every buffer of a level's phase B, and the sums so far, to the
/// observer.
fn observe_next<B: Backend>(
    backend: &mut B,
    fr: &Frontier<B>,
    next: &NextLevel<B>,
    acc: &Accumulators<B>,
    nq: usize,
    sched: &Schedule<'_>,
    obs: &mut dyn FnMut(Snapshot<'_>),
) -> Result<(), B::Error> {
    let named: [(&'static str, &B::Buffer, usize); 10] = [
        (
            "next photon elements",
            &next.pe,
            PHOTON_ELEMENT_WORDS * next.p as usize,
        ),
        ("next photon nodes", &next.pn, next.p as usize),
        (
            "leaf photon elements",
            &next.leaf_pe,
            PHOTON_ELEMENT_WORDS * next.leaf_p as usize,
        ),
        ("next query elements", &next.qe, 4 * next.q as usize),
        ("next query nodes", &next.qn, next.q as usize),
        ("next nodes", &next.nodes, node::WORDS * next.n as usize),
        (
            "leaves",
            &next.leaves,
            level::leaf::WORDS * next.leaves_n as usize,
        ),
        ("flux sums", &acc.sums, 4 * nq),
        ("hits", &acc.hits, nq),
        ("pairs tested", &acc.tested, nq),
    ];
    for (name, buf, len) in named {
        let words = backend.read(buf, 0, len)?;
        obs(Snapshot {
            step: sched.step,
            depth: fr.depth,
            name,
            words: &words,
            query_base: sched.query_base,
            photon_base: sched.photon_base,
        });
    }
    Ok(())
}

/// The search of one query group against one photon group, adding to the
/// group's accumulators and to `out`'s counters: a stack of frontiers, each
/// level in named steps (split the frontier if it cannot fit, partition,
/// next level, leaf radiance), observed between steps when asked.
fn search_group<B: Backend>(
    backend: &mut B,
    queries: &[Query],
    photons: &[Photon],
    acc: &Accumulators<B>,
    sched: &mut Schedule<'_>,
    out: &mut BfsOutput,
    observer: &mut Option<&mut dyn FnMut(Snapshot<'_>)>,
) -> Result<(), B::Error> {
    let (nq, np) = (queries.len() as u32, photons.len() as u32);
    // Inputs, uploaded once: every binding holds at most 16 bytes per element.
    let flat = |f: &dyn Fn(usize) -> [u32; 4], n: usize| -> Vec<u32> { (0..n).flat_map(f).collect() };
    let inputs = PhotonInputs::<B> {
        p_dir: backend.upload(
            "photon directions",
            &flat(
                &|i| to_words(photons[i].direction, photons[i].normal),
                photons.len(),
            ),
        )?,
        p_flux: backend.upload(
            "photon flux",
            &flat(&|i| to_words(photons[i].flux, photons[i].depth), photons.len()),
        )?,
    };
    let lobe_bytes = if acc.weighted {
        4 * lobe::WORDS as u64 * u64::from(nq)
    } else {
        0
    };
    let fixed_bytes = 16 * 2 * u64::from(np) + 16 * 2 * u64::from(nq) + 8 * u64::from(nq) + lobe_bytes;

    let mut root = vec![0u32; node::WORDS];
    root[node::Q_CNT] = nq;
    root[node::P_CNT] = np;
    let first = Frontier::<B> {
        nodes: backend.upload("nodes", &root)?,
        qe: backend.upload(
            "query elements",
            &flat(&|i| to_words(queries[i].position, i as u32), queries.len()),
        )?,
        qn: backend.upload("query nodes", &vec![0u32; queries.len()])?,
        pe: backend.upload(
            "photon elements",
            &flat(&|i| to_words(photons[i].position, i as u32), photons.len()),
        )?,
        pn: backend.upload("photon nodes", &vec![0u32; photons.len()])?,
        n: 1,
        q: nq,
        p: np,
        depth: 0,
        mode: mode::ROOT,
    };
    let pb = PushBase {
        r: sched.r,
        leaf_queries: sched.search.leaf_queries as u32,
        stall_levels: sched.search.stall_levels,
    };
    let mut stack = vec![first];
    let mut held: u64 = fixed_bytes + stack.iter().map(Frontier::bytes).sum::<u64>();
    out.peak_bytes = out.peak_bytes.max(held);
    while let Some(mut fr) = stack.pop() {
        held -= fr.bytes();
        // Too big for the budget or a binding before it starts, or once its
        // next level's counts are known: two batches instead (only the
        // first is a new peak: the second's bytes were counted in phase A).
        let before = must_split(&fr, held, sched);
        let part = if before {
            None
        } else {
            partition(backend, &mut fr, held, sched, pb, out)?
        };
        let Some(part) = part else {
            let (a, b) = split_frontier(backend, fr)?;
            out.batches += 1;
            held += a.bytes() + b.bytes();
            if before {
                out.peak_bytes = out.peak_bytes.max(held);
            }
            stack.push(b);
            stack.push(a);
            continue;
        };
        sched.step += 1;
        if let Some(obs) = observer.as_deref_mut() {
            observe_partition(backend, &fr, &part, sched, obs)?;
        }
        let Partition {
            scratch,
            ranks,
            records,
        } = part;
        drop(scratch);
        out.levels += 1;
        let next = next_level(backend, &fr, &records, ranks, pb)?;
        leaf_radiance(backend, &next, &records, acc, &inputs, pb, fr.mode)?;
        if let Some(obs) = observer.as_deref_mut() {
            observe_next(backend, &fr, &next, acc, queries.len(), sched, obs)?;
        }
        drop(records);
        out.stats.nodes += u64::from(next.n) + u64::from(next.leaves_n);
        out.stats.leaves += u64::from(next.leaves_n);
        out.stats.leaf_photons += u64::from(next.leaf_p);
        if next.n + next.leaves_n > 0 {
            out.stats.max_depth = out.stats.max_depth.max(fr.depth);
        }
        if next.n > 0 {
            let next = Frontier {
                nodes: next.nodes,
                qe: next.qe,
                qn: next.qn,
                pe: next.pe,
                pn: next.pn,
                n: next.n,
                q: next.q,
                p: next.p,
                depth: fr.depth + 1,
                mode: 0,
            };
            held += next.bytes();
            stack.push(next);
        }
    }
    Ok(())
}

/// Splits a frontier of two or more nodes into two batches (first half of
/// the nodes, second half), each with its own compact buffers.
fn split_frontier<B: Backend>(
    backend: &mut B,
    fr: Frontier<B>,
) -> Result<(Frontier<B>, Frontier<B>), B::Error> {
    let half = fr.n / 2;
    let mid = backend.read(&fr.nodes, half as usize * node::WORDS, node::WORDS)?;
    let (q0, p0) = (mid[node::Q_OFF], mid[node::P_OFF]);
    let part = |backend: &mut B, from: u32, to: u32, qa: u32, qb: u32, pa: u32, pb: u32| {
        let nodes = backend.copy(
            "nodes",
            &fr.nodes,
            from as usize * node::WORDS,
            (to - from) as usize * node::WORDS,
        )?;
        let qe = backend.copy(
            "query elements",
            &fr.qe,
            qa as usize * QUERY_ELEMENT_WORDS,
            (qb - qa) as usize * QUERY_ELEMENT_WORDS,
        )?;
        let qn = backend.copy("query nodes", &fr.qn, qa as usize, (qb - qa) as usize)?;
        let pe = backend.copy(
            "photon elements",
            &fr.pe,
            pa as usize * PHOTON_ELEMENT_WORDS,
            (pb - pa) as usize * PHOTON_ELEMENT_WORDS,
        )?;
        let pn = backend.copy("photon nodes", &fr.pn, pa as usize, (pb - pa) as usize)?;
        if from > 0 {
            let mut w = [0u32; 8];
            w[push::N] = to - from;
            w[3] = qa;
            w[4] = pa;
            backend.run(
                LevelKernel::Rebase,
                groups_for(to - from, ELEMENT_WORKGROUP),
                &w,
                &[&nodes],
            )?;
            for (ids, len) in [(&qn, qb - qa), (&pn, pb - pa)] {
                let mut w = [0u32; 8];
                w[push::N] = len;
                w[push::MODE] = 1;
                w[3] = from;
                backend.run(
                    LevelKernel::Rebase,
                    groups_for(len, ELEMENT_WORKGROUP),
                    &w,
                    &[ids],
                )?;
            }
        }
        Ok::<_, B::Error>(Frontier {
            nodes,
            qe,
            qn,
            pe,
            pn,
            n: to - from,
            q: qb - qa,
            p: pb - pa,
            depth: fr.depth,
            mode: fr.mode,
        })
    };
    let a = part(backend, 0, half, 0, q0, 0, p0)?;
    let b = part(backend, half, fr.n, q0, fr.q, p0, fr.p)?;
    Ok((a, b))
}

/// The breadth-first schedule on the CPU, over plain vectors: each `bfs_*`
/// kernel runs as its CPU twin (the same per-invocation code, invocations
/// in sequence); the scans and segment boxes run as the sequential loops
/// that the device algorithms' twins are tested against (`twins`). The
/// reference for the Vulkan backend, buffer by buffer.
#[derive(Debug, Default)]
pub struct CpuBackend {
    /// Default memory budget (bytes); `u64::MAX` when unset.
    pub budget: Option<u64>,
    /// The largest buffer a kernel may bind (bytes); `u64::MAX` when unset.
    /// Set, it makes the schedule work as on a device with that limit
    /// (photon and query groups, batches), and every kernel run asserts
    /// that no bound buffer exceeds it: what a Vulkan device would
    /// silently cut short.
    pub max_binding_bytes: Option<u64>,
}

impl Backend for CpuBackend {
    type Buffer = RefCell<Vec<u32>>;
    type Error = Never;

    fn description(&self) -> String {
        "CPU breadth-first (kernel twins)".to_string()
    }

    fn upload(&mut self, _name: &'static str, words: &[u32]) -> Result<Self::Buffer, Never> {
        Ok(RefCell::new(words.to_vec()))
    }

    fn alloc(&mut self, _name: &'static str, words: usize) -> Result<Self::Buffer, Never> {
        Ok(RefCell::new(vec![0; words.max(1)]))
    }

    fn read(&mut self, buffer: &Self::Buffer, offset: usize, words: usize) -> Result<Vec<u32>, Never> {
        Ok(buffer.borrow()[offset..offset + words].to_vec())
    }

    fn copy(
        &mut self,
        _name: &'static str,
        buffer: &Self::Buffer,
        offset: usize,
        words: usize,
    ) -> Result<Self::Buffer, Never> {
        let mut v = buffer.borrow()[offset..offset + words].to_vec();
        if v.is_empty() {
            v.push(0);
        }
        Ok(RefCell::new(v))
    }

    fn scan(&mut self, values: &Self::Buffer, n: u32) -> Result<Self::Buffer, Never> {
        let v = values.borrow();
        Ok(RefCell::new(pad(simppm_search::twins::scan_sequential(
            &v[..n as usize],
            false,
        ))))
    }

    fn segmented_scan(
        &mut self,
        values: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
    ) -> Result<Self::Buffer, Never> {
        let (v, h) = (values.borrow(), heads.borrow());
        let n = n as usize;
        Ok(RefCell::new(pad(simppm_search::twins::segscan_sequential(
            &v[..n],
            &h[..n],
            false,
        ))))
    }

    fn segment_boxes(
        &mut self,
        points: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
        segments: u32,
    ) -> Result<Self::Buffer, Never> {
        let (p, h) = (points.borrow(), heads.borrow());
        let boxes = simppm_search::twins::segbox_sequential(&p, &h, n as usize, 4);
        let mut words: Vec<u32> = boxes.iter().flatten().map(|v| v.to_bits()).collect();
        words.resize(6 * segments.max(1) as usize, 0);
        Ok(RefCell::new(words))
    }

    fn run(
        &mut self,
        kernel: LevelKernel,
        groups: u32,
        push: &[u32; 8],
        buffers: &[&Self::Buffer],
    ) -> Result<(), Never> {
        if let Some(max) = self.max_binding_bytes {
            for (i, b) in buffers.iter().enumerate() {
                let bytes = 4 * b.borrow().len() as u64;
                assert!(
                    bytes <= max.max(256),
                    "{}: binding {i} holds {bytes} bytes, more than the {max} a binding may",
                    kernel.name()
                );
            }
        }
        // Move the vectors out for the twin and back: no copies. A buffer
        // bound twice would be seen empty the second time: never done.
        let mut taken: Vec<Vec<u32>> = buffers
            .iter()
            .map(|b| std::mem::take(&mut *b.borrow_mut()))
            .collect();
        (kernel.twin())(kernel.workgroup(), groups, push, &mut taken);
        for (b, v) in buffers.iter().zip(taken) {
            *b.borrow_mut() = v;
        }
        Ok(())
    }

    fn default_budget(&self) -> u64 {
        self.budget.unwrap_or(u64::MAX)
    }

    fn max_buffer_bytes(&self) -> u64 {
        self.max_binding_bytes.unwrap_or(u64::MAX)
    }
}

fn pad(mut v: Vec<u32>) -> Vec<u32> {
    if v.is_empty() {
        v.push(0);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn cloud(n: usize, seed: u64, clustered: bool) -> (Vec<Query>, Vec<Photon>) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let point = |rng: &mut rand_pcg::Pcg64| -> [f32; 3] {
            if clustered {
                let c = [0.2f32, 0.7, 0.4];
                let s = if rng.random_bool(0.5) { 0.01 } else { 0.3 };
                [
                    c[0] + s * rng.random_range(-1.0..1.0f32),
                    c[1] + s * rng.random_range(-1.0..1.0f32),
                    c[2] + s * rng.random_range(-1.0..1.0f32),
                ]
            } else {
                [rng.random(), rng.random(), rng.random()]
            }
        };
        let queries = (0..n)
            .map(|i| {
                let p = point(&mut rng);
                Query::new(p, [0.0, 0.0, 1.0], i as u32, [0.5, 0.25, 1.0])
            })
            .collect();
        let photons = (0..4 * n)
            .map(|_| {
                let p = point(&mut rng);
                let z = if rng.random_bool(0.8) { 1.0 } else { -1.0 };
                Photon::facing(p, [0.0, 0.0, z], [rng.random(), rng.random(), rng.random()])
            })
            .collect();
        (queries, photons)
    }

    fn check(queries: &[Query], photons: &[Photon], params: &BfsParams) -> BfsOutput {
        check_on(&mut CpuBackend::default(), queries, photons, params)
    }

    fn check_on(
        backend: &mut CpuBackend,
        queries: &[Query],
        photons: &[Photon],
        params: &BfsParams,
    ) -> BfsOutput {
        let out = search(backend, queries, photons, params, None).expect("cpu");
        let (want, stats) = simppm_search::whole_pass_radiance(queries, photons, &params.search);
        // Same photons, same order, same arithmetic: bit-identical sums.
        assert_eq!(out.radiance, want);
        let pairs = simppm_search::brute_force_pairs(queries, photons, params.search.radius);
        let counts: Vec<u32> = pairs.iter().map(|p| p.len() as u32).collect();
        assert_eq!(out.hits, counts);
        assert_eq!(out.stats.pairs_in_range, stats.pairs_in_range);
        // The same tree as the recursive search (which splits two levels
        // at a time where it can): the same nodes and leaves with the same
        // photons, unless the memory budget forced leaves.
        let tree = |s: &SearchStats| (s.pairs_tested, s.leaves, s.leaf_photons, s.nodes, s.max_depth);
        if out.forced_leaves == 0 && out.groups == 0 {
            assert_eq!(tree(&out.stats), tree(&stats));
        }
        out
    }

    /// On a device that binds little, the inputs are searched in query and
    /// photon groups (each query's sum carrying over from one photon group
    /// to the next) and wide frontiers in batches; every bound buffer stays
    /// within the limit (the backend asserts it) and the answer is the
    /// recursive search's, bit for bit. Dense spots make single nodes whose
    /// children replicate most of their photons.
    #[test]
    fn a_small_binding_limit_groups_the_inputs_with_the_same_answer() {
        let (q, p) = cloud(3000, 7, true);
        let mut spot = p.clone();
        for (i, ph) in spot.iter_mut().enumerate().take(5000) {
            ph.position = [0.2 + 1e-5 * (i % 7) as f32, 0.7, 0.4];
        }
        for (photons, radius) in [(&p, 0.02f32), (&p, 0.2), (&spot, 0.01)] {
            for bytes in [256 << 10, 64 << 10, 16 << 10] {
                let mut backend = CpuBackend {
                    budget: None,
                    max_binding_bytes: Some(bytes),
                };
                let out = check_on(&mut backend, &q, photons, &BfsParams::new(radius));
                let p_group = bytes as usize / 4 / 8;
                assert!(
                    photons.len() <= p_group || out.groups > 0,
                    "{bytes} bytes: no groups"
                );
            }
        }
        // One query among many photons, many queries on one point.
        let one = &q[..1];
        let mut backend = CpuBackend {
            budget: None,
            max_binding_bytes: Some(16 << 10),
        };
        check_on(&mut backend, one, &p, &BfsParams::new(0.3));
        let same: Vec<Query> = q
            .iter()
            .map(|x| Query {
                position: [0.2, 0.7, 0.4],
                ..*x
            })
            .collect();
        check_on(&mut backend, &same, &spot, &BfsParams::new(0.01));
    }

    #[test]
    fn breadth_first_equals_recursive_and_brute_force() {
        for (seed, clustered) in [(1, false), (2, true), (3, true)] {
            let (q, p) = cloud(3000, seed, clustered);
            for radius in [0.003, 0.02, 0.1] {
                let out = check(&q, &p, &BfsParams::new(radius));
                assert!(out.levels > 1);
                assert_eq!(out.batches, 0);
            }
        }
    }

    #[test]
    fn degenerate_inputs() {
        let (q, p) = cloud(500, 4, false);
        // Radius covering everything: every photon in every node.
        check(&q, &p, &BfsParams::new(10.0));
        // All queries at one point.
        let same: Vec<Query> = q
            .iter()
            .map(|x| Query {
                position: [0.5; 3],
                ..*x
            })
            .collect();
        check(&same, &p, &BfsParams::new(0.1));
        // No photons, no queries, zero radius.
        let none = search(&mut CpuBackend::default(), &q, &[], &BfsParams::new(0.1), None).expect("cpu");
        assert!(none.hits.iter().all(|&h| h == 0));
        let none = search(&mut CpuBackend::default(), &[], &p, &BfsParams::new(0.1), None).expect("cpu");
        assert!(none.hits.is_empty());
        check(&q, &p, &BfsParams::new(0.0));
    }

    #[test]
    fn a_small_budget_forces_batches_with_the_same_answer() {
        let (q, p) = cloud(3000, 5, true);
        let free = check(&q, &p, &BfsParams::new(0.05));
        for budget in [2_000_000u64, 600_000, 1] {
            let params = BfsParams {
                memory_budget: Some(budget),
                ..BfsParams::new(0.05)
            };
            let out = check(&q, &p, &params);
            assert!(out.batches > 0 || out.forced_leaves > 0, "budget {budget}");
            assert!(free.peak_bytes > budget);
        }
    }

    #[test]
    fn the_schedule_is_deterministic() {
        let (q, p) = cloud(2000, 6, true);
        let mut a = Vec::new();
        let mut b = Vec::new();
        let params = BfsParams::new(0.04);
        search(
            &mut CpuBackend::default(),
            &q,
            &p,
            &params,
            Some(&mut |s: Snapshot<'_>| a.push((s.name, s.words.to_vec()))),
        )
        .expect("cpu");
        search(
            &mut CpuBackend::default(),
            &q,
            &p,
            &params,
            Some(&mut |s: Snapshot<'_>| b.push((s.name, s.words.to_vec()))),
        )
        .expect("cpu");
        assert!(a.len() > 20);
        assert!(a == b);
    }
}
