//! `simppm devices`: the Vulkan devices.

use anyhow::{bail, Result};

pub(crate) fn list_devices() -> Result<()> {
    let devices = simppm_vulkan::devices()?;
    if devices.is_empty() {
        bail!("the Vulkan loader found no device with a compute queue");
    }
    for d in &devices {
        say!(
            "{}: {} [{}] driver: {}; subgroup size {}{}; device-local memory {:.1} GiB; \
             max workgroups {:?}; max storage buffer {} MiB{}",
            d.index,
            d.name,
            d.device_type,
            d.driver,
            d.subgroup_size,
            if d.subgroup_arithmetic {
                ""
            } else {
                " (no subgroup arithmetic)"
            },
            d.device_local_bytes as f64 / (1u64 << 30) as f64,
            d.max_workgroup_count,
            d.max_storage_buffer_range >> 20,
            if d.buffer_device_address {
                "; buffer device address"
            } else {
                ""
            }
        );
    }
    Ok(())
}
