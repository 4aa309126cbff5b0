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

/// The longest light path `max_depth` accepts, as `--max-depth`.
const MAX_DEPTH: u32 = 1024;

/// The largest radius in absolute terms, as `--radius`.
const MAX_RADIUS: f32 = 1e15;

/// The smallest `gpu_memory`, as `--gpu-memory`.
const MIN_GPU_MEMORY: u64 = 64 << 10;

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
    pub(crate) photons: usize,
    pub(crate) radius: Option<f64>,
    pub(crate) alpha: f64,
    pub(crate) seed: u32,
    pub(crate) max_depth: u32,
    pub(crate) direct: String,
    pub(crate) light_samples: u32,
    pub(crate) boundary_correction: bool,
    pub(crate) glossy_gather: Option<GlossyArg>,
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

/// `--radius r` within [`MAX_RADIUS`] and the scene's size (the command
/// line's check and messages).
fn check_radius(py: Python<'_>, r: f32, scene: &simppm::Scene) -> PyResult<()> {
    let size = f64::from((scene.bounds_max - scene.bounds_min).length());
    let fail = |m: String| Err(settings_error(py, m));
    if !(r.is_finite() && r > 0.0) {
        return fail(format!(
            "--radius must be a positive number of scene units, got {r}"
        ));
    }
    if r > MAX_RADIUS {
        return fail(format!(
            "--radius {r:e} is too large: at most {MAX_RADIUS:e} scene units (beyond, its square and the \
             density estimate's 1/(pi r^2) leave the range of 32-bit floats and the photons' light vanishes)"
        ));
    }
    if f64::from(r) > size {
        return fail(format!(
            "--radius {r} is larger than the scene {} (its bounding box's diagonal is {size:.6}): every \
             photon would be in range of every query; give at most {size:.6}",
            // As the command line names it: the file, or the built-in scene.
            if scene.files.is_empty() {
                "the built-in scene"
            } else {
                &scene.source
            }
        ));
    }
    Ok(())
}

/// A byte count as `--gpu-memory` takes it.
fn parse_size(py: Python<'_>, size: &SizeArg) -> PyResult<u64> {
    let fail = |m: String| Err(settings_error(py, format!("gpu_memory: {m}")));
    let bytes = match size {
        SizeArg::Bytes(b) => *b as f64,
        SizeArg::Text(text) => {
            let t = text.trim();
            let t = t.strip_suffix("iB").or_else(|| t.strip_suffix('B')).unwrap_or(t);
            let (number, shift) = match t.chars().last().map(|c| c.to_ascii_uppercase()) {
                Some('K') => (&t[..t.len() - 1], 10),
                Some('M') => (&t[..t.len() - 1], 20),
                Some('G') => (&t[..t.len() - 1], 30),
                Some('T') => (&t[..t.len() - 1], 40),
                _ => (t, 0),
            };
            let Ok(value) = number.trim().parse::<f64>() else {
                return fail(format!("{text:?} is not a size (e.g. 512M, 4G, 1500000)"));
            };
            value * (1u64 << shift) as f64
        }
    };
    if bytes.is_nan() || bytes < 1.0 {
        return fail(format!("{size:?} is not a positive size"));
    }
    if bytes >= 1.8e19 {
        return fail(format!("{size:?} is too large (at most 16E bytes)"));
    }
    if bytes < MIN_GPU_MEMORY as f64 {
        return fail(format!(
            "{size:?} is too small: give the Vulkan search at least 64K (below, every search would be one \
             brute-force leaf)"
        ));
    }
    Ok(bytes as u64)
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
        s.photons = self.photons;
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
        Ok(s)
    }
}
