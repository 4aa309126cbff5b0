//! Integrators: the progressive photon mapper's camera and photon passes
//! ([`ppm`]), the reference path tracer ([`path`]), and what they share:
//! next-event estimation with multiple importance sampling ([`direct`]) and
//! the scattering at one path vertex ([`vertex`]).

pub mod direct;
pub mod path;
pub mod ppm;
pub mod vertex;
