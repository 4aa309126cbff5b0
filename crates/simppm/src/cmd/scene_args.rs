//! The scene and estimator options that `render` and `dump-pass` share, the
//! scene's loading and the render settings they give.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use simppm::integrators::ppm::DirectLight;
use simppm::{Integrator, RenderSettings, Scene};
use std::path::{Path, PathBuf};

use simppm::options::MAX_DEPTH;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Switch {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum DirectArg {
    /// Next-event estimation (shadow rays); photons carry only bounced light.
    Nee,
    /// Photons straight from the lights carry the direct light too.
    Photons,
}

#[derive(Args, Debug)]
pub(crate) struct SceneArgs {
    /// Scene: a .toml description, a .gltf/.glb (its own camera and lights) or a bare .obj (framed by a default camera).
    pub(crate) scene: Option<PathBuf>,
    /// Photon paths per pass [default: 200000; with --integrator hybrid, one per pixel].
    #[arg(long)]
    pub(crate) photons: Option<usize>,
    /// Initial search radius r0 in scene units (default: from scene size and pixel footprint); at most
    /// the scene's size (the diagonal of its bounding box).
    #[arg(long, value_parser = parse_f32)]
    pub(crate) radius: Option<f32>,
    /// Radius schedule exponent: r_k^2 = r0^2 * k^(alpha-1).
    #[arg(long, default_value_t = simppm::integrators::ppm::DEFAULT_ALPHA)]
    pub(crate) alpha: f32,
    /// Seed of all random choices.
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u32,
    /// Longest light path in bounces (scattering events between light and eye), in every integrator
    /// (at most 1024).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_DEPTH)))]
    pub(crate) max_depth: u32,
    /// Direct light in the photon mapper: next-event estimation at the query locations, or photons.
    #[arg(long, value_enum, default_value_t = DirectArg::Nee)]
    pub(crate) direct: DirectArg,
    /// Light samples (shadow rays) per query location and pass with --direct nee.
    #[arg(long, default_value_t = simppm::render::DEFAULT_LIGHT_SAMPLES)]
    pub(crate) light_samples: u32,
    /// Divide each query's photons by the part of its disk on its own surface (creases and edges found by short rays).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub(crate) boundary_correction: Switch,
    /// Passes of --integrator vcm that weigh every sample under each choice of techniques (path
    /// tracing alone, with connections, with merging, with both) before each pixel keeps the one that
    /// pays best; 0: every technique at every pixel.
    #[arg(long, default_value_t = simppm::render::DEFAULT_PILOT_PASSES)]
    pub(crate) pilot_passes: u32,
    /// Gather caustic photons (light through mirrors and smooth glass) on rough metal and rough glass of
    /// at least this roughness (0 to 1, as in MTL Pr and [[material]] tables), each weighted by the BSDF;
    /// camera paths continue through every glossy surface. `off`: gather on none.
    #[arg(long, value_parser = parse_glossy_gather, default_value = DEFAULT_GLOSSY_GATHER_TEXT)]
    pub(crate) glossy_gather: GlossyGather,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) threads: Option<usize>,
}

/// Starts `threads` worker threads (all cores when `None`).
pub(crate) fn start_threads(threads: Option<usize>) -> Result<()> {
    if let Some(threads) = threads {
        if threads == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .context("cannot start the worker threads")?;
    }
    Ok(())
}

/// Starts the worker threads and loads the scene (the built-in Cornell box
/// when none is named), printing its warnings.
pub(crate) fn load_scene(args: &SceneArgs) -> Result<Scene> {
    start_threads(args.threads)?;
    let scene = match &args.scene {
        Some(path) => Scene::load(path)?,
        None => Scene::default_scene()?,
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

/// The render settings of `args` for `scene`, with the checks that need the
/// scene (a radius larger than the scene puts every photon in range of every
/// query: the search would test every pair).
pub(crate) fn settings(args: &SceneArgs, integrator: Integrator, scene: &Scene) -> Result<RenderSettings> {
    if let Some(r) = args.radius {
        simppm::options::check_radius(r, scene, &scene_name(args).display().to_string())?;
    }
    Ok(RenderSettings {
        integrator,
        photons: args
            .photons
            .unwrap_or_else(|| simppm::render::default_photons(integrator, scene)),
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
        pilot_passes: args.pilot_passes,
        ..RenderSettings::default()
    })
}

fn scene_name(args: &SceneArgs) -> &Path {
    args.scene
        .as_deref()
        .unwrap_or_else(|| Path::new("the built-in scene"))
}

/// `--glossy-gather`: a roughness, or `None` for `off`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GlossyGather(Option<f32>);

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

/// A 32-bit float option: a number beyond f32's range is an error saying so
/// (instead of becoming infinity).
pub(crate) fn parse_f32(text: &str) -> std::result::Result<f32, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if v.is_finite() && v.abs() > f64::from(f32::MAX) {
        return Err(format!("{text} is beyond a 32-bit float's range (3.4e38)"));
    }
    Ok(v as f32)
}
