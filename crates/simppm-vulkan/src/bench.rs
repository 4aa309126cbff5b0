//! Kernel throughput measurement for `simppm bench-kernels` (the criterion
//! benchmarks in `benches/kernels.rs` time the drivers directly): each
//! driver at a size, median wall time of repeated runs (submission and wait
//! included), the bytes the algorithm must read
//! and write, and `vkCmdCopyBuffer` of the same bytes on the same device as
//! the bandwidth ceiling.

use crate::buffer::copy;
use crate::buffer::Buffer;
use crate::context::Context;
use crate::error::{Error, Result};
use crate::gpu::{Bound, Recording};
use crate::kernels::{self, Compact, Scan, SegmentedBoxes, SegmentedScan};
use simppm_search::twins;
use std::time::{Duration, Instant};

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

/// The inputs of one measured algorithm on `n` elements and the bytes it
/// must read and write.
struct Case {
    kernel: &'static str,
    n: u32,
    values: Buffer,
    flags: Buffer,
    points: Option<Buffer>,
    segments: u32,
    bytes: u64,
}

impl Case {
    fn new(ctx: &Context, kernel: &'static str, n: u32) -> Result<Self> {
        if !KERNELS.contains(&kernel) {
            return Err(Error::UnknownKernel(kernel.to_string()));
        }
        let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 12).collect();
        let flags: Vec<u32> = (0..n).map(|i| u32::from(i % 97 == 0)).collect();
        let kept = flags.iter().filter(|&&f| f != 0).count() as u64;
        let nb = u64::from(n);
        let points = if kernel == "segmented_boxes" {
            let p: Vec<f32> = (0..n * 4).map(|i| (i % 1013) as f32 * 0.01).collect();
            Some(Buffer::from_slice(ctx, "bench points", &p)?)
        } else {
            None
        };
        let bytes = match kernel {
            "scan" => 8 * nb,
            "segmented_scan" => 12 * nb,
            // xyz (12 bytes) and a flag (4) per point; the boxes out are few.
            "segmented_boxes" => 16 * nb,
            _ => 4 * nb + 4 * kept,
        };
        Ok(Self {
            kernel,
            n,
            values: Buffer::from_slice(ctx, "bench values", &values)?,
            flags: Buffer::from_slice(ctx, "bench flags", &flags)?,
            points,
            segments: kept as u32 + u32::from(flags.first() == Some(&0)),
            bytes,
        })
    }
}

/// The drivers, built once.
struct Drivers {
    scan: Scan,
    segmented: SegmentedScan,
    boxes: SegmentedBoxes,
    compact: Compact,
}

impl Drivers {
    fn new(ctx: &Context) -> Result<Self> {
        Ok(Self {
            scan: Scan::new(ctx)?,
            segmented: SegmentedScan::new(ctx)?,
            boxes: SegmentedBoxes::new(ctx)?,
            compact: Compact::new(ctx)?,
        })
    }

    /// Records one run of the case's algorithm.
    fn record<'a>(&self, ctx: &Context, rec: &mut Recording<'a>, c: &'a Case) -> Result<()> {
        let (v, f, n) = ((&c.values).into(), (&c.flags).into(), c.n);
        match (c.kernel, &c.points) {
            ("scan", _) => self.scan.record(ctx, rec, v, n, false).map(drop),
            ("segmented_scan", _) => self.segmented.record(ctx, rec, v, f, n, false).map(drop),
            ("segmented_boxes", Some(p)) => self
                .boxes
                .record(
                    ctx,
                    rec,
                    kernels::Points {
                        buffer: p.into(),
                        n,
                        stride: 4,
                    },
                    f,
                    c.segments,
                )
                .map(drop),
            _ => self.compact.record(ctx, rec, f, n).map(drop),
        }
    }
}

/// One kernel's share of a profiled run: name, total GPU time, dispatches.
pub type KernelShare = (&'static str, Duration, u32);

/// GPU time per kernel of one run of `kernel` on `n` elements (from
/// timestamps, after a warm-up run; `None` when the device has none), the
/// slowest first.
pub fn profile(ctx: &Context, kernel: &'static str, n: u32) -> Result<Option<Vec<KernelShare>>> {
    let drivers = Drivers::new(ctx)?;
    let case = Case::new(ctx, kernel, n)?;
    let mut rec = Recording::new();
    drivers.record(ctx, &mut rec, &case)?;
    rec.submit(ctx)?;
    drivers.record(ctx, &mut rec, &case)?;
    let names = rec.names();
    let Some(times) = rec.submit_timed(ctx)? else {
        return Ok(None);
    };
    let mut per: Vec<KernelShare> = Vec::new();
    for (name, t) in names.into_iter().zip(times) {
        match per.iter_mut().find(|e| e.0 == name) {
            Some(e) => {
                e.1 += t;
                e.2 += 1;
            }
            None => per.push((name, t, 1)),
        }
    }
    per.sort_by_key(|e| std::cmp::Reverse(e.1));
    Ok(Some(per))
}

/// Measures `kernel` on `n` elements, `reps` runs.
pub fn measure(ctx: &Context, kernel: &'static str, n: u32, reps: usize) -> Result<KernelTiming> {
    let drivers = Drivers::new(ctx)?;
    let case = Case::new(ctx, kernel, n)?;
    let median_s = median(
        || {
            let mut rec = Recording::new();
            drivers.record(ctx, &mut rec, &case)?;
            rec.submit(ctx)
        },
        reps,
    )?;
    let (nb, bytes) = (u64::from(n), case.bytes);
    drop(case);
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
