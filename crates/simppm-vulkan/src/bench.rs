//! Kernel throughput measurement, shared by `simppm bench-kernels` and the
//! criterion benchmarks: each driver at a size, median wall time of repeated
//! runs (submission and wait included), the bytes the algorithm must read
//! and write, and `vkCmdCopyBuffer` of the same bytes on the same device as
//! the bandwidth ceiling.

use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
use crate::gpu::{copy, Bound, Recording};
use crate::kernels::{self, Compact, Scan, SegmentedBoxes, SegmentedScan};
use simppm_scheduler::twins;
use std::time::Instant;

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelTiming {
    /// Algorithm: `scan`, `segmented_scan`, `segmented_boxes`, `compaction`.
    pub kernel: &'static str,
    /// Elements processed.
    pub elements: u64,
    /// Median seconds per run.
    pub median_s: f64,
    /// Bytes the algorithm must read and write.
    pub bytes: u64,
    /// Median seconds of `vkCmdCopyBuffer` of `bytes / 2` (read + write = `bytes`).
    pub copy_median_s: f64,
    /// Median seconds of the same copy by a compute shader (`copy_groups`,
    /// uvec4 groups as the scan kernels move them): what any kernel's
    /// memory traffic can reach on the device.
    pub shader_copy_median_s: f64,
}

impl KernelTiming {
    /// Gigabytes per second of the kernel.
    pub fn gbps(&self) -> f64 {
        self.bytes as f64 / self.median_s / 1e9
    }

    /// Gigabytes per second of the copy of the same traffic.
    pub fn copy_gbps(&self) -> f64 {
        self.bytes as f64 / self.copy_median_s / 1e9
    }

    /// Gigabytes per second of the shader copy of the same traffic.
    pub fn shader_copy_gbps(&self) -> f64 {
        self.bytes as f64 / self.shader_copy_median_s / 1e9
    }
}

fn median(mut f: impl FnMut() -> Result<()>, reps: usize) -> Result<f64> {
    f()?; // warm-up: pipeline compilation, first touch
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps.max(1) {
        let start = Instant::now();
        f()?;
        t.push(start.elapsed().as_secs_f64());
    }
    t.sort_by(f64::total_cmp);
    Ok(t[t.len() / 2])
}

/// The algorithms measured.
pub const KERNELS: [&str; 4] = ["scan", "segmented_scan", "segmented_boxes", "compaction"];

/// Measures `kernel` on `n` elements, `reps` runs.
pub fn measure(ctx: &Context, kernel: &'static str, n: u32, reps: usize) -> Result<KernelTiming> {
    let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 12).collect();
    let flags: Vec<u32> = (0..n).map(|i| u32::from(i % 97 == 0)).collect();
    let nb = u64::from(n);
    let (median_s, bytes) = match kernel {
        "scan" => {
            let s = Scan::new(ctx)?;
            let input = Buffer::from_slice(ctx, "bench values", &values)?;
            (median(|| s.run(ctx, &input, n, false).map(drop), reps)?, 8 * nb)
        }
        "segmented_scan" => {
            let s = SegmentedScan::new(ctx)?;
            let v = Buffer::from_slice(ctx, "bench values", &values)?;
            let f = Buffer::from_slice(ctx, "bench flags", &flags)?;
            (median(|| s.run(ctx, &v, &f, n, false).map(drop), reps)?, 12 * nb)
        }
        "segmented_boxes" => {
            let s = SegmentedBoxes::new(ctx)?;
            let points: Vec<f32> = (0..n * 4).map(|i| (i % 1013) as f32 * 0.01).collect();
            let p = Buffer::from_slice(ctx, "bench points", &points)?;
            let f = Buffer::from_slice(ctx, "bench flags", &flags)?;
            let segments =
                flags.iter().filter(|&&f| f != 0).count() as u32 + u32::from(flags.first() == Some(&0));
            // xyz (12 bytes) and a flag (4) per point; the boxes out are few.
            (
                median(|| s.run(ctx, &p, &f, n, 4, segments).map(drop), reps)?,
                16 * nb,
            )
        }
        "compaction" => {
            let s = Compact::new(ctx)?;
            let f = Buffer::from_slice(ctx, "bench flags", &flags)?;
            let kept = flags.iter().filter(|&&f| f != 0).count() as u64;
            (median(|| s.run(ctx, &f, n).map(drop), reps)?, 4 * nb + 4 * kept)
        }
        other => return Err(Error::UnknownKernel(other.to_string())),
    };
    let half = (bytes / 2).max(4);
    let src = Buffer::new_dedicated(ctx, "bench copy source", half)?;
    let dst = Buffer::new_dedicated(ctx, "bench copy target", half)?;
    let copy_median_s = median(|| copy(ctx, &src, &dst, half), reps)?;
    let probe = std::sync::Arc::new(kernels::build(ctx, "copy_groups")?);
    let words = u32::try_from(half / 4).map_err(|_| Error::TooLarge(format!("{half} bytes to copy")))?;
    // One binding's worth at a time, like the drivers past one binding.
    let per_binding = ctx.info().max_storage_buffer_range / 4 / kernels::SCAN_TILE * kernels::SCAN_TILE;
    let max = ctx.info().max_workgroup_count[0].min(ctx.info().max_workgroup_count[1]);
    let shader_copy_median_s = median(
        || {
            let mut rec = Recording::new();
            let (src, dst): (Bound<'_>, Bound<'_>) = ((&src).into(), (&dst).into());
            let mut start = 0u32;
            while start < words {
                let len = per_binding.min(words - start);
                let (s, d) = (u64::from(start), u64::from(len));
                rec.dispatch(
                    &probe,
                    vec![src.words(s, d), dst.words(s, d)],
                    vec![len, 0, 0, 0],
                    Some(twins::scan::GROUPS_X),
                    len.div_ceil(kernels::SCAN_TILE).max(1),
                    max,
                );
                start += len;
            }
            rec.submit(ctx)
        },
        reps,
    )?;
    Ok(KernelTiming {
        kernel,
        elements: nb,
        median_s,
        bytes,
        copy_median_s,
        shader_copy_median_s,
    })
}
