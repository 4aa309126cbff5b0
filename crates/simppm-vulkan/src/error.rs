//! The Vulkan backend's error type.

use ash::vk;

/// Everything the Vulkan backend can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The Vulkan loader (libvulkan.so.1) could not be loaded.
    #[error("no Vulkan loader: {0} (install a Vulkan loader and driver, e.g. Debian's libvulkan1 and mesa-vulkan-drivers)")]
    NoLoader(String),
    /// No physical device supports compute, or `SIMPPM_VK_DEVICE` matched none.
    #[error("no Vulkan device: {0}")]
    NoDevice(String),
    /// The device was lost (driver crash, reset, timeout).
    #[error("Vulkan device lost during {0}")]
    DeviceLost(&'static str),
    /// A submission did not finish within the fence timeout
    /// (`SIMPPM_VK_TIMEOUT_S`): the device hung, or the work is far beyond
    /// what it can do in that time. The context is unusable afterwards.
    #[error("Vulkan device did not finish {what} within {seconds} s: hung or far too slow (SIMPPM_VK_TIMEOUT_S sets the limit)")]
    Hung {
        /// The submission.
        what: &'static str,
        /// The timeout, in seconds.
        seconds: f64,
    },
    /// Device memory ran out.
    #[error("out of device memory allocating {0}")]
    OutOfDeviceMemory(String),
    /// A kernel asked for a size the device cannot hold.
    #[error("{0}")]
    TooLarge(String),
    /// A dispatch whose arguments do not match its kernel's table row: a
    /// number of buffers, push-constant words or binding ranges other than
    /// the kernel takes.
    #[error("dispatch of {kernel}: {got} {what}, the kernel takes {expected}")]
    Arguments {
        /// The kernel.
        kernel: &'static str,
        /// What was miscounted ("buffers", "push-constant words", "binding ranges").
        what: &'static str,
        /// How many the kernel takes.
        expected: usize,
        /// How many the dispatch gave.
        got: usize,
    },
    /// A driver was given arguments it cannot take (a chunk that is not a
    /// whole number of tiles, a point stride the box kernels cannot read).
    #[error("{0}")]
    InvalidArgument(String),
    /// Any other Vulkan failure, with the call that failed.
    #[error("Vulkan call {call} failed: {result}")]
    Vk {
        /// The call.
        call: &'static str,
        /// Its result code.
        result: vk::Result,
    },
    /// The memory allocator failed.
    #[error("allocating {name}: {message}")]
    Allocation {
        /// The buffer.
        name: String,
        /// What gpu-allocator said.
        message: String,
    },
    /// A kernel name that is not in the table.
    #[error("no kernel named {0} in the kernel table")]
    UnknownKernel(String),
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Maps a Vulkan result code of `call` to an [`Error`].
pub(crate) fn vk_error(call: &'static str) -> impl Fn(vk::Result) -> Error {
    move |result| match result {
        vk::Result::ERROR_DEVICE_LOST => Error::DeviceLost(call),
        vk::Result::ERROR_OUT_OF_DEVICE_MEMORY => Error::OutOfDeviceMemory(call.to_string()),
        result => Error::Vk { call, result },
    }
}
