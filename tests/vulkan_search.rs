//! Conformance of the breadth-first search on Vulkan (lavapipe here)
//! against brute force, the recursive CPU search and the CPU breadth-first
//! backend (the level kernels' twins), level by level, with the validation
//! layer and synchronization validation on: any message fails the test.
//!
//! These tests fail, never skip, when no Vulkan device can be opened.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use simppm_scheduler::bfs::{self, BfsOutput, BfsParams, CpuBackend, Snapshot};
use simppm_scheduler::level::leaf;
use simppm_scheduler::{Photon, Query, SearchParams};
use simppm_vulkan::{Context, ContextOptions, VulkanSearch};

fn context() -> VulkanSearch {
    match Context::new(&ContextOptions { validation: true }).and_then(VulkanSearch::new) {
        Ok(c) => c,
        Err(e) => panic!(
            "no Vulkan device for the conformance tests ({e}); install one (Debian: mesa-vulkan-drivers, \
             see scripts/ensure-toolchain.sh) — these tests fail rather than skip"
        ),
    }
}

fn assert_no_validation_messages(backend: &VulkanSearch) {
    let messages = backend.context().take_validation_messages();
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages.join("\n")
    );
}

fn point(rng: &mut Pcg64, clustered: bool) -> [f32; 3] {
    if clustered {
        let centres = [[0.1f32, 0.2, 0.3], [0.8, 0.5, 0.5], [0.5, 0.9, 0.1]];
        let c = centres[rng.random_range(0..centres.len())];
        let s = if rng.random_bool(0.3) { 0.003 } else { 0.1 };
        [0, 1, 2].map(|k| c[k] + s * rng.random_range(-1.0..1.0f32))
    } else {
        [rng.random(), rng.random(), rng.random()]
    }
}

fn sets(seed: u64, nq: usize, np: usize, clustered: bool) -> (Vec<Query>, Vec<Photon>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let queries = (0..nq)
        .map(|i| {
            let n = if rng.random_bool(0.5) {
                [0.0, 1.0, 0.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            // Depth limits from none to any: the acceptance rule's third test.
            let limit = [0, 1, 3, u32::MAX][rng.random_range(0..4)];
            Query::new(point(&mut rng, clustered), n, i as u32, [rng.random(), 0.5, 0.25])
                .with_depth_limit(limit)
        })
        .collect();
    let photons = (0..np)
        .map(|_| {
            let d = [
                rng.random_range(-1.0..1.0f32),
                rng.random_range(-1.0..1.0f32),
                0.5,
            ];
            // Surface normals on both sides of the 60° cone of either query
            // normal, and at its edge (the octahedral grid near 60°).
            let n = match rng.random_range(0..3) {
                0 => [0.0, 1.0, 0.0],
                1 => [0.0, 0.0, 1.0],
                _ => {
                    let t = rng.random_range(0.0..std::f32::consts::PI);
                    let z = rng.random_range(-1.0..1.0f32);
                    let s = (1.0 - z * z).sqrt();
                    [s * t.cos(), z, s * t.sin()]
                }
            };
            Photon::new(
                point(&mut rng, clustered),
                n,
                d,
                [rng.random(), rng.random(), 1.0],
                rng.random_range(0..5),
            )
        })
        .collect();
    (queries, photons)
}

type Levels = Vec<(u32, &'static str, Vec<u32>)>;

fn run_both(
    backend: &mut VulkanSearch,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> (BfsOutput, Levels, Levels) {
    let mut cpu_levels = Vec::new();
    let mut gpu_levels = Vec::new();
    let cpu = bfs::search(
        &mut CpuBackend::default(),
        queries,
        photons,
        params,
        Some(&mut |s: Snapshot<'_>| cpu_levels.push((s.step, s.name, s.words.to_vec()))),
    )
    .expect("cpu search");
    let gpu = bfs::search(
        &mut *backend,
        queries,
        photons,
        params,
        Some(&mut |s: Snapshot<'_>| gpu_levels.push((s.step, s.name, s.words.to_vec()))),
    )
    .expect("vulkan search");
    assert_no_validation_messages(backend);
    assert_eq!(gpu.hits, cpu.hits);
    assert_eq!(gpu.stats, cpu.stats);
    assert_eq!((gpu.levels, gpu.batches), (cpu.levels, cpu.batches));
    (gpu, cpu_levels, gpu_levels)
}

/// Every buffer of every level, bit for bit: integer buffers must match
/// exactly, and so do the float ones (boxes, positions), because the kernels
/// repeat the twins' operations in order with `precise`.
fn assert_levels_equal(cpu: &Levels, gpu: &Levels) {
    assert_eq!(cpu.len(), gpu.len(), "different number of level buffers");
    for ((s, name, want), (t, got_name, got)) in cpu.iter().zip(gpu) {
        assert_eq!((s, name), (t, got_name));
        if want != got {
            let first = want.iter().zip(got).position(|(a, b)| a != b);
            panic!(
                "step {s}: buffer {name} differs ({} vs {} words, first difference at {first:?})",
                want.len(),
                got.len()
            );
        }
    }
}

/// The pairs the search found, rebuilt from the leaves the GPU produced
/// (test mode): each query's leaf photons within the radius, ascending.
fn pairs_from_leaves(levels: &Levels, queries: &[Query], photons: &[Photon], r: f32) -> Vec<Vec<u32>> {
    let mut pairs = vec![Vec::new(); queries.len()];
    let mut seen = vec![0u32; queries.len()];
    let find = |step: u32, name: &str| -> &Vec<u32> {
        &levels
            .iter()
            .find(|(s, n, _)| *s == step && *n == name)
            .unwrap_or_else(|| panic!("no {name} at step {step}"))
            .2
    };
    let steps = levels.iter().map(|l| l.0).max().unwrap_or(0);
    for step in 1..=steps {
        let leaves = find(step, "leaves");
        let qp = find(step, "partitioned query elements");
        let lpe = find(step, "leaf photon elements");
        for l in leaves.chunks_exact(leaf::WORDS) {
            let (q_off, q_cnt, p_off, p_cnt) = (
                l[leaf::Q_OFF] as usize,
                l[leaf::Q_CNT] as usize,
                l[leaf::P_OFF] as usize,
                l[leaf::P_CNT] as usize,
            );
            for e in q_off..q_off + q_cnt {
                let qi = qp[4 * e + 3] as usize;
                seen[qi] += 1;
                let q = &queries[qi];
                pairs[qi] = (p_off..p_off + p_cnt)
                    .map(|e| lpe[4 * e + 3])
                    .filter(|&p| simppm_scheduler::in_range(q, &photons[p as usize], r * r))
                    .collect();
            }
        }
    }
    assert!(seen.iter().all(|&s| s <= 1), "a query reached two leaves");
    pairs
}

fn check(ctx: &mut VulkanSearch, queries: &[Query], photons: &[Photon], params: &BfsParams) -> BfsOutput {
    let r = params.search.radius;
    let (gpu, cpu_levels, gpu_levels) = run_both(ctx, queries, photons, params);
    assert_levels_equal(&cpu_levels, &gpu_levels);
    let want = simppm_scheduler::brute_force_pairs(queries, photons, r);
    let counts: Vec<u32> = want.iter().map(|p| p.len() as u32).collect();
    assert_eq!(gpu.hits, counts, "per-query pair counts differ from brute force");
    let from_leaves = pairs_from_leaves(&gpu_levels, queries, photons, r);
    for (i, (a, b)) in from_leaves.iter().zip(&want).enumerate() {
        assert!(a == b, "query {i}: pairs differ from brute force");
    }
    // Radiance against the recursive search: the tolerance is a relative
    // 1e-6 of the largest value (float sums in the same order should give
    // bit-identical results, which the assertion below also reports).
    let (recursive, _) = simppm_scheduler::radiance(queries, photons, &params.search);
    let scale = recursive
        .iter()
        .flatten()
        .fold(0.0f32, |m, v| m.max(v.abs()))
        .max(f32::MIN_POSITIVE);
    let worst = gpu
        .radiance
        .iter()
        .flatten()
        .zip(recursive.iter().flatten())
        .map(|(a, b)| (a - b).abs() / scale)
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 1e-6,
        "radiance differs from the recursive search by {worst} (relative)"
    );
    if worst > 0.0 {
        eprintln!("note: radiance not bit-identical to the recursive search (max relative {worst})");
    }
    gpu
}

#[test]
fn random_and_clustered_sets_match_brute_force_and_the_cpu_levels() {
    let mut ctx = context();
    for (seed, clustered, nq, np, r) in [
        (1, false, 1000, 4000, 0.05),
        (2, true, 5000, 20000, 0.01),
        (3, true, 3000, 30000, 0.03),
        (4, false, 17, 5, 0.3),
    ] {
        let (q, p) = sets(seed, nq, np, clustered);
        let out = check(&mut ctx, &q, &p, &BfsParams::new(r));
        assert!(out.stats.pairs_in_range > 0);
    }
}

#[test]
fn dumped_real_passes_of_the_default_scene() {
    let mut ctx = context();
    let mut scene = simppm::Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 48, 48);
    let settings = simppm::RenderSettings {
        photons: 10_000,
        ..simppm::RenderSettings::default()
    };
    let renderer = simppm::Renderer::new(&scene, settings).expect("settings");
    for pass in [1, 9] {
        let dump = renderer.pass_inputs(pass);
        check(
            &mut ctx,
            &dump.queries,
            &dump.photons,
            &BfsParams::new(dump.radius),
        );
        check(
            &mut ctx,
            &dump.queries,
            &dump.photons,
            &BfsParams::new(dump.radius * 3.0),
        );
    }
}

#[test]
fn stress_cases_give_right_answers_without_validation_messages() {
    let mut ctx = context();
    let (q, p) = sets(7, 2000, 6000, true);
    // A radius covering the scene: every photon in every node.
    check(&mut ctx, &q, &p, &BfsParams::new(5.0));
    // All queries at one point.
    let same: Vec<Query> = q
        .iter()
        .map(|x| Query {
            position: [0.5, 0.5, 0.5],
            ..*x
        })
        .collect();
    check(&mut ctx, &same, &p, &BfsParams::new(0.05));
    // No photons.
    let none = bfs::search(&mut ctx, &q, &[], &BfsParams::new(0.05), None).expect("search");
    assert!(none.hits.iter().all(|&h| h == 0) && none.radiance.iter().all(|r| *r == [0.0; 3]));
    assert_no_validation_messages(&ctx);
    // A memory budget that forces batching (and, at the root, leaves).
    let free = check(&mut ctx, &q, &p, &BfsParams::new(0.02));
    for budget in [free.peak_bytes * 2 / 3, free.peak_bytes / 3, 1] {
        let params = BfsParams {
            search: SearchParams::new(0.02),
            memory_budget: Some(budget),
        };
        let out = check(&mut ctx, &q, &p, &params);
        assert!(
            out.batches + out.forced_leaves > 0,
            "budget {budget} did not batch"
        );
    }
}

#[test]
fn the_default_scene_renders_the_same_with_both_backends() {
    let mut scene = simppm::Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 64, 64);
    let render = |backend| {
        let settings = simppm::RenderSettings {
            photons: 20_000,
            backend,
            ..simppm::RenderSettings::default()
        };
        let mut r = simppm::Renderer::new(&scene, settings).expect("settings");
        let name = r.search_backend();
        for _ in 0..3 {
            r.render_pass().expect("pass");
        }
        (name, r.film().image())
    };
    let (cpu_name, cpu) = render(simppm::BackendChoice::Cpu);
    let (gpu_name, gpu) = render(simppm::BackendChoice::Vulkan);
    assert!(cpu_name.starts_with("cpu"), "{cpu_name}");
    assert!(
        gpu_name.starts_with("vulkan"),
        "the Vulkan backend fell back: {gpu_name}"
    );
    // Tolerance: 1e-5 relative per pixel and channel (the searches sum the
    // same photons in the same order, so in practice they agree exactly).
    let mut exact = true;
    for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
        for k in 0..3 {
            let tol = 1e-5 * a[k].abs().max(1e-3);
            assert!(
                (a[k] - b[k]).abs() <= tol,
                "pixel {i} channel {k}: cpu {} vulkan {}",
                a[k],
                b[k]
            );
            exact &= a[k].to_bits() == b[k].to_bits();
        }
    }
    assert!(simppm::render::Integrator::Ppm == simppm::RenderSettings::default().integrator);
    if !exact {
        eprintln!("note: the images agree within tolerance but not bit for bit");
    }
}

/// The acceptance rule (`simppm_scheduler::accepts`) in every search form: a
/// query on the front face of a box gathers the photon beside it on the same
/// face and one on a face tilted by 50°, but neither the photon on the
/// perpendicular top face within the radius (which arrives on the query's
/// front, so only the normal rule rejects it), nor one too deep for the
/// query's depth limit, nor one arriving from behind. Recursive, brute force,
/// the CPU breadth-first twins, Vulkan, the hashed grid and the kd-tree all
/// return the same radiance. Many copies of the configuration, spread out,
/// make the hierarchical forms split and replicate.
#[test]
fn the_normal_rule_holds_in_every_search_form() {
    let r = 0.1f32;
    let tilt = 50f32.to_radians();
    let up = [0.0, 0.8, 0.6f32];
    let mut queries = Vec::new();
    let mut photons = Vec::new();
    for i in 0..2000u32 {
        let o = [(i % 40) as f32, (i / 40) as f32, 0.0];
        let at = |d: [f32; 3]| [o[0] + d[0], o[1] + d[1], o[2] + d[2]];
        queries.push(Query::new(at([0.0, 0.0, 0.0]), [0.0, 0.0, 1.0], i, [1.0; 3]).with_depth_limit(2));
        // Same face, accepted.
        photons.push(Photon::new(
            at([0.03, 0.0, 0.0]),
            [0.0, 0.0, 1.0],
            up,
            [1.0; 3],
            1,
        ));
        // Perpendicular top face just above the edge, within r, facing the query: rejected.
        photons.push(Photon::new(
            at([0.0, 0.02, -0.02]),
            [0.0, 1.0, 0.0],
            up,
            [100.0; 3],
            1,
        ));
        // Tilted by 50°, within the 60° cone: accepted.
        photons.push(Photon::new(
            at([-0.03, 0.0, 0.0]),
            [tilt.sin(), 0.0, tilt.cos()],
            up,
            [2.0; 3],
            2,
        ));
        // Tilted by 70°: rejected.
        photons.push(Photon::new(
            at([0.0, -0.03, 0.0]),
            [0.0, -(70f32.to_radians().sin()), 70f32.to_radians().cos()],
            up,
            [1000.0; 3],
            0,
        ));
        // Same face but deeper than the query's limit: rejected.
        photons.push(Photon::new(
            at([0.0, 0.03, 0.0]),
            [0.0, 0.0, 1.0],
            up,
            [10_000.0; 3],
            3,
        ));
        // Same face, arriving from behind: rejected.
        photons.push(Photon::new(
            at([0.02, 0.02, 0.0]),
            [0.0, 0.0, 1.0],
            [0.0, 0.6, -0.8],
            [1e5; 3],
            0,
        ));
    }
    let want = 3.0 * simppm_scheduler::kernel_normalization(r);
    let close = |name: &str, got: &[[f32; 3]]| {
        assert_eq!(got.len(), queries.len(), "{name}");
        for (i, v) in got.iter().enumerate() {
            for c in v {
                assert!(
                    (c - want).abs() <= 1e-5 * want,
                    "{name}: query {i} gathered {c}, expected {want}"
                );
            }
        }
    };
    let params = SearchParams::new(r);
    let (recursive, stats) = simppm_scheduler::radiance(&queries, &photons, &params);
    assert_eq!(
        stats.pairs_in_range,
        6 * 2000,
        "every photon is in range of its query"
    );
    close("recursive", &recursive);
    close(
        "brute force",
        &simppm_scheduler::brute_force_radiance(&queries, &photons, r),
    );
    let bfs_params = BfsParams::new(r);
    let cpu =
        bfs::search(&mut CpuBackend::default(), &queries, &photons, &bfs_params, None).expect("bfs-cpu");
    close("bfs-cpu", &cpu.radiance);
    let mut ctx = context();
    let gpu = bfs::search(&mut ctx, &queries, &photons, &bfs_params, None).expect("vulkan");
    assert_no_validation_messages(&ctx);
    close("vulkan", &gpu.radiance);
    assert_eq!(gpu.radiance, cpu.radiance, "vulkan and its twins bit for bit");
    assert_eq!(
        gpu.radiance, recursive,
        "vulkan and the recursive search bit for bit"
    );
    close(
        "grid",
        &simppm_scheduler::peers::grid_radiance(&queries, &photons, r).radiance,
    );
    close(
        "kd-tree",
        &simppm_scheduler::peers::kdtree_radiance(&queries, &photons, r).radiance,
    );
}
