//! The schedule's CPU backend: the level kernels as their CPU twins.

use crate::backend::Backend;
use crate::kernels::LevelKernel;
use std::cell::RefCell;
use std::convert::Infallible as Never;

/// The breadth-first schedule on the CPU, over plain vectors: each `bfs_*`
/// kernel runs as its CPU twin (the same per-invocation code, invocations
/// in sequence); the scans and segment boxes run as the sequential loops
/// that the device algorithms' twins are tested against (`twins`). The
/// reference for the Vulkan backend, buffer by buffer.
#[derive(Debug, Default)]
pub struct CpuBackend {
    /// Default memory budget (bytes); `u64::MAX` when unset.
    pub budget: Option<u64>,
    /// The largest buffer a kernel may bind (bytes); `u64::MAX` when unset.
    /// Set, it makes the schedule work as on a device with that limit
    /// (photon and query groups, batches), and every kernel run asserts
    /// that no bound buffer exceeds it: what a Vulkan device would
    /// silently cut short.
    pub max_binding_bytes: Option<u64>,
}

impl Backend for CpuBackend {
    type Buffer = RefCell<Vec<u32>>;
    type Error = Never;

    fn description(&self) -> String {
        "CPU breadth-first (kernel twins)".to_string()
    }

    fn upload(&mut self, _name: &'static str, words: &[u32]) -> Result<Self::Buffer, Never> {
        Ok(RefCell::new(words.to_vec()))
    }

    fn alloc(&mut self, _name: &'static str, words: usize) -> Result<Self::Buffer, Never> {
        Ok(RefCell::new(vec![0; words.max(1)]))
    }

    fn read(&mut self, buffer: &Self::Buffer, offset: usize, words: usize) -> Result<Vec<u32>, Never> {
        Ok(buffer.borrow()[offset..offset + words].to_vec())
    }

    fn copy(
        &mut self,
        _name: &'static str,
        buffer: &Self::Buffer,
        offset: usize,
        words: usize,
    ) -> Result<Self::Buffer, Never> {
        let mut v = buffer.borrow()[offset..offset + words].to_vec();
        if v.is_empty() {
            v.push(0);
        }
        Ok(RefCell::new(v))
    }

    fn scan(&mut self, values: &Self::Buffer, n: u32) -> Result<Self::Buffer, Never> {
        let v = values.borrow();
        Ok(RefCell::new(pad(simppm_search::twins::scan_sequential(
            &v[..n as usize],
            false,
        ))))
    }

    fn segmented_scan(
        &mut self,
        values: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
    ) -> Result<Self::Buffer, Never> {
        let (v, h) = (values.borrow(), heads.borrow());
        let n = n as usize;
        Ok(RefCell::new(pad(simppm_search::twins::segscan_sequential(
            &v[..n],
            &h[..n],
            false,
        ))))
    }

    fn segment_boxes(
        &mut self,
        points: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
        segments: u32,
    ) -> Result<Self::Buffer, Never> {
        let (p, h) = (points.borrow(), heads.borrow());
        let boxes = simppm_search::twins::segbox_sequential(&p, &h, n as usize, 4);
        let mut words: Vec<u32> = boxes.iter().flatten().map(|v| v.to_bits()).collect();
        words.resize(6 * segments.max(1) as usize, 0);
        Ok(RefCell::new(words))
    }

    fn run(
        &mut self,
        kernel: LevelKernel,
        groups: u32,
        push: &[u32; 8],
        buffers: &[&Self::Buffer],
    ) -> Result<(), Never> {
        if let Some(max) = self.max_binding_bytes {
            for (i, b) in buffers.iter().enumerate() {
                let bytes = 4 * b.borrow().len() as u64;
                assert!(
                    bytes <= max.max(256),
                    "{}: binding {i} holds {bytes} bytes, more than the {max} a binding may",
                    kernel.name()
                );
            }
        }
        // Move the vectors out for the twin and back: no copies. A buffer
        // bound twice would be seen empty the second time: never done.
        let mut taken: Vec<Vec<u32>> = buffers
            .iter()
            .map(|b| std::mem::take(&mut *b.borrow_mut()))
            .collect();
        (kernel.twin())(kernel.workgroup(), groups, push, &mut taken);
        for (b, v) in buffers.iter().zip(taken) {
            *b.borrow_mut() = v;
        }
        Ok(())
    }

    fn default_budget(&self) -> u64 {
        self.budget.unwrap_or(u64::MAX)
    }

    fn max_buffer_bytes(&self) -> u64 {
        self.max_binding_bytes.unwrap_or(u64::MAX)
    }
}

fn pad(mut v: Vec<u32>) -> Vec<u32> {
    if v.is_empty() {
        v.push(0);
    }
    v
}
