//! Conformance of the breadth-first search on Vulkan (lavapipe here)
//! against brute force, the recursive CPU search and the CPU breadth-first
//! backend (the level kernels' twins), level by level, with the validation
//! layer and synchronization validation on: any message fails the test.
//!
//! These tests fail, never skip, when no Vulkan device can be opened.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use simppm_scheduler::{self as bfs, BfsOutput, BfsParams, CpuBackend, Snapshot};
use simppm_search::twins::bfs::leaf;
use simppm_search::{Photon, Query, SearchParams};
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
            Query::new(
                point(&mut rng, clustered),
                n,
                i as u32,
                [rng.random(), 0.5, 0.25],
                0.0,
            )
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

/// One buffer of one step, as the observer saw it.
struct Level {
    step: u32,
    name: &'static str,
    words: Vec<u32>,
    query_base: usize,
    photon_base: usize,
}

type Levels = Vec<Level>;

fn observe(levels: &mut Levels) -> impl FnMut(Snapshot<'_>) + '_ {
    |s: Snapshot<'_>| {
        levels.push(Level {
            step: s.step,
            name: s.name,
            words: s.words.to_vec(),
            query_base: s.query_base,
            photon_base: s.photon_base,
        })
    }
}

/// The same search on the CPU twins and on Vulkan, both scheduled as for a
/// device that binds at most `max_binding` bytes (the device's own limit
/// when `None`), every level's buffers recorded.
fn run_both(
    backend: &mut VulkanSearch,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
    max_binding: Option<u64>,
) -> (BfsOutput, Levels, Levels) {
    let device = u64::from(backend.context().info().max_storage_buffer_range);
    let mut cpu_levels = Vec::new();
    let mut gpu_levels = Vec::new();
    let mut twins = CpuBackend {
        budget: None,
        max_binding_bytes: Some(max_binding.unwrap_or(device).min(device)),
    };
    let cpu = bfs::search_observed(
        &mut twins,
        queries,
        photons,
        params,
        &mut observe(&mut cpu_levels),
    )
    .expect("cpu search");
    backend.set_max_binding_bytes(max_binding);
    let gpu = bfs::search_observed(
        &mut *backend,
        queries,
        photons,
        params,
        &mut observe(&mut gpu_levels),
    );
    backend.set_max_binding_bytes(None);
    let gpu = gpu.expect("vulkan search");
    assert_no_validation_messages(backend);
    assert_eq!(
        (gpu.levels, gpu.batches, gpu.forced_leaves, gpu.groups),
        (cpu.levels, cpu.batches, cpu.forced_leaves, cpu.groups),
        "levels, batches, forced leaves and groups"
    );
    assert_eq!(gpu.stats, cpu.stats);
    assert!(
        gpu.hits == cpu.hits,
        "per-query pair counts differ from the twins'"
    );
    (gpu, cpu_levels, gpu_levels)
}

/// Every buffer of every level, bit for bit: integer buffers must match
/// exactly, and so do the float ones (boxes, positions), because the kernels
/// repeat the twins' operations in order with `precise`. A mismatch names
/// the first step and buffer that differ and where.
fn assert_levels_equal(cpu: &Levels, gpu: &Levels) {
    for (want, got) in cpu.iter().zip(gpu) {
        assert_eq!(
            (want.step, want.name),
            (got.step, got.name),
            "the schedules part: step {} buffer {} against step {} buffer {}",
            want.step,
            want.name,
            got.step,
            got.name
        );
        if want.words != got.words {
            let first = want.words.iter().zip(&got.words).position(|(a, b)| a != b);
            panic!(
                "step {} (query group at {}, photon group at {}): buffer {} differs first ({} vs {} words, \
                 first different word {first:?}: twin {:?}, vulkan {:?})",
                want.step,
                want.query_base,
                want.photon_base,
                want.name,
                want.words.len(),
                got.words.len(),
                first.map(|i| want.words[i]),
                first.and_then(|i| got.words.get(i).copied()),
            );
        }
    }
    assert_eq!(cpu.len(), gpu.len(), "different number of level buffers");
}

/// The pairs the search found, rebuilt from the leaves the GPU produced
/// (test mode): each query's leaf photons within its radius, ascending, over
/// every photon group.
fn pairs_from_leaves(levels: &Levels, queries: &[Query], photons: &[Photon]) -> Vec<Vec<u32>> {
    let mut pairs = vec![Vec::new(); queries.len()];
    let mut seen = std::collections::HashSet::new();
    let steps = levels.iter().map(|l| l.step).max().unwrap_or(0);
    for step in 1..=steps {
        let find =
            |name: &str| -> Option<&Level> { levels.iter().find(|l| l.step == step && l.name == name) };
        let (Some(leaves), Some(qp), Some(lpe)) = (
            find("leaves"),
            find("partitioned query elements"),
            find("leaf photon elements"),
        ) else {
            panic!("step {step} lacks its leaves");
        };
        let (qb, pb) = (leaves.query_base, leaves.photon_base);
        for l in leaves.words.chunks_exact(leaf::WORDS) {
            let (q_off, q_cnt, p_off, p_cnt) = (
                l[leaf::Q_OFF] as usize,
                l[leaf::Q_CNT] as usize,
                l[leaf::P_OFF] as usize,
                l[leaf::P_CNT] as usize,
            );
            for e in q_off..q_off + q_cnt {
                let qi = qb + qp.words[4 * e + 3] as usize;
                assert!(
                    seen.insert((qi, pb)),
                    "query {qi} reached two leaves of one photon group"
                );
                let q = &queries[qi];
                pairs[qi].extend(
                    (p_off..p_off + p_cnt)
                        .map(|e| (pb + lpe.words[4 * e + 3] as usize) as u32)
                        .filter(|&p| simppm_search::in_range(q, &photons[p as usize])),
                );
            }
        }
    }
    pairs
}

fn check(ctx: &mut VulkanSearch, queries: &[Query], photons: &[Photon], params: &BfsParams) -> BfsOutput {
    check_with(ctx, queries, photons, params, None)
}

/// [`check_exact_with`], every query given the params' radius (one radius
/// for the pass).
fn check_with(
    ctx: &mut VulkanSearch,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
    max_binding: Option<u64>,
) -> BfsOutput {
    let queries: Vec<Query> = queries
        .iter()
        .map(|q| q.with_radius(params.search.radius))
        .collect();
    check_exact_with(ctx, &queries, photons, params, max_binding)
}

/// Vulkan against the twins level by level, the pairs against brute force,
/// the radiance against the recursive search bit for bit, each query with
/// the radius it carries.
fn check_exact_with(
    ctx: &mut VulkanSearch,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
    max_binding: Option<u64>,
) -> BfsOutput {
    let (gpu, cpu_levels, gpu_levels) = run_both(ctx, queries, photons, params, max_binding);
    assert_levels_equal(&cpu_levels, &gpu_levels);
    let want = simppm_search::brute_force_pairs(queries, photons);
    let counts: Vec<u32> = want.iter().map(|p| p.len() as u32).collect();
    assert!(
        gpu.hits == counts,
        "per-query pair counts differ from brute force"
    );
    let from_leaves = pairs_from_leaves(&gpu_levels, queries, photons);
    for (i, (a, b)) in from_leaves.iter().zip(&want).enumerate() {
        assert!(a == b, "query {i}: pairs differ from brute force");
    }
    // The recursive search sums the same photons in the same order and
    // multiplies the same way: bit for bit.
    let (recursive, _) = simppm_search::radiance(queries, photons, &params.search);
    if let Some(i) = (0..queries.len()).find(|&i| gpu.radiance[i] != recursive[i]) {
        panic!(
            "query {i}: radiance {:?} differs from the recursive search's {:?}",
            gpu.radiance[i], recursive[i]
        );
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

/// Each query with its own radius, log-uniform over 100× (r/10 to 10r), on
/// random and clustered sets, also in photon groups: level by level against
/// the twins, bit for bit against the recursive search and brute force.
#[test]
fn per_query_radii_match_brute_force_and_the_cpu_levels() {
    let mut ctx = context();
    let mut rng = Pcg64::seed_from_u64(77);
    for (seed, clustered, nq, np, r, binding) in [
        (21, false, 1000, 4000, 0.02f32, None),
        (22, true, 5000, 20000, 0.005, None),
        (23, true, 3000, 30000, 0.01, Some(64u64 << 10)),
    ] {
        let (q, p) = sets(seed, nq, np, clustered);
        let q: Vec<Query> = q
            .iter()
            .map(|x| x.with_radius(r * 10f32.powf(rng.random_range(-1.0..1.0))))
            .collect();
        let largest = q.iter().fold(0.0f32, |m, x| m.max(x.radius));
        let out = check_exact_with(&mut ctx, &q, &p, &BfsParams::new(largest), binding);
        assert!(out.stats.pairs_in_range > 0);
    }
}

/// The pairs each query lists (what vertex merging weighs on the host) on
/// Vulkan are brute force's, in ascending photon order, and the twins':
/// random and clustered sets with per-query radii spanning two orders of
/// magnitude, on a device that binds little (photon groups, queries cut
/// into runs that fit a binding), and one query whose pairs exceed a
/// binding (listed in windows).
#[test]
fn the_pairs_listed_on_vulkan_are_brute_forces() {
    let mut ctx = context();
    let mut rng = Pcg64::seed_from_u64(78);
    let (q, p) = sets(31, 2000, 8000, true);
    let spread: Vec<Query> = q
        .iter()
        .map(|x| x.with_radius(0.01 * 10f32.powf(rng.random_range(-1.0..1.0))))
        .collect();
    let one = vec![q[0].with_radius(1.5)];
    for (queries, binding) in [
        (&spread, None),
        (&spread, Some(32u64 << 10)),
        (&one, Some(16 << 10)),
    ] {
        let largest = queries.iter().fold(0.0f32, |m, x| m.max(x.radius));
        let params = BfsParams::new(largest);
        ctx.set_max_binding_bytes(binding);
        let gpu = bfs::search_pairs(&mut ctx, queries, &p, &params);
        ctx.set_max_binding_bytes(None);
        let gpu = gpu.expect("vulkan listing");
        assert_no_validation_messages(&ctx);
        let mut twins = CpuBackend {
            budget: None,
            max_binding_bytes: binding,
        };
        let cpu = bfs::search_pairs(&mut twins, queries, &p, &params).expect("cpu listing");
        assert!(gpu == cpu, "the Vulkan listing differs from the twins'");
        let want = simppm_search::brute_force_pairs(queries, &p);
        for (i, w) in want.iter().enumerate() {
            let (a, b) = (gpu.offsets[i] as usize, gpu.offsets[i + 1] as usize);
            assert!(
                gpu.photons[a..b] == w[..],
                "query {i}: pairs differ from brute force"
            );
        }
        assert!(!gpu.photons.is_empty());
        if queries.len() == 1 {
            let words = binding.map_or(u64::MAX, |b| b / 4);
            assert!(
                gpu.photons.len() as u64 > words,
                "the one query's pairs fit a binding"
            );
        }
    }
}

/// Real passes of every built-in scene (at 48 × 48) at three photon counts
/// (×1, ×4, ×16) and at passes 1 and 1024 (the radius shrunk), level by level
/// against the twins; the largest also as on a device that binds 256 KiB,
/// so that the photons are searched in groups as spot-room's millions are
/// on lavapipe's 128 MiB bindings.
#[test]
fn dumped_real_passes_of_every_built_in_scene() {
    let mut ctx = context();
    for name in simppm::scene::BUILTIN_SCENES {
        let mut scene = simppm::Scene::builtin(name).expect("built-in scene");
        let c = scene.camera.clone();
        scene.camera =
            simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 48, 48);
        for scale in [1usize, 4, 16] {
            let settings = simppm::RenderSettings {
                photons: 2_500 * scale,
                ..simppm::RenderSettings::default()
            };
            let renderer = simppm::Renderer::new(&scene, settings).expect("settings");
            for pass in [1, 1024] {
                let dump = renderer.pass_inputs(pass);
                let params = BfsParams::new(dump.radius);
                check(&mut ctx, &dump.queries, &dump.photons, &params);
                if scale == 16 {
                    let out = check_with(&mut ctx, &dump.queries, &dump.photons, &params, Some(256 << 10));
                    assert!(
                        out.groups > 0,
                        "{name}: {} photons fit 256 KiB",
                        dump.photons.len()
                    );
                }
            }
        }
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
    let none = bfs::search(&mut ctx, &q, &[], &BfsParams::new(0.05)).expect("search");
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

/// `scene` seen at 48 × 48.
fn at_48(mut scene: simppm::Scene) -> simppm::Scene {
    let c = scene.camera.clone();
    scene.camera = simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 48, 48);
    scene
}

/// Three passes of `scene` with 20 000 photon paths on
/// `backend`, every pass checked to have run on the search `want` (a
/// fallback to the CPU would compare the CPU with itself): the image, and
/// the passes' glossy query locations that had glossy photons to search.
fn render_three_passes(
    scene: &simppm::Scene,
    settings: &simppm::RenderSettings,
    backend: simppm::BackendChoice,
    want: simppm::SearchForm,
    name: &str,
) -> (Vec<[f32; 3]>, usize) {
    let settings = simppm::RenderSettings {
        photons: 20_000,
        backend,
        ..settings.clone()
    };
    let mut r = simppm::Renderer::new(scene, settings).expect("settings");
    let mut glossy = 0;
    for _ in 0..3 {
        let report = r.render_pass().expect("pass");
        assert_eq!(
            report.search_form,
            Some(want),
            "{name}: pass {} ran on the wrong search ({:?})",
            report.pass,
            report.notices
        );
        glossy += report.glossy_queries.min(report.glossy_photons);
    }
    (r.film().image(), glossy)
}

/// Every built-in scene renders the same image bytes with both backends,
/// and every pass of the Vulkan render ran on Vulkan (whatever the
/// environment: a fallback to the CPU would compare the CPU with itself).
#[test]
fn every_built_in_scene_renders_the_same_with_both_backends() {
    for name in simppm::scene::BUILTIN_SCENES {
        let scene = at_48(simppm::Scene::builtin(name).expect("built-in scene"));
        let render = |backend, want| {
            render_three_passes(&scene, &simppm::RenderSettings::default(), backend, want, name).0
        };
        let cpu = render(simppm::BackendChoice::Cpu, simppm::SearchForm::Cpu);
        let gpu = render(simppm::BackendChoice::Vulkan, simppm::SearchForm::Vulkan);
        // The searches sum the same photons in the same order: bit for bit.
        for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
            assert!(
                a.map(f32::to_bits) == b.map(f32::to_bits),
                "{name}: pixel {i}: cpu {a:?} vulkan {b:?}"
            );
        }
    }
}

/// Vertex connection and merging renders the same image bytes with both
/// backends (its merging pairs listed by the breadth-first search on
/// Vulkan and weighed on the host, summed in the CPU search's order) on
/// every built-in scene and glass-spot (a spot light through glass: merging
/// carries its caustic seen through the sphere), over its pilot passes
/// (every technique, whose merges ran on Vulkan) and the passes with the
/// masks chosen from them.
#[test]
fn vcm_renders_the_same_with_both_backends() {
    let mut scenes: Vec<(String, simppm::Scene)> = simppm::scene::BUILTIN_SCENES
        .iter()
        .map(|name| {
            (
                name.to_string(),
                simppm::Scene::builtin(name).expect("built-in scene"),
            )
        })
        .collect();
    let spot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-spot/glass-spot.toml");
    scenes.push((
        "glass-spot".into(),
        simppm::Scene::load(&spot).expect("glass-spot loads"),
    ));
    for (name, scene) in scenes {
        let scene = at_48(scene);
        let render = |backend| {
            let settings = simppm::RenderSettings {
                integrator: simppm::Integrator::Vcm,
                photons: 2304,
                pilot_passes: 2,
                backend,
                ..simppm::RenderSettings::default()
            };
            let mut r = simppm::Renderer::new(&scene, settings).expect("settings");
            // The pilot, the probe (where there is one) and masked passes.
            let passes = 2 + simppm::integrators::vcm::efficiency::PROBE_PASSES + 2;
            let forms: Vec<_> = (0..passes)
                .map(|_| r.render_pass().expect("pass").search_form)
                .collect();
            (r.film().image(), forms, r.fell_back())
        };
        let (cpu, _, _) = render(simppm::BackendChoice::Cpu);
        let (gpu, forms, fell_back) = render(simppm::BackendChoice::Vulkan);
        // Passes that merged nothing (every pixel path-traced) ran no
        // search: no fallback to report.
        assert!(!fell_back, "{name}: a fallback to the CPU reported ({forms:?})");
        assert_eq!(
            forms[..2],
            [Some(simppm::SearchForm::Vulkan); 2],
            "{name}: the pilot passes' merges ran on the CPU"
        );
        for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
            assert!(
                a.map(f32::to_bits) == b.map(f32::to_bits),
                "{name}: pixel {i}: cpu {a:?} vulkan {b:?}"
            );
        }
    }
}

/// A vertex connection and merging pass that merges nothing (every pixel
/// path-traced) reports no search, so that a render on Vulkan whose
/// pixels all went to the path tracer reports no fallback to the CPU; one
/// that merges reports the Vulkan search.
#[test]
fn vcm_passes_that_merge_nothing_report_no_search() {
    use simppm::integrators::vcm::mis::Mask;
    use simppm::integrators::vcm::{vcm_pass_on, VcmSettings};
    let scene = at_48(simppm::Scene::builtin("cornell-box").expect("built-in scene"));
    let mut engine = simppm::SearchEngine::open(simppm::BackendChoice::Vulkan, None).expect("vulkan");
    assert!(engine.is_vulkan(), "{:?}", engine.take_notices());
    let settings = VcmSettings {
        seed: 1,
        max_depth: 16,
        radius: 0.02,
        light_paths: scene.camera.pixels(),
        only: None,
    };
    let n = scene.camera.pixels();
    let none = vcm_pass_on(&scene, 1, &settings, Some(&vec![Mask::NONE; n]), &mut engine).expect("pass");
    assert_eq!(none.search_form, None);
    let all = vcm_pass_on(&scene, 1, &settings, Some(&vec![Mask::ALL; n]), &mut engine).expect("pass");
    assert_eq!(all.search_form, Some(simppm::SearchForm::Vulkan));
}

/// The hybrid integrator's caustic searches (diffuse and glossy lists)
/// give the same image bytes with both backends (within rounding on a GPU:
/// [`divides_exactly`]) on the example scenes with mirrors or smooth glass
/// (metal-caustic gathers on its rough metal floor: the glossy list),
/// every pass of the Vulkan render on Vulkan.
#[test]
fn the_hybrid_renders_the_same_with_both_backends() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let exact = divides_exactly(&context());
    let mut checked = Vec::new();
    let mut glossy_searched = 0;
    for name in ["cornell-glass", "glass-spot", "metal-caustic"] {
        let file = root.join(name).join(format!("{name}.toml"));
        let scene = at_48(simppm::Scene::load(&file).expect("scene"));
        assert!(
            scene.materials.iter().any(|m| m.is_specular()),
            "{name}: no mirrors or glass, so no caustics to search"
        );
        let settings = simppm::RenderSettings {
            integrator: simppm::Integrator::Hybrid,
            ..simppm::RenderSettings::default()
        };
        let render = |backend, want| render_three_passes(&scene, &settings, backend, want, name);
        let (cpu, glossy) = render(simppm::BackendChoice::Cpu, simppm::SearchForm::Cpu);
        let (gpu, _) = render(simppm::BackendChoice::Vulkan, simppm::SearchForm::Vulkan);
        glossy_searched += glossy;
        for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
            // Glossy queries' BSDF sums agree within rounding on a GPU whose
            // division is not correctly rounded (`divides_exactly`).
            assert!(
                a.map(f32::to_bits) == b.map(f32::to_bits) || !exact && within_rounding(*a, *b),
                "{name}: pixel {i}: cpu {a:?} vulkan {b:?}"
            );
        }
        checked.push(name);
    }
    assert_eq!(checked.len(), 3);
    assert!(glossy_searched > 0, "no glossy query found glossy photons");
}

/// The acceptance rule (`simppm_search::accepts`) in every search form: a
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
        queries.push(Query::new(at([0.0, 0.0, 0.0]), [0.0, 0.0, 1.0], i, [1.0; 3], r).with_depth_limit(2));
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
    let want = 3.0 * simppm_search::kernel_normalization(r);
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
    let (recursive, stats) = simppm_search::radiance(&queries, &photons, &params);
    assert_eq!(
        stats.pairs_in_range,
        6 * 2000,
        "every photon is in range of its query"
    );
    close("recursive", &recursive);
    close(
        "brute force",
        &simppm_search::brute_force_radiance(&queries, &photons),
    );
    let bfs_params = BfsParams::new(r);
    let cpu = bfs::search(&mut CpuBackend::default(), &queries, &photons, &bfs_params).expect("bfs-cpu");
    close("bfs-cpu", &cpu.radiance);
    let mut ctx = context();
    let gpu = bfs::search(&mut ctx, &queries, &photons, &bfs_params).expect("vulkan");
    assert_no_validation_messages(&ctx);
    close("vulkan", &gpu.radiance);
    assert_eq!(gpu.radiance, cpu.radiance, "vulkan and its twins bit for bit");
    assert_eq!(
        gpu.radiance, recursive,
        "vulkan and the recursive search bit for bit"
    );
    close(
        "grid",
        &simppm_search::peers::grid_radiance(&queries, &photons).radiance,
    );
    close(
        "kd-tree",
        &simppm_search::peers::kdtree_radiance(&queries, &photons).radiance,
    );
}

/// Where the Vulkan search once dropped photons (spot-room: very dense
/// photons under a tiny lamp) and around it, at sizes lavapipe runs in
/// seconds: a device that binds little (16 KiB to 256 KiB) makes the schedule
/// search in query and photon groups, batch wide frontiers and replicate
/// dense nodes, exactly as a 128 MiB binding does at spot-room's millions of
/// photons. Level by level against the twins, pairs against brute force,
/// radiance against the recursive search bit for bit.
#[test]
fn small_bindings_group_and_batch_with_the_same_answer() {
    let mut ctx = context();
    let (q, p) = sets(11, 3000, 10_000, true);
    // A dense spot: a quarter of the photons within 1e-4 of one point.
    let mut spot = p.clone();
    for (i, ph) in spot.iter_mut().enumerate().take(2500) {
        ph.position = [0.1 + 1e-5 * (i % 11) as f32, 0.2, 0.3];
    }
    // 256 KiB: photon groups; 40 KiB: two query groups and eight photon groups.
    for (photons, r) in [(&p, 0.02f32), (&spot, 0.01), (&spot, 0.2)] {
        for bytes in [256u64 << 10, 40 << 10] {
            let out = check_with(&mut ctx, &q, photons, &BfsParams::new(r), Some(bytes));
            assert!(out.groups > 0, "{bytes} bytes: the inputs fit one binding");
        }
    }
    // All photons within one radius; one query among them all; many
    // queries on one point.
    let within: Vec<Photon> = p
        .iter()
        .enumerate()
        .map(|(i, ph)| Photon {
            position: [0.5 + 1e-6 * (i % 97) as f32, 0.5, 0.5],
            ..*ph
        })
        .collect();
    check_with(
        &mut ctx,
        &q[..500],
        &within,
        &BfsParams::new(0.05),
        Some(64 << 10),
    );
    check_with(&mut ctx, &q[..1], &p, &BfsParams::new(0.3), Some(16 << 10));
    let same: Vec<Query> = q
        .iter()
        .map(|x| Query {
            position: [0.1, 0.2, 0.3],
            ..*x
        })
        .collect();
    check_with(&mut ctx, &same, &spot, &BfsParams::new(0.01), Some(32 << 10));
}

/// Random clustered passes (seeded): sizes, radius, spot widths and
/// densities, binding limits and memory budgets drawn at random; on a
/// mismatch the assertion names the case, the first step and the buffer
/// that differ.
#[test]
fn random_clustered_passes_agree_level_by_level() {
    let mut ctx = context();
    let mut rng = Pcg64::seed_from_u64(0x5eed);
    let cases = 200;
    for case in 0..cases {
        let nq = rng.random_range(1..1500usize);
        let np = rng.random_range(1..5000usize);
        let (mut q, mut p) = sets(1000 + case, nq, np, rng.random_bool(0.7));
        // Squeeze a random share of photons and queries into one spot.
        let centre = [rng.random::<f32>(), rng.random(), rng.random()];
        let width = [1e-5f32, 1e-3, 0.02][rng.random_range(0..3)];
        let share = rng.random_range(0.0..0.9f64);
        let squeeze = |x: &mut [f32; 3], rng: &mut Pcg64| {
            if rng.random_bool(share) {
                *x = [0, 1, 2].map(|k| centre[k] + width * rng.random_range(-1.0..1.0f32));
            }
        };
        for ph in &mut p {
            squeeze(&mut ph.position, &mut rng);
        }
        for x in &mut q {
            squeeze(&mut x.position, &mut rng);
        }
        let r0 = [1e-3f32, 0.01, 0.05, 0.3][rng.random_range(0..4)];
        // Half the passes: each query its own radius, over 100× around r0.
        let spread = rng.random_bool(0.5);
        for x in &mut q {
            x.radius = if spread {
                r0 * 10f32.powf(rng.random_range(-1.0..1.0))
            } else {
                r0
            };
        }
        let r = q.iter().fold(0.0f32, |m, x| m.max(x.radius));
        let binding = [None, Some(24u64 << 10), Some(64 << 10)][rng.random_range(0..3)];
        let budget = [None, Some(200_000u64), Some(1)][rng.random_range(0..3)];
        let params = BfsParams {
            search: SearchParams::new(r),
            memory_budget: budget,
        };
        // Fast first: the final answers of both backends (and brute force's
        // pair counts); only on a mismatch the level-by-level comparison,
        // which names the first buffer that differs.
        let device = u64::from(ctx.context().info().max_storage_buffer_range);
        let mut twins = CpuBackend {
            budget: None,
            max_binding_bytes: Some(binding.unwrap_or(device)),
        };
        let cpu = bfs::search(&mut twins, &q, &p, &params).expect("twins");
        ctx.set_max_binding_bytes(binding);
        let gpu = bfs::search(&mut ctx, &q, &p, &params).expect("vulkan");
        ctx.set_max_binding_bytes(None);
        assert_no_validation_messages(&ctx);
        let counts: Vec<u32> = simppm_search::brute_force_pairs(&q, &p)
            .iter()
            .map(|v| v.len() as u32)
            .collect();
        let (recursive, _) = simppm_search::radiance(&q, &p, &params.search);
        let agree = gpu == cpu && gpu.hits == counts && gpu.radiance == recursive;
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            if !agree {
                check_exact_with(&mut ctx, &q, &p, &params, binding);
                panic!("the final answers differ, but no level does");
            }
        }));
        if let Err(e) = outcome {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!(
                "case {case} ({nq} queries, {np} photons, r {r} (spread {spread}), spot width {width} share {share:.2}, \
                 binding {binding:?}, budget {budget:?}): {msg}"
            );
        }
    }
}

/// Diagnosis of a dumped pass (`SIMPPM_DUMP=file cargo test --release
/// --test vulkan_search -- --ignored dump_levels`): Vulkan against the twins,
/// level by level, on inputs too large to keep every buffer (each is hashed);
/// names the first step and buffer that differ.
#[test]
#[ignore = "needs SIMPPM_DUMP; minutes on lavapipe for millions of photons"]
fn dump_levels() {
    use std::hash::{Hash, Hasher};
    let path = std::env::var("SIMPPM_DUMP").expect("SIMPPM_DUMP names a pass dump");
    let dump = simppm_search::dump::PassDump::read(std::path::Path::new(&path)).expect("dump");
    let mut ctx = context();
    let device = u64::from(ctx.context().info().max_storage_buffer_range);
    let params = BfsParams::new(dump.radius);
    let hash = |w: &[u32]| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        w.hash(&mut h);
        h.finish()
    };
    let mut cpu = Vec::new();
    let mut twins = CpuBackend {
        budget: None,
        max_binding_bytes: Some(device),
    };
    let a = bfs::search_observed(
        &mut twins,
        &dump.queries,
        &dump.photons,
        &params,
        &mut |s: Snapshot<'_>| cpu.push((s.step, s.name, hash(s.words), s.words.len())),
    )
    .expect("twins");
    let mut i = 0usize;
    let mut first = None;
    let b = bfs::search_observed(
        &mut ctx,
        &dump.queries,
        &dump.photons,
        &params,
        &mut |s: Snapshot<'_>| {
            let want = cpu.get(i).copied();
            if first.is_none() && want != Some((s.step, s.name, hash(s.words), s.words.len())) {
                first = Some(format!("step {} {}: twin {want:?}", s.step, s.name));
            }
            i += 1;
        },
    )
    .expect("vulkan");
    eprintln!(
        "pairs: twins {} vulkan {}; levels {} {}, batches {} {}, forced {} {}, groups {} {}",
        a.stats.pairs_in_range,
        b.stats.pairs_in_range,
        a.levels,
        b.levels,
        a.batches,
        b.batches,
        a.forced_leaves,
        b.forced_leaves,
        a.groups,
        b.groups
    );
    assert!(first.is_none(), "first difference: {}", first.unwrap_or_default());
}

/// Diagnosis, second part: the leaves of one step (`SIMPPM_STEP`) whose
/// queries' radiance differs.
#[test]
#[ignore = "needs SIMPPM_DUMP and SIMPPM_STEP"]
fn dump_step() {
    let path = std::env::var("SIMPPM_DUMP").expect("SIMPPM_DUMP names a pass dump");
    let step: u32 = std::env::var("SIMPPM_STEP")
        .expect("SIMPPM_STEP")
        .parse()
        .expect("step");
    let dump = simppm_search::dump::PassDump::read(std::path::Path::new(&path)).expect("dump");
    let mut ctx = context();
    let device = u64::from(ctx.context().info().max_storage_buffer_range);
    let params = BfsParams::new(dump.radius);
    let mut cpu = Levels::new();
    let mut gpu = Levels::new();
    let keep = |levels: &mut Levels, s: Snapshot<'_>| {
        if s.step == step || (s.step + 1 == step && s.name == "hits") {
            levels.push(Level {
                step: s.step,
                name: s.name,
                words: s.words.to_vec(),
                query_base: s.query_base,
                photon_base: s.photon_base,
            });
        }
    };
    let mut twins = CpuBackend {
        budget: None,
        max_binding_bytes: Some(device),
    };
    bfs::search_observed(&mut twins, &dump.queries, &dump.photons, &params, &mut |s| {
        keep(&mut cpu, s)
    })
    .expect("twins");
    bfs::search_observed(&mut ctx, &dump.queries, &dump.photons, &params, &mut |s| {
        keep(&mut gpu, s)
    })
    .expect("vulkan");
    let find = |l: &Levels, name: &str| {
        l.iter()
            .rev()
            .find(|x| x.name == name && x.step == step)
            .map(|x| x.words.clone())
            .expect(name)
    };
    let (leaves, qp) = (find(&cpu, "leaves"), find(&cpu, "partitioned query elements"));
    let (h_cpu, h_gpu) = (find(&cpu, "hits"), find(&gpu, "hits"));
    let mut shown = 0;
    let leaves_n = leaves.len() / leaf::WORDS;
    eprintln!("step {step}: {leaves_n} leaves, {} hits words", h_cpu.len());
    for (li, l) in leaves.chunks_exact(leaf::WORDS).enumerate() {
        let (q_off, q_cnt) = (l[leaf::Q_OFF] as usize, l[leaf::Q_CNT] as usize);
        let bad: Vec<usize> = (q_off..q_off + q_cnt)
            .map(|e| qp[4 * e + 3] as usize)
            .filter(|&qi| h_cpu[qi] != h_gpu[qi])
            .collect();
        if !bad.is_empty() && shown < 20 {
            shown += 1;
            let qi = bad[0];
            eprintln!(
                "leaf {li}: {l:?}: {} of {q_cnt} queries differ, e.g. query {qi}: twin {} vulkan {}",
                bad.len(),
                h_cpu[qi],
                h_gpu[qi]
            );
        }
    }
}

/// The root cause of the spot-room drop: lavapipe ends all loops of a
/// shader invocation after 65 535 iterations, so a query in a leaf of more
/// photons summed only about 63 550 of them. Leaves of up to 4.3 times the
/// photons one radiance dispatch sums (`bfs::RADIANCE_PHOTONS`), every
/// photon within the radius of the four queries.
#[test]
fn leaves_of_more_photons_than_one_dispatch_sums() {
    let mut ctx = context();
    let per = simppm_scheduler::RADIANCE_PHOTONS as usize;
    for np in [per - 1, per, per + 1, 2 * per + 7, 140_000] {
        let (q, p) = sets(3, 4, np, false);
        let q: Vec<Query> = q
            .iter()
            .map(|x| Query {
                position: [0.5, 0.5, 0.5],
                ..*x
            })
            .collect();
        let p: Vec<Photon> = p
            .iter()
            .enumerate()
            .map(|(i, ph)| Photon {
                position: [0.5 + 1e-7 * (i % 13) as f32, 0.5, 0.5],
                ..*ph
            })
            .collect();
        let out = check(&mut ctx, &q, &p, &BfsParams::new(0.01));
        assert_eq!(out.hits, vec![np as u32; 4], "{np} photons");
        assert_eq!(out.stats.leaves, 1);
    }
}

/// A submission that outlives the fence timeout ends in `Error::Hung`, not a
/// wait: the context is then marked hung, later submissions fail at once
/// with a device-lost error, and dropping it returns (the work still
/// running is left alone, its buffers leaked rather than freed under it).
#[test]
fn a_submission_past_the_fence_timeout_is_a_typed_error_not_a_wait() {
    let mut ctx = context();
    let (q, p) = sets(5, 20_000, 200_000, false);
    let q: Vec<Query> = q.iter().map(|x| x.with_radius(0.02)).collect();
    ctx.context()
        .set_fence_timeout(std::time::Duration::from_nanos(1));
    let t = std::time::Instant::now();
    let err = bfs::search(&mut ctx, &q, &p, &BfsParams::new(0.02)).expect_err("a 1 ns timeout");
    assert!(
        matches!(err, simppm_vulkan::Error::Hung { .. }),
        "expected a hang, got: {err}"
    );
    assert!(ctx.context().is_hung());
    let again = bfs::search(&mut ctx, &q, &p, &BfsParams::new(0.02)).expect_err("hung");
    assert!(
        matches!(again, simppm_vulkan::Error::DeviceLost(_)),
        "after a hang: {again}"
    );
    drop(ctx);
    assert!(t.elapsed().as_secs() < 60, "the hang took {:?}", t.elapsed());
}

/// Full-size conformance (`scripts/conformance-full.sh`; minutes on
/// lavapipe, so not in CI): every built-in scene at its own resolution with
/// 200 000 × {1, 4, 16} photon paths, at passes 1 and 1024, Vulkan against
/// the twins level by level (every buffer hashed), then the pair counts and
/// the radiance bits against the recursive search.
#[test]
#[ignore = "minutes on lavapipe: scripts/conformance-full.sh"]
fn full_size_passes_of_every_built_in_scene() {
    use std::hash::{Hash, Hasher};
    let mut ctx = context();
    let device = u64::from(ctx.context().info().max_storage_buffer_range);
    let hash = |w: &[u32]| {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        w.hash(&mut h);
        h.finish()
    };
    for name in simppm::scene::BUILTIN_SCENES {
        let scene = simppm::Scene::builtin(name).expect("built-in scene");
        for scale in [1usize, 4, 16] {
            let settings = simppm::RenderSettings {
                photons: 200_000 * scale,
                ..simppm::RenderSettings::default()
            };
            let renderer = simppm::Renderer::new(&scene, settings).expect("settings");
            for pass in [1, 1024] {
                let dump = renderer.pass_inputs(pass);
                let params = BfsParams::new(dump.radius);
                let mut cpu = Vec::new();
                let mut twins = CpuBackend {
                    budget: None,
                    max_binding_bytes: Some(device),
                };
                let a = bfs::search_observed(
                    &mut twins,
                    &dump.queries,
                    &dump.photons,
                    &params,
                    &mut |s: Snapshot<'_>| cpu.push((s.step, s.name, hash(s.words))),
                )
                .expect("twins");
                let mut i = 0usize;
                let mut first = None;
                let b = bfs::search_observed(
                    &mut ctx,
                    &dump.queries,
                    &dump.photons,
                    &params,
                    &mut |s: Snapshot<'_>| {
                        if first.is_none() && cpu.get(i) != Some(&(s.step, s.name, hash(s.words))) {
                            first = Some(format!("step {} buffer {}", s.step, s.name));
                        }
                        i += 1;
                    },
                )
                .expect("vulkan");
                assert_no_validation_messages(&ctx);
                let (recursive, stats) =
                    simppm_search::radiance(&dump.queries, &dump.photons, &params.search);
                eprintln!(
                    "{name} ×{scale} pass {pass}: {} photons, {} queries, {} pairs (twins {}, recursive {}), \
                     levels {}, batches {}, groups {}",
                    dump.photons.len(),
                    dump.queries.len(),
                    b.stats.pairs_in_range,
                    a.stats.pairs_in_range,
                    stats.pairs_in_range,
                    b.levels,
                    b.batches,
                    b.groups
                );
                assert!(
                    first.is_none(),
                    "{name} ×{scale} pass {pass}: first difference at {}",
                    first.unwrap_or_default()
                );
                assert_eq!(i, cpu.len(), "{name} ×{scale} pass {pass}: buffer count");
                assert_eq!(
                    b.stats.pairs_in_range, stats.pairs_in_range,
                    "{name} ×{scale} pass {pass}: pairs"
                );
                assert!(
                    b.radiance == recursive,
                    "{name} ×{scale} pass {pass}: radiance bits"
                );
                assert!(
                    a.radiance == recursive,
                    "{name} ×{scale} pass {pass}: twins' radiance bits"
                );
            }
        }
    }
}

/// The synthetic extremes at full size (`scripts/conformance-full.sh`): one
/// query among two million photons, a million queries on one point, all of
/// them against brute force's pair counts and the recursive search's bits.
#[test]
#[ignore = "minutes on lavapipe: scripts/conformance-full.sh"]
fn million_scale_clouds() {
    let mut ctx = context();
    let (q, p) = sets(21, 1, 2_000_000, true);
    let (mut many, few) = sets(22, 1_000_000, 300, false);
    for x in &mut many {
        x.position = [0.5, 0.5, 0.5];
    }
    let few: Vec<Photon> = few
        .iter()
        .enumerate()
        .map(|(i, ph)| Photon {
            position: [0.5 + 1e-4 * (i % 17) as f32, 0.5, 0.5 - 1e-4 * (i % 5) as f32],
            ..*ph
        })
        .collect();
    for (name, queries, photons, r) in [
        ("one query among 2M photons", &q, &p, 0.05f32),
        ("1M queries on one point", &many, &few, 0.01),
    ] {
        let params = BfsParams::new(r);
        let queries: &[Query] = &queries.iter().map(|x| x.with_radius(r)).collect::<Vec<_>>();
        let gpu = bfs::search(&mut ctx, queries, photons, &params).expect("vulkan");
        assert_no_validation_messages(&ctx);
        let counts: Vec<u32> = simppm_search::brute_force_pairs(queries, photons)
            .iter()
            .map(|v| v.len() as u32)
            .collect();
        let (recursive, _) = simppm_search::radiance(queries, photons, &params.search);
        eprintln!(
            "{name}: {} pairs, levels {}, groups {}",
            gpu.stats.pairs_in_range, gpu.levels, gpu.groups
        );
        assert!(gpu.hits == counts, "{name}: pair counts differ from brute force");
        assert!(
            gpu.radiance == recursive,
            "{name}: radiance bits differ from the recursive search"
        );
    }
}

/// A random BSDF record of every kind ([`simppm_search::lobe::kind`]) in
/// the frame of query normal `n`, seen from either side.
fn random_lobe(rng: &mut Pcg64, n: [f32; 3]) -> simppm_search::lobe::Lobe {
    let n = glam::Vec3::from(n);
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    let wo = loop {
        let v = glam::Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.length() > 0.2 && v.length() < 1.0 {
            break v.normalize();
        }
    };
    simppm_search::lobe::Lobe {
        t: t.to_array(),
        b: b.to_array(),
        n: n.to_array(),
        wo: wo.to_array(),
        alpha: rng.random_range(0.01..1.0f32),
        kind: rng.random_range(1..=5),
        a: [
            rng.random_range(0.1..3.0),
            rng.random_range(0.1..3.0),
            rng.random_range(1.0..2.0),
        ],
        c: [
            rng.random_range(1.0..2.0),
            rng.random_range(0.0..5.0),
            rng.random_range(0.0..5.0),
        ],
    }
}

/// Whether the device's division and square root are correctly rounded,
/// as on CPU Vulkan drivers (lavapipe: LLVM's IEEE operations); GLSL lets a
/// GPU round division within 2.5 ulp, so the BSDF of glossy queries agrees
/// with the CPU's within rounding there, bit for bit here.
fn divides_exactly(ctx: &VulkanSearch) -> bool {
    !ctx.context().info().is_gpu
}

/// Sums of non-negative terms, each within a few ulp per operation of the
/// CPU's (about 30 operations a BSDF): a relative 10⁻⁴.
fn within_rounding(a: [f32; 3], b: [f32; 3]) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= 1e-4 * x.abs().max(y.abs()) + 1e-30)
}

/// Glossy query locations (the radiance kernel's weighted mode): every
/// photon in range weighed by the query's BSDF record. The CPU breadth-
/// first twins give the streamed CPU search's sums bit for bit, and Vulkan
/// the twins' (bit for bit where division and square root are correctly
/// rounded, as on lavapipe; within rounding on a GPU: [`divides_exactly`]),
/// with the photons in one group and in many (bindings of 64 KiB, where a
/// lobe record's 20 words size the query groups), without validation
/// messages; the weights matter (the sums differ from unweighted ones).
#[test]
fn glossy_queries_weigh_their_photons_as_the_cpu_does() {
    let mut ctx = context();
    let exact = divides_exactly(&ctx);
    for (seed, clustered, nq, np, r, binding) in [
        (11, false, 1500, 6000, 0.05, None),
        (12, true, 4000, 20000, 0.01, None),
        (13, true, 3000, 12000, 0.03, Some(64 << 10)),
    ] {
        let (queries, photons) = sets(seed, nq, np, clustered);
        // Unit directions of arrival on both sides of every query.
        let photons: Vec<Photon> = photons
            .into_iter()
            .enumerate()
            .map(|(i, mut p)| {
                let d = glam::Vec3::from(p.direction) * if i % 3 == 0 { -1.0 } else { 1.0 };
                p.direction = d.normalize().to_array();
                p
            })
            .collect();
        let mut rng = Pcg64::seed_from_u64(seed + 100);
        let lobes: Vec<_> = queries.iter().map(|q| random_lobe(&mut rng, q.normal)).collect();
        // The last case: each query its own radius, over 100× around r.
        let queries: Vec<Query> = queries
            .iter()
            .map(|x| {
                let f = if binding.is_some() {
                    10f32.powf(rng.random_range(-1.0..1.0))
                } else {
                    1.0
                };
                x.with_radius(r * f)
            })
            .collect();
        let params = BfsParams::new(queries.iter().fold(0.0f32, |m, x| m.max(x.radius)));
        let weight = |q: &Query, p: &Photon| lobes[q.pixel as usize].weight(q, p);
        let (streamed, sstats) =
            simppm_search::weighted_radiance(&queries, &photons, &params.search, &weight);
        let mut twins = CpuBackend {
            budget: None,
            max_binding_bytes: binding,
        };
        let cpu = bfs::search_weighted(&mut twins, &queries, &lobes, &photons, &params).expect("twins");
        ctx.set_max_binding_bytes(binding);
        let gpu = bfs::search_weighted(&mut ctx, &queries, &lobes, &photons, &params);
        ctx.set_max_binding_bytes(None);
        let gpu = gpu.expect("vulkan weighted search");
        assert_no_validation_messages(&ctx);
        let case = format!("seed {seed}");
        let mut off = Vec::new();
        assert_eq!(cpu.stats.pairs_in_range, sstats.pairs_in_range, "{case}");
        assert_eq!(binding.is_some(), cpu.groups > 0, "{case}: groups {}", cpu.groups);
        assert_eq!((gpu.stats, gpu.groups), (cpu.stats, cpu.groups), "{case}");
        assert!(gpu.hits == cpu.hits, "{case}: pair counts differ");
        for i in 0..queries.len() {
            let bits = |v: [f32; 3]| v.map(f32::to_bits);
            assert!(
                bits(cpu.radiance[i]) == bits(streamed[i]),
                "{case}: query {i}: twins {:?} streamed {:?}",
                cpu.radiance[i],
                streamed[i]
            );
            if exact {
                assert!(
                    bits(gpu.radiance[i]) == bits(cpu.radiance[i]),
                    "{case}: query {i} ({:?}): vulkan {:?} twins {:?}",
                    lobes[i],
                    gpu.radiance[i],
                    cpu.radiance[i]
                );
            } else if !within_rounding(gpu.radiance[i], cpu.radiance[i]) {
                off.push(i);
            }
        }
        // A term whose branch (total internal reflection, a facet facing
        // away) a rounding difference flips may differ in full: allowed for
        // one query in a thousand.
        assert!(
            off.len() * 1000 <= nq,
            "{case}: {} queries beyond rounding, first {:?}",
            off.len(),
            off.first().map(|&i| (lobes[i], gpu.radiance[i], cpu.radiance[i]))
        );
        let lit = cpu.radiance.iter().filter(|v| v.iter().any(|&c| c > 0.0)).count();
        assert!(
            lit > nq / 4,
            "{case}: only {lit} of {nq} queries gathered anything"
        );
        let plain = bfs::search(&mut twins, &queries, &photons, &params).expect("unweighted");
        let same = (0..nq)
            .filter(|&i| plain.radiance[i] == cpu.radiance[i] && plain.radiance[i] != [0.0; 3])
            .count();
        assert!(
            same < lit / 10,
            "{case}: {same} of {lit} weighted sums equal the unweighted"
        );
    }
}

/// Scenes with glossy query locations render the same image bytes with
/// both backends (within rounding on a GPU: [`divides_exactly`]), every
/// pass on Vulkan: the metal caustic (rough metal
/// floor gathering caustic photons) and the glossy box with its green wall
/// made a mirror, so that caustic photons (lamp → mirror) land on its rough
/// glass and metal, where every pixel is a glossy query location.
#[test]
fn glossy_scenes_render_the_same_with_both_backends() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let exact = divides_exactly(&context());
    for (file, mirror_wall) in [
        ("scenes/metal-caustic/metal-caustic.toml", None),
        ("scenes/glossy-box/glossy-box.toml", Some("green")),
    ] {
        let mut scene = at_48(simppm::Scene::load(&root.join(file)).expect("scene"));
        for m in scene
            .materials
            .iter_mut()
            .filter(|m| Some(m.name.as_str()) == mirror_wall)
        {
            m.surface = simppm::materials::material::Surface::Mirror;
            m.ks = glam::Vec3::splat(0.9);
        }
        let settings = simppm::RenderSettings::default();
        let render = |backend, want| render_three_passes(&scene, &settings, backend, want, file);
        let (cpu, glossy) = render(simppm::BackendChoice::Cpu, simppm::SearchForm::Cpu);
        let (gpu, _) = render(simppm::BackendChoice::Vulkan, simppm::SearchForm::Vulkan);
        assert!(
            glossy > 0,
            "{file}: no glossy query locations or no photons for them"
        );
        let mut off = 0;
        for (i, (a, b)) in cpu.iter().zip(&gpu).enumerate() {
            if exact {
                assert!(
                    a.map(f32::to_bits) == b.map(f32::to_bits),
                    "{file}: pixel {i}: cpu {a:?} vulkan {b:?}"
                );
            } else {
                off += usize::from(!within_rounding(*a, *b));
            }
        }
        assert!(
            off * 1000 <= cpu.len().max(1000),
            "{file}: {off} pixels beyond rounding"
        );
    }
}
