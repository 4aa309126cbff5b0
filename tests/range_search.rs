//! The recursive simultaneous range search against the brute-force oracle,
//! pair for pair (canonical form: per query, ascending photon indices), on
//! random, clustered and degenerate inputs, and on a real dumped pass; with
//! one radius for every query and with each query's own radius (spanning
//! 100×).

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use simppm_search::{
    brute_force_pairs, brute_force_radiance, pairs, radiance, radiance_of, weighted_radiance,
    whole_pass_pairs, whole_pass_radiance, Photon, Query, SearchParams,
};

fn random_point(rng: &mut Pcg64, lo: f32, hi: f32) -> [f32; 3] {
    [
        rng.random_range(lo..hi),
        rng.random_range(lo..hi),
        rng.random_range(lo..hi),
    ]
}

fn unit(rng: &mut Pcg64) -> [f32; 3] {
    loop {
        let v = random_point(rng, -1.0, 1.0);
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if l > 0.1 && l < 1.0 {
            return [v[0] / l, v[1] / l, v[2] / l];
        }
    }
}

fn random_queries(rng: &mut Pcg64, n: usize, mut point: impl FnMut(&mut Pcg64) -> [f32; 3]) -> Vec<Query> {
    (0..n)
        .map(|i| {
            let p = point(rng);
            let nrm = unit(rng);
            Query::new(p, nrm, i as u32, [rng.random(), rng.random(), rng.random()], 0.0)
        })
        .collect()
}

fn random_photons(rng: &mut Pcg64, n: usize, mut point: impl FnMut(&mut Pcg64) -> [f32; 3]) -> Vec<Photon> {
    (0..n)
        .map(|_| {
            let p = point(rng);
            let d = unit(rng);
            Photon::facing(p, d, [rng.random(), rng.random(), rng.random()])
        })
        .collect()
}

/// Points around a few tight clusters: dense spots beside empty space.
fn clustered(centres: &[[f32; 3]], spread: f32) -> impl FnMut(&mut Pcg64) -> [f32; 3] + '_ {
    move |rng| {
        let c = centres[rng.random_range(0..centres.len())];
        let o = random_point(rng, -spread, spread);
        [c[0] + o[0], c[1] + o[1], c[2] + o[2]]
    }
}

/// [`check_exact`] with every query given the params' radius (one radius
/// for the pass).
fn check(queries: &[Query], photons: &[Photon], params: &SearchParams) {
    let queries: Vec<Query> = queries.iter().map(|q| q.with_radius(params.radius)).collect();
    check_exact(&queries, photons, params);
}

/// The queries with radii log-uniform over 100× around `r` (r/10 to 10r),
/// and the params of the largest.
fn spread(rng: &mut Pcg64, queries: &[Query], r: f32) -> (Vec<Query>, SearchParams) {
    let q: Vec<Query> = queries
        .iter()
        .map(|q| q.with_radius(r * 10f32.powf(rng.random_range(-1.0..1.0))))
        .collect();
    let largest = q.iter().fold(0.0f32, |m, q| m.max(q.radius));
    (q, SearchParams::new(largest))
}

/// Asserts recursive == brute force, pairs and radiance (bit for bit: both sum
/// a query's photons in ascending index order), and that the statistics add
/// up; each query searches with the radius it carries.
fn check_exact(queries: &[Query], photons: &[Photon], params: &SearchParams) {
    let expected = brute_force_pairs(queries, photons);
    let (got, stats) = pairs(queries, photons, params);
    assert_eq!(got.len(), queries.len());
    for (q, (g, e)) in got.iter().zip(&expected).enumerate() {
        assert_eq!(g, e, "query {q}: recursive pairs differ from brute force");
    }
    let total: u64 = expected.iter().map(|v| v.len() as u64).sum();
    assert_eq!(stats.pairs_in_range, total);
    assert!(stats.pairs_tested >= stats.pairs_in_range);

    let (rad, rstats) = radiance(queries, photons, params);
    let oracle = brute_force_radiance(queries, photons);
    assert_eq!(rad, oracle, "recursive radiance differs from brute force");
    assert_eq!(rstats.pairs_in_range, total);

    // Small blocks: each query's sum carries over many blocks.
    let small = SearchParams {
        block_photons: 97,
        ..params.clone()
    };
    let (got, stats) = pairs(queries, photons, &small);
    assert_eq!(
        got, expected,
        "pairs with blocks of 97 photons differ from brute force"
    );
    assert_eq!(stats.pairs_in_range, total);
    let (rad, _) = radiance(queries, photons, &small);
    assert_eq!(
        rad, oracle,
        "radiance with blocks of 97 photons differs from brute force"
    );

    // A weight of both records (as a glossy BSDF is), called in the
    // leaves: the same sums as over the brute-force pairs, in photon order,
    // with blocks of any size.
    let weight = |q: &Query, p: &Photon| {
        let c = q.normal[0] * p.direction[0] + q.normal[1] * p.direction[1] + q.normal[2] * p.direction[2];
        if c <= 0.0 {
            return [0.0; 3];
        }
        [
            c * p.flux[0],
            c * c * p.flux[1],
            (q.position[0] - p.position[0]).abs() * p.flux[2],
        ]
    };
    let weighted: Vec<[f32; 3]> = if total == 0 {
        vec![[0.0; 3]; queries.len()]
    } else {
        queries
            .iter()
            .zip(&expected)
            .map(|(q, list)| {
                let mut s = [0.0f32; 3];
                for &i in list {
                    let w = weight(q, &photons[i as usize]);
                    for c in 0..3 {
                        s[c] += w[c];
                    }
                }
                radiance_of(q, s)
            })
            .collect()
    };
    for p in [params, &small] {
        let (got, stats) = weighted_radiance(queries, photons, p, &weight);
        assert_eq!(
            got, weighted,
            "weighted radiance differs from the sums over brute-force pairs"
        );
        assert_eq!(stats.pairs_in_range, total);
    }

    // The whole-pass form.
    let (got, stats) = whole_pass_pairs(queries, photons, params);
    assert_eq!(got, expected, "whole-pass pairs differ from brute force");
    assert_eq!(stats.pairs_in_range, total);
    let (rad, _) = whole_pass_radiance(queries, photons, params);
    assert_eq!(rad, oracle, "whole-pass radiance differs from brute force");
}

#[test]
fn uniform_random_sets() {
    let mut rng = Pcg64::seed_from_u64(1);
    for &(nq, np, r) in &[
        (1usize, 1usize, 0.5f32),
        (100, 1000, 0.1),
        (3000, 5000, 0.05),
        (2000, 20000, 0.02),
    ] {
        let q = random_queries(&mut rng, nq, |r| random_point(r, 0.0, 1.0));
        let p = random_photons(&mut rng, np, |r| random_point(r, 0.0, 1.0));
        check(&q, &p, &SearchParams::new(r));
    }
}

/// Each query with its own radius, spanning 100×: the streamed search grows
/// each node by its own queries' largest, the whole-pass form by the
/// pass's largest; both equal brute force bit for bit.
#[test]
fn per_query_radii_on_random_sets() {
    let mut rng = Pcg64::seed_from_u64(21);
    for &(nq, np, r) in &[
        (1usize, 1usize, 0.5f32),
        (100, 1000, 0.05),
        (3000, 5000, 0.02),
        (2000, 20000, 0.01),
    ] {
        let q = random_queries(&mut rng, nq, |r| random_point(r, 0.0, 1.0));
        let p = random_photons(&mut rng, np, |r| random_point(r, 0.0, 1.0));
        let (q, params) = spread(&mut rng, &q, r);
        check_exact(&q, &p, &params);
    }
}

#[test]
fn per_query_radii_on_clustered_sets() {
    let mut rng = Pcg64::seed_from_u64(22);
    let centres = [
        [0.1, 0.1, 0.1],
        [0.9, 0.5, 0.2],
        [0.5, 0.5, 0.5],
        [10.0, -3.0, 2.0],
    ];
    let q = random_queries(&mut rng, 4000, clustered(&centres, 0.02));
    let p = random_photons(&mut rng, 20000, clustered(&centres[1..], 0.05));
    for r in [0.002, 0.02] {
        let (q, params) = spread(&mut rng, &q, r);
        check_exact(&q, &p, &params);
        // Radii growing along x: neighbours alike, as an adaptive radius
        // would make them.
        let q: Vec<Query> = q
            .iter()
            .map(|x| x.with_radius(r * 10f32.powf(2.0 * (x.position[0] - 0.5).clamp(-0.5, 0.5))))
            .collect();
        let largest = q.iter().fold(0.0f32, |m, q| m.max(q.radius));
        check_exact(&q, &p, &SearchParams::new(largest));
    }
    // Some queries of radius zero among the others: they find nothing.
    let q: Vec<Query> = q
        .iter()
        .enumerate()
        .map(|(i, x)| x.with_radius(if i % 3 == 0 { 0.0 } else { 0.01 }))
        .collect();
    check_exact(&q, &p, &SearchParams::new(0.01));
    let (rad, _) = radiance(&q, &p, &SearchParams::new(0.01));
    assert!(rad.iter().step_by(3).all(|r| *r == [0.0; 3]));
}

#[test]
fn clustered_sets() {
    let mut rng = Pcg64::seed_from_u64(2);
    let centres = [
        [0.1, 0.1, 0.1],
        [0.9, 0.5, 0.2],
        [0.5, 0.5, 0.5],
        [10.0, -3.0, 2.0],
    ];
    let q = random_queries(&mut rng, 4000, clustered(&centres, 0.02));
    let p = random_photons(&mut rng, 20000, clustered(&centres[1..], 0.05));
    check(&q, &p, &SearchParams::new(0.01));
    check(&q, &p, &SearchParams::new(0.2));
}

#[test]
fn queries_on_a_plane_photons_in_a_slab() {
    let mut rng = Pcg64::seed_from_u64(3);
    let q = random_queries(&mut rng, 5000, |r| {
        [r.random_range(-1.0..1.0), 0.0, r.random_range(-1.0..1.0)]
    });
    let p = random_photons(&mut rng, 20000, |r| {
        [
            r.random_range(-1.0..1.0),
            r.random_range(-0.01..0.01),
            r.random_range(-1.0..1.0),
        ]
    });
    check(&q, &p, &SearchParams::new(0.03));
}

#[test]
fn tuning_does_not_change_the_answer() {
    let mut rng = Pcg64::seed_from_u64(4);
    let q = random_queries(&mut rng, 3000, |r| random_point(r, 0.0, 1.0));
    let p = random_photons(&mut rng, 8000, |r| random_point(r, 0.0, 1.0));
    for leaf in [1, 2, 5, 64, 10_000] {
        for stall in [0, 1, 8] {
            for extent in [0.0, 2.0, f32::INFINITY] {
                let params = SearchParams {
                    leaf_queries: leaf,
                    stall_levels: stall,
                    leaf_extent: extent,
                    parallel_min_queries: 16,
                    ..SearchParams::new(0.06)
                };
                check(&q, &p, &params);
            }
        }
    }
}

#[test]
fn no_photons_and_no_queries() {
    let mut rng = Pcg64::seed_from_u64(5);
    let q = random_queries(&mut rng, 100, |r| random_point(r, 0.0, 1.0));
    let p = random_photons(&mut rng, 100, |r| random_point(r, 0.0, 1.0));
    check(&q, &[], &SearchParams::new(0.5));
    check(&[], &p, &SearchParams::new(0.5));
    check(&[], &[], &SearchParams::new(0.5));
    let (rad, stats) = radiance(&q, &[], &SearchParams::new(0.5));
    assert!(rad.iter().all(|r| *r == [0.0; 3]));
    assert_eq!(stats.pairs_tested, 0);
}

#[test]
fn all_queries_at_one_point() {
    let mut rng = Pcg64::seed_from_u64(6);
    let q = random_queries(&mut rng, 2000, |_| [0.25, 0.5, 0.75]);
    let q: Vec<Query> = q.iter().map(|x| x.with_radius(0.2)).collect();
    let p = random_photons(&mut rng, 5000, |r| random_point(r, 0.0, 1.0));
    check(&q, &p, &SearchParams::new(0.2));
    // Every query sees the same photons.
    let (got, _) = pairs(&q, &p, &SearchParams::new(0.2));
    assert!(got.iter().all(|g| *g == got[0]));
    assert!(!got[0].is_empty());
}

#[test]
fn radius_zero_finds_nothing() {
    let mut rng = Pcg64::seed_from_u64(7);
    let q = random_queries(&mut rng, 100, |r| random_point(r, 0.0, 1.0));
    // Photons exactly at the query positions: still outside an open ball of radius 0.
    let p: Vec<Photon> = q
        .iter()
        .map(|q| Photon::facing(q.position, q.normal, [1.0; 3]))
        .collect();
    check(&q, &p, &SearchParams::new(0.0));
    let (got, _) = pairs(&q, &p, &SearchParams::new(0.0));
    assert!(got.iter().all(Vec::is_empty));
}

#[test]
fn radius_covering_the_scene_finds_everything() {
    let mut rng = Pcg64::seed_from_u64(8);
    let q = random_queries(&mut rng, 500, |r| random_point(r, 0.0, 1.0));
    let q: Vec<Query> = q.iter().map(|x| x.with_radius(10.0)).collect();
    let p = random_photons(&mut rng, 800, |r| random_point(r, 0.0, 1.0));
    check(&q, &p, &SearchParams::new(10.0));
    let (got, stats) = pairs(&q, &p, &SearchParams::new(10.0));
    assert!(got.iter().all(|g| g.len() == p.len()));
    assert_eq!(stats.pairs_in_range, 500 * 800);
}

#[test]
fn photons_exactly_on_the_radius_are_excluded() {
    // Axis-aligned offsets of exactly r (representable): |x - xp| = r is not < r.
    let q = vec![Query::new([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0, [1.0; 3], 0.5)];
    let p = vec![
        Photon::facing([0.5, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0; 3]),
        Photon::facing([0.0, 0.499_999_97, 0.0], [0.0, 1.0, 0.0], [1.0; 3]),
    ];
    let (got, _) = pairs(&q, &p, &SearchParams::new(0.5));
    assert_eq!(got[0], vec![1]);
}

#[test]
fn back_facing_photons_do_not_contribute() {
    let q = vec![Query::new([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0, [1.0; 3], 0.5)];
    let front = Photon::facing([0.1, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 2.0, 2.0]);
    let back = Photon::facing([0.0, 0.0, 0.1], [0.0, -1.0, 0.0], [5.0, 5.0, 5.0]);
    let (rad, stats) = radiance(&q, &[front, back], &SearchParams::new(0.5));
    assert_eq!(stats.pairs_in_range, 2);
    let expected = 2.0 / (std::f32::consts::PI * 0.25);
    for c in rad[0] {
        assert!((c - expected).abs() < 1e-5 * expected, "{c} vs {expected}");
    }
}

#[test]
fn same_answer_at_any_thread_count() {
    let mut rng = Pcg64::seed_from_u64(9);
    let q = random_queries(&mut rng, 20000, |r| random_point(r, 0.0, 1.0));
    let p = random_photons(&mut rng, 50000, |r| random_point(r, 0.0, 1.0));
    let (q, params) = spread(&mut rng, &q, 0.01);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| radiance(&q, &p, &params))
    };
    let (a, sa) = run(1);
    let (b, sb) = run(2);
    let (c, sc) = run(5);
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_eq!(sa, sb);
    assert_eq!(sa, sc);
}

/// Blocks of several thousand photons, split on two threads: the lists
/// above the jobs run over several of their fixed-size chunks, and a
/// query's sum over several blocks (the default block holds these sets
/// whole).
#[test]
fn blocks_spanning_several_list_chunks() {
    let mut rng = Pcg64::seed_from_u64(12);
    let q = random_queries(&mut rng, 20000, |r| random_point(r, 0.0, 1.0));
    let q: Vec<Query> = q.iter().map(|x| x.with_radius(0.03)).collect();
    let p = random_photons(&mut rng, 60000, |r| random_point(r, 0.0, 1.0));
    let params = SearchParams {
        block_photons: 24_593,
        ..SearchParams::new(0.03)
    };
    let expected = brute_force_pairs(&q, &p);
    let oracle = brute_force_radiance(&q, &p);
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool")
        .install(|| {
            let (got, _) = pairs(&q, &p, &params);
            assert_eq!(got, expected, "pairs differ from brute force");
            let (rad, _) = radiance(&q, &p, &params);
            assert_eq!(rad, oracle, "radiance differs from brute force");
        });
}

#[test]
fn dumped_real_passes_of_the_default_scene() {
    use simppm_search::dump::PassDump;
    let mut scene = simppm::Scene::default_scene().expect("default scene");
    let c = scene.camera.clone();
    scene.camera = simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, 64, 64);
    let settings = simppm::RenderSettings {
        photons: 20_000,
        ..simppm::RenderSettings::default()
    };
    let renderer = simppm::Renderer::new(&scene, settings).expect("settings");
    let dir = tempfile::tempdir().expect("tempdir");
    for pass in [1, 5] {
        let path = dir.path().join(format!("pass{pass}.dump"));
        renderer.pass_inputs(pass).write(&path).expect("write dump");
        let dump = PassDump::read(&path).expect("read dump");
        assert_eq!(dump.pass, pass);
        assert!(dump.queries.len() > 3000 && dump.photons.len() > 20_000);
        assert!(dump.queries.iter().all(|q| q.radius == dump.radius));
        check(&dump.queries, &dump.photons, &SearchParams::new(dump.radius));
        // A larger radius, where leaves overlap far more.
        check(
            &dump.queries,
            &dump.photons,
            &SearchParams::new(dump.radius * 4.0),
        );
        // Each query its own radius, over 100× around the pass's.
        let mut rng = Pcg64::seed_from_u64(u64::from(pass));
        let (q, params) = spread(&mut rng, &dump.queries, dump.radius);
        check_exact(&q, &dump.photons, &params);
    }
}
