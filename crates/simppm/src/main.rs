//! The `simppm` command line.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use simppm::film::state::{state_path, Fingerprint, RenderState};
use simppm::film::{preview_path, Film, MAX_PASS};
use simppm::integrators::ppm::DirectLight;
use simppm::io::output::OutputLock;
use simppm::{BackendChoice, Integrator, PassReport, RenderSettings, Renderer, Scene};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Passes rendered when neither --passes nor --time is given.
const DEFAULT_PASSES: u32 = 128;

mod cmd;
use cmd::*;

#[derive(Parser, Debug)]
#[command(
    name = "simppm",
    version,
    about = "Progressive photon mapping with a simultaneous hierarchical range search"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene (the embedded Cornell box when no SCENE is given).
    Render(RenderArgs),
    /// Write one pass's query locations and photons to a file (format in docs/ARCHITECTURE.md).
    DumpPass(DumpArgs),
    /// Sum render states of pass ranges into the image of their union.
    Merge(MergeArgs),
    /// Compare an image with a reference: relative MSE, RMSE, luminance ratio, an error map.
    Compare(CompareArgs),
    /// List the Vulkan devices (name, type, driver, subgroup size, memory).
    Devices,
    /// Measure the Vulkan kernels (scan, segmented scan, boxes, compaction) against a buffer copy.
    BenchKernels(BenchKernelsArgs),
    /// Time the range-search methods on the same passes (dumped or generated from scenes).
    BenchSearch(BenchSearchArgs),
    /// Image error against a long path-traced reference at equal render time, per configuration.
    BenchQuality(BenchQualityArgs),
    /// One measurement of bench-search, in a process of its own (prints one JSON object).
    #[command(hide = true)]
    BenchSearchOne(BenchSearchOneArgs),
}

#[derive(Args, Debug)]
struct BenchSearchOneArgs {
    #[arg(long)]
    dump: PathBuf,
    #[arg(long)]
    scene_name: String,
    #[arg(long)]
    method: String,
    #[arg(long)]
    threads: usize,
    #[arg(long)]
    reps: usize,
    #[arg(long)]
    profile: bool,
}

#[derive(Args, Debug)]
struct BenchSearchArgs {
    /// Scenes whose passes are searched: built-in names (cornell-box, cornell-glass, spot-room) or
    /// scene files; `--scenes=` for none.
    #[arg(long, value_delimiter = ',', default_values_t = ["cornell-box".to_string(), "cornell-glass".to_string(),
        "spot-room".to_string()])]
    scenes: Vec<String>,
    /// Pass dumps (from dump-pass) to search as well.
    #[arg(long, value_delimiter = ',')]
    dumps: Vec<PathBuf>,
    /// Photon paths per pass, as multiples of --photons.
    #[arg(long, value_delimiter = ',', default_values_t = [1.0, 4.0, 16.0])]
    photon_scale: Vec<f64>,
    /// Photon paths per pass at scale 1.
    #[arg(long, default_value_t = 200_000)]
    photons: usize,
    /// Which pass of each scene (its radius shrinks with the pass).
    #[arg(long, default_value_t = 1)]
    pass: u32,
    /// Synthetic cases: photon counts (e.g. 1e5,1e6,1e7), each with every --synthetic-queries count.
    #[arg(long, value_delimiter = ',')]
    synthetic_photons: Vec<f64>,
    /// Query counts of the synthetic cases.
    #[arg(long, value_delimiter = ',', default_values_t = [65536usize])]
    synthetic_queries: Vec<usize>,
    /// Methods: recursive, whole-pass, bfs-cpu, vulkan, grid, kdtree, brute-force (the last only where
    /// queries x photons is at most 2e10).
    #[arg(long, value_delimiter = ',', default_values_t = ["recursive".to_string(), "bfs-cpu".to_string(),
        "vulkan".to_string(), "grid".to_string(), "kdtree".to_string()])]
    methods: Vec<String>,
    /// Also write the results as a Markdown table to this file.
    #[arg(long)]
    table: Option<PathBuf>,
    /// Also write an SVG plot of time against photon count (the synthetic cases with the
    /// first --synthetic-queries count) to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Worker-thread counts (default: all cores).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<usize>,
    /// Timed runs per measurement (the median is reported), after one warm-up run.
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Rounds per case: every method measured once per round, the methods taking turns, and
    /// each reported as the median of its rounds (on a machine whose speed drifts, the ratios
    /// between methods vary less than with all of one method's runs in a row).
    #[arg(long, default_value_t = 1)]
    rounds: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Print where the Vulkan search spends its host time, per operation.
    #[arg(long)]
    profile: bool,
}

#[derive(Args, Debug)]
struct BenchKernelsArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Element counts as powers of two.
    #[arg(long, value_delimiter = ',', default_values_t = [16u32, 20, 24])]
    log2_sizes: Vec<u32>,
    /// Timed runs per measurement (the median is reported).
    #[arg(long, default_value_t = 7)]
    reps: usize,
    /// Also print, per algorithm and size, each kernel's GPU time in one run (timestamps).
    #[arg(long)]
    profile: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Switch {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum DirectArg {
    /// Next-event estimation (shadow rays); photons carry only bounced light.
    Nee,
    /// Photons straight from the lights carry the direct light too.
    Photons,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum IntegratorArg {
    /// Progressive photon mapping.
    Ppm,
    /// Reference path tracer (next-event estimation).
    Path,
}

#[derive(Args, Debug)]
struct SceneArgs {
    /// Scene: a .toml description, a .gltf/.glb (its own camera and lights) or a bare .obj (framed by a default camera).
    scene: Option<PathBuf>,
    /// Photon paths per pass.
    #[arg(long, default_value_t = 200_000)]
    photons: usize,
    /// Initial search radius r0 in scene units (default: from scene size and pixel footprint).
    #[arg(long, value_parser = parse_f32)]
    radius: Option<f32>,
    /// Radius schedule exponent: r_k^2 = r0^2 * k^(alpha-1).
    #[arg(long, default_value_t = simppm::integrators::ppm::DEFAULT_ALPHA)]
    alpha: f32,
    /// Seed of all random choices.
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Longest light path in bounces (scattering events between light and eye), in every integrator.
    #[arg(long, default_value_t = 16)]
    max_depth: u32,
    /// Direct light in the photon mapper: next-event estimation at the query locations, or photons.
    #[arg(long, value_enum, default_value_t = DirectArg::Nee)]
    direct: DirectArg,
    /// Light samples (shadow rays) per query location and pass with --direct nee.
    #[arg(long, default_value_t = simppm::render::DEFAULT_LIGHT_SAMPLES)]
    light_samples: u32,
    /// Divide each query's photons by the part of its disk on its own surface (creases and edges found by short rays).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    boundary_correction: Switch,
    /// Gather caustic photons (light through mirrors and smooth glass) on rough metal and rough glass of
    /// at least this roughness (0 to 1, as in MTL Pr and [[material]] tables), each weighted by the BSDF;
    /// camera paths continue through every glossy surface. `off`: gather on none.
    #[arg(long, value_parser = parse_glossy_gather, default_value = DEFAULT_GLOSSY_GATHER_TEXT)]
    glossy_gather: GlossyGather,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Args, Debug)]
struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Number of passes (default 128 when --time is not given).
    #[arg(long)]
    passes: Option<u32>,
    /// Time budget in seconds: stops after the last pass that fits.
    #[arg(long)]
    time: Option<f64>,
    /// Output EXR (linear RGB float32); a PNG preview is written beside it.
    #[arg(short, long, default_value = "simppm.exr")]
    out: PathBuf,
    /// Estimator.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Ppm)]
    integrator: IntegratorArg,
    /// Range-search backend: auto takes Vulkan on a real GPU and the CPU otherwise.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    backend: BackendArg,
    /// Device memory the Vulkan search may hold, e.g. 512M or 4G (default: half the device heap).
    #[arg(long, value_parser = parse_size)]
    gpu_memory: Option<u64>,
    /// Print per-pass statistics (range search counters, phase times).
    #[arg(long)]
    stats: bool,
    /// Write the image (and the state) every this many seconds during the render.
    #[arg(long, default_value_t = 30.0)]
    write_every: f64,
    /// Where to keep the render state (default: the image path with extension .state).
    #[arg(long)]
    state: Option<PathBuf>,
    /// Continue the render saved in this state (same scene and settings).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// First pass to render (1-based, at most 4294967294), for splitting a render across machines.
    #[arg(long)]
    passes_from: Option<u32>,
    /// Last pass to render (included; at most 4294967294).
    #[arg(long)]
    passes_to: Option<u32>,
    /// Show the image live in the tev viewer listening at HOST:PORT (tev's default: 127.0.0.1:14158),
    /// updated after the first pass, every --display-every seconds and at each image write.
    #[arg(long, value_name = "HOST:PORT")]
    display_server: Option<String>,
    /// Seconds between live-view updates with --display-server.
    #[arg(long, default_value_t = 2.0)]
    display_every: f64,
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// States of renders of disjoint, contiguous pass ranges (from --passes-from/--passes-to).
    #[arg(required = true)]
    states: Vec<PathBuf>,
    /// Output EXR of the merged image (a PNG preview and a merged state are written beside it).
    #[arg(short, long)]
    out: PathBuf,
}

#[derive(Args, Debug)]
struct BenchQualityArgs {
    /// Built-in scenes by name, or scene files (.toml, .gltf/.glb, .obj).
    #[arg(long, value_delimiter = ',', default_values_t = ["cornell-box".to_string(), "cornell-glass".to_string(), "spot-room".to_string()])]
    scenes: Vec<String>,
    /// Configurations, separated by `;`: ppm or path, optionally with :key=value,... (alpha, radius, rscale, direct, lights, boundary, photons, glossy).
    #[arg(long, value_delimiter = ';', default_values_t = ["ppm".to_string(), "path".to_string()])]
    configs: Vec<String>,
    /// Checkpoints in seconds of render time (the last is each configuration's budget).
    #[arg(long, value_delimiter = ',', default_values_t = [10.0, 30.0, 60.0])]
    times: Vec<f64>,
    /// Render time of each scene's path-traced reference (rendered once, then cached).
    #[arg(long, default_value_t = 1200.0)]
    reference_time: f64,
    /// Where references are cached.
    #[arg(long, default_value = "target/quality-references")]
    cache: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Write the Markdown table here too.
    #[arg(long)]
    table: Option<PathBuf>,
    /// Write a log-log SVG plot of error against time.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct CompareArgs {
    /// The image (EXR).
    image: PathBuf,
    /// The reference (EXR of the same size).
    reference: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Write the per-pixel relative squared error as a PNG (log scale, 1e-5 black to 1e-1 white).
    #[arg(long)]
    error_map: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct DumpArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Pass index to dump (1-based).
    #[arg(long, default_value_t = 1)]
    pass: u32,
    /// Output file.
    #[arg(short, long)]
    out: PathBuf,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render(args),
        Command::DumpPass(args) => dump_pass(args),
        Command::Merge(args) => merge(args),
        Command::Compare(args) => compare(args),
        Command::Devices => list_devices(),
        Command::BenchKernels(args) => bench_kernels(args),
        Command::BenchSearch(args) => bench::bench_search(args),
        Command::BenchQuality(args) => bench::bench_quality(args),
        Command::BenchSearchOne(args) => bench::bench_search_one(args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn load_scene(args: &SceneArgs) -> Result<Scene> {
    if let Some(threads) = args.threads {
        if threads == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .context("cannot start the worker threads")?;
    }
    let scene = match &args.scene {
        Some(path) => Scene::load(path)?,
        None => Scene::default_scene()?,
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn settings(args: &SceneArgs, integrator: Integrator) -> RenderSettings {
    RenderSettings {
        integrator,
        photons: args.photons,
        radius: args.radius,
        alpha: args.alpha,
        seed: args.seed,
        max_depth: args.max_depth,
        direct: match args.direct {
            DirectArg::Nee => DirectLight::Nee,
            DirectArg::Photons => DirectLight::Photons,
        },
        light_samples: args.light_samples,
        boundary_correction: args.boundary_correction == Switch::On,
        glossy_gather: args.glossy_gather.0,
        ..RenderSettings::default()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum BackendArg {
    /// Vulkan on a real GPU, else the CPU.
    Auto,
    /// The recursive CPU search.
    Cpu,
    /// The breadth-first Vulkan search on any Vulkan device (lavapipe included).
    Vulkan,
}

/// A byte count: a number with an optional K, M, G or T suffix (powers of
/// 1024; a trailing `B` or `iB` is accepted).
fn parse_size(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let t = t.strip_suffix("iB").or_else(|| t.strip_suffix('B')).unwrap_or(t);
    let (number, shift) = match t.chars().last().map(|c| c.to_ascii_uppercase()) {
        Some('K') => (&t[..t.len() - 1], 10),
        Some('M') => (&t[..t.len() - 1], 20),
        Some('G') => (&t[..t.len() - 1], 30),
        Some('T') => (&t[..t.len() - 1], 40),
        _ => (t, 0),
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a size (e.g. 512M, 4G, 1500000)"))?;
    let bytes = value * (1u64 << shift) as f64;
    if bytes.is_nan() || bytes < 1.0 {
        return Err(format!("{text:?} is not a positive size"));
    }
    if bytes >= 1.8e19 {
        return Err(format!("{text:?} is too large (at most 16E bytes)"));
    }
    if bytes < f64::from(MIN_GPU_MEMORY) {
        return Err(format!(
            "{text:?} is too small: give the Vulkan search at least 64K (below, every search would be one brute-force leaf)"
        ));
    }
    Ok(bytes as u64)
}

/// The smallest `--gpu-memory`: far below it every search would be one
/// brute-force leaf (64K still searches small scenes in batches).
const MIN_GPU_MEMORY: u32 = 64 << 10;

/// A 32-bit float option: a number beyond f32's range is an error saying so
/// (instead of becoming infinity).
/// `--glossy-gather`: a roughness, or `None` for `off`.
#[derive(Clone, Copy, Debug)]
struct GlossyGather(Option<f32>);

const DEFAULT_GLOSSY_GATHER_TEXT: &str = "0.3";
const _: () = assert!(simppm::integrators::ppm::DEFAULT_GLOSSY_GATHER == 0.3);

fn parse_glossy_gather(text: &str) -> std::result::Result<GlossyGather, String> {
    if text.trim() == "off" {
        return Ok(GlossyGather(None));
    }
    let v = parse_f32(text).map_err(|e| format!("{e} (a roughness from 0 to 1, or off)"))?;
    if !(0.0..=1.0).contains(&v) {
        return Err(format!("{text} is not a roughness from 0 to 1 (or off)"));
    }
    Ok(GlossyGather(Some(v)))
}

fn parse_f32(text: &str) -> std::result::Result<f32, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if v.is_finite() && v.abs() > f64::from(f32::MAX) {
        return Err(format!("{text} is beyond a 32-bit float's range (3.4e38)"));
    }
    Ok(v as f32)
}

fn check_output(out: &Path) -> Result<()> {
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        bail!("--out must name a file");
    }
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if name == ".exr" {
        bail!(
            "--out {}: the name is only an extension; name the image, e.g. render.exr",
            out.display()
        );
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: the output directory does not exist", dir.display());
        }
    }
    Ok(())
}
