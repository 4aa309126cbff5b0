//! The breadth-first simultaneous search on Vulkan: the
//! [`simppm_scheduler::bfs::Backend`] whose level kernels are the
//! `glsl/bfs_*.comp` pipelines and whose scans are this crate's drivers.
//! The schedule itself (the node queue, buffer sizing, batching) is the
//! scheduler crate's, shared with the CPU breadth-first backend.

use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
use crate::gpu::{copy_region, grid, run, Dispatch, Kernel};
use crate::kernels::{build, Scan, SegmentedBoxes, SegmentedScan};
use simppm_scheduler::bfs::{Backend, LevelKernel};
use simppm_scheduler::level::push;
use std::time::{Duration, Instant};

/// The Vulkan backend of the breadth-first search.
#[derive(Debug)]
pub struct VulkanSearch {
    kernels: Vec<(LevelKernel, Kernel)>,
    scan: Scan,
    segscan: SegmentedScan,
    boxes: SegmentedBoxes,
    profile: Vec<(&'static str, Duration, u32)>,
    // Last: pipelines go before the device (each also holds it alive).
    ctx: Context,
}

impl VulkanSearch {
    /// Builds every pipeline of the search on `ctx`, which it keeps.
    pub fn new(ctx: Context) -> Result<Self> {
        let kernels = LevelKernel::ALL
            .iter()
            .map(|&k| Ok((k, build(&ctx, k.name())?)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            kernels,
            scan: Scan::new(&ctx)?,
            segscan: SegmentedScan::new(&ctx)?,
            boxes: SegmentedBoxes::new(&ctx)?,
            profile: Vec::new(),
            ctx,
        })
    }

    /// The device context.
    pub fn context(&self) -> &Context {
        &self.ctx
    }

    /// Host wall time per operation (kernel or driver name, total, calls)
    /// since the last call, slowest first.
    pub fn take_profile(&mut self) -> Vec<(&'static str, Duration, u32)> {
        let mut p = std::mem::take(&mut self.profile);
        p.sort_by_key(|e| std::cmp::Reverse(e.1));
        p
    }

    fn timed<T>(&mut self, name: &'static str, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        let t = Instant::now();
        let r = f(self);
        let dt = t.elapsed();
        match self.profile.iter_mut().find(|e| e.0 == name) {
            Some(e) => {
                e.1 += dt;
                e.2 += 1;
            }
            None => self.profile.push((name, dt, 1)),
        }
        r
    }

    fn kernel(&self, k: LevelKernel) -> Result<&Kernel> {
        self.kernels
            .iter()
            .find(|(l, _)| *l == k)
            .map(|(_, p)| p)
            .ok_or_else(|| Error::UnknownKernel(k.name().to_string()))
    }
}

impl Backend for VulkanSearch {
    type Buffer = Buffer;
    type Error = Error;

    fn description(&self) -> String {
        let i = self.ctx.info();
        format!("Vulkan on {} ({}, {})", i.name, i.device_type, i.driver)
    }

    fn upload(&mut self, name: &'static str, words: &[u32]) -> Result<Buffer> {
        self.timed("upload", |s| {
            if words.is_empty() {
                return Buffer::from_slice(&s.ctx, name, &[0u32]);
            }
            Buffer::from_slice(&s.ctx, name, words)
        })
    }

    fn alloc(&mut self, name: &'static str, words: usize) -> Result<Buffer> {
        self.timed("alloc", |s| Buffer::new(&s.ctx, name, words.max(1) as u64 * 4))
    }

    fn read(&mut self, buffer: &Buffer, offset: usize, words: usize) -> Result<Vec<u32>> {
        if offset == 0 {
            return self.timed("read", |s| buffer.download(&s.ctx, words));
        }
        let part = self.copy("read-back range", buffer, offset, words)?;
        self.timed("read", |s| part.download(&s.ctx, words))
    }

    fn copy(&mut self, name: &'static str, buffer: &Buffer, offset: usize, words: usize) -> Result<Buffer> {
        let out = self.alloc(name, words)?;
        copy_region(&self.ctx, buffer, offset as u64 * 4, &out, words as u64 * 4)?;
        Ok(out)
    }

    fn scan(&mut self, values: &Buffer, n: u32) -> Result<Buffer> {
        self.timed("scan", |s| {
            let mut b = s.scan.run(&s.ctx, values, n, false)?;
            Ok(b.scanned.swap_remove(0))
        })
    }

    fn segmented_scan(&mut self, values: &Buffer, heads: &Buffer, n: u32) -> Result<Buffer> {
        self.timed("segmented scan", |s| {
            let mut b = s.segscan.run(&s.ctx, values, heads, n, false)?;
            Ok(b.carries.swap_remove(0))
        })
    }

    fn segment_boxes(&mut self, points: &Buffer, heads: &Buffer, n: u32, segments: u32) -> Result<Buffer> {
        self.timed("segment boxes", |s| {
            s.boxes.run(&s.ctx, points, heads, n, 4, segments)
        })
    }

    fn run(&mut self, kernel: LevelKernel, groups: u32, push: &[u32; 8], buffers: &[&Buffer]) -> Result<()> {
        let max = self.ctx.info().max_workgroup_count[0].min(self.ctx.info().max_workgroup_count[1]);
        let g = grid(groups, max);
        let mut words = push.to_vec();
        words[push::GROUPS_X] = g[0];
        self.timed(kernel.name(), |s| {
            let k = s.kernel(kernel)?;
            run(
                &s.ctx,
                &[Dispatch {
                    kernel: k,
                    buffers: buffers.to_vec(),
                    push: words,
                    groups: g,
                }],
            )
        })
    }

    fn default_budget(&self) -> u64 {
        // Half the device-local heap leaves room for the renderer, other
        // processes and the allocator's blocks.
        self.ctx.info().device_local_bytes / 2
    }

    fn max_buffer_bytes(&self) -> u64 {
        u64::from(self.ctx.info().max_storage_buffer_range)
    }
}
