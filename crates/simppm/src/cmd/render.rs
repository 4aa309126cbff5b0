//! `simppm render`: the progressive render loop, its progress display, periodic and final
//! writes, interruption, and the live view in tev.

use crate::*;

/// The last of `passes` passes from `first`, within [`MAX_PASS`].
pub(crate) fn last_pass(first: u32, passes: u32, what: &str) -> Result<u32> {
    first
        .checked_add(passes - 1)
        .filter(|&l| l <= MAX_PASS)
        .ok_or_else(|| {
            anyhow::anyhow!("{what} from pass {first} would go past the last pass number {MAX_PASS}")
        })
}

/// The live view of `--display-server`: a tev that is not listening, or
/// stops, is a warning (once, until it answers again); the render goes on.
pub(crate) struct LiveView {
    display: simppm::film::display::TevDisplay,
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

pub(crate) fn render(args: RenderArgs) -> Result<()> {
    check_output(&args.out)?;
    if !(args.display_every > 0.0 && args.display_every.is_finite()) {
        bail!("--display-every must be a positive number of seconds");
    }
    if let Some(address) = &args.display_server {
        simppm::film::display::check_address(address).context("--display-server")?;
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
    simppm::io::output::check_outputs(&outputs, &scene_inputs(&scene))?;
    if let Some(resume) = &args.resume {
        // Resuming rewrites the resumed state with the passes added; the
        // images must not overwrite it.
        simppm::io::output::check_outputs(&outputs[..2], &[("resumed state", resume.as_path())])?;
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
                args.scene.photons,
                renderer.initial_radius(),
                args.scene.alpha
            ),
            Integrator::Path => "path tracer, 1 sample/pixel/pass".to_string(),
        },
        rayon::current_num_threads()
    );
    if args.stats {
        eprintln!("{}", light_shares(&scene));
    }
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
                display: simppm::film::display::TevDisplay::new(address, &name, w, h)?,
                failing: false,
            })
        }
        None => None,
    };
    let start = Instant::now();
    let mut last_write = Instant::now();
    let mut last_shown = Instant::now();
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
        let wrote = last_write.elapsed().as_secs_f64() >= args.write_every;
        if wrote {
            save(&renderer)?;
            last_write = Instant::now();
        }
        if let Some(live) = &mut live {
            if done_here == 1 || wrote || last_shown.elapsed().as_secs_f64() >= args.display_every {
                live.show(renderer.film(), &progress);
                last_shown = Instant::now();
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

/// Whether two paths name the same file (both existing), or the same path.
/// The files `scene` was loaded from, as inputs no output may overwrite.
pub(crate) fn scene_inputs(scene: &Scene) -> Vec<(&'static str, &Path)> {
    scene.files.iter().map(|f| ("scene file", f.as_path())).collect()
}

pub(crate) fn stats_line(r: &PassReport) -> String {
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    match &r.search_stats {
        None => format!("pass {}: {:.1} ms", r.pass, ms(r.camera)),
        Some(s) => format!(
            "pass {}: r={:.5} queries={}{} photons={}{} | camera {:.1} ms, photons {:.1} ms, search {:.1} ms ({}) | \
             pairs tested {} in range {} ({:.2} per hit), nodes {}, leaves {}, depth {}, replication {:.2}",
            r.pass,
            r.radius,
            r.queries,
            glossy_part(r.glossy_queries),
            r.photons,
            glossy_part(r.glossy_photons),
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
pub(crate) struct Progress {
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

/// How the photons (and light samples) are split among the lights: by
/// emitted power, the emissive triangles together and each other light.
pub(crate) fn light_shares(scene: &Scene) -> String {
    let d = &scene.light_distribution;
    let n = scene.lights.len();
    let mut parts = Vec::new();
    if n > 0 {
        let share: f64 = (0..n).map(|i| d.pdf(i)).sum();
        parts.push(format!("{n} emissive triangle(s) {:.1}%", 100.0 * share));
    }
    for (k, light) in scene.delta_lights.iter().enumerate() {
        let kind = match light {
            simppm::lights::delta::DeltaLight::Point { .. } => "point",
            simppm::lights::delta::DeltaLight::Spot { .. } => "spot",
            simppm::lights::delta::DeltaLight::Directional { .. } => "directional",
        };
        parts.push(format!("light {} ({kind}) {:.1}%", k + 1, 100.0 * d.pdf(n + k)));
    }
    if scene.environment.is_some() {
        let k = n + scene.delta_lights.len();
        parts.push(format!("environment {:.1}%", 100.0 * d.pdf(k)));
    }
    format!("photons and light samples by power: {}", parts.join(", "))
}

/// ` (glossy N)` when some of a pass's queries or photons are on glossy
/// surfaces, else nothing.
fn glossy_part(n: usize) -> String {
    if n == 0 {
        String::new()
    } else {
        format!(" (glossy {n})")
    }
}
