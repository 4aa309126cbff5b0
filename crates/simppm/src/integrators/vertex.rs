//! One path vertex, shared by the photon mapper's camera paths and photons
//! and by the path tracer (and meant for a bidirectional integrator's
//! camera and light subpaths too).
//!
//! A path is a [`PathRay`] (where it leaves from, its direction, the
//! weight it carries) that [`PathRay::trace`] turns into a [`PathVertex`]
//! (the hit, its material, the direction back along the path, the weight
//! arriving, the scattering events before it); the vertex's operations
//! (the BSDF with its textures looked up, the specular event, the glossy
//! BSDF sample, the diffuse bounce, the shading-normal corrections of
//! photon transport, the emission it shows) give the next ray with
//! [`PathVertex::next`]. BSDF samples refuse to cross the geometric surface
//! on the wrong side (no light leaks where the shading normal tilts). What
//! each integrator does with a vertex (a light sample, a query location, a
//! stored photon, Russian roulette) stays with the integrator.
//!
//! Everything here is by value on the stack: no allocation, no dynamic
//! dispatch in the hot loops.

use crate::geometry::hit::{consistent, sampling_normal};
use crate::geometry::{Frame, SurfaceHit};
use crate::integrators::direct::EmissionWeight;
use crate::materials::material::{scatter_specular, Material, Specular};
use crate::materials::microfacet::{ConductorFresnel, Glossy};
use crate::sampling::{cosine_hemisphere, PathSampler};
use crate::scene::world::Scene;
use glam::Vec3;
use simppm_search::Photon;

/// A ray of a path on its way to the next vertex.
#[derive(Clone, Copy, Debug)]
pub struct PathRay {
    /// Where it leaves from (the previous vertex, or the eye or the light).
    pub origin: Vec3,
    /// Its unit direction.
    pub dir: Vec3,
    /// The weight the path carries along it: a camera path's importance
    /// (the radiance it sees is `weight · L`), a photon's flux.
    pub weight: Vec3,
}

impl PathRay {
    /// The vertex where the ray meets the scene, `depth` scattering events
    /// into the path; `None` where it leaves the scene.
    #[inline]
    pub fn trace(self, scene: &Scene, depth: u32) -> Option<PathVertex<'_>> {
        let hit = scene.intersect(self.origin, self.dir)?;
        Some(PathVertex {
            material: &scene.materials[hit.material as usize],
            hit,
            wo: -self.dir,
            depth,
            weight: self.weight,
        })
    }

    /// The radiance, times the path's weight, that a camera-side path sees
    /// where the ray leaves the scene (the background or the environment),
    /// weighted as `emission` says.
    #[inline]
    pub fn escaped_radiance(&self, scene: &Scene, emission: EmissionWeight) -> Vec3 {
        self.weight * scene.escaped(self.dir) * emission.weight(scene, self.dir, None)
    }
}

/// A vertex of a camera path or a light path.
#[derive(Clone, Copy, Debug)]
pub struct PathVertex<'s> {
    /// Where the path met the surface.
    pub hit: SurfaceHit,
    /// The surface's material.
    pub material: &'s Material,
    /// The unit direction back along the path, away from the surface (a
    /// camera path's `ωo`, a photon's `ωp`).
    pub wo: Vec3,
    /// Scattering events before this vertex.
    pub depth: u32,
    /// The weight arriving here (a camera path's importance, a photon's
    /// flux); the integrators fold per-vertex factors into it (a lobe's
    /// choice probability, Russian roulette, a photon's deposit
    /// correction) before [`PathVertex::next`].
    pub weight: Vec3,
}

/// A camera-side path's way on from a vertex: the next direction, the
/// factor on the path's weight, and how emission found along it counts.
#[derive(Clone, Copy, Debug)]
pub struct Scatter {
    /// The new direction (world, unit).
    pub direction: Vec3,
    /// What the path's weight is multiplied by.
    pub weight: Vec3,
    /// How emission found by the next hit counts.
    pub emission: EmissionWeight,
}

/// The scattering at a mirror or smooth glass ([`PathVertex::specular`]).
#[derive(Clone, Copy, Debug)]
pub struct SpecularBounce {
    /// The new direction (unit).
    pub direction: Vec3,
    /// The event's flux factor, the mirror's texture not applied.
    pub weight: Vec3,
    /// `(η_from/η_to)²` on refraction (radiance towards the camera), else 1.
    pub radiance_scale: f32,
    /// A mirror's texture at the hit (1 for glass and untextured mirrors).
    pub tint: Vec3,
}

impl SpecularBounce {
    /// The flux factor with the mirror's texture: what a photon carries on.
    #[inline]
    pub fn flux_weight(&self) -> Vec3 {
        self.weight * self.tint
    }

    /// The factor on a camera path's weight in the photon mapper:
    /// `(weight · tint) · radiance_scale`. (The path tracer multiplies by
    /// `weight · radiance_scale`, then the tint: the same up to rounding,
    /// each order kept as it was built.)
    #[inline]
    pub fn camera_weight(&self) -> Vec3 {
        self.flux_weight() * self.radiance_scale
    }
}

impl PathVertex<'_> {
    /// The ray on from here in `dir`, the weight multiplied by `factor`.
    #[inline]
    pub fn next(&self, dir: Vec3, factor: Vec3) -> PathRay {
        PathRay {
            origin: self.hit.position,
            dir,
            weight: self.weight * factor,
        }
    }

    /// The radiance, times the weight, that a camera-side path sees
    /// emitted here (an emissive surface seen from its front), weighted as
    /// `emission` says; `None` where nothing is emitted towards the path.
    #[inline]
    pub fn emitted_radiance(&self, scene: &Scene, emission: EmissionWeight) -> Option<Vec3> {
        (self.hit.front && self.material.is_emissive())
            .then(|| self.weight * self.material.ke * emission.weight(scene, -self.wo, Some(&self.hit)))
    }

    /// The diffuse reflectance here (the material's texture looked up).
    #[inline]
    pub fn reflectance(&self, scene: &Scene) -> Vec3 {
        scene.reflectance(&self.hit)
    }

    /// The glossy material `g`'s BSDF here ([`bsdf_at`]).
    #[inline]
    pub fn bsdf(&self, scene: &Scene, g: Glossy) -> Glossy {
        bsdf_at(scene, &self.hit, g)
    }

    /// The normal about which light samples at this glossy vertex are
    /// drawn ([`crate::geometry::hit::sampling_normal`]).
    #[inline]
    pub fn sampling_normal(&self) -> Vec3 {
        sampling_normal(&self.hit, self.wo)
    }

    /// How emission found by a BSDF sample of density `pdf` drawn here
    /// counts: weighted against this vertex's light sample.
    #[inline]
    pub fn mis_emission(&self, pdf: f32) -> EmissionWeight {
        EmissionWeight::Mis {
            position: self.hit.position,
            normal: self.sampling_normal(),
            pdf,
        }
    }

    /// The scattering off this mirror or smooth glass (one sample value).
    ///
    /// # Panics
    /// Where the material is not specular.
    #[inline]
    pub fn specular(&self, scene: &Scene, s: &mut PathSampler) -> SpecularBounce {
        let m = self.material;
        let kind = m.surface.specular().expect("a specular surface");
        let h = &self.hit;
        let e = scatter_specular(kind, m, -self.wo, h.shading_normal, h.front, s.next_1d());
        SpecularBounce {
            direction: e.direction,
            weight: e.weight,
            radiance_scale: e.radiance_scale,
            tint: if kind == Specular::Mirror {
                scene.specular_tint(h)
            } else {
                Vec3::ONE
            },
        }
    }

    /// A direction drawn from `bsdf` here ([`sample_glossy`]).
    #[inline]
    pub fn sample_glossy(&self, bsdf: &Glossy, tf: Vec3, s: &mut PathSampler) -> Option<Bounce> {
        sample_glossy(&self.hit, bsdf, self.wo, tf, s)
    }

    /// A camera-side path's way on from this glossy vertex: a BSDF sample,
    /// its weight times the radiance scale, emission found along it
    /// weighted against the light sample here.
    #[inline]
    pub fn glossy_scatter(&self, bsdf: &Glossy, tf: Vec3, s: &mut PathSampler) -> Option<Scatter> {
        let b = self.sample_glossy(bsdf, tf, s)?;
        Some(Scatter {
            direction: b.direction,
            weight: b.weight * b.radiance_scale,
            emission: self.mis_emission(b.pdf),
        })
    }

    /// A cosine-weighted bounce off this diffuse point ([`diffuse_bounce`]).
    #[inline]
    pub fn diffuse_bounce(&self, s: &mut PathSampler) -> Option<Vec3> {
        diffuse_bounce(&self.hit, s)
    }

    /// A photon leaving here in `wi` ([`adjoint_correction`]).
    #[inline]
    pub fn adjoint_correction(&self, wi: Vec3) -> f32 {
        adjoint_correction(&self.hit, self.wo, wi)
    }

    /// The photon's flux per geometric area seen by the shading normal
    /// ([`deposit_correction`]).
    #[inline]
    pub fn deposit_correction(&self) -> f32 {
        deposit_correction(&self.hit, self.wo)
    }

    /// The photon record of flux `flux` arriving here.
    #[inline]
    pub fn photon(&self, flux: Vec3) -> Photon {
        Photon::new(
            self.hit.position.to_array(),
            self.hit.shading_normal.to_array(),
            self.wo.to_array(),
            flux.to_array(),
            self.depth,
        )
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
            fresnel: ConductorFresnel::Schlick(f0),
        } => Glossy::Conductor {
            ggx,
            fresnel: ConductorFresnel::Schlick(f0 * scene.specular_tint(hit)),
        },
        other => other,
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
