//! A subpath vertex's scattering as vertex connection and merging needs
//! it: the BSDF value for light arriving along one direction and leaving
//! along another, with the densities of sampling either direction from the
//! other, and a sample for a camera path or a light path.
//!
//! Directions are world, unit, pointing away from the surface: `e` towards
//! the eye's side of the full path, `l` towards the light's. The value is
//! the radiance BSDF `f(e, l)` (light from `l` leaving along `e`), so a
//! full path's contribution is the product of its vertices' values, which
//! side sampled each vertex notwithstanding. A camera path samples `l`
//! from `e`; a light path samples `e` from `l`, its weight carrying the
//! adjoint shading-normal correction (Veach 1997, §5.3). A rough glass's
//! filter `Tf` applies where light enters the object (`l` outside, `e`
//! inside), so that a passage through it counts once whichever subpaths
//! share it.

use super::positive;
use crate::geometry::hit::consistent;
use crate::geometry::{Frame, SurfaceHit};
use crate::integrators::vertex::{adjoint_correction, bsdf_at, deposit_correction};
use crate::materials::material::{scatter_specular, Material, Specular, Surface};
use crate::materials::microfacet::Glossy;
use crate::sampling::{cosine_hemisphere, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use std::f32::consts::PI;

/// How the surface scatters, its textures looked up.
#[derive(Clone, Copy, Debug)]
enum Lobe {
    /// Lambertian of reflectance `kd`, one-sided.
    Diffuse(Vec3),
    /// A rough metal, rough glass or plastic; `tf` a glass's filter.
    Glossy { bsdf: Glossy, tf: Vec3 },
}

/// The scattering of a non-specular vertex.
#[derive(Clone, Copy, Debug)]
pub struct VertexBsdf {
    /// The hit.
    pub hit: SurfaceHit,
    frame: Frame,
    lobe: Lobe,
}

/// [`VertexBsdf::eval`]'s answer.
#[derive(Clone, Copy, Debug)]
pub struct Eval {
    /// `f(e, l)`.
    pub f: Vec3,
    /// The density with which a camera path at this vertex draws `l`
    /// from `e`.
    pub pdf_l: f32,
    /// The density with which a light path draws `e` from `l`.
    pub pdf_e: f32,
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct Sampled {
    /// The new direction.
    pub dir: Vec3,
    /// What the subpath's weight is multiplied by: `f · |cos| / pdf`
    /// (a light path's with the adjoint correction).
    pub weight: Vec3,
    /// Its density.
    pub forward: f32,
    /// The density of drawing the way back from it.
    pub reverse: f32,
    /// The cosine of the new direction to the shading normal.
    pub cos: f32,
}

impl VertexBsdf {
    /// The scattering at `hit` of material `m` (not a mirror or smooth
    /// glass), arrived at from `w` (the side the subpath came from);
    /// `None` where nothing scatters (the back of a diffuse surface, a
    /// black one).
    pub fn new(scene: &Scene, hit: &SurfaceHit, m: &Material, w: Vec3) -> Option<Self> {
        let lobe = match m.surface {
            Surface::Diffuse => {
                let kd = scene.reflectance(hit);
                if !hit.front || kd.max_element() <= 0.0 || w.dot(hit.shading_normal) <= 0.0 {
                    return None;
                }
                Lobe::Diffuse(kd)
            }
            Surface::Glossy(g) => Lobe::Glossy {
                bsdf: bsdf_at(scene, hit, g),
                tf: m.tf,
            },
            Surface::Mirror | Surface::Dielectric => return None,
        };
        Some(Self {
            hit: *hit,
            frame: Frame::new(hit.shading_normal),
            lobe,
        })
    }

    /// Whether it is a rough metal or rough glass (no diffuse part), which
    /// a camera path keeps merging behind ([`super::mis::MergeReach`]).
    pub fn glossy(&self) -> bool {
        matches!(
            self.lobe,
            Lobe::Glossy {
                bsdf: Glossy::Conductor { .. } | Glossy::Dielectric { .. },
                ..
            }
        )
    }

    /// The cosine of `w` to the shading normal.
    #[inline]
    pub fn cos(&self, w: Vec3) -> f32 {
        w.dot(self.hit.shading_normal).abs()
    }

    /// The filter on light arriving from `l` and leaving along `e`.
    #[inline]
    fn filter(&self, tf: Vec3, e: Vec3, l: Vec3) -> Vec3 {
        let ng = self.hit.geometric_normal;
        if l.dot(ng) > 0.0 && e.dot(ng) < 0.0 {
            tf
        } else {
            Vec3::ONE
        }
    }

    /// `f(e, l)` and the densities of drawing each direction from the
    /// other; `None` where no light passes.
    pub fn eval(&self, e: Vec3, l: Vec3) -> Option<Eval> {
        let h = &self.hit;
        match self.lobe {
            Lobe::Diffuse(kd) => {
                let (ns, ng) = (h.shading_normal, h.geometric_normal);
                let (ce, cl) = (e.dot(ns), l.dot(ns));
                if ce <= 0.0 || cl <= 0.0 || e.dot(ng) <= 0.0 || l.dot(ng) <= 0.0 {
                    return None;
                }
                Some(Eval {
                    f: kd / PI,
                    pdf_l: cl / PI,
                    pdf_e: ce / PI,
                })
            }
            Lobe::Glossy { bsdf, tf } => {
                if !consistent(h, e, l) {
                    return None;
                }
                let (le, ll) = (self.frame.to_local(e), self.frame.to_local(l));
                let f = bsdf.eval(le, ll) * self.filter(tf, e, l);
                if !positive(f.max_element()) {
                    return None;
                }
                Some(Eval {
                    f,
                    pdf_l: bsdf.pdf(le, ll),
                    pdf_e: bsdf.pdf(ll, le),
                })
            }
        }
    }

    /// A camera path's bounce: `l` drawn from `e`.
    pub fn sample_camera(&self, e: Vec3, s: &mut PathSampler) -> Option<Sampled> {
        self.sample(e, s, false)
    }

    /// A light path's bounce: `e` drawn from `l`.
    pub fn sample_light(&self, l: Vec3, s: &mut PathSampler) -> Option<Sampled> {
        self.sample(l, s, true)
    }

    fn sample(&self, from: Vec3, s: &mut PathSampler, light: bool) -> Option<Sampled> {
        let h = &self.hit;
        let out = match self.lobe {
            Lobe::Diffuse(kd) => {
                let d = cosine_hemisphere(h.shading_normal, s.next2());
                let (c, cf) = (d.dot(h.shading_normal), from.dot(h.shading_normal));
                if d.dot(h.geometric_normal) <= 0.0 || c <= 0.0 || cf <= 0.0 {
                    return None;
                }
                Sampled {
                    dir: d,
                    weight: kd,
                    forward: c / PI,
                    reverse: cf / PI,
                    cos: c,
                }
            }
            Lobe::Glossy { bsdf, tf } => {
                let lf = self.frame.to_local(from);
                let u = [s.next_1d(), s.next_1d(), s.next_1d()];
                let x = bsdf.sample(lf, u)?;
                let d = self.frame.to_world(x.wi).normalize();
                if !(consistent(h, from, d) && x.pdf > 0.0 && x.pdf.is_finite()) {
                    return None;
                }
                let (e, l) = if light { (d, from) } else { (from, d) };
                // A camera path's radiance weight has the refraction's
                // (η_o/η_i)²; a light path's flux does not.
                let scale = if light { 1.0 } else { x.radiance_scale };
                Sampled {
                    dir: d,
                    weight: x.weight * self.filter(tf, e, l) * scale,
                    forward: x.pdf,
                    reverse: bsdf.pdf(self.frame.to_local(d), lf),
                    cos: x.wi.z.abs(),
                }
            }
        };
        let weight = if light {
            out.weight * adjoint_correction(h, from, out.dir)
        } else {
            out.weight
        };
        Some(Sampled { weight, ..out })
    }

    /// The factor a light path's weight arriving here from `l` takes on
    /// to leave along `e` at a connection (the adjoint shading-normal
    /// correction).
    #[inline]
    pub fn light_correction(&self, l: Vec3, e: Vec3) -> f32 {
        adjoint_correction(&self.hit, l, e)
    }

    /// The factor that turns a light path's weight arriving from `l` into
    /// flux per area seen by the shading normal (merging).
    #[inline]
    pub fn deposit(&self, l: Vec3) -> f32 {
        deposit_correction(&self.hit, l)
    }
}

/// A bounce off a mirror or smooth glass: direction, weight (a camera
/// path's radiance, a light path's flux), cosine to the shading normal.
/// The glass's filter applies where light enters it, as
/// [`VertexBsdf`]'s does.
pub fn specular_bounce(
    scene: &Scene,
    hit: &SurfaceHit,
    m: &Material,
    from: Vec3,
    light: bool,
    s: &mut PathSampler,
) -> (Vec3, Vec3, f32) {
    let kind = m.surface.specular().expect("a specular surface");
    let e = scatter_specular(kind, m, -from, hit.shading_normal, hit.front, s.next_1d());
    let refracted = e.direction.dot(hit.geometric_normal) * from.dot(hit.geometric_normal) < 0.0;
    let mut weight = e.weight;
    if kind == Specular::Mirror {
        weight *= scene.specular_tint(hit);
    } else if refracted && !light {
        // `scatter_specular` filters a path entering from the front: for
        // a camera path the light leaves the object there; it enters
        // where the camera path leaves through the back.
        weight = if hit.front { Vec3::ONE } else { m.tf };
    }
    if !light {
        weight *= e.radiance_scale;
    } else {
        weight *= adjoint_correction(hit, from, e.direction);
    }
    (e.direction, weight, e.direction.dot(hit.shading_normal).abs())
}
