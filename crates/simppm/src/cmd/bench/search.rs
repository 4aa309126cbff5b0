//! `simppm bench-search`: the range-search methods timed on the same passes.
//!
//! A case is one pass of a scene (the query locations and photons the
//! renderer would search, at some photon count) or a synthetic set. Every
//! method searches it `reps` times after one untimed warm-up run; the median
//! is reported with the method's pairs tested per pair in range and its peak
//! memory (growth of the resident set over the run, from
//! `/proc/self/status` VmHWM after resetting it through
//! `/proc/self/clear_refs`; on lavapipe the device memory is host memory, so
//! it is included). Every method's per-query pair counts are checked against
//! the first method's: a disagreement is an error, not a row.

use simppm::error::{Error, Result};
use simppm_scheduler::{self as bfs, BfsParams, CpuBackend};
use simppm_search::{Photon, Query, SearchParams, SearchStats};
use std::time::Instant;

/// A search method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The recursive simultaneous search, photons streamed in blocks (the
    /// renderer's CPU path).
    Recursive,
    /// The recursive simultaneous search over the whole pass at once (the
    /// tree the breadth-first form mirrors).
    WholePass,
    /// The breadth-first simultaneous search on the CPU (the kernels' twins).
    BfsCpu,
    /// The breadth-first simultaneous search on Vulkan.
    Vulkan,
    /// A hashed uniform grid of query locations (pbrt's SPPM).
    Grid,
    /// A kd-tree of photons with a radius search per query (kiddo).
    KdTree,
    /// Every pair (small cases only).
    BruteForce,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 7] = [
        Method::Recursive,
        Method::WholePass,
        Method::BfsCpu,
        Method::Vulkan,
        Method::Grid,
        Method::KdTree,
        Method::BruteForce,
    ];

    /// Its name on the command line and in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Method::Recursive => "recursive",
            Method::WholePass => "whole-pass",
            Method::BfsCpu => "bfs-cpu",
            Method::Vulkan => "vulkan",
            Method::Grid => "grid",
            Method::KdTree => "kdtree",
            Method::BruteForce => "brute-force",
        }
    }

    /// The method named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// The inputs of one measurement.
#[derive(Clone, Debug)]
pub struct Case {
    /// Scene name (or `synthetic-…`).
    pub scene: String,
    /// Query locations.
    pub queries: Vec<Query>,
    /// Photons.
    pub photons: Vec<Photon>,
    /// The largest search radius of its queries (each query carries its
    /// own).
    pub radius: f32,
}

/// `case` with its queries' radii spread over `spread`×: query `i` gets
/// `r · spread^(−u_i)`, `r` the case's radius and `u_i` in [0, 1) a hash of
/// `i` (log-uniform in [r/spread, r], neighbours unrelated: a rule that
/// does not follow the photon density, so no method is favoured by it).
/// A spread of 1 is the case itself; the scene name says the spread.
pub fn spread_radii(case: &Case, spread: f32) -> Case {
    if spread == 1.0 {
        return case.clone();
    }
    let queries = case
        .queries
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let mut h = (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            h ^= h >> 31;
            h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
            h ^= h >> 29;
            let u = (h >> 40) as f32 / (1u64 << 24) as f32;
            q.with_radius(case.radius * spread.powf(-u))
        })
        .collect();
    Case {
        scene: format!("{} (radii r/{spread}..r)", case.scene),
        queries,
        photons: case.photons.clone(),
        radius: case.radius,
    }
}

/// One row of the results.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Measurement {
    /// Scene name.
    pub scene: String,
    /// Photons searched.
    pub photons: usize,
    /// Query locations searched.
    pub queries: usize,
    /// Worker threads.
    pub threads: usize,
    /// Method name.
    pub method: String,
    /// Median wall time of one search (seconds).
    pub median_s: f64,
    /// Median time building the structure (zero for the simultaneous
    /// searches, which build none: partitioning is the search).
    pub build_s: f64,
    /// Median time searching it.
    pub query_s: f64,
    /// Pairs closer than the radius.
    pub pairs_in_range: u64,
    /// Pairs whose distance was computed (`None` for the kd-tree, whose
    /// crate does not count them).
    pub pairs_tested: Option<u64>,
    /// Peak memory growth during the timed runs (bytes).
    pub peak_bytes: u64,
    /// FNV-1a digest of the per-query radiance bits, for the simultaneous
    /// searches (recursive, bfs-cpu, vulkan), which must agree bit for bit;
    /// `None` for the peers, whose sums run in another order.
    #[serde(default)]
    pub radiance_digest: Option<u64>,
}

impl Measurement {
    /// One method's measurements of one case in several rounds (at least
    /// one) as one: the median of the rounds' times (each phase on its
    /// own), the largest memory peak; the counts are the first round's
    /// (every round searches the same pass).
    pub fn of_rounds(rounds: &[Measurement]) -> Measurement {
        let mut row = rounds[0].clone();
        let median = |f: fn(&Measurement) -> f64| {
            let mut v: Vec<f64> = rounds.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            let n = v.len();
            if n % 2 == 1 {
                v[n / 2]
            } else {
                0.5 * (v[n / 2 - 1] + v[n / 2])
            }
        };
        row.median_s = median(|m| m.median_s);
        row.build_s = median(|m| m.build_s);
        row.query_s = median(|m| m.query_s);
        row.peak_bytes = rounds.iter().map(|m| m.peak_bytes).max().unwrap_or(0);
        row
    }

    /// Pairs tested per pair in range.
    pub fn tests_per_hit(&self) -> Option<f64> {
        self.pairs_tested
            .map(|t| t as f64 / (self.pairs_in_range.max(1)) as f64)
    }
}

/// Resident-set peak tracking through procfs (Linux); zero elsewhere.
fn reset_peak() -> u64 {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    status_kib("VmRSS:")
}

fn status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<u64>().ok()))
        })
        .unwrap_or(0)
        * 1024
}

/// The open Vulkan backend, when the Vulkan method is measured.
pub type Vulkan = simppm_vulkan::VulkanSearch;

/// One search.
struct Run {
    stats: SearchStats,
    /// The breadth-first methods: the most bytes of search buffers held.
    schedule_bytes: u64,
    /// Build phase (peers).
    build_s: f64,
    /// The simultaneous searches: digest of the radiance bits.
    digest: Option<u64>,
}

/// A simultaneous search's statistics, the schedule's peak bytes and the
/// digest of its radiance.
type Simultaneous = (SearchStats, u64, Option<u64>);

/// FNV-1a over the bits of every radiance value.
fn digest(radiance: &[[f32; 3]]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for v in radiance.iter().flatten() {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// One search: its statistics and, for the breadth-first methods, the most
/// bytes of search buffers the schedule held.
fn run_once(method: Method, case: &Case, vulkan: Option<&mut Vulkan>) -> Result<Run> {
    let run = |(stats, schedule_bytes, digest)| Run {
        stats,
        schedule_bytes,
        build_s: 0.0,
        digest,
    };
    run_method(method, case, vulkan).map(|r| match r {
        Ok(x) => run(x),
        Err(peer) => peer,
    })
}

fn run_method(method: Method, case: &Case, vulkan: Option<&mut Vulkan>) -> Result<Result<Simultaneous, Run>> {
    let params = SearchParams::new(case.radius);
    let peer = |out: simppm_search::peers::PeerOutput, tested: bool| {
        let mut stats = out.stats;
        if !tested {
            stats.pairs_tested = 0;
        }
        Err(Run {
            stats,
            schedule_bytes: 0,
            build_s: out.build.as_secs_f64(),
            digest: None,
        })
    };
    Ok(match method {
        Method::Grid => peer(
            simppm_search::peers::grid_radiance(&case.queries, &case.photons),
            true,
        ),
        Method::KdTree => peer(
            simppm_search::peers::kdtree_radiance(&case.queries, &case.photons),
            false,
        ),
        Method::BruteForce => {
            let pairs = simppm_search::brute_force_pairs(&case.queries, &case.photons);
            let _ = simppm_search::brute_force_radiance(&case.queries, &case.photons);
            let stats = SearchStats {
                queries: case.queries.len() as u64,
                photons: case.photons.len() as u64,
                pairs_in_range: pairs.iter().map(|p| p.len() as u64).sum(),
                pairs_tested: case.queries.len() as u64 * case.photons.len() as u64,
                ..SearchStats::default()
            };
            Ok((stats, 0, None))
        }
        _ => Ok(run_simultaneous(method, case, vulkan, &params)?),
    })
}

fn run_simultaneous(
    method: Method,
    case: &Case,
    vulkan: Option<&mut Vulkan>,
    params: &SearchParams,
) -> Result<Simultaneous> {
    match method {
        Method::Recursive => {
            let (radiance, stats) = simppm_search::radiance(&case.queries, &case.photons, params);
            Ok((stats, 0, Some(digest(&radiance))))
        }
        Method::WholePass => {
            let (radiance, stats) = simppm_search::whole_pass_radiance(&case.queries, &case.photons, params);
            Ok((stats, 0, Some(digest(&radiance))))
        }
        Method::BfsCpu => {
            let out = bfs::search(
                &mut CpuBackend::default(),
                &case.queries,
                &case.photons,
                &BfsParams::new(case.radius),
            )
            .map_err(|e| match e {})?;
            Ok((out.stats, out.peak_bytes, Some(digest(&out.radiance))))
        }
        Method::Vulkan => {
            let v = vulkan.ok_or_else(|| Error::Vulkan("no Vulkan device open".into()))?;
            let out = bfs::search(v, &case.queries, &case.photons, &BfsParams::new(case.radius))
                .map_err(|e| Error::Vulkan(e.to_string()))?;
            Ok((out.stats, out.peak_bytes, Some(digest(&out.radiance))))
        }
        _ => Err(Error::Settings(format!(
            "{} is not a simultaneous search",
            method.name()
        ))),
    }
}

/// Measures `method` on `case` with `threads` worker threads: one warm-up
/// run, then `reps` timed runs. (The Vulkan search runs on the device: its
/// host side is single-threaded and takes no worker pool.)
pub fn measure(
    case: &Case,
    method: Method,
    threads: usize,
    reps: usize,
    vulkan: Option<&mut Vulkan>,
) -> Result<Measurement> {
    if method == Method::Vulkan {
        return measure_here(case, method, threads, reps, vulkan);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Settings(format!("cannot start {threads} worker threads: {e}")))?;
    pool.install(|| measure_here(case, method, threads, reps, None))
}

fn measure_here(
    case: &Case,
    method: Method,
    threads: usize,
    reps: usize,
    mut vulkan: Option<&mut Vulkan>,
) -> Result<Measurement> {
    // The peak covers the warm-up too: memory that the allocator keeps
    // after it would otherwise hide the method's footprint.
    let base = reset_peak();
    let first = run_once(method, case, vulkan.as_deref_mut())?;
    let stats = first.stats;
    let mut schedule_peak = first.schedule_bytes;
    let mut times = Vec::with_capacity(reps);
    let mut builds = Vec::with_capacity(reps);
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let run = run_once(method, case, vulkan.as_deref_mut())?;
        schedule_peak = schedule_peak.max(run.schedule_bytes);
        times.push(t.elapsed().as_secs_f64());
        builds.push(run.build_s);
        let s = run.stats;
        if s.pairs_in_range != stats.pairs_in_range || run.digest != first.digest {
            return Err(Error::Settings(format!(
                "{}: runs disagree on the pairs in range or the radiance",
                method.name()
            )));
        }
    }
    let peak = status_kib("VmHWM:").saturating_sub(base).max(schedule_peak);
    // The run of median time gives the phases.
    let mut order: Vec<usize> = (0..times.len()).collect();
    order.sort_by(|&a, &b| times[a].total_cmp(&times[b]));
    let m = order[order.len() / 2];
    Ok(Measurement {
        scene: case.scene.clone(),
        photons: case.photons.len(),
        queries: case.queries.len(),
        threads,
        method: method.name().to_string(),
        median_s: times[m],
        build_s: builds[m],
        query_s: times[m] - builds[m],
        pairs_in_range: stats.pairs_in_range,
        pairs_tested: (method != Method::KdTree).then_some(stats.pairs_tested),
        peak_bytes: peak,
        radiance_digest: first.digest,
    })
}

/// A synthetic case: `photons` photons and `queries` query locations
/// uniform on the six faces of the unit cube (surfaces, as in a closed
/// room), with the radius that holds 64 photons per query on average.
pub fn synthetic(photons: usize, queries: usize, seed: u64) -> Case {
    // A small PCG-style generator: the case must not depend on a crate's
    // stream across versions.
    let mut state = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 40) as f32) / (1u64 << 24) as f32
    };
    let mut on_face = move || {
        let face = ((next() * 6.0) as usize).min(5);
        let (u, v) = (next(), next());
        let (axis, side) = (face / 2, (face % 2) as f32);
        let mut p = [0.0f32; 3];
        p[axis] = side;
        p[(axis + 1) % 3] = u;
        p[(axis + 2) % 3] = v;
        let mut n = [0.0f32; 3];
        n[axis] = 1.0 - 2.0 * side;
        (p, n)
    };
    let radius = (64.0 * 6.0 / (std::f64::consts::PI * photons.max(1) as f64)).sqrt() as f32;
    let qs = (0..queries)
        .map(|i| {
            let (p, n) = on_face();
            Query::new(p, n, i as u32, [0.5, 0.5, 0.5], radius)
        })
        .collect();
    let ps = (0..photons)
        .map(|_| {
            let (p, n) = on_face();
            Photon::facing(p, n, [1e-3, 1e-3, 1e-3])
        })
        .collect();
    Case {
        scene: "synthetic-box".to_string(),
        queries: qs,
        photons: ps,
        radius,
    }
}

/// The results as a Markdown table.
pub fn markdown(rows: &[Measurement]) -> String {
    let mut s = String::from(
        "| scene | photons | queries | threads | method | median | build | query | tests/hit | peak memory |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let tph = r.tests_per_hit().map_or("—".to_string(), |t| format!("{t:.2}"));
        s += &format!(
            "| {} | {} | {} | {} | {} | {:.1} ms | {:.1} ms | {:.1} ms | {} | {:.1} MiB |\n",
            r.scene,
            r.photons,
            r.queries,
            r.threads,
            r.method,
            r.median_s * 1e3,
            r.build_s * 1e3,
            r.query_s * 1e3,
            tph,
            r.peak_bytes as f64 / (1 << 20) as f64
        );
    }
    s
}

/// A plot of time against photon count, one line per method (and thread
/// count), for the rows of `scene` and `queries` query locations, as SVG.
pub fn svg_plot(rows: &[Measurement], scene: &str, queries: usize) -> Result<String> {
    use plotters::prelude::*;
    let rows: Vec<&Measurement> = rows
        .iter()
        .filter(|r| r.scene == scene && r.queries == queries)
        .collect();
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in &rows {
        let name = format!(
            "{} ({} thread{})",
            r.method,
            r.threads,
            if r.threads == 1 { "" } else { "s" }
        );
        let point = (r.photons as f64, r.median_s);
        match series.iter_mut().find(|s| s.0 == name) {
            Some(s) => s.1.push(point),
            None => series.push((name, vec![point])),
        }
    }
    if series.is_empty() {
        return Err(Error::Settings(format!(
            "no results for {scene} with {queries} queries to plot"
        )));
    }
    let (x0, x1) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.photons as f64), b.max(r.photons as f64))
    });
    let (y0, y1) = rows.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.median_s), b.max(r.median_s))
    });
    let mut svg = String::new();
    {
        let plot_error = |e: &dyn std::fmt::Display| Error::Settings(format!("plot: {e}"));
        let root = SVGBackend::with_string(&mut svg, (800, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("range search, {scene}, {queries} queries"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (x0 * 0.8..x1 * 1.25).log_scale(),
                (y0 * 0.7..y1 * 1.4).log_scale(),
            )
            .map_err(|e| plot_error(&e))?;
        chart
            .configure_mesh()
            .x_desc("photons")
            .y_desc("seconds per search")
            .draw()
            .map_err(|e| plot_error(&e))?;
        for (i, (name, mut points)) in series.into_iter().enumerate() {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let colour = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                .map_err(|e| plot_error(&e))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            chart
                .draw_series(points.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| plot_error(&e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| plot_error(&e))?;
        root.present().map_err(|e| plot_error(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(median: f64, build: f64, peak: u64) -> Measurement {
        Measurement {
            scene: "s".into(),
            photons: 10,
            queries: 5,
            threads: 2,
            method: "grid".into(),
            median_s: median,
            build_s: build,
            query_s: median - build,
            pairs_in_range: 7,
            pairs_tested: Some(9),
            peak_bytes: peak,
            radiance_digest: None,
        }
    }

    /// Rounds combine to the median time of each phase and the largest
    /// peak, whatever order the rounds came in.
    #[test]
    fn rounds_combine_to_medians_and_the_largest_peak() {
        let three = [row(3.0, 1.0, 10), row(1.0, 0.5, 30), row(2.0, 0.25, 20)];
        let m = Measurement::of_rounds(&three);
        assert_eq!(
            (m.median_s, m.build_s, m.query_s, m.peak_bytes),
            (2.0, 0.5, 1.75, 30)
        );
        let two = [row(4.0, 1.0, 5), row(2.0, 1.0, 6)];
        let m = Measurement::of_rounds(&two);
        assert_eq!((m.median_s, m.query_s, m.peak_bytes), (3.0, 2.0, 6));
        let one = Measurement::of_rounds(&three[..1]);
        assert_eq!((one.median_s, one.peak_bytes, one.pairs_in_range), (3.0, 10, 7));
    }
}
