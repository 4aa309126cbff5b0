//! Which techniques pay where: each pixel's [`Mask`] chosen from the
//! render's own samples (after Grittmann, Yazici, Georgiev and Slusallek
//! 2022, "Efficiency-aware multiple importance sampling for bidirectional
//! rendering algorithms", who choose per pixel which techniques to run
//! from estimates of each choice's variance and cost).
//!
//! A pilot pass draws every technique's samples and weighs each of them
//! under the three masks with light paths at once, and traces the path
//! tracer's own sample beside them (a pixel with neither connections nor
//! merging is the path tracer's), so that per pixel it yields four
//! estimates of the pixel, each unbiased (but for merging's own bias):
//! what the pixel would have been with connections, merging, both or
//! neither. Over the pilot passes
//! [`Pilot`] sums per pixel each mask's estimate, its square, and its
//! cost: counts of rays, connections, light-tracing splats, merge queries
//! and pairs priced in [`Cost`] units (counts, not clock times, so that
//! the choice is the same at any thread count, on any machine).
//!
//! [`Pilot::decide`] then minimises the image's error at equal time: a
//! render of `n` passes has error `A / n` and time `B · n`, `A` the
//! pixels' variances weighed as the relative squared error weighs them
//! (`1 / (μ² + ε)`), `B` the cost of a pass, so at equal time its error is
//! `A · B / T`. Each pixel's mask (path tracing, connections, or every
//! technique: `CHOICES`) is chosen to minimise `A · B`: by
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
//! light seen through glass, connections cannot draw a caustic seen
//! through glass, and in a mask's own lane such a miss shows as a low
//! mean, not as variance. So the pilot also counts, per pixel, the light
//! of the image that the path tracer and connections cannot draw at all
//! (from the kinds of each path's vertices, [`super::mis::LightReach`]),
//! and each such miss, less what its noise explains, is charged as the
//! variance its bias would be at a long render's length (`BIAS_HORIZON`
//! passes): measured over the 5 × 5 window, or where it is more than
//! three standard deviations over a wider window (17 × 17, 65 × 65; dim
//! light found only as rare splats), over a window of up to 17 × 17.
//!
//! Where the masks chosen need light paths, probe passes with a share of
//! them ([`LIGHT_PATH_PROBE`]) choose again ([`Pilot::decide_with`]), and
//! the render keeps whichever choice is predicted better.
//!
//! A lane's mean may also stray from every technique's by more than what
//! it misses and what noise explains: its variance is underestimated (its
//! rare bright samples did not come in the window's pilot passes) or a
//! merging lane's bias differs. That straying is charged as the variance
//! it would be at the horizon's 256 passes, where it is larger than the
//! lane's measured variance.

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
    /// The luminance of the image (every technique's) from paths the path
    /// tracer (`[0]`) and connections (`[1]`) cannot draw (merging, and
    /// so every technique, draws every path).
    pub missed: [f32; 2],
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
    /// The sums of [`PilotSample::missed`] and its squares.
    missed: Vec<[f64; 2]>,
    missed2: Vec<[f64; 2]>,
    /// Per mask but every technique: the sum of the squares of its
    /// straying from every technique's lane beyond what it misses.
    stray2: Vec<[f64; 3]>,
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
    /// The predicted error × time of every pixel path-traced over that of
    /// the best choice with light paths (below 1: the path tracer is
    /// predicted better everywhere; it is taken below `1 / PATH_MARGIN`).
    pub path_ratio: f64,
    /// The predicted error × time of a pass with these masks (`A · B`),
    /// to compare with another pilot's choice.
    pub error_time: f64,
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
            "{} (predicted error x time {:.2}x of every technique everywhere; every pixel \
             path-traced {:.2}x of the best choice with light paths)",
            shares.join(", "),
            self.gain,
            self.path_ratio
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
/// The half sides of the wider windows over which a missed light too dim
/// to show over the 5 × 5 window is sought (light found only as rare
/// splats adds up to a significant miss there).
const WIDE_WINDOWS: [usize; 2] = [8, 32];
/// The widest window a miss's size is measured over (a wider window's
/// mean is diluted near a small caustic, and far from it is not this
/// pixel's).
const MAGNITUDE_WINDOW: usize = 8;
/// The squared number of standard deviations a miss must exceed over a
/// wider window.
const MISS_Z2: f64 = 9.0;
/// The render length, in passes, at which a mask's missed light is
/// charged as variance (`passes · missed²`): longer than [`HORIZON`], as
/// that bias does not go away with time.
const BIAS_HORIZON: f64 = 4096.0;
/// How much better than every pixel path-traced the choice must be
/// predicted to be to be taken: the prediction from a few pilot passes
/// errs, and on plain light most against the path tracer (its error falls
/// faster with passes than 8 passes show, and the light paths a mixed
/// choice needs cost more than their counts say, and merging's bias is
/// not counted). On cornell-box after 8 pilot passes with merging at the
/// first diffuse vertex only, a mixed choice predicted 1.78x better than
/// the path tracer measured 2.3x worse at 60 s (0.7 took it); with direct
/// light the light samples' too, predicted 2.59x better, measured 2.0x
/// worse (0.4 took it). Every other built-in scene predicts the path
/// tracer 8.5x worse or more.
const PATH_MARGIN: f64 = 0.25;
/// The masks a pixel may take ([`Mask::index`]): not merging without
/// connections. Merging alone saves only the connections' cost over every
/// technique (a seventh of it on cornell-box), and its variance is the one
/// a few pilot passes underestimate most: rare bright merges of caustic
/// photons after a camera path's diffuse bounce, which connections
/// otherwise carry. Measured on glass-spot at 30 s against 300 s of every
/// technique: rel MSE 5.0e-3 with it, 4.0e-3 without (its pixels single
/// bright sparkles on the floor); cornell-glass the same either way
/// (4.3e-3, 4.2e-3). The pilot still weighs its lane.
const CHOICES: [usize; 3] = [0, 1, 3];
/// After the pilot, where its choice needs light paths, [`PROBE_PASSES`]
/// probe passes weigh every technique with `1 / LIGHT_PATH_PROBE` of the
/// light paths, and the masks are chosen again from them (with the
/// pilot's gains with passes, which the probe is too short to measure);
/// the passes after take the probe's masks and share of the light paths
/// if its predicted error × time is below [`LIGHT_PATH_MARGIN`] of the
/// pilot's choice. Fewer light paths make a pass cheaper and move the
/// weights to the camera's techniques (light tracing's and merging's
/// grow with the light paths): on spot-room, a room lit by a tiny lamp,
/// rel MSE at 30 s 2.8e-4 with one light path per pixel, 5.6e-5 with
/// 5 000 (of 65 536 pixels); on glass-spot, whose caustic only light
/// paths draw, 3.1e-3 against 6.7e-3 with 4 096. The probe measures the
/// share rather than modelling it: scaling the light paths' variance by
/// their count (measured apart, from the spread between the even and the
/// odd light paths) predicted no gain on spot-room, and the probe's
/// masks differ (there: connections 92%, every technique 6%, against
/// 69% and 28%).
pub const LIGHT_PATH_PROBE: u32 = 16;
/// Probe passes.
pub const PROBE_PASSES: u32 = 4;
/// No probe where more of the image than this only merging draws
/// ([`Pilot::merged_only_share`]): fewer light paths draw that light more
/// sparsely, and the probe passes' own noise there stays in the image
/// (glass-spot, 2.7% of its light: rel MSE 4.2e-3 with the probe against
/// 3.4e-3 without, at 30 s).
pub const PROBE_MERGED_ONLY_MAX: f64 = 0.01;
/// How much better the probe's choice must be predicted to be taken: its
/// 4 passes predict roughly (metal-caustic: predicted 0.75× the pilot's
/// choice, measured 1.25× at 30 s against a 300 s every-technique render;
/// spot-room: predicted 0.18×, measured 0.2×).
pub const LIGHT_PATH_MARGIN: f64 = 0.5;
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
            missed: vec![[0.0; 2]; n],
            missed2: vec![[0.0; 2]; n],
            stray2: vec![[0.0; 3]; n],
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
            let finite = |l: f32| if l.is_finite() { f64::from(l) } else { 0.0 };
            let lum = p.lum.map(finite);
            let missed = p.missed.map(finite);
            for (k, m) in missed.into_iter().enumerate() {
                self.missed[i][k] += m;
                self.missed2[i][k] += m * m;
            }
            for k in 0..3 {
                let d = lum[k] - lum[3] + missed.get(k).copied().unwrap_or(0.0);
                self.stray2[i][k] += d * d;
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

    /// The share of the image's light (every technique's) that only
    /// merging draws, over the pilot passes: light from paths connections
    /// cannot draw ([`PilotSample::missed`]`[1]`).
    pub fn merged_only_share(&self) -> f64 {
        let missed: f64 = self.missed.iter().map(|m| m[1]).sum();
        let image: f64 = self.sum.iter().map(|s| s[3]).sum();
        if image > 0.0 {
            missed / image
        } else {
            0.0
        }
    }

    /// How much faster than `1 / n` each mask's error falls, as these
    /// pilot passes measure it (the batches of `BATCHES`, weighed by their own
    /// means).
    pub fn measured_gains(&self) -> [f64; 4] {
        if self.passes < 2 {
            return [1.0; 4];
        }
        let n = f64::from(self.passes);
        let mean: Vec<[f64; 4]> = self.sum.iter().map(|s| s.map(|v| v / n)).collect();
        let weight: Vec<f64> = self
            .window(&mean)
            .iter()
            .map(|m| 1.0 / (m[3] * m[3] + REL_MSE_EPSILON))
            .collect();
        self.gains(&weight)
    }

    /// Chooses each pixel's mask (see the module documentation). Needs two
    /// pilot passes at least (a variance); with fewer every pixel keeps
    /// every technique.
    pub fn decide(&self) -> Decision {
        self.decide_with(None)
    }

    /// [`Pilot::decide`], with the gains with passes of `gains` where given
    /// (a probe too short to measure its own: [`LIGHT_PATH_PROBE`]).
    pub fn decide_with(&self, gains: Option<[f64; 4]>) -> Decision {
        let pixels = self.sum.len();
        if self.passes < 2 || pixels == 0 {
            return Decision {
                masks: vec![Mask::ALL; pixels],
                counts: [0, 0, 0, pixels],
                gain: 1.0,
                path_ratio: f64::INFINITY,
                error_time: f64::INFINITY,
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
        let gains = gains.unwrap_or_else(|| self.gains(&weight));
        for v in &mut var {
            for k in 0..4 {
                v[k] /= gains[k];
            }
        }
        // Each pixel's missed light per pass, and its variance, over
        // every window a miss is sought or measured over.
        let widen =
            |v: &[[f64; 2]]| -> Vec<[f64; 4]> { v.iter().map(|m| [m[0] / n, m[1] / n, 0.0, 0.0]).collect() };
        let missed = widen(&self.missed);
        let missed_var: Vec<[f64; 4]> = self
            .missed
            .iter()
            .zip(&self.missed2)
            .map(|(s, s2)| {
                let v = |k: usize| ((s2[k] - s[k] * s[k] / n) / (n - 1.0)).max(0.0);
                [v(0), v(1), 0.0, 0.0]
            })
            .collect();
        let mut scales = vec![WINDOW, MAGNITUDE_WINDOW];
        scales.extend(WIDE_WINDOWS);
        scales.sort_unstable();
        scales.dedup();
        let windows: Vec<_> = scales
            .iter()
            .map(|&r| (r, self.window_of(&missed, r), self.window_of(&missed_var, r)))
            .collect();
        let at = |r: usize| windows.iter().find(|w| w.0 == r).expect("every scale windowed");
        // Each mask's straying from every technique's lane beyond what it
        // misses, and the variance of one pass's straying.
        let missed_of = |p: usize, k: usize| self.missed[p].get(k).copied().unwrap_or(0.0);
        let (stray, stray_var): (Vec<[f64; 4]>, Vec<[f64; 4]>) = (0..pixels)
            .map(|p| {
                let (s, s2) = (&self.sum[p], &self.stray2[p]);
                let (mut d, mut v) = ([0.0; 4], [0.0; 4]);
                for k in 0..3 {
                    let t = s[k] - s[3] + missed_of(p, k);
                    d[k] = t / n;
                    v[k] = ((s2[k] - t * t / n) / (n - 1.0)).max(0.0);
                }
                (d, v)
            })
            .unzip();
        let (stray, stray_var) = (self.window(&stray), self.window(&stray_var));
        for (i, v) in var.iter_mut().enumerate() {
            // Samples behind a window's mean: its pixels' pilot passes.
            let samples = |r: usize| {
                let span = |c: usize, len: usize| (c + r).min(len - 1) - c.saturating_sub(r) + 1;
                n * (span(i % w, w) * span(i / w, h)) as f64
            };
            for k in 0..3 {
                let d2 = (stray[i][k] * stray[i][k] - stray_var[i][k] / samples(WINDOW)).max(0.0);
                v[k] = v[k].max(HORIZON * d2);
            }
            for k in 0..2 {
                // Over the narrowest window where the miss is
                // significant (at most MAGNITUDE_WINDOW), or over the
                // 5 × 5 window.
                let r = [WINDOW, WIDE_WINDOWS[0], WIDE_WINDOWS[1]]
                    .into_iter()
                    .find(|&r| {
                        let (_, m, mv) = at(r);
                        m[i][k] * m[i][k] * samples(r) > MISS_Z2 * mv[i][k]
                    })
                    .map_or(WINDOW, |r| r.min(MAGNITUDE_WINDOW));
                let (_, m, mv) = at(r);
                let bias2 = (m[i][k] * m[i][k] - mv[i][k] / samples(r)).max(0.0);
                v[k] += BIAS_HORIZON * bias2;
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
                let best = CHOICES
                    .into_iter()
                    .fold(0, |best, k| if score(k) < score(best) { k } else { best });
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
        let path_ratio = if a * b > 0.0 {
            a_none * b_none / (a * b)
        } else {
            f64::INFINITY
        };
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
            path_ratio,
            error_time: a * b,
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
    /// reads `lum(pass, p)` per mask at the costs `cost`, the path tracer
    /// and connections missing nothing.
    fn pilot(passes: u32, lum: impl Fn(u32, usize) -> [f32; 4], cost: [f32; 4]) -> Pilot {
        pilot_missing(passes, |j, p| (lum(j, p), [0.0; 2]), cost)
    }

    /// A pilot whose pixel `p` reads `lum(pass, p)`, each mask's estimate
    /// and the light the path tracer and connections miss.
    fn pilot_missing(passes: u32, lum: impl Fn(u32, usize) -> ([f32; 4], [f32; 2]), cost: [f32; 4]) -> Pilot {
        let n = (SIDE * SIDE) as usize;
        let mut pilot = Pilot::new(SIDE, SIDE);
        for j in 1..=passes {
            let samples: Vec<PilotSample> = (0..n)
                .map(|p| {
                    let (lum, missed) = lum(j, p);
                    PilotSample { lum, cost, missed }
                })
                .collect();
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

    /// Whether pixel `p` is in the middle square of the image.
    fn middle(p: usize) -> bool {
        let (x, y) = (p as u32 % SIDE, p as u32 / SIDE);
        (16..32).contains(&x) && (16..32).contains(&y)
    }

    /// The masks chosen for a caustic in the middle square that reads
    /// `1 + noise` there (`0.3 + noise / amp` outside, every mask alike),
    /// seen by the masks as `inside` says (their estimates and misses).
    fn caustic(amp: f32, inside: impl Fn(f32) -> ([f32; 4], [f32; 2])) -> Decision {
        pilot_missing(
            8,
            |j, p| {
                let noise = amp * (uniform(u64::from(j) << 32 | p as u64) - 0.5) as f32;
                if middle(p) {
                    inside(1.0 + noise)
                } else {
                    ([0.3 + 0.1 * noise; 4], [0.0; 2])
                }
            },
            COSTS,
        )
        .decide()
    }

    /// Asserts `ok` of every mask in the middle square.
    fn in_the_middle(d: &Decision, ok: impl Fn(Mask) -> bool) {
        for (p, m) in d.masks.iter().enumerate() {
            assert!(!middle(p) || ok(*m), "pixel {p}: {}", d.summary());
        }
    }

    #[test]
    fn a_caustic_the_path_tracer_misses_is_not_path_traced() {
        // In the middle square the path tracer reads nothing (it cannot
        // draw the caustic), the other masks read 1 with little noise:
        // its low noise must not win it those pixels.
        let d = caustic(0.02, |v| ([0.0, v, v, v], [v, 0.0]));
        in_the_middle(&d, |m| m != Mask::NONE);
        // Outside, all masks agree: the cheapest connections pay there
        // once light paths are traced anyway (the path tracer's own
        // window reaches two pixels into the caustic).
        assert!(d.counts[0] > 0, "{}", d.summary());
    }

    #[test]
    fn a_small_miss_is_charged_as_a_bias_that_stays() {
        // The path tracer misses 3% of every pixel's light and costs a
        // twentieth of connections and their light paths: charged as the
        // bias it is (it does not fall with passes), the miss outweighs
        // the saving; taken for the lanes' straying alone (the miss not
        // counted), it does not.
        let lum = |j: u32, p: usize| {
            let v = 0.5 + 0.3 * (uniform(u64::from(j) << 32 | p as u64) - 0.5) as f32;
            [v, v + 0.015, v + 0.015, v + 0.015]
        };
        let counted = pilot_missing(8, |j, p| (lum(j, p), [0.015, 0.0]), COSTS).decide();
        assert_eq!(counted.counts[0], 0, "{}", counted.summary());
        let blind = pilot(8, lum, COSTS).decide();
        assert_eq!(blind.counts[0], (SIDE * SIDE) as usize, "{}", blind.summary());
    }

    #[test]
    fn a_caustic_connections_miss_is_merged() {
        // A caustic seen through glass: only merging draws it; the path
        // tracer and connections read nothing there.
        let d = caustic(0.3, |v| ([0.0, 0.0, v, v], [v, v]));
        in_the_middle(&d, |m| m.merge);
    }

    #[test]
    fn dim_light_only_light_paths_find_is_not_path_traced_either() {
        // Light the path tracer cannot sample (a point light seen through
        // glass), dim and spread over the image, found by the light paths
        // as rare bright splats: per pixel and pass a 2% chance of 2.5
        // (a mean of 0.05 over the 0.5 both find). Per pixel and window
        // its miss is noise; over a wider window it is not.
        let p = pilot_missing(
            8,
            |j, p| {
                let u = uniform(u64::from(j) << 32 | p as u64);
                let base = 0.5 + 0.1 * (uniform(u64::from(j) << 33 | p as u64) - 0.5) as f32;
                let splat = if u < 0.02 { 2.5 } else { 0.0 };
                let v = base + splat;
                ([base, v, v, v], [splat, 0.0])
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
