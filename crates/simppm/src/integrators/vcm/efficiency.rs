//! Which techniques pay where: each pixel's [`Mask`] chosen from the
//! render's own samples (after Grittmann, Yazici, Georgiev and Slusallek
//! 2022, "Efficiency-aware multiple importance sampling for bidirectional
//! rendering algorithms", who choose per pixel which techniques to run
//! from estimates of each choice's variance and cost).
//!
//! A pilot pass draws every technique's samples and weighs each of them
//! under all four masks at once, so that per pixel it yields four
//! estimates of the same pixel from the same samples, each unbiased (but
//! for merging's own bias): what the pixel would have been with
//! connections, merging, both or neither. Over the pilot passes
//! [`Pilot`] sums per pixel each mask's estimate, its square, and its
//! cost: counts of rays, connections, light-tracing splats, merge queries
//! and pairs priced in [`Cost`] units (counts, not clock times, so that
//! the choice is the same at any thread count, on any machine).
//!
//! [`Pilot::decide`] then minimises the image's error at equal time: a
//! render of `n` passes has error `A / n` and time `B · n`, `A` the
//! pixels' variances weighed as the relative squared error weighs them
//! (`1 / (μ² + ε)`), `B` the cost of a pass, so at equal time its error is
//! `A · B / T`. Each pixel's mask is chosen to minimise `A · B`: by
//! coordinate descent on its linearisation (a pixel picks the mask
//! minimising `w V / A + C / B` for the current totals `A` and `B`), then
//! against every pixel path-traced, where no light path need be traced at
//! all, which wins unless the choice is predicted better by a margin
//! (`PATH_MARGIN`). Variances and costs are averaged over a 5 × 5 window
//! (a pixel's own few pilot samples are too noisy to choose by), and each
//! mask's variance is scaled by how much faster than `1 / n` its error
//! falls (`Pilot::gains`).
//!
//! A mask may miss light outright: the path tracer cannot sample a point
//! light seen through glass, and in the pilot shows the miss as a low
//! mean, not as variance. So a mask's straying from another lane (`STRAY`),
//! less what the difference's noise explains, is charged as the variance
//! that bias would be at a render's length: each mask against every
//! technique over the 5 × 5 window, and the path tracer against
//! connections over wider windows (17 × 17, 65 × 65) where the straying
//! is more than three standard deviations, for dim light found only as
//! rare splats, at 4096 passes.

use super::mis::Mask;
use crate::film::compare::REL_MSE_EPSILON;
use glam::Vec3;

/// The prices of a pass's work in units of one camera ray traced to its
/// hit, fitted to the times of passes with each mask everywhere (1
/// thread, cornell-box at 256 × 256: 86, 201, 350 and 407 ms a pass for
/// path, connect, merge and all; the model predicts 1 : 2.6 : 4.0 : 4.7,
/// measured 1 : 2.3 : 4.1 : 4.7). A merged camera vertex costs most: its
/// record, its query through the search.
#[derive(Debug)]
pub struct Cost;

impl Cost {
    /// A camera path's segment traced to its hit.
    pub const RAY: f32 = 1.0;
    /// A shadow ray (a light sample, a light vertex connected to the eye).
    pub const SHADOW: f32 = 0.6;
    /// A connection of a camera vertex with a light vertex: two BSDF
    /// evaluations and a shadow ray.
    pub const CONNECT: f32 = 0.4;
    /// A camera vertex merged: its record, its query through the range
    /// search.
    pub const QUERY: f32 = 4.5;
    /// A pair of vertices merged (in range).
    pub const PAIR: f32 = 0.1;
    /// A light path's segment traced to its hit, its vertex made.
    pub const LIGHT_RAY: f32 = 1.5;
    /// A light vertex stored and searched.
    pub const PHOTON: f32 = 0.5;
}

/// Luminance (Rec. 709), the measure of a pixel's estimate here.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// A pilot pass's findings at one pixel, per mask (at [`Mask::index`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PilotSample {
    /// The estimate's luminance.
    pub lum: [f32; 4],
    /// Its cost in [`Cost`] units.
    pub cost: [f32; 4],
}

/// The sums over pilot passes `1..=passes` (a render's first passes)
/// from which the masks are chosen. Sums are added in pass order and
/// pixel by pixel, so they do not depend on the thread count.
#[derive(Clone, Debug, PartialEq)]
pub struct Pilot {
    width: usize,
    height: usize,
    passes: u32,
    sum: Vec<[f64; 4]>,
    sum2: Vec<[f64; 4]>,
    /// Per pair of [`STRAY`]: the sum of the squared differences of its
    /// two lanes.
    diff2: Vec<[f64; 4]>,
    /// Per batch size of [`BATCHES`]: the running sum of the batch under
    /// way, and the sum of the squares of the batches done.
    batch: [Vec<[f64; 4]>; 2],
    batch2: [Vec<[f64; 4]>; 2],
    cost: Vec<[f64; 4]>,
    light_cost: f64,
}

/// The masks chosen, and how many pixels took each.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    /// One per pixel.
    pub masks: Vec<Mask>,
    /// Pixels per mask ([`Mask::index`]).
    pub counts: [usize; 4],
    /// The predicted error × time of a pass with these masks over that of
    /// every technique everywhere (below 1: the choice pays).
    pub gain: f64,
}

impl Decision {
    /// A line for the render's report: the share of each mask.
    pub fn summary(&self) -> String {
        let n = self.masks.len().max(1) as f64;
        let shares: Vec<String> = (0..4)
            .map(|k| {
                format!(
                    "{} {:.0}%",
                    Mask::EVERY[k].name(),
                    100.0 * self.counts[k] as f64 / n
                )
            })
            .collect();
        format!(
            "{} (predicted error x time {:.2}x of all techniques)",
            shares.join(", "),
            self.gain
        )
    }
}

/// Half the side of the window statistics are averaged over.
const WINDOW: usize = 2;
/// The batch sizes (in passes) whose means' variances measure how the
/// error falls with passes ([`Pilot::gains`]).
const BATCHES: [u32; 2] = [2, 4];
/// The render length, in passes, the masks are chosen for.
const HORIZON: f64 = 256.0;
/// The steepest fall of variance × passes with passes believed: `n^-0.5`.
const MAX_SLOPE: f64 = 0.5;
/// The largest gain believed either way.
const MAX_GAIN: f64 = 16.0;
/// The pairs of lanes `(k, r, scales, z2, horizon)` whose difference shows
/// light lane `k` misses, measured over windows of the half sides
/// `scales`, charged where its square exceeds `z2` times its variance, as
/// variance at `horizon` passes. Each mask against every technique over
/// the 5 × 5 window, charged whatever its significance (less what noise
/// explains; merging's own bias at edges counts too); the path tracer
/// against connections (both unbiased, so a difference is light the path
/// tracer cannot sample: a point light through glass) over wider windows,
/// where dim light found only as rare splats adds up to a significant
/// miss, charged where significant as a bias that stays.
const STRAY: [(usize, usize, &[usize], f64, f64); 4] = [
    (0, 3, &[WINDOW], 0.0, HORIZON),
    (1, 3, &[WINDOW], 0.0, HORIZON),
    (2, 3, &[WINDOW], 0.0, HORIZON),
    (0, 1, &[8, 32], STRAY_Z2, BIAS_HORIZON),
];
/// The widest window a significant straying's size is measured over.
const MAGNITUDE_WINDOW: usize = 8;
/// The squared number of standard deviations a straying must exceed.
const STRAY_Z2: f64 = 9.0;
/// The render length, in passes, at which a significant straying of the
/// path tracer from connections is charged as variance (`passes ·
/// straying²`): longer than [`HORIZON`], as that bias does not go away
/// with time. Against every technique a straying may be merging's own
/// bias (at edges, shrinking with the radius), charged at [`HORIZON`].
const BIAS_HORIZON: f64 = 4096.0;
/// How much better than every pixel path-traced the choice must be
/// predicted to be to be taken: the prediction from a few pilot passes
/// errs, and on plain light most against the path tracer (its error falls
/// faster with passes than 8 passes show, and the light paths a mixed
/// choice needs cost more than their counts say).
const PATH_MARGIN: f64 = 0.7;
/// Rounds of the coordinate descent at most.
const ROUNDS: usize = 16;

impl Pilot {
    /// No pilot pass yet, for a `width` × `height` image.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            width: width as usize,
            height: height as usize,
            passes: 0,
            sum: vec![[0.0; 4]; n],
            sum2: vec![[0.0; 4]; n],
            diff2: vec![[0.0; 4]; n],
            batch: [vec![[0.0; 4]; n], vec![[0.0; 4]; n]],
            batch2: [vec![[0.0; 4]; n], vec![[0.0; 4]; n]],
            cost: vec![[0.0; 4]; n],
            light_cost: 0.0,
        }
    }

    /// Pilot passes summed.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// Adds the next pilot pass: its samples (one per pixel) and the cost
    /// of its light paths ([`super::VcmPass::light_cost`]).
    ///
    /// # Panics
    /// Where the samples are not one per pixel.
    pub fn add(&mut self, samples: &[PilotSample], light_cost: [f32; 2]) {
        assert_eq!(samples.len(), self.sum.len(), "one pilot sample per pixel");
        for (i, p) in samples.iter().enumerate() {
            // A non-finite sample (a degenerate path) counts as none.
            let lum = p.lum.map(|l| if l.is_finite() { f64::from(l) } else { 0.0 });
            for (q, (k, r, _, _, _)) in STRAY.into_iter().enumerate() {
                self.diff2[i][q] += (lum[k] - lum[r]) * (lum[k] - lum[r]);
            }
            for (k, l) in lum.into_iter().enumerate() {
                self.sum[i][k] += l;
                self.sum2[i][k] += l * l;
                for b in 0..2 {
                    self.batch[b][i][k] += l;
                }
                self.cost[i][k] += f64::from(p.cost[k]);
            }
        }
        self.light_cost += f64::from(light_cost[0]) + f64::from(light_cost[1]);
        self.passes += 1;
        for (b, size) in BATCHES.into_iter().enumerate() {
            if self.passes.is_multiple_of(size) {
                for (run, sq) in self.batch[b].iter_mut().zip(&mut self.batch2[b]) {
                    for k in 0..4 {
                        sq[k] += run[k] * run[k];
                        run[k] = 0.0;
                    }
                }
            }
        }
    }

    /// How much faster than `1 / n` each mask's error falls with passes:
    /// `A(1) / A(n)` at the horizon `n` = [`HORIZON`], `A(b)` the
    /// weighted variance of means of `b` passes (times `b`). Measured at
    /// the two batch sizes of [`BATCHES`] and extrapolated as a power of
    /// `b` from there. Every mask's camera paths are drawn from scrambled
    /// Sobol sequences over passes, so a pixel's passes are stratified and
    /// its mean converges faster than independent samples would; how much
    /// faster depends on the technique (the path tracer's own light
    /// samples gain most, a light path met by chance least).
    fn gains(&self, weight: &[f64]) -> [f64; 4] {
        let n = f64::from(self.passes);
        let mut per_pass = [0.0f64; 4];
        for p in 0..self.sum.len() {
            for k in 0..4 {
                let s = self.sum[p][k];
                per_pass[k] += weight[p] * ((self.sum2[p][k] - s * s / n) / (n - 1.0)).max(0.0);
            }
        }
        let mut a = [[0.0f64; 4]; 2];
        for (b, size) in BATCHES.into_iter().enumerate() {
            let m = f64::from(self.passes / size);
            if m < 2.0 {
                return [1.0; 4];
            }
            let size = f64::from(size);
            for p in 0..self.sum.len() {
                for k in 0..4 {
                    // The sum over the completed batches alone.
                    let s = self.sum[p][k] - self.batch[b][p][k];
                    let v = ((self.batch2[b][p][k] - s * s / m) / ((m - 1.0) * size)).max(0.0);
                    a[b][k] += weight[p] * v;
                }
            }
        }
        let mut g = [1.0; 4];
        let (small, large) = (f64::from(BATCHES[0]), f64::from(BATCHES[1]));
        for k in 0..4 {
            if !(a[0][k] > 0.0 && a[1][k] > 0.0 && per_pass[k] > 0.0) {
                continue;
            }
            let slope = ((a[0][k] / a[1][k]).ln() / (large / small).ln()).clamp(0.0, MAX_SLOPE);
            g[k] = (per_pass[k] / a[1][k] * (HORIZON / large).powf(slope)).clamp(1.0 / MAX_GAIN, MAX_GAIN);
        }
        g
    }

    /// Averages `per_pixel` over each pixel's window.
    fn window(&self, per_pixel: &[[f64; 4]]) -> Vec<[f64; 4]> {
        self.window_of(per_pixel, WINDOW)
    }

    /// Averages `per_pixel` over each pixel's window of half side `r`.
    fn window_of(&self, per_pixel: &[[f64; 4]], r: usize) -> Vec<[f64; 4]> {
        let (w, h) = (self.width, self.height);
        let mut rows = vec![[0.0; 4]; w * h];
        for y in 0..h {
            for x in 0..w {
                let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
                let mut s = [0.0; 4];
                for v in &per_pixel[y * w + a..=y * w + b] {
                    for k in 0..4 {
                        s[k] += v[k];
                    }
                }
                rows[y * w + x] = s.map(|v| v / (b - a + 1) as f64);
            }
        }
        let mut out = vec![[0.0; 4]; w * h];
        for y in 0..h {
            let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
            for x in 0..w {
                let mut s = [0.0; 4];
                for yy in a..=b {
                    for k in 0..4 {
                        s[k] += rows[yy * w + x][k];
                    }
                }
                out[y * w + x] = s.map(|v| v / (b - a + 1) as f64);
            }
        }
        out
    }

    /// Chooses each pixel's mask (see the module documentation). Needs two
    /// pilot passes at least (a variance); with fewer every pixel keeps
    /// every technique.
    pub fn decide(&self) -> Decision {
        let pixels = self.sum.len();
        if self.passes < 2 || pixels == 0 {
            return Decision {
                masks: vec![Mask::ALL; pixels],
                counts: [0, 0, 0, pixels],
                gain: 1.0,
            };
        }
        let n = f64::from(self.passes);
        let mean: Vec<[f64; 4]> = self.sum.iter().map(|s| s.map(|v| v / n)).collect();
        let var: Vec<[f64; 4]> = self
            .sum
            .iter()
            .zip(&self.sum2)
            .map(|(s, s2)| {
                let mut v = [0.0; 4];
                for k in 0..4 {
                    v[k] = ((s2[k] - s[k] * s[k] / n) / (n - 1.0)).max(0.0);
                }
                v
            })
            .collect();
        let cost: Vec<[f64; 4]> = self.cost.iter().map(|c| c.map(|v| v / n)).collect();
        let (mean, mut var, cost) = (self.window(&mean), self.window(&var), self.window(&cost));
        // Samples behind a window's mean: its pixels' pilot passes.
        let (w, h) = (self.width, self.height);
        let weight: Vec<f64> = mean
            .iter()
            .map(|m| 1.0 / (m[3] * m[3] + REL_MSE_EPSILON))
            .collect();
        let gains = self.gains(&weight);
        for v in &mut var {
            for k in 0..4 {
                v[k] /= gains[k];
            }
        }
        // Per pair of lanes: each pixel's difference of means, and the
        // variance of one pass's difference.
        let diff: Vec<[f64; 4]> = self
            .sum
            .iter()
            .map(|s| {
                let mut d = [0.0; 4];
                for (q, (k, r, _, _, _)) in STRAY.into_iter().enumerate() {
                    d[q] = (s[k] - s[r]) / n;
                }
                d
            })
            .collect();
        let vd: Vec<[f64; 4]> = self
            .sum
            .iter()
            .zip(&self.diff2)
            .map(|(s, d2)| {
                let mut v = [0.0; 4];
                for (q, (k, r, _, _, _)) in STRAY.into_iter().enumerate() {
                    let d = s[k] - s[r];
                    v[q] = ((d2[q] - d * d / n) / (n - 1.0)).max(0.0);
                }
                v
            })
            .collect();
        let mut scales: Vec<usize> = STRAY.iter().flat_map(|p| p.2.iter().copied()).collect();
        scales.push(MAGNITUDE_WINDOW);
        scales.sort_unstable();
        scales.dedup();
        let windows: Vec<_> = scales
            .iter()
            .map(|&r| (r, self.window_of(&diff, r), self.window_of(&vd, r)))
            .collect();
        let at = |r: usize| windows.iter().find(|w| w.0 == r).expect("every scale windowed");
        for (i, v) in var.iter_mut().enumerate() {
            // Samples behind a window's mean: its pixels' pilot passes.
            let samples = |r: usize| {
                let span = |c: usize, len: usize| (c + r).min(len - 1) - c.saturating_sub(r) + 1;
                n * (span(i % w, w) * span(i / w, h)) as f64
            };
            for (q, (k, _, rs, z2, horizon)) in STRAY.into_iter().enumerate() {
                let Some(&r) = rs.iter().find(|&&r| {
                    let (_, d, vd) = at(r);
                    d[i][q] * d[i][q] * samples(r) > z2 * vd[i][q]
                }) else {
                    continue;
                };
                // How much is missing here: over a window no wider than
                // MAGNITUDE_WINDOW (a wide window's mean is diluted
                // near a small caustic, and far from it is not this
                // pixel's), less what noise explains.
                let m = r.min(MAGNITUDE_WINDOW);
                let (_, d, vd) = at(m);
                let missing = (d[i][q] * d[i][q] - vd[i][q] / samples(m)).max(0.0);
                v[k] = v[k].max(horizon * missing);
            }
        }
        let light_cost = self.light_cost / n;
        let totals = |masks: &[usize]| -> (f64, f64) {
            let mut a = 0.0;
            let mut b = 0.0;
            let mut lights = false;
            for (p, &m) in masks.iter().enumerate() {
                a += weight[p] * var[p][m];
                b += cost[p][m];
                lights |= Mask::EVERY[m].needs_light_paths();
            }
            (a, b + if lights { light_cost } else { 0.0 })
        };
        let all = vec![3usize; pixels];
        let (a_all, b_all) = totals(&all);
        let mut masks = all;
        let (mut a, mut b) = (a_all, b_all);
        for _ in 0..ROUNDS {
            if !(a > 0.0 && b > 0.0) {
                break;
            }
            let mut changed = false;
            for (p, m) in masks.iter_mut().enumerate() {
                let score = |k: usize| weight[p] * var[p][k] / a + cost[p][k] / b;
                let best = (0..4).fold(0, |best, k| if score(k) < score(best) { k } else { best });
                changed |= best != *m;
                *m = best;
            }
            (a, b) = totals(&masks);
            if !changed {
                break;
            }
        }
        let none = vec![0usize; pixels];
        let (a_none, b_none) = totals(&none);
        if a_none * b_none * PATH_MARGIN <= a * b {
            (masks, a, b) = (none, a_none, b_none);
        }
        let mut counts = [0; 4];
        for &m in &masks {
            counts[m] += 1;
        }
        let base = a_all * b_all;
        Decision {
            masks: masks.into_iter().map(|m| Mask::EVERY[m]).collect(),
            counts,
            gain: if base > 0.0 { a * b / base } else { 1.0 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform number in [0, 1) from a counter (splitmix64).
    fn uniform(i: u64) -> f64 {
        let mut z = i.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The radical inverse of `j` in base 2.
    fn van_der_corput(j: u32) -> f64 {
        f64::from(j.reverse_bits()) / 4_294_967_296.0
    }

    const SIDE: u32 = 48;

    /// A pilot of `passes` passes over a `SIDE`² image whose pixel `p`
    /// reads `lum(pass, p)` per mask at the costs `cost`.
    fn pilot(passes: u32, lum: impl Fn(u32, usize) -> [f32; 4], cost: [f32; 4]) -> Pilot {
        let n = (SIDE * SIDE) as usize;
        let mut pilot = Pilot::new(SIDE, SIDE);
        for j in 1..=passes {
            let samples: Vec<PilotSample> = (0..n).map(|p| PilotSample { lum: lum(j, p), cost }).collect();
            pilot.add(&samples, [50.0 * n as f32, 10.0 * n as f32]);
        }
        pilot
    }

    /// Path tracing, connections, merging, all: the prices of a pass.
    const COSTS: [f32; 4] = [3.0, 8.0, 12.0, 14.0];

    #[test]
    fn too_few_pilot_passes_keep_every_technique() {
        let p = pilot(1, |_, _| [1.0; 4], COSTS);
        let d = p.decide();
        assert!(d.masks.iter().all(|&m| m == Mask::ALL));
        assert_eq!(d.counts, [0, 0, 0, (SIDE * SIDE) as usize]);
        assert_eq!(d.gain, 1.0);
    }

    #[test]
    fn equal_noise_everywhere_goes_to_the_cheapest_path_tracer() {
        // Every mask the same unbiased noisy estimate: path tracing costs
        // least and needs no light paths.
        let p = pilot(
            8,
            |j, p| {
                let v = 0.5 + 0.4 * (uniform(u64::from(j) << 32 | p as u64) - 0.5) as f32;
                [v; 4]
            },
            COSTS,
        );
        let d = p.decide();
        assert_eq!(d.counts[0], (SIDE * SIDE) as usize, "{}", d.summary());
        // Costs 3 against 14 + 60 of light paths a pixel, equal noise.
        assert!((d.gain - 3.0 / 74.0).abs() < 1e-9, "gain {}", d.gain);
    }

    #[test]
    fn a_caustic_the_path_tracer_misses_is_not_path_traced() {
        // In the middle square the path tracer reads nothing (it missed
        // the caustic in every pilot pass), the other masks read 1 with
        // little noise: its low noise must not win it those pixels.
        let caustic = |p: usize| {
            let (x, y) = (p as u32 % SIDE, p as u32 / SIDE);
            (16..32).contains(&x) && (16..32).contains(&y)
        };
        let p = pilot(
            8,
            |j, p| {
                let noise = 0.02 * (uniform(u64::from(j) << 32 | p as u64) - 0.5) as f32;
                let v = if caustic(p) { 1.0 } else { 0.3 } + noise;
                [if caustic(p) { 0.0 } else { v }, v, v, v]
            },
            COSTS,
        );
        let d = p.decide();
        for (p, m) in d.masks.iter().enumerate() {
            if caustic(p) {
                assert_ne!(*m, Mask::NONE, "pixel {p} path-traced: {}", d.summary());
            }
        }
        // Outside, all masks agree: the cheapest connections pay there
        // once light paths are traced anyway (the path tracer's own
        // window reaches two pixels into the caustic).
        assert!(d.counts[0] > 0, "{}", d.summary());
    }

    #[test]
    fn dim_light_only_light_paths_find_is_not_path_traced_either() {
        // Light the path tracer cannot sample (a point light seen through
        // glass), dim and spread over the image, found by the light paths
        // as rare bright splats: per pixel and pass a 2% chance of 2.5
        // (a mean of 0.05 over the 0.5 both find). Per pixel and window
        // its miss is noise; over a wider window it is not.
        let p = pilot(
            8,
            |j, p| {
                let u = uniform(u64::from(j) << 32 | p as u64);
                let base = 0.5 + 0.1 * (uniform(u64::from(j) << 33 | p as u64) - 0.5) as f32;
                let v = base + if u < 0.02 { 2.5 } else { 0.0 };
                [base, v, v, v]
            },
            COSTS,
        );
        let d = p.decide();
        assert!(
            d.counts[0] < (SIDE * SIDE) as usize / 10,
            "a 10% darker image path-traced: {}",
            d.summary()
        );
    }

    #[test]
    fn independent_noise_in_each_lane_is_not_taken_for_missed_light() {
        // Each lane its own unbiased noise: the path tracer's a little
        // noisier, at a third of the cost of connections. Its straying
        // from the all-techniques lane is noise and must not be charged.
        let p = pilot(
            8,
            |j, p| {
                let noise = |lane: u64, amp: f32| {
                    amp * (uniform(u64::from(j) << 40 | lane << 32 | p as u64) - 0.5) as f32
                };
                let (a, b) = (0.5 + noise(0, 0.6), 0.5 + noise(1, 0.5));
                [a, b, b, b]
            },
            [10.0, 12.0, 13.0, 14.0],
        );
        let d = p.decide();
        assert_eq!(d.counts[0], (SIDE * SIDE) as usize, "{}", d.summary());
    }

    #[test]
    fn independent_passes_gain_nothing_stratified_passes_gain() {
        let n = (SIDE * SIDE) as usize;
        let weight = vec![1.0; n];
        // Mask 0: independent uniforms; mask 1: a van der Corput sequence
        // over passes, rotated per pixel (means of 2^k passes stratified).
        let p = pilot(
            8,
            |j, p| {
                let iid = uniform(u64::from(j) << 32 | p as u64) as f32;
                let strat = (van_der_corput(j - 1) + uniform(p as u64 + (1 << 40))).fract() as f32;
                [iid, strat, iid, strat]
            },
            COSTS,
        );
        let g = p.gains(&weight);
        for k in [0, 2] {
            assert!((0.75..1.33).contains(&g[k]), "independent: gain {}", g[k]);
        }
        for k in [1, 3] {
            assert!(g[k] > 2.0 && g[k] <= MAX_GAIN, "stratified: gain {}", g[k]);
        }
    }
}
