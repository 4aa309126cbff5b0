//! The device-wide scan driver (`scan_reduce`, `scan_downsweep`, `scan_carry`).

use super::*;

/// Device-wide scan of u32 (reduce-then-scan, any number of levels; no
/// workgroup ever waits on another, so it needs no forward-progress guarantee).
///
/// Longer than one storage-buffer binding holds (128 MiB on lavapipe; the
/// issue asks for 2^28 elements, 1 GiB), the scan runs chunk by chunk over
/// binding ranges of the same buffers, each chunk's top level continuing
/// from a one-word device carry that `scan_carry` advances: still one
/// recording, still no workgroup waiting on another.
#[derive(Debug)]
pub struct Scan {
    reduce: Arc<Kernel>,
    downsweep: Arc<Kernel>,
    carry: Arc<Kernel>,
    /// Elements per binding chunk (the other drivers chunk alike).
    pub(super) chunk: u32,
}

/// Buffers of one scan: the scanned partials of every level, for tests that
/// compare intermediates.
#[derive(Debug)]
pub struct ScanBuffers {
    /// Level j ≥ 1: the tile sums of level j − 1.
    pub sums: Vec<Rc<Buffer>>,
    /// Level j: the exclusive scan of level j's values (level 0: the output).
    pub scanned: Vec<Rc<Buffer>>,
    /// Element counts per level.
    pub levels: Vec<u32>,
}

/// What one chunk of a scan reads and writes: `n` elements of `input`
/// scanned into `output` (a new buffer when `None`), the top level
/// starting from `offset[0]`.
pub(super) struct ScanChunk<'a> {
    pub(super) input: Bound<'a>,
    pub(super) output: Option<Bound<'a>>,
    pub(super) offset: Bound<'a>,
    pub(super) n: u32,
    pub(super) inclusive: bool,
}

impl Scan {
    /// Builds the pipelines.
    pub fn new(ctx: &Context) -> Result<Self> {
        let per_binding = u64::from(ctx.info().max_storage_buffer_range) / 4;
        let tiles = (per_binding / u64::from(SCAN_TILE)).max(1);
        Self::with_chunk(ctx, (tiles * u64::from(SCAN_TILE)).min(1 << 31) as u32)
    }

    /// As [`Scan::new`] with chunks of at most `chunk` elements (a multiple
    /// of [`SCAN_TILE`]): tests use small chunks to cover the chunked path.
    pub fn with_chunk(ctx: &Context, chunk: u32) -> Result<Self> {
        if chunk == 0 || !chunk.is_multiple_of(SCAN_TILE) {
            return Err(Error::InvalidArgument(format!(
                "scan chunk of {chunk} elements is not a positive multiple of {SCAN_TILE}"
            )));
        }
        Ok(Self {
            reduce: shared(ctx, "scan_reduce")?,
            downsweep: shared(ctx, "scan_downsweep")?,
            carry: shared(ctx, "scan_carry")?,
            chunk,
        })
    }

    /// Scans the first `n` words of `input` and waits; the output is
    /// `scanned[0]`.
    pub fn run(&self, ctx: &Context, input: &Buffer, n: u32, inclusive: bool) -> Result<ScanBuffers> {
        let mut rec = Recording::new();
        let out = self.record(ctx, &mut rec, input.into(), n, inclusive)?;
        rec.submit(ctx)?;
        Ok(out)
    }

    /// Records the scan of the first `n` words of `input` into `rec`. Past
    /// one chunk, `scanned` holds the output alone.
    pub fn record<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        input: Bound<'a>,
        n: u32,
        inclusive: bool,
    ) -> Result<ScanBuffers> {
        if n <= self.chunk {
            let zero: Bound<'a> = Rc::new(Buffer::from_slice(ctx, "scan zero offset", &[0u32])?).into();
            let io = ScanChunk {
                input,
                output: None,
                offset: zero,
                n,
                inclusive,
            };
            return self.record_chunk(ctx, rec, io, None);
        }
        let output_buffer = scratch(ctx, "scan output".into(), u64::from(n))?;
        let output: Bound<'a> = output_buffer.clone().into();
        let plan = ChunkedScan {
            carry_kernel: &self.carry,
            n,
            chunk: self.chunk,
            input: &input,
            output: &output,
            inclusive,
        };
        record_in_chunks(ctx, rec, plan, |rec, range, carry| {
            let io = ScanChunk {
                input: range.of(&input),
                output: Some(range.of(&output)),
                offset: carry,
                n: range.len,
                inclusive,
            };
            self.record_chunk(ctx, rec, io, None).map(drop)
        })?;
        Ok(ScanBuffers {
            sums: Vec::new(),
            scanned: vec![output_buffer],
            levels: vec![n],
        })
    }

    /// One chunk: the scan of `n` elements of `input` into `output` (a new
    /// buffer when `None`), the top level starting from `offset[0]`. With
    /// `compact`, level 0's downsweep is that fused compaction kernel
    /// instead, which consumes the offsets.
    pub(super) fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        io: ScanChunk<'a>,
        compact: Option<Fused<'a>>,
    ) -> Result<ScanBuffers> {
        let ScanChunk {
            input,
            output,
            offset,
            n,
            inclusive,
        } = io;
        let sched = Schedule::new(ctx, n, SCAN_TILE);
        let levels = sched.counts.clone();
        let sums = (1..levels.len())
            .map(|j| scratch(ctx, format!("scan level {j} sums"), u64::from(levels[j])))
            .collect::<Result<Vec<_>>>()?;
        let scanned = (0..levels.len())
            .map(|j| {
                if j == 0 && (output.is_some() || compact.is_some()) {
                    // Level 0 writes into the caller's range (or compacts): not kept here.
                    scratch(ctx, "scan level 0 placeholder".into(), 1)
                } else {
                    scratch(ctx, format!("scan level {j} scanned"), u64::from(levels[j]))
                }
            })
            .collect::<Result<Vec<_>>>()?;
        let target = |j: usize| -> Bound<'a> {
            match (&output, j) {
                (Some(o), 0) => o.clone(),
                _ => scanned[j].clone().into(),
            }
        };
        let src = |j: usize| -> Bound<'a> {
            if j == 0 {
                input.clone()
            } else {
                sums[j - 1].clone().into()
            }
        };
        let top = levels.len() - 1;
        sched.record(
            rec,
            |j| {
                (
                    self.reduce.clone(),
                    vec![src(j - 1), sums[j - 1].clone().into()],
                    vec![levels[j - 1], 0, 0, 0],
                )
            },
            |j| {
                let offsets: Bound<'a> = if j == top {
                    offset.clone()
                } else {
                    scanned[j + 1].clone().into()
                };
                match (&compact, j) {
                    (Some(f), 0) => (
                        f.kernel.clone(),
                        vec![src(j), offsets, f.target.clone(), f.count.clone()],
                        vec![levels[j], 0, 0, f.base],
                    ),
                    _ => (
                        self.downsweep.clone(),
                        vec![src(j), offsets, target(j)],
                        vec![levels[j], u32::from(j == 0 && inclusive), 0, 0],
                    ),
                }
            },
        );
        Ok(ScanBuffers {
            sums,
            scanned,
            levels,
        })
    }
}
