//! Integrators: the progressive photon mapper's camera and photon passes
//! ([`ppm`]), the reference path tracer ([`path`]), and what they share:
//! next-event estimation with multiple importance sampling ([`direct`]) and
//! one path vertex with the scattering there ([`vertex`]: a
//! [`vertex::PathRay`] traced to a [`vertex::PathVertex`], whose
//! operations give the next ray), on which camera paths, photon paths and
//! path-traced paths all walk. [`hybrid`] is the path tracer with the
//! photon mapper's caustics; [`vcm`] weighs
//! path tracing, light tracing, connections and photon merging against
//! each other (vertex connection and merging).

pub mod direct;
pub mod hybrid;
pub mod path;
pub mod ppm;
pub mod vcm;
pub mod vertex;
