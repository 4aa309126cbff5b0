//! The structures other renderers use for the same range search, behind
//! the same inputs and outputs as the simultaneous search, for comparison:
//!
//! - [`grid_radiance`]: a hashed uniform grid of query locations, each
//!   photon looking up the queries of its cell (pbrt-v3/v4's SPPM and
//!   rs_pbrt: cell size from the largest radius of the queries, each query
//!   inserted into every cell its own r-box overlaps, a hash table with one
//!   bucket per query);
//! - [`kdtree_radiance`]: a kd-tree of photons (the `kiddo` crate's
//!   immutable tree), each query doing a radius search with its own radius
//!   (what Mitsuba 0.6 and appleseed do).
//!
//! Both take each query's own radius ([`Query::radius`]) and return exactly
//! the pairs of the brute-force oracle (the kd-tree is
//! asked for a radius a little larger than r and its answer filtered with
//! the same [`in_range`] test, so rounding inside the crate cannot change
//! the set) and the same radiance up to float summation order: the grid
//! sums each query's photons in photon order within each of `threads`
//! contiguous photon chunks, then the chunks in order; the kd-tree in the
//! order the tree returns them.

use crate::{accepts, in_range, radiance_of, Photon, Query, SearchStats};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// The answer of a peer method, with its two phases timed apart.
#[derive(Clone, Debug, Default)]
pub struct PeerOutput {
    /// Per-query radiance.
    pub radiance: Vec<[f32; 3]>,
    /// Per-query photons in range.
    pub hits: Vec<u32>,
    /// Counters (`pairs_tested` is 0 for the kd-tree, which does not
    /// report the distances it computes).
    pub stats: SearchStats,
    /// Building the structure.
    pub build: Duration,
    /// Searching it.
    pub query: Duration,
}

fn empty(queries: &[Query], photons: &[Photon]) -> PeerOutput {
    PeerOutput {
        radiance: vec![[0.0; 3]; queries.len()],
        hits: vec![0; queries.len()],
        stats: SearchStats {
            queries: queries.len() as u64,
            photons: photons.len() as u64,
            ..SearchStats::default()
        },
        ..PeerOutput::default()
    }
}

/// The largest radius of the queries (`-∞` for none).
fn largest_radius(queries: &[Query]) -> f32 {
    queries.iter().fold(f32::NEG_INFINITY, |m, q| m.max(q.radius))
}

fn usable(queries: &[Query], photons: &[Photon], radius: f32) -> bool {
    !queries.is_empty() && !photons.is_empty() && radius > 0.0 && radius.is_finite()
}

/// The hashed grid of query locations.
struct QueryGrid {
    lo: [f32; 3],
    cell: [f32; 3],
    res: [i32; 3],
    starts: Vec<u32>,
    entries: Vec<u32>,
}

impl QueryGrid {
    fn cell_of(&self, p: [f32; 3]) -> [i32; 3] {
        let mut c = [0i32; 3];
        for k in 0..3 {
            c[k] = (((p[k] - self.lo[k]) / self.cell[k]) as i32).clamp(0, self.res[k] - 1);
        }
        c
    }

    fn bucket(&self, c: [i32; 3]) -> usize {
        let h = (c[0] as u32).wrapping_mul(73_856_093)
            ^ (c[1] as u32).wrapping_mul(19_349_663)
            ^ (c[2] as u32).wrapping_mul(83_492_791);
        h as usize % (self.starts.len() - 1)
    }

    /// The distinct buckets of the cells that `q`'s r-box overlaps.
    fn buckets_of(&self, q: [f32; 3], r: f32, out: &mut Vec<usize>) {
        out.clear();
        let a = self.cell_of([q[0] - r, q[1] - r, q[2] - r]);
        let b = self.cell_of([q[0] + r, q[1] + r, q[2] + r]);
        for z in a[2]..=b[2] {
            for y in a[1]..=b[1] {
                for x in a[0]..=b[0] {
                    let h = self.bucket([x, y, z]);
                    // Two cells may hash to one bucket: list the query once.
                    if !out.contains(&h) {
                        out.push(h);
                    }
                }
            }
        }
    }

    /// The grid of `queries`, cells sized from `r`, the largest radius.
    fn build(queries: &[Query], r: f32) -> Self {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for q in queries {
            for k in 0..3 {
                lo[k] = lo[k].min(q.position[k] - q.radius);
                hi[k] = hi[k].max(q.position[k] + q.radius);
            }
        }
        let diag = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        let max_diag = diag[0].max(diag[1]).max(diag[2]);
        // pbrt: base resolution max extent / radius, scaled per axis.
        let base = f64::from(max_diag) / f64::from(r);
        let mut res = [1i32; 3];
        let mut cell = [0f32; 3];
        for k in 0..3 {
            let n = (base * f64::from(diag[k]) / f64::from(max_diag)).floor();
            res[k] = n.clamp(1.0, 1_048_576.0) as i32;
            cell[k] = diag[k] / res[k] as f32;
        }
        let size = queries.len().max(1);
        let mut grid = Self {
            lo,
            cell,
            res,
            starts: vec![0; size + 1],
            entries: Vec::new(),
        };
        // Counting sort into buckets: counts, offsets, then entries.
        let lists: Vec<Vec<usize>> = queries
            .par_iter()
            .map_init(Vec::new, |scratch, q| {
                grid.buckets_of(q.position, q.radius, scratch);
                scratch.clone()
            })
            .collect();
        for l in &lists {
            for &b in l {
                grid.starts[b + 1] += 1;
            }
        }
        for i in 0..size {
            grid.starts[i + 1] += grid.starts[i];
        }
        let mut cursor = grid.starts.clone();
        grid.entries = vec![0; grid.starts[size] as usize];
        for (qi, l) in lists.iter().enumerate() {
            for &b in l {
                grid.entries[cursor[b] as usize] = qi as u32;
                cursor[b] += 1;
            }
        }
        grid
    }

    fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.lo[k] + self.cell[k] * self.res[k] as f32)
    }
}

/// Per-query accumulators of one photon chunk.
struct Sums {
    flux: Vec<[f32; 3]>,
    hits: Vec<u32>,
    tested: u64,
}

/// Radiance by the hashed grid of query locations (see the module docs).
pub fn grid_radiance(queries: &[Query], photons: &[Photon]) -> PeerOutput {
    let mut out = empty(queries, photons);
    let t = Instant::now();
    let radius = largest_radius(queries);
    if !usable(queries, photons, radius) {
        return out;
    }
    let grid = QueryGrid::build(queries, radius);
    out.build = t.elapsed();
    let t = Instant::now();
    let chunks = rayon::current_num_threads().max(1);
    let chunk = photons.len().div_ceil(chunks);
    let parts: Vec<Sums> = photons
        .par_chunks(chunk)
        .map(|ps| {
            let mut s = Sums {
                flux: vec![[0.0; 3]; queries.len()],
                hits: vec![0; queries.len()],
                tested: 0,
            };
            for p in ps {
                if !grid.contains(p.position) {
                    continue;
                }
                let b = grid.bucket(grid.cell_of(p.position));
                let list = &grid.entries[grid.starts[b] as usize..grid.starts[b + 1] as usize];
                s.tested += list.len() as u64;
                for &qi in list {
                    let q = &queries[qi as usize];
                    if in_range(q, p) {
                        s.hits[qi as usize] += 1;
                        if accepts(q, p) {
                            let f = &mut s.flux[qi as usize];
                            f[0] += p.flux[0];
                            f[1] += p.flux[1];
                            f[2] += p.flux[2];
                        }
                    }
                }
            }
            s
        })
        .collect();
    let mut flux = vec![[0.0f32; 3]; queries.len()];
    for part in &parts {
        out.stats.pairs_tested += part.tested;
        for i in 0..queries.len() {
            out.hits[i] += part.hits[i];
            for k in 0..3 {
                flux[i][k] += part.flux[i][k];
            }
        }
    }
    for (i, q) in queries.iter().enumerate() {
        out.radiance[i] = radiance_of(q, flux[i]);
    }
    out.stats.pairs_in_range = out.hits.iter().map(|&h| u64::from(h)).sum();
    out.query = t.elapsed();
    out
}

/// Radiance by a kd-tree of photons and one radius search per query, with
/// the query's own radius (see the module docs).
pub fn kdtree_radiance(queries: &[Query], photons: &[Photon]) -> PeerOutput {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let mut out = empty(queries, photons);
    if !usable(queries, photons, largest_radius(queries)) {
        return out;
    }
    let t = Instant::now();
    let points: Vec<[f32; 3]> = photons.iter().map(|p| p.position).collect();
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice_parallel(&points) else {
        return out;
    };
    out.build = t.elapsed();
    let t = Instant::now();
    let per_query: Vec<([f32; 3], u32)> = queries
        .par_iter()
        .map(|q| {
            let r2 = q.radius_squared();
            if !(r2 > 0.0 && r2.is_finite()) {
                return ([0.0; 3], 0);
            }
            // A little more than r² (2^-10 relative), filtered exactly below.
            let wide = r2 * (1.0 + 1.0 / 1024.0);
            let found = tree
                .query(&q.position)
                .within::<SquaredEuclidean<f32>>(wide)
                .unsorted()
                .execute();
            let mut flux = [0.0f32; 3];
            let mut hits = 0u32;
            for item in found {
                let p = &photons[item.item as usize];
                if in_range(q, p) {
                    hits += 1;
                    if accepts(q, p) {
                        flux[0] += p.flux[0];
                        flux[1] += p.flux[1];
                        flux[2] += p.flux[2];
                    }
                }
            }
            (radiance_of(q, flux), hits)
        })
        .collect();
    for (i, (l, h)) in per_query.into_iter().enumerate() {
        out.radiance[i] = l;
        out.hits[i] = h;
    }
    out.stats.pairs_in_range = out.hits.iter().map(|&h| u64::from(h)).sum();
    out.query = t.elapsed();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn sets(seed: u64, clustered: bool) -> (Vec<Query>, Vec<Photon>) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let point = move |rng: &mut rand_pcg::Pcg64| -> [f32; 3] {
            if clustered && rng.random_bool(0.7) {
                [0, 1, 2].map(|_| 0.3 + 0.02 * rng.random::<f32>())
            } else {
                [rng.random(), rng.random(), rng.random::<f32>() * 0.1]
            }
        };
        let q = (0..4000)
            .map(|i| Query::new(point(&mut rng), [0.0, 0.0, 1.0], i, [1.0, 0.5, 0.25], 1.0))
            .collect();
        let p = (0..20000)
            .map(|_| {
                let z = if rng.random_bool(0.9) { 1.0 } else { -1.0 };
                Photon::facing(point(&mut rng), [0.0, 0.0, z], [rng.random(), 1.0, 0.5])
            })
            .collect();
        (q, p)
    }

    fn close(a: &[[f32; 3]], b: &[[f32; 3]]) {
        let scale = b.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
            assert!((x - y).abs() <= 1e-5 * scale, "{x} vs {y}");
        }
    }

    #[test]
    fn peers_return_the_brute_force_pairs_and_radiance() {
        for (seed, clustered) in [(1, false), (2, true)] {
            let (q, p) = sets(seed, clustered);
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed + 10);
            // One radius for all, then radii log-uniform over 100× around it.
            for (r, spread) in [(0.004f32, false), (0.03, false), (0.2, false), (0.03, true)] {
                let q: Vec<Query> = q
                    .iter()
                    .map(|x| {
                        let f = if spread {
                            10f32.powf(rng.random_range(-1.0..1.0))
                        } else {
                            1.0
                        };
                        x.with_radius(r * f)
                    })
                    .collect();
                let want: Vec<u32> = crate::brute_force_pairs(&q, &p)
                    .iter()
                    .map(|l| l.len() as u32)
                    .collect();
                let radiance = crate::brute_force_radiance(&q, &p);
                let grid = grid_radiance(&q, &p);
                assert_eq!(grid.hits, want, "grid r={r} spread={spread}");
                close(&grid.radiance, &radiance);
                assert!(grid.stats.pairs_tested >= grid.stats.pairs_in_range);
                let tree = kdtree_radiance(&q, &p);
                assert_eq!(tree.hits, want, "kd-tree r={r} spread={spread}");
                close(&tree.radiance, &radiance);
            }
        }
    }

    #[test]
    fn peers_handle_empty_and_degenerate_inputs() {
        let (q, p) = sets(3, false);
        let zero: Vec<Query> = q.iter().map(|x| x.with_radius(0.0)).collect();
        for out in [
            grid_radiance(&q, &[]),
            kdtree_radiance(&q, &[]),
            grid_radiance(&zero, &p),
            kdtree_radiance(&zero, &p),
        ] {
            assert!(out.hits.iter().all(|&h| h == 0));
        }
        let same: Vec<Query> = q
            .iter()
            .map(|x| Query {
                position: [0.5; 3],
                radius: 0.05,
                ..*x
            })
            .collect();
        let want: Vec<u32> = crate::brute_force_pairs(&same, &p)
            .iter()
            .map(|l| l.len() as u32)
            .collect();
        assert_eq!(grid_radiance(&same, &p).hits, want);
        assert_eq!(kdtree_radiance(&same, &p).hits, want);
    }
}
