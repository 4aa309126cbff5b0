//! Glossy vertices, shared by the photon mapper's camera paths and photons
//! and by the path tracer: the BSDF in the hit's shading frame, light
//! samples weighted against BSDF samples by multiple importance sampling
//! (Veach 1997, the power heuristic), and BSDF samples that refuse to
//! cross the geometric surface on the wrong side (no light leaks where the
//! shading normal tilts).

use crate::light::{light_pdf, power_heuristic, sample_light};
use crate::microfacet::Glossy;
use crate::sampling::{basis, PathSampler};
use crate::scene::{Scene, SurfaceHit};
use glam::Vec3;

/// The shading frame of a hit: `z` the shading normal (front side).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    /// The frame about unit normal `n`.
    pub fn new(n: Vec3) -> Self {
        let (t, b) = basis(n);
        Self { t, b, n }
    }

    /// Tangent, bitangent and normal (world).
    pub fn axes(&self) -> [Vec3; 3] {
        [self.t, self.b, self.n]
    }

    /// World to local.
    #[inline]
    pub fn to_local(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    /// Local to world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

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
            fresnel: crate::microfacet::ConductorFresnel::Schlick(f0),
        } => Glossy::Conductor {
            ggx,
            fresnel: crate::microfacet::ConductorFresnel::Schlick(f0 * scene.specular_tint(hit)),
        },
        other => other,
    }
}

/// Whether world directions `wo` and `wi` lie on the same sides of the
/// geometric surface as the shading frame says (both above or both below
/// for a reflection, opposite for a transmission).
#[inline]
fn consistent(hit: &SurfaceHit, wo: Vec3, wi: Vec3) -> bool {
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

/// Light reflected towards `wo` (world, away from the surface) at `hit` by
/// `bsdf` from one light sample, weighted against sampling the BSDF (whose
/// density for that direction is `bsdf.pdf` times `lobe_probability`).
pub fn direct_glossy(
    scene: &Scene,
    hit: &SurfaceHit,
    bsdf: &Glossy,
    lobe_probability: f32,
    wo: Vec3,
    s: &mut PathSampler,
) -> Vec3 {
    let frame = Frame::new(hit.shading_normal);
    let n = sampling_normal(hit, wo);
    let Some(l) = sample_light(scene, hit.position, n, |w| consistent(hit, wo, w), s) else {
        return Vec3::ZERO;
    };
    let (lo, li) = (frame.to_local(wo), frame.to_local(l.w));
    let f = bsdf.eval(lo, li);
    if f.max_element() <= 0.0 {
        return Vec3::ZERO;
    }
    let w = power_heuristic(l.pdf, lobe_probability * bsdf.pdf(lo, li));
    f * l.li * (li.z.abs() * w)
}

/// A direction drawn from `bsdf` at `hit` for a path arriving from `wo`.
#[derive(Clone, Copy, Debug)]
pub struct Bounce {
    /// The new direction (world).
    pub direction: Vec3,
    /// `f · |cos| / pdf` (flux); camera paths also multiply by
    /// `radiance_scale`.
    pub weight: Vec3,
    /// See [`crate::microfacet::GlossySample::radiance_scale`].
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

/// How emission found by a path's next hit counts.
#[derive(Clone, Copy, Debug)]
pub enum EmissionWeight {
    /// In full (from the camera, or after a mirror or glass).
    Full,
    /// Not at all (after a diffuse bounce: the light sample there counted it).
    Skip,
    /// Weighted against the light sample taken at the glossy vertex at
    /// `position` (sampling normal `normal`) that drew the direction with
    /// density `pdf`.
    Mis {
        /// Where the bounce was.
        position: Vec3,
        /// Its light samples' normal.
        normal: Vec3,
        /// The bounce's density.
        pdf: f32,
    },
}

impl EmissionWeight {
    /// The weight of emission seen along `dir` at `hit` (`None`: the ray
    /// left the scene).
    pub fn weight(&self, scene: &Scene, dir: Vec3, hit: Option<&SurfaceHit>) -> f32 {
        match *self {
            EmissionWeight::Full => 1.0,
            EmissionWeight::Skip => 0.0,
            EmissionWeight::Mis {
                position,
                normal,
                pdf,
            } => power_heuristic(pdf, light_pdf(scene, position, normal, dir, hit)),
        }
    }
}
