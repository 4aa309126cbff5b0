//! Incoherent rays per second through the BVH on a 40K-triangle scene (a
//! bumpy torus of 200 × 100 quads inside a box, so every ray hits), closest
//! hit and occlusion, on all cores; and the build time.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use simppm::geometry::bvh::Bvh;

const RAYS: usize = 1 << 20;

fn torus(major: usize, minor: usize) -> Vec<[Vec3; 3]> {
    let point = |i: usize, j: usize| {
        let u = i as f32 / major as f32 * std::f32::consts::TAU;
        let v = j as f32 / minor as f32 * std::f32::consts::TAU;
        let r = 0.3 + 0.02 * (7.0 * u).sin() * (5.0 * v).cos();
        Vec3::new(
            (1.0 + r * v.cos()) * u.cos(),
            r * v.sin(),
            (1.0 + r * v.cos()) * u.sin(),
        )
    };
    let mut tris = Vec::with_capacity(2 * major * minor);
    for i in 0..major {
        for j in 0..minor {
            let (a, b) = (point(i, j), point(i + 1, j));
            let (c, d) = (point(i + 1, j + 1), point(i, j + 1));
            tris.push([a, b, c]);
            tris.push([a, c, d]);
        }
    }
    tris
}

fn scene() -> Vec<[Vec3; 3]> {
    let mut tris = torus(200, 100);
    // An enclosing box of side 4 so that every ray hits something.
    for axis in 0..3 {
        for side in [-2.0f32, 2.0] {
            let uv = [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)];
            let p = uv.map(|(u, v)| {
                let mut c = [0.0f32; 3];
                c[axis] = side;
                c[(axis + 1) % 3] = u;
                c[(axis + 2) % 3] = v;
                Vec3::from(c)
            });
            tris.push([p[0], p[1], p[2]]);
            tris.push([p[0], p[2], p[3]]);
        }
    }
    tris
}

fn rays(n: usize) -> Vec<(Vec3, Vec3)> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut coord = |lo: f32, hi: f32| rng.random_range(lo..hi);
    (0..n)
        .map(|_| {
            let o = Vec3::new(coord(-1.5, 1.5), coord(-1.5, 1.5), coord(-1.5, 1.5));
            let d = loop {
                let d = Vec3::new(coord(-1.0, 1.0), coord(-1.0, 1.0), coord(-1.0, 1.0));
                if d.length_squared() > 0.01 && d.length_squared() < 1.0 {
                    break d.normalize();
                }
            };
            (o, d)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let tris = scene();
    let bvh = Bvh::build(&tris);
    let rays = rays(RAYS);
    let mut g = c.benchmark_group("bvh");
    g.sample_size(10);
    g.throughput(Throughput::Elements(tris.len() as u64));
    g.bench_function(format!("build_{}_triangles", tris.len()), |b| {
        b.iter(|| Bvh::build(&tris))
    });
    g.throughput(Throughput::Elements(RAYS as u64));
    g.bench_function(format!("closest_hit_incoherent_{}_triangles", tris.len()), |b| {
        b.iter(|| {
            rays.par_iter()
                .with_min_len(4096)
                .filter(|(o, d)| bvh.intersect(*o, *d, 1e-4, f32::INFINITY).is_some())
                .count()
        })
    });
    g.bench_function(format!("occlusion_incoherent_{}_triangles", tris.len()), |b| {
        b.iter(|| {
            rays.par_iter()
                .with_min_len(4096)
                .filter(|(o, d)| bvh.occluded(*o, *d, 1e-4, 1.0))
                .count()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
