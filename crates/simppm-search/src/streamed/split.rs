//! Splitting a node's records into its children's lists: every record
//! tested against up to four children's reaches at once ([`Lanes`]) and
//! written branch-free at the end of each list, into per-thread lists
//! ([`split_into`]) or block-level chunked ones ([`split_into_chunked`]).

use super::lists::{ChunkPool, Chunked, List, SPLIT_RUN};
use super::tree::Tree;
use super::{Record, MAX_CHILDREN};
use crate::geometry::Aabb;
use crate::photons::Reach;
use glam::Vec4;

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
/// holding [`super::lists::CHUNK`] or more is closed and a new one started), so the run
/// is written branch-free as in [`split`].
pub(super) fn split_chunked<const K: usize, T>(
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
pub(super) fn split_into_chunked<T>(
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

/// Writes to `lists[c]` the items of `pieces` (through `record`, see
/// [`split`]) inside child `c`'s reach of `nodes[index]` (not a leaf).
pub(super) fn split_into<T>(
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
