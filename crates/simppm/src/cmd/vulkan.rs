//! `simppm devices` and `simppm bench-kernels`: the Vulkan devices, and the kernel
//! microbenchmarks.

use crate::*;

pub(crate) fn list_devices() -> Result<()> {
    let devices = simppm_vulkan::devices()?;
    if devices.is_empty() {
        bail!("the Vulkan loader found no device with a compute queue");
    }
    for d in &devices {
        println!(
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

pub(crate) fn bench_kernels(args: BenchKernelsArgs) -> Result<()> {
    if let Some(&bad) = args.log2_sizes.iter().find(|&&s| s > 26) {
        bail!("--log2-sizes {bad}: at most 26 (2^26 elements: the box reduction's points are then 1 GiB)");
    }
    let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())?;
    let device = ctx.info().name.clone();
    if !args.json {
        eprintln!("device: {device}");
        println!(
            "| kernel | elements | median | GB/s | copy GB/s | of copy | shader copy GB/s | of shader copy |"
        );
        println!("|---|---|---|---|---|---|---|---|");
    }
    let mut results = Vec::new();
    for kernel in simppm_vulkan::bench::KERNELS {
        for &log2 in &args.log2_sizes {
            let t = match simppm_vulkan::bench::measure(&ctx, kernel, 1 << log2, args.reps) {
                Ok(t) => t,
                Err(simppm_vulkan::Error::TooLarge(why)) => {
                    eprintln!("{kernel} at 2^{log2}: not measured: {why}");
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            if args.profile {
                match simppm_vulkan::bench::profile(&ctx, kernel, 1 << log2)? {
                    Some(per) => {
                        eprintln!("{kernel} at 2^{log2}, GPU time per kernel in one run:");
                        for (name, time, calls) in per {
                            eprintln!(
                                "  {name:20} {:9.3} ms {calls:4} dispatches",
                                time.as_secs_f64() * 1e3
                            );
                        }
                    }
                    None => eprintln!("{kernel} at 2^{log2}: the device has no compute timestamps"),
                }
            }
            if args.json {
                results.push(serde_json::json!({
                    "kernel": t.kernel,
                    "elements": t.elements,
                    "median_s": t.median_s,
                    "gbps": t.gbps(),
                    "copy_gbps": t.copy_gbps(),
                    "shader_copy_gbps": t.shader_copy_gbps(),
                }));
            } else {
                println!(
                    "| {} | 2^{log2} | {:.3} ms | {:.2} | {:.2} | {:.0}% | {:.2} | {:.0}% |",
                    t.kernel,
                    t.median_s * 1e3,
                    t.gbps(),
                    t.copy_gbps(),
                    100.0 * t.gbps() / t.copy_gbps(),
                    t.shader_copy_gbps(),
                    100.0 * t.gbps() / t.shader_copy_gbps()
                );
            }
        }
    }
    if args.json {
        println!("{}", serde_json::json!({ "device": device, "results": results }));
    }
    Ok(())
}
