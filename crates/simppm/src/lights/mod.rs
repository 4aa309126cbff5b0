//! Lights: points, spots and directional lights ([`delta`]) and the
//! environment ([`environment`]). Emissive triangles are materials
//! ([`crate::materials`]); sampling any light from a point is the
//! integrators' next-event estimation ([`crate::integrators::direct`]).

pub mod delta;
pub mod environment;

pub use delta::{DeltaLight, Emission};
pub use environment::Environment;
