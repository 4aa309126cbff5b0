//! What the schedule needs of a device ([`Backend`]).

use crate::kernels::LevelKernel;

/// What the schedule needs of a device: buffers of u32 words, the three
/// scan-family drivers and the level kernels.
pub trait Backend {
    /// A device buffer of u32 words.
    type Buffer;
    /// The backend's error.
    type Error: std::error::Error + Send + Sync + 'static;

    /// One line naming the backend and its device.
    fn description(&self) -> String;
    /// A buffer holding `words`.
    fn upload(&mut self, name: &'static str, words: &[u32]) -> Result<Self::Buffer, Self::Error>;
    /// A buffer of `words` words (at least one) whose contents the kernels
    /// will write before reading.
    fn alloc(&mut self, name: &'static str, words: usize) -> Result<Self::Buffer, Self::Error>;
    /// Words `offset .. offset + words` of `buffer`.
    fn read(&mut self, buffer: &Self::Buffer, offset: usize, words: usize) -> Result<Vec<u32>, Self::Error>;
    /// A new buffer with words `offset .. offset + words` of `buffer`.
    fn copy(
        &mut self,
        name: &'static str,
        buffer: &Self::Buffer,
        offset: usize,
        words: usize,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Exclusive scan of the first `n` words.
    fn scan(&mut self, values: &Self::Buffer, n: u32) -> Result<Self::Buffer, Self::Error>;
    /// Exclusive segmented scan of the first `n` words (`heads`: 1 where a
    /// segment starts).
    fn segmented_scan(
        &mut self,
        values: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Box (6 floats) of each of `segments` segments of the first `n` points
    /// (4 words each, xyz first; `heads[0]` must be 1).
    fn segment_boxes(
        &mut self,
        points: &Self::Buffer,
        heads: &Self::Buffer,
        n: u32,
        segments: u32,
    ) -> Result<Self::Buffer, Self::Error>;
    /// Runs a level kernel on `groups` workgroups.
    fn run(
        &mut self,
        kernel: LevelKernel,
        groups: u32,
        push: &[u32; 8],
        buffers: &[&Self::Buffer],
    ) -> Result<(), Self::Error>;
    /// The memory the search may use when the caller sets no budget.
    fn default_budget(&self) -> u64;
    /// The largest buffer the device can bind.
    fn max_buffer_bytes(&self) -> u64;
}
