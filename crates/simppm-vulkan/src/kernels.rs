//! The kernel table and the drivers that chain kernels into algorithms.
//!
//! Every `glsl/*.comp` is compiled by the build script; the table gives each
//! its bindings, push-constant size and CPU twin. Conformance tests walk the
//! table, so a kernel without a twin cannot slip in (a test also checks that
//! every compiled shader has a row).

use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
use crate::gpu::{Bound, Kernel, Recording};
use simppm_scheduler::{ELEMENT_WORKGROUP, RADIANCE_WORKGROUP};
use simppm_search::twins::bfs as level;
use simppm_search::twins::{self, Launch, Twin};
use std::rc::Rc;
use std::sync::Arc;

/// Workgroup size of the scan-family kernels (specialization constant 0).
pub const SCAN_WORKGROUP: u32 = 256;
/// Elements per invocation of the plain scan kernels (specialization
/// constant 1): fewer, larger workgroups, which lavapipe (a fixed cost per
/// workgroup) and GPUs (more work per load) both prefer.
pub const SCAN_ITEMS: u32 = 16;
/// Elements per workgroup tile of the plain scan kernels.
pub const SCAN_TILE: u32 = SCAN_WORKGROUP * SCAN_ITEMS;
/// Elements per invocation of the segmented scan kernels (specialization
/// constant 1).
pub const SEGSCAN_ITEMS: u32 = 32;
/// Elements per workgroup tile of the segmented scan kernels.
pub const SEGSCAN_TILE: u32 = SCAN_WORKGROUP * SEGSCAN_ITEMS;
/// Points per invocation of the segmented box kernels (specialization
/// constant 1).
pub const SEGBOX_ITEMS: u32 = 8;
/// Points per workgroup tile of the segmented box kernels.
pub const SEGBOX_TILE: u32 = SCAN_WORKGROUP * SEGBOX_ITEMS;
/// Words per box between the levels of the box reduction.
const BOX_WORDS: u64 = twins::BOX_WORDS as u64;

/// Every compiled kernel: (file stem, SPIR-V bytes).
pub const SPIRV: &[(&str, &[u8])] = include!(concat!(env!("OUT_DIR"), "/spirv_list.rs"));

/// A row of the kernel table.
#[derive(Debug)]
pub struct KernelInfo {
    /// File stem in `glsl/`.
    pub name: &'static str,
    /// Compiled SPIR-V.
    pub spirv: &'static [u8],
    /// Storage buffers at bindings 0..bindings of set 0.
    pub bindings: u32,
    /// Push-constant words.
    pub push_constant_words: u32,
    /// Specialization constants, by id.
    pub specialization: &'static [u32],
    /// Elements per workgroup tile (what the twin takes as `wg`).
    pub tile: u32,
    /// The CPU twin (same buffers in the same order).
    pub twin: Twin,
    /// The kernel's flavours (values of its mode push word); one entry, 0,
    /// when it has none.
    pub variants: &'static [u32],
    /// The launch on `n` elements in a flavour, for tests that walk the
    /// table with random buffers; `None` for the breadth-first search's
    /// level kernels, whose inputs must be a consistent level (node ids,
    /// ranges, ranks): tests compare them with their twins buffer by buffer
    /// on real levels instead (`tests/vulkan_search.rs`).
    pub launch: Option<fn(n: u32, variant: u32) -> Launch>,
}

/// The box kernels' mode bit for a later chunk.
const fn box_continued(later_chunk: bool) -> u32 {
    if later_chunk {
        twins::segbox::CONTINUED
    } else {
        0
    }
}

fn spirv(name: &str) -> &'static [u8] {
    SPIRV.iter().find(|(n, _)| *n == name).map_or(&[], |(_, s)| *s)
}

macro_rules! kernel_table {
    ($($name:literal => bindings $b:expr, push $p:expr, spec $s:expr, tile $tile:expr, twin $t:path, variants $v:expr, launch $l:expr;)*) => {
        /// The kernel table.
        pub fn table() -> &'static [KernelInfo] {
            static TABLE: std::sync::OnceLock<Vec<KernelInfo>> = std::sync::OnceLock::new();
            TABLE.get_or_init(|| vec![$(KernelInfo {
                name: $name,
                spirv: spirv($name),
                bindings: $b,
                push_constant_words: $p,
                specialization: $s,
                tile: $tile,
                twin: $t,
                variants: $v,
                launch: $l,
            }),*])
        }
    };
}

kernel_table! {
    "scan_reduce" => bindings 2, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SCAN_ITEMS], tile SCAN_TILE,
        twin twins::scan_reduce, variants &[0], launch Some(|n, _| twins::scan_reduce_launch(n, SCAN_TILE));
    "scan_downsweep" => bindings 3, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SCAN_ITEMS], tile SCAN_TILE,
        twin twins::scan_downsweep, variants &[0, 1],
        launch Some(|n, inclusive| twins::scan_downsweep_launch(n, SCAN_TILE, inclusive != 0));
    "segscan_local" => bindings 6, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SEGSCAN_ITEMS], tile SEGSCAN_TILE,
        twin twins::segscan_local,
        variants &[twins::segscan::EXCLUSIVE, twins::segscan::INCLUSIVE, twins::segscan::CARRY],
        launch Some(|n, mode| twins::segscan_local_launch(n, SEGSCAN_TILE, mode));
    "segscan_fixup" => bindings 3, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SEGSCAN_ITEMS], tile SEGSCAN_TILE,
        twin twins::segscan_fixup, variants &[0], launch Some(|n, _| twins::segscan_fixup_launch(n, SEGSCAN_TILE));
    "segbox_reduce" => bindings 4, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SEGBOX_ITEMS], tile SEGBOX_TILE,
        twin twins::segbox_reduce, variants &[0, 1, 2, 3, 4, 5],
        launch Some(|n, v| twins::segbox_reduce_launch(n, SEGBOX_TILE, [0, 4, 12][v as usize % 3], box_continued(v >= 3)));
    "segbox_downsweep" => bindings 6, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SEGBOX_ITEMS], tile SEGBOX_TILE,
        twin twins::segbox_downsweep, variants &[0, 1, 2, 3, 4, 5, 6, 7],
        launch Some(|n, v| twins::segbox_downsweep_launch(n, SEGBOX_TILE, (v & 1) | box_continued(v & 4 != 0), [0, 12][(v as usize >> 1) & 1]));
    "segbox_carry" => bindings 4, push twins::scan::WORDS, spec &[1], tile 1, twin twins::segbox_carry,
        variants &[0], launch Some(|n, _| twins::segbox_carry_launch(n));
    "segbox_downsweep_far" => bindings 6, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SEGBOX_ITEMS], tile SEGBOX_TILE,
        twin twins::segbox_downsweep_far, variants &[0], launch None;
    "segbox_carry_far" => bindings 4, push twins::scan::WORDS, spec &[1], tile 1, twin twins::segbox_carry_far,
        variants &[0], launch None;
    "bfs_split" => bindings 5, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::split, variants &[0], launch None;
    "bfs_query_scatter" => bindings 9, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::query_scatter, variants &[0], launch None;
    "bfs_photon_flags" => bindings 8, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::photon_flags, variants &[0], launch None;
    "bfs_children" => bindings 10, push level::push::WORDS, spec &[ELEMENT_WORKGROUP, RADIANCE_WORKGROUP],
        tile ELEMENT_WORKGROUP, twin level::children, variants &[0], launch None;
    "bfs_totals" => bindings 2, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::totals, variants &[0], launch None;
    "bfs_photon_scatter" => bindings 11, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::photon_scatter, variants &[0], launch None;
    "bfs_query_compact" => bindings 6, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::query_compact, variants &[0], launch None;
    "bfs_node_compact" => bindings 4, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::node_compact, variants &[0], launch None;
    "bfs_radiance" => bindings 9, push level::push::WORDS, spec &[RADIANCE_WORKGROUP], tile RADIANCE_WORKGROUP,
        twin level::radiance, variants &[0], launch None;
    "bfs_rebase" => bindings 1, push level::push::WORDS, spec &[ELEMENT_WORKGROUP], tile ELEMENT_WORKGROUP,
        twin level::rebase, variants &[0], launch None;
    "scan_carry" => bindings 3, push twins::scan::WORDS, spec &[1], tile 1, twin twins::scan_carry,
        variants &[0, 1], launch Some(|n, inclusive| twins::scan_carry_launch(n, inclusive != 0));
    "copy_groups" => bindings 2, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SCAN_ITEMS], tile SCAN_TILE,
        twin twins::copy_groups, variants &[0], launch Some(|n, _| twins::copy_groups_launch(n, SCAN_TILE));
    "compact_downsweep" => bindings 4, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SCAN_ITEMS], tile SCAN_TILE,
        twin twins::compact_downsweep, variants &[0], launch Some(|n, _| twins::compact_downsweep_launch(n, SCAN_TILE));
    "compact_downsweep_far" => bindings 4, push twins::scan::WORDS, spec &[SCAN_WORKGROUP, SCAN_ITEMS], tile SCAN_TILE,
        twin twins::compact_downsweep_far, variants &[0], launch None;
    "compact_scatter" => bindings 4, push twins::scan::WORDS, spec &[SCAN_WORKGROUP], tile SCAN_WORKGROUP, twin twins::compact_scatter,
        variants &[0], launch Some(|n, _| twins::compact_scatter_launch(n, SCAN_WORKGROUP));
}

/// The row named `name`.
pub fn kernel_info(name: &str) -> Result<&'static KernelInfo> {
    table()
        .iter()
        .find(|k| k.name == name)
        .ok_or_else(|| Error::UnknownKernel(name.to_string()))
}

/// Builds the pipeline of a table row with its specialization constants.
pub fn build(ctx: &Context, name: &str) -> Result<Kernel> {
    let info = kernel_info(name)?;
    Kernel::new(ctx, info, info.specialization)
}

fn shared(ctx: &Context, name: &str) -> Result<Arc<Kernel>> {
    build(ctx, name).map(Arc::new)
}

fn max_groups(ctx: &Context) -> u32 {
    ctx.info().max_workgroup_count[0].min(ctx.info().max_workgroup_count[1])
}

fn scratch(ctx: &Context, name: String, words: u64) -> Result<Rc<Buffer>> {
    Buffer::new(ctx, &name, words.max(1) * 4).map(Rc::new)
}

/// The reduce-then-scan schedule that the scan and box drivers share (the
/// segmented scan's scan-then-fix-up walks the same levels): level j holds `counts[j]` elements (level 0 the input,
/// level j + 1 the tile products of level j); the reduce kernel runs up the
/// levels, the downsweep down them, each level's downsweep continuing from
/// the carries of the level above. No workgroup ever waits on another.
struct Schedule {
    counts: Vec<u32>,
    tile: u32,
    max: u32,
}

impl Schedule {
    fn new(ctx: &Context, n: u32, tile: u32) -> Self {
        Self {
            counts: twins::scan_levels(n, tile),
            tile,
            max: max_groups(ctx),
        }
    }

    fn levels(&self) -> usize {
        self.counts.len()
    }

    /// Records the reduce of every level j − 1 into level j (j = 1, 2, …),
    /// then the downsweep of every level from the top down.
    fn record<'a>(
        &self,
        rec: &mut Recording<'a>,
        mut reduce: impl FnMut(usize) -> (Arc<Kernel>, Vec<Bound<'a>>, Vec<u32>),
        mut downsweep: impl FnMut(usize) -> (Arc<Kernel>, Vec<Bound<'a>>, Vec<u32>),
    ) {
        for j in 1..self.levels() {
            let (k, b, p) = reduce(j);
            rec.dispatch(&k, b, p, Some(twins::scan::GROUPS_X), self.counts[j], self.max);
        }
        for j in (0..self.levels()).rev() {
            let (k, b, p) = downsweep(j);
            let groups = self.counts[j].div_ceil(self.tile).max(1);
            rec.dispatch(&k, b, p, Some(twins::scan::GROUPS_X), groups, self.max);
        }
    }
}

/// One chunk's element range of a scan past one binding.
#[derive(Clone, Copy)]
struct ChunkRange {
    start: u32,
    len: u32,
}

impl ChunkRange {
    /// The chunk's words of `b`.
    fn of<'a>(&self, b: &Bound<'a>) -> Bound<'a> {
        b.words(u64::from(self.start), u64::from(self.len))
    }
}

/// Records a scan of `n` elements longer than one binding, `chunk` at a
/// time: `one` records a chunk (its top level opening with the device
/// carry it is given), then `scan_carry` advances the carry from the
/// chunk's last `input` and `output` words.
#[allow(clippy::too_many_arguments)]
fn record_in_chunks<'a>(
    ctx: &Context,
    rec: &mut Recording<'a>,
    carry_kernel: &Arc<Kernel>,
    n: u32,
    chunk: u32,
    input: &Bound<'a>,
    output: &Bound<'a>,
    inclusive: bool,
    mut one: impl FnMut(&mut Recording<'a>, ChunkRange, Bound<'a>) -> Result<()>,
) -> Result<()> {
    let carry: Bound<'a> = Rc::new(Buffer::from_slice(ctx, "scan chunk carry", &[0u32])?).into();
    let mut start = 0u32;
    while start < n {
        let range = ChunkRange {
            start,
            len: chunk.min(n - start),
        };
        one(rec, range, carry.clone())?;
        rec.dispatch(
            carry_kernel,
            vec![range.of(input), range.of(output), carry.clone()],
            vec![range.len, u32::from(inclusive), 0, 0],
            Some(twins::scan::GROUPS_X),
            1,
            max_groups(ctx),
        );
        start += range.len;
    }
    Ok(())
}

/// A compaction kernel fused into a scan's last level: the kernel, its
/// output (the indices, or the buffer holding their address), its count and
/// the index of the chunk's element 0 (push word `STRIDE`).
struct Fused<'a> {
    kernel: Arc<Kernel>,
    target: Bound<'a>,
    count: Bound<'a>,
    base: u32,
}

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
    chunk: u32,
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
            return self.record_chunk(ctx, rec, input, None, zero, n, inclusive, None);
        }
        let output_buffer = scratch(ctx, "scan output".into(), u64::from(n))?;
        let output: Bound<'a> = output_buffer.clone().into();
        record_in_chunks(
            ctx,
            rec,
            &self.carry,
            n,
            self.chunk,
            &input,
            &output,
            inclusive,
            |rec, range, carry| {
                let (i, o) = (range.of(&input), range.of(&output));
                self.record_chunk(ctx, rec, i, Some(o), carry, range.len, inclusive, None)
                    .map(drop)
            },
        )?;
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
    #[allow(clippy::too_many_arguments)]
    fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        input: Bound<'a>,
        output: Option<Bound<'a>>,
        offset: Bound<'a>,
        n: u32,
        inclusive: bool,
        compact: Option<Fused<'a>>,
    ) -> Result<ScanBuffers> {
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
            return self.record_chunk(ctx, rec, values, flags, None, None, n, inclusive);
        }
        let output_buffer = scratch(ctx, "segscan output".into(), u64::from(n))?;
        let output: Bound<'a> = output_buffer.clone().into();
        record_in_chunks(
            ctx,
            rec,
            &self.carry,
            n,
            self.chunk,
            &values,
            &output,
            inclusive,
            |rec, range, carry| {
                let (v, f, o) = (range.of(&values), range.of(&flags), range.of(&output));
                self.record_chunk(ctx, rec, v, f, Some(o), Some(carry), range.len, inclusive)
                    .map(drop)
            },
        )?;
        Ok(SegmentedScanBuffers {
            sums: Vec::new(),
            carries: vec![output_buffer],
            levels: vec![n],
        })
    }

    /// One chunk: the segmented scan of `n` elements into `output` (a new
    /// buffer when `None`), the segment open at its start continued with
    /// `carry[0]` when given.
    #[allow(clippy::too_many_arguments)]
    fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        values: Bound<'a>,
        flags: Bound<'a>,
        output: Option<Bound<'a>>,
        carry: Option<Bound<'a>>,
        n: u32,
        inclusive: bool,
    ) -> Result<SegmentedScanBuffers> {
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
            self.scan
                .record_chunk(ctx, rec, flags, None, zero()?, n, false, Some(fused))?;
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
            self.scan.record_chunk(
                ctx,
                rec,
                part.of(&flags),
                None,
                offset,
                part.len,
                false,
                Some(fused),
            )?;
            carry = count;
            start += part.len;
        }
        Ok(Compacted {
            indices,
            count: carry,
        })
    }
}

/// Segmented box reduction: the box of every segment of points (head flags;
/// element 0 always starts a segment), e.g. BBox(Q) of every node's queries.
///
/// Points longer than one storage-buffer binding holds (4M 32-byte records
/// on lavapipe) are reduced chunk by chunk over binding ranges: each chunk's
/// element 0 continues the segment open at the previous chunk's end
/// ([`twins::segbox::CONTINUED`]), its top level opens with that segment's
/// box so far, which `segbox_carry` copies from the output between chunks.
/// An output larger than one binding (5.5M segments on lavapipe) is written
/// and read through its device address (`segbox_downsweep_far`,
/// `segbox_carry_far`): where a chunk's segments land in it depends on the
/// flags, so it cannot be cut into ranges when recording. Devices without
/// `bufferDeviceAddress` reduce one binding's worth of boxes at most.
#[derive(Debug)]
pub struct SegmentedBoxes {
    scan: Scan,
    reduce: Arc<Kernel>,
    downsweep: Arc<Kernel>,
    carry: Arc<Kernel>,
    downsweep_far: Arc<Kernel>,
    carry_far: Arc<Kernel>,
    chunk: u32,
    always_far: bool,
}

/// Where the level-0 downsweeps write the segment boxes: the output bound,
/// or the buffer holding its address.
struct BoxOutput<'a> {
    downsweep: Arc<Kernel>,
    carry: Arc<Kernel>,
    binding: Bound<'a>,
}

impl SegmentedBoxes {
    /// Builds the pipelines.
    pub fn new(ctx: &Context) -> Result<Self> {
        Self::with_chunk(ctx, u32::MAX / SEGBOX_TILE * SEGBOX_TILE)
    }

    /// As [`SegmentedBoxes::new`] with chunks of at most `chunk` points (a
    /// multiple of [`SEGBOX_TILE`]; fewer where a binding holds fewer): tests
    /// use small chunks to cover the chunked path.
    pub fn with_chunk(ctx: &Context, chunk: u32) -> Result<Self> {
        if chunk == 0 || !chunk.is_multiple_of(SEGBOX_TILE) {
            return Err(Error::InvalidArgument(format!(
                "box reduction chunk of {chunk} points is not a positive multiple of {SEGBOX_TILE}"
            )));
        }
        Ok(Self {
            scan: Scan::new(ctx)?,
            reduce: shared(ctx, "segbox_reduce")?,
            downsweep: shared(ctx, "segbox_downsweep")?,
            carry: shared(ctx, "segbox_carry")?,
            downsweep_far: shared(ctx, "segbox_downsweep_far")?,
            carry_far: shared(ctx, "segbox_carry_far")?,
            chunk,
            always_far: false,
        })
    }

    /// The same writing the output through its device address whatever its
    /// size (tests cover that path with small outputs); an error on a device
    /// without `bufferDeviceAddress`.
    pub fn through_address(mut self, ctx: &Context) -> Result<Self> {
        if !ctx.info().buffer_device_address {
            return Err(Error::InvalidArgument(format!(
                "{} has no bufferDeviceAddress for an output written through its address",
                ctx.info().name
            )));
        }
        self.always_far = true;
        Ok(self)
    }

    /// Boxes of the segments of the first `n` points of `points` (`stride`
    /// u32 words each, xyz first as f32) with head flags `flags` (0 or 1),
    /// and waits; `segments` is their number (one more than the heads after
    /// element 0). Returns a buffer of `segments` boxes, 6 floats each (min
    /// xyz, max xyz).
    pub fn run(
        &self,
        ctx: &Context,
        points: &Buffer,
        flags: &Buffer,
        n: u32,
        stride: u32,
        segments: u32,
    ) -> Result<Rc<Buffer>> {
        let mut rec = Recording::new();
        let out = self.record(ctx, &mut rec, points.into(), flags.into(), n, stride, segments)?;
        rec.submit(ctx)?;
        Ok(out)
    }

    /// Records the box reduction into `rec`.
    #[allow(clippy::too_many_arguments)]
    pub fn record<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        points: Bound<'a>,
        flags: Bound<'a>,
        n: u32,
        stride: u32,
        segments: u32,
    ) -> Result<Rc<Buffer>> {
        if stride < 4 || !stride.is_multiple_of(4) {
            return Err(Error::InvalidArgument(format!(
                "point stride of {stride} words: the box kernels read points as 16-byte groups, \
                 so records are a positive multiple of 4 words"
            )));
        }
        let range = u64::from(ctx.info().max_storage_buffer_range);
        let out_bytes = u64::from(segments.max(1)) * 24;
        let fitting =
            (range / (u64::from(stride) * 4) / u64::from(SEGBOX_TILE)).max(1) * u64::from(SEGBOX_TILE);
        let chunk = fitting.min(u64::from(self.chunk)) as u32;
        let ids = self.scan.record(ctx, rec, flags.clone(), n, true)?.scanned[0].clone();
        let ids: Bound<'a> = ids.into();
        let origin = flags.words(0, 1);
        let out = scratch(ctx, "segment boxes".into(), u64::from(segments.max(1)) * 6)?;
        let output = if out_bytes > range || self.always_far {
            let Some(address) = out.device_address() else {
                return Err(Error::TooLarge(format!(
                    "{segments} segment boxes ({} MiB) exceed the device's {} MiB per storage binding, \
                     and it has no bufferDeviceAddress",
                    out_bytes >> 20,
                    range >> 20
                )));
            };
            // No binding holds the output: the recording keeps it alive until done.
            rec.keep(out.clone());
            let target = [address as u32, (address >> 32) as u32, segments.max(1), 0];
            BoxOutput {
                downsweep: self.downsweep_far.clone(),
                carry: self.carry_far.clone(),
                binding: Rc::new(Buffer::from_slice(ctx, "segment boxes address", &target)?).into(),
            }
        } else {
            BoxOutput {
                downsweep: self.downsweep.clone(),
                carry: self.carry.clone(),
                binding: out.clone().into(),
            }
        };
        let e = twins::EMPTY_BOX.map(f32::to_bits);
        let empty = [e[0], e[1], e[2], 0, e[3], e[4], e[5], 0];
        let carry = Rc::new(Buffer::from_slice(ctx, "segbox chunk carry", &empty)?);
        let mut start = 0u32;
        loop {
            let len = chunk.min(n - start);
            let part = ChunkRange { start, len };
            let chunk_points = points.words(
                u64::from(start) * u64::from(stride),
                u64::from(len) * u64::from(stride),
            );
            let continued = box_continued(start > 0);
            self.record_chunk(
                ctx,
                rec,
                [chunk_points, part.of(&flags), part.of(&ids), origin.clone()],
                carry.clone(),
                &output,
                len,
                stride,
                continued,
            )?;
            start += len;
            if start >= n {
                break;
            }
            rec.dispatch(
                &output.carry,
                vec![
                    part.of(&ids),
                    origin.clone(),
                    output.binding.clone(),
                    carry.clone().into(),
                ],
                vec![len, 0, 0, 0],
                Some(twins::scan::GROUPS_X),
                1,
                max_groups(ctx),
            );
        }
        Ok(out)
    }

    /// One chunk of `n` points: `inputs` are its points, flags and segment
    /// ids and the whole reduction's first flag; its top level opens with
    /// `carry`, its level 0 writes segment boxes to `out`.
    #[allow(clippy::too_many_arguments)]
    fn record_chunk<'a>(
        &self,
        ctx: &Context,
        rec: &mut Recording<'a>,
        inputs: [Bound<'a>; 4],
        carry: Rc<Buffer>,
        out: &BoxOutput<'a>,
        n: u32,
        stride: u32,
        continued: u32,
    ) -> Result<()> {
        let [points, flags, ids, origin] = inputs;
        let sched = Schedule::new(ctx, n, SEGBOX_TILE);
        let levels = sched.counts.clone();
        let sums = (1..levels.len())
            .map(|j| {
                Ok((
                    scratch(
                        ctx,
                        format!("segbox level {j} boxes"),
                        u64::from(levels[j]) * BOX_WORDS,
                    )?,
                    scratch(ctx, format!("segbox level {j} flags"), u64::from(levels[j]))?,
                ))
            })
            .collect::<Result<Vec<_>>>()?;
        let carries = (1..levels.len())
            .map(|j| {
                scratch(
                    ctx,
                    format!("segbox level {j} carries"),
                    u64::from(levels[j]) * BOX_WORDS,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let level_inputs = |j: usize| -> (Bound<'a>, Bound<'a>) {
            if j == 0 {
                (points.clone(), flags.clone())
            } else {
                (sums[j - 1].0.clone().into(), sums[j - 1].1.clone().into())
            }
        };
        let top = levels.len() - 1;
        sched.record(
            rec,
            |j| {
                let (p, f) = level_inputs(j - 1);
                (
                    self.reduce.clone(),
                    vec![p, f, sums[j - 1].0.clone().into(), sums[j - 1].1.clone().into()],
                    vec![levels[j - 1], continued, 0, if j == 1 { stride } else { 0 }],
                )
            },
            |j| {
                let (p, f) = level_inputs(j);
                let level_carry = if j == top {
                    carry.clone()
                } else {
                    carries[j].clone()
                };
                let (kernel, mode, s, target) = if j == 0 {
                    (
                        out.downsweep.clone(),
                        twins::segbox::SEGMENTS,
                        stride,
                        out.binding.clone(),
                    )
                } else {
                    (
                        self.downsweep.clone(),
                        twins::segbox::CARRY,
                        0,
                        carries[j - 1].clone().into(),
                    )
                };
                (
                    kernel,
                    vec![p, f, level_carry.into(), ids.clone(), origin.clone(), target],
                    vec![levels[j], mode | continued, 0, s],
                )
            },
        );
        Ok(())
    }
}
