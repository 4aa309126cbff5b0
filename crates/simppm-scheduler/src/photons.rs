//! The photon lists of the recursive search: a node's list (records of
//! position and index, clipped level by level) and a leaf's (positions as a
//! padded structure of arrays for the vectorised distance loop).

use crate::geometry::Aabb;
use crate::Photon;
use glam::Vec4;
use std::cell::RefCell;
use std::sync::Mutex;

/// A node's photons in ascending index order: one 16-byte record per
/// photon, `[x, y, z, index as f32 bits]`. Carrying the position along
/// makes every level's clipping stream through its parent's list instead of
/// gathering positions by index (a cache miss per photon); one record per
/// photon makes a copy one load and one store, and a box test four SIMD
/// comparisons.
#[derive(Default)]
pub(crate) struct NodePhotons {
    /// At least `len + 1` records (reused from the pool: the tail holds
    /// stale values; the spare one takes the branch-free appends' misses).
    records: Vec<[f32; 4]>,
    len: usize,
}

/// Most record arrays kept for reuse.
const POOL_BLOCKS: usize = 64;

/// Record arrays of finished nodes, reused by the next nodes (of any
/// thread: with work stealing, a list is often dropped by another thread
/// than the one that allocated it). Fresh allocations cost page faults and
/// zeroing, which at 10^7 photons took more time than the clipping itself.
/// The arrays stay allocated for the next search (the renderer searches
/// every pass with similar sizes).
static POOL: Mutex<Vec<Vec<[f32; 4]>>> = Mutex::new(Vec::new());

thread_local! {
    /// The current leaf's photons (a leaf does not recurse: one per thread).
    static LEAF: RefCell<LeafPhotons> = RefCell::new(LeafPhotons::default());
}

/// The pool, also after a panic elsewhere (its arrays are plain data).
fn pool() -> std::sync::MutexGuard<'static, Vec<Vec<[f32; 4]>>> {
    POOL.lock().unwrap_or_else(|e| e.into_inner())
}

impl Drop for NodePhotons {
    fn drop(&mut self) {
        let records = std::mem::take(&mut self.records);
        let mut p = pool();
        if p.len() < POOL_BLOCKS {
            p.push(records);
        } else if let Some(smallest) = p.iter_mut().min_by_key(|a| a.len()) {
            // Keep the larger arrays: they are the expensive ones.
            if smallest.len() < records.len() {
                *smallest = records;
            }
        }
    }
}

/// A box as two SIMD corners, for [`Aabb::contains`] on records.
#[derive(Clone, Copy)]
struct Bounds {
    min: Vec4,
    max: Vec4,
}

impl Bounds {
    fn of(b: &Aabb) -> Self {
        // The fourth lane (the index) is masked off in `contains`.
        Self {
            min: Vec4::new(b.min[0], b.min[1], b.min[2], 0.0),
            max: Vec4::new(b.max[0], b.max[1], b.max[2], 0.0),
        }
    }

    /// Exactly [`Aabb::contains`] of the record's position (closed box).
    #[inline(always)]
    fn contains(&self, r: Vec4) -> bool {
        (r.cmpge(self.min) & r.cmple(self.max)).bitmask() & 0b111 == 0b111
    }
}

impl NodePhotons {
    /// A list with room for `n` photons (plus the spare record), from the
    /// pool when it has an array large enough.
    fn with_room(n: usize) -> Self {
        let need = n + 1;
        let mut records = {
            let mut p = pool();
            // The smallest array that fits, else the largest (grown).
            let fit = p
                .iter()
                .enumerate()
                .filter(|(_, a)| a.len() >= need)
                .min_by_key(|(_, a)| a.len())
                .or_else(|| p.iter().enumerate().max_by_key(|(_, a)| a.len()))
                .map(|(i, _)| i);
            fit.map(|i| p.swap_remove(i)).unwrap_or_default()
        };
        if records.len() < need {
            records.resize(need, [0.0; 4]);
        }
        Self { records, len: 0 }
    }

    /// The photons of `photons` inside the closed box `reach`, in index
    /// order.
    pub(crate) fn clipped_from(photons: &[Photon], reach: &Aabb) -> Self {
        let inside = |p: &Photon| reach.contains(p.position);
        let k = photons.iter().filter(|p| inside(p)).count();
        let mut out = Self::with_room(k);
        let mut w = 0;
        for (i, p) in photons.iter().enumerate() {
            if inside(p) {
                let [x, y, z] = p.position;
                out.records[w] = [x, y, z, f32::from_bits(i as u32)];
                w += 1;
            }
        }
        out.len = k;
        out
    }

    /// The photons of `self` inside each of the closed boxes `a` and `b`, in
    /// order (a photon inside both is replicated): one pass that counts, so
    /// that each child takes arrays of the size it keeps, and one that
    /// writes both children. Splitting for both children at once reads the
    /// parent's list twice instead of four times.
    pub(crate) fn split(&self, a: &Aabb, b: &Aabb) -> (Self, Self) {
        let (ba, bb) = (Bounds::of(a), Bounds::of(b));
        let records = &self.records[..self.len];
        let (mut ka, mut kb) = (0usize, 0usize);
        for r in records {
            let v = Vec4::from_array(*r);
            ka += usize::from(ba.contains(v));
            kb += usize::from(bb.contains(v));
        }
        let mut oa = Self::with_room(ka);
        let mut ob = Self::with_room(kb);
        {
            // The spare record is the last one of each slice: the
            // branch-free appends below write every photon and advance
            // only past those inside, so the misses after the last photon
            // kept land there.
            let out_a = &mut oa.records[..=ka];
            let out_b = &mut ob.records[..=kb];
            let (mut wa, mut wb) = (0usize, 0usize);
            for r in records {
                let v = Vec4::from_array(*r);
                out_a[wa.min(ka)] = *r;
                wa += usize::from(ba.contains(v));
                out_b[wb.min(kb)] = *r;
                wb += usize::from(bb.contains(v));
            }
        }
        oa.len = ka;
        ob.len = kb;
        (oa, ob)
    }

    /// Photons held.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Runs `f` on these photons as a leaf list (the thread's leaf scratch).
    pub(crate) fn as_leaf<T>(&self, f: impl FnOnce(&LeafPhotons) -> T) -> T {
        LEAF.with(|leaf| {
            let mut leaf = leaf.borrow_mut();
            leaf.fill(&self.records[..self.len]);
            f(&leaf)
        })
    }
}

/// Lanes of the leaf's distance loop (a multiple of every SIMD width in use).
const LANES: usize = 8;

/// A leaf's photons: positions as a structure of arrays beside the photon
/// indices (ascending), padded to [`LANES`] with points at infinity (never
/// in range), for the vectorised distance loop.
#[derive(Default)]
pub(crate) struct LeafPhotons {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    idx: Vec<u32>,
    len: usize,
}

impl LeafPhotons {
    fn fill(&mut self, records: &[[f32; 4]]) {
        self.len = records.len();
        let padded = self.len.div_ceil(LANES) * LANES;
        for v in [&mut self.x, &mut self.y, &mut self.z] {
            v.clear();
            v.resize(padded, f32::INFINITY);
        }
        self.idx.clear();
        self.idx.resize(padded, u32::MAX);
        for (i, r) in records.iter().enumerate() {
            self.x[i] = r[0];
            self.y[i] = r[1];
            self.z[i] = r[2];
            self.idx[i] = r[3].to_bits();
        }
    }

    /// Their indices, ascending.
    pub(crate) fn indices(&self) -> &[u32] {
        &self.idx[..self.len]
    }

    /// Calls `hit(k)` for every leaf photon `k` strictly within `r2` of `q`,
    /// in ascending `k`.
    #[inline]
    pub(crate) fn for_each_in_range(&self, q: [f32; 3], r2: f32, mut hit: impl FnMut(usize)) {
        let chunks = self
            .x
            .chunks_exact(LANES)
            .zip(self.y.chunks_exact(LANES))
            .zip(self.z.chunks_exact(LANES));
        for (c, ((xs, ys), zs)) in chunks.enumerate() {
            let mut mask = 0u32;
            for j in 0..LANES {
                let dx = xs[j] - q[0];
                let dy = ys[j] - q[1];
                let dz = zs[j] - q[2];
                mask |= u32::from(dx * dx + dy * dy + dz * dz < r2) << j;
            }
            while mask != 0 {
                let j = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                hit(c * LANES + j);
            }
        }
    }
}
