//! The `simppm` command line.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use simppm::film::preview_path;
use simppm::{Integrator, PassReport, RenderSettings, Renderer, Scene};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Passes rendered when neither --passes nor --time is given.
const DEFAULT_PASSES: u32 = 128;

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
    /// List the Vulkan devices (name, type, driver, subgroup size, memory).
    Devices,
    /// Measure the Vulkan kernels (scan, segmented scan, boxes, compaction) against a buffer copy.
    BenchKernels(BenchKernelsArgs),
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
    #[arg(long)]
    radius: Option<f32>,
    /// Radius schedule exponent: r_k^2 = r0^2 * k^(alpha-1).
    #[arg(long, default_value_t = 0.5)]
    alpha: f32,
    /// Seed of all random choices.
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Maximum path length in bounces.
    #[arg(long, default_value_t = 16)]
    max_depth: u32,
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
    /// Print per-pass statistics (range search counters, phase times).
    #[arg(long)]
    stats: bool,
    /// Write the image every this many seconds during the render.
    #[arg(long, default_value_t = 30.0)]
    write_every: f64,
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
        Command::Devices => list_devices(),
        Command::BenchKernels(args) => bench_kernels(args),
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
    }
}

fn check_output(out: &Path) -> Result<()> {
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        bail!("--out must name a file");
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: the output directory does not exist", dir.display());
        }
    }
    Ok(())
}

fn render(args: RenderArgs) -> Result<()> {
    check_output(&args.out)?;
    if args.time.is_some_and(|t| !(t > 0.0 && t.is_finite())) {
        bail!("--time must be a positive number of seconds");
    }
    if !(args.write_every > 0.0 && args.write_every.is_finite()) {
        bail!("--write-every must be a positive number of seconds");
    }
    if args.passes == Some(0) {
        bail!("--passes must be at least 1");
    }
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
    let integrator = match args.integrator {
        IntegratorArg::Ppm => Integrator::Ppm,
        IntegratorArg::Path => Integrator::Path,
    };
    let scene = load_scene(&args.scene)?;
    let mut renderer = Renderer::new(&scene, settings(&args.scene, integrator))?;
    let passes = match (args.passes, args.time) {
        (Some(p), _) => Some(p),
        (None, Some(_)) => None,
        (None, None) => Some(DEFAULT_PASSES),
    };
    let budget = args.time.map(Duration::from_secs_f64);
    let cam = &scene.camera;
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

    let png = preview_path(&args.out);
    let progress = Progress::new(passes, budget);
    let start = Instant::now();
    let mut last_write = Instant::now();
    let mut photon_paths = 0usize;
    loop {
        let done = renderer.film().passes();
        if passes.is_some_and(|p| done >= p) {
            break;
        }
        if let (Some(b), true) = (budget, done > 0) {
            // Stop when one more pass of the mean length would overrun.
            let mean = start.elapsed() / done;
            if start.elapsed() + mean > b {
                break;
            }
        }
        let report = renderer.render_pass();
        photon_paths += report.photon_paths;
        if args.stats {
            progress.println(&stats_line(&report));
        }
        progress.update(report.pass, photon_paths, start.elapsed());
        if last_write.elapsed().as_secs_f64() >= args.write_every {
            renderer.film().write(&args.out, Some(&png))?;
            last_write = Instant::now();
        }
    }
    progress.finish();
    renderer.film().write(&args.out, Some(&png))?;
    eprintln!(
        "wrote {} and {} ({} passes in {:.1} s)",
        args.out.display(),
        png.display(),
        renderer.film().passes(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn stats_line(r: &PassReport) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    match &r.search_stats {
        None => format!("pass {}: {:.1} ms", r.pass, ms(r.camera)),
        Some(s) => format!(
            "pass {}: r={:.5} queries={} photons={} | camera {:.1} ms, photons {:.1} ms, search {:.1} ms | \
             pairs tested {} in range {} ({:.2} per hit), nodes {}, leaves {}, depth {}, replication {:.2}",
            r.pass,
            r.radius,
            r.queries,
            r.photons,
            ms(r.camera),
            ms(r.photon_tracing),
            ms(r.search),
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
             max workgroups {:?}; max storage buffer {} MiB",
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
            d.max_storage_buffer_range >> 20
        );
    }
    Ok(())
}

fn bench_kernels(args: BenchKernelsArgs) -> Result<()> {
    if let Some(&bad) = args.log2_sizes.iter().find(|&&s| s > 24) {
        bail!(
            "--log2-sizes {bad}: at most 24 (2^24 elements) until buffers beyond one binding are supported"
        );
    }
    let ctx = simppm_vulkan::Context::new(&simppm_vulkan::ContextOptions::default())?;
    let device = ctx.info().name.clone();
    if !args.json {
        eprintln!("device: {device}");
        println!("| kernel | elements | median | GB/s | copy GB/s | of copy |");
        println!("|---|---|---|---|---|---|");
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
            if args.json {
                results.push(serde_json::json!({
                    "kernel": t.kernel,
                    "elements": t.elements,
                    "median_s": t.median_s,
                    "gbps": t.gbps(),
                    "copy_gbps": t.copy_gbps(),
                }));
            } else {
                println!(
                    "| {} | 2^{log2} | {:.3} ms | {:.2} | {:.2} | {:.0}% |",
                    t.kernel,
                    t.median_s * 1e3,
                    t.gbps(),
                    t.copy_gbps(),
                    100.0 * t.gbps() / t.copy_gbps()
                );
            }
        }
    }
    if args.json {
        println!("{}", serde_json::json!({ "device": device, "results": results }));
    }
    Ok(())
}
