//! The records' lists: a thread's reused per-level lists ([`List`]) and the
//! block-level lists in fixed-size chunks from a shared pool ([`Chunked`],
//! [`ChunkPool`]).

use super::Record;

/// A list of records under reuse: its buffer only grows (it is written
/// past the end of what is kept, so it is never shrunk and re-initialised),
/// and `len` records of it are the list.
#[derive(Default)]
pub(super) struct List {
    pub(super) buf: Vec<Record>,
    pub(super) len: usize,
}

impl List {
    pub(super) fn records(&self) -> &[Record] {
        &self.buf[..self.len]
    }
}

/// Records split between two checks of the lists' room (see [`super::split::split`]).
pub(super) const SPLIT_RUN: usize = 256;

/// Records per chunk of a block-level list (64 KiB), and the room a chunk
/// has past them for one run of a split (see [`super::split::split_chunked`]).
const CHUNK: usize = 4096;
const CHUNK_ROOM: usize = CHUNK + SPLIT_RUN;

/// A block-level list: the root split's, the frontier's and the jobs'
/// (the lists above the jobs, about a block's records in all), in
/// fixed-size chunks from the search's pool, each chunk with its count.
/// A chunk goes back to the pool as soon as the split reading it is past
/// it or its job has run, so the block-level lists hold what is alive
/// (plus less than a chunk per list) whatever their memory held before;
/// one buffer per list, reused from node to node and block to block, grew
/// to the largest share it ever held, and each job's records were copied
/// once more into an arena (docs/ARCHITECTURE.md).
#[derive(Default)]
pub(super) struct Chunked {
    pub(super) chunks: Vec<(Box<[Record]>, usize)>,
    pub(super) len: usize,
}

impl Chunked {
    /// The records, chunk by chunk, in order.
    pub(super) fn pieces(&self) -> impl Iterator<Item = &[Record]> {
        self.chunks.iter().map(|(c, n)| &c[..*n])
    }

    /// Gives the chunks back to `pool`, leaving the list empty.
    pub(super) fn release(&mut self, pool: &ChunkPool) {
        pool.give(self.chunks.drain(..).map(|(c, _)| c));
        self.len = 0;
    }

    /// Makes room for one run of a split ([`SPLIT_RUN`] records) in the
    /// last chunk and returns it and its count.
    pub(super) fn room(&mut self, pool: &ChunkPool) -> (&mut [Record], &mut usize) {
        if self.chunks.last().is_none_or(|(_, n)| *n >= CHUNK) {
            self.chunks.push((pool.take(), 0));
        }
        let (c, n) = self.chunks.last_mut().expect("a chunk");
        (&mut c[..], n)
    }
}

/// Chunks not in use, shared by the threads.
#[derive(Default)]
pub(super) struct ChunkPool(std::sync::Mutex<Vec<Box<[Record]>>>);

impl ChunkPool {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Box<[Record]>>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(super) fn take(&self) -> Box<[Record]> {
        self.lock()
            .pop()
            .unwrap_or_else(|| vec![[0.0; 4]; CHUNK_ROOM].into_boxed_slice())
    }

    pub(super) fn give(&self, chunks: impl Iterator<Item = Box<[Record]>>) {
        self.lock().extend(chunks);
    }
}
