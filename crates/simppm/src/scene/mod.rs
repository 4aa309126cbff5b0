//! Scenes: what a scene file describes, how it is loaded, and the loaded
//! scene the integrators trace.
//!
//! - [`world`]: the loaded [`Scene`] and its ray queries;
//! - [`load`]: `Scene::load` (TOML, OBJ, glTF) and the built-in scenes;
//! - `description`: the TOML tables and a mesh as its loader left it;
//! - `obj`, `wavefront`: OBJ/MTL files; `gltf`: glTF 2.0 files;
//! - [`materials`]: MTL keys and `[[material]]` tables into materials;
//! - [`environment_map`], [`texture`], [`camera`]: the rest of a scene;
//! - [`assemble`]: a loaded mesh and description checked into a [`Scene`];
//! - [`limits`], [`digest`]: the bounds a scene keeps, the hash of its bytes.

pub mod assemble;
pub mod camera;
pub(crate) mod description;
pub mod digest;
pub mod environment_map;
pub(crate) mod gltf;
pub mod limits;
pub mod load;
pub mod materials;
pub(crate) mod obj;
pub mod texture;
pub(crate) mod wavefront;
pub mod world;

pub use crate::geometry::hit::{SurfaceHit, Triangle};
pub use limits::{MAX_POWER, MAX_RADIANCE, MAX_RESOLUTION};
pub use load::BUILTIN_SCENES;
pub use world::Scene;
