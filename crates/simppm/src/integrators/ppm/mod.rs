//! One pass of progressive photon mapping: query locations from the camera
//! ([`camera_pass`], in `ppm/camera.rs`), photons from the lights
//! ([`photon_pass`], `ppm/photons.rs`), the disk fraction that corrects a
//! query's flux near its surface's edges ([`boundary_fraction`],
//! `ppm/boundary.rs`), the search of the glossy query locations on the CPU
//! ([`glossy_radiance`]), and the radius schedule. Both passes walk their
//! paths vertex by vertex with [`crate::integrators::vertex::PathVertex`].

mod boundary;
mod camera;
mod photons;

pub use boundary::{boundary_fraction, caustic_list, stores_glossy_photons, CausticList};
pub(crate) use boundary::{boundary_fraction_for, Stored};
pub use camera::{camera_pass, CameraPass, CameraSettings, GlossyQuery};
pub use photons::{photon_pass, photon_pass_into, PhotonBuffers, PhotonSettings};

use crate::scene::Scene;
use simppm_search::{Photon, Query};
use std::f32::consts::PI;

/// Expected photons within r0 of a query per pass that the default radius
/// aims at, counting every photon path's first diffuse hit (24: half the
/// radius that 96 gave, which measured better at equal time with the
/// boundary bias that the larger radius brings; docs/ESTIMATOR.md).
const DEFAULT_PHOTONS_IN_RADIUS: f32 = 24.0;
/// The default radius schedule exponent α (Knaus and Zwicker's 2/3:
/// measured better than the seed's 1/2 at equal time; docs/ESTIMATOR.md).
pub const DEFAULT_ALPHA: f32 = 2.0 / 3.0;

/// The default least roughness (√α) of the glossy surfaces that caustic
/// photons are gathered on ([`CameraSettings::glossy_gather`]). Measured at
/// equal time (docs/ARCHITECTURE.md, "Design decisions").
pub const DEFAULT_GLOSSY_GATHER: f32 = 0.3;

/// The squared radius of pass `k` (1-based): `r0² · k^(α−1)`.
pub fn radius_squared(r0: f32, alpha: f32, k: u32) -> f32 {
    r0 * r0 * (k.max(1) as f32).powf(alpha - 1.0)
}

/// The default initial radius for `photons` photon paths per pass.
///
/// The radius at which a query on a uniformly lit diffuse surface would hold
/// `DEFAULT_PHOTONS_IN_RADIUS` photons per pass (`√(24·A / (π·N))` with `A`
/// the diffuse area), clamped to between 1 and 8 pixel footprints at the
/// distance from the eye to `look_at`: small enough not to blur what the
/// image resolves, large enough not to be all noise.
pub fn default_radius(scene: &Scene, photons: usize) -> f32 {
    let cam = &scene.camera;
    let footprint = cam.pixel_footprint((cam.look_at - cam.eye).length());
    let density = (DEFAULT_PHOTONS_IN_RADIUS * scene.diffuse_area() / (PI * photons.max(1) as f32)).sqrt();
    density.clamp(footprint, 8.0 * footprint)
}

/// How the photon mapper counts light that reaches a query location
/// straight from a light (or through specular surfaces from the camera's
/// side only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DirectLight {
    /// Next-event estimation at the query location (one shadow ray to a
    /// light sample per query per pass); photons then carry only light that
    /// has bounced at least once (diffuse interreflection and every caustic
    /// path, light → specular → diffuse).
    #[default]
    Nee,
    /// Photons straight from the lights are stored too and carry the
    /// direct light (the seed's estimator).
    Photons,
}

/// Radiance at the glossy query locations of a pass on the CPU:
/// `filter · Σ f(ωo, ωp) φp / (π r²)` over the glossy photons strictly
/// closer than `radius` that landed on a surface whose normal agrees with
/// the query's within the acceptance rule's 60° and within its depth limit
/// ([`simppm_search::lobe::Lobe::weight`]). The BSDF is evaluated in the
/// search's leaves, once per pair in range; the Vulkan search
/// (`simppm_scheduler::search_weighted`) sums the same terms in the same
/// order.
pub fn glossy_radiance(
    queries: &[GlossyQuery],
    photons: &[Photon],
    radius: f32,
) -> (Vec<[f32; 3]>, simppm_search::SearchStats) {
    // The records name their glossy query (a pixel may have several).
    let records: Vec<Query> = (0..)
        .zip(queries)
        .map(|(k, g)| Query { pixel: k, ..g.query })
        .collect();
    let weight = |q: &Query, p: &Photon| queries[q.pixel as usize].lobe.weight(q, p);
    let params = simppm_search::SearchParams::new(radius);
    simppm_search::weighted_radiance(&records, photons, &params, &weight)
}
