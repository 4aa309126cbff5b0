//! One level of the breadth-first search over all active nodes at once, in
//! named steps: partition (split planes, queries scattered by segmented
//! scan, photons flagged and ordered by two segmented scans), next level
//! (children, totals read back, active nodes compacted), leaf radiance.
//! Large nodes are cut into workgroup tiles by the element kernels
//! (chunking); every step's buffers are sized from the counters read back.

use crate::backend::Backend;
use crate::kernels::{LevelKernel, ELEMENT_WORKGROUP, RADIANCE_PHOTONS};
use crate::BfsOutput;
use simppm_search::twins::bfs::{
    self as level, column, mode, node, push, PHOTON_ELEMENT_WORDS, QUERY_ELEMENT_WORDS,
};
use simppm_search::SearchParams;

/// A frontier: the active nodes of one level (or of a batch of one).
pub(crate) struct Frontier<B: Backend> {
    pub(crate) nodes: B::Buffer,
    pub(crate) qe: B::Buffer,
    pub(crate) qn: B::Buffer,
    pub(crate) pe: B::Buffer,
    pub(crate) pn: B::Buffer,
    pub(crate) n: u32,
    pub(crate) q: u32,
    pub(crate) p: u32,
    pub(crate) depth: u32,
    pub(crate) mode: u32,
}

impl<B: Backend> Frontier<B> {
    pub(crate) fn bytes(&self) -> u64 {
        frontier_bytes(self.n, self.q, self.p)
    }
}

pub(crate) fn frontier_bytes(n: u32, q: u32, p: u32) -> u64 {
    u64::from(n) * (node::WORDS as u64 * 4) + u64::from(q) * 20 + u64::from(p) * 20
}

/// Scratch bytes of one level's first phase.
pub(crate) fn phase_a_bytes(n: u32, q: u32, p: u32) -> u64 {
    let n = u64::from(n);
    36 * u64::from(q) + 24 * u64::from(p) + n * (4 + 48 + 2 * 48 + 2 * 4 * (column::COUNT as u64 + 1))
}

pub(crate) fn groups_for(n: u32, wg: u32) -> u32 {
    n.div_ceil(wg).max(1)
}

pub(crate) fn to_words(v: [f32; 3], w: u32) -> [u32; 4] {
    [v[0].to_bits(), v[1].to_bits(), v[2].to_bits(), w]
}

/// What the schedule carries from one group (and frontier) to the next.
pub(crate) struct Schedule<'a> {
    pub(crate) budget: u64,
    pub(crate) max_words: u64,
    pub(crate) r: f32,
    pub(crate) search: &'a SearchParams,
    pub(crate) step: u32,
    pub(crate) query_base: usize,
    pub(crate) photon_base: usize,
}

/// A query group's buffers that every photon group adds to.
pub(crate) struct Accumulators<B: Backend> {
    pub(crate) q_normal: B::Buffer,
    pub(crate) sums: B::Buffer,
    pub(crate) hits: B::Buffer,
    pub(crate) tested: B::Buffer,
    /// Glossy queries: their lobe records (a placeholder otherwise).
    pub(crate) lobes: B::Buffer,
    /// Whether the queries weigh photons by their lobes.
    pub(crate) weighted: bool,
    /// Listing pairs: where each query's photons in range start in
    /// `pairs`, and `pairs` (placeholders otherwise).
    pub(crate) pair_offsets: B::Buffer,
    pub(crate) pairs: B::Buffer,
    /// Whether the queries list their photons in range, and which of
    /// each query's pairs (by number) the listing writes.
    pub(crate) list: bool,
    pub(crate) window: (u32, u32),
}

/// The push-constant words every level kernel shares (`glsl/common/bfs.glsl`).
#[derive(Clone, Copy)]
pub(crate) struct PushBase {
    pub(crate) r: f32,
    pub(crate) leaf_queries: u32,
    pub(crate) stall_levels: u32,
}

impl PushBase {
    /// The words for a dispatch over `n` elements in frontier mode `m`.
    pub(crate) fn words(self, n: u32, m: u32) -> [u32; 8] {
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
pub(crate) struct PhotonInputs<B: Backend> {
    pub(crate) p_dir: B::Buffer,
    pub(crate) p_flux: B::Buffer,
}

/// Phase A of one level: every node's queries partitioned between its
/// children, the children's boxes, each photon's flags and ranks in both
/// children, the child records and the scan of their count columns, with
/// the column totals read back (the only words the host reads). Its three
/// parts are released at three moments, as early as they can be.
pub(crate) struct Partition<B: Backend> {
    /// Needed only within phase A (and by an observer).
    pub(crate) scratch: PartitionScratch<B>,
    /// Needed until the photons are scattered.
    pub(crate) ranks: PhotonRanks<B>,
    /// Needed until the leaves' radiance is summed.
    pub(crate) records: LevelRecords<B>,
}

/// See [`Partition`].
pub(crate) struct PartitionScratch<B: Backend> {
    pub(crate) flags: B::Buffer,
    pub(crate) heads: B::Buffer,
    pub(crate) lrank: B::Buffer,
    pub(crate) heads2: B::Buffer,
    pub(crate) split: B::Buffer,
    pub(crate) boxes: B::Buffer,
}

/// Each photon's flags and ranks in the left and right children.
pub(crate) struct PhotonRanks<B: Backend> {
    pub(crate) fl: B::Buffer,
    pub(crate) frr: B::Buffer,
    pub(crate) rl: B::Buffer,
    pub(crate) rr: B::Buffer,
}

/// The partitioned queries, the child records and their count scan.
pub(crate) struct LevelRecords<B: Backend> {
    pub(crate) qp: B::Buffer,
    pub(crate) qc: B::Buffer,
    pub(crate) children: B::Buffer,
    pub(crate) scan: B::Buffer,
    pub(crate) totals: Vec<u32>,
    pub(crate) largest_leaf: u32,
}

/// Phase B of one level: the next frontier's buffers (active children
/// only), the leaves and their photon lists.
pub(crate) struct NextLevel<B: Backend> {
    pub(crate) pe: B::Buffer,
    pub(crate) pn: B::Buffer,
    pub(crate) leaf_pe: B::Buffer,
    pub(crate) qe: B::Buffer,
    pub(crate) qn: B::Buffer,
    pub(crate) nodes: B::Buffer,
    pub(crate) leaves: B::Buffer,
    pub(crate) n: u32,
    pub(crate) q: u32,
    pub(crate) p: u32,
    pub(crate) leaves_n: u32,
    pub(crate) leaf_p: u32,
    pub(crate) work: u32,
}

/// Runs phase A of `fr`'s level. `None`: the next level would not fit and
/// the frontier (of two or more nodes) must be split instead; a single node
/// that cannot fit is rerun with its children forced to be leaves.
pub(crate) fn partition<B: Backend>(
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
pub(crate) fn next_level<B: Backend>(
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
pub(crate) fn leaf_radiance<B: Backend>(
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
        let list = if acc.list { mode::PAIRS } else { 0 };
        let mut pr = pb.words(next.work, mode | weighted | list);
        pr[push::LEAVES] = next.leaves_n;
        pr[push::PHOTON_START] = start;
        if acc.list {
            pr[push::WINDOW_START] = acc.window.0;
            pr[push::WINDOW_END] = acc.window.1;
        }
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
                &acc.pair_offsets,
                &acc.pairs,
            ],
        )?;
    }
    Ok(())
}
