//! `simppm bench-kernels`: the Vulkan kernel microbenchmarks.

use anyhow::{bail, Result};
use clap::Args;

#[derive(Args, Debug)]
pub(crate) struct BenchKernelsArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Element counts as powers of two.
    #[arg(long, value_delimiter = ',', default_values_t = [16u32, 20, 24])]
    log2_sizes: Vec<u32>,
    /// Timed runs per measurement (the median is reported).
    #[arg(long, default_value_t = 7)]
    reps: usize,
    /// Also print, per algorithm and size, each kernel's GPU time in one run (timestamps).
    #[arg(long)]
    profile: bool,
}

pub(crate) fn bench_kernels(args: BenchKernelsArgs) -> Result<()> {
    if let Some(&bad) = args.log2_sizes.iter().find(|&&s| s > 26) {
        bail!("--log2-sizes {bad}: at most 26 (2^26 elements: the box reduction's points are then 1 GiB)");
    }
    let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())?;
    let device = ctx.info().name.clone();
    if !args.json {
        eprintln!("device: {device}");
        say!(
            "| kernel | elements | median | GB/s | copy GB/s | of copy | shader copy GB/s | of shader copy |"
        );
        say!("|---|---|---|---|---|---|---|---|");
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
                say!(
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
        say!("{}", serde_json::json!({ "device": device, "results": results }));
    }
    Ok(())
}
