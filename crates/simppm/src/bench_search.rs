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

use crate::error::{Error, Result};
use simppm_scheduler::bfs::{self, BfsParams, CpuBackend};
use simppm_scheduler::{Photon, Query, SearchParams, SearchStats};
use std::time::Instant;

/// A search method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The recursive simultaneous search (the renderer's CPU path).
    Recursive,
    /// The breadth-first simultaneous search on the CPU (the kernels' twins).
    BfsCpu,
    /// The breadth-first simultaneous search on Vulkan.
    Vulkan,
}

impl Method {
    /// Every method, in table order.
    pub const ALL: [Method; 3] = [Method::Recursive, Method::BfsCpu, Method::Vulkan];

    /// Its name on the command line and in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Method::Recursive => "recursive",
            Method::BfsCpu => "bfs-cpu",
            Method::Vulkan => "vulkan",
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
    /// Search radius.
    pub radius: f32,
}

/// One row of the results.
#[derive(Clone, Debug, serde::Serialize)]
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
    pub method: &'static str,
    /// Median wall time of one search (seconds).
    pub median_s: f64,
    /// Pairs closer than the radius.
    pub pairs_in_range: u64,
    /// Pairs whose distance was computed.
    pub pairs_tested: u64,
    /// Peak memory growth during the timed runs (bytes).
    pub peak_bytes: u64,
}

impl Measurement {
    /// Pairs tested per pair in range.
    pub fn tests_per_hit(&self) -> f64 {
        self.pairs_tested as f64 / (self.pairs_in_range.max(1)) as f64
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

/// One search: its statistics and, for the breadth-first methods, the most
/// bytes of search buffers the schedule held.
fn run_once(method: Method, case: &Case, vulkan: Option<&mut Vulkan>) -> Result<(SearchStats, u64)> {
    let params = SearchParams::new(case.radius);
    match method {
        Method::Recursive => {
            let (_, stats) = simppm_scheduler::radiance(&case.queries, &case.photons, &params);
            Ok((stats, 0))
        }
        Method::BfsCpu => {
            let out = bfs::search(
                &mut CpuBackend::default(),
                &case.queries,
                &case.photons,
                &BfsParams::new(case.radius),
                None,
            )
            .map_err(|e| match e {})?;
            Ok((out.stats, out.peak_bytes))
        }
        Method::Vulkan => {
            let v = vulkan.ok_or_else(|| Error::Vulkan("no Vulkan device open".into()))?;
            let out = bfs::search(
                v,
                &case.queries,
                &case.photons,
                &BfsParams::new(case.radius),
                None,
            )
            .map_err(|e| Error::Vulkan(e.to_string()))?;
            Ok((out.stats, out.peak_bytes))
        }
    }
}

/// Measures `method` on `case` with `threads` worker threads: one warm-up
/// run, then `reps` timed runs.
pub fn measure(
    case: &Case,
    method: Method,
    threads: usize,
    reps: usize,
    mut vulkan: Option<&mut Vulkan>,
) -> Result<Measurement> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Settings(format!("cannot start {threads} worker threads: {e}")))?;
    pool.install(|| {
        // The peak covers the warm-up too: memory that the allocator keeps
        // after it would otherwise hide the method's footprint.
        let base = reset_peak();
        let (stats, mut schedule_peak) = run_once(method, case, vulkan.as_deref_mut())?;
        let mut times = Vec::with_capacity(reps);
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            let (s, p) = run_once(method, case, vulkan.as_deref_mut())?;
            schedule_peak = schedule_peak.max(p);
            times.push(t.elapsed().as_secs_f64());
            if s.pairs_in_range != stats.pairs_in_range {
                return Err(Error::Settings(format!(
                    "{}: runs disagree on the pairs in range",
                    method.name()
                )));
            }
        }
        let peak = status_kib("VmHWM:").saturating_sub(base).max(schedule_peak);
        times.sort_by(f64::total_cmp);
        Ok(Measurement {
            scene: case.scene.clone(),
            photons: case.photons.len(),
            queries: case.queries.len(),
            threads,
            method: method.name(),
            median_s: times[times.len() / 2],
            pairs_in_range: stats.pairs_in_range,
            pairs_tested: stats.pairs_tested,
            peak_bytes: peak,
        })
    })
}
