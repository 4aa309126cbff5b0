//! Materials: what a surface is ([`material`]: diffuse, mirror, glass,
//! glossy), the Fresnel equations and mirror reflection ([`fresnel`]), and the
//! microfacet BSDFs of rough metal, rough glass and plastic
//! ([`microfacet`]).

pub mod fresnel;
pub mod material;
pub mod microfacet;

pub use material::{Material, Surface};
pub use microfacet::Glossy;
