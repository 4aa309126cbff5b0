//! Vulkan compute backend of simppm: a headless device (a real GPU when
//! present, else lavapipe; `SIMPPM_VK_DEVICE` overrides), named buffers,
//! compute pipelines built from the SPIR-V that the build script compiles
//! from `glsl/`, the kernel table with each kernel's CPU twin, and the
//! drivers that chain kernels (the device-wide scan).
//!
//! `unsafe` lives only here: one FFI call per block, each with a `SAFETY`
//! line; handles are RAII and torn down in an explicit order.

mod buffer;
mod context;
mod error;
mod gpu;
pub mod kernels;
mod search;
mod submit;

pub use buffer::Buffer;
pub use context::{devices, Context, ContextOptions, DeviceInfo};
pub use error::{Error, Result};
pub mod bench;
pub use buffer::{copy, copy_region};
pub use gpu::{grid, run, run_timed, Bound, Dispatch, Kernel, Recording};
pub use search::VulkanSearch;

/// Whether `SIMPPM_REQUIRE_VULKAN=1` asks that a missing Vulkan device be a
/// failure rather than a fallback (CI sets it).
pub fn vulkan_required() -> bool {
    std::env::var("SIMPPM_REQUIRE_VULKAN").is_ok_and(|v| v == "1")
}
