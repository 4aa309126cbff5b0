//! The segmented scan driver (`segscan_local`, `segscan_fixup`, `scan_carry`).

use super::*;

/// Device-wide segmented scan of u32 with head flags: scan, then fix up.
/// Each level is scanned tile by tile as if every tile started a segment
/// (`segscan_local`, which also writes the tiles' products, the next level's
/// input, and how far each tile's open segment reaches into it); from the
/// top down, `segscan_fixup` then adds the carry into each tile, the level
/// above's carry-mode output, to the outputs of that open prefix only.
/// Every element is read once and written once, plus a read and a write
/// per element in open prefixes: 12 bytes an element on typical layouts
/// against 20 for reduce-then-scan, never more. No workgroup waits on
/// another.
///
/// Longer than one storage-buffer binding holds, it runs chunk by chunk over
/// binding ranges like [`Scan`]: each chunk's top level is fixed up with a
/// one-word device carry, which applies up to the chunk's first head, and
/// `scan_carry` advances it to the segmented prefix at the chunk's end
/// (the same formula as the plain scan's: the last output, plus the last
/// value when exclusive).
#[derive(Debug)]
pub struct SegmentedScan {
    local: Arc<Kernel>,
    fixup: Arc<Kernel>,
    carry: Arc<Kernel>,
    chunk: u32,
    tile: u32,
}

/// Buffers of one segmented scan.
#[derive(Debug)]
pub struct SegmentedScanBuffers {
    /// Level j ≥ 1: the tile products of level j − 1 (values, flags).
    pub sums: Vec<(Rc<Buffer>, Rc<Buffer>)>,
    /// Level j: its output (level 0: the scan; above: carry mode, the carry
    /// into each tile of the level below).
    pub carries: Vec<Rc<Buffer>>,
    /// Element counts per level.
    pub levels: Vec<u32>,
}

/// What one chunk of a segmented scan reads and writes: `n` values and
/// head flags scanned into `output` (a new buffer when `None`), the segment
/// open at the chunk's start continued with `carry[0]` when given.
struct SegScanChunk<'a> {
    values: Bound<'a>,
    flags: Bound<'a>,
    output: Option<Bound<'a>>,
    carry: Option<Bound<'a>>,
    n: u32,
    inclusive: bool,
}

impl SegmentedScan {
    /// Builds the pipelines.
    pub fn new(ctx: &Context) -> Result<Self> {
        let per_binding = u64::from(ctx.info().max_storage_buffer_range) / 4;
        let tiles = (per_binding / u64::from(SEGSCAN_TILE)).max(1);
        Self::with_chunk(ctx, (tiles * u64::from(SEGSCAN_TILE)).min(1 << 31) as u32)
    }

    /// As [`SegmentedScan::new`] with chunks of at most `chunk` elements (a
    /// multiple of [`SEGSCAN_TILE`]): tests use small chunks to cover the
    /// chunked path.
    pub fn with_chunk(ctx: &Context, chunk: u32) -> Result<Self> {
        Self::with_tiles(ctx, chunk, SEGSCAN_ITEMS)
    }

    /// As [`SegmentedScan::with_chunk`] with `items` elements an invocation
    /// (a positive multiple of 4; tiles of 256 × `items`): tests use small
    /// tiles to run three levels and more within one binding.
    pub fn with_tiles(ctx: &Context, chunk: u32, items: u32) -> Result<Self> {
        if items == 0 || !items.is_multiple_of(4) {
            return Err(Error::InvalidArgument(format!(
                "segmented scan with {items} elements an invocation: a positive multiple of 4"
            )));
        }
        let tile = SCAN_WORKGROUP * items;
        if chunk == 0 || !chunk.is_multiple_of(tile) {
            return Err(Error::InvalidArgument(format!(
                "segmented scan chunk of {chunk} elements is not a positive multiple of {tile}"
            )));
        }
        let spec = [SCAN_WORKGROUP, items];
        let build = |name: &str| -> Result<Arc<Kernel>> {
            let info = kernel_info(name)?;
            Kernel::new(ctx, info, &spec).map(Arc::new)
        };
        Ok(Self {
            local: build("segscan_local")?,
            fixup: build("segscan_fixup")?,
            carry: shared(ctx, "scan_carry")?,
            chunk,
            tile,
        })
    }

    /// Elements per workgroup tile.
    pub fn tile(&self) -> u32 {
        self.tile
    }

    /// Segmented scan of the first `n` words of `values` with head flags
    /// `flags` (non-zero: a segment starts), and waits; `inclusive` picks the
    /// flavour. The output is `carries[0]`.
    pub fn run(
        &self,
        ctx: &Context,
        values: &Buffer,
        flags: &Buffer,
        n: u32,
        inclusive: bool,
    ) -> Result<SegmentedScanBuffers> {
        let mut rec = Recording::new();
        let out = self.record(ctx, &mut rec, values.into(), flags.into(), n, inclusive)?;
        rec.submit(ctx)?;
        Ok(out)
    }

    /// Records the segmented scan into `rec`. Past one chunk, `carries`
    /// holds the output alone.
    pub fn record<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        values: Bound<'a>,
        flags: Bound<'a>,
        n: u32,
        inclusive: bool,
    ) -> Result<SegmentedScanBuffers> {
        if n <= self.chunk {
            let io = SegScanChunk {
                values,
                flags,
                output: None,
                carry: None,
                n,
                inclusive,
            };
            return self.record_chunk(ctx, rec, io);
        }
        let output_buffer = scratch(ctx, "segscan output".into(), u64::from(n))?;
        let output: Bound<'a> = output_buffer.clone().into();
        let plan = ChunkedScan {
            carry_kernel: &self.carry,
            n,
            chunk: self.chunk,
            input: &values,
            output: &output,
            inclusive,
        };
        record_in_chunks(ctx, rec, plan, |rec, range, carry| {
            let io = SegScanChunk {
                values: range.of(&values),
                flags: range.of(&flags),
                output: Some(range.of(&output)),
                carry: Some(carry),
                n: range.len,
                inclusive,
            };
            self.record_chunk(ctx, rec, io).map(drop)
        })?;
        Ok(SegmentedScanBuffers {
            sums: Vec::new(),
            carries: vec![output_buffer],
            levels: vec![n],
        })
    }

    /// One chunk: the segmented scan of `n` elements into `output` (a new
    /// buffer when `None`), the segment open at its start continued with
    /// `carry[0]` when given.
    fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        io: SegScanChunk<'a>,
    ) -> Result<SegmentedScanBuffers> {
        let SegScanChunk {
            values,
            flags,
            output,
            carry,
            n,
            inclusive,
        } = io;
        let levels = twins::scan_levels(n, self.tile);
        let tiles = |j: usize| levels[j].div_ceil(self.tile);
        let products = (0..levels.len())
            .map(|j| {
                let t = u64::from(tiles(j));
                Ok((
                    scratch(ctx, format!("segscan level {} values", j + 1), t)?,
                    scratch(ctx, format!("segscan level {} flags", j + 1), t)?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let open = (0..levels.len())
            .map(|j| {
                scratch(
                    ctx,
                    format!("segscan level {j} open prefixes"),
                    u64::from(tiles(j)),
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let carries = (0..levels.len())
            .map(|j| {
                if j == 0 && output.is_some() {
                    // Level 0 writes into the caller's range; not kept here.
                    scratch(ctx, "segscan level 0 placeholder".into(), 1)
                } else {
                    scratch(ctx, format!("segscan level {j} carries"), u64::from(levels[j]))
                }
            })
            .collect::<Result<Vec<_>>>()?;
        let target = |j: usize| -> Bound<'a> {
            match (&output, j) {
                (Some(o), 0) => o.clone(),
                _ => carries[j].clone().into(),
            }
        };
        let max = max_groups(ctx);
        for j in 0..levels.len() {
            let (v, f): (Bound<'a>, Bound<'a>) = if j == 0 {
                (values.clone(), flags.clone())
            } else {
                (products[j - 1].0.clone().into(), products[j - 1].1.clone().into())
            };
            let mode = match (j, inclusive) {
                (0, true) => twins::segscan::INCLUSIVE,
                (0, false) => twins::segscan::EXCLUSIVE,
                _ => twins::segscan::CARRY,
            };
            let buffers = vec![
                v,
                f,
                target(j),
                products[j].0.clone().into(),
                products[j].1.clone().into(),
                open[j].clone().into(),
            ];
            rec.dispatch(
                &self.local,
                buffers,
                vec![levels[j], mode, 0, 0],
                Some(twins::scan::GROUPS_X),
                tiles(j).max(1),
                max,
            );
        }
        let top = levels.len() - 1;
        for j in (0..levels.len()).rev() {
            let tile_carries: Bound<'a> = match (j == top, &carry) {
                (false, _) => carries[j + 1].clone().into(),
                (true, Some(c)) => c.clone(),
                (true, None) => continue, // the whole scan starts a segment: nothing to add
            };
            if tiles(j) == 0 {
                continue;
            }
            let buffers = vec![tile_carries, open[j].clone().into(), target(j)];
            rec.dispatch(
                &self.fixup,
                buffers,
                vec![levels[j], 0, 0, 0],
                Some(twins::scan::GROUPS_X),
                tiles(j),
                max,
            );
        }
        Ok(SegmentedScanBuffers {
            sums: products[..top].to_vec(),
            carries,
            levels,
        })
    }
}
