//! The renderer's keyword arguments: the names, defaults and checks of
//! `simppm render`'s flags, into the library's [`RenderSettings`].

use crate::errors::settings as settings_error;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use simppm::integrators::ppm::DirectLight;
use simppm::{BackendChoice, Integrator, RenderSettings};

/// The integrators by name, as `--integrator` takes them. A new
/// [`Integrator`] is one more line here (and in simppm.pyi's `Literal`).
pub(crate) const INTEGRATORS: &[(&str, Integrator)] = &[
    ("ppm", Integrator::Ppm),
    ("path", Integrator::Path),
    ("hybrid", Integrator::Hybrid),
    ("vcm", Integrator::Vcm),
];

/// The search backends by name, as `--backend` takes them.
pub(crate) const BACKENDS: &[(&str, BackendChoice)] = &[
    ("auto", BackendChoice::Auto),
    ("cpu", BackendChoice::Cpu),
    ("vulkan", BackendChoice::Vulkan),
];

/// The direct-light strategies by name, as `--direct` takes them.
pub(crate) const DIRECT: &[(&str, DirectLight)] =
    &[("nee", DirectLight::Nee), ("photons", DirectLight::Photons)];

use simppm::options::MAX_DEPTH;

/// The value `name` stands for in `table`; a `ValueError` listing the
/// valid names otherwise.
pub(crate) fn lookup<T: Copy>(what: &str, table: &[(&str, T)], name: &str) -> PyResult<T> {
    table
        .iter()
        .find(|(n, _)| *n == name)
        .map(|&(_, v)| v)
        .ok_or_else(|| {
            let valid: Vec<String> = table.iter().map(|(n, _)| format!("{n:?}")).collect();
            PyValueError::new_err(format!(
                "{what} must be one of {}, got {name:?}",
                valid.join(", ")
            ))
        })
}

/// The name of `value` in `table`.
pub(crate) fn name_of<T: PartialEq>(table: &[(&'static str, T)], value: &T) -> &'static str {
    table.iter().find(|(_, v)| v == value).map_or("?", |(n, _)| n)
}

/// The integrator named `name` (`"ppm"`, `"path"`).
pub(crate) fn integrator(name: &str) -> PyResult<Integrator> {
    lookup("integrator", INTEGRATORS, name)
}

/// `glossy_gather`: a roughness from 0 to 1, or `None`/`"off"` for none.
#[derive(Debug, FromPyObject)]
pub(crate) enum GlossyArg {
    /// A roughness.
    Roughness(f64),
    /// `"off"`.
    Word(String),
}

/// `gpu_memory`: bytes, or a size with a K, M, G or T suffix (`"512M"`).
#[derive(Debug, FromPyObject)]
pub(crate) enum SizeArg {
    /// Bytes.
    Bytes(u64),
    /// A size as `--gpu-memory` takes it.
    Text(String),
}

/// The keyword arguments of `Renderer(...)`, as given.
#[derive(Debug)]
pub(crate) struct Args {
    pub(crate) integrator: String,
    /// `None`: the command line's default for the integrator.
    pub(crate) photons: Option<usize>,
    pub(crate) radius: Option<f64>,
    pub(crate) alpha: f64,
    pub(crate) seed: u32,
    pub(crate) max_depth: u32,
    pub(crate) direct: String,
    pub(crate) light_samples: u32,
    pub(crate) boundary_correction: bool,
    pub(crate) glossy_gather: Option<GlossyArg>,
    pub(crate) pilot_passes: u32,
    pub(crate) backend: String,
    pub(crate) gpu_memory: Option<SizeArg>,
}

/// A 32-bit float setting: beyond f32's range is an error, as on the
/// command line (instead of becoming infinity).
fn f32_of(py: Python<'_>, flag: &str, v: f64) -> PyResult<f32> {
    if v.is_finite() && v.abs() > f64::from(f32::MAX) {
        return Err(settings_error(
            py,
            format!("{flag} {v} is beyond a 32-bit float's range (3.4e38)"),
        ));
    }
    Ok(v as f32)
}

/// `--radius r` within the library's bounds and the scene's size (the
/// command line's check and messages).
fn check_radius(py: Python<'_>, r: f32, scene: &simppm::Scene) -> PyResult<()> {
    // As the command line names it: the file, or the built-in scene.
    let name = if scene.files.is_empty() {
        "the built-in scene"
    } else {
        &scene.source
    };
    simppm::options::check_radius(r, scene, name).map_err(|e| settings_error(py, e.to_string()))
}

/// A byte count as `--gpu-memory` takes it.
fn parse_size(py: Python<'_>, size: &SizeArg) -> PyResult<u64> {
    let checked = match size {
        SizeArg::Bytes(b) => simppm::options::check_memory_size(*b as f64, &b.to_string()),
        SizeArg::Text(text) => simppm::options::parse_memory_size(text),
    };
    checked.map_err(|e| settings_error(py, format!("gpu_memory: {e}")))
}

impl Args {
    /// The library's settings for `scene`, with the checks the command line
    /// makes before the library's own.
    // Assigned over the defaults (not a struct literal): see below.
    #[allow(clippy::field_reassign_with_default)]
    pub(crate) fn settings(&self, py: Python<'_>, scene: &simppm::Scene) -> PyResult<RenderSettings> {
        let integrator = integrator(&self.integrator)?;
        let backend = lookup("backend", BACKENDS, &self.backend)?;
        let direct = lookup("direct", DIRECT, &self.direct)?;
        if self.max_depth > MAX_DEPTH {
            return Err(settings_error(
                py,
                format!("--max-depth must be at most {MAX_DEPTH}, got {}", self.max_depth),
            ));
        }
        let radius = match self.radius {
            Some(r) => {
                let r = f32_of(py, "--radius", r)?;
                check_radius(py, r, scene)?;
                Some(r)
            }
            None => None,
        };
        let glossy_gather = match &self.glossy_gather {
            None => None,
            Some(GlossyArg::Word(w)) if w.trim() == "off" => None,
            Some(GlossyArg::Word(w)) => {
                return Err(PyValueError::new_err(format!(
                    "glossy_gather must be a roughness from 0 to 1, None or \"off\", got {w:?}"
                )))
            }
            Some(GlossyArg::Roughness(r)) => Some(f32_of(py, "--glossy-gather", *r)?),
        };
        // Field by field over the library's defaults: a setting the library
        // adds keeps its default here.
        let mut s = RenderSettings::default();
        s.integrator = integrator;
        s.photons = self
            .photons
            .unwrap_or_else(|| simppm::render::default_photons(integrator, scene));
        s.radius = radius;
        s.alpha = f32_of(py, "--alpha", self.alpha)?;
        s.seed = self.seed;
        s.max_depth = self.max_depth;
        s.direct = direct;
        s.light_samples = self.light_samples;
        s.boundary_correction = self.boundary_correction;
        s.backend = backend;
        s.gpu_memory = self.gpu_memory.as_ref().map(|g| parse_size(py, g)).transpose()?;
        s.glossy_gather = glossy_gather;
        s.pilot_passes = self.pilot_passes;
        Ok(s)
    }
}
