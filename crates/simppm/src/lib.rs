//! simppm: a progressive photon mapping renderer for OBJ/MTL and glTF 2.0
//! scenes lit by emissive triangles, point, spot and directional lights and
//! an environment, with Lambertian, plastic, mirror, rough metal and
//! (rough) glass surfaces ([`material`], [`microfacet`]) and image textures
//! ([`texture`]), built around the simultaneous hierarchical range search
//! of [`simppm_search`] (breadth-first by [`simppm_scheduler`]).
//!
//! One pass ([`render::Renderer::render_pass`]): query locations from the
//! camera ([`ppm::camera_pass`]), photons from the lights
//! ([`ppm::photon_pass`]), the range search, accumulation into the
//! [`film::Film`]. A reference path tracer ([`path`]) shares the scene code.

#[cfg(feature = "bench")]
pub mod bench_quality;
#[cfg(feature = "bench")]
pub mod bench_search;
pub mod bvh;
pub mod camera;
pub mod compare;
pub mod display;
pub mod environment;
pub mod error;
pub mod film;
mod gltf_scene;
pub mod light;
pub mod material;
pub mod microfacet;
pub mod output;
pub mod path;
pub mod ppm;
pub mod render;
pub mod sampling;
pub mod scatter;
pub mod scene;
pub mod search;
pub mod state;
pub mod texture;
mod wavefront;

pub use error::{Error, Result};
pub use render::{Integrator, PassReport, RenderSettings, Renderer};
pub use scene::Scene;
pub use search::{BackendChoice, SearchEngine, SearchForm};
