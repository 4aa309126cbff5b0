//! Named storage buffers through gpu-allocator. Upload and download map the
//! memory directly where it is host-visible (lavapipe) and go through a
//! staging buffer and a copy where it is not (device-local memory of real GPUs).

use crate::context::{Context, Shared};
use crate::error::{vk_error, Error, Result};
use crate::submit::submit;
use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::Arc;

/// A storage buffer.
pub struct Buffer {
    shared: Arc<Shared>,
    pub(crate) buffer: vk::Buffer,
    allocation: Option<Allocation>,
    size: u64,
    name: String,
}

impl std::fmt::Debug for Buffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Buffer")
            .field("name", &self.name)
            .field("size", &self.size)
            .finish_non_exhaustive()
    }
}

fn allocation_error(name: &str, e: gpu_allocator::AllocationError) -> Error {
    match e {
        gpu_allocator::AllocationError::OutOfMemory => Error::OutOfDeviceMemory(name.to_string()),
        e => Error::Allocation {
            name: name.to_string(),
            message: e.to_string(),
        },
    }
}

impl Buffer {
    /// A device buffer of `size` bytes named `name`, rounded up to whole
    /// 16-byte groups (at least one): element kernels read and write u32
    /// arrays as uvec4 groups, the last one partly padding.
    pub fn new(ctx: &Context, name: &str, size: u64) -> Result<Self> {
        Self::with_location(ctx, name, size, MemoryLocation::GpuOnly, false)
    }

    /// As [`Buffer::new`] in a device memory allocation of its own (the
    /// bandwidth baseline of `simppm bench-kernels`: on lavapipe a copy
    /// between such buffers runs about twice as fast as between buffers in
    /// one shared block, so the baseline is the faster of the two).
    pub fn new_dedicated(ctx: &Context, name: &str, size: u64) -> Result<Self> {
        Self::with_location(ctx, name, size, MemoryLocation::GpuOnly, true)
    }

    fn with_location(
        ctx: &Context,
        name: &str,
        size: u64,
        location: MemoryLocation,
        dedicated: bool,
    ) -> Result<Self> {
        let shared = ctx.shared.clone();
        let size = size.max(16).next_multiple_of(16);
        let mut usage = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::TRANSFER_SRC
            | vk::BufferUsageFlags::TRANSFER_DST;
        if shared.info.buffer_device_address {
            usage |= vk::BufferUsageFlags::SHADER_DEVICE_ADDRESS;
        }
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: the device is valid and the create info lives for the call.
        let buffer = unsafe { shared.device.create_buffer(&info, None) }.map_err(|e| match e {
            vk::Result::ERROR_OUT_OF_DEVICE_MEMORY => Error::OutOfDeviceMemory(name.to_string()),
            e => vk_error("vkCreateBuffer")(e),
        })?;
        // SAFETY: the buffer was just created from this device.
        let requirements = unsafe { shared.device.get_buffer_memory_requirements(buffer) };
        let allocation = shared
            .allocator
            .lock()
            .map_err(|_| Error::Allocation {
                name: name.to_string(),
                message: "allocator lock poisoned".into(),
            })?
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear: true,
                allocation_scheme: if dedicated {
                    AllocationScheme::DedicatedBuffer(buffer)
                } else {
                    AllocationScheme::GpuAllocatorManaged
                },
            });
        let allocation = match allocation {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer is unused and destroyed once.
                unsafe { shared.device.destroy_buffer(buffer, None) };
                return Err(allocation_error(name, e));
            }
        };
        // SAFETY: the memory range comes from an allocation sized by the buffer's requirements.
        let memory = unsafe { allocation.memory() };
        // SAFETY: buffer and memory belong to this device; the offset satisfies the alignment.
        let bound = unsafe {
            shared
                .device
                .bind_buffer_memory(buffer, memory, allocation.offset())
        };
        let mut me = Self {
            shared,
            buffer,
            allocation: Some(allocation),
            size,
            name: name.to_string(),
        };
        bound.map_err(vk_error("vkBindBufferMemory"))?;
        me.set_debug_name();
        Ok(me)
    }

    fn set_debug_name(&mut self) {
        let Some(_) = &self.shared.debug else { return };
        let utils = ash::ext::debug_utils::Device::new(&self.shared.instance, &self.shared.device);
        let Ok(name) = std::ffi::CString::new(self.name.clone()) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(self.buffer)
            .object_name(&name);
        // SAFETY: the buffer belongs to this device; the name lives for the call.
        let _ = unsafe { utils.set_debug_utils_object_name(&info) };
    }

    /// Size in bytes.
    pub fn size(&self) -> u64 {
        self.size
    }

    /// The buffer's device address, for shaders that reach it by pointer
    /// (`None` when the device has no `bufferDeviceAddress`).
    pub fn device_address(&self) -> Option<u64> {
        if !self.shared.info.buffer_device_address {
            return None;
        }
        let info = vk::BufferDeviceAddressInfo::default().buffer(self.buffer);
        // SAFETY: the buffer belongs to this device, was created with SHADER_DEVICE_ADDRESS usage and is bound to memory.
        Some(unsafe { self.shared.device.get_buffer_device_address(&info) })
    }

    /// The buffer's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// A buffer holding `data`.
    pub fn from_slice<T: bytemuck::Pod>(ctx: &Context, name: &str, data: &[T]) -> Result<Self> {
        let mut b = Self::new(ctx, name, std::mem::size_of_val(data) as u64)?;
        b.upload(ctx, data)?;
        Ok(b)
    }

    /// Writes `data` at the start of the buffer.
    pub fn upload<T: bytemuck::Pod>(&mut self, ctx: &Context, data: &[T]) -> Result<()> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if bytes.len() as u64 > self.size {
            return Err(Error::TooLarge(format!(
                "{} bytes do not fit buffer {} of {} bytes",
                bytes.len(),
                self.name,
                self.size
            )));
        }
        if let Some(mapped) = self.allocation.as_mut().and_then(Allocation::mapped_slice_mut) {
            mapped[..bytes.len()].copy_from_slice(bytes);
            return Ok(());
        }
        let mut staging = Self::with_location(
            ctx,
            "staging upload",
            bytes.len() as u64,
            MemoryLocation::CpuToGpu,
            false,
        )?;
        if let Some(mapped) = staging.allocation.as_mut().and_then(Allocation::mapped_slice_mut) {
            mapped[..bytes.len()].copy_from_slice(bytes);
        }
        copy(ctx, &staging, self, bytes.len() as u64)
    }

    /// Reads the first `count` elements.
    pub fn download<T: bytemuck::Pod>(&self, ctx: &Context, count: usize) -> Result<Vec<T>> {
        let bytes = (count * std::mem::size_of::<T>()) as u64;
        if bytes > self.size {
            return Err(Error::TooLarge(format!(
                "reading {bytes} bytes from buffer {} of {} bytes",
                self.name, self.size
            )));
        }
        let read = |slice: &[u8]| {
            let mut v = vec![T::zeroed(); count];
            bytemuck::cast_slice_mut::<T, u8>(&mut v).copy_from_slice(&slice[..bytes as usize]);
            v
        };
        if let Some(mapped) = self.allocation.as_ref().and_then(Allocation::mapped_slice) {
            return Ok(read(mapped));
        }
        let staging = Self::with_location(ctx, "staging download", bytes, MemoryLocation::GpuToCpu, false)?;
        copy(ctx, self, &staging, bytes)?;
        let mapped = staging
            .allocation
            .as_ref()
            .and_then(Allocation::mapped_slice)
            .ok_or_else(|| Error::Allocation {
                name: "staging download".into(),
                message: "host-visible memory is not mapped".into(),
            })?;
        Ok(read(mapped))
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        if self.shared.hung.load(std::sync::atomic::Ordering::Acquire) {
            // Work that outlived its fence may still use it: leaked.
            std::mem::forget(self.allocation.take());
            return;
        }
        if let Some(a) = self.allocation.take() {
            if let Ok(mut alloc) = self.shared.allocator.lock() {
                let _ = alloc.free(a);
            }
        }
        // SAFETY: the buffer belongs to this device and no pending work uses it (submissions wait).
        unsafe { self.shared.device.destroy_buffer(self.buffer, None) };
    }
}

/// Copies `bytes` from `src` to `dst` (`vkCmdCopyBuffer`) and waits.
pub fn copy(ctx: &Context, src: &Buffer, dst: &Buffer, bytes: u64) -> Result<()> {
    submit(ctx, "buffer copy", |cmd| {
        let region = [vk::BufferCopy::default().size(bytes)];
        // SAFETY: both buffers belong to this device and hold at least `bytes`.
        unsafe {
            ctx.shared
                .device
                .cmd_copy_buffer(cmd, src.buffer, dst.buffer, &region)
        };
    })
}

/// Copies `bytes` from `src` at byte `src_offset` to the start of `dst` and
/// waits.
pub fn copy_region(ctx: &Context, src: &Buffer, src_offset: u64, dst: &Buffer, bytes: u64) -> Result<()> {
    if src_offset + bytes > src.size() || bytes > dst.size() {
        return Err(Error::TooLarge(format!(
            "copying {bytes} bytes at {src_offset} from {} ({} bytes) to {} ({} bytes)",
            src.name(),
            src.size(),
            dst.name(),
            dst.size()
        )));
    }
    if bytes == 0 {
        return Ok(());
    }
    submit(ctx, "buffer copy", |cmd| {
        let region = [vk::BufferCopy::default().src_offset(src_offset).size(bytes)];
        // SAFETY: both buffers belong to this device and the region was checked against their sizes.
        unsafe {
            ctx.shared
                .device
                .cmd_copy_buffer(cmd, src.buffer, dst.buffer, &region)
        };
    })
}
