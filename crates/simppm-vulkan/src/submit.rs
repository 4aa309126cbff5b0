//! One-time submissions: a command buffer recorded, submitted and waited
//! for (with the context's fence timeout; a timeout marks the device hung).

use crate::context::Context;
use crate::error::{vk_error, Error, Result};
use ash::vk;
use std::sync::atomic::Ordering;

/// Records `record` into a fresh command buffer, submits it and waits.
pub(crate) fn submit(
    ctx: &Context,
    what: &'static str,
    record: impl FnOnce(vk::CommandBuffer),
) -> Result<()> {
    let s = &ctx.shared;
    let _guard = s
        .submit_lock
        .lock()
        .map_err(|_| Error::DeviceLost("a submission that panicked"))?;
    if s.hung.load(Ordering::Acquire) {
        return Err(Error::DeviceLost("a submission after the device hung"));
    }
    let timeout_ns = s.fence_timeout_ns.load(Ordering::Acquire);
    let alloc = vk::CommandBufferAllocateInfo::default()
        .command_pool(s.command_pool)
        .level(vk::CommandBufferLevel::PRIMARY)
        .command_buffer_count(1);
    // SAFETY: the pool belongs to this device; `submit_lock` serialises its use.
    let cmd = unsafe { s.device.allocate_command_buffers(&alloc) }
        .map_err(vk_error("vkAllocateCommandBuffers"))?[0];
    let result = (|| {
        let begin = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the command buffer was just allocated and is not in use.
        unsafe { s.device.begin_command_buffer(cmd, &begin) }.map_err(vk_error("vkBeginCommandBuffer"))?;
        record(cmd);
        // SAFETY: recording began above.
        unsafe { s.device.end_command_buffer(cmd) }.map_err(vk_error("vkEndCommandBuffer"))?;
        // SAFETY: the device is valid.
        let fence = unsafe { s.device.create_fence(&vk::FenceCreateInfo::default(), None) }
            .map_err(vk_error("vkCreateFence"))?;
        let cmds = [cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: the command buffer is recorded; queue and fence belong to this device.
        let submitted = unsafe { s.device.queue_submit(s.queue, &submit, fence) }.map_err(vk_error(what));
        let waited = submitted.and_then(|_| {
            // SAFETY: the fence was submitted with the work above.
            match unsafe { s.device.wait_for_fences(&[fence], true, timeout_ns) } {
                Ok(()) => Ok(()),
                Err(vk::Result::TIMEOUT) => {
                    if let Ok(mut f) = s.hung_fence.lock() {
                        *f = Some(fence);
                    }
                    s.hung.store(true, Ordering::Release);
                    Err(Error::Hung {
                        what,
                        seconds: timeout_ns as f64 * 1e-9,
                    })
                }
                Err(e) => Err(vk_error(what)(e)),
            }
        });
        if s.hung.load(Ordering::Acquire) {
            // The work may still run: its fence and command buffer are leaked.
            return waited;
        }
        // SAFETY: the fence is signalled or was never submitted.
        unsafe { s.device.destroy_fence(fence, None) };
        waited
    })();
    if s.hung.load(Ordering::Acquire) {
        return result;
    }
    // SAFETY: the work has completed (or never started), so the buffer is no longer in use.
    unsafe { s.device.free_command_buffers(s.command_pool, &[cmd]) };
    result
}
