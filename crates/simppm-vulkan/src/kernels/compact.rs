//! The stream compaction driver (a scan, then `compact_downsweep` or `compact_downsweep_far`).

use super::*;

/// Stream compaction: the indices of the flagged elements, in order, and
/// their count. The scan of the flags with its last level fused with the
/// scatter (`compact_downsweep`): each kept element writes its index at its
/// offset as the scan finds it, so the offsets are never written out and
/// read back (the separate `compact_scatter` stays in the table for callers
/// that have offsets already).
///
/// Past one binding's worth of flags the scan runs chunk by chunk, each
/// chunk's top level starting from the count so far (the previous chunk's
/// count word), and `compact_downsweep_far` writes the indices to the whole
/// output through its device address: where a chunk's kept indices land
/// depends on the flags before it, so no binding range can be cut for them
/// when recording. Devices without `bufferDeviceAddress` compact one
/// binding's worth at most.
#[derive(Debug)]
pub struct Compact {
    scan: Scan,
    downsweep: Arc<Kernel>,
    far: Arc<Kernel>,
}

/// Result buffers of a compaction.
#[derive(Debug)]
pub struct Compacted {
    /// Kept indices (the first `count` words are valid).
    pub indices: Rc<Buffer>,
    /// One word: the count.
    pub count: Rc<Buffer>,
}

impl Compact {
    /// Builds the pipelines.
    pub fn new(ctx: &Context) -> Result<Self> {
        Self::with_scan(ctx, Scan::new(ctx)?)
    }

    /// As [`Compact::new`] with chunks of at most `chunk` flags (a multiple
    /// of [`SCAN_TILE`]): tests use small chunks to cover the chunked path.
    pub fn with_chunk(ctx: &Context, chunk: u32) -> Result<Self> {
        Self::with_scan(ctx, Scan::with_chunk(ctx, chunk)?)
    }

    fn with_scan(ctx: &Context, scan: Scan) -> Result<Self> {
        Ok(Self {
            scan,
            downsweep: shared(ctx, "compact_downsweep")?,
            far: shared(ctx, "compact_downsweep_far")?,
        })
    }

    /// Compacts the first `n` flags (non-zero: keep; flags must be 0 or 1
    /// for the scan of offsets to count them) and waits.
    pub fn run(&self, ctx: &Context, flags: &Buffer, n: u32) -> Result<Compacted> {
        let mut rec = Recording::new();
        let out = self.record(ctx, &mut rec, flags.into(), n)?;
        rec.submit(ctx)?;
        Ok(out)
    }

    /// Records the compaction of the first `n` flags into `rec`.
    pub fn record<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        flags: Bound<'a>,
        n: u32,
    ) -> Result<Compacted> {
        let indices = scratch(ctx, "compacted indices".into(), u64::from(n))?;
        let zero = || -> Result<Bound<'a>> {
            Ok(Rc::new(Buffer::from_slice(ctx, "compaction zero offset", &[0u32])?).into())
        };
        if n <= self.scan.chunk {
            let count = scratch(ctx, "compacted count".into(), 1)?;
            let fused = Fused {
                kernel: self.downsweep.clone(),
                target: indices.clone().into(),
                count: count.clone().into(),
                base: 0,
            };
            let io = ScanChunk {
                input: flags,
                output: None,
                offset: zero()?,
                n,
                inclusive: false,
            };
            self.scan.record_chunk(ctx, rec, io, Some(fused))?;
            return Ok(Compacted { indices, count });
        }
        let Some(address) = indices.device_address() else {
            return Err(Error::TooLarge(format!(
                "compaction of {n} flags: at most {} (one storage binding) on a device without bufferDeviceAddress",
                self.scan.chunk
            )));
        };
        // No binding holds the output: the recording keeps it alive until done.
        rec.keep(indices.clone());
        let target = [address as u32, (address >> 32) as u32, n, 0];
        let target: Bound<'a> =
            Rc::new(Buffer::from_slice(ctx, "compaction target address", &target)?).into();
        // The count so far: each chunk's fused kernel writes the next chunk's carry.
        let mut carry = Rc::new(Buffer::from_slice(ctx, "compaction zero offset", &[0u32])?);
        let mut start = 0u32;
        while start < n {
            let part = ChunkRange {
                start,
                len: self.scan.chunk.min(n - start),
            };
            let count = scratch(ctx, "compacted count".into(), 1)?;
            let fused = Fused {
                kernel: self.far.clone(),
                target: target.clone(),
                count: count.clone().into(),
                base: start,
            };
            let offset: Bound<'a> = carry.into();
            let io = ScanChunk {
                input: part.of(&flags),
                output: None,
                offset,
                n: part.len,
                inclusive: false,
            };
            self.scan.record_chunk(ctx, rec, io, Some(fused))?;
            carry = count;
            start += part.len;
        }
        Ok(Compacted {
            indices,
            count: carry,
        })
    }
}
