//! The options of the benchmark commands, known to the command line in
//! every build (the commands themselves come with the `bench` feature).

use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub(crate) struct BenchSearchOneArgs {
    #[arg(long)]
    pub(crate) dump: PathBuf,
    #[arg(long)]
    pub(crate) scene_name: String,
    #[arg(long)]
    pub(crate) method: String,
    #[arg(long)]
    pub(crate) threads: usize,
    #[arg(long)]
    pub(crate) reps: usize,
    #[arg(long)]
    pub(crate) profile: bool,
}

#[derive(Args, Debug)]
pub(crate) struct BenchSearchArgs {
    /// Scenes whose passes are searched: built-in names (cornell-box, cornell-glass, spot-room) or
    /// scene files; `--scenes=` for none.
    #[arg(long, value_delimiter = ',', default_values_t = ["cornell-box".to_string(), "cornell-glass".to_string(),
        "spot-room".to_string()])]
    pub(crate) scenes: Vec<String>,
    /// Pass dumps (from dump-pass) to search as well.
    #[arg(long, value_delimiter = ',')]
    pub(crate) dumps: Vec<PathBuf>,
    /// Photon paths per pass, as multiples of --photons.
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 4.0, 16.0])]
    pub(crate) photon_scale: Vec<f64>,
    /// Photon paths per pass at scale 1.
    #[arg(long, default_value_t = 200_000)]
    pub(crate) photons: usize,
    /// Which pass of each scene (its radius shrinks with the pass).
    #[arg(long, default_value_t = 1)]
    pub(crate) pass: u32,
    /// Synthetic cases: photon counts (e.g. 1e5,1e6,1e7), each with every --synthetic-queries count.
    #[arg(long, value_delimiter = ',')]
    pub(crate) synthetic_photons: Vec<f64>,
    /// Query counts of the synthetic cases.
    #[arg(long, value_delimiter = ',', default_values_t = [65536usize])]
    pub(crate) synthetic_queries: Vec<usize>,
    /// Methods: recursive, whole-pass, bfs-cpu, vulkan, grid, kdtree, brute-force (the last only where
    /// queries x photons is at most 2e10).
    #[arg(long, value_delimiter = ',', default_values_t = ["recursive".to_string(), "bfs-cpu".to_string(),
        "vulkan".to_string(), "grid".to_string(), "kdtree".to_string()])]
    pub(crate) methods: Vec<String>,
    /// Also write the results as a Markdown table to this file.
    #[arg(long)]
    pub(crate) table: Option<PathBuf>,
    /// Also write an SVG plot of time against photon count (the synthetic cases with the
    /// first --synthetic-queries count) to this file.
    #[arg(long)]
    pub(crate) plot: Option<PathBuf>,
    /// Worker-thread counts (default: all cores).
    #[arg(long, value_delimiter = ',')]
    pub(crate) threads: Vec<usize>,
    /// Timed runs per measurement (the median is reported), after one warm-up run.
    #[arg(long, default_value_t = 3)]
    pub(crate) reps: usize,
    /// Rounds per case: every method measured once per round, the methods taking turns, and
    /// each reported as the median of its rounds (on a machine whose speed drifts, the ratios
    /// between methods vary less than with all of one method's runs in a row).
    #[arg(long, default_value_t = 1)]
    pub(crate) rounds: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Print where the Vulkan search spends its host time, per operation.
    #[arg(long)]
    pub(crate) profile: bool,
    /// Per-query radii: each case is also searched with its queries' radii spread over
    /// `S`× (log-uniform in [r/S, r] by a hash of the query index, r the pass radius; every
    /// method given the same radii), once per value; 1 is the one global radius.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub(crate) radius_spread: Vec<f64>,
}

#[derive(Args, Debug)]
pub(crate) struct BenchQualityArgs {
    /// Built-in scenes by name, or scene files (.toml, .gltf/.glb, .obj).
    #[arg(long, value_delimiter = ',', default_values_t = ["cornell-box".to_string(), "cornell-glass".to_string(), "spot-room".to_string()])]
    pub(crate) scenes: Vec<String>,
    /// Configurations, separated by `;`: ppm, path, hybrid or vcm, optionally with :key=value,... (alpha, radius, rscale, direct, lights, boundary, photons, glossy, pilot).
    #[arg(long, value_delimiter = ';', default_values_t = ["ppm".to_string(), "path".to_string()])]
    pub(crate) configs: Vec<String>,
    /// Checkpoints in seconds of render time (the last is each configuration's budget).
    #[arg(long, value_delimiter = ',', default_values_t = [10.0, 30.0, 60.0])]
    pub(crate) times: Vec<f64>,
    /// Render time of each scene's path-traced reference (rendered once, then cached).
    #[arg(long, default_value_t = 1200.0)]
    pub(crate) reference_time: f64,
    /// Where references are cached.
    #[arg(long, default_value = "target/quality-references")]
    pub(crate) cache: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Write the Markdown table here too.
    #[arg(long)]
    pub(crate) table: Option<PathBuf>,
    /// Write a log-log SVG plot of error against time.
    #[arg(long)]
    pub(crate) plot: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
}
