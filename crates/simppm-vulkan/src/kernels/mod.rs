//! The kernel table and the drivers that chain kernels into algorithms.
//!
//! Every `glsl/*.comp` is compiled by the build script; the table gives each
//! its bindings, push-constant size and CPU twin. Conformance tests walk the
//! table, so a kernel without a twin cannot slip in (a test also checks that
//! every compiled shader has a row).

use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
pub use crate::gpu::KernelInfo;
use crate::gpu::{Bound, Kernel, Recording};
use simppm_scheduler::LevelKernel;
use simppm_search::twins;
use simppm_search::twins::bfs as level;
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
            TABLE.get_or_init(|| {
                let mut rows = vec![$(KernelInfo {
                    name: $name,
                    spirv: spirv($name),
                    bindings: $b,
                    push_constant_words: $p,
                    specialization: $s,
                    tile: $tile,
                    twin: $t,
                    variants: $v,
                    launch: $l,
                }),*];
                // The level kernels' rows come from the scheduler's one table of them.
                rows.extend(LevelKernel::ALL.iter().map(|&k| KernelInfo {
                    name: k.name(),
                    spirv: spirv(k.name()),
                    bindings: k.bindings(),
                    push_constant_words: level::push::WORDS,
                    specialization: k.specialization(),
                    tile: k.workgroup(),
                    twin: k.twin(),
                    variants: &[0],
                    launch: None,
                }));
                rows
            })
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

/// A scan of `n` elements longer than one binding, cut into chunks of
/// `chunk`, each chunk's carry advanced by `carry_kernel` from its last
/// `input` and `output` words.
struct ChunkedScan<'k, 'a> {
    carry_kernel: &'k Arc<Kernel>,
    n: u32,
    chunk: u32,
    input: &'k Bound<'a>,
    output: &'k Bound<'a>,
    inclusive: bool,
}

/// Records `plan` chunk by chunk: `one` records a chunk (its top level
/// opening with the device carry it is given), then the carry kernel
/// advances the carry.
fn record_in_chunks<'a>(
    ctx: &Context,
    rec: &mut Recording<'a>,
    plan: ChunkedScan<'_, 'a>,
    mut one: impl FnMut(&mut Recording<'a>, ChunkRange, Bound<'a>) -> Result<()>,
) -> Result<()> {
    let ChunkedScan {
        carry_kernel,
        n,
        chunk,
        input,
        output,
        inclusive,
    } = plan;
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

mod compact;
mod scan;
mod segbox;
mod segscan;

pub use compact::*;
pub use scan::*;
pub use segbox::*;
pub use segscan::*;
