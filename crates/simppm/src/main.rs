//! The `simppm` command line.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use simppm::film::{preview_path, Film, MAX_PASS};
use simppm::output::OutputLock;
use simppm::ppm::DirectLight;
use simppm::state::{state_path, Fingerprint, RenderState};
use simppm::{BackendChoice, Integrator, PassReport, RenderSettings, Renderer, Scene};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Passes rendered when neither --passes nor --time is given.
const DEFAULT_PASSES: u32 = 128;

#[cfg(feature = "bench")]
mod bench_commands;

/// Without the `bench` feature the benchmark commands say how to get them.
#[cfg(not(feature = "bench"))]
mod bench_commands {
    use super::{BenchQualityArgs, BenchSearchArgs, BenchSearchOneArgs, Result};

    fn unavailable(command: &str) -> Result<()> {
        anyhow::bail!(
            "{command} is a benchmark command, built only with the `bench` feature: \
             cargo build --release --features bench (or cargo run --release --features bench -- {command} ...)"
        )
    }
    pub(crate) fn bench_quality(_: BenchQualityArgs) -> Result<()> {
        unavailable("bench-quality")
    }
    pub(crate) fn bench_search(_: BenchSearchArgs) -> Result<()> {
        unavailable("bench-search")
    }
    pub(crate) fn bench_search_one(_: BenchSearchOneArgs) -> Result<()> {
        unavailable("bench-search-one")
    }
}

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
    /// Methods: recursive, bfs-cpu, vulkan, grid, kdtree, brute-force (the last only where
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
    /// Scene: a .toml description or a bare .obj (framed by a default camera).
    scene: Option<PathBuf>,
    /// Photon paths per pass.
    #[arg(long, default_value_t = 200_000)]
    photons: usize,
    /// Initial search radius r0 in scene units (default: from scene size and pixel footprint).
    #[arg(long, value_parser = parse_f32)]
    radius: Option<f32>,
    /// Radius schedule exponent: r_k^2 = r0^2 * k^(alpha-1).
    #[arg(long, default_value_t = simppm::ppm::DEFAULT_ALPHA)]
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
    #[arg(long, default_value = "simppm.exr")]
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
    /// updated after the first pass and at each image write.
    #[arg(long, value_name = "HOST:PORT")]
    display_server: Option<String>,
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// States of renders of disjoint, contiguous pass ranges (from --passes-from/--passes-to).
    #[arg(required = true)]
    states: Vec<PathBuf>,
    /// Output EXR of the merged image (a PNG preview and a merged state are written beside it).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args, Debug)]
struct BenchQualityArgs {
    /// Built-in scenes.
    #[arg(long, value_delimiter = ',', default_values_t = ["cornell-box".to_string(), "cornell-glass".to_string(), "spot-room".to_string()])]
    scenes: Vec<String>,
    /// Configurations: ppm or path, optionally with :key=value,... (alpha, radius, rscale, direct, lights, boundary, photons).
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
    #[arg(long)]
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
        Command::BenchSearch(args) => bench_commands::bench_search(args),
        Command::BenchQuality(args) => bench_commands::bench_quality(args),
        Command::BenchSearchOne(args) => bench_commands::bench_search_one(args),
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

/// The last of `passes` passes from `first`, within [`MAX_PASS`].
fn last_pass(first: u32, passes: u32, what: &str) -> Result<u32> {
    first
        .checked_add(passes - 1)
        .filter(|&l| l <= MAX_PASS)
        .ok_or_else(|| {
            anyhow::anyhow!("{what} from pass {first} would go past the last pass number {MAX_PASS}")
        })
}

/// The live view of `--display-server`: a tev that is not listening, or
/// stops, is a warning (once, until it answers again); the render goes on.
struct LiveView {
    display: simppm::display::TevDisplay,
    failing: bool,
}

impl LiveView {
    fn show(&mut self, film: &simppm::film::Film, progress: &Progress) {
        match self.display.show(&film.image()) {
            Ok(()) => {
                if self.failing {
                    progress.println(&format!(
                        "display server {}: connected again",
                        self.display.address()
                    ));
                }
                self.failing = false;
            }
            Err(e) => {
                if !self.failing {
                    progress.println(&format!(
                        "warning: {e}; the render goes on (retrying at each image write)"
                    ));
                }
                self.failing = true;
            }
        }
    }
}

fn render(args: RenderArgs) -> Result<()> {
    check_output(&args.out)?;
    if let Some(address) = &args.display_server {
        simppm::display::check_address(address).context("--display-server")?;
    }
    if args.time.is_some_and(|t| !(t > 0.0 && t.is_finite())) {
        bail!("--time must be a positive number of seconds");
    }
    if !(args.write_every > 0.0 && args.write_every.is_finite()) {
        bail!("--write-every must be a positive number of seconds");
    }
    if args.passes == Some(0) {
        bail!("--passes must be at least 1");
    }
    if args.passes_from == Some(0) {
        bail!("--passes-from is 1-based: it must be at least 1");
    }
    for (flag, pass) in [
        ("--passes-from", args.passes_from),
        ("--passes-to", args.passes_to),
    ] {
        if pass.is_some_and(|p| p > MAX_PASS) {
            bail!("{flag} must be at most {MAX_PASS}, the last pass number");
        }
    }
    let budget = match args.time {
        None => None,
        Some(t) => Some(
            Duration::try_from_secs_f64(t)
                .map_err(|_| anyhow::anyhow!("--time {t} is too long: give at most 1e12 seconds"))?,
        ),
    };
    let is_exr = args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        bail!(
            "{}: --out must end in .exr (a PNG preview is written beside it)",
            args.out.display()
        );
    }
    let state_file = args.state.clone().unwrap_or_else(|| state_path(&args.out));
    if let Some(dir) = state_file.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: the state's directory does not exist", dir.display());
        }
    }
    let integrator = match args.integrator {
        IntegratorArg::Ppm => Integrator::Ppm,
        IntegratorArg::Path => Integrator::Path,
    };
    let scene = load_scene(&args.scene)?;
    // Every output checked before any work: none is an input or another
    // output, each can be written, and no other live render writes it.
    let png = preview_path(&args.out);
    let outputs = [
        ("image", args.out.as_path()),
        ("preview", png.as_path()),
        ("state", state_file.as_path()),
    ];
    simppm::output::check_outputs(&outputs, &scene_inputs(&scene))?;
    if let Some(resume) = &args.resume {
        // Resuming rewrites the resumed state with the passes added; the
        // images must not overwrite it.
        simppm::output::check_outputs(&outputs[..2], &[("resumed state", resume.as_path())])?;
    }
    let locks = outputs
        .iter()
        .map(|&(what, path)| OutputLock::acquire(what, path))
        .collect::<simppm::Result<Vec<_>>>()?;
    let mut render_settings = settings(&args.scene, integrator);
    render_settings.backend = match args.backend {
        BackendArg::Auto => BackendChoice::Auto,
        BackendArg::Cpu => BackendChoice::Cpu,
        BackendArg::Vulkan => BackendChoice::Vulkan,
    };
    render_settings.gpu_memory = args.gpu_memory;
    let mut renderer = Renderer::new(&scene, render_settings)?;
    for notice in renderer.take_notices() {
        eprintln!("notice: {notice}");
    }
    if integrator == Integrator::Ppm {
        eprintln!("search: {}", renderer.search_backend());
    }
    let fingerprint = Fingerprint::of(&renderer);
    let cam = &scene.camera;

    // The pass range: from --passes-from (or the resumed state) to
    // --passes-to, or --passes passes, or the resumed state's target.
    let mut target_last = None;
    if let Some(resume) = &args.resume {
        let state = RenderState::read(resume)?;
        let diff = state.fingerprint.differences(&fingerprint);
        if !diff.is_empty() {
            bail!(
                "{}: this state comes from another render, so it cannot be resumed here:\n  {}",
                resume.display(),
                diff.join("\n  ")
            );
        }
        if args.passes_from.is_some_and(|a| a != state.film.first_pass()) {
            bail!(
                "{}: the state's passes start at {}, not at --passes-from {}",
                resume.display(),
                state.film.first_pass(),
                args.passes_from.unwrap_or(1)
            );
        }
        target_last = state.target_last_pass;
        renderer.set_film(state.film)?;
    } else {
        let first = args.passes_from.unwrap_or(1);
        renderer.set_film(Film::new(cam.width, cam.height, first))?;
    }
    let first = renderer.film().first_pass();
    if let (Some(p), Some(b)) = (args.passes, args.passes_to) {
        let end = last_pass(first, p, "--passes")?;
        if end != b {
            bail!(
                "--passes {p} and --passes-to {b} disagree: from pass {first}, {p} passes end at pass {end}; \
                 give one of them"
            );
        }
    }
    if let Some(b) = args.passes_to {
        target_last = Some(b);
    } else if let Some(p) = args.passes {
        target_last = Some(last_pass(first, p, "--passes")?);
    } else if target_last.is_none() && args.time.is_none() {
        target_last = Some(last_pass(first, DEFAULT_PASSES, "the default 128 passes")?);
    }
    if let Some(b) = target_last {
        if b < first {
            bail!("--passes-to {b} is before the first pass {first}");
        }
    }
    let passes = target_last.map(|b| b + 1 - first);
    eprintln!(
        "simppm: {} — {} triangles, {} emissive, {}x{}, {} on {} threads",
        scene.source,
        scene.triangles.len(),
        scene.lights.len(),
        cam.width,
        cam.height,
        match integrator {
            Integrator::Ppm => format!(
                "ppm, {} photon paths/pass, r0 = {:.4} (alpha {})",
                args.scene.photons,
                renderer.initial_radius(),
                args.scene.alpha
            ),
            Integrator::Path => "path tracer, 1 sample/pixel/pass".to_string(),
        },
        rayon::current_num_threads()
    );
    if renderer.film().passes() > 0 {
        eprintln!(
            "resuming after pass {} (passes {}..{} done)",
            renderer.film().next_pass() - 1,
            first,
            renderer.film().next_pass() - 1
        );
    }

    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        // A second Ctrl-C during the final write falls through to the default: exit.
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }
    let save = |r: &Renderer<'_>| -> Result<()> {
        r.film().write(&args.out, Some(&png))?;
        RenderState {
            fingerprint: fingerprint.clone(),
            film: r.film().clone(),
            target_last_pass: target_last,
        }
        .write(&state_file)?;
        Ok(())
    };
    let progress = Progress::new(passes, budget);
    let mut live = match &args.display_server {
        Some(address) => {
            let (w, h) = (renderer.film().width, renderer.film().height);
            let name = args
                .out
                .file_name()
                .map_or("simppm".into(), |n| n.to_string_lossy().into_owned());
            Some(LiveView {
                display: simppm::display::TevDisplay::new(address, &name, w, h)?,
                failing: false,
            })
        }
        None => None,
    };
    let start = Instant::now();
    let mut last_write = Instant::now();
    let mut photon_paths = 0usize;
    let mut done_here = 0u32;
    loop {
        if interrupted.load(Ordering::SeqCst) {
            break;
        }
        let next = renderer.film().next_pass();
        if target_last.is_some_and(|b| next > b) || next > MAX_PASS {
            break;
        }
        if let (Some(b), true) = (budget, done_here > 0) {
            // Stop when one more pass of the mean length would overrun.
            let mean = start.elapsed() / done_here;
            if start.elapsed() + mean > b {
                break;
            }
        }
        let report = renderer.render_pass()?;
        for notice in &report.notices {
            progress.println(&format!("notice: {notice}"));
        }
        done_here += 1;
        photon_paths += report.photon_paths;
        if args.stats {
            progress.println(&stats_line(&report));
        }
        progress.update(report.pass + 1 - first, photon_paths, start.elapsed());
        if last_write.elapsed().as_secs_f64() >= args.write_every {
            save(&renderer)?;
            last_write = Instant::now();
            if let Some(live) = &mut live {
                live.show(renderer.film(), &progress);
            }
        } else if done_here == 1 {
            if let Some(live) = &mut live {
                live.show(renderer.film(), &progress);
            }
        }
    }
    progress.finish();
    save(&renderer)?;
    if let Some(live) = &mut live {
        live.show(renderer.film(), &progress);
    }
    let film = renderer.film();
    let range = if film.passes() == 0 {
        "no passes".to_string()
    } else {
        format!("passes {}..{}", film.first_pass(), film.next_pass() - 1)
    };
    eprintln!(
        "wrote {}, {} and {} ({range}, {} this run in {:.1} s)",
        args.out.display(),
        png.display(),
        state_file.display(),
        done_here,
        start.elapsed().as_secs_f64()
    );
    if renderer.fell_back() {
        let (cpu_passes, vulkan_passes) = renderer.passes_by_search();
        eprintln!(
            "warning: the Vulkan search failed mid-render: {vulkan_passes} passes ran on Vulkan, \
             {cpu_passes} on the CPU after it (the image is right either way; see the notice above)"
        );
    }
    if interrupted.load(Ordering::SeqCst) {
        eprintln!(
            "interrupted: continue with the same command and --resume {}",
            state_file.display()
        );
        drop(locks);
        std::process::exit(130);
    }
    Ok(())
}

fn compare(args: CompareArgs) -> Result<()> {
    let (w, h, image) = simppm::film::read_exr(&args.image)?;
    let (rw, rh, reference) = simppm::film::read_exr(&args.reference)?;
    if (w, h) != (rw, rh) {
        bail!(
            "{} is {w}x{h} but the reference {} is {rw}x{rh}",
            args.image.display(),
            args.reference.display()
        );
    }
    if let Some(map) = &args.error_map {
        for input in [&args.image, &args.reference] {
            if simppm::output::same_file(map, input) {
                bail!(
                    "--error-map {} would overwrite the input {}",
                    map.display(),
                    input.display()
                );
            }
        }
        simppm::compare::write_error_map(map, w, h, &image, &reference)?;
    }
    let e = simppm::compare::compare(&image, &reference);
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "image": args.image.display().to_string(),
                "reference": args.reference.display().to_string(),
                "pixels": e.pixels,
                "rel_mse": e.rel_mse,
                "rmse": e.rmse,
                "luminance_ratio": e.luminance_ratio,
                "worst_percent_share": e.worst_percent_share,
            })
        );
    } else {
        println!("rel MSE {:.4e}  (mean of (a-r)^2/(r^2+0.01))", e.rel_mse);
        println!("RMSE {:.4e}", e.rmse);
        println!("luminance ratio {:.4}", e.luminance_ratio);
        println!(
            "worst 1% of pixels hold {:.1}% of the rel MSE",
            100.0 * e.worst_percent_share
        );
    }
    Ok(())
}

/// Whether two paths name the same file (both existing), or the same path.
/// The files `scene` was loaded from, as inputs no output may overwrite.
fn scene_inputs(scene: &Scene) -> Vec<(&'static str, &Path)> {
    scene.files.iter().map(|f| ("scene file", f.as_path())).collect()
}

fn merge(args: MergeArgs) -> Result<()> {
    check_output(&args.out)?;
    if !args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        bail!(
            "{}: --out must end in .exr (a PNG preview is written beside it)",
            args.out.display()
        );
    }
    let png = preview_path(&args.out);
    let state_file = state_path(&args.out);
    let outputs = [
        ("image", args.out.as_path()),
        ("preview", png.as_path()),
        ("state", state_file.as_path()),
    ];
    let inputs: Vec<(&str, &Path)> = args
        .states
        .iter()
        .map(|p| ("merged state", p.as_path()))
        .collect();
    simppm::output::check_outputs(&outputs, &inputs)?;
    let _locks = outputs
        .iter()
        .map(|&(what, path)| OutputLock::acquire(what, path))
        .collect::<simppm::Result<Vec<_>>>()?;
    let states = args
        .states
        .iter()
        .map(|p| RenderState::read(p).map(|s| (p.clone(), s)))
        .collect::<simppm::Result<Vec<_>>>()?;
    let merged = simppm::state::merge(&states)?;
    merged.film.write(&args.out, Some(&png))?;
    merged.write(&state_file)?;
    eprintln!(
        "merged {} states: passes 1..{} into {}, {} and {}",
        states.len(),
        merged.film.next_pass() - 1,
        args.out.display(),
        png.display(),
        state_file.display()
    );
    Ok(())
}

fn stats_line(r: &PassReport) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    match &r.search_stats {
        None => format!("pass {}: {:.1} ms", r.pass, ms(r.camera)),
        Some(s) => format!(
            "pass {}: r={:.5} queries={} photons={} | camera {:.1} ms, photons {:.1} ms, search {:.1} ms ({}) | \
             pairs tested {} in range {} ({:.2} per hit), nodes {}, leaves {}, depth {}, replication {:.2}",
            r.pass,
            r.radius,
            r.queries,
            r.photons,
            ms(r.camera),
            ms(r.photon_tracing),
            ms(r.search),
            match r.search_form {
                Some(simppm::SearchForm::Vulkan) => "vulkan",
                _ => "cpu",
            },
            s.pairs_tested,
            s.pairs_in_range,
            s.tests_per_hit(),
            s.nodes,
            s.leaves,
            s.max_depth,
            s.replication()
        ),
    }
}

/// A progress bar on a terminal, plain lines (at most one a second) elsewhere.
struct Progress {
    bar: Option<ProgressBar>,
    passes: Option<u32>,
    budget: Option<Duration>,
    last_line: std::cell::Cell<Option<Instant>>,
}

impl Progress {
    fn new(passes: Option<u32>, budget: Option<Duration>) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let len = passes.map_or(budget.map_or(0, |b| b.as_secs()), u64::from);
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            let template = if passes.is_some() {
                "{bar:30} pass {pos}/{len} {msg} [{elapsed_precise}, ETA {eta}]"
            } else {
                "{bar:30} {msg} [{elapsed_precise} of the time budget]"
            };
            bar.set_style(
                ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            passes,
            budget,
            last_line: std::cell::Cell::new(None),
        }
    }

    fn println(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    fn update(&self, pass: u32, photon_paths: usize, elapsed: Duration) {
        let rate = photon_paths as f64 / elapsed.as_secs_f64().max(1e-9);
        let msg = if photon_paths > 0 {
            format!("{:.2} M photons/s", rate / 1e6)
        } else {
            format!(
                "{:.1} passes/s",
                f64::from(pass) / elapsed.as_secs_f64().max(1e-9)
            )
        };
        if let Some(b) = &self.bar {
            if self.passes.is_some() {
                b.set_position(u64::from(pass));
            } else {
                b.set_position(elapsed.as_secs());
            }
            b.set_message(format!("pass {pass}, {msg}"));
            return;
        }
        let due = self
            .last_line
            .get()
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1));
        let last = self.passes == Some(pass);
        if due || last {
            self.last_line.set(Some(Instant::now()));
            let total = match (self.passes, self.budget) {
                (Some(p), _) => {
                    let eta = elapsed.as_secs_f64() / f64::from(pass) * f64::from(p.saturating_sub(pass));
                    format!("pass {pass}/{p}, ETA {eta:.0} s")
                }
                (None, Some(b)) => format!("pass {pass}, budget {:.0} s", b.as_secs_f64()),
                (None, None) => format!("pass {pass}"),
            };
            eprintln!("{total}, {msg}, elapsed {:.1} s", elapsed.as_secs_f64());
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn dump_pass(args: DumpArgs) -> Result<()> {
    check_output(&args.out)?;
    if args.pass == 0 {
        bail!("--pass is 1-based: it must be at least 1");
    }
    let scene = load_scene(&args.scene)?;
    simppm::output::check_outputs(&[("dump", args.out.as_path())], &scene_inputs(&scene))?;
    let _lock = OutputLock::acquire("dump", &args.out)?;
    let renderer = Renderer::new(&scene, settings(&args.scene, Integrator::Ppm))?;
    let dump = renderer.pass_inputs(args.pass);
    dump.write(&args.out)?;
    eprintln!(
        "wrote {}: pass {}, radius {}, {} queries, {} photons",
        args.out.display(),
        dump.pass,
        dump.radius,
        dump.queries.len(),
        dump.photons.len()
    );
    Ok(())
}

fn list_devices() -> Result<()> {
    let devices = simppm_vulkan::devices()?;
    if devices.is_empty() {
        bail!("the Vulkan loader found no device with a compute queue");
    }
    for d in &devices {
        println!(
            "{}: {} [{}] driver: {}; subgroup size {}{}; device-local memory {:.1} GiB; \
             max workgroups {:?}; max storage buffer {} MiB{}",
            d.index,
            d.name,
            d.device_type,
            d.driver,
            d.subgroup_size,
            if d.subgroup_arithmetic {
                ""
            } else {
                " (no subgroup arithmetic)"
            },
            d.device_local_bytes as f64 / (1u64 << 30) as f64,
            d.max_workgroup_count,
            d.max_storage_buffer_range >> 20,
            if d.buffer_device_address {
                "; buffer device address"
            } else {
                ""
            }
        );
    }
    Ok(())
}

fn bench_kernels(args: BenchKernelsArgs) -> Result<()> {
    if let Some(&bad) = args.log2_sizes.iter().find(|&&s| s > 26) {
        bail!("--log2-sizes {bad}: at most 26 (2^26 elements: the box reduction's points are then 1 GiB)");
    }
    let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())?;
    let device = ctx.info().name.clone();
    if !args.json {
        eprintln!("device: {device}");
        println!(
            "| kernel | elements | median | GB/s | copy GB/s | of copy | shader copy GB/s | of shader copy |"
        );
        println!("|---|---|---|---|---|---|---|---|");
    }
    let mut results = Vec::new();
    for kernel in simppm_vulkan::bench::KERNELS {
        for &log2 in &args.log2_sizes {
            let t = match simppm_vulkan::bench::measure(&ctx, kernel, 1 << log2, args.reps) {
                Ok(t) => t,
                Err(simppm_vulkan::Error::TooLarge(why)) => {
                    eprintln!("{kernel} at 2^{log2}: not measured: {why}");
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            if args.profile {
                match simppm_vulkan::bench::profile(&ctx, kernel, 1 << log2)? {
                    Some(per) => {
                        eprintln!("{kernel} at 2^{log2}, GPU time per kernel in one run:");
                        for (name, time, calls) in per {
                            eprintln!(
                                "  {name:20} {:9.3} ms {calls:4} dispatches",
                                time.as_secs_f64() * 1e3
                            );
                        }
                    }
                    None => eprintln!("{kernel} at 2^{log2}: the device has no compute timestamps"),
                }
            }
            if args.json {
                results.push(serde_json::json!({
                    "kernel": t.kernel,
                    "elements": t.elements,
                    "median_s": t.median_s,
                    "gbps": t.gbps(),
                    "copy_gbps": t.copy_gbps(),
                    "shader_copy_gbps": t.shader_copy_gbps(),
                }));
            } else {
                println!(
                    "| {} | 2^{log2} | {:.3} ms | {:.2} | {:.2} | {:.0}% | {:.2} | {:.0}% |",
                    t.kernel,
                    t.median_s * 1e3,
                    t.gbps(),
                    t.copy_gbps(),
                    100.0 * t.gbps() / t.copy_gbps(),
                    t.shader_copy_gbps(),
                    100.0 * t.gbps() / t.shader_copy_gbps()
                );
            }
        }
    }
    if args.json {
        println!("{}", serde_json::json!({ "device": device, "results": results }));
    }
    Ok(())
}
