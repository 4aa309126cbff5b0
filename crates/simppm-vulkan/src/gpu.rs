//! Compute pipelines and command submission.

use crate::buffer::Buffer;
use crate::context::{Context, Shared};
use crate::error::{vk_error, Error, Result};
use crate::submit::submit;
use ash::vk;
use simppm_search::twins::{Launch, Twin};
use std::rc::Rc;
use std::sync::atomic::Ordering;
use std::sync::Arc;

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

/// A compute pipeline for one kernel of the table: storage buffers at
/// bindings 0..n of set 0, push constants, specialization constants 0..k.
pub struct Kernel {
    shared: Arc<Shared>,
    /// The table entry.
    pub info: &'static KernelInfo,
    module: vk::ShaderModule,
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
}

impl std::fmt::Debug for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kernel")
            .field("name", &self.info.name)
            .finish_non_exhaustive()
    }
}

impl Kernel {
    /// Builds the pipeline with specialization constants `spec` (ids 0, 1, ...).
    pub fn new(ctx: &Context, info: &'static KernelInfo, spec: &[u32]) -> Result<Self> {
        let shared = ctx.shared.clone();
        let words = ash::util::read_spv(&mut std::io::Cursor::new(info.spirv)).map_err(|_| Error::Vk {
            call: "read_spv",
            result: vk::Result::ERROR_INVALID_SHADER_NV,
        })?;
        let module_info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: the SPIR-V was produced by glslang at build time; the create info lives for the call.
        let module = unsafe { shared.device.create_shader_module(&module_info, None) }
            .map_err(vk_error("vkCreateShaderModule"))?;
        // Objects are handed to `Kernel` as soon as they exist, so that its
        // Drop cleans up after a failure at any later step.
        let mut kernel = Self {
            shared,
            info,
            module,
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
        };
        let bindings: Vec<vk::DescriptorSetLayoutBinding<'_>> = (0..info.bindings)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        // SAFETY: the device is valid and the create info lives for the call.
        kernel.set_layout = unsafe { kernel.shared.device.create_descriptor_set_layout(&set_info, None) }
            .map_err(vk_error("vkCreateDescriptorSetLayout"))?;
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .size(info.push_constant_words * 4)];
        let set_layouts = [kernel.set_layout];
        let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        if info.push_constant_words > 0 {
            layout_info = layout_info.push_constant_ranges(&ranges);
        }
        // SAFETY: the set layout belongs to this device; the create info lives for the call.
        kernel.layout = unsafe { kernel.shared.device.create_pipeline_layout(&layout_info, None) }
            .map_err(vk_error("vkCreatePipelineLayout"))?;
        let entries: Vec<vk::SpecializationMapEntry> = (0..spec.len() as u32)
            .map(|i| vk::SpecializationMapEntry {
                constant_id: i,
                offset: i * 4,
                size: 4,
            })
            .collect();
        let spec_data: &[u8] = bytemuck::cast_slice(spec);
        let spec_info = vk::SpecializationInfo::default()
            .map_entries(&entries)
            .data(spec_data);
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(kernel.module)
            .name(c"main")
            .specialization_info(&spec_info);
        let pipeline_info = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(kernel.layout)];
        // SAFETY: module and layout belong to this device; the create infos live for the call.
        let pipelines = unsafe {
            kernel
                .shared
                .device
                .create_compute_pipelines(vk::PipelineCache::null(), &pipeline_info, None)
        }
        .map_err(|(_, e)| vk_error("vkCreateComputePipelines")(e))?;
        kernel.pipeline = pipelines[0];
        Ok(kernel)
    }
}

impl Drop for Kernel {
    fn drop(&mut self) {
        if self.shared.hung.load(Ordering::Acquire) {
            return; // work that outlived its fence may still use it: leaked
        }
        let d = &self.shared.device;
        // SAFETY: destroyed once; no submission using it is pending (every submit waits).
        unsafe { d.destroy_pipeline(self.pipeline, None) };
        // SAFETY: as above; null handles are ignored by Vulkan.
        unsafe { d.destroy_pipeline_layout(self.layout, None) };
        // SAFETY: as above.
        unsafe { d.destroy_descriptor_set_layout(self.set_layout, None) };
        // SAFETY: as above.
        unsafe { d.destroy_shader_module(self.module, None) };
    }
}

/// One dispatch of a sequence: the kernel, its buffers in binding order,
/// its push constants and its workgroup grid.
#[derive(Debug)]
pub struct Dispatch<'a> {
    /// The kernel.
    pub kernel: &'a Kernel,
    /// Buffers for bindings 0, 1, ...
    pub buffers: Vec<&'a Buffer>,
    /// Push constant words.
    pub push: Vec<u32>,
    /// Workgroups in x and y.
    pub groups: [u32; 2],
    /// Per buffer, the bound (offset, size) in bytes; `None`: whole buffers.
    /// Each range must fit the device's storage-buffer range, which is how
    /// buffers larger than one binding are processed in pieces.
    pub ranges: Option<Vec<(u64, u64)>>,
}

impl Dispatch<'_> {
    /// The (offset, size) in bytes bound for buffer `b`.
    fn range(&self, b: usize) -> (u64, u64) {
        match &self.ranges {
            Some(r) => r[b],
            None => (0, self.buffers[b].size()),
        }
    }
}

/// A buffer bound by a recorded dispatch: borrowed for the recording's
/// lifetime, or shared, so that the recording keeps it alive until it has
/// been submitted however soon its owner lets go of it; the whole buffer or
/// a range of it.
#[derive(Debug, Clone)]
pub struct Bound<'a> {
    buffer: Held<'a>,
    /// (offset, size) in bytes; `None`: the whole buffer.
    range: Option<(u64, u64)>,
}

#[derive(Debug, Clone)]
enum Held<'a> {
    Borrowed(&'a Buffer),
    Shared(Rc<Buffer>),
}

impl Bound<'_> {
    /// Words `offset .. offset + words` of the same buffer (relative to this
    /// binding's own range), rounded up to whole 16-byte groups where the
    /// buffer has them: the element kernels move u32 arrays as uvec4 groups
    /// and may read and write the padding of the group holding the last
    /// element (`glsl/common/scan.glsl`).
    pub fn words(&self, offset: u64, words: u64) -> Self {
        let start = self.range.map_or(0, |r| r.0) + offset * 4;
        let size = (words * 4).max(4).next_multiple_of(16);
        let size = size.min(self.size().saturating_sub(start)).max(4);
        Self {
            buffer: self.buffer.clone(),
            range: Some((start, size)),
        }
    }

    /// The bound (offset, size) in bytes.
    pub fn range(&self) -> (u64, u64) {
        self.range.unwrap_or((0, self.size()))
    }
}

impl std::ops::Deref for Bound<'_> {
    type Target = Buffer;
    fn deref(&self) -> &Buffer {
        match &self.buffer {
            Held::Borrowed(b) => b,
            Held::Shared(b) => b,
        }
    }
}

impl From<Rc<Buffer>> for Bound<'_> {
    fn from(b: Rc<Buffer>) -> Self {
        Self {
            buffer: Held::Shared(b),
            range: None,
        }
    }
}

impl<'a> From<&'a Buffer> for Bound<'a> {
    fn from(b: &'a Buffer) -> Self {
        Self {
            buffer: Held::Borrowed(b),
            range: None,
        }
    }
}

/// One recorded dispatch.
#[derive(Debug)]
struct Step<'a> {
    kernel: Arc<Kernel>,
    buffers: Vec<Bound<'a>>,
    push: Vec<u32>,
    groups: [u32; 2],
}

/// Dispatches recorded in order and submitted together: one command buffer,
/// a barrier between consecutive dispatches, one wait. Drivers record into
/// it, so that a whole level of the search is one submission.
#[derive(Debug, Default)]
pub struct Recording<'a> {
    steps: Vec<Step<'a>>,
    /// Buffers the dispatches reach by device address, not by binding:
    /// held until the submission is done like the bound ones.
    kept: Vec<Rc<Buffer>>,
}

impl<'a> Recording<'a> {
    /// An empty recording.
    pub fn new() -> Self {
        Self {
            steps: Vec::new(),
            kept: Vec::new(),
        }
    }

    /// Keeps `buffer` alive until the recording is submitted and done: for
    /// buffers a kernel reaches through a device address passed in another
    /// buffer, which no binding holds.
    pub fn keep(&mut self, buffer: Rc<Buffer>) {
        self.kept.push(buffer);
    }

    /// Records a dispatch of `kernel` on `groups` workgroups (a 2-D grid
    /// within `max` per dimension; the push word at `groups_x_word`, if any,
    /// receives the grid's width).
    pub fn dispatch(
        &mut self,
        kernel: &Arc<Kernel>,
        buffers: Vec<Bound<'a>>,
        mut push: Vec<u32>,
        groups_x_word: Option<usize>,
        groups: u32,
        max: u32,
    ) {
        let g = grid(groups, max);
        if let Some(w) = groups_x_word.filter(|&w| w < push.len()) {
            push[w] = g[0];
        }
        self.steps.push(Step {
            kernel: kernel.clone(),
            buffers,
            push,
            groups: g,
        });
    }

    /// Dispatches recorded and not yet submitted.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether nothing waits for submission.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Kernel names of the recorded dispatches, in order.
    pub fn names(&self) -> Vec<&'static str> {
        self.steps.iter().map(|s| s.kernel.info.name).collect()
    }

    /// Submits everything recorded and waits; the recording is empty after
    /// (and its buffers released) whether or not the submission succeeded.
    pub fn submit(&mut self, ctx: &Context) -> Result<()> {
        self.submit_inner(ctx, false).map(drop)
    }

    /// As [`Recording::submit`], and returns each dispatch's GPU time from
    /// timestamps (`None` when the device has none).
    pub fn submit_timed(&mut self, ctx: &Context) -> Result<Option<Vec<std::time::Duration>>> {
        self.submit_inner(ctx, true)
    }

    fn submit_inner(&mut self, ctx: &Context, timed: bool) -> Result<Option<Vec<std::time::Duration>>> {
        let steps = std::mem::take(&mut self.steps);
        // Released when this returns, after the wait (or the failure).
        let _kept = std::mem::take(&mut self.kept);
        let dispatches: Vec<Dispatch<'_>> = steps
            .iter()
            .map(|s| Dispatch {
                kernel: &s.kernel,
                buffers: s.buffers.iter().map(|b| &**b).collect(),
                push: s.push.clone(),
                groups: s.groups,
                ranges: Some(s.buffers.iter().map(Bound::range).collect()),
            })
            .collect();
        if timed {
            run_timed(ctx, &dispatches)
        } else {
            run(ctx, &dispatches).map(|_| None)
        }
    }
}

/// Splits `groups` workgroups into a 2-D grid within `max` per dimension:
/// (x, y) with x·y ≥ groups; kernels recover the linear index as y·x_count + x
/// and ignore indices ≥ groups.
pub fn grid(groups: u32, max: u32) -> [u32; 2] {
    let max = max.max(1);
    if groups <= max {
        return [groups.max(1), 1];
    }
    let y = groups.div_ceil(max);
    [groups.div_ceil(y), y]
}

/// The barrier between dependent dispatches: all shader writes before are
/// visible to all shader reads and writes after.
fn compute_barrier(ctx: &Context, cmd: vk::CommandBuffer) {
    let barrier = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(
            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::TRANSFER_READ,
        )];
    // SAFETY: the command buffer is recording; the barrier struct lives for the call.
    unsafe {
        ctx.shared.device.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
            vk::DependencyFlags::empty(),
            &barrier,
            &[],
            &[],
        )
    };
}

/// Runs the dispatches in order in one submission, with a barrier between
/// consecutive ones, and waits for them.
pub fn run(ctx: &Context, dispatches: &[Dispatch<'_>]) -> Result<()> {
    run_inner(ctx, dispatches, None)
}

/// As [`run`], and returns the GPU time of each dispatch from timestamps
/// (`None` when the device has no compute timestamps).
pub fn run_timed(ctx: &Context, dispatches: &[Dispatch<'_>]) -> Result<Option<Vec<std::time::Duration>>> {
    let period = ctx.shared.info.timestamp_period_ns;
    if period <= 0.0 || dispatches.is_empty() {
        run(ctx, dispatches)?;
        return Ok(None);
    }
    let s = &ctx.shared;
    let info = vk::QueryPoolCreateInfo::default()
        .query_type(vk::QueryType::TIMESTAMP)
        .query_count(2 * dispatches.len() as u32);
    // SAFETY: the device is valid and the create info lives for the call.
    let pool = unsafe { s.device.create_query_pool(&info, None) }.map_err(vk_error("vkCreateQueryPool"))?;
    let result = run_inner(ctx, dispatches, Some(pool)).and_then(|_| {
        let mut ticks = vec![0u64; 2 * dispatches.len()];
        // SAFETY: every query was written by the completed submission; the slice matches the count.
        unsafe {
            s.device.get_query_pool_results(
                pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vk_error("vkGetQueryPoolResults"))?;
        Ok(ticks
            .chunks_exact(2)
            .map(|t| {
                std::time::Duration::from_nanos((t[1].saturating_sub(t[0]) as f64 * f64::from(period)) as u64)
            })
            .collect())
    });
    // SAFETY: the submission that used the pool has completed.
    unsafe { s.device.destroy_query_pool(pool, None) };
    result.map(Some)
}

fn run_inner(ctx: &Context, dispatches: &[Dispatch<'_>], timestamps: Option<vk::QueryPool>) -> Result<()> {
    if dispatches.is_empty() {
        return Ok(());
    }
    for d in dispatches {
        validate(ctx, d)?;
    }
    let s = &ctx.shared;
    let pool = create_descriptor_pool(ctx, dispatches)?;
    let result = write_descriptor_sets(ctx, pool, dispatches).and_then(|sets| {
        submit(ctx, "compute dispatch", |cmd| {
            record(ctx, cmd, dispatches, &sets, timestamps)
        })
    });
    if s.hung.load(Ordering::Acquire) {
        return result; // the work may still use the pool's sets: leaked
    }
    // SAFETY: the submission has completed, so no set from the pool is in use.
    unsafe { s.device.destroy_descriptor_pool(pool, None) };
    result
}

/// Checks a dispatch against its kernel's table row (counts of buffers,
/// push words and ranges) and against the device's limits (grid, binding
/// range, offset alignment).
fn validate(ctx: &Context, d: &Dispatch<'_>) -> Result<()> {
    let info = &ctx.shared.info;
    let kernel = d.kernel.info.name;
    let counts = [
        ("buffers", d.kernel.info.bindings as usize, d.buffers.len()),
        (
            "push-constant words",
            d.kernel.info.push_constant_words as usize,
            d.push.len(),
        ),
        (
            "binding ranges",
            d.buffers.len(),
            d.ranges.as_ref().map_or(d.buffers.len(), Vec::len),
        ),
    ];
    if let Some(&(what, expected, got)) = counts.iter().find(|(_, expected, got)| expected != got) {
        return Err(Error::Arguments {
            kernel,
            what,
            expected,
            got,
        });
    }
    let max = info.max_workgroup_count;
    if d.groups[0] > max[0] || d.groups[1] > max[1] {
        return Err(Error::TooLarge(format!(
            "{kernel}: {}x{} workgroups exceed the device's {}x{}",
            d.groups[0], d.groups[1], max[0], max[1]
        )));
    }
    for (i, b) in d.buffers.iter().enumerate() {
        let (offset, size) = d.range(i);
        if size > u64::from(info.max_storage_buffer_range) {
            return Err(Error::TooLarge(format!(
                "{kernel}: buffer {} of {size} bytes exceeds the device's storage-buffer range of {} bytes",
                b.name(),
                info.max_storage_buffer_range
            )));
        }
        if size == 0
            || offset + size > b.size()
            || !offset.is_multiple_of(info.min_storage_buffer_offset_alignment)
        {
            return Err(Error::InvalidArgument(format!(
                "{kernel}: range {offset}+{size} of buffer {} ({} bytes) is empty, out of bounds or misaligned",
                b.name(),
                b.size()
            )));
        }
    }
    Ok(())
}

/// A descriptor pool with one set per dispatch and room for all their
/// bindings.
fn create_descriptor_pool(ctx: &Context, dispatches: &[Dispatch<'_>]) -> Result<vk::DescriptorPool> {
    let descriptors: u32 = dispatches.iter().map(|d| d.kernel.info.bindings).sum();
    let sizes = [vk::DescriptorPoolSize::default()
        .ty(vk::DescriptorType::STORAGE_BUFFER)
        .descriptor_count(descriptors.max(1))];
    let pool_info = vk::DescriptorPoolCreateInfo::default()
        .max_sets(dispatches.len() as u32)
        .pool_sizes(&sizes);
    // SAFETY: the device is valid and the create info lives for the call.
    unsafe { ctx.shared.device.create_descriptor_pool(&pool_info, None) }
        .map_err(vk_error("vkCreateDescriptorPool"))
}

/// Allocates each dispatch's descriptor set from `pool` and points its
/// bindings at the dispatch's buffer ranges.
fn write_descriptor_sets(
    ctx: &Context,
    pool: vk::DescriptorPool,
    dispatches: &[Dispatch<'_>],
) -> Result<Vec<vk::DescriptorSet>> {
    let s = &ctx.shared;
    let layouts: Vec<vk::DescriptorSetLayout> = dispatches.iter().map(|d| d.kernel.set_layout).collect();
    let alloc = vk::DescriptorSetAllocateInfo::default()
        .descriptor_pool(pool)
        .set_layouts(&layouts);
    // SAFETY: pool and layouts belong to this device; the pool has room for every set.
    let sets =
        unsafe { s.device.allocate_descriptor_sets(&alloc) }.map_err(vk_error("vkAllocateDescriptorSets"))?;
    let infos: Vec<Vec<vk::DescriptorBufferInfo>> = dispatches
        .iter()
        .map(|d| {
            d.buffers
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    let (offset, size) = d.range(i);
                    vk::DescriptorBufferInfo::default()
                        .buffer(b.buffer)
                        .offset(offset)
                        .range(size)
                })
                .collect()
        })
        .collect();
    let writes: Vec<vk::WriteDescriptorSet<'_>> = sets
        .iter()
        .zip(&infos)
        .flat_map(|(set, infos)| {
            infos.iter().enumerate().map(move |(b, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(*set)
                    .dst_binding(b as u32)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .buffer_info(std::slice::from_ref(info))
            })
        })
        .collect();
    // SAFETY: every set, buffer and info is valid and lives for the call.
    unsafe { s.device.update_descriptor_sets(&writes, &[]) };
    Ok(sets)
}

/// Records the dispatches into `cmd` in order, a barrier between
/// consecutive ones, each between two timestamps when `timestamps` is given.
fn record(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    dispatches: &[Dispatch<'_>],
    sets: &[vk::DescriptorSet],
    timestamps: Option<vk::QueryPool>,
) {
    let s = &ctx.shared;
    if let Some(pool) = timestamps {
        // SAFETY: the pool belongs to this device and holds 2 queries per dispatch.
        unsafe {
            s.device
                .cmd_reset_query_pool(cmd, pool, 0, 2 * dispatches.len() as u32)
        };
    }
    for (i, (d, set)) in dispatches.iter().zip(sets).enumerate() {
        if i > 0 {
            compute_barrier(ctx, cmd);
        }
        let query = 2 * i as u32;
        write_timestamp(ctx, cmd, timestamps, vk::PipelineStageFlags::TOP_OF_PIPE, query);
        record_dispatch(ctx, cmd, d, *set);
        write_timestamp(
            ctx,
            cmd,
            timestamps,
            vk::PipelineStageFlags::BOTTOM_OF_PIPE,
            query + 1,
        );
    }
}

/// Writes timestamp `query` of `pool` at `stage`, if there is a pool.
fn write_timestamp(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    pool: Option<vk::QueryPool>,
    stage: vk::PipelineStageFlags,
    query: u32,
) {
    if let Some(pool) = pool {
        // SAFETY: the query was reset at the start of the recording and is written once.
        unsafe { ctx.shared.device.cmd_write_timestamp(cmd, stage, pool, query) };
    }
}

/// Records one dispatch: its pipeline, descriptor set, push constants and grid.
fn record_dispatch(ctx: &Context, cmd: vk::CommandBuffer, d: &Dispatch<'_>, set: vk::DescriptorSet) {
    let device = &ctx.shared.device;
    // SAFETY: the command buffer is recording and the pipeline belongs to this device.
    unsafe { device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, d.kernel.pipeline) };
    // SAFETY: the set matches the pipeline layout's set 0.
    unsafe {
        device.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            d.kernel.layout,
            0,
            &[set],
            &[],
        )
    };
    if !d.push.is_empty() {
        // SAFETY: the range matches the layout's push-constant range (checked in `validate`).
        unsafe {
            device.cmd_push_constants(
                cmd,
                d.kernel.layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytemuck::cast_slice(&d.push),
            )
        };
    }
    // SAFETY: the grid was checked against the device limits in `validate`.
    unsafe { device.cmd_dispatch(cmd, d.groups[0], d.groups[1], 1) };
}

#[cfg(test)]
mod tests {
    use super::grid;

    #[test]
    fn grid_covers_every_group_within_the_limit() {
        for groups in [0u32, 1, 7, 65535, 65536, 1 << 20, (1 << 28) / 256 + 3] {
            let [x, y] = grid(groups, 65535);
            assert!(x <= 65535 && y <= 65535);
            assert!(u64::from(x) * u64::from(y) >= u64::from(groups));
            assert!(u64::from(x) * u64::from(y) < u64::from(groups) + u64::from(y).max(1) + 1);
        }
    }
}
