//! simppm: a progressive photon mapping renderer for OBJ/MTL and glTF 2.0
//! scenes lit by emissive triangles, point, spot and directional lights and
//! an environment, with Lambertian, plastic, mirror, rough metal and
//! (rough) glass surfaces, built around the simultaneous hierarchical range
//! search of [`simppm_search`] (breadth-first by [`simppm_scheduler`]).
//!
//! The crate's rooms, from the bottom up:
//!
//! | module | what lives there |
//! |---|---|
//! | [`sampling`] | sample sequences, hashes, discrete distributions |
//! | [`geometry`] | triangles, ray hits, the BVH, shading frames |
//! | [`materials`] | surfaces, Fresnel, microfacet BSDFs |
//! | [`lights`] | point, spot, directional lights and the environment |
//! | [`scene`] | scene files (TOML, OBJ/MTL, glTF), textures, the camera, the loaded [`Scene`] |
//! | [`integrators`] | the photon mapper's passes, the path tracer, the hybrid, next-event estimation, path vertices |
//! | [`search`] | the range-search engine (CPU or Vulkan) a pass runs on |
//! | [`film`] | the accumulating image, render states, image comparison, the live viewer |
//! | [`io`] | image files and the rules every output follows |
//! | [`render`] | the [`Renderer`]: one pass as named phases |
//! | [`options`] | checks of options the command line and the Python module share |
//!
//! One pass ([`render::Renderer::render_pass`]): query locations from the
//! camera ([`integrators::ppm::camera_pass`]), photons from the lights
//! ([`integrators::ppm::photon_pass`]), the range search, accumulation into
//! the [`film::Film`]. A reference path tracer ([`integrators::path`])
//! shares the scene code.

pub mod error;
pub mod film;
pub mod geometry;
pub mod integrators;
pub mod io;
pub mod lights;
pub mod materials;
pub mod options;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod search;

pub use error::{Error, Result};
pub use render::{Integrator, PassReport, RenderSettings, Renderer};
pub use scene::Scene;
pub use search::{BackendChoice, SearchEngine, SearchForm};
