//! CPU twins of the GLSL kernels (`glsl/`): same buffers in the same order,
//! looping over workgroups as the GPU does, so every buffer, intermediate
//! ones included, can be compared with the GPU's bit for bit.
//!
//! A twin has the signature [`Twin`]: the workgroup size, the number of
//! workgroups, the push-constant words and the buffers as u32 words, in
//! binding order.

/// The signature of every CPU twin.
pub type Twin = fn(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]);

/// How a kernel is launched on `n` elements: its buffers' lengths in words
/// (binding order), its push constants (the `groups_x` word, if any, is
/// filled in by whoever lays out the grid) and its workgroup count.
#[derive(Clone, Debug)]
pub struct Launch {
    /// Buffer lengths in u32 words, in binding order.
    pub buffer_words: Vec<usize>,
    /// Push-constant words.
    pub push: Vec<u32>,
    /// Workgroups.
    pub groups: u32,
    /// Makes arbitrary buffer contents valid input (e.g. offsets that must
    /// be the scan of flags), given the kernel's tile; tests that fill
    /// buffers at random call it.
    pub prepare: fn(&mut [Vec<u32>], u32),
}

/// A [`Launch::prepare`] for kernels that accept any contents.
pub fn any_input(_: &mut [Vec<u32>], _tile: u32) {}

pub mod bfs;
pub mod compact;
pub mod scan;
pub mod segbox;
pub mod segscan;

pub use compact::{
    compact_downsweep, compact_downsweep_far, compact_downsweep_launch, compact_scatter,
    compact_scatter_launch, compact_sequential,
};
pub use scan::{
    copy_groups, copy_groups_launch, scan_carry, scan_carry_launch, scan_device, scan_downsweep,
    scan_downsweep_launch, scan_levels, scan_reduce, scan_reduce_launch, scan_sequential,
};
pub use segbox::{
    box_combine, box_union, segbox_carry, segbox_carry_far, segbox_carry_launch, segbox_device,
    segbox_downsweep, segbox_downsweep_far, segbox_downsweep_launch, segbox_reduce, segbox_reduce_launch,
    segbox_sequential, Box6, BOX_WORDS, EMPTY_BOX,
};
pub use segscan::{
    segmented_combine, segscan_device, segscan_device_from, segscan_fixup, segscan_fixup_launch,
    segscan_local, segscan_local_launch, segscan_sequential,
};
