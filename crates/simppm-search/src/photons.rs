//! The photon lists of the recursive search: a node's list (records of
//! position and index, clipped level by level) and a leaf's (positions as a
//! padded structure of arrays for the vectorised distance loop).

use crate::geometry::Aabb;
use crate::Photon;
use glam::Vec4;
use std::cell::RefCell;
use std::sync::Mutex;

/// Records per chunk of a node's list (64 KiB).
const CHUNK: usize = 4096;

/// One chunk of a node's list.
type Chunk = Box<[[f32; 4]; CHUNK]>;

/// A node's photons in ascending index order: one 16-byte record per
/// photon, `[x, y, z, index as f32 bits]`, in fixed-size chunks. Carrying
/// the position along makes every level's clipping stream through its
/// parent's list instead of gathering positions by index (a cache miss per
/// photon); one record per photon makes a copy one load and one store, and
/// a box test four SIMD comparisons. Chunks let a child grow as its parent
/// is read, with no count pass first and no more memory than it keeps
/// (within one chunk).
#[derive(Default)]
pub(crate) struct NodePhotons {
    /// Full chunks, then the last (partly filled) one.
    chunks: Vec<Chunk>,
    len: usize,
}

/// Most chunks kept for reuse (256 MiB).
const POOL_CHUNKS: usize = 4096;

/// Chunks of finished nodes, reused by the next nodes (of any thread: with
/// work stealing, a list is often dropped by another thread than the one
/// that took it). Fresh allocations cost page faults and zeroing, which at
/// 10^7 photons took more time than the clipping itself. The chunks stay
/// allocated for the next search (the renderer searches every pass with
/// similar sizes).
static POOL: Mutex<Vec<Chunk>> = Mutex::new(Vec::new());

thread_local! {
    /// The current leaf's photons (a leaf does not recurse: one per thread).
    static LEAF: RefCell<LeafPhotons> = RefCell::new(LeafPhotons::default());
}

/// The pool, also after a panic elsewhere (its chunks are plain data).
fn pool() -> std::sync::MutexGuard<'static, Vec<Chunk>> {
    POOL.lock().unwrap_or_else(|e| e.into_inner())
}

fn take_chunk() -> Chunk {
    pool().pop().unwrap_or_else(|| Box::new([[0.0; 4]; CHUNK]))
}

impl Drop for NodePhotons {
    fn drop(&mut self) {
        let mut p = pool();
        let room = POOL_CHUNKS.saturating_sub(p.len());
        p.extend(self.chunks.drain(..).take(room));
    }
}

/// Appends records to a list under construction, branch-free: every
/// record offered is written at the end, and the end advances only past
/// those kept.
struct Appender {
    list: NodePhotons,
    current: Chunk,
    /// Records in `current`, always below `CHUNK`.
    w: usize,
}

impl Appender {
    fn new() -> Self {
        Self {
            list: NodePhotons::default(),
            current: take_chunk(),
            w: 0,
        }
    }

    #[inline(always)]
    fn offer(&mut self, r: [f32; 4], keep: bool) {
        self.current[self.w % CHUNK] = r;
        self.w += usize::from(keep);
        if self.w == CHUNK {
            let full = std::mem::replace(&mut self.current, take_chunk());
            self.list.chunks.push(full);
            self.list.len += CHUNK;
            self.w = 0;
        }
    }

    fn finish(self) -> NodePhotons {
        let Self { mut list, current, w } = self;
        if w > 0 {
            list.chunks.push(current);
            list.len += w;
        } else {
            pool().push(current);
        }
        list
    }
}

/// A box as two SIMD corners, for [`Aabb::contains`] on records.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bounds {
    min: Vec4,
    max: Vec4,
}

/// A node's reach (its query box grown by r) as the clipping tests it.
pub(crate) type Reach = Bounds;

impl Bounds {
    /// Its corners (the fourth lanes unused).
    pub(crate) fn corners(&self) -> (Vec4, Vec4) {
        (self.min, self.max)
    }

    pub(crate) fn of(b: &Aabb) -> Self {
        // The fourth lane (the index) is masked off in `contains`.
        Self {
            min: Vec4::new(b.min[0], b.min[1], b.min[2], 0.0),
            max: Vec4::new(b.max[0], b.max[1], b.max[2], 0.0),
        }
    }

    /// Exactly [`Aabb::contains`] of the record's position (closed box).
    #[inline(always)]
    pub(crate) fn contains(&self, r: Vec4) -> bool {
        (r.cmpge(self.min) & r.cmple(self.max)).bitmask() & 0b111 == 0b111
    }
}

impl NodePhotons {
    /// The records, in order, chunk by chunk.
    fn records(&self) -> impl Iterator<Item = &[[f32; 4]]> {
        let len = self.len;
        self.chunks
            .iter()
            .enumerate()
            .map(move |(i, c)| &c[..CHUNK.min(len - i * CHUNK)])
    }

    /// The photons of `photons` inside the closed box `reach`, in index
    /// order.
    pub(crate) fn clipped_from(photons: &[Photon], reach: &Aabb) -> Self {
        let mut out = Appender::new();
        for (i, p) in photons.iter().enumerate() {
            let [x, y, z] = p.position;
            out.offer([x, y, z, f32::from_bits(i as u32)], reach.contains(p.position));
        }
        out.finish()
    }

    /// The photons of `self` inside each of the closed boxes `a` and `b`, in
    /// order (a photon inside both is replicated), in one pass that appends
    /// every record to both children branch-free.
    pub(crate) fn split(&self, a: &Aabb, b: &Aabb) -> (Self, Self) {
        let (ba, bb) = (Bounds::of(a), Bounds::of(b));
        let (mut oa, mut ob) = (Appender::new(), Appender::new());
        for chunk in self.records() {
            for r in chunk {
                let v = Vec4::from_array(*r);
                oa.offer(*r, ba.contains(v));
                ob.offer(*r, bb.contains(v));
            }
        }
        (oa.finish(), ob.finish())
    }

    /// Splits the photons of `self` two levels down in one pass: for each
    /// child `c`, counts those inside `children[c]` and writes, for each box
    /// `grand[c][k]`, the list of those inside both `children[c]` and it,
    /// in order. Returns per child the count and the two lists.
    pub(crate) fn split_two_levels(
        &self,
        children: &[Aabb; 2],
        grand: [[Aabb; 2]; 2],
    ) -> [(usize, [Self; 2]); 2] {
        let [c0, c1] = children.map(|b| Bounds::of(&b));
        let [[g00, g01], [g10, g11]] = grand.map(|g| g.map(|b| Bounds::of(&b)));
        let mut o = [[(); 2]; 2].map(|g| g.map(|_| Appender::new()));
        let (mut n0, mut n1) = (0usize, 0usize);
        for chunk in self.records() {
            for r in chunk {
                let v = Vec4::from_array(*r);
                let (i0, i1) = (c0.contains(v), c1.contains(v));
                n0 += usize::from(i0);
                n1 += usize::from(i1);
                o[0][0].offer(*r, i0 & g00.contains(v));
                o[0][1].offer(*r, i0 & g01.contains(v));
                o[1][0].offer(*r, i1 & g10.contains(v));
                o[1][1].offer(*r, i1 & g11.contains(v));
            }
        }
        let [[a, b], [c, d]] = o;
        [(n0, [a.finish(), b.finish()]), (n1, [c.finish(), d.finish()])]
    }

    /// Photons held.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Runs `f` on these photons as a leaf list (the thread's leaf scratch).
    pub(crate) fn as_leaf<T>(&self, f: impl FnOnce(&LeafPhotons) -> T) -> T {
        LEAF.with(|leaf| {
            let mut leaf = leaf.borrow_mut();
            leaf.fill(self.records(), self.len, None);
            f(&leaf)
        })
    }
}

/// Runs `f` on the photons of `pieces` (one after the other) as a leaf
/// list (the thread's leaf scratch). The records carry positions in the
/// current job's list; `map` gives each position's photon index.
pub(crate) fn with_leaf<T>(pieces: &[&[[f32; 4]]], map: &[u32], f: impl FnOnce(&LeafPhotons) -> T) -> T {
    LEAF.with(|leaf| {
        let mut leaf = leaf.borrow_mut();
        let len = pieces.iter().map(|p| p.len()).sum();
        leaf.fill(pieces.iter().copied(), len, Some(map));
        f(&leaf)
    })
}

/// Lanes of the leaf's distance loop (a multiple of every SIMD width in use).
const LANES: usize = 8;

/// Per mask of [`LANES`] bits, its set bits' positions in ascending order
/// (then zeros).
const SET_LANES: [[u8; LANES]; 1 << LANES] = {
    let mut table = [[0u8; LANES]; 1 << LANES];
    let mut mask = 0;
    while mask < 1 << LANES {
        let (mut w, mut j) = (0, 0);
        while j < LANES {
            if (mask >> j) & 1 == 1 {
                table[mask][w] = j as u8;
                w += 1;
            }
            j += 1;
        }
        mask += 1;
    }
    table
};

/// A leaf's photons: positions as a structure of arrays beside the photon
/// indices (ascending), padded to [`LANES`] with points at infinity (never
/// in range), for the vectorised distance loop; in the streamed search also
/// each photon's position in its job's list (`places`: ascending too).
#[derive(Default)]
pub(crate) struct LeafPhotons {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    idx: Vec<u32>,
    places: Vec<u32>,
    len: usize,
}

impl LeafPhotons {
    /// From records whose fourth lane is the photon index, or with `map`,
    /// the place in a job's list whose photon index `map` gives.
    fn fill<'a>(&mut self, chunks: impl Iterator<Item = &'a [[f32; 4]]>, len: usize, map: Option<&[u32]>) {
        self.len = len;
        let padded = self.len.div_ceil(LANES) * LANES;
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.clear();
            v.resize(padded, f32::INFINITY);
        }
        self.idx.clear();
        self.idx.resize(padded, u32::MAX);
        self.places.clear();
        self.places.resize(len, 0);
        for (i, r) in chunks.flatten().enumerate() {
            self.x[i] = r[0];
            self.y[i] = r[1];
            self.z[i] = r[2];
            let k = r[3].to_bits();
            self.places[i] = k;
            self.idx[i] = map.map_or(k, |m| m[k as usize]);
        }
    }

    /// Their places in the job's list (the streamed search; elsewhere their
    /// indices), ascending.
    pub(crate) fn places(&self) -> &[u32] {
        &self.places[..self.len]
    }

    /// Their indices, ascending.
    pub(crate) fn indices(&self) -> &[u32] {
        &self.idx[..self.len]
    }

    /// The bit masks, group of [`LANES`] by group, of the photons strictly
    /// within `r2` of `q` (bit `j` of group `c`: photon `c · LANES + j`):
    /// the squared distance as [`crate::distance_squared`] computes it,
    /// four lanes at a time (fixed-size groups: no bounds checks).
    #[inline(always)]
    fn masks(&self, q: [f32; 3], r2: f32) -> impl Iterator<Item = u32> + '_ {
        let (qx, qy, qz, r2) = (
            Vec4::splat(q[0]),
            Vec4::splat(q[1]),
            Vec4::splat(q[2]),
            Vec4::splat(r2),
        );
        let x = self.x.chunks_exact(LANES);
        let y = self.y.chunks_exact(LANES);
        let z = self.z.chunks_exact(LANES);
        x.zip(y).zip(z).map(move |((x, y), z)| {
            let mut mask = 0u32;
            for h in 0..LANES / 4 {
                let dx = Vec4::from_slice(&x[4 * h..4 * h + 4]) - qx;
                let dy = Vec4::from_slice(&y[4 * h..4 * h + 4]) - qy;
                let dz = Vec4::from_slice(&z[4 * h..4 * h + 4]) - qz;
                let d2 = dx * dx + dy * dy + dz * dz;
                mask |= d2.cmplt(r2).bitmask() << (4 * h);
            }
            mask
        })
    }

    /// Writes to the front of `hits` the leaf photons strictly within `r2` of
    /// `q`, ascending, and returns how many they are. Branch-free within a
    /// group of lanes (every lane's index is written, the end advances past
    /// those in range), so the caller's loop over the hits has a known trip
    /// count instead of a mispredicted exit per group.
    #[inline]
    pub(crate) fn hits_into(&self, q: [f32; 3], r2: f32, hits: &mut Vec<u32>) -> usize {
        self.hits_into_at(q, r2, hits, 0)
    }

    /// [`Self::hits_into`] writing from `hits[start]` on (what is before
    /// it is kept); returns how many were written.
    #[inline]
    pub(crate) fn hits_into_at(&self, q: [f32; 3], r2: f32, hits: &mut Vec<u32>, start: usize) -> usize {
        if hits.len() < start + self.x.len() + LANES {
            hits.resize(start + self.x.len() + LANES, 0);
        }
        self.append_hits(q, r2, hits, start) - start
    }

    /// [`Self::hits_into_at`] for each of `queries` in turn, from
    /// `hits[start]` on, one list after the other: pushes to `ends` where
    /// each query's list ends and returns the end of the last. One call per
    /// leaf (the room for all the lists made once, the loop over the
    /// queries inlined). Each query tests against its own radius.
    pub(crate) fn hits_of_all<'q>(
        &self,
        queries: impl ExactSizeIterator<Item = &'q crate::Query>,
        hits: &mut Vec<u32>,
        start: usize,
        ends: &mut Vec<u32>,
    ) -> usize {
        let room = start + queries.len() * self.x.len() + LANES;
        if hits.len() < room {
            hits.resize(room, 0);
        }
        let mut w = start;
        for q in queries {
            w = self.append_hits(q.position, q.radius_squared(), hits, w);
            ends.push(w as u32);
        }
        w
    }

    /// Writes the leaf photons strictly within `r2` of `q` from `hits[w]`
    /// on, ascending, and returns the new end; `hits` must have room for
    /// all the leaf's photons and one group more past `w`.
    #[inline(always)]
    fn append_hits(&self, q: [f32; 3], r2: f32, hits: &mut [u32], mut w: usize) -> usize {
        for (c, mask) in self.masks(q, r2).enumerate() {
            if mask == 0 {
                continue;
            }
            // The lanes in range, first to last, written at the running
            // end from a table of each mask's set lanes (eight stores that
            // do not wait on each other), which advances past them.
            let slots = &mut hits[w..w + LANES];
            let base = (c * LANES) as u32;
            let lanes = &SET_LANES[mask as usize];
            for j in 0..LANES {
                slots[j] = base + u32::from(lanes[j]);
            }
            w += mask.count_ones() as usize;
        }
        w
    }

    /// Calls `hit(k)` for every leaf photon `k` strictly within `r2` of `q`,
    /// in ascending `k`.
    #[inline]
    pub(crate) fn for_each_in_range(&self, q: [f32; 3], r2: f32, mut hit: impl FnMut(usize)) {
        for (c, mut mask) in self.masks(q, r2).enumerate() {
            while mask != 0 {
                let j = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                hit(c * LANES + j);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn photon(p: [f32; 3]) -> Photon {
        Photon {
            position: p,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    fn kept(list: &NodePhotons) -> Vec<u32> {
        list.records().flatten().map(|r| r[3].to_bits()).collect()
    }

    /// Clipping and splitting keep exactly the photons inside each box, in
    /// order, for sizes around the chunk length.
    #[test]
    fn split_keeps_the_photons_inside_each_box_across_chunks() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for n in [0, 1, CHUNK - 1, CHUNK, CHUNK + 1, 3 * CHUNK + 17] {
            let photons: Vec<Photon> = (0..n)
                .map(|_| photon([rng.random(), rng.random(), rng.random()]))
                .collect();
            let reach = Aabb {
                min: [0.05; 3],
                max: [0.97; 3],
            };
            let a = Aabb {
                min: [0.0, 0.0, 0.0],
                max: [0.6, 1.0, 1.0],
            };
            let b = Aabb {
                min: [0.4, 0.0, 0.0],
                max: [1.0, 1.0, 1.0],
            };
            let inside = |bx: &Aabb, keep: &dyn Fn(u32) -> bool| -> Vec<u32> {
                (0..n as u32)
                    .filter(|&i| keep(i) && bx.contains(photons[i as usize].position))
                    .collect()
            };
            let root = NodePhotons::clipped_from(&photons, &reach);
            let expect_root = inside(&reach, &|_| true);
            assert_eq!(kept(&root), expect_root, "n = {n}");
            assert_eq!(root.len(), expect_root.len());
            let (left, right) = root.split(&a, &b);
            let in_root = |i: u32| expect_root.binary_search(&i).is_ok();
            assert_eq!(kept(&left), inside(&a, &in_root), "n = {n}");
            assert_eq!(kept(&right), inside(&b, &in_root), "n = {n}");
            assert_eq!(left.len(), kept(&left).len());
            left.as_leaf(|leaf| assert_eq!(leaf.indices(), &kept(&left)[..]));
        }
    }

    /// The table of set lanes lists every mask's bits, ascending.
    #[test]
    fn set_lanes_lists_each_masks_bits_in_order() {
        for (mask, lanes) in SET_LANES.iter().enumerate() {
            let bits: Vec<u8> = (0..LANES as u8).filter(|&j| (mask >> j) & 1 == 1).collect();
            assert_eq!(&lanes[..bits.len()], &bits[..], "mask {mask:#010b}");
            assert!(lanes[bits.len()..].iter().all(|&j| j == 0), "mask {mask:#010b}");
        }
    }
}
