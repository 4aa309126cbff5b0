//! simppm in Python: the extension module `simppm` (pyo3, the stable ABI of
//! CPython 3.9 and later), built by maturin: `pip install ./crates/simppm-py`
//! (docs/PYTHON.md).
//!
//! It mirrors the library, not the command line's flags: a [`Scene`] is
//! loaded once; a [`Renderer`] renders passes into its film, progressively
//! (`render_pass`, `render(passes=…)`, `render(time=…)`), and gives the
//! image as a numpy array, writes it, saves and resumes its state; `merge`
//! sums the states of pass ranges; `compare` measures an image against a
//! reference. The settings take the names and defaults of `simppm render`'s
//! flags, and the same settings give the same bytes as the command line.
//!
//! Each renderer has a rayon pool of its own (`threads`). The library's
//! renderer lives on one of its workers, the render thread (a Vulkan search
//! cannot move between threads), which runs the calls sent to it in order;
//! Python waits for each with the GIL released, looking for signals every
//! 20 ms. Ctrl-C raises `KeyboardInterrupt` at once, the pass in progress
//! still completing into the film. The library's errors are exceptions of
//! the module's classes (`simppm.SceneError`, …), with the command line's
//! messages.

mod errors;
mod settings;

use errors::{settings as settings_error, IntoPy, Kind};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyType};
use settings::{Args, GlossyArg, SizeArg, BACKENDS, DIRECT, INTEGRATORS};
use simppm::film::state::{Fingerprint, RenderState};
use simppm::film::{Film, MAX_PASS};
use simppm::Renderer as LibRenderer;
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// Passes a render without a count or time renders in all, as
/// `simppm render` without `--passes` or `--time`.
const DEFAULT_PASSES: u32 = 128;

/// The longest `time`, in seconds, as `--time`.
const MAX_TIME: f64 = 1e12;

// ---------------------------------------------------------------------------
// Images between the library (rows of `[f32; 3]`, row 0 at the top) and
// numpy (float32 arrays of shape (H, W, 3)).

/// `pixels` (`width`×`height`) as a new, writable numpy array.
fn to_numpy<'py>(
    py: Python<'py>,
    width: u32,
    height: u32,
    pixels: &[[f32; 3]],
) -> PyResult<Bound<'py, PyAny>> {
    let bytes = PyByteArray::new(py, bytemuck::cast_slice(pixels));
    let np = py.import("numpy")?;
    np.call_method1("frombuffer", (bytes, "float32"))?
        .call_method1("reshape", ((height as usize, width as usize, 3usize),))
}

/// An array-like of shape (H, W, 3) as pixels: `(width, height, pixels)`.
fn from_numpy(py: Python<'_>, array: &Bound<'_, PyAny>, what: &str) -> PyResult<(u32, u32, Vec<[f32; 3]>)> {
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float32")?;
    let a = np.getattr("ascontiguousarray")?.call((array,), Some(&kwargs))?;
    let shape: Vec<usize> = a.getattr("shape")?.extract()?;
    let (h, w) = match shape[..] {
        [h, w, 3] => (h, w),
        _ => {
            return Err(PyValueError::new_err(format!(
                "the {what} must be an array of shape (height, width, 3), got shape {shape:?}"
            )))
        }
    };
    let (Ok(width), Ok(height)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(PyValueError::new_err(format!("the {what} is too large: {w}x{h}")));
    };
    let bytes = a.call_method0("tobytes")?;
    let bytes = bytes.cast::<PyBytes>()?;
    Ok((width, height, bytemuck::pod_collect_to_vec(bytes.as_bytes())))
}

/// An image given as a path (an EXR, read and checked as `simppm compare`
/// reads it) or as an array: `(name in messages, width, height, pixels)`;
/// the names make `simppm compare`'s messages (`a.exr is 4x4 but the
/// reference b.exr is 5x4`).
fn image_arg(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<(String, u32, u32, Vec<[f32; 3]>)> {
    let (name, path, (w, h, pixels)) = match image.extract::<PathBuf>() {
        Ok(path) => {
            let read = simppm::io::image::read_exr(&path).py(py)?;
            (path.display().to_string(), path, read)
        }
        Err(_) => (
            format!("the {what}"),
            PathBuf::from(what),
            from_numpy(py, image, what)?,
        ),
    };
    simppm::film::compare::check_pixels(&path, w, &pixels).py(py)?;
    Ok((name, w, h, pixels))
}

/// Emits the scene's warnings as Python `UserWarning`s (the command line
/// prints them as `warning: …`).
fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    if warnings.is_empty() {
        return Ok(());
    }
    let warn = py.import("warnings")?.getattr("warn")?;
    for w in warnings {
        warn.call1((w.as_str(), py.get_type::<pyo3::exceptions::PyUserWarning>(), 3))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Scenes.

/// A loaded scene: a TOML description (.toml), a glTF 2.0 scene
/// (.gltf/.glb) or a bare OBJ, or one built in (`Scene.builtin`).
/// Immutable; several renderers may share it.
#[pyclass(frozen, module = "simppm", name = "Scene")]
#[derive(Debug)]
pub struct Scene {
    inner: Arc<simppm::Scene>,
}

#[pymethods]
impl Scene {
    /// Loads the scene file at `path`: a TOML description (.toml, naming an
    /// OBJ or glTF and the camera), a glTF 2.0 scene (.gltf, .glb: its own
    /// camera and lights) or a bare OBJ (framed by a default camera). Its
    /// warnings are emitted as `UserWarning`s (and kept in `warnings`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let scene = py.detach(|| simppm::Scene::load(&path)).py(py)?;
        warn_all(py, &scene.warnings)?;
        Ok(Self {
            inner: Arc::new(scene),
        })
    }

    /// A scene built into the module, by name (`BUILTIN_SCENES`):
    /// `cornell-box` (the default, as `simppm render` without a scene),
    /// `cornell-glass` or `spot-room`.
    #[staticmethod]
    #[pyo3(signature = (name = simppm::scene::BUILTIN_SCENES[0]), text_signature = "(name='cornell-box')")]
    fn builtin(py: Python<'_>, name: &str) -> PyResult<Self> {
        let scene = simppm::Scene::builtin(name).py(py)?;
        warn_all(py, &scene.warnings)?;
        Ok(Self {
            inner: Arc::new(scene),
        })
    }

    /// The scene's name in messages: its file, or `(embedded NAME)`.
    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }

    /// Image width in pixels (the camera's).
    #[getter]
    fn width(&self) -> u32 {
        self.inner.camera.width
    }

    /// Image height in pixels (the camera's).
    #[getter]
    fn height(&self) -> u32 {
        self.inner.camera.height
    }

    /// Number of triangles.
    #[getter]
    fn triangles(&self) -> usize {
        self.inner.triangles.len()
    }

    /// The loader's warnings (also emitted as `UserWarning`s).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    /// The files the scene was read from.
    #[getter]
    fn files(&self) -> Vec<String> {
        self.inner.files.iter().map(|f| f.display().to_string()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "<simppm.Scene {:?}: {}x{}, {} triangles>",
            self.inner.source,
            self.inner.camera.width,
            self.inner.camera.height,
            self.inner.triangles.len()
        )
    }
}

// ---------------------------------------------------------------------------
// Renderers.

/// Work for the render thread: a call on the library's renderer.
type Job = Box<dyn for<'s, 'r> FnOnce(&'r mut LibRenderer<'s>) + Send>;

/// What the render thread tells once its renderer is open.
#[derive(Debug)]
struct Opened {
    settings: simppm::RenderSettings,
    initial_radius: f32,
    search_backend: String,
    notices: Vec<String>,
}

/// How often a call waiting for the render thread looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(20);

/// The render thread: opens the library's renderer of `scene` and runs
/// the jobs sent to it, in order, until the Python renderer is dropped. The
/// library's renderer stays on this thread (a Vulkan search cannot move
/// between threads); the thread is one of the renderer's rayon workers, so
/// the parallel work of its passes runs on the renderer's pool.
fn render_thread(
    scene: Arc<simppm::Scene>,
    settings: simppm::RenderSettings,
    first_pass: u32,
    opened: mpsc::SyncSender<simppm::Result<Opened>>,
    jobs: mpsc::Receiver<Job>,
) {
    let open = || -> simppm::Result<LibRenderer<'_>> {
        let mut r = LibRenderer::new(&scene, settings)?;
        let cam = &scene.camera;
        r.set_film(Film::new(cam.width, cam.height, first_pass))?;
        Ok(r)
    };
    let mut renderer = match open() {
        Ok(r) => r,
        Err(e) => {
            let _ = opened.send(Err(e));
            return;
        }
    };
    let info = Opened {
        settings: renderer.settings().clone(),
        initial_radius: renderer.initial_radius(),
        search_backend: renderer.search_backend(),
        notices: renderer.take_notices(),
    };
    if opened.send(Ok(info)).is_err() {
        return;
    }
    drop(opened);
    while let Ok(job) = jobs.recv() {
        job(&mut renderer);
    }
}

/// A render in progress: passes accumulated into a film.
#[pyclass(frozen, module = "simppm", name = "Renderer")]
#[derive(Debug)]
pub struct Renderer {
    /// The render thread's queue.
    jobs: mpsc::Sender<Job>,
    /// The workers (the render thread among them).
    pool: rayon::ThreadPool,
    scene: Py<Scene>,
    settings: Py<PyDict>,
    width: u32,
    height: u32,
    initial_radius: f32,
    search_backend: String,
    /// The last pass the render was asked for, written into states (as the
    /// command line's `--passes`/`--passes-to`).
    target_last: Mutex<Option<u32>>,
    notices: Mutex<Vec<String>>,
}

/// `m` locked (its data stays usable after a panic elsewhere: a plain
/// value, never left half-written).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The error of a render thread that has stopped (a panic, reported above
/// it on stderr).
fn thread_gone() -> PyErr {
    PyRuntimeError::new_err(
        "the renderer's render thread stopped (a panic, printed above): this renderer cannot go on",
    )
}

/// Waits for `reply` with the GIL released, looking for signals meanwhile:
/// Ctrl-C raises `KeyboardInterrupt` at once, while the call goes on to its
/// end on the render thread (later calls wait for it).
fn wait<R: Send>(py: Python<'_>, mut reply: mpsc::Receiver<R>) -> PyResult<R> {
    loop {
        let (back, got) = py.detach(move || {
            let got = reply.recv_timeout(SIGNAL_POLL);
            (reply, got)
        });
        reply = back;
        match got {
            Ok(v) => return Ok(v),
            Err(mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => return Err(thread_gone()),
        }
    }
}

impl Renderer {
    /// Runs `f` on the library's renderer, on the render thread, and waits
    /// for its result (interruptibly, see [`wait`]).
    fn call<R, F>(&self, py: Python<'_>, f: F) -> PyResult<R>
    where
        R: Send + 'static,
        F: for<'s, 'r> FnOnce(&'r mut LibRenderer<'s>) -> R + Send + 'static,
    {
        let (tx, rx) = mpsc::sync_channel(1);
        let job: Job = Box::new(move |r| {
            let _ = tx.send(f(r));
        });
        self.jobs.send(job).map_err(|_| thread_gone())?;
        wait(py, rx)
    }

    fn film(&self, py: Python<'_>) -> PyResult<Film> {
        self.call(py, |r| r.film().clone())
    }

    fn next(&self, py: Python<'_>) -> PyResult<u32> {
        self.call(py, |r| r.film().next_pass())
    }

    /// Renders one pass on the render thread.
    fn pass(&self, py: Python<'_>) -> PyResult<simppm::PassReport> {
        let report = self.call(py, |r| r.render_pass())?.py(py)?;
        lock(&self.notices).extend(report.notices.iter().cloned());
        Ok(report)
    }

    /// The last pass `render(passes, passes_to)` renders to (`None`: only
    /// the time bounds it), with the command line's checks.
    fn last_pass(
        &self,
        py: Python<'_>,
        passes: Option<u32>,
        passes_to: Option<u32>,
        timed: bool,
    ) -> PyResult<Option<u32>> {
        let (first, next) = self.call(py, |r| (r.film().first_pass(), r.film().next_pass()))?;
        if passes == Some(0) {
            return Err(settings_error(py, "--passes must be at least 1"));
        }
        if passes_to.is_some_and(|p| p > MAX_PASS) {
            return Err(settings_error(
                py,
                format!("--passes-to must be at most {MAX_PASS}, the last pass number"),
            ));
        }
        let end_of = |p: u32| {
            next.checked_add(p - 1).filter(|&l| l <= MAX_PASS).ok_or_else(|| {
                settings_error(
                    py,
                    format!("--passes from pass {next} would go past the last pass number {MAX_PASS}"),
                )
            })
        };
        let last = match (passes, passes_to) {
            (Some(p), Some(b)) => {
                let end = end_of(p)?;
                if end != b {
                    return Err(settings_error(
                        py,
                        format!(
                            "--passes {p} and --passes-to {b} disagree: from pass {next}, {p} passes end at \
                             pass {end}; give one of them"
                        ),
                    ));
                }
                Some(b)
            }
            (None, Some(b)) => Some(b),
            (Some(p), None) => Some(end_of(p)?),
            (None, None) if timed => None,
            (None, None) => Some(match *lock(&self.target_last) {
                Some(t) => t,
                None => first
                    .checked_add(DEFAULT_PASSES - 1)
                    .unwrap_or(MAX_PASS)
                    .min(MAX_PASS),
            }),
        };
        if let Some(b) = last {
            if b < first {
                return Err(settings_error(
                    py,
                    format!("--passes-to {b} is before the first pass {first}"),
                ));
            }
            *lock(&self.target_last) = Some(b);
        }
        Ok(last)
    }

    fn report_dict<'py>(py: Python<'py>, r: &simppm::PassReport) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("pass", r.pass)?;
        d.set_item("radius", r.radius)?;
        d.set_item("queries", r.queries)?;
        d.set_item("glossy_queries", r.glossy_queries)?;
        d.set_item("photons", r.photons)?;
        d.set_item("glossy_photons", r.glossy_photons)?;
        d.set_item("photon_paths", r.photon_paths)?;
        d.set_item("camera_s", r.camera.as_secs_f64())?;
        d.set_item("photon_tracing_s", r.photon_tracing.as_secs_f64())?;
        d.set_item("search_s", r.search.as_secs_f64())?;
        d.set_item(
            "search",
            r.search_form.map(|f| match f {
                simppm::SearchForm::Cpu => "cpu",
                simppm::SearchForm::Vulkan => "vulkan",
            }),
        )?;
        d.set_item("notices", r.notices.clone())?;
        Ok(d)
    }

    /// Checks that `path` may be written as the `what` (not a scene file,
    /// in an existing, writable directory), as the command line checks its
    /// outputs.
    fn check_output(&self, py: Python<'_>, what: &str, path: &Path) -> PyResult<()> {
        let scene = self.scene.get().inner.clone();
        let inputs: Vec<(&str, &Path)> = scene.files.iter().map(|f| ("scene file", f.as_path())).collect();
        simppm::io::output::check_outputs(&[(what, path)], &inputs).py(py)
    }
}

/// The extension of `path`, lowercase.
fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default()
}

#[pymethods]
impl Renderer {
    /// A renderer of `scene` with an empty film. The settings take the
    /// names and defaults of `simppm render`'s flags; `threads` workers
    /// (default: all cores) render its passes; `passes_from` is the first
    /// pass (for splitting a render across machines, then `merge`).
    #[new]
    #[pyo3(signature = (
        scene,
        *,
        integrator = "ppm".to_string(),
        photons = None,
        radius = None,
        alpha = f64::from(simppm::integrators::ppm::DEFAULT_ALPHA),
        seed = 0,
        max_depth = 16,
        direct = "nee".to_string(),
        light_samples = simppm::render::DEFAULT_LIGHT_SAMPLES,
        boundary_correction = true,
        glossy_gather = Some(GlossyArg::Roughness(f64::from(simppm::integrators::ppm::DEFAULT_GLOSSY_GATHER))),
        pilot_passes = simppm::render::DEFAULT_PILOT_PASSES,
        threads = None,
        backend = "auto".to_string(),
        gpu_memory = None,
        passes_from = 1,
    ),
    // The defaults that are expressions, written out for help() and stubs.
    text_signature = "(scene, *, integrator='ppm', photons=None, radius=None, alpha=0.6666667, seed=0, \
        max_depth=16, direct='nee', light_samples=1, boundary_correction=True, glossy_gather=0.3, pilot_passes=8, \
        threads=None, \
        backend='auto', gpu_memory=None, passes_from=1)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: Bound<'_, Scene>,
        integrator: String,
        photons: Option<usize>,
        radius: Option<f64>,
        alpha: f64,
        seed: u32,
        max_depth: u32,
        direct: String,
        light_samples: u32,
        boundary_correction: bool,
        glossy_gather: Option<GlossyArg>,
        pilot_passes: u32,
        threads: Option<usize>,
        backend: String,
        gpu_memory: Option<SizeArg>,
        passes_from: u32,
    ) -> PyResult<Self> {
        if threads == Some(0) {
            return Err(settings_error(py, "--threads must be at least 1"));
        }
        if passes_from == 0 {
            return Err(settings_error(
                py,
                "--passes-from is 1-based: it must be at least 1",
            ));
        }
        if passes_from > MAX_PASS {
            return Err(settings_error(
                py,
                format!("--passes-from must be at most {MAX_PASS}, the last pass number"),
            ));
        }
        let args = Args {
            integrator,
            photons,
            radius,
            alpha,
            seed,
            max_depth,
            direct,
            light_samples,
            boundary_correction,
            glossy_gather,
            pilot_passes,
            backend,
            gpu_memory,
        };
        let owner = scene.get().inner.clone();
        let render_settings = args.settings(py, &owner)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .thread_name(|i| format!("simppm-{i}"))
            // A panic on the render thread ends only that thread (its
            // message is printed; the renderer's calls then fail), not the
            // process.
            .panic_handler(|_| {})
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start the worker threads: {e}")))?;
        let (width, height) = (owner.camera.width, owner.camera.height);
        let (opened_tx, opened_rx) = mpsc::sync_channel(1);
        let (jobs, jobs_rx) = mpsc::channel();
        pool.spawn(move || render_thread(owner, render_settings, passes_from, opened_tx, jobs_rx));
        // Opening a Vulkan search takes a while: waited for without the GIL.
        let opened = wait(py, opened_rx)?.py(py)?;
        let settings = PyDict::new(py);
        let s = &opened.settings;
        settings.set_item("integrator", settings::name_of(INTEGRATORS, &s.integrator))?;
        settings.set_item("photons", s.photons)?;
        settings.set_item("radius", s.radius)?;
        settings.set_item("alpha", s.alpha)?;
        settings.set_item("seed", s.seed)?;
        settings.set_item("max_depth", s.max_depth)?;
        settings.set_item("direct", settings::name_of(DIRECT, &s.direct))?;
        settings.set_item("light_samples", s.light_samples)?;
        settings.set_item("boundary_correction", s.boundary_correction)?;
        settings.set_item("glossy_gather", s.glossy_gather)?;
        settings.set_item("pilot_passes", s.pilot_passes)?;
        settings.set_item("threads", threads)?;
        settings.set_item("backend", settings::name_of(BACKENDS, &s.backend))?;
        settings.set_item("gpu_memory", s.gpu_memory)?;
        Ok(Self {
            jobs,
            pool,
            scene: scene.unbind(),
            settings: settings.unbind(),
            width,
            height,
            initial_radius: opened.initial_radius,
            search_backend: opened.search_backend,
            target_last: Mutex::new(None),
            notices: Mutex::new(opened.notices),
        })
    }

    /// A renderer that continues the render saved in `state`
    /// (`save_state`, or `simppm render`'s .state file): `scene` and the
    /// settings must be those of the render that wrote it (a
    /// `StateError` lists what differs). A later `render()` without a count
    /// goes on to the state's target, as `simppm render --resume`.
    #[classmethod]
    #[pyo3(signature = (scene, state, **settings))]
    fn resume(
        cls: &Bound<'_, PyType>,
        scene: Bound<'_, Scene>,
        state: PathBuf,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Py<Self>> {
        let py = cls.py();
        if let Some(s) = settings {
            if s.contains("passes_from")? {
                return Err(PyValueError::new_err(
                    "resume takes no passes_from: the state's passes say where it goes on",
                ));
            }
        }
        let renderer = cls.call((scene,), settings)?.cast_into::<Self>()?;
        {
            let me = renderer.get();
            let saved = RenderState::read(&state).py(py)?;
            let fingerprint = me.call(py, |r| Fingerprint::of(r))?;
            let diff = saved.fingerprint.differences(&fingerprint);
            if !diff.is_empty() {
                return Err(errors::raise(
                    py,
                    Kind::State,
                    format!(
                        "{}: this state comes from another render, so it cannot be resumed here:\n  {}",
                        state.display(),
                        diff.join("\n  ")
                    ),
                ));
            }
            *lock(&me.target_last) = saved.target_last_pass;
            let film = saved.film;
            me.call(py, move |r| r.set_film(film))?.py(py)?;
        }
        Ok(renderer.unbind())
    }

    /// Renders the next pass (the GIL released) and returns what it did:
    /// pass number, radius, query and photon counts, phase times (seconds),
    /// which search ran it and its notices.
    fn render_pass<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if self.next(py)? > MAX_PASS {
            return Err(settings_error(
                py,
                format!("the render is at the last pass number {MAX_PASS}"),
            ));
        }
        let report = self.pass(py)?;
        let d = Self::report_dict(py, &report)?;
        Ok(d)
    }

    /// Renders passes progressively and returns how many it rendered.
    ///
    /// `passes`: this many more passes; `passes_to`: up to this pass number
    /// (included); `time`: a budget in seconds, stopping after the last pass
    /// that fits (at least one). Without any of them it goes on to the
    /// target (a resumed state's, or the last count asked for), or renders
    /// 128 passes in all, as `simppm render` without `--passes`.
    /// `callback(k, image)` is called after each pass `k` with the image so
    /// far (a numpy array); returning `False` stops the render.
    ///
    /// Ctrl-C (SIGINT) stops it after the pass in progress: it raises
    /// `KeyboardInterrupt`, and the passes rendered stay in the film.
    #[pyo3(signature = (passes = None, *, time = None, passes_to = None, callback = None))]
    fn render(
        &self,
        py: Python<'_>,
        passes: Option<u32>,
        time: Option<f64>,
        passes_to: Option<u32>,
        callback: Option<Bound<'_, PyAny>>,
    ) -> PyResult<u32> {
        let budget = match time {
            None => None,
            Some(t) if !(t > 0.0 && t.is_finite()) => {
                return Err(settings_error(py, "--time must be a positive number of seconds"))
            }
            Some(t) if t > MAX_TIME => {
                return Err(settings_error(
                    py,
                    format!("--time {t:e} is too long: give at most {MAX_TIME:e} seconds"),
                ))
            }
            Some(t) => Some(Duration::from_secs_f64(t)),
        };
        let last = self.last_pass(py, passes, passes_to, budget.is_some())?;
        let start = Instant::now();
        let mut done = 0u32;
        loop {
            py.check_signals()?;
            let next = self.next(py)?;
            if last.is_some_and(|b| next > b) || next > MAX_PASS {
                break;
            }
            if let (Some(b), true) = (budget, done > 0) {
                // Stop when one more pass of the mean length would overrun.
                let mean = start.elapsed() / done;
                if start.elapsed() + mean > b {
                    break;
                }
            }
            let report = self.pass(py)?;
            done += 1;
            if let Some(callback) = &callback {
                let image = self.image(py)?;
                let answer = callback.call1((report.pass, image))?;
                if answer.is(pyo3::types::PyBool::new(py, false)) {
                    break;
                }
            }
        }
        py.check_signals()?;
        Ok(done)
    }

    /// The image so far: linear radiance, a float32 array of shape
    /// (height, width, 3), row 0 at the top (black before the first pass).
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let image = self.call(py, |r| r.film().image())?;
        to_numpy(py, self.width, self.height, &image)
    }

    /// Writes the image: `.exr` as linear RGB float32 (the bytes `simppm
    /// render` writes), `.png` as the clamped sRGB preview; atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let ext = extension(&path);
        if ext != "exr" && ext != "png" {
            return Err(PyValueError::new_err(format!(
                "{}: save writes .exr (linear float32) or .png (sRGB preview) files",
                path.display()
            )));
        }
        self.check_output(py, "image", &path)?;
        let image = self.call(py, |r| r.film().image())?;
        let (w, h) = (self.width, self.height);
        py.detach(|| {
            if ext == "exr" {
                simppm::io::image::write_exr(&path, w, h, &image)
            } else {
                simppm::io::image::write_png(&path, w, h, &image)
            }
        })
        .py(py)
    }

    /// Writes the render state (the film's exact sums with the settings and
    /// scene that made them, as `simppm render`'s .state file) to `path`,
    /// for `Renderer.resume`, `merge` or `simppm render --resume`.
    fn save_state(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        self.check_output(py, "state", &path)?;
        let target_last_pass = *lock(&self.target_last);
        let state = self.call(py, move |r| RenderState {
            fingerprint: Fingerprint::of(r),
            film: r.film().clone(),
            target_last_pass,
        })?;
        py.detach(|| state.write(&path)).py(py)
    }

    /// Passes accumulated in the film.
    #[getter]
    fn passes(&self, py: Python<'_>) -> PyResult<u32> {
        self.call(py, |r| r.film().passes())
    }

    /// The film's first pass (1 unless `passes_from` said otherwise).
    #[getter]
    fn first_pass(&self, py: Python<'_>) -> PyResult<u32> {
        self.call(py, |r| r.film().first_pass())
    }

    /// The pass the next `render_pass` renders.
    #[getter]
    fn next_pass(&self, py: Python<'_>) -> PyResult<u32> {
        self.next(py)
    }

    /// Image width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.height
    }

    /// The initial radius r0 (given, or derived from the scene).
    #[getter]
    fn initial_radius(&self) -> f32 {
        self.initial_radius
    }

    /// Worker threads of this renderer.
    #[getter]
    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The range search in use, in words (backend, device or threads).
    #[getter]
    fn search_backend(&self) -> String {
        self.search_backend.clone()
    }

    /// Notices so far: a Vulkan backend that fell back to the CPU.
    #[getter]
    fn notices(&self) -> Vec<String> {
        lock(&self.notices).clone()
    }

    /// The scene rendered.
    #[getter]
    fn scene(&self, py: Python<'_>) -> Py<Scene> {
        self.scene.clone_ref(py)
    }

    /// The settings in effect, by the constructor's names (`radius` None:
    /// derived from the scene, see `initial_radius`).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.settings.bind(py).copy()
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let film = self.film(py)?;
        let integrator = self
            .settings
            .bind(py)
            .get_item("integrator")
            .ok()
            .flatten()
            .map_or_else(String::new, |v| v.to_string());
        Ok(format!(
            "<simppm.Renderer {integrator} of {:?}: {}x{}, {} passes from pass {}>",
            self.scene.get().inner.source,
            film.width,
            film.height,
            film.passes(),
            film.first_pass()
        ))
    }
}

// ---------------------------------------------------------------------------
// Functions.

/// Sums the render states of disjoint, contiguous pass ranges (renderers
/// with `passes_from`, `simppm render --passes-from/--passes-to`) into one
/// image, bit for bit the uninterrupted render's, and returns it. With
/// `out` (an .exr), writes it there with a PNG preview and the merged
/// state beside it, as `simppm merge -o`.
#[pyfunction]
#[pyo3(signature = (states, out = None))]
fn merge<'py>(py: Python<'py>, states: Vec<PathBuf>, out: Option<PathBuf>) -> PyResult<Bound<'py, PyAny>> {
    let mut locks = Vec::new();
    let mut outputs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(out) = &out {
        if extension(out) != "exr" {
            return Err(settings_error(
                py,
                format!(
                    "{}: out must end in .exr (a PNG preview is written beside it)",
                    out.display()
                ),
            ));
        }
        outputs = vec![
            ("image", out.clone()),
            ("preview", simppm::film::preview_path(out)),
            ("state", simppm::film::state::state_path(out)),
        ];
        let o: Vec<(&str, &Path)> = outputs.iter().map(|(w, p)| (*w, p.as_path())).collect();
        let inputs: Vec<(&str, &Path)> = states.iter().map(|p| ("merged state", p.as_path())).collect();
        simppm::io::output::check_outputs(&o, &inputs).py(py)?;
        for (what, path) in &o {
            locks.push(simppm::io::output::OutputLock::acquire(what, path).py(py)?);
        }
    }
    let merged = py
        .detach(|| {
            let read = states
                .iter()
                .map(|p| RenderState::read(p).map(|s| (p.clone(), s)))
                .collect::<simppm::Result<Vec<_>>>()?;
            let merged = simppm::film::state::merge(&read)?;
            if let [(_, out), (_, png), (_, state)] = &outputs[..] {
                merged.film.write(out, Some(png))?;
                merged.write(state)?;
            }
            Ok(merged)
        })
        .py(py)?;
    drop(locks);
    to_numpy(py, merged.film.width, merged.film.height, &merged.film.image())
}

/// Compares `image` with `reference`, each a float32-convertible array of
/// shape (height, width, 3) or the path of an EXR, as `simppm compare`
/// does: a dict with `rel_mse` (mean of (a-r)^2/(r^2+0.01)), `rmse`,
/// `luminance_ratio`, `worst_percent_share` (of rel_mse in the worst 1% of
/// the pixels) and `pixels`, the keys of `simppm compare --json`.
#[pyfunction]
fn compare<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    reference: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let (a_name, w, h, a) = image_arg(py, image, "image")?;
    let (r_name, rw, rh, r) = image_arg(py, reference, "reference")?;
    if (w, h) != (rw, rh) {
        return Err(PyValueError::new_err(format!(
            "{a_name} is {w}x{h} but {r_name} is {rw}x{rh}"
        )));
    }
    let e = simppm::film::compare::compare(&a, &r);
    let d = PyDict::new(py);
    d.set_item("pixels", e.pixels)?;
    d.set_item("rel_mse", e.rel_mse)?;
    d.set_item("rmse", e.rmse)?;
    d.set_item("luminance_ratio", e.luminance_ratio)?;
    d.set_item("worst_percent_share", e.worst_percent_share)?;
    Ok(d)
}

/// Reads an EXR's RGB channels as a float32 array of shape (height, width,
/// 3).
#[pyfunction]
fn read_exr<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let (w, h, pixels) = simppm::io::image::read_exr(&path).py(py)?;
    to_numpy(py, w, h, &pixels)
}

/// The module `simppm`.
#[pymodule]
#[pyo3(name = "simppm")]
fn simppm_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scene>()?;
    m.add_class::<Renderer>()?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    errors::add_classes(m)?;
    let integrators: Vec<&str> = INTEGRATORS.iter().map(|(n, _)| *n).collect();
    let backends: Vec<&str> = BACKENDS.iter().map(|(n, _)| *n).collect();
    m.add("INTEGRATORS", pyo3::types::PyTuple::new(m.py(), integrators)?)?;
    m.add("BACKENDS", pyo3::types::PyTuple::new(m.py(), backends)?)?;
    m.add(
        "BUILTIN_SCENES",
        pyo3::types::PyTuple::new(m.py(), simppm::scene::BUILTIN_SCENES)?,
    )?;
    Ok(())
}
