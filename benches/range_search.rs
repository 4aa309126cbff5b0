//! The range-search methods on a real pass of the default scene (generated
//! in-process, as `simppm dump-pass` would write it): the recursive
//! simultaneous search, the CPU breadth-first one, the hashed grid and the
//! kd-tree peers; the recursive search on synthetic uniform sets, beside
//! brute force on a small case. `simppm bench-search` measures the same
//! methods over many sizes.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use simppm_search::{brute_force_radiance, radiance, Photon, Query, SearchParams};

fn uniform(nq: usize, np: usize, r: f32) -> (Vec<Query>, Vec<Photon>) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let mut p3 = || [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()];
    let q = (0..nq)
        .map(|i| Query::new(p3(), [0.0, 1.0, 0.0], i as u32, [1.0; 3], r))
        .collect();
    let p = (0..np)
        .map(|_| Photon::facing(p3(), [0.0, 1.0, 0.0], [1.0; 3]))
        .collect();
    (q, p)
}

fn bench(c: &mut Criterion) {
    let scene = simppm::Scene::default_scene().expect("default scene");
    let renderer = simppm::Renderer::new(&scene, simppm::RenderSettings::default()).expect("settings");
    let pass = renderer.pass_inputs(1);
    let mut g = c.benchmark_group("range_search");
    g.sample_size(10);
    g.throughput(Throughput::Elements(pass.queries.len() as u64));
    g.bench_function(
        BenchmarkId::new(
            "recursive_default_scene_pass1",
            format!("{}q_{}p", pass.queries.len(), pass.photons.len()),
        ),
        |b| b.iter(|| radiance(&pass.queries, &pass.photons, &SearchParams::new(pass.radius))),
    );
    g.bench_function("bfs_cpu_default_scene_pass1", |b| {
        b.iter(|| {
            simppm_scheduler::search(
                &mut simppm_scheduler::CpuBackend::default(),
                &pass.queries,
                &pass.photons,
                &simppm_scheduler::BfsParams::new(pass.radius),
            )
        })
    });
    g.bench_function("grid_default_scene_pass1", |b| {
        b.iter(|| simppm_search::peers::grid_radiance(&pass.queries, &pass.photons))
    });
    g.bench_function("kdtree_default_scene_pass1", |b| {
        b.iter(|| simppm_search::peers::kdtree_radiance(&pass.queries, &pass.photons))
    });
    let (q, p) = uniform(1 << 16, 1 << 18, 0.01);
    g.throughput(Throughput::Elements(q.len() as u64));
    g.bench_function("recursive_uniform_64Kq_256Kp_r0.01", |b| {
        b.iter(|| radiance(&q, &p, &SearchParams::new(0.01)))
    });
    let (q, p) = uniform(1 << 12, 1 << 14, 0.03);
    g.throughput(Throughput::Elements(q.len() as u64));
    g.bench_function("recursive_uniform_4Kq_16Kp_r0.03", |b| {
        b.iter(|| radiance(&q, &p, &SearchParams::new(0.03)))
    });
    g.bench_function("brute_force_uniform_4Kq_16Kp_r0.03", |b| {
        b.iter(|| brute_force_radiance(&q, &p))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
