//! The schedule against the recursive search and brute force.

use super::*;
use rand::{Rng, SeedableRng};

fn cloud(n: usize, seed: u64, clustered: bool) -> (Vec<Query>, Vec<Photon>) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let point = |rng: &mut rand_pcg::Pcg64| -> [f32; 3] {
        if clustered {
            let c = [0.2f32, 0.7, 0.4];
            let s = if rng.random_bool(0.5) { 0.01 } else { 0.3 };
            [
                c[0] + s * rng.random_range(-1.0..1.0f32),
                c[1] + s * rng.random_range(-1.0..1.0f32),
                c[2] + s * rng.random_range(-1.0..1.0f32),
            ]
        } else {
            [rng.random(), rng.random(), rng.random()]
        }
    };
    let queries = (0..n)
        .map(|i| {
            let p = point(&mut rng);
            Query::new(p, [0.0, 0.0, 1.0], i as u32, [0.5, 0.25, 1.0], 0.0)
        })
        .collect();
    let photons = (0..4 * n)
        .map(|_| {
            let p = point(&mut rng);
            let z = if rng.random_bool(0.8) { 1.0 } else { -1.0 };
            Photon::facing(p, [0.0, 0.0, z], [rng.random(), rng.random(), rng.random()])
        })
        .collect();
    (queries, photons)
}

fn check(queries: &[Query], photons: &[Photon], params: &BfsParams) -> BfsOutput {
    check_on(&mut CpuBackend::default(), queries, photons, params)
}

/// [`check_exact`] with every query given the params' radius (one radius
/// for the pass).
fn check_on(
    backend: &mut CpuBackend,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> BfsOutput {
    let queries: Vec<Query> = queries
        .iter()
        .map(|q| q.with_radius(params.search.radius))
        .collect();
    check_exact(backend, &queries, photons, params)
}

/// The schedule on `backend` against the whole-pass recursive search (bit
/// for bit, the same tree) and brute force (the pairs), each query with
/// the radius it carries.
fn check_exact(
    backend: &mut CpuBackend,
    queries: &[Query],
    photons: &[Photon],
    params: &BfsParams,
) -> BfsOutput {
    let out = search(backend, queries, photons, params).expect("cpu");
    let (want, stats) = simppm_search::whole_pass_radiance(queries, photons, &params.search);
    // Same photons, same order, same arithmetic: bit-identical sums.
    assert_eq!(out.radiance, want);
    let pairs = simppm_search::brute_force_pairs(queries, photons);
    let counts: Vec<u32> = pairs.iter().map(|p| p.len() as u32).collect();
    assert_eq!(out.hits, counts);
    assert_eq!(out.stats.pairs_in_range, stats.pairs_in_range);
    // The same tree as the recursive search (which splits two levels
    // at a time where it can): the same nodes and leaves with the same
    // photons, unless the memory budget forced leaves.
    let tree = |s: &SearchStats| (s.pairs_tested, s.leaves, s.leaf_photons, s.nodes, s.max_depth);
    if out.forced_leaves == 0 && out.groups == 0 {
        assert_eq!(tree(&out.stats), tree(&stats));
    }
    // The listing of the pairs: brute force's, query by query, in
    // ascending photon order, with the counting search's statistics.
    let listed = search_pairs(backend, queries, photons, params).expect("cpu");
    assert_eq!(listed.offsets.len(), queries.len() + 1);
    for (i, want) in pairs.iter().enumerate() {
        let (a, b) = (listed.offsets[i] as usize, listed.offsets[i + 1] as usize);
        assert_eq!(&listed.photons[a..b], &want[..], "query {i}'s pairs");
    }
    assert_eq!(listed.photons.len() as u64, out.stats.pairs_in_range);
    assert_eq!(listed.stats, out.stats);
    out
}

/// On a device that binds little, the inputs are searched in query and
/// photon groups (each query's sum carrying over from one photon group
/// to the next) and wide frontiers in batches; every bound buffer stays
/// within the limit (the backend asserts it) and the answer is the
/// recursive search's, bit for bit. Dense spots make single nodes whose
/// children replicate most of their photons.
#[test]
fn a_small_binding_limit_groups_the_inputs_with_the_same_answer() {
    let (q, p) = cloud(3000, 7, true);
    let mut spot = p.clone();
    for (i, ph) in spot.iter_mut().enumerate().take(5000) {
        ph.position = [0.2 + 1e-5 * (i % 7) as f32, 0.7, 0.4];
    }
    for (photons, radius) in [(&p, 0.02f32), (&p, 0.2), (&spot, 0.01)] {
        for bytes in [256 << 10, 64 << 10, 16 << 10] {
            let mut backend = CpuBackend {
                budget: None,
                max_binding_bytes: Some(bytes),
            };
            let out = check_on(&mut backend, &q, photons, &BfsParams::new(radius));
            let p_group = bytes as usize / 4 / 8;
            assert!(
                photons.len() <= p_group || out.groups > 0,
                "{bytes} bytes: no groups"
            );
        }
    }
    // One query among many photons, many queries on one point.
    let one = &q[..1];
    let mut backend = CpuBackend {
        budget: None,
        max_binding_bytes: Some(16 << 10),
    };
    check_on(&mut backend, one, &p, &BfsParams::new(0.3));
    let same: Vec<Query> = q
        .iter()
        .map(|x| Query {
            position: [0.2, 0.7, 0.4],
            ..*x
        })
        .collect();
    check_on(&mut backend, &same, &spot, &BfsParams::new(0.01));
}

#[test]
fn breadth_first_equals_recursive_and_brute_force() {
    for (seed, clustered) in [(1, false), (2, true), (3, true)] {
        let (q, p) = cloud(3000, seed, clustered);
        for radius in [0.003, 0.02, 0.1] {
            let out = check(&q, &p, &BfsParams::new(radius));
            assert!(out.levels > 1);
            assert_eq!(out.batches, 0);
        }
    }
}

/// Each query with its own radius, log-uniform over 100× (r/10 to 10r),
/// the boxes grown by the largest: the same answer as the whole-pass
/// search and brute force, also in query and photon groups.
#[test]
fn per_query_radii_agree_with_recursive_and_brute_force() {
    for (seed, clustered) in [(11, false), (12, true)] {
        let (q, p) = cloud(3000, seed, clustered);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed + 100);
        for r in [0.003f32, 0.02] {
            let q: Vec<Query> = q
                .iter()
                .map(|x| x.with_radius(r * 10f32.powf(rng.random_range(-1.0..1.0))))
                .collect();
            let largest = q.iter().fold(0.0f32, |m, x| m.max(x.radius));
            for bytes in [None, Some(64 << 10)] {
                let mut backend = CpuBackend {
                    budget: None,
                    max_binding_bytes: bytes,
                };
                let out = check_exact(&mut backend, &q, &p, &BfsParams::new(largest));
                assert!(out.stats.pairs_in_range > 0);
            }
        }
    }
}

#[test]
fn degenerate_inputs() {
    let (q, p) = cloud(500, 4, false);
    // Radius covering everything: every photon in every node.
    check(&q, &p, &BfsParams::new(10.0));
    // All queries at one point.
    let same: Vec<Query> = q
        .iter()
        .map(|x| Query {
            position: [0.5; 3],
            ..*x
        })
        .collect();
    check(&same, &p, &BfsParams::new(0.1));
    // No photons, no queries, zero radius.
    let none = search(&mut CpuBackend::default(), &q, &[], &BfsParams::new(0.1)).expect("cpu");
    assert!(none.hits.iter().all(|&h| h == 0));
    let none = search(&mut CpuBackend::default(), &[], &p, &BfsParams::new(0.1)).expect("cpu");
    assert!(none.hits.is_empty());
    check(&q, &p, &BfsParams::new(0.0));
}

#[test]
fn a_small_budget_forces_batches_with_the_same_answer() {
    let (q, p) = cloud(3000, 5, true);
    let free = check(&q, &p, &BfsParams::new(0.05));
    for budget in [2_000_000u64, 600_000, 1] {
        let params = BfsParams {
            memory_budget: Some(budget),
            ..BfsParams::new(0.05)
        };
        let out = check(&q, &p, &params);
        assert!(out.batches > 0 || out.forced_leaves > 0, "budget {budget}");
        assert!(free.peak_bytes > budget);
    }
}

#[test]
fn the_schedule_is_deterministic() {
    let (q, p) = cloud(2000, 6, true);
    let mut a = Vec::new();
    let mut b = Vec::new();
    let params = BfsParams::new(0.04);
    search_observed(&mut CpuBackend::default(), &q, &p, &params, &mut |s: Snapshot<
        '_,
    >| {
        a.push((s.name, s.words.to_vec()))
    })
    .expect("cpu");
    search_observed(&mut CpuBackend::default(), &q, &p, &params, &mut |s: Snapshot<
        '_,
    >| {
        b.push((s.name, s.words.to_vec()))
    })
    .expect("cpu");
    assert!(a.len() > 20);
    assert!(a == b);
}
