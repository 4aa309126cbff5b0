//! Sample generation and warping.
//!
//! Camera paths draw from an Owen-scrambled Sobol sequence (sobol_burley):
//! sample index = pass, seed = hash(pixel, user seed). Photon paths draw from
//! it with sample index = photon index within the pass, seed = hash(pass, user
//! seed), a fresh scramble per pass. Dimensions beyond the sequence's 256 fall
//! back to a hash. Every sample is a pure function of its indices, so images
//! do not depend on the thread count.

use glam::Vec3;
use std::f32::consts::PI;

/// A 32-bit integer hash (lowbias32 by Chris Wellons' hash prospector).
#[inline]
pub fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hashes several words into one.
#[inline]
pub fn hash_words(words: &[u32]) -> u32 {
    words
        .iter()
        .fold(0x9e37_79b9u32, |h, &w| hash32(h ^ w.wrapping_add(0x632b_e5ab)))
}

/// The stream of sample values of one path.
#[derive(Clone, Debug)]
pub struct PathSampler {
    index: u32,
    seed: u32,
    /// Next dimension set of four to draw.
    set: u32,
    buffer: [f32; 4],
    /// Values of `buffer` already used.
    used: usize,
}

/// Sobol indices per scramble: sobol_burley takes indices below 2^16.
const INDICES_PER_SEED: u32 = 1 << 16;

impl PathSampler {
    /// The sampler of sample `index` of the sequence scrambled by `seed`.
    pub fn new(index: u64, seed: u32) -> Self {
        let block = (index / u64::from(INDICES_PER_SEED)) as u32;
        Self {
            index: (index % u64::from(INDICES_PER_SEED)) as u32,
            seed: hash_words(&[seed, block]),
            set: 0,
            buffer: [0.0; 4],
            used: 4,
        }
    }

    /// The next value in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        if self.used == 4 {
            let set = self.set;
            self.set += 1;
            self.buffer = if set < sobol_burley::NUM_DIMENSION_SETS_4D {
                sobol_burley::sample_4d(self.index, set, self.seed)
            } else {
                std::array::from_fn(|k| {
                    let h = hash_words(&[self.index, set, k as u32, self.seed]);
                    (h >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
                })
            };
            self.used = 0;
        }
        self.used += 1;
        self.buffer[self.used - 1]
    }

    /// The next two values.
    #[inline]
    pub fn next2(&mut self) -> [f32; 2] {
        [self.next_1d(), self.next_1d()]
    }
}

/// An orthonormal basis around a unit normal (Duff et al. 2017).
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// A cosine-distributed direction around unit `n` (pdf cos θ / π).
#[inline]
pub fn cosine_hemisphere(n: Vec3, u: [f32; 2]) -> Vec3 {
    let r = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let (t, b) = basis(n);
    let z = (1.0 - u[0]).max(0.0).sqrt();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
}

/// Barycentric coordinates of a uniform point on a triangle.
#[inline]
pub fn uniform_triangle(u: [f32; 2]) -> (f32, f32) {
    let s = u[0].sqrt();
    (1.0 - s, u[1] * s)
}

/// A discrete distribution over items by weight, sampled by inverting its CDF.
#[derive(Clone, Debug)]
pub struct Distribution {
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution {
    /// The distribution proportional to `weights` (each finite and >= 0).
    pub fn new(weights: impl IntoIterator<Item = f64>) -> Self {
        let mut total = 0.0;
        let cdf = weights
            .into_iter()
            .map(|w| {
                total += w;
                total
            })
            .collect();
        Self { cdf, total }
    }

    /// Sum of the weights.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// The item for `u` in [0, 1) and its probability.
    pub fn sample(&self, u: f32) -> (usize, f64) {
        let target = f64::from(u) * self.total;
        let i = self.cdf.partition_point(|&c| c <= target).min(self.cdf.len() - 1);
        (i, self.pdf(i))
    }

    /// Probability of item `i`.
    pub fn pdf(&self, i: usize) -> f64 {
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        (self.cdf[i] - lo) / self.total
    }
}
