//! The kernels of one level of the breadth-first search (`glsl/bfs_*.comp`)
//! and their CPU twins: same buffers in the same order, same push
//! constants, one loop iteration per GPU invocation, the same float
//! operations in the same order, so the CPU breadth-first backend and the
//! Vulkan backend produce the same buffers bit for bit.
//!
//! Records live in u32 buffers (floats as their bits), as the GPU sees them:
//!
//! - **node** ([`node`], 12 words): query range and photon range in this
//!   level's element buffers, the exact box of its queries, the count of
//!   levels in a row that shed no photon, and (for children) a status;
//! - **query element** (4 words): position xyz and the query's index;
//! - **photon element** (4 words): position xyz and the photon's index,
//!   so that clipping and the leaves read positions in order instead of
//!   gathering them by index; photon indices of a node stay ascending,
//!   because every scatter is stable;
//! - **leaf** ([`leaf`], 8 words): query range in the partitioned query
//!   buffer, photon range in the leaf photon buffer, first work item.
//!
//! Per level, with N nodes, Q query elements and P photon elements:
//!
//! 1. `bfs_split` (Q): split plane per node (midpoint of the longest axis of
//!    its box), left flag and segment head per query;
//! 2. segmented exclusive scan of the left flags → left rank;
//! 3. `bfs_query_scatter` (Q): stable partition of every node's queries,
//!    left child first; child id and child heads per query, split counts;
//! 4. segmented box reduction of the partitioned queries → child boxes;
//! 5. `bfs_photon_flags` (P): each photon against both children's boxes
//!    grown by r (the largest radius of the queries); two flags and a head
//!    per photon;
//! 6. two segmented exclusive scans → ranks in the left and right lists;
//! 7. `bfs_children` (2N): child records (counts, box, stall, status:
//!    dropped, leaf or active) and the six count columns;
//! 8. one exclusive scan over the six columns at once;
//! 9. `bfs_totals` (1): the column totals, the only words read back;
//! 10. `bfs_photon_scatter` (P), `bfs_query_compact` (Q), `bfs_node_compact`
//!     (2N): the next level's element buffers and node list (active
//!     children only), the leaves and their photon lists;
//! 11. `bfs_radiance` (one workgroup per leaf chunk of WG queries).

/// Queries per work item (and invocations per workgroup) of the radiance
/// kernel; photons are staged through shared memory in tiles of as many.
pub const RADIANCE_WORKGROUP: u32 = 64;
/// Photons of a leaf that one radiance dispatch sums per query; a leaf
/// with more is summed over several dispatches, each continuing the sums
/// of the last, in order. Lavapipe (Mesa's gallivm) ends every loop of a
/// shader invocation after 65 535 iterations in all
/// (`LP_MAX_TGSI_LOOP_ITERATIONS`): a query of a leaf of 94 000 photons
/// summed only about 63 500 of them, so dense spots lost photons. This
/// keeps an invocation's loops under 34 000 iterations on any driver.
pub const RADIANCE_PHOTONS: u32 = 32768;

/// Words of the level kernels' push constants (`glsl/common/bfs.glsl`).
pub mod push {
    /// Elements (or children, or work items) of the launch.
    pub const N: usize = 0;
    /// Mode bits: [`super::mode::ROOT`], [`super::mode::FORCE_LEAVES`].
    pub const MODE: usize = 1;
    /// Workgroups per row of the 2-D grid (not used by the twins).
    pub const GROUPS_X: usize = 2;
    /// The largest search radius of the queries, f32 bits: what
    /// `bfs_photon_flags` grows the child boxes by (each query's own radius,
    /// for its pairs, is the fourth word of its flux sum in `bfs_radiance`).
    pub const RADIUS: usize = 3;
    /// `bfs_children`: leaf threshold on queries.
    pub const LEAF_QUERIES: usize = 4;
    /// `bfs_radiance`: the first photon of each leaf this dispatch sums
    /// (it sums at most [`RADIANCE_PHOTONS`](super::RADIANCE_PHOTONS) from there).
    pub const PHOTON_START: usize = 4;
    /// Stall threshold (levels without shedding a photon).
    pub const STALL_LEVELS: usize = 5;
    /// `bfs_radiance` in mode [`super::mode::PAIRS`]: the first of a
    /// query's pairs to write (the pairs buffer holds those from here on).
    pub const WINDOW_START: usize = 5;
    /// Children of the level (2N): the length of one count column.
    pub const CHILDREN: usize = 6;
    /// `bfs_radiance` in mode [`super::mode::PAIRS`]: one past the last of
    /// a query's pairs to write.
    pub const WINDOW_END: usize = 6;
    /// `bfs_radiance`: the number of leaves.
    pub const LEAVES: usize = 7;
    /// `bfs_children`: the widest query box of a leaf of at most
    /// `LEAF_QUERIES` queries (f32 bits, [`crate::SearchParams::leaf_extent_limit`]).
    pub const LEAF_EXTENT: usize = 7;
    /// Push-constant words.
    pub const WORDS: u32 = 8;
}

/// Mode bits.
pub mod mode {
    /// The virtual level above the root: every query goes left, the left
    /// child is the root (photons clipped to its box), the right is empty.
    pub const ROOT: u32 = 1;
    /// Children that would be active become leaves (the memory budget
    /// cannot hold another level of this frontier).
    pub const FORCE_LEAVES: u32 = 2;
    /// `bfs_radiance`: the queries are glossy; each weighs its photons by
    /// its BSDF record ([`crate::lobe::Lobe`], binding 9) instead of the
    /// facing test.
    pub const WEIGHTED: u32 = 4;
    /// `bfs_radiance`: each query lists its photons in range (their
    /// indices, binding 11, from its offset in binding 10) instead of
    /// summing them.
    pub const PAIRS: u32 = 8;
}

/// Node and child record layout.
pub mod node {
    /// First query element.
    pub const Q_OFF: usize = 0;
    /// Query elements.
    pub const Q_CNT: usize = 1;
    /// First photon element.
    pub const P_OFF: usize = 2;
    /// Photon elements.
    pub const P_CNT: usize = 3;
    /// Box minimum xyz (f32 bits).
    pub const MIN: usize = 4;
    /// Box maximum xyz (f32 bits).
    pub const MAX: usize = 7;
    /// Levels in a row that shed no photon.
    pub const STALLED: usize = 10;
    /// Child status: [`super::status`].
    pub const STATUS: usize = 11;
    /// Words per record.
    pub const WORDS: usize = 12;
}

/// Child status.
pub mod status {
    /// No query or no photon: nothing to do.
    pub const DROP: u32 = 0;
    /// Brute-forced by `bfs_radiance`.
    pub const LEAF: u32 = 1;
    /// Split further at the next level.
    pub const ACTIVE: u32 = 2;
}

/// Leaf record layout.
pub mod leaf {
    /// First query element in the partitioned query buffer.
    pub const Q_OFF: usize = 0;
    /// Queries.
    pub const Q_CNT: usize = 1;
    /// First photon element in the leaf photon buffer.
    pub const P_OFF: usize = 2;
    /// Photons.
    pub const P_CNT: usize = 3;
    /// First work item (chunk of WG queries) of the leaf.
    pub const W_OFF: usize = 4;
    /// Words per record.
    pub const WORDS: usize = 8;
}

/// The count columns of `bfs_children`, scanned together.
pub mod column {
    /// 1 per active child: its index in the next node list.
    pub const ACTIVE: usize = 0;
    /// Queries of active children: their offset in the next query buffer.
    pub const ACTIVE_QUERIES: usize = 1;
    /// Photons of active children: their offset in the next photon buffer.
    pub const ACTIVE_PHOTONS: usize = 2;
    /// 1 per leaf child: its index in the leaf list.
    pub const LEAVES: usize = 3;
    /// Photons of leaf children: their offset in the leaf photon buffer.
    pub const LEAF_PHOTONS: usize = 4;
    /// Work items (chunks of WG queries) of leaf children.
    pub const LEAF_WORK: usize = 5;
    /// Columns.
    pub const COUNT: usize = 6;
}

/// Words per query element.
pub const QUERY_ELEMENT_WORDS: usize = 4;
/// Words per photon element.
pub const PHOTON_ELEMENT_WORDS: usize = 4;

#[inline]
fn f(bits: u32) -> f32 {
    f32::from_bits(bits)
}

/// The box of a record at `base` (min xyz, max xyz).
#[inline]
fn record_box(words: &[u32], base: usize) -> ([f32; 3], [f32; 3]) {
    let at = |k: usize| f(words[base + k]);
    (
        [at(node::MIN), at(node::MIN + 1), at(node::MIN + 2)],
        [at(node::MAX), at(node::MAX + 1), at(node::MAX + 2)],
    )
}

/// The axis of largest extent and that extent: the same rule as
/// [`crate::Aabb::longest_axis`].
#[inline]
pub fn longest_axis(min: [f32; 3], max: [f32; 3]) -> (usize, f32) {
    let e = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
    let axis = if e[0] >= e[1] && e[0] >= e[2] {
        0
    } else if e[1] >= e[2] {
        1
    } else {
        2
    };
    (axis, e[axis])
}

/// Whether a coordinate goes to the left child for a node box: below the
/// midpoint of the longest axis, or, when rounding puts the midpoint on the
/// minimum (an extent of a few ulps), equal to it. With `min < max` both
/// sides are then non-empty: the minimum goes left, the maximum right.
#[inline]
pub fn goes_left(c: f32, min: f32, max: f32) -> bool {
    let plane = 0.5 * (min + max);
    if plane == min {
        c <= plane
    } else {
        c < plane
    }
}

/// [`crate::Aabb::grown_conservatively`] on a record's box, then whether
/// `p` lies inside (closed): the same operations in the same order.
#[inline]
pub fn in_reach(min: [f32; 3], max: [f32; 3], r: f32, p: [f32; 3]) -> bool {
    let b = crate::Aabb { min, max }.grown_conservatively(r);
    b.contains(p)
}

/// `bfs_split.comp`: buffers `[nodes, qe, qn, flags, heads]`, one
/// invocation per query element.
pub fn split(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let root = push[push::MODE] & mode::ROOT != 0;
    let (inputs, out) = b.split_at_mut(3);
    let (nodes, qe, qn) = (&inputs[0], &inputs[1], &inputs[2]);
    let (flags, heads) = out.split_at_mut(1);
    for i in 0..n {
        let base = qn[i] as usize * node::WORDS;
        let left = if root {
            true
        } else {
            let (min, max) = record_box(nodes, base);
            let (axis, _) = longest_axis(min, max);
            goes_left(f(qe[i * QUERY_ELEMENT_WORDS + axis]), min[axis], max[axis])
        };
        flags[0][i] = u32::from(left);
        heads[0][i] = u32::from(i == nodes[base + node::Q_OFF] as usize);
    }
}

/// `bfs_query_scatter.comp`: buffers `[nodes, qe, qn, flags, lrank, qp,
/// qc, heads2, split]`: the stable partition of every node's queries (left
/// child first) into `qp`, the child id `2·node + side` of every element in
/// `qc`, child heads in `heads2`, and each node's left count in `split`.
pub fn query_scatter(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let (inputs, out) = b.split_at_mut(5);
    let (nodes, qe, qn, flags, lrank) = (&inputs[0], &inputs[1], &inputs[2], &inputs[3], &inputs[4]);
    let (qp, rest) = out.split_at_mut(1);
    let (qc, rest) = rest.split_at_mut(1);
    let (heads2, split) = rest.split_at_mut(1);
    for i in 0..n {
        let id = qn[i] as usize;
        let base = id * node::WORDS;
        let q_off = nodes[base + node::Q_OFF] as usize;
        let last = q_off + nodes[base + node::Q_CNT] as usize - 1;
        let left_count = (lrank[last] + flags[last]) as usize;
        let rank = lrank[i] as usize;
        let left = flags[i] != 0;
        let dest = if left {
            q_off + rank
        } else {
            q_off + left_count + (i - q_off - rank)
        };
        qp[0][dest * 4..dest * 4 + 4].copy_from_slice(&qe[i * 4..i * 4 + 4]);
        qc[0][dest] = 2 * id as u32 + u32::from(!left);
        heads2[0][dest] = u32::from(dest == q_off || dest == q_off + left_count);
        if i == q_off {
            split[0][id] = left_count as u32;
        }
    }
}

/// `bfs_photon_flags.comp`: buffers `[nodes, split, pe, pn, boxes, fl, fr,
/// heads]`: each photon element against the reach of both children (child
/// boxes from the segmented box reduction, 6 floats each, grown by r); a
/// child without queries reaches nothing.
pub fn photon_flags(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let r = f(push[push::RADIUS]);
    let (inputs, out) = b.split_at_mut(5);
    let (nodes, split, pe, pn, boxes) = (&inputs[0], &inputs[1], &inputs[2], &inputs[3], &inputs[4]);
    let (fl, rest) = out.split_at_mut(1);
    let (fr, heads) = rest.split_at_mut(1);
    for j in 0..n {
        let id = pn[j] as usize;
        let base = id * node::WORDS;
        let q_cnt = nodes[base + node::Q_CNT];
        let left_count = split[id];
        let e = j * PHOTON_ELEMENT_WORDS;
        let p = [f(pe[e]), f(pe[e + 1]), f(pe[e + 2])];
        let reach = |side: usize, count: u32| -> u32 {
            if count == 0 {
                return 0;
            }
            let c = (2 * id + side) * 6;
            let min = [f(boxes[c]), f(boxes[c + 1]), f(boxes[c + 2])];
            let max = [f(boxes[c + 3]), f(boxes[c + 4]), f(boxes[c + 5])];
            u32::from(in_reach(min, max, r, p))
        };
        fl[0][j] = reach(0, left_count);
        fr[0][j] = reach(1, q_cnt - left_count);
        heads[0][j] = u32::from(j == nodes[base + node::P_OFF] as usize);
    }
}

/// `bfs_children.comp`: buffers `[nodes, split, boxes, fl, rl, fr, rr,
/// children, counts, max_leaf]`, one invocation per child `c = 2·node +
/// side`: the child record (query range in the partitioned buffer, photon
/// count, box, stall count, status) and its entries in the six count
/// columns (`counts[k·C + c]`, C = 2N; the invocation of child 0 also
/// writes the trailing zero at `counts[6C]`, so that the exclusive scan
/// ends in the grand total); a leaf raises `max_leaf[0]` (atomic maximum)
/// to its photon count. Work items are chunks of
/// [`RADIANCE_WORKGROUP`] queries (specialization constant 1 of
/// the shader).
pub fn children(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let m = push[push::MODE];
    let leaf_queries = push[push::LEAF_QUERIES];
    let leaf_extent = f(push[push::LEAF_EXTENT]);
    let stall_levels = push[push::STALL_LEVELS];
    let (inputs, out) = b.split_at_mut(7);
    let (nodes, split, boxes, fl, rl, fr, rr) = (
        &inputs[0], &inputs[1], &inputs[2], &inputs[3], &inputs[4], &inputs[5], &inputs[6],
    );
    let (children, rest) = out.split_at_mut(1);
    let (counts, max_leaf) = rest.split_at_mut(1);
    let (children, counts, max_leaf) = (&mut children[0], &mut counts[0], &mut max_leaf[0]);
    for c in 0..n {
        let id = c / 2;
        let side = c % 2;
        let base = id * node::WORDS;
        let q_off = nodes[base + node::Q_OFF];
        let q_cnt = nodes[base + node::Q_CNT];
        let p_off = nodes[base + node::P_OFF] as usize;
        let p_cnt = nodes[base + node::P_CNT];
        let left_count = split[id];
        let (cq_off, cq_cnt) = if side == 0 {
            (q_off, left_count)
        } else {
            (q_off + left_count, q_cnt - left_count)
        };
        let (flags, ranks) = if side == 0 { (fl, rl) } else { (fr, rr) };
        let cp_cnt = if p_cnt == 0 {
            0
        } else {
            let last = p_off + p_cnt as usize - 1;
            ranks[last] + flags[last]
        };
        let stalled = if m & mode::ROOT != 0 {
            0
        } else if cp_cnt == p_cnt {
            nodes[base + node::STALLED] + 1
        } else {
            0
        };
        let cb = c * 6;
        let (min, max) = if cq_cnt == 0 {
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3])
        } else {
            (
                [f(boxes[cb]), f(boxes[cb + 1]), f(boxes[cb + 2])],
                [f(boxes[cb + 3]), f(boxes[cb + 4]), f(boxes[cb + 5])],
            )
        };
        let (_, extent) = longest_axis(min, max);
        let st = if cq_cnt == 0 || cp_cnt == 0 {
            status::DROP
        } else if (cq_cnt <= leaf_queries && extent <= leaf_extent)
            || extent <= 0.0
            || stalled >= stall_levels
            || m & mode::FORCE_LEAVES != 0
        {
            status::LEAF
        } else {
            status::ACTIVE
        };
        let r = &mut children[c * node::WORDS..(c + 1) * node::WORDS];
        r[node::Q_OFF] = cq_off;
        r[node::Q_CNT] = cq_cnt;
        r[node::P_OFF] = 0;
        r[node::P_CNT] = cp_cnt;
        for k in 0..3 {
            r[node::MIN + k] = min[k].to_bits();
            r[node::MAX + k] = max[k].to_bits();
        }
        r[node::STALLED] = stalled;
        r[node::STATUS] = st;
        let active = st == status::ACTIVE;
        let is_leaf = st == status::LEAF;
        let col = |k: usize| k * n + c;
        counts[col(column::ACTIVE)] = u32::from(active);
        counts[col(column::ACTIVE_QUERIES)] = if active { cq_cnt } else { 0 };
        counts[col(column::ACTIVE_PHOTONS)] = if active { cp_cnt } else { 0 };
        counts[col(column::LEAVES)] = u32::from(is_leaf);
        counts[col(column::LEAF_PHOTONS)] = if is_leaf { cp_cnt } else { 0 };
        if is_leaf {
            max_leaf[0] = max_leaf[0].max(cp_cnt);
        }
        counts[col(column::LEAF_WORK)] = if is_leaf {
            cq_cnt.div_ceil(RADIANCE_WORKGROUP)
        } else {
            0
        };
        if c == 0 {
            counts[column::COUNT * n] = 0;
        }
    }
}

/// The exclusive column scan `s` at child `c` of column `k` (C children):
/// the offset of child `c` within column `k`.
#[inline]
pub fn column_offset(s: &[u32], k: usize, children: usize, c: usize) -> u32 {
    s[k * children + c].wrapping_sub(s[k * children])
}

/// `bfs_totals.comp`: buffers `[scan, totals]`: `totals[k]` is the total
/// of column k (one invocation).
pub fn totals(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::CHILDREN] as usize;
    let (s, t) = b.split_at_mut(1);
    for k in 0..column::COUNT {
        t[0][k] = s[0][(k + 1) * n].wrapping_sub(s[0][k * n]);
    }
}

/// `bfs_photon_scatter.comp`: buffers `[pe, pn, fl, rl, fr, rr, children,
/// scan, next_pe, next_pn, leaf_pe]`: every photon element goes to each
/// child it reaches, at its rank, in the next level's lists (active child)
/// or the leaf photon list (leaf child).
pub fn photon_scatter(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let cn = push[push::CHILDREN] as usize;
    let (inputs, out) = b.split_at_mut(8);
    let (pe, pn, fl, rl, fr, rr, children, s) = (
        &inputs[0], &inputs[1], &inputs[2], &inputs[3], &inputs[4], &inputs[5], &inputs[6], &inputs[7],
    );
    let (next_pe, rest) = out.split_at_mut(1);
    let (next_pn, leaf_pe) = rest.split_at_mut(1);
    for j in 0..n {
        for (side, flags, ranks) in [(0, fl, rl), (1, fr, rr)] {
            if flags[j] == 0 {
                continue;
            }
            let c = 2 * pn[j] as usize + side;
            let st = children[c * node::WORDS + node::STATUS];
            let src = &pe[j * PHOTON_ELEMENT_WORDS..(j + 1) * PHOTON_ELEMENT_WORDS];
            if st == status::ACTIVE {
                let dst = (column_offset(s, column::ACTIVE_PHOTONS, cn, c) + ranks[j]) as usize;
                next_pe[0][dst * PHOTON_ELEMENT_WORDS..(dst + 1) * PHOTON_ELEMENT_WORDS].copy_from_slice(src);
                next_pn[0][dst] = column_offset(s, column::ACTIVE, cn, c);
            } else if st == status::LEAF {
                let dst = (column_offset(s, column::LEAF_PHOTONS, cn, c) + ranks[j]) as usize;
                leaf_pe[0][dst * PHOTON_ELEMENT_WORDS..(dst + 1) * PHOTON_ELEMENT_WORDS].copy_from_slice(src);
            }
        }
    }
}

/// `bfs_query_compact.comp`: buffers `[qp, qc, children, scan, next_qe,
/// next_qn]`: the query elements of active children, in order, into the
/// next level's buffers.
pub fn query_compact(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let cn = push[push::CHILDREN] as usize;
    let (inputs, out) = b.split_at_mut(4);
    let (qp, qc, children, s) = (&inputs[0], &inputs[1], &inputs[2], &inputs[3]);
    let (next_qe, next_qn) = out.split_at_mut(1);
    for i in 0..n {
        let c = qc[i] as usize;
        let r = c * node::WORDS;
        if children[r + node::STATUS] != status::ACTIVE {
            continue;
        }
        let dst = (column_offset(s, column::ACTIVE_QUERIES, cn, c) + (i as u32 - children[r + node::Q_OFF]))
            as usize;
        next_qe[0][dst * 4..dst * 4 + 4].copy_from_slice(&qp[i * 4..i * 4 + 4]);
        next_qn[0][dst] = column_offset(s, column::ACTIVE, cn, c);
    }
}

/// `bfs_node_compact.comp`: buffers `[children, scan, next_nodes, leaves]`,
/// one invocation per child: active children become the next level's
/// nodes (with their new offsets), leaf children leaf records.
pub fn node_compact(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let (inputs, out) = b.split_at_mut(2);
    let (children, s) = (&inputs[0], &inputs[1]);
    let (next_nodes, leaves) = out.split_at_mut(1);
    for c in 0..n {
        let r = &children[c * node::WORDS..(c + 1) * node::WORDS];
        match r[node::STATUS] {
            status::ACTIVE => {
                let k = column_offset(s, column::ACTIVE, n, c) as usize;
                let d = &mut next_nodes[0][k * node::WORDS..(k + 1) * node::WORDS];
                d.copy_from_slice(r);
                d[node::Q_OFF] = column_offset(s, column::ACTIVE_QUERIES, n, c);
                d[node::P_OFF] = column_offset(s, column::ACTIVE_PHOTONS, n, c);
                d[node::STATUS] = status::ACTIVE;
            }
            status::LEAF => {
                let l = column_offset(s, column::LEAVES, n, c) as usize;
                let d = &mut leaves[0][l * leaf::WORDS..(l + 1) * leaf::WORDS];
                d[leaf::Q_OFF] = r[node::Q_OFF];
                d[leaf::Q_CNT] = r[node::Q_CNT];
                d[leaf::P_OFF] = column_offset(s, column::LEAF_PHOTONS, n, c);
                d[leaf::P_CNT] = r[node::P_CNT];
                d[leaf::W_OFF] = column_offset(s, column::LEAF_WORK, n, c);
                d[5] = 0;
                d[6] = 0;
                d[7] = 0;
            }
            _ => {}
        }
    }
}

/// `bfs_radiance.comp`: buffers `[leaves, qp, leaf_pe, q_normal,
/// p_direction, p_flux, sums, hits, tested, lobes, pair_offsets, pairs]` (the query normal's fourth
/// word is its depth limit, the photon direction's its packed normal, the
/// photon flux's its depth), one workgroup per work item (a chunk of WG
/// queries of one leaf, found by binary search over the leaves' first work
/// items). Each query continues its flux sum (`sums`, 4 words a query: the
/// sum over earlier photon groups and dispatches, zero at first, and the
/// query's own radius in the fourth word, written back unchanged) with its
/// leaf's photons `PHOTON_START ..` (at most [`RADIANCE_PHOTONS`]
/// of them) in range of its radius (`|p − q|² < r_q²`) that it accepts
/// (`crate::accepts`), in leaf order
/// (ascending photon index), and writes it back, adding its hit count and
/// the photons it tested to `hits` and `tested`, all at its own index.
/// In mode [`mode::WEIGHTED`] the queries are glossy: a photon counts by
/// [`crate::lobe::accepts_glossy`] (no facing test) and adds its flux
/// times the query's BSDF ([`crate::lobe::Lobe::eval`], [`crate::lobe::WORDS`]
/// words a query in `lobes`); otherwise `lobes` is not read. In mode
/// [`mode::PAIRS`] each query lists its photons in range instead: the
/// indices (the leaf elements' fourth words) of its pairs numbered
/// `hits[query] ..` in leaf order go to `pairs[pair_offsets[query] + k −
/// WINDOW_START]` for the numbers `k` in [`push::WINDOW_START`,
/// [`push::WINDOW_END`]) (a query whose pairs exceed one binding is listed
/// in windows), and `sums` is not written. The host multiplies each sum by the query's filter and the
/// kernel normalisation at the end (`simppm_scheduler::search`), so a search
/// split into photon groups sums in the same order as one that is not.
pub fn radiance(wg: u32, groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let _ = groups;
    let items = push[push::N];
    let leaves_n = push[push::LEAVES] as usize;
    let start = push[push::PHOTON_START] as usize;
    let (inputs, out) = b.split_at_mut(6);
    let (leaves, qp, leaf_pe, q_normal, p_dir, p_flux) = (
        &inputs[0], &inputs[1], &inputs[2], &inputs[3], &inputs[4], &inputs[5],
    );
    let (sums, rest) = out.split_at_mut(1);
    let (hits_out, rest) = rest.split_at_mut(1);
    let (tested, rest) = rest.split_at_mut(1);
    let (lobes, rest) = rest.split_at_mut(1);
    let (pair_offsets, pairs) = rest.split_at_mut(1);
    let weighted = push[push::MODE] & mode::WEIGHTED != 0;
    let list = push[push::MODE] & mode::PAIRS != 0;
    let lobes: &[crate::lobe::Lobe] = if weighted {
        bytemuck::cast_slice(&lobes[0])
    } else {
        &[]
    };
    let v3 = |buf: &[u32], i: usize| [f(buf[i * 4]), f(buf[i * 4 + 1]), f(buf[i * 4 + 2])];
    for w in 0..items {
        // The last leaf whose first work item is at most w.
        let (mut lo, mut hi) = (0usize, leaves_n - 1);
        while lo < hi {
            let mid = (lo + hi).div_ceil(2);
            if leaves[mid * leaf::WORDS + leaf::W_OFF] <= w {
                lo = mid;
            } else {
                hi = mid - 1;
            }
        }
        let l = &leaves[lo * leaf::WORDS..(lo + 1) * leaf::WORDS];
        let (q_off, q_cnt, p_off, p_cnt) = (
            l[leaf::Q_OFF] as usize,
            l[leaf::Q_CNT],
            l[leaf::P_OFF] as usize,
            l[leaf::P_CNT] as usize,
        );
        if start >= p_cnt {
            continue;
        }
        let end = p_cnt.min(start + RADIANCE_PHOTONS as usize);
        for lane in 0..wg {
            let local = (w - l[leaf::W_OFF]) * wg + lane;
            if local >= q_cnt {
                continue;
            }
            let e = q_off + local as usize;
            let q = v3(qp, e);
            let index = qp[e * 4 + 3] as usize;
            let normal = v3(q_normal, index);
            let depth_limit = q_normal[index * 4 + 3];
            let mut sum = v3(&sums[0], index);
            let r = f(sums[0][index * 4 + 3]);
            let r2 = r * r;
            let mut hits = 0u32;
            let (offset, before) = if list {
                (pair_offsets[0][index] as usize, hits_out[0][index])
            } else {
                (0, 0)
            };
            let window = push[push::WINDOW_START]..push[push::WINDOW_END];
            for e in p_off + start..p_off + end {
                let p = v3(leaf_pe, e);
                let pi = leaf_pe[e * PHOTON_ELEMENT_WORDS + 3] as usize;
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                let in_range = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2;
                if in_range && list {
                    let k = before + hits;
                    if window.contains(&k) {
                        pairs[0][offset + (k - window.start) as usize] = pi as u32;
                    }
                    hits += 1;
                } else if in_range {
                    hits += 1;
                    let dir = v3(p_dir, pi);
                    let pn = crate::decode_normal(p_dir[pi * 4 + 3]);
                    if weighted {
                        if crate::lobe::accepts_glossy(normal, depth_limit, pn, p_flux[pi * 4 + 3]) {
                            let w = lobes[index].eval(dir);
                            let flux = v3(p_flux, pi);
                            sum[0] += flux[0] * w[0];
                            sum[1] += flux[1] * w[1];
                            sum[2] += flux[2] * w[2];
                        }
                    } else if crate::accepts_parts(normal, depth_limit, dir, pn, p_flux[pi * 4 + 3]) {
                        let flux = v3(p_flux, pi);
                        sum[0] += flux[0];
                        sum[1] += flux[1];
                        sum[2] += flux[2];
                    }
                }
            }
            if !list {
                for k in 0..3 {
                    sums[0][index * 4 + k] = sum[k].to_bits();
                }
            }
            hits_out[0][index] = hits_out[0][index].wrapping_add(hits);
            tested[0][index] = tested[0][index].wrapping_add((end - start) as u32);
        }
    }
}

/// `bfs_rebase.comp`: buffers `[words]`, for splitting a frontier into
/// batches: mode 0, `n` node records whose query and photon offsets drop by
/// `push[3]` and `push[4]`; mode 1, `n` node ids that drop by `push[3]`.
pub fn rebase(_wg: u32, _groups: u32, push: &[u32], b: &mut [Vec<u32>]) {
    let n = push[push::N] as usize;
    let (a, p) = (push[3], push[4]);
    let w = &mut b[0];
    if push[push::MODE] == 0 {
        for i in 0..n {
            w[i * node::WORDS + node::Q_OFF] -= a;
            w[i * node::WORDS + node::P_OFF] -= p;
        }
    } else {
        for v in &mut w[..n] {
            *v -= a;
        }
    }
}
