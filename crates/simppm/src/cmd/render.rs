//! `simppm render`: the progressive render loop, its periodic and final
//! writes, interruption by signals, and the live view in tev.

use super::interrupt::Interrupt;
use super::outputs::{check_exr_output, scene_inputs};
use super::progress::{light_shares, stats_line, Progress};
use super::scene_args::{load_scene, settings, SceneArgs};
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use simppm::film::display::{LiveDisplay, TevDisplay};
use simppm::film::state::{state_path, Fingerprint, RenderState};
use simppm::film::{preview_path, Film, MAX_PASS};
use simppm::io::output::OutputLock;
use simppm::{BackendChoice, Integrator, Renderer, Scene};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Passes rendered when neither --passes nor --time is given.
const DEFAULT_PASSES: u32 = 128;

/// The longest `--time`, in seconds (about 31,700 years).
const MAX_TIME: f64 = 1e12;

/// How long the end of a render waits for the live view to take the final
/// image: after a normal end, and after a signal.
const FINAL_FRAME_WAIT: Duration = Duration::from_secs(3);
const FINAL_FRAME_WAIT_INTERRUPTED: Duration = Duration::from_secs(1);

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum IntegratorArg {
    /// Progressive photon mapping.
    Ppm,
    /// Reference path tracer (next-event estimation).
    Path,
    /// The path tracer with photon-mapped caustics.
    Hybrid,
    /// Vertex connection and merging: path tracing, light tracing,
    /// connections and photon merging weighed against each other.
    Vcm,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum BackendArg {
    /// Vulkan on a real GPU, else the CPU.
    Auto,
    /// The recursive CPU search.
    Cpu,
    /// The breadth-first Vulkan search on any Vulkan device (lavapipe included).
    Vulkan,
}

#[derive(Args, Debug)]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Number of passes (default 128 when --time is not given).
    #[arg(long)]
    passes: Option<u32>,
    /// Time budget in seconds (at most 1e12): stops after the last pass that fits.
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
    #[arg(long, value_parser = simppm::options::parse_memory_size)]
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
    /// updated after the first pass, every --display-every seconds and at each image write; a slow or
    /// stalled viewer misses updates but never slows the render.
    #[arg(long, value_name = "HOST:PORT")]
    display_server: Option<String>,
    /// Seconds between live-view updates with --display-server.
    #[arg(long, default_value_t = 2.0)]
    display_every: f64,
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

/// A number of seconds as a message shows it: huge ones in exponent form
/// (not 300 digits).
fn seconds(t: f64) -> String {
    if t.abs() >= 1e6 {
        format!("{t:e}")
    } else {
        format!("{t}")
    }
}

/// Where a render writes, and what it writes there.
struct Job {
    out: PathBuf,
    png: PathBuf,
    state_file: PathBuf,
    fingerprint: Fingerprint,
    /// The last pass asked for, if a count (not only a time) bounds it.
    target_last: Option<u32>,
}

impl Job {
    /// Writes the image, its preview and the state (each atomically).
    fn save(&self, film: &Film) -> Result<()> {
        film.write(&self.out, Some(&self.png))?;
        RenderState {
            fingerprint: self.fingerprint.clone(),
            film: film.clone(),
            target_last_pass: self.target_last,
        }
        .write(&self.state_file)?;
        Ok(())
    }
}

pub(crate) fn render(args: RenderArgs) -> Result<()> {
    // First, so that a signal from here on is a request to stop (before the
    // render starts: with nothing rendered, the empty state is written).
    let interrupt = Interrupt::install()?;
    let budget = check_args(&args)?;
    let integrator = match args.integrator {
        IntegratorArg::Ppm => Integrator::Ppm,
        IntegratorArg::Path => Integrator::Path,
        IntegratorArg::Hybrid => Integrator::Hybrid,
        IntegratorArg::Vcm => Integrator::Vcm,
    };
    let scene = load_scene(&args.scene)?;
    let state_file = args.state.clone().unwrap_or_else(|| state_path(&args.out));
    let png = preview_path(&args.out);
    let locks = lock_outputs(&args, &scene, &png, &state_file)?;
    let mut renderer = open_renderer(&args, &scene, integrator)?;
    let fingerprint = Fingerprint::of(&renderer);
    let target_last = pass_range(&args, &mut renderer, &fingerprint)?;
    let job = Job {
        out: args.out.clone(),
        png,
        state_file,
        fingerprint,
        target_last,
    };
    print_banner(&args, &scene, &renderer, integrator);
    let progress = Progress::new(target_last.map(|b| b + 1 - renderer.film().first_pass()), budget);
    let mut live = open_live_view(&args, &renderer, &progress)?;
    let start = Instant::now();
    let done_here = run_passes(
        &args,
        &job,
        &mut renderer,
        &interrupt,
        &progress,
        live.as_mut(),
        budget,
    )?;
    progress.finish();
    if let Some(live) = &live {
        // Queued first, so that the viewer takes it while the files are written.
        live.offer(renderer.film().image());
    }
    job.save(renderer.film())?;
    finish_live_view(live, interrupt.requested());
    report(&job, &renderer, done_here, start);
    if let Some(code) = interrupt.exit_code() {
        eprintln!(
            "interrupted: continue with the same command and --resume {}",
            job.state_file.display()
        );
        drop(locks);
        std::process::exit(code);
    }
    Ok(())
}

/// The checks of the options alone; the time budget.
fn check_args(args: &RenderArgs) -> Result<Option<Duration>> {
    check_exr_output(&args.out)?;
    if !(args.display_every > 0.0 && args.display_every.is_finite()) {
        bail!("--display-every must be a positive number of seconds");
    }
    if let Some(address) = &args.display_server {
        simppm::film::display::check_address(address)
            .map_err(|e| anyhow::anyhow!("--display-server: {e}"))?;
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
    if let Some(state) = &args.state {
        if let Some(dir) = state.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                bail!("{}: the state's directory does not exist", dir.display());
            }
        }
    }
    match args.time {
        None => Ok(None),
        Some(t) if !(t > 0.0 && t.is_finite()) => bail!("--time must be a positive number of seconds"),
        Some(t) if t > MAX_TIME => bail!(
            "--time {} is too long: give at most {MAX_TIME:e} seconds",
            seconds(t)
        ),
        Some(t) => Ok(Some(Duration::from_secs_f64(t))),
    }
}

/// Every output checked before any work (none is an input or another
/// output, each can be written, no other live render writes it), and
/// locked for this render.
fn lock_outputs(args: &RenderArgs, scene: &Scene, png: &Path, state_file: &Path) -> Result<Vec<OutputLock>> {
    let outputs = [
        ("image", args.out.as_path()),
        ("preview", png),
        ("state", state_file),
    ];
    simppm::io::output::check_outputs(&outputs, &scene_inputs(scene))?;
    if let Some(resume) = &args.resume {
        // Resuming rewrites the resumed state with the passes added; the
        // images must not overwrite it.
        simppm::io::output::check_outputs(&outputs[..2], &[("resumed state", resume.as_path())])?;
    }
    Ok(outputs
        .iter()
        .map(|&(what, path)| OutputLock::acquire(what, path))
        .collect::<simppm::Result<Vec<_>>>()?)
}

fn open_renderer<'a>(args: &RenderArgs, scene: &'a Scene, integrator: Integrator) -> Result<Renderer<'a>> {
    let mut render_settings = settings(&args.scene, integrator, scene)?;
    render_settings.backend = match args.backend {
        BackendArg::Auto => BackendChoice::Auto,
        BackendArg::Cpu => BackendChoice::Cpu,
        BackendArg::Vulkan => BackendChoice::Vulkan,
    };
    render_settings.gpu_memory = args.gpu_memory;
    let mut renderer = Renderer::new(scene, render_settings)?;
    for notice in renderer.take_notices() {
        eprintln!("notice: {notice}");
    }
    if integrator.uses_photons() {
        eprintln!("search: {}", renderer.search_backend());
    }
    Ok(renderer)
}

/// Sets the renderer's film (empty, or the resumed state's) and returns the
/// last pass to render: --passes-to, or --passes passes, or the resumed
/// state's target, or the default count (none with only a --time).
fn pass_range(
    args: &RenderArgs,
    renderer: &mut Renderer<'_>,
    fingerprint: &Fingerprint,
) -> Result<Option<u32>> {
    let mut target_last = None;
    if let Some(resume) = &args.resume {
        let state = RenderState::read(resume)?;
        let diff = state.fingerprint.differences(fingerprint);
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
        let cam = &renderer.scene().camera;
        let film = Film::new(cam.width, cam.height, args.passes_from.unwrap_or(1));
        renderer.set_film(film)?;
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
    Ok(target_last)
}

/// The scene, the estimator and the threads; the lights' shares with
/// --stats; where a resumed render goes on.
fn print_banner(args: &RenderArgs, scene: &Scene, renderer: &Renderer<'_>, integrator: Integrator) {
    let cam = &scene.camera;
    eprintln!(
        "simppm: {} — {} triangles, {} emissive, {} other light(s){}, {}x{}, {} on {} threads",
        scene.source,
        scene.triangles.len(),
        scene.lights.len(),
        scene.delta_lights.len(),
        if scene.environment.is_some() {
            " and an environment"
        } else {
            ""
        },
        cam.width,
        cam.height,
        match integrator {
            Integrator::Ppm => format!(
                "ppm, {} photon paths/pass, r0 = {:.4} (alpha {})",
                renderer.settings().photons,
                renderer.initial_radius(),
                args.scene.alpha
            ),
            Integrator::Path => "path tracer, 1 sample/pixel/pass".to_string(),
            Integrator::Hybrid => format!(
                "hybrid (path tracer, 1 sample/pixel/pass; caustics from {} photon paths/pass, r0 = {:.4}, alpha {})",
                renderer.settings().photons,
                renderer.initial_radius(),
                args.scene.alpha
            ),
            Integrator::Vcm => format!(
                "vcm, {} light paths/pass, merging r0 = {:.4} (alpha {})",
                renderer.settings().photons,
                renderer.initial_radius(),
                args.scene.alpha
            ),
        },
        rayon::current_num_threads()
    );
    if args.stats {
        eprintln!("{}", light_shares(scene));
    }
    let film = renderer.film();
    if film.passes() > 0 {
        eprintln!(
            "resuming after pass {} (passes {}..{} done)",
            film.next_pass() - 1,
            film.first_pass(),
            film.next_pass() - 1
        );
    }
}

/// The live view of --display-server on its own thread: a tev that is not
/// listening, or stops, is one warning for the whole render, which goes on.
struct LiveView {
    display: LiveDisplay,
    every: f64,
    last: Instant,
}

fn open_live_view(
    args: &RenderArgs,
    renderer: &Renderer<'_>,
    progress: &Progress,
) -> Result<Option<LiveView>> {
    let Some(address) = &args.display_server else {
        return Ok(None);
    };
    let (w, h) = (renderer.film().width, renderer.film().height);
    let name = args
        .out
        .file_name()
        .map_or("simppm".into(), |n| n.to_string_lossy().into_owned());
    let print = progress.printer();
    let mut warned = false;
    let display = LiveDisplay::spawn(TevDisplay::new(address, &name, w, h)?, move |e| {
        if !std::mem::replace(&mut warned, true) {
            print(&format!(
                "warning: {e}; the render goes on (the live view keeps trying, without further warnings)"
            ));
        }
    })?;
    Ok(Some(LiveView {
        display,
        every: args.display_every,
        last: Instant::now(),
    }))
}

impl LiveView {
    /// Queues the film's image after the first pass, at each image write
    /// and every --display-every seconds; never waits for the viewer.
    fn update(&mut self, film: &Film, first: bool, wrote: bool) {
        if first || wrote || self.last.elapsed().as_secs_f64() >= self.every {
            self.display.offer(film.image());
            self.last = Instant::now();
        }
    }

    fn offer(&self, image: Vec<[f32; 3]>) {
        self.display.offer(image);
    }
}

/// Lets the live view take the final image, waiting a bounded time (less
/// after a signal): a stalled viewer never holds up the end.
fn finish_live_view(live: Option<LiveView>, interrupted: bool) {
    let Some(live) = live else { return };
    let wait = if interrupted {
        FINAL_FRAME_WAIT_INTERRUPTED
    } else {
        FINAL_FRAME_WAIT
    };
    if !live.display.finish(wait) {
        eprintln!(
            "notice: the live view did not take the final image within {} s; not waiting for it",
            wait.as_secs()
        );
    }
}

/// Renders passes until the last asked for, the time budget or a signal,
/// writing every --write-every seconds; returns the passes rendered.
fn run_passes(
    args: &RenderArgs,
    job: &Job,
    renderer: &mut Renderer<'_>,
    interrupt: &Interrupt,
    progress: &Progress,
    mut live: Option<&mut LiveView>,
    budget: Option<Duration>,
) -> Result<u32> {
    let first = renderer.film().first_pass();
    let start = Instant::now();
    let mut last_write = Instant::now();
    let mut photon_paths = 0usize;
    let mut done_here = 0u32;
    loop {
        if interrupt.requested() {
            break;
        }
        let next = renderer.film().next_pass();
        if job.target_last.is_some_and(|b| next > b) || next > MAX_PASS {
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
        let wrote = last_write.elapsed().as_secs_f64() >= args.write_every;
        if wrote {
            job.save(renderer.film())?;
            last_write = Instant::now();
        }
        if let Some(live) = live.as_deref_mut() {
            live.update(renderer.film(), done_here == 1, wrote);
        }
    }
    Ok(done_here)
}

/// What was written, in how long; a Vulkan search that fell back.
fn report(job: &Job, renderer: &Renderer<'_>, done_here: u32, start: Instant) {
    let film = renderer.film();
    let range = if film.passes() == 0 {
        "no passes".to_string()
    } else {
        format!("passes {}..{}", film.first_pass(), film.next_pass() - 1)
    };
    eprintln!(
        "wrote {}, {} and {} ({range}, {} this run in {:.1} s)",
        job.out.display(),
        job.png.display(),
        job.state_file.display(),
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
}
