//! The render loop: passes accumulated into a film.

use crate::error::{Error, Result};
use crate::film::Film;
use crate::integrators::hybrid::{hybrid_pass, HybridSettings};
use crate::integrators::path::path_pass;
use crate::integrators::ppm::{
    camera_pass, default_radius, photon_pass, photon_pass_into, radius_squared, CameraSettings, DirectLight,
    GlossyQuery, PhotonBuffers, PhotonSettings,
};
use crate::integrators::vcm::efficiency::{
    Decision, Pilot, LIGHT_PATH_MARGIN, LIGHT_PATH_PROBE, PROBE_MERGED_ONLY_MAX, PROBE_PASSES,
};
use crate::integrators::vcm::mis::Mask;
use crate::integrators::vcm::{vcm_pass_on, VcmPass, VcmSettings};
use crate::scene::Scene;
use crate::search::{BackendChoice, SearchEngine, SearchForm};
use simppm_search::dump::PassDump;
use simppm_search::SearchStats;
use std::time::{Duration, Instant};

/// Light samples per query location and pass by default (see
/// docs/ESTIMATOR.md for the measurement).
pub const DEFAULT_LIGHT_SAMPLES: u32 = 1;

/// Vertex connection and merging's pilot passes by default: its first
/// passes, which weigh every sample under every mask of techniques, from
/// which each pixel's mask is chosen for the passes after
/// ([`crate::integrators::vcm::efficiency`]).
pub const DEFAULT_PILOT_PASSES: u32 = 8;

/// Photon paths per pass of the photon mapper by default.
pub const DEFAULT_PHOTONS: usize = 200_000;

/// Photon paths per pass by default for `integrator` on `scene`: the photon
/// mapper's [`DEFAULT_PHOTONS`]; for the hybrid, whose photons carry only
/// the caustics beside a path-traced sample per pixel, one path per pixel
/// (measured at equal time: 200 000 paths on a 128 × 128 image made its
/// passes 7× the path tracer's, and its error twice the path tracer's on
/// `scenes/metal-caustic`; one per pixel 1.2×, on `scenes/cornell-glass`
/// 1.0×; docs/BENCHMARKS.md).
pub fn default_photons(integrator: Integrator, scene: &Scene) -> usize {
    match integrator {
        Integrator::Hybrid | Integrator::Vcm => scene.camera.pixels(),
        Integrator::Ppm | Integrator::Path => DEFAULT_PHOTONS,
    }
}

/// Which estimator fills the film.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Progressive photon mapping with the simultaneous range search.
    Ppm,
    /// The reference path tracer (one sample per pixel per pass).
    Path,
    /// The path tracer with photon-mapped caustics
    /// ([`crate::integrators::hybrid`]).
    Hybrid,
    /// Vertex connection and merging ([`crate::integrators::vcm`]): path
    /// tracing, light tracing, connections and photon merging weighed
    /// against each other.
    Vcm,
}

impl Integrator {
    /// Whether passes trace photons and search them.
    pub fn uses_photons(self) -> bool {
        self != Integrator::Path
    }

    /// The name on the command line and in states.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Ppm => "ppm",
            Integrator::Path => "path",
            Integrator::Hybrid => "hybrid",
            Integrator::Vcm => "vcm",
        }
    }
}

/// Settings of a render.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// The estimator.
    pub integrator: Integrator,
    /// Photon paths per pass.
    pub photons: usize,
    /// Initial radius r0; `None` derives it from the scene ([`default_radius`]).
    pub radius: Option<f32>,
    /// Radius schedule exponent α in (0, 1): r_k² = r0² k^(α−1).
    pub alpha: f32,
    /// Seed of every random choice.
    pub seed: u32,
    /// Longest light path, in bounces (scattering events between the light
    /// and the eye), the same in the path tracer and the photon mapper.
    pub max_depth: u32,
    /// How the photon mapper counts direct light.
    pub direct: DirectLight,
    /// Light samples per query location and pass with [`DirectLight::Nee`].
    pub light_samples: u32,
    /// Divide each query's photon flux by the part of its disk that its own
    /// surface covers ([`crate::integrators::ppm::boundary_fraction`]), against the
    /// darkening at concave creases.
    pub boundary_correction: bool,
    /// The range search's backend (the library default is the CPU; the
    /// command line's is `auto`).
    pub backend: BackendChoice,
    /// Device memory the Vulkan search may hold (bytes); `None`: half the
    /// device heap.
    pub gpu_memory: Option<u64>,
    /// Gather caustic photons (every bounce since the light off a mirror
    /// or smooth glass, at least one) on rough metal and rough glass of at
    /// least this roughness (√α, as in MTL `Pr`; `None`: on none), the
    /// camera paths continuing through them
    /// ([`crate::integrators::ppm::CameraSettings::glossy_gather`]).
    pub glossy_gather: Option<f32>,
    /// Vertex connection and merging's pilot passes
    /// ([`DEFAULT_PILOT_PASSES`]); 0: every technique at every pixel.
    pub pilot_passes: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            integrator: Integrator::Ppm,
            photons: DEFAULT_PHOTONS,
            radius: None,
            alpha: crate::integrators::ppm::DEFAULT_ALPHA,
            seed: 0,
            max_depth: 16,
            direct: DirectLight::default(),
            light_samples: DEFAULT_LIGHT_SAMPLES,
            boundary_correction: true,
            backend: BackendChoice::Cpu,
            gpu_memory: None,
            glossy_gather: Some(crate::integrators::ppm::DEFAULT_GLOSSY_GATHER),
            pilot_passes: DEFAULT_PILOT_PASSES,
        }
    }
}

/// What one pass did.
#[derive(Clone, Debug, Default)]
pub struct PassReport {
    /// Pass index (1-based).
    pub pass: u32,
    /// Radius used.
    pub radius: f32,
    /// Query locations.
    pub queries: usize,
    /// Of those, on glossy surfaces (their photons weighed by the BSDF).
    pub glossy_queries: usize,
    /// Photons stored.
    pub photons: usize,
    /// Of those, on glossy surfaces.
    pub glossy_photons: usize,
    /// Photon paths traced.
    pub photon_paths: usize,
    /// Time tracing camera paths (the whole pass for the path tracer).
    pub camera: Duration,
    /// Time tracing photons.
    pub photon_tracing: Duration,
    /// Time in the range search.
    pub search: Duration,
    /// Range-search statistics.
    pub search_stats: Option<SearchStats>,
    /// Notices of the pass (a backend that fell back to the CPU).
    pub notices: Vec<String>,
    /// Which search computed the pass (`None` for the path tracer, and for
    /// a vertex connection and merging pass that merged nothing).
    pub search_form: Option<SearchForm>,
}

/// A render in progress.
#[derive(Debug)]
pub struct Renderer<'a> {
    scene: &'a Scene,
    settings: RenderSettings,
    r0: f32,
    film: Film,
    photon_buffers: PhotonBuffers,
    search: SearchEngine,
    /// Passes rendered by this renderer whose search ran on the CPU and on
    /// Vulkan.
    passes_by_form: [u32; 2],
    /// Whether the search opened on Vulkan.
    opened_on_vulkan: bool,
    /// Vertex connection and merging's pilot statistics and, once chosen,
    /// each pixel's mask.
    pilot: Pilot,
    masks: Option<Vec<Mask>>,
    /// Where the pilot's masks need light paths, the probe passes'
    /// statistics (fewer light paths), and the pilot's choice to compare.
    probe: Option<(Pilot, Decision)>,
    light_path_divisor: Option<u32>,
}

impl<'a> Renderer<'a> {
    /// Checks the settings and prepares an empty film.
    pub fn new(scene: &'a Scene, settings: RenderSettings) -> Result<Self> {
        // Lights that all emit nothing light nothing, as no light at all.
        let power = scene.light_distribution.total();
        if power.is_nan() || power <= 0.0 {
            return Err(Error::ZeroPowerLights {
                scene: scene.source.clone(),
            });
        }
        if !(settings.alpha > 0.0 && settings.alpha < 1.0) {
            return Err(Error::Settings(format!(
                "--alpha must lie strictly between 0 and 1, got {}",
                settings.alpha
            )));
        }
        if settings.integrator.uses_photons() && settings.photons == 0 {
            return Err(Error::Settings("--photons must be at least 1".into()));
        }
        if settings.light_samples == 0 || settings.light_samples > 1024 {
            return Err(Error::Settings(format!(
                "--light-samples must be between 1 and 1024, got {}",
                settings.light_samples
            )));
        }
        if let Some(r) = settings.glossy_gather {
            if !(0.0..=1.0).contains(&r) {
                return Err(Error::Settings(format!(
                    "--glossy-gather must be a roughness from 0 to 1 (or off), got {r}"
                )));
            }
        }
        if settings.photons > 1 << 28 {
            return Err(Error::Settings(format!(
                "--photons {} is more than 2^28 paths per pass; use more passes instead",
                settings.photons
            )));
        }
        let r0 = match settings.radius {
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                return Err(Error::Settings(format!(
                    "--radius must be a positive number of scene units, got {r}"
                )))
            }
            None if settings.integrator == Integrator::Vcm => crate::integrators::vcm::default_radius(scene),
            None => default_radius(scene, settings.photons),
        };
        let cam = &scene.camera;
        let backend = if settings.integrator.uses_photons() {
            settings.backend
        } else {
            BackendChoice::Cpu
        };
        let search = SearchEngine::open(backend, settings.gpu_memory)?;
        Ok(Self {
            scene,
            settings,
            r0,
            film: Film::new(cam.width, cam.height, 1),
            photon_buffers: PhotonBuffers::default(),
            opened_on_vulkan: search.is_vulkan(),
            search,
            passes_by_form: [0; 2],
            pilot: Pilot::new(cam.width, cam.height),
            masks: None,
            probe: None,
            light_path_divisor: None,
        })
    }

    /// The initial radius r0.
    pub fn initial_radius(&self) -> f32 {
        self.r0
    }

    /// The radius of pass `k`.
    pub fn radius(&self, k: u32) -> f32 {
        radius_squared(self.r0, self.settings.alpha, k).sqrt()
    }

    /// The range search in use (backend and device).
    pub fn search_backend(&self) -> String {
        self.search.description()
    }

    /// Photon-mapping passes this renderer rendered, by the search that
    /// ran them: `(cpu, vulkan)`.
    pub fn passes_by_search(&self) -> (u32, u32) {
        (self.passes_by_form[0], self.passes_by_form[1])
    }

    /// Whether the search opened on Vulkan and later fell back to the CPU
    /// (a device lost or hung mid-render).
    pub fn fell_back(&self) -> bool {
        self.opened_on_vulkan && self.passes_by_form[0] > 0
    }

    /// Notices from opening the search backend (fallbacks), once.
    pub fn take_notices(&mut self) -> Vec<String> {
        self.search.take_notices()
    }

    /// The settings.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        self.scene
    }

    /// The accumulated film.
    pub fn film(&self) -> &Film {
        &self.film
    }

    /// Replaces the film, e.g. with one restored from a state or one that
    /// starts at a later pass (sharding); the next pass rendered is
    /// `film.next_pass()`.
    pub fn set_film(&mut self, film: Film) -> Result<()> {
        let cam = &self.scene.camera;
        if (film.width, film.height) != (cam.width, cam.height) {
            return Err(Error::Settings(format!(
                "the film is {}x{} but the camera renders {}x{}",
                film.width, film.height, cam.width, cam.height
            )));
        }
        self.film = film;
        Ok(())
    }

    /// The glossy gathering threshold in effect: none where gathering
    /// caustic photons could find none (a scene without mirrors and smooth
    /// glass makes no caustic photons; its glossy queries would only cost).
    fn glossy_gather(&self) -> Option<f32> {
        let s = &self.settings;
        let caustics = self.scene.materials.iter().any(|m| m.is_specular());
        s.glossy_gather.filter(|_| caustics)
    }

    fn camera_settings(&self, k: u32) -> CameraSettings {
        let s = &self.settings;
        CameraSettings {
            seed: s.seed,
            max_depth: s.max_depth,
            direct: s.direct,
            light_samples: s.light_samples,
            radius: self.radius(k),
            boundary_radius: s.boundary_correction.then(|| self.radius(k)),
            glossy_gather: self.glossy_gather(),
        }
    }

    fn photon_settings(&self) -> PhotonSettings {
        let s = &self.settings;
        PhotonSettings {
            count: s.photons,
            seed: s.seed,
            max_depth: s.max_depth,
            direct: s.direct,
            glossy_gather: self.glossy_gather(),
            caustics_only: s.integrator == Integrator::Hybrid,
        }
    }

    /// Whether the scene makes caustic photons (it has mirrors or smooth
    /// glass).
    fn has_caustics(&self) -> bool {
        self.scene.materials.iter().any(|m| m.is_specular())
    }

    fn hybrid_settings(&self, k: u32) -> HybridSettings {
        let s = &self.settings;
        HybridSettings {
            seed: s.seed,
            max_depth: s.max_depth,
            caustics: self.has_caustics(),
            radius: self.radius(k),
            boundary_radius: s.boundary_correction.then(|| self.radius(k)),
            gather: self.glossy_gather(),
        }
    }

    /// The query locations and photons of pass `k`, exactly as the render
    /// would search them.
    pub fn pass_inputs(&self, k: u32) -> PassDump {
        let cam = camera_pass(self.scene, k, &self.camera_settings(k));
        let photons = photon_pass(self.scene, k, &self.photon_settings());
        PassDump {
            pass: k,
            radius: self.radius(k),
            queries: cam.queries,
            photons,
        }
    }

    /// Renders the next pass into the film. Fails only when the Vulkan
    /// search fails and `SIMPPM_REQUIRE_VULKAN=1` forbids the CPU fallback.
    pub fn render_pass(&mut self) -> Result<PassReport> {
        let k = self.film.next_pass();
        let s = &self.settings;
        let mut report = PassReport {
            pass: k,
            ..PassReport::default()
        };
        match s.integrator {
            Integrator::Path => {
                let t = Instant::now();
                let values = path_pass(self.scene, k, s.seed, s.max_depth);
                report.camera = t.elapsed();
                self.film.add_pass(&values);
            }
            Integrator::Ppm => {
                // Phase 1: query locations from the camera.
                let t = Instant::now();
                let cam = camera_pass(self.scene, k, &self.camera_settings(k));
                report.camera = t.elapsed();
                let mut values = cam.emission;
                self.photons_and_search(k, &cam.queries, &cam.glossy, &mut values, &mut report)?;
                self.film.add_pass(&values);
            }
            Integrator::Hybrid => {
                // Phase 1: path-traced camera paths, their query locations.
                let t = Instant::now();
                let cam = hybrid_pass(self.scene, k, &self.hybrid_settings(k));
                report.camera = t.elapsed();
                let mut values = cam.radiance;
                if self.has_caustics() {
                    self.photons_and_search(k, &cam.queries, &cam.glossy, &mut values, &mut report)?;
                }
                self.film.add_pass(&values);
            }
            Integrator::Vcm => {
                let out = self.vcm_pass(k, &mut report)?;
                let s = &self.settings;
                report.camera = out.camera_time;
                report.photon_tracing = out.light_time;
                report.search = out.merge_time;
                report.radius = self.radius(k);
                report.queries = out.camera_vertices;
                report.photons = out.light_vertices;
                report.photon_paths = s.photons;
                report.search_stats = Some(out.search_stats);
                report.search_form = out.search_form;
                report.notices.extend(self.search.take_notices());
                // A pass that merged nothing ran no search.
                if let Some(form) = out.search_form {
                    self.passes_by_form[usize::from(form == SearchForm::Vulkan)] += 1;
                }
                self.film.add_pass(&out.values);
            }
        }
        Ok(report)
    }

    fn vcm_settings(&self, k: u32) -> VcmSettings {
        let s = &self.settings;
        // The pilot's passes trace every light path, the probe's a share,
        // the passes after the share chosen (at least one light path).
        let divisor = if k <= s.pilot_passes {
            1
        } else if k <= s.pilot_passes + PROBE_PASSES && self.probe.is_some() {
            LIGHT_PATH_PROBE
        } else {
            self.light_path_divisor.unwrap_or(1)
        };
        VcmSettings {
            seed: s.seed,
            max_depth: s.max_depth,
            radius: self.radius(k),
            light_paths: s.photons.div_ceil(divisor as usize).max(1),
            only: None,
        }
    }

    /// Vertex connection and merging's light paths a pass after its pilot
    /// and probe passes are the pilot's over this (`None`: not chosen yet).
    pub fn light_path_divisor(&self) -> Option<u32> {
        self.light_path_divisor
    }

    /// Vertex connection and merging's pass `k`: a pilot pass (its
    /// statistics summed) within the pilot passes; after them, where the
    /// masks chosen need light paths, [`PROBE_PASSES`] probe passes with
    /// `1 / LIGHT_PATH_PROBE` of the light paths; then passes with each
    /// pixel's chosen mask and the share of the light paths chosen. A
    /// render that starts or resumes past pass 1 first renders the pilot
    /// and probe passes it lacks, for their statistics alone, so its
    /// choices are those of an uninterrupted render.
    fn vcm_pass(&mut self, k: u32, report: &mut PassReport) -> Result<VcmPass> {
        let pilots = self.settings.pilot_passes;
        if k <= pilots {
            self.rebuild_pilot(k - 1, report)?;
            let out = self.vcm_pass_with(k, None)?;
            if self.pilot.passes() == k - 1 {
                self.pilot
                    .add(out.pilot.as_deref().unwrap_or_default(), out.light_cost);
            }
            return Ok(out);
        }
        self.decide(report)?;
        if self.light_path_divisor.is_none() && k <= pilots + PROBE_PASSES {
            self.rebuild_probe(k - 1, report)?;
            let out = self.vcm_pass_with(k, None)?;
            let probe = self.probe.as_mut().expect("probing");
            if probe.0.passes() + pilots == k - 1 {
                probe
                    .0
                    .add(out.pilot.as_deref().unwrap_or_default(), out.light_cost);
            }
            self.choose_light_paths(report);
            return Ok(out);
        }
        if self.light_path_divisor.is_none() {
            self.rebuild_probe(pilots + PROBE_PASSES, report)?;
            self.choose_light_paths(report);
        }
        let masks = self.masks.take();
        let out = self.vcm_pass_with(k, masks.as_deref());
        self.masks = masks;
        out
    }

    /// Chooses the masks from the pilot passes, once (rendering those it
    /// lacks); where they need no light paths, nor does any pass after.
    fn decide(&mut self, report: &mut PassReport) -> Result<()> {
        if self.masks.is_some() {
            return Ok(());
        }
        let pilots = self.settings.pilot_passes;
        self.rebuild_pilot(pilots, report)?;
        if pilots == 0 {
            self.masks = Some(vec![Mask::ALL; self.scene.camera.pixels()]);
            self.light_path_divisor = Some(1);
            return Ok(());
        }
        let d = self.pilot.decide();
        report.notices.push(format!(
            "vcm: techniques per pixel after {pilots} pilot passes: {}",
            d.summary()
        ));
        let merged_only = self.pilot.merged_only_share();
        if d.masks.iter().any(|m| m.needs_light_paths()) && merged_only <= PROBE_MERGED_ONLY_MAX {
            let cam = &self.scene.camera;
            self.masks = Some(d.masks.clone());
            self.probe = Some((Pilot::new(cam.width, cam.height), d));
        } else {
            self.masks = Some(d.masks);
            self.light_path_divisor = Some(1);
            self.pilot = Pilot::new(0, 0);
        }
        Ok(())
    }

    /// Once the probe passes are in: the masks and the share of the light
    /// paths of the passes after, the pilot's or the probe's.
    fn choose_light_paths(&mut self, report: &mut PassReport) {
        let Some((probe, _)) = &self.probe else {
            return;
        };
        if probe.passes() < PROBE_PASSES || self.light_path_divisor.is_some() {
            return;
        }
        let (probe, pilot) = self.probe.take().expect("probing");
        let d = probe.decide_with(Some(self.pilot.measured_gains()));
        let ratio = d.error_time / pilot.error_time;
        let take = ratio < LIGHT_PATH_MARGIN;
        report.notices.push(format!(
            "vcm: {PROBE_PASSES} probe passes with 1/{LIGHT_PATH_PROBE} of the light paths choose {} \
             (predicted error x time {ratio:.2}x of the pilot's choice): {}",
            d.summary(),
            if take { "taken" } else { "all the light paths kept" }
        ));
        if take {
            self.masks = Some(d.masks);
        }
        self.light_path_divisor = Some(if take { LIGHT_PATH_PROBE } else { 1 });
        // The pilot's sums are not needed again (a resumed render rebuilds
        // them): their memory goes back.
        self.pilot = Pilot::new(0, 0);
    }

    /// Pass `k` of vertex connection and merging on the render's search,
    /// with `masks` (`None`: a pilot pass).
    fn vcm_pass_with(&mut self, k: u32, masks: Option<&[Mask]>) -> Result<VcmPass> {
        let settings = self.vcm_settings(k);
        vcm_pass_on(self.scene, k, &settings, masks, &mut self.search)
    }

    /// Renders the pilot passes `1..=upto` this renderer lacks, for their
    /// statistics alone (a render that starts or resumes past pass 1).
    fn rebuild_pilot(&mut self, upto: u32, report: &mut PassReport) -> Result<()> {
        let from = self.pilot.passes() + 1;
        if from > upto {
            return Ok(());
        }
        let t = Instant::now();
        while self.pilot.passes() < upto {
            let j = self.pilot.passes() + 1;
            let out = self.vcm_pass_with(j, None)?;
            self.pilot
                .add(out.pilot.as_deref().unwrap_or_default(), out.light_cost);
        }
        report.notices.push(format!(
            "vcm: rendered pilot passes {from}..{upto} again for their statistics ({:.1} s; \
             the film starts at pass {})",
            t.elapsed().as_secs_f64(),
            self.film.first_pass()
        ));
        Ok(())
    }

    /// Renders the probe passes up to pass `upto` this renderer lacks, for
    /// their statistics alone.
    fn rebuild_probe(&mut self, upto: u32, report: &mut PassReport) -> Result<()> {
        let pilots = self.settings.pilot_passes;
        let Some(done) = self.probe.as_ref().map(|p| p.0.passes()) else {
            return Ok(());
        };
        let from = pilots + done + 1;
        if from > upto {
            return Ok(());
        }
        let t = Instant::now();
        for j in from..=upto {
            let out = self.vcm_pass_with(j, None)?;
            if let Some((probe, _)) = self.probe.as_mut() {
                probe.add(out.pilot.as_deref().unwrap_or_default(), out.light_cost);
            }
        }
        report.notices.push(format!(
            "vcm: rendered probe passes {from}..{upto} again for their statistics ({:.1} s)",
            t.elapsed().as_secs_f64()
        ));
        Ok(())
    }

    /// Phases 2 to 4 of pass `k`: photons from the lights, the simultaneous
    /// range search at the query locations, the radiance found added to
    /// the pixels' `values`; photons and queries are dropped here.
    fn photons_and_search(
        &mut self,
        k: u32,
        queries: &[simppm_search::Query],
        glossy_queries: &[GlossyQuery],
        values: &mut [[f32; 3]],
        report: &mut PassReport,
    ) -> Result<()> {
        // Phase 2: photons from the lights.
        let t = Instant::now();
        let settings = self.photon_settings();
        photon_pass_into(self.scene, k, &settings, &mut self.photon_buffers);
        let photons = &self.photon_buffers.photons;
        report.photon_tracing = t.elapsed();
        // Phase 3: the simultaneous range search.
        let t = Instant::now();
        let radius = self.radius(k);
        let (radiance, mut stats, form) = self.search.radiance(queries, photons, radius)?;
        // Glossy query locations: the search whose leaves evaluate each
        // one's BSDF, on the same backend (unless it failed).
        let glossy_photons = &self.photon_buffers.glossy;
        let (glossy, gstats, glossy_form) =
            self.search
                .glossy_radiance(glossy_queries, glossy_photons, radius)?;
        stats.add(&gstats);
        // A pass counts as Vulkan's only if both searches ran there.
        let form = if glossy_form == SearchForm::Vulkan {
            form
        } else {
            SearchForm::Cpu
        };
        report.notices = self.search.take_notices();
        report.search_form = Some(form);
        self.passes_by_form[usize::from(form == SearchForm::Vulkan)] += 1;
        report.search = t.elapsed();
        // Phase 4: accumulate.
        let diffuse = queries.iter().zip(&radiance);
        for (q, l) in diffuse.chain(glossy_queries.iter().map(|g| &g.query).zip(&glossy)) {
            let v = &mut values[q.pixel as usize];
            for c in 0..3 {
                v[c] += l[c];
            }
        }
        report.radius = radius;
        report.queries = queries.len() + glossy_queries.len();
        report.photons = photons.len() + glossy_photons.len();
        report.glossy_queries = glossy_queries.len();
        report.glossy_photons = glossy_photons.len();
        report.photon_paths = self.settings.photons;
        report.search_stats = Some(stats);
        Ok(())
    }
}
