//! Kernel microbenchmarks: the Vulkan scan, segmented scan, segmented boxes
//! and compaction (on the Vulkan device: lavapipe here) beside
//! `vkCmdCopyBuffer` of the same bytes, the CPU twins and a plain sequential
//! loop. Throughput in elements per second.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use simppm_search::twins;
use simppm_vulkan::kernels::{Compact, Scan, SegmentedScan, SCAN_WORKGROUP};
use simppm_vulkan::{Buffer, Context, ContextOptions};

fn bench(c: &mut Criterion) {
    let ctx =
        Context::new(&ContextOptions::default()).expect("a Vulkan device (install mesa-vulkan-drivers)");
    let scan = Scan::new(&ctx).expect("scan");
    let seg = SegmentedScan::new(&ctx).expect("segmented scan");
    let compact = Compact::new(&ctx).expect("compaction");
    let mut g = c.benchmark_group("kernels");
    g.sample_size(10);
    for log2 in [16u32, 20, 24] {
        let n = 1u32 << log2;
        let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 12).collect();
        let flags: Vec<u32> = (0..n).map(|i| u32::from(i % 97 == 0)).collect();
        let vb = Buffer::from_slice(&ctx, "values", &values).expect("upload");
        let fb = Buffer::from_slice(&ctx, "flags", &flags).expect("upload");
        let copy_dst = Buffer::new(&ctx, "copy target", u64::from(n) * 4).expect("buffer");
        g.throughput(Throughput::Elements(u64::from(n)));
        let id = |name: &str| BenchmarkId::new(name, format!("2^{log2}"));
        g.bench_function(id("vulkan_copy_n_words"), |b| {
            b.iter(|| simppm_vulkan::copy(&ctx, &vb, &copy_dst, u64::from(n) * 4).expect("copy"))
        });
        g.bench_function(id("vulkan_scan"), |b| {
            b.iter(|| scan.run(&ctx, &vb, n, false).expect("scan"))
        });
        g.bench_function(id("twin_scan"), |b| {
            b.iter(|| twins::scan_device(&values, SCAN_WORKGROUP, false))
        });
        g.bench_function(id("sequential_scan"), |b| {
            b.iter(|| twins::scan_sequential(&values, false))
        });
        g.bench_function(id("vulkan_segmented_scan"), |b| {
            b.iter(|| seg.run(&ctx, &vb, &fb, n, false).expect("segscan"))
        });
        g.bench_function(id("twin_segmented_scan"), |b| {
            b.iter(|| {
                twins::segscan_device(
                    &values,
                    &flags,
                    simppm_vulkan::kernels::SEGSCAN_TILE,
                    twins::segscan::EXCLUSIVE,
                )
            })
        });
        g.bench_function(id("sequential_segmented_scan"), |b| {
            b.iter(|| twins::segscan_sequential(&values, &flags, false))
        });
        g.bench_function(id("vulkan_compaction"), |b| {
            b.iter(|| compact.run(&ctx, &fb, n).expect("compact"))
        });
        g.bench_function(id("sequential_compaction"), |b| {
            b.iter(|| twins::compact_sequential(&flags))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
