//! Next-event estimation shared by the path tracer and the photon mapper's
//! camera paths: a light sample seen from a point, its density for multiple
//! importance sampling against BSDF samples (Veach 1997, the power
//! heuristic), and the direct light at diffuse and glossy vertices.

use crate::geometry::hit::{consistent, sampling_normal};
use crate::geometry::{Frame, SurfaceHit};
use crate::materials::microfacet::Glossy;
use crate::sampling::{uniform_triangle, PathSampler};
use crate::scene::world::Scene;
use glam::Vec3;

/// One light sample seen from a point, its visibility tested.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction towards the light.
    pub w: Vec3,
    /// Incident radiance over the sample's density in solid angle (for a
    /// light without area: its irradiance on a surface facing it over the
    /// light's choice probability); times a cosine and a BSDF it is the
    /// estimate.
    pub li: Vec3,
    /// The density in solid angle with which the direction was drawn
    /// (infinite for a light without area: no other strategy finds it).
    pub pdf: f32,
}

/// A light sample for the point `x` (`n`: the unit normal about which a
/// constant environment is sampled by the cosine), `None` where it is
/// blocked, carries nothing or its direction fails `accept` (tested before
/// the shadow ray). Consumes the same sample values whatever it picks.
pub fn sample_light(
    scene: &Scene,
    x: Vec3,
    n: Vec3,
    accept: impl Fn(Vec3) -> bool,
    s: &mut PathSampler,
) -> Option<LightSample> {
    let (li, pdf) = scene.light_distribution.sample(s.next_1d());
    let (b1, b2) = uniform_triangle(s.next2());
    let pdf = pdf as f32;
    let Some(&t) = scene.lights.get(li) else {
        let (w, e, far, pdf_dir) = match scene.delta_lights.get(li - scene.lights.len()) {
            Some(light) => {
                let (w, e, far) = light.incident(x)?;
                (w, e, far, f32::INFINITY)
            }
            None => {
                let env = scene.environment.as_ref()?;
                let (w, l, far) = env.incident(x, n, s)?;
                (w, l, far, env.sampling_pdf(w, n))
            }
        };
        if !accept(w) || scene.occluded(x, far) {
            return None;
        }
        return Some(LightSample {
            w,
            li: e / pdf,
            pdf: pdf * pdf_dir,
        });
    };
    let tri = &scene.triangles[t as usize];
    let [v0, v1, v2] = tri.vertices;
    let y = v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2;
    let to = y - x;
    let d2 = to.length_squared();
    if d2.is_nan() || d2 <= 0.0 {
        return None;
    }
    let w = to / d2.sqrt();
    let cos_l = -tri.normal.dot(w);
    if cos_l <= 0.0 || !accept(w) || scene.occluded(x, y) {
        return None;
    }
    let ke = scene.materials[tri.material as usize].ke;
    Some(LightSample {
        w,
        li: ke * (cos_l * tri.area / (d2 * pdf)),
        pdf: pdf * d2 / (cos_l * tri.area),
    })
}

/// The density in solid angle with which [`sample_light`] at `x` (normal
/// `n`) would draw direction `w` that reaches `hit` (an emissive triangle
/// seen from its front) or, with `None`, leaves the scene.
pub fn light_pdf(scene: &Scene, x: Vec3, n: Vec3, w: Vec3, hit: Option<&SurfaceHit>) -> f32 {
    match hit {
        Some(h) => {
            let Ok(k) = scene.lights.binary_search(&h.triangle) else {
                return 0.0;
            };
            let tri = &scene.triangles[h.triangle as usize];
            let cos_l = -tri.normal.dot(w);
            if cos_l <= 0.0 {
                return 0.0;
            }
            let d2 = (h.position - x).length_squared();
            scene.light_distribution.pdf(k) as f32 * d2 / (cos_l * tri.area)
        }
        None => match &scene.environment {
            Some(env) => {
                let k = scene.lights.len() + scene.delta_lights.len();
                scene.light_distribution.pdf(k) as f32 * env.sampling_pdf(w, n)
            }
            None => 0.0,
        },
    }
}

/// The power heuristic (β = 2) weight of a strategy of density `a` against
/// one of density `b`.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    if a.is_infinite() {
        return 1.0;
    }
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// Irradiance-weighted incident radiance from one light sample at the
/// diffuse point `hit`: `Le · cosθx · cosθl / (d² · pdf_area)`, with θx
/// against the shading normal. Light arriving from below the geometric
/// surface (possible when the shading normal tilts) is blocked by the
/// surface itself and counts zero.
pub fn direct_light(scene: &Scene, hit: &SurfaceHit, s: &mut PathSampler) -> Vec3 {
    direct_light_coated(scene, hit, None, s)
}

/// [`direct_light`] through a plastic's coat of index `coat` (if any): each
/// sample also times the share `1 − F(cosθ)` that crosses the coat.
pub fn direct_light_coated(scene: &Scene, hit: &SurfaceHit, coat: Option<f32>, s: &mut PathSampler) -> Vec3 {
    let (ns, ng) = (hit.shading_normal, hit.geometric_normal);
    let facing = |w: Vec3| ns.dot(w) > 0.0 && ng.dot(w) > 0.0;
    match sample_light(scene, hit.position, ns, facing, s) {
        Some(l) => {
            let c = ns.dot(l.w);
            let t = coat.map_or(1.0, |ior| crate::materials::microfacet::coat_transmission(c, ior));
            l.li * (c * t)
        }
        None => Vec3::ZERO,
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
