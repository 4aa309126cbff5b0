//! Light sampling shared by the path tracer and the photon mapper's
//! next-event estimation, and the cosine-weighted diffuse bounce with
//! shading normals that both integrators (and the photons) take.

use crate::sampling::{basis, cosine_hemisphere, uniform_triangle, PathSampler};
use crate::scene::{Scene, SurfaceHit};
use glam::Vec3;
use std::f32::consts::PI;

/// A light without area, from a scene file's `[[light]]` table. Units are
/// radiometric: a point or spot light of intensity `I` emits `I` W/sr
/// (per colour channel) along its axis, a directional light of irradiance
/// `E` puts `E` W/m² on a surface facing it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeltaLight {
    /// Emits `intensity` W/sr in every direction from `position`.
    Point {
        /// Where.
        position: Vec3,
        /// Radiant intensity (W/sr per channel).
        intensity: Vec3,
    },
    /// A point light limited to a cone about `direction`, with glTF's
    /// smooth falloff ([`spot_falloff`]) between the inner and outer angle.
    Spot {
        /// Where.
        position: Vec3,
        /// Unit axis of the cone (where the light shines).
        direction: Vec3,
        /// Radiant intensity on the axis (W/sr per channel).
        intensity: Vec3,
        /// Cosine of the inner cone's half-angle (full intensity within).
        cos_inner: f32,
        /// Cosine of the outer cone's half-angle (nothing outside).
        cos_outer: f32,
    },
    /// Parallel light travelling along `direction`, as from the sun.
    Directional {
        /// Unit direction the light travels.
        direction: Vec3,
        /// Irradiance on a surface facing the light (W/m² per channel).
        irradiance: Vec3,
        /// Centre of the scene's bounding sphere, which photons cover.
        centre: Vec3,
        /// Radius of the scene's bounding sphere.
        radius: f32,
    },
}

/// glTF's (`KHR_lights_punctual`) spot falloff at cosine `c` off the axis:
/// 1 within the inner cone, 0 outside the outer one, and between them the
/// square of the linear ramp in the cosine.
pub fn spot_falloff(c: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    let t = ((c - cos_outer) / (cos_inner - cos_outer).max(1e-3)).clamp(0.0, 1.0);
    t * t
}

/// A photon leaving a light: origin, unit direction, and its flux times the
/// probability density of choosing that origin and direction (divide by
/// the light's selection probability and the photon count).
#[derive(Clone, Copy, Debug)]
pub struct Emission {
    /// Where it starts.
    pub origin: Vec3,
    /// Where it goes.
    pub direction: Vec3,
    /// Flux / pdf of (origin, direction).
    pub flux: Vec3,
}

impl DeltaLight {
    /// Emitted power divided by π, per channel mean: the light-choice weight
    /// in the same units as an area light's `area · mean(Ke)`.
    pub fn weight(&self) -> f64 {
        let mean = |v: Vec3| f64::from(v.x + v.y + v.z) / 3.0;
        match *self {
            DeltaLight::Point { intensity, .. } => 4.0 * mean(intensity),
            DeltaLight::Spot {
                intensity,
                cos_inner,
                cos_outer,
                ..
            } => 2.0 * mean(intensity) * f64::from(spot_solid_angle(cos_inner, cos_outer) / (2.0 * PI)),
            DeltaLight::Directional {
                irradiance, radius, ..
            } => mean(irradiance) * f64::from(radius * radius),
        }
    }

    /// The light arriving at `x`: the unit direction towards the light, the
    /// irradiance it would give a surface facing it, and the far end of the
    /// shadow ray.
    pub fn incident(&self, x: Vec3) -> Option<(Vec3, Vec3, Vec3)> {
        match *self {
            DeltaLight::Point { position, intensity } => {
                let to = position - x;
                let d2 = to.length_squared();
                (d2 > 0.0 && d2.is_finite()).then(|| (to / d2.sqrt(), intensity / d2, position))
            }
            DeltaLight::Spot {
                position,
                direction,
                intensity,
                cos_inner,
                cos_outer,
            } => {
                let to = position - x;
                let d2 = to.length_squared();
                if !(d2 > 0.0 && d2.is_finite()) {
                    return None;
                }
                let w = to / d2.sqrt();
                let f = spot_falloff(-w.dot(direction), cos_inner, cos_outer);
                (f > 0.0).then(|| (w, intensity * (f / d2), position))
            }
            DeltaLight::Directional {
                direction,
                irradiance,
                radius,
                centre,
            } => {
                // Far enough to leave the scene's bounding sphere.
                let far = x - direction * (2.0 * radius + (x - centre).length());
                Some((-direction, irradiance, far))
            }
        }
    }

    /// A photon from this light for the sample values `u`.
    pub fn emit(&self, u: [f32; 2]) -> Emission {
        match *self {
            DeltaLight::Point { position, intensity } => Emission {
                origin: position,
                direction: uniform_sphere(u),
                flux: intensity * (4.0 * PI),
            },
            DeltaLight::Spot {
                position,
                direction,
                intensity,
                cos_inner,
                cos_outer,
            } => {
                // Uniform in the outer cone's solid angle.
                let cos_t = 1.0 - u[0] * (1.0 - cos_outer);
                let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
                let phi = 2.0 * PI * u[1];
                let (t, b) = basis(direction);
                let d = (t * phi.cos() + b * phi.sin()) * sin_t + direction * cos_t;
                Emission {
                    origin: position,
                    direction: d.normalize(),
                    flux: intensity
                        * (spot_falloff(cos_t, cos_inner, cos_outer) * 2.0 * PI * (1.0 - cos_outer)),
                }
            }
            DeltaLight::Directional {
                direction,
                irradiance,
                centre,
                radius,
            } => {
                // A disc facing the light, just outside the bounding sphere.
                let r = radius * 1.01;
                let (t, b) = basis(direction);
                let rho = r * u[0].sqrt();
                let phi = 2.0 * PI * u[1];
                Emission {
                    origin: centre - direction * r + (t * phi.cos() + b * phi.sin()) * rho,
                    direction,
                    flux: irradiance * (PI * r * r),
                }
            }
        }
    }
}

/// The solid angle a spot light's falloff integrates to:
/// `2π (1 − cos_i + (cos_i − cos_o)/3)`.
pub fn spot_solid_angle(cos_inner: f32, cos_outer: f32) -> f32 {
    2.0 * PI * (1.0 - cos_inner + (cos_inner - cos_outer) / 3.0)
}

/// A uniformly distributed unit vector.
fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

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
            let t = coat.map_or(1.0, |ior| crate::microfacet::coat_transmission(c, ior));
            l.li * (c * t)
        }
        None => Vec3::ZERO,
    }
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
