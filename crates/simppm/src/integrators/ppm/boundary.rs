//! The disk fraction of a query location that its own surface covers
//! ([`boundary_fraction`]): the correction of a query's photon flux near
//! creases and edges, and which surfaces store the photons a query gathers.

use crate::materials::material::{Material, Surface};
use crate::materials::microfacet::Glossy;
use crate::scene::{Scene, SurfaceHit};
use glam::Vec3;

/// Directions per query location that [`boundary_fraction`] probes.
const BOUNDARY_RAYS: usize = 4;
/// The smallest disk fraction credited (a query in a three-way corner sees
/// a quarter of its disk; below an eighth the estimate is all noise).
const BOUNDARY_MIN_FRACTION: f32 = 0.125;
/// Bisection steps that place a convex edge along a direction (its reach
/// then known within `r / 2^(steps + 1)`).
const BOUNDARY_EDGE_STEPS: u32 = 3;

/// Whether photons landing at `hit` would count for a query of unit normal
/// `n`: a front-facing diffuse surface that stores photons, its normal
/// within the acceptance rule's 60° of `n` (the same surface continuing,
/// a shallow bend or a mesh's next facet, not a wall or a step).
fn lands_photons(scene: &Scene, hit: &SurfaceHit, n: Vec3, stored: Stored) -> bool {
    let m = &scene.materials[hit.material as usize];
    let c = hit.shading_normal.dot(n);
    let stores = match stored {
        Stored::Diffuse => hit.front && m.stores_photons(),
        Stored::Glossy(min_alpha) => stores_glossy_photons(m, min_alpha),
        Stored::Caustic(list) => caustic_list(m, hit.front, list.gather) == Some(list.glossy),
    };
    stores && c > 0.0 && c * c > simppm_search::NORMAL_COS2_MIN
}

/// Which photons a query gathers.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Stored {
    /// Those on diffuse surfaces and plastic bases (front sides).
    Diffuse,
    /// Those on glossy surfaces of at least this roughness (either side).
    Glossy(Option<f32>),
    /// The hybrid's caustic photons of one list ([`caustic_list`]).
    Caustic(CausticList),
}

/// One of the hybrid's two lists of caustic photons.
#[derive(Clone, Copy, Debug)]
pub struct CausticList {
    /// The glossy list (weighed by the BSDF), or the diffuse one.
    pub glossy: bool,
    /// The least roughness of the rough metal and glass that gather.
    pub gather: Option<f32>,
}

/// Which of the hybrid's lists a caustic photon landing on `m` (on its
/// front side or not) goes to: `Some(false)` the diffuse list (a diffuse
/// surface's front), `Some(true)` the glossy one (a plastic's front; rough
/// metal and glass of roughness at least `gather`, either side), `None`
/// neither (the path tracer carries the light there).
pub fn caustic_list(m: &Material, front: bool, gather: Option<f32>) -> Option<bool> {
    match m.surface {
        Surface::Diffuse => (front && m.kd.max_element() > 0.0).then_some(false),
        Surface::Glossy(Glossy::Plastic { .. }) => front.then_some(true),
        Surface::Glossy(g) => gather.is_some_and(|r| g.alpha() >= r * r).then_some(true),
        Surface::Mirror | Surface::Dielectric => None,
    }
}

/// Whether photons are stored on `m` for glossy queries: a rough metal or
/// rough glass of roughness (√α) at least `min_roughness`.
pub fn stores_glossy_photons(m: &Material, min_roughness: Option<f32>) -> bool {
    match m.surface {
        Surface::Glossy(Glossy::Plastic { .. }) => false,
        Surface::Glossy(g) => min_roughness.is_some_and(|r| g.alpha() >= r * r),
        _ => false,
    }
}

/// The fraction of the disk of radius `r` about the query at `hit` that its
/// own surface covers, the part where its photons can land, estimated
/// along `BOUNDARY_RAYS` directions of the tangent plane at stratified
/// angles (rotated by `u`): `(1/K) Σ (ρ_k/r)²`, the polar area of the
/// region reachable before the surface stops, over `π r²`.
///
/// Along each direction the surface stops at the nearest of
/// - a **concave crease**: the tangent ray meets a surface whose photons
///   would not count here (a wall meeting the floor, the corner of a room,
///   a box on a table); a surface that would count (a shallow bend up, the
///   next facet of a concave mesh) is taken to go on to the rim;
/// - a **convex edge**: the surface is gone beneath the tangent plane (a
///   ray down the normal from the tangent point finds, within `r`, no
///   surface whose photons would count: a table's edge, a box's top face
///   meeting its side), placed by bisection.
///
/// A query within `r` of either finds photons only on that part of its
/// disk; dividing the flux by the whole disk made it dark there (the
/// boundary bias). 1 in the open.
pub fn boundary_fraction(scene: &Scene, hit: &SurfaceHit, r: f32, u: f32) -> f32 {
    boundary_fraction_for(scene, hit, r, u, Stored::Diffuse)
}

/// [`boundary_fraction`] for a query that gathers the `stored` photons.
pub(crate) fn boundary_fraction_for(scene: &Scene, hit: &SurfaceHit, r: f32, u: f32, stored: Stored) -> f32 {
    let ng = hit.geometric_normal;
    let ns = hit.shading_normal;
    let (t, b) = crate::sampling::basis(ng);
    // Just above the surface, clear of the rays' self-intersection
    // epsilon, so that the tangent rays do not graze it.
    let lift = (1e-3 * r).max(4.0 * scene.ray_epsilon(hit.position));
    let origin = hit.position + ng * lift;
    // The probes down start a lift higher still: a surface rising less
    // than the tangent rays' lift is then at least a lift below them.
    let covered = |s: f32, dir: Vec3| {
        scene
            .intersect_within(origin + ng * lift + dir * s, -ng, r + 2.0 * lift)
            .is_some_and(|h| lands_photons(scene, &h, ns, stored))
    };
    let mut sum = 0.0f32;
    for k in 0..BOUNDARY_RAYS {
        let phi = std::f32::consts::TAU * (k as f32 + u) / BOUNDARY_RAYS as f32;
        let dir = t * phi.cos() + b * phi.sin();
        // Where the tangent ray meets a surface (or the disk's rim), and
        // whether that is this surface bending up (it goes on beyond).
        let (end, goes_on) = match scene.intersect_within(origin, dir, r) {
            Some(h) => (h.t.min(r), lands_photons(scene, &h, ns, stored)),
            None => (r, false),
        };
        // The surface reaches (just short of) that point, or it ends on
        // the way: bisect for the edge.
        let probe = 0.99 * end;
        let reach = if covered(probe, dir) {
            if goes_on {
                r
            } else {
                end
            }
        } else {
            let (mut lo, mut hi) = (0.0f32, probe);
            for _ in 0..BOUNDARY_EDGE_STEPS {
                let mid = 0.5 * (lo + hi);
                if covered(mid, dir) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        sum += (reach / r) * (reach / r);
    }
    (sum / BOUNDARY_RAYS as f32).max(BOUNDARY_MIN_FRACTION)
}
