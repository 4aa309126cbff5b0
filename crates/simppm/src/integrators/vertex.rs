//! One path vertex, shared by the photon mapper's camera paths and photons
//! and by the path tracer: the BSDF at a hit (its textures looked up),
//! BSDF samples that refuse to cross the geometric surface on the wrong side
//! (no light leaks where the shading normal tilts), the cosine-weighted
//! diffuse bounce, and the shading-normal corrections of photon transport.

use crate::geometry::{Frame, SurfaceHit};
use crate::materials::microfacet::{ConductorFresnel, Glossy};
use crate::sampling::{cosine_hemisphere, PathSampler};
use crate::scene::world::Scene;
use glam::Vec3;

/// A glossy material's BSDF at `hit`: a plastic's base reflectance and a
/// metal's colour looked up there (their textures).
pub fn bsdf_at(scene: &Scene, hit: &SurfaceHit, g: Glossy) -> Glossy {
    match g {
        Glossy::Plastic { ggx, ior, .. } => Glossy::Plastic {
            ggx,
            ior,
            kd: scene.reflectance(hit),
        },
        Glossy::Conductor {
            ggx,
            fresnel: ConductorFresnel::Schlick(f0),
        } => Glossy::Conductor {
            ggx,
            fresnel: ConductorFresnel::Schlick(f0 * scene.specular_tint(hit)),
        },
        other => other,
    }
}

/// Whether world directions `wo` and `wi` lie on the same sides of the
/// geometric surface as the shading frame says (both above or both below
/// for a reflection, opposite for a transmission).
#[inline]
pub(crate) fn consistent(hit: &SurfaceHit, wo: Vec3, wi: Vec3) -> bool {
    let ng = hit.geometric_normal;
    let ns = hit.shading_normal;
    let geometric = wo.dot(ng) * wi.dot(ng);
    let shading = wo.dot(ns) * wi.dot(ns);
    geometric * shading > 0.0
}

/// The normal about which light samples at a glossy vertex are drawn: the
/// shading normal turned to `wo`'s side.
#[inline]
pub fn sampling_normal(hit: &SurfaceHit, wo: Vec3) -> Vec3 {
    if wo.dot(hit.shading_normal) >= 0.0 {
        hit.shading_normal
    } else {
        -hit.shading_normal
    }
}

/// A direction drawn from `bsdf` at `hit` for a path arriving from `wo`.
#[derive(Clone, Copy, Debug)]
pub struct Bounce {
    /// The new direction (world).
    pub direction: Vec3,
    /// `f · |cos| / pdf` (flux); camera paths also multiply by
    /// `radiance_scale`.
    pub weight: Vec3,
    /// See [`crate::materials::microfacet::GlossySample::radiance_scale`].
    pub radiance_scale: f32,
    /// Its density in solid angle.
    pub pdf: f32,
}

/// Draws the next direction at a glossy vertex; `None` where the path ends
/// there (the sample left on the wrong side). A refraction into the object
/// (from the front) is filtered by `tf` (glass's `Tf`: once per passage).
pub fn sample_glossy(
    hit: &SurfaceHit,
    bsdf: &Glossy,
    wo: Vec3,
    tf: Vec3,
    s: &mut PathSampler,
) -> Option<Bounce> {
    let frame = Frame::new(hit.shading_normal);
    let u = [s.next_1d(), s.next_1d(), s.next_1d()];
    let x = bsdf.sample(frame.to_local(wo), u)?;
    let direction = frame.to_world(x.wi).normalize();
    if !consistent(hit, wo, direction) || !x.pdf.is_finite() || x.pdf <= 0.0 {
        return None;
    }
    let entering = wo.dot(hit.geometric_normal) > 0.0 && direction.dot(hit.geometric_normal) < 0.0;
    Some(Bounce {
        direction,
        weight: if entering { x.weight * tf } else { x.weight },
        radiance_scale: x.radiance_scale,
        pdf: x.pdf,
    })
}

/// A cosine-weighted bounce off the diffuse point `hit` about its shading
/// normal (`f·cosθs/pdf = Kd`), or `None` where the sample leaves below the
/// geometric surface: the reflective surface passes no light there, so the
/// path ends (no resampling, which would bias).
pub fn diffuse_bounce(hit: &SurfaceHit, s: &mut PathSampler) -> Option<Vec3> {
    let d = cosine_hemisphere(hit.shading_normal, s.next2());
    (d.dot(hit.geometric_normal) > 0.0).then_some(d)
}

/// The adjoint shading-normal factor of a photon (importance transport)
/// leaving `hit` in `wi` after arriving from `wo` (both pointing away from
/// the surface): `|wo·ns| |wi·ng| / (|wo·ng| |wi·ns|)` (Veach 1997, §5.3),
/// which makes photon transport with shading normals reciprocal to the
/// camera's. 1 on flat-shaded surfaces.
pub fn adjoint_correction(hit: &SurfaceHit, wo: Vec3, wi: Vec3) -> f32 {
    let (ns, ng) = (hit.shading_normal, hit.geometric_normal);
    let den = wo.dot(ng).abs() * wi.dot(ns).abs();
    if den > 0.0 {
        wo.dot(ns).abs() * wi.dot(ng).abs() / den
    } else {
        0.0
    }
}

/// The factor that turns a photon's flux per geometric area into the
/// irradiance that the shading normal sees: `|ωp·ns| / |ωp·ng|`.
pub fn deposit_correction(hit: &SurfaceHit, wp: Vec3) -> f32 {
    let g = wp.dot(hit.geometric_normal).abs();
    if g > 0.0 {
        wp.dot(hit.shading_normal).abs() / g
    } else {
        0.0
    }
}
