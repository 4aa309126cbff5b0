//! Conformance of the Vulkan kernel set against the CPU twins and plain
//! sequential oracles, on the Vulkan device (lavapipe on our machines), with
//! the validation layer and synchronization validation on when installed:
//! any validation message of warning level or above fails the test.
//!
//! These tests fail, never skip, when no Vulkan device can be opened.

use rand::{Rng, SeedableRng};
use simppm_search::twins;
use simppm_vulkan::kernels::{self, Compact, Scan, SegmentedBoxes, SegmentedScan, SCAN_WORKGROUP};
use simppm_vulkan::{grid, Buffer, Context, ContextOptions, Dispatch};

fn context() -> Context {
    match Context::new(&ContextOptions { validation: true }) {
        Ok(c) => c,
        Err(e) => panic!(
            "no Vulkan device for the conformance tests ({e}); install one (Debian: mesa-vulkan-drivers, \
             see scripts/ensure-toolchain.sh) — these tests fail rather than skip"
        ),
    }
}

fn assert_no_validation_messages(ctx: &Context) {
    let messages = ctx.take_validation_messages();
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages.join("\n")
    );
}

/// Sizes that find bugs: empty, one, around one tile of every tile size (a
/// workgroup of one element per invocation, the box kernels' 8, the plain
/// scan's 16 and the segmented scan's 32 per invocation), around one tile of
/// tiles of the first, and sizes that need three levels of it (the scans'
/// third levels are in `scans_beyond_65535_workgroups` and
/// `segmented_scan_through_three_levels`).
fn sizes() -> Vec<u32> {
    let wg = SCAN_WORKGROUP;
    let tile = kernels::SCAN_TILE;
    let boxes = kernels::SEGBOX_TILE;
    let segments = kernels::SEGSCAN_TILE;
    let mut v = vec![
        boxes - 1,
        boxes,
        boxes + 1,
        segments - 1,
        segments,
        segments + 1,
        0,
        1,
        wg - 1,
        wg,
        wg + 1,
        2 * wg + 7,
        tile - 1,
        tile,
        tile + 1,
        wg * wg - 1,
        wg * wg,
        wg * wg + 1,
        3 * wg * wg + 5,
    ];
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn every_compiled_shader_has_a_table_row_and_a_twin() {
    for (name, spirv) in kernels::SPIRV {
        let row = kernels::kernel_info(name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(row.spirv.len(), spirv.len());
        assert!(!row.spirv.is_empty(), "{name}: empty SPIR-V");
    }
    for row in kernels::table() {
        assert!(
            kernels::SPIRV.iter().any(|(n, _)| *n == row.name),
            "{}: no SPIR-V",
            row.name
        );
    }
}

/// Walks the kernel table: every kernel, at every size, on random buffers
/// (outputs included, so untouched words must stay equal too), on the GPU and
/// with its CPU twin; every buffer must match bit for bit.
#[test]
fn every_kernel_matches_its_cpu_twin_on_every_buffer() {
    let ctx = context();
    eprintln!("device: {:?}", ctx.info());
    let max = ctx.info().max_workgroup_count[0];
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    for row in kernels::table() {
        let Some(launch_of) = row.launch else {
            // Level kernels: compared on real levels in tests/vulkan_search.rs; the `_far`
            // kernels reach their output through a device address, which random words cannot
            // be (the tests beyond one binding run them against the sequential oracles).
            assert!(
                row.name.starts_with("bfs_") || row.name.ends_with("_far"),
                "{}: no launch to walk",
                row.name
            );
            continue;
        };
        let kernel = kernels::build(&ctx, row.name).expect("pipeline");
        for n in sizes() {
            for &flag in row.variants {
                let launch = launch_of(n, flag);
                let groups = grid(launch.groups, max);
                let mut push = launch.push.clone();
                if push.len() > twins::scan::GROUPS_X {
                    push[twins::scan::GROUPS_X] = groups[0];
                }
                let mut cpu: Vec<Vec<u32>> = launch
                    .buffer_words
                    .iter()
                    // Three words in four zero: sparse head flags, and values
                    // with runs of zeros.
                    .map(|&len| {
                        (0..len)
                            .map(|_| {
                                if rng.random_ratio(1, 4) {
                                    rng.random::<u32>() >> 4
                                } else {
                                    0
                                }
                            })
                            .collect()
                    })
                    .collect();
                (launch.prepare)(&mut cpu, row.tile);
                let gpu_buffers: Vec<Buffer> = cpu
                    .iter()
                    .enumerate()
                    .map(|(b, data)| {
                        Buffer::from_slice(&ctx, &format!("{} binding {b}", row.name), data).expect("upload")
                    })
                    .collect();
                simppm_vulkan::run(
                    &ctx,
                    &[Dispatch {
                        kernel: &kernel,
                        buffers: gpu_buffers.iter().collect(),
                        push: push.clone(),
                        groups,
                        ranges: None,
                    }],
                )
                .expect("dispatch");
                (row.twin)(row.tile, launch.groups, &push, &mut cpu);
                for (b, (gpu, want)) in gpu_buffers.iter().zip(&cpu).enumerate() {
                    let got: Vec<u32> = gpu.download(&ctx, want.len()).expect("download");
                    assert!(
                        got == *want,
                        "{} n={n} flag={flag}: binding {b} differs from the twin",
                        row.name
                    );
                }
                assert_no_validation_messages(&ctx);
            }
        }
    }
}

/// The device-wide scan: GPU against the twin schedule (output and every
/// level's scanned partials) and against a sequential loop.
#[test]
fn device_scan_matches_the_twin_and_the_sequential_loop() {
    let ctx = context();
    let scan = Scan::new(&ctx).expect("scan pipelines");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
    let mut cases: Vec<Vec<u32>> = sizes()
        .into_iter()
        .map(|n| (0..n).map(|_| rng.random::<u32>()).collect())
        .collect();
    // iota: the exclusive scan is the triangular numbers (wrapping).
    cases.push((0..100_000u32).collect());
    for values in &cases {
        let n = values.len() as u32;
        let input = Buffer::from_slice(&ctx, "scan input", values).expect("upload");
        for inclusive in [false, true] {
            let result = scan.run(&ctx, &input, n, inclusive).expect("scan");
            let got: Vec<u32> = result.scanned[0].download(&ctx, n as usize).expect("download");
            let oracle = twins::scan_sequential(values, inclusive);
            assert!(
                got == oracle,
                "n={n} inclusive={inclusive}: GPU scan differs from the sequential loop"
            );
            let (twin, levels) = twins::scan_device(values, kernels::SCAN_TILE, inclusive);
            assert!(twin == oracle);
            for (j, level) in levels.iter().enumerate().skip(1) {
                let got: Vec<u32> = result.scanned[j].download(&ctx, level.len()).expect("download");
                assert!(got == *level, "n={n}: level {j} partials differ from the twin");
            }
            assert_no_validation_messages(&ctx);
        }
        if n == 100_000 {
            let result = scan.run(&ctx, &input, n, false).expect("scan");
            let got: Vec<u32> = result.scanned[0].download(&ctx, n as usize).expect("download");
            assert!(got
                .iter()
                .enumerate()
                .all(|(i, &v)| v == ((i as u64 * (i as u64).saturating_sub(1) / 2) as u32)));
        }
    }
}

/// The segmented scan: one giant segment, all singletons, random layouts of
/// several densities, heads at tile boundaries; GPU against the twin
/// schedule (output and every level's carries) and a sequential loop.
#[test]
fn device_segmented_scan_matches_the_twin_and_the_sequential_loop() {
    let ctx = context();
    let seg = SegmentedScan::new(&ctx).expect("segmented scan pipelines");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let wg = kernels::SEGSCAN_TILE;
    for n in sizes() {
        let values: Vec<u32> = (0..n).map(|_| rng.random::<u32>()).collect();
        let mut layouts: Vec<(&str, Vec<u32>)> = vec![
            ("one segment", (0..n).map(|i| u32::from(i == 0)).collect()),
            ("no head at all", vec![0; n as usize]),
            ("singletons", vec![1; n as usize]),
            (
                "heads at tile starts",
                (0..n).map(|i| u32::from(i % wg == 0)).collect(),
            ),
            (
                "heads just after tile starts",
                (0..n).map(|i| u32::from(i % wg == 1)).collect(),
            ),
        ];
        for density in [3u32, 100, 5000] {
            layouts.push((
                "random",
                (0..n).map(|_| u32::from(rng.random_ratio(1, density))).collect(),
            ));
        }
        for (name, flags) in &layouts {
            let vb = Buffer::from_slice(&ctx, "segscan values", &values).expect("upload");
            let fb = Buffer::from_slice(&ctx, "segscan flags", flags).expect("upload");
            for inclusive in [false, true] {
                let result = seg.run(&ctx, &vb, &fb, n, inclusive).expect("segmented scan");
                let got: Vec<u32> = result.carries[0].download(&ctx, n as usize).expect("download");
                let oracle = twins::segscan_sequential(&values, flags, inclusive);
                assert!(
                    got == oracle,
                    "n={n} {name} inclusive={inclusive}: differs from the sequential loop"
                );
                let mode = if inclusive {
                    twins::segscan::INCLUSIVE
                } else {
                    twins::segscan::EXCLUSIVE
                };
                let (twin, carries) = twins::segscan_device(&values, flags, wg, mode);
                assert!(twin == oracle);
                for (j, level) in carries.iter().enumerate().skip(1) {
                    let got: Vec<u32> = result.carries[j].download(&ctx, level.len()).expect("download");
                    assert!(
                        got == *level,
                        "n={n} {name}: level {j} carries differ from the twin"
                    );
                }
                assert_no_validation_messages(&ctx);
            }
        }
    }
}

/// Large inputs through every driver (2^24 + 1 elements: the plain scan, with
/// tiles of 4096, needs three levels), and more than 65 535 workgroups in one
/// dispatch: the grid goes 2-D and the kernel rebuilds the linear workgroup
/// index (`compact_scatter`, one element per invocation: 65 537 workgroups).
#[test]
fn scans_beyond_65535_workgroups() {
    let ctx = context();
    let n = 65_536 * SCAN_WORKGROUP + 1;
    assert!(n.div_ceil(SCAN_WORKGROUP) > ctx.info().max_workgroup_count[0].min(65_535));
    let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 20).collect();
    let flags: Vec<u32> = (0..n)
        .map(|i| u32::from(i.wrapping_mul(40_503) % 9973 == 0))
        .collect();
    let vb = Buffer::from_slice(&ctx, "large values", &values).expect("upload");
    let fb = Buffer::from_slice(&ctx, "large flags", &flags).expect("upload");
    let scan = Scan::new(&ctx).expect("scan");
    let got: Vec<u32> = scan.run(&ctx, &vb, n, true).expect("scan").scanned[0]
        .download(&ctx, n as usize)
        .expect("download");
    assert!(got == twins::scan_sequential(&values, true), "large scan differs");
    let seg = SegmentedScan::new(&ctx).expect("segmented scan");
    let got: Vec<u32> = seg.run(&ctx, &vb, &fb, n, false).expect("segscan").carries[0]
        .download(&ctx, n as usize)
        .expect("download");
    assert!(
        got == twins::segscan_sequential(&values, &flags, false),
        "large segmented scan differs"
    );
    let compact = Compact::new(&ctx).expect("compaction");
    let out = compact.run(&ctx, &fb, n).expect("compaction");
    let oracle = twins::compact_sequential(&flags);
    let count: Vec<u32> = out.count.download(&ctx, 1).expect("download");
    assert_eq!(count[0] as usize, oracle.len(), "large compaction count");
    let got: Vec<u32> = out.indices.download(&ctx, oracle.len()).expect("download");
    assert!(got == oracle, "large compaction differs");

    let scatter = kernels::build(&ctx, "compact_scatter").expect("pipeline");
    let offsets = twins::scan_sequential(&flags, false);
    let ob = Buffer::from_slice(&ctx, "large offsets", &offsets).expect("upload");
    let indices = Buffer::new(&ctx, "large indices", u64::from(n) * 4).expect("buffer");
    let count = Buffer::new(&ctx, "large count", 4).expect("buffer");
    let groups = grid(n.div_ceil(SCAN_WORKGROUP), ctx.info().max_workgroup_count[0]);
    assert!(groups[1] > 1, "a 2-D grid: {groups:?}");
    let d = Dispatch {
        kernel: &scatter,
        buffers: vec![&fb, &ob, &indices, &count],
        push: vec![n, 0, groups[0], 0],
        groups,
        ranges: None,
    };
    simppm_vulkan::run(&ctx, &[d]).expect("scatter");
    let c: Vec<u32> = count.download(&ctx, 1).expect("download");
    assert_eq!(c[0] as usize, oracle.len(), "scatter count over a 2-D grid");
    let got: Vec<u32> = indices.download(&ctx, oracle.len()).expect("download");
    assert!(got == oracle, "scatter over a 2-D grid differs");
    assert_no_validation_messages(&ctx);
}

/// The segmented scan through three levels within one binding (tiles of
/// 1024, four elements an invocation: 2^20 + 5000 elements), every layout,
/// against the sequential loop and, level by level, the twin schedule: the
/// fix-up of a level from the carries of the level above, not only from a
/// chunk carry.
#[test]
fn segmented_scan_through_three_levels() {
    let ctx = context();
    let seg = SegmentedScan::with_tiles(&ctx, 1 << 25, 4).expect("segmented scan pipelines");
    let wg = seg.tile();
    let n = wg * wg + 5000;
    assert_eq!(twins::scan_levels(n, wg).len(), 3);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(14);
    let values: Vec<u32> = (0..n).map(|_| rng.random::<u32>()).collect();
    let vb = Buffer::from_slice(&ctx, "three-level values", &values).expect("upload");
    let mut layouts = chunk_layouts(n, wg * wg, &mut rng);
    layouts.push((
        "heads just after tiles",
        (0..n).map(|i| u32::from(i % wg == 1)).collect(),
    ));
    for (name, flags) in &layouts {
        let fb = Buffer::from_slice(&ctx, "three-level flags", flags).expect("upload");
        for (mode, inclusive) in [
            (twins::segscan::EXCLUSIVE, false),
            (twins::segscan::INCLUSIVE, true),
        ] {
            let result = seg.run(&ctx, &vb, &fb, n, inclusive).expect("segmented scan");
            let got: Vec<u32> = result.carries[0].download(&ctx, n as usize).expect("download");
            assert!(
                got == twins::segscan_sequential(&values, flags, inclusive),
                "{name} inclusive={inclusive}: differs from the sequential loop"
            );
            let (_, carries) = twins::segscan_device(&values, flags, wg, mode);
            for (j, level) in carries.iter().enumerate().skip(1) {
                let got: Vec<u32> = result.carries[j].download(&ctx, level.len()).expect("download");
                assert!(got == *level, "{name}: level {j} carries differ from the twin");
            }
        }
    }
    assert_no_validation_messages(&ctx);
}

/// Stream compaction: indices of the flagged elements in order, and the
/// count, against the sequential filter; none kept, all kept, sparse, dense.
#[test]
fn compaction_matches_the_sequential_filter() {
    let ctx = context();
    let compact = Compact::new(&ctx).expect("compaction pipelines");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    for n in sizes() {
        for (name, keep_one_in) in [("none", 0u32), ("all", 1), ("dense", 2), ("sparse", 97)] {
            let flags: Vec<u32> = (0..n)
                .map(|_| u32::from(keep_one_in > 0 && rng.random_ratio(1, keep_one_in)))
                .collect();
            let fb = Buffer::from_slice(&ctx, "compaction flags", &flags).expect("upload");
            let out = compact.run(&ctx, &fb, n).expect("compaction");
            let count: Vec<u32> = out.count.download(&ctx, 1).expect("download");
            let oracle = twins::compact_sequential(&flags);
            assert_eq!(count[0] as usize, oracle.len(), "n={n} {name}: count");
            let got: Vec<u32> = out.indices.download(&ctx, oracle.len()).expect("download");
            assert!(got == oracle, "n={n} {name}: kept indices differ");
            assert_no_validation_messages(&ctx);
        }
    }
}

/// Segmented box reduction straight from `Query` records (stride 12 words):
/// the box of every segment, GPU against the twin schedule and a sequential
/// loop, bit for bit (min and max are exact).
#[test]
fn segmented_boxes_of_query_records_match_the_sequential_loop() {
    let ctx = context();
    let boxes = SegmentedBoxes::new(&ctx).expect("box pipelines");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let wg = kernels::SEGBOX_TILE;
    for n in sizes().into_iter().filter(|&n| n > 0) {
        let queries: Vec<simppm_search::Query> = (0..n)
            .map(|i| {
                let p = [
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                ];
                simppm_search::Query::new(p, [0.0, 1.0, 0.0], i, [1.0; 3], 0.5)
            })
            .collect();
        let words: Vec<u32> = bytemuck::cast_slice(&queries).to_vec();
        let stride = (std::mem::size_of::<simppm_search::Query>() / 4) as u32;
        let mut layouts: Vec<(&str, Vec<u32>)> = vec![
            ("one segment", (0..n).map(|i| u32::from(i == 0)).collect()),
            (
                "implicit first head",
                (0..n).map(|i| u32::from(i > 0 && i % 1000 == 0)).collect(),
            ),
            ("singletons", vec![1; n as usize]),
            (
                "heads at tile starts",
                (0..n).map(|i| u32::from(i % wg == 0)).collect(),
            ),
        ];
        for density in [2u32, 300] {
            layouts.push((
                "random",
                (0..n)
                    .map(|i| u32::from(i == 0 || rng.random_ratio(1, density)))
                    .collect(),
            ));
        }
        let pb = Buffer::from_slice(&ctx, "query records", &words).expect("upload");
        for (name, flags) in &layouts {
            let oracle = twins::segbox_sequential(&words, flags, n as usize, stride as usize);
            let twin = twins::segbox_device(&words, flags, n, stride, wg, u32::MAX);
            assert!(
                twin == oracle,
                "n={n} {name}: twin differs from the sequential loop"
            );
            let fb = Buffer::from_slice(&ctx, "segment heads", flags).expect("upload");
            let out = boxes
                .run(&ctx, &pb, &fb, n, stride, oracle.len() as u32)
                .expect("boxes");
            let got: Vec<[f32; 6]> = out.download(&ctx, oracle.len()).expect("download");
            assert!(
                got == oracle,
                "n={n} {name}: GPU boxes differ from the sequential loop"
            );
            assert_no_validation_messages(&ctx);
        }
    }
}

/// GPU timestamps: one duration per dispatch, each positive and together no
/// longer than the wall time of the submission.
#[test]
fn timestamps_time_every_dispatch() {
    let ctx = context();
    let kernel = kernels::build(&ctx, "scan_reduce").expect("pipeline");
    let n = 1u32 << 20;
    let values: Vec<u32> = (0..n).collect();
    let input = Buffer::from_slice(&ctx, "timed input", &values).expect("upload");
    let partials = Buffer::new(&ctx, "timed partials", u64::from(n / SCAN_WORKGROUP) * 4).expect("buffer");
    let groups = grid(n / SCAN_WORKGROUP, ctx.info().max_workgroup_count[0]);
    let d = || Dispatch {
        kernel: &kernel,
        buffers: vec![&input, &partials],
        push: vec![n, 0, groups[0], 0],
        groups,
        ranges: None,
    };
    let start = std::time::Instant::now();
    let times = simppm_vulkan::run_timed(&ctx, &[d(), d(), d()]).expect("timed run");
    let wall = start.elapsed();
    let times = times.expect("lavapipe and every GPU we target have compute timestamps");
    assert_eq!(times.len(), 3);
    assert!(times.iter().all(|t| !t.is_zero()), "{times:?}");
    assert!(
        times.iter().sum::<std::time::Duration>() <= wall,
        "{times:?} vs wall {wall:?}"
    );
    assert_no_validation_messages(&ctx);
}

/// Scans longer than one binding run in chunks over binding ranges with a
/// device carry between them: small chunks (forced) at sizes around chunk
/// boundaries, then the real thing at 2^28 elements (1 GiB, eight of
/// lavapipe's 128 MiB bindings).
#[test]
fn scans_beyond_one_binding() {
    let ctx = context();
    let tile = kernels::SCAN_TILE;
    let chunked = Scan::with_chunk(&ctx, 2 * tile).expect("scan");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    for n in [2 * tile + 1, 4 * tile, 5 * tile + 17, 2 * tile * tile + 3] {
        let values: Vec<u32> = (0..n).map(|_| rng.random::<u32>()).collect();
        let input = Buffer::from_slice(&ctx, "chunked input", &values).expect("upload");
        for inclusive in [false, true] {
            let got: Vec<u32> = chunked.run(&ctx, &input, n, inclusive).expect("scan").scanned[0]
                .download(&ctx, n as usize)
                .expect("download");
            assert!(
                got == twins::scan_sequential(&values, inclusive),
                "chunked scan of {n} (inclusive={inclusive}) differs"
            );
        }
    }
    assert_no_validation_messages(&ctx);

    let n = 1u32 << 28;
    assert!(u64::from(n) * 4 > u64::from(ctx.info().max_storage_buffer_range) || ctx.info().is_gpu);
    let values: Vec<u32> = (0..n)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 28) & 3)
        .collect();
    let input = Buffer::from_slice(&ctx, "2^28 input", &values).expect("upload");
    let scan = Scan::new(&ctx).expect("scan");
    let got: Vec<u32> = scan.run(&ctx, &input, n, false).expect("scan").scanned[0]
        .download(&ctx, n as usize)
        .expect("download");
    drop(input);
    assert!(got == twins::scan_sequential(&values, false), "2^28 scan differs");
    assert_no_validation_messages(&ctx);
}

/// Segment layouts for the chunked drivers on `n` elements in chunks of
/// `chunk`: segments crossing chunk boundaries or starting exactly at one,
/// none at all, singletons, sparse and dense random heads.
fn chunk_layouts(n: u32, chunk: u32, rng: &mut rand_pcg::Pcg64) -> Vec<(&'static str, Vec<u32>)> {
    vec![
        ("one segment", (0..n).map(|i| u32::from(i == 0)).collect()),
        ("no head at all", vec![0; n as usize]),
        ("singletons", vec![1; n as usize]),
        (
            "heads at chunk starts",
            (0..n).map(|i| u32::from(i % chunk == 0)).collect(),
        ),
        (
            "sparse",
            (0..n).map(|_| u32::from(rng.random_ratio(1, 5000))).collect(),
        ),
        (
            "dense",
            (0..n).map(|_| u32::from(rng.random_ratio(1, 3))).collect(),
        ),
    ]
}

/// The segmented scan past one chunk: small chunks (every segment layout,
/// segments crossing chunk boundaries or starting exactly at one), then a
/// scan longer than one storage-buffer binding holds on lavapipe.
#[test]
fn segmented_scans_beyond_one_binding() {
    let ctx = context();
    let tile = kernels::SEGSCAN_TILE;
    let chunked = SegmentedScan::with_chunk(&ctx, 2 * tile).expect("segmented scan");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    for n in [2 * tile + 1, 4 * tile, 5 * tile + 17, 3 * tile * 8 + 5] {
        let values: Vec<u32> = (0..n).map(|_| rng.random::<u32>()).collect();
        let layouts = chunk_layouts(n, 2 * tile, &mut rng);
        let input = Buffer::from_slice(&ctx, "chunked values", &values).expect("upload");
        for (name, flags) in &layouts {
            let heads = Buffer::from_slice(&ctx, "chunked flags", flags).expect("upload");
            for inclusive in [false, true] {
                let got: Vec<u32> = chunked
                    .run(&ctx, &input, &heads, n, inclusive)
                    .expect("segscan")
                    .carries[0]
                    .download(&ctx, n as usize)
                    .expect("download");
                assert!(
                    got == twins::segscan_sequential(&values, flags, inclusive),
                    "chunked segmented scan of {n}, {name} (inclusive={inclusive}) differs"
                );
            }
        }
    }
    assert_no_validation_messages(&ctx);

    let n = 1u32 << 26;
    assert!(u64::from(n) * 4 > u64::from(ctx.info().max_storage_buffer_range) || ctx.info().is_gpu);
    let values: Vec<u32> = (0..n)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 28) & 3)
        .collect();
    let flags: Vec<u32> = (0..n)
        .map(|i| u32::from(i.wrapping_mul(2_246_822_519) >> 20 == 0))
        .collect();
    let input = Buffer::from_slice(&ctx, "2^26 values", &values).expect("upload");
    let heads = Buffer::from_slice(&ctx, "2^26 flags", &flags).expect("upload");
    let seg = SegmentedScan::new(&ctx).expect("segmented scan");
    let got: Vec<u32> = seg.run(&ctx, &input, &heads, n, true).expect("segscan").carries[0]
        .download(&ctx, n as usize)
        .expect("download");
    drop((input, heads));
    assert!(
        got == twins::segscan_sequential(&values, &flags, true),
        "2^26 segmented scan differs"
    );
    assert_no_validation_messages(&ctx);
}

/// The box reduction past one chunk: small chunks (segments crossing chunk
/// boundaries, starting exactly at one, no head at all, singletons) at both
/// strides, the output bound and written through its address, then 2^24
/// points of 16 bytes (256 MiB, two lavapipe bindings), then more segments
/// than one binding's worth of boxes.
#[test]
fn segmented_boxes_beyond_one_binding() {
    let ctx = context();
    let tile = kernels::SEGBOX_TILE;
    let chunked = SegmentedBoxes::with_chunk(&ctx, 2 * tile).expect("box pipelines");
    let far = SegmentedBoxes::with_chunk(&ctx, 2 * tile)
        .and_then(|b| b.through_address(&ctx))
        .expect("box pipelines writing through the output's address");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(12);
    for (n, stride) in [
        (2 * tile + 1, 4u32),
        (4 * tile, 12),
        (5 * tile + 17, 4),
        (3 * tile * 8 + 5, 12),
    ] {
        let words: Vec<u32> = (0..n * stride)
            .map(|_| rng.random_range(-50.0f32..50.0).to_bits())
            .collect();
        let layouts = chunk_layouts(n, 2 * tile, &mut rng);
        let pb = Buffer::from_slice(&ctx, "chunked points", &words).expect("upload");
        for (name, flags) in &layouts {
            let oracle = twins::segbox_sequential(&words, flags, n as usize, stride as usize);
            let twin = twins::segbox_device(&words, flags, n, stride, tile, 2 * tile);
            assert!(twin == oracle, "n={n} {name}: chunked twin differs");
            let fb = Buffer::from_slice(&ctx, "chunked heads", flags).expect("upload");
            for (how, boxes) in [("bound", &chunked), ("through its address", &far)] {
                let got: Vec<[f32; 6]> = boxes
                    .run(&ctx, &pb, &fb, n, stride, oracle.len() as u32)
                    .expect("boxes")
                    .download(&ctx, oracle.len())
                    .expect("download");
                assert!(
                    got == oracle,
                    "chunked boxes of {n} (stride {stride}), {name}, output {how}: differ"
                );
            }
        }
    }
    assert_no_validation_messages(&ctx);

    let n = 1u32 << 24;
    assert!(u64::from(n) * 16 > u64::from(ctx.info().max_storage_buffer_range) || ctx.info().is_gpu);
    let words: Vec<u32> = (0..n * 4)
        .map(|i| ((i.wrapping_mul(2_654_435_761) >> 12) % 100_003) as f32 * 0.001)
        .map(f32::to_bits)
        .collect();
    let flags: Vec<u32> = (0..n)
        .map(|i| u32::from(i.wrapping_mul(2_246_822_519) >> 22 == 0))
        .collect();
    let oracle = twins::segbox_sequential(&words, &flags, n as usize, 4);
    let pb = Buffer::from_slice(&ctx, "2^24 points", &words).expect("upload");
    drop(words);
    let fb = Buffer::from_slice(&ctx, "2^24 heads", &flags).expect("upload");
    let boxes = SegmentedBoxes::new(&ctx).expect("box pipelines");
    let got: Vec<[f32; 6]> = boxes
        .run(&ctx, &pb, &fb, n, 4, oracle.len() as u32)
        .expect("boxes")
        .download(&ctx, oracle.len())
        .expect("download");
    assert!(got == oracle, "2^24 boxes differ");
    assert_no_validation_messages(&ctx);

    drop((pb, fb));

    // More segments than one binding's worth of boxes: the output goes through its address.
    let n = ctx.info().max_storage_buffer_range / 24 / 10 * 11;
    let words: Vec<u32> = (0..n * 4)
        .map(|i| ((i.wrapping_mul(2_246_822_519) >> 11) % 65_521) as f32 * 0.01)
        .map(f32::to_bits)
        .collect();
    let flags: Vec<u32> = (0..n).map(|i| u32::from(i % 1000 != 7)).collect();
    let oracle = twins::segbox_sequential(&words, &flags, n as usize, 4);
    assert!(oracle.len() as u64 * 24 > u64::from(ctx.info().max_storage_buffer_range) || ctx.info().is_gpu);
    let pb = Buffer::from_slice(&ctx, "many-segment points", &words).expect("upload");
    drop(words);
    let fb = Buffer::from_slice(&ctx, "many-segment heads", &flags).expect("upload");
    let got: Vec<[f32; 6]> = boxes
        .run(&ctx, &pb, &fb, n, 4, oracle.len() as u32)
        .expect("boxes")
        .download(&ctx, oracle.len())
        .expect("download");
    assert!(got == oracle, "{} boxes (past one binding) differ", oracle.len());
    assert_no_validation_messages(&ctx);
}

/// Compaction past one chunk: small chunks (forced) on every layout, the
/// indices written through the output's device address and each chunk
/// starting from the count so far, then 2^26 flags (256 MiB, two lavapipe
/// bindings); the twin of the chunk kernel against the same filter.
#[test]
fn compaction_beyond_one_binding() {
    let ctx = context();
    assert!(
        ctx.info().buffer_device_address,
        "lavapipe and every GPU we target have bufferDeviceAddress"
    );
    let tile = kernels::SCAN_TILE;
    let chunked = Compact::with_chunk(&ctx, 2 * tile).expect("compaction pipelines");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(13);
    for n in [2 * tile + 1, 4 * tile, 5 * tile + 17, 3 * tile * 8 + 5] {
        for (name, flags) in chunk_layouts(n, 2 * tile, &mut rng) {
            let oracle = twins::compact_sequential(&flags);
            let fb = Buffer::from_slice(&ctx, "chunked flags", &flags).expect("upload");
            let out = chunked.run(&ctx, &fb, n).expect("compaction");
            let count: Vec<u32> = out.count.download(&ctx, 1).expect("download");
            assert_eq!(count[0] as usize, oracle.len(), "n={n} {name}: count");
            let got: Vec<u32> = out.indices.download(&ctx, oracle.len()).expect("download");
            assert!(got == oracle, "n={n} {name}: kept indices differ");

            // The twin of the chunk kernel, chunk by chunk on the CPU.
            let mut indices = vec![0u32; n as usize];
            let mut carry = 0u32;
            for start in (0..n).step_by(2 * tile as usize) {
                let len = (2 * tile).min(n - start);
                let part = &flags[start as usize..(start + len) as usize];
                let (offsets, _) = twins::scan_device(part, tile, false);
                // Tile offsets: the exclusive scan at each tile's start, from the carry.
                let tiles: Vec<u32> = (0..len.div_ceil(tile))
                    .map(|g| carry.wrapping_add(offsets[(g * tile) as usize]))
                    .collect();
                let mut bufs = vec![part.to_vec(), tiles, vec![0, 0, n, 0], vec![0], indices];
                twins::compact_downsweep_far(tile, len.div_ceil(tile), &[len, 0, 0, start], &mut bufs);
                indices = bufs.pop().unwrap_or_default();
                carry = bufs.pop().unwrap_or_default()[0];
            }
            assert_eq!(carry as usize, oracle.len(), "n={n} {name}: twin count");
            assert!(
                indices[..oracle.len()] == oracle[..],
                "n={n} {name}: twin indices differ"
            );
        }
    }
    assert_no_validation_messages(&ctx);

    let n = 1u32 << 26;
    assert!(u64::from(n) * 4 > u64::from(ctx.info().max_storage_buffer_range) || ctx.info().is_gpu);
    let flags: Vec<u32> = (0..n)
        .map(|i| u32::from(i.wrapping_mul(2_654_435_761) >> 29 == 3))
        .collect();
    let oracle = twins::compact_sequential(&flags);
    let fb = Buffer::from_slice(&ctx, "2^26 flags", &flags).expect("upload");
    drop(flags);
    let compact = Compact::new(&ctx).expect("compaction");
    let mut rec = simppm_vulkan::Recording::new();
    let out = compact
        .record(&ctx, &mut rec, (&fb).into(), n)
        .expect("compaction");
    // No binding holds the output (it is written through its address): the
    // recording must keep it alive however soon its owner lets go.
    assert!(
        std::rc::Rc::strong_count(&out.indices) >= 2,
        "the recording holds the output"
    );
    rec.submit(&ctx).expect("submit");
    let count: Vec<u32> = out.count.download(&ctx, 1).expect("download");
    assert_eq!(count[0] as usize, oracle.len(), "2^26 count");
    let got: Vec<u32> = out.indices.download(&ctx, oracle.len()).expect("download");
    assert!(got == oracle, "2^26 kept indices differ");
    assert_no_validation_messages(&ctx);
}

/// Arguments the drivers cannot take are typed errors naming the problem,
/// not panics or wrong answers.
#[test]
fn drivers_refuse_arguments_they_cannot_take() {
    let ctx = context();
    let invalid = |r: Result<(), simppm_vulkan::Error>, needle: &str| match r {
        Err(simppm_vulkan::Error::InvalidArgument(why)) => assert!(why.contains(needle), "{why}"),
        other => panic!("expected an invalid-argument error about {needle}, got {other:?}"),
    };
    invalid(
        Scan::with_chunk(&ctx, kernels::SCAN_TILE + 1).map(drop),
        "multiple",
    );
    invalid(SegmentedScan::with_chunk(&ctx, 0).map(drop), "multiple");
    invalid(SegmentedBoxes::with_chunk(&ctx, 100).map(drop), "multiple");
    invalid(Compact::with_chunk(&ctx, 3).map(drop), "multiple");
    let boxes = SegmentedBoxes::new(&ctx).expect("box pipelines");
    let points = Buffer::from_slice(&ctx, "points", &[0.0f32; 12]).expect("upload");
    let flags = Buffer::from_slice(&ctx, "flags", &[1u32; 4]).expect("upload");
    invalid(boxes.run(&ctx, &points, &flags, 4, 3, 4).map(drop), "stride");
    invalid(boxes.run(&ctx, &points, &flags, 2, 6, 2).map(drop), "stride");
    assert_no_validation_messages(&ctx);
}

/// A dispatch whose buffers, push words or ranges do not match its kernel's
/// table row is refused with [`simppm_vulkan::Error::Arguments`] naming the
/// kernel, what was miscounted and both counts, before anything is recorded.
#[test]
fn dispatches_with_the_wrong_argument_counts_are_refused() {
    let ctx = context();
    let kernel = kernels::build(&ctx, "scan_reduce").expect("pipeline");
    let n = 4 * SCAN_WORKGROUP;
    let input = Buffer::from_slice(&ctx, "arguments input", &vec![1u32; n as usize]).expect("upload");
    let partials = Buffer::new(&ctx, "arguments partials", 16).expect("buffer");
    let groups = grid(n / SCAN_WORKGROUP, ctx.info().max_workgroup_count[0]);
    let bindings = kernel.info.bindings as usize;
    let words = kernel.info.push_constant_words as usize;
    assert_eq!(
        (bindings, words),
        (2, 4),
        "the table row this test was written against"
    );
    let refused = |buffers: Vec<&Buffer>, push: Vec<u32>, ranges: Option<Vec<(u64, u64)>>| {
        let d = Dispatch {
            kernel: &kernel,
            buffers,
            push,
            groups,
            ranges,
        };
        match simppm_vulkan::run(&ctx, &[d]) {
            Err(simppm_vulkan::Error::Arguments {
                kernel,
                what,
                expected,
                got,
            }) => {
                assert_eq!(kernel, "scan_reduce");
                (what, expected, got)
            }
            other => panic!("expected an arguments error, got {other:?}"),
        }
    };
    let push = vec![n, 0, groups[0], 0];
    assert_eq!(refused(vec![&input], push.clone(), None), ("buffers", 2, 1));
    assert_eq!(
        refused(vec![&input, &partials, &input], push.clone(), None),
        ("buffers", 2, 3)
    );
    assert_eq!(
        refused(vec![&input, &partials], vec![n, 0], None),
        ("push-constant words", 4, 2)
    );
    assert_eq!(
        refused(vec![&input, &partials], push.clone(), Some(vec![(0, 16)])),
        ("binding ranges", 2, 1)
    );
    let message = simppm_vulkan::Error::Arguments {
        kernel: "scan_reduce",
        what: "buffers",
        expected: 2,
        got: 1,
    }
    .to_string();
    assert_eq!(message, "dispatch of scan_reduce: 1 buffers, the kernel takes 2");
    // The right counts still run.
    let d = Dispatch {
        kernel: &kernel,
        buffers: vec![&input, &partials],
        push,
        groups,
        ranges: None,
    };
    simppm_vulkan::run(&ctx, &[d]).expect("a dispatch matching the table row");
    assert_no_validation_messages(&ctx);
}
