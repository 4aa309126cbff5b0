//! The breadth-first simultaneous search on Vulkan: the
//! [`simppm_scheduler::Backend`] whose level kernels are the
//! `glsl/bfs_*.comp` pipelines and whose scans are this crate's drivers.
//! The schedule itself (the node queue, buffer sizing, batching) is the
//! scheduler crate's, shared with the CPU breadth-first backend.
//!
//! Dispatches are recorded, not run: everything the schedule asks for
//! between two read-backs (the counters of one level, in practice: the end
//! of one level and the first phase of the next) goes to the device as one
//! command buffer with one wait. Buffers are shared with the recording, so
//! the schedule may drop them before the work that uses them has run.

use crate::buffer::copy_region;
use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
use crate::gpu::{Kernel, Recording};
use crate::kernels::{build, Points, Scan, SegmentedBoxes, SegmentedScan};
use simppm_scheduler::{Backend, LevelKernel};
use simppm_search::twins::bfs::push;
use std::rc::Rc;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The Vulkan backend of the breadth-first search.
#[derive(Debug)]
pub struct VulkanSearch {
    kernels: Vec<(LevelKernel, Arc<Kernel>)>,
    scan: Scan,
    segscan: SegmentedScan,
    boxes: SegmentedBoxes,
    pending: Recording<'static>,
    profiling: bool,
    profile: Vec<(&'static str, Duration, u32)>,
    submissions: u32,
    max_binding: Option<u64>,
    // Last: pipelines go before the device (each also holds it alive).
    ctx: Context,
}

impl VulkanSearch {
    /// Builds every pipeline of the search on `ctx`, which it keeps.
    pub fn new(ctx: Context) -> Result<Self> {
        let kernels = LevelKernel::ALL
            .iter()
            .map(|&k| Ok((k, Arc::new(build(&ctx, k.name())?))))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            kernels,
            scan: Scan::new(&ctx)?,
            segscan: SegmentedScan::new(&ctx)?,
            boxes: SegmentedBoxes::new(&ctx)?,
            pending: Recording::new(),
            profiling: false,
            profile: Vec::new(),
            submissions: 0,
            max_binding: None,
            ctx,
        })
    }

    /// The device context.
    pub fn context(&self) -> &Context {
        &self.ctx
    }

    /// Times every dispatch with GPU timestamps from now on (for
    /// [`VulkanSearch::take_profile`]).
    pub fn set_profiling(&mut self, on: bool) {
        self.profiling = on;
    }

    /// Time per kernel (GPU timestamps, when profiling) and per host
    /// operation (wall time: waiting for submissions, uploads, read-backs),
    /// with call counts, since the last call, slowest first.
    pub fn take_profile(&mut self) -> Vec<(&'static str, Duration, u32)> {
        let mut p = std::mem::take(&mut self.profile);
        p.sort_by_key(|e| std::cmp::Reverse(e.1));
        p
    }

    /// Schedules as if the device could bind at most `bytes` per buffer
    /// (never more than it can): photon and query groups and frontier
    /// batches then appear at small sizes, for tests. `None` restores the
    /// device's limit.
    pub fn set_max_binding_bytes(&mut self, bytes: Option<u64>) {
        self.max_binding = bytes;
    }

    /// Command buffers submitted so far.
    pub fn submissions(&self) -> u32 {
        self.submissions
    }

    fn note(&mut self, name: &'static str, dt: Duration) {
        match self.profile.iter_mut().find(|e| e.0 == name) {
            Some(e) => {
                e.1 += dt;
                e.2 += 1;
            }
            None => self.profile.push((name, dt, 1)),
        }
    }

    /// Submits what is recorded and waits.
    fn flush(&mut self) -> Result<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        self.submissions += 1;
        let t = Instant::now();
        if self.profiling {
            let names = self.pending.names();
            let times = self.pending.submit_timed(&self.ctx)?;
            for (name, dt) in names.into_iter().zip(times.unwrap_or_default()) {
                self.note(name, dt);
            }
        } else {
            self.pending.submit(&self.ctx)?;
        }
        self.note("(submit and wait)", t.elapsed());
        Ok(())
    }

    fn kernel(&self, k: LevelKernel) -> Result<Arc<Kernel>> {
        self.kernels
            .iter()
            .find(|(l, _)| *l == k)
            .map(|(_, p)| p.clone())
            .ok_or_else(|| Error::UnknownKernel(k.name().to_string()))
    }

    fn max_groups(&self) -> u32 {
        self.ctx.info().max_workgroup_count[0].min(self.ctx.info().max_workgroup_count[1])
    }
}

impl Backend for VulkanSearch {
    type Buffer = Rc<Buffer>;
    type Error = Error;

    fn description(&self) -> String {
        let i = self.ctx.info();
        format!("Vulkan on {} ({}, {})", i.name, i.device_type, i.driver)
    }

    fn upload(&mut self, name: &'static str, words: &[u32]) -> Result<Rc<Buffer>> {
        let t = Instant::now();
        let b = if words.is_empty() {
            Buffer::from_slice(&self.ctx, name, &[0u32])
        } else {
            Buffer::from_slice(&self.ctx, name, words)
        };
        self.note("(upload)", t.elapsed());
        b.map(Rc::new)
    }

    fn alloc(&mut self, name: &'static str, words: usize) -> Result<Rc<Buffer>> {
        Buffer::new(&self.ctx, name, words.max(1) as u64 * 4).map(Rc::new)
    }

    fn read(&mut self, buffer: &Rc<Buffer>, offset: usize, words: usize) -> Result<Vec<u32>> {
        self.flush()?;
        let t = Instant::now();
        let out = if offset == 0 {
            buffer.download(&self.ctx, words)
        } else {
            let part = self.copy("read-back range", buffer, offset, words)?;
            part.download(&self.ctx, words)
        };
        self.note("(read back)", t.elapsed());
        out
    }

    fn copy(
        &mut self,
        name: &'static str,
        buffer: &Rc<Buffer>,
        offset: usize,
        words: usize,
    ) -> Result<Rc<Buffer>> {
        self.flush()?;
        let out = self.alloc(name, words)?;
        copy_region(&self.ctx, buffer, offset as u64 * 4, &out, words as u64 * 4)?;
        Ok(out)
    }

    fn scan(&mut self, values: &Rc<Buffer>, n: u32) -> Result<Rc<Buffer>> {
        let mut b = self
            .scan
            .record(&self.ctx, &mut self.pending, values.clone().into(), n, false)?;
        Ok(b.scanned.swap_remove(0))
    }

    fn segmented_scan(&mut self, values: &Rc<Buffer>, heads: &Rc<Buffer>, n: u32) -> Result<Rc<Buffer>> {
        let mut b = self.segscan.record(
            &self.ctx,
            &mut self.pending,
            values.clone().into(),
            heads.clone().into(),
            n,
            false,
        )?;
        Ok(b.carries.swap_remove(0))
    }

    fn segment_boxes(
        &mut self,
        points: &Rc<Buffer>,
        heads: &Rc<Buffer>,
        n: u32,
        segments: u32,
    ) -> Result<Rc<Buffer>> {
        let points = Points {
            buffer: points.clone().into(),
            n,
            stride: 4,
        };
        self.boxes.record(
            &self.ctx,
            &mut self.pending,
            points,
            heads.clone().into(),
            segments,
        )
    }

    fn run(
        &mut self,
        kernel: LevelKernel,
        groups: u32,
        push: &[u32; 8],
        buffers: &[&Rc<Buffer>],
    ) -> Result<()> {
        let k = self.kernel(kernel)?;
        if buffers.len() != k.info.bindings as usize {
            return Err(Error::TooLarge(format!(
                "{} binds {} buffers, given {}",
                k.info.name,
                k.info.bindings,
                buffers.len()
            )));
        }
        let max = self.max_groups();
        self.pending.dispatch(
            &k,
            buffers.iter().map(|b| (*b).clone().into()).collect(),
            push.to_vec(),
            Some(push::GROUPS_X),
            groups,
            max,
        );
        Ok(())
    }

    fn default_budget(&self) -> u64 {
        // Half the device-local heap leaves room for the renderer, other
        // processes and the allocator's blocks.
        self.ctx.info().device_local_bytes / 2
    }

    fn max_buffer_bytes(&self) -> u64 {
        let device = u64::from(self.ctx.info().max_storage_buffer_range);
        self.max_binding.map_or(device, |b| b.min(device))
    }
}
