//! The lights as vertex connection and merging samples them: a light
//! path's start with the densities its weights need, a light sample seen
//! from a camera vertex with its own, and the densities of a light point
//! that a camera path finds. Lights are chosen by the scene's light
//! distribution (by power) for both; an area light's point is uniform on
//! its triangle and its photons leave cosine-weighted; the environment is
//! sampled by its map alone (not about the receiving normal, so that a
//! light path's densities do not depend on where it lands).

use super::mis::{Factors, LightPartial};
use super::positive;
use crate::geometry::SurfaceHit;
use crate::integrators::vertex::PathRay;
use crate::lights::delta::DeltaLight;
use crate::sampling::{cosine_hemisphere, uniform_triangle, PathSampler};
use crate::scene::Scene;
use glam::Vec3;
use std::f32::consts::PI;

/// A light path's first ray and its partial weights.
#[derive(Clone, Copy, Debug)]
pub struct Start {
    /// The ray; its weight is the emitted flux over the density of the
    /// start and direction (one path's, not divided by the path count).
    pub ray: PathRay,
    /// The partial weights at the light.
    pub partial: LightPartial,
    /// Whether the first segment comes from infinitely far (the
    /// environment, a directional light): no distance in its densities.
    pub infinite: bool,
    /// Whether a camera path can find the light (it has area, or is the
    /// environment).
    pub hittable: bool,
}

/// The densities a light path's start carries ([`LightPartial::start`]) for
/// light `light` of the scene's light distribution (chosen with
/// probability `pick`), leaving in direction `dir` at cosine `cos` to an
/// area light's normal: the light sample's density of the start, the
/// emission's (start and direction), the cosine that converts to the
/// first hit (`None` for a light without area or extent in direction),
/// and whether the first segment comes from infinitely far.
pub fn start_densities(
    scene: &Scene,
    light: usize,
    pick: f32,
    dir: Vec3,
    cos: f32,
) -> (f32, f32, Option<f32>, bool) {
    if let Some(&t) = scene.lights.get(light) {
        let direct = pick / scene.triangles[t as usize].area;
        return (direct, direct * cos / PI, Some(cos), false);
    }
    match scene.delta_lights.get(light - scene.lights.len()) {
        // A light sample picks the light's one point (or direction) with
        // density 1 past the choice.
        Some(l) => (
            pick,
            pick * l.emission_pdf(dir),
            None,
            matches!(l, DeltaLight::Directional { .. }),
        ),
        None => match &scene.environment {
            Some(env) => {
                let direct = pick * env.pdf(-dir);
                (direct, direct / env.footprint_area(-dir), Some(1.0), true)
            }
            None => (0.0, 0.0, None, true),
        },
    }
}

/// Starts a light path.
pub fn emit(scene: &Scene, s: &mut PathSampler, f: &Factors) -> Option<Start> {
    let (li, pick) = scene.light_distribution.sample(s.next_1d());
    let pick = pick as f32;
    let (u, v) = (s.next2(), s.next2());
    let (origin, dir, weight, cos) = if let Some(&t) = scene.lights.get(li) {
        let tri = &scene.triangles[t as usize];
        let ke = scene.materials[tri.material as usize].ke;
        let (b1, b2) = uniform_triangle(u);
        let [v0, v1, v2] = tri.vertices;
        let dir = cosine_hemisphere(tri.normal, v);
        let cos = dir.dot(tri.normal);
        if !positive(cos) {
            return None;
        }
        // Le·cos / (pick/A · cos/π)
        let weight = ke * (PI * tri.area / pick);
        (v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2, dir, weight, cos)
    } else {
        let e = match scene.delta_lights.get(li - scene.lights.len()) {
            Some(light) => light.emit(u),
            None => scene.environment.as_ref()?.emit(s)?,
        };
        // `e.flux` is the flux over the emission's density.
        (e.origin, e.direction, e.flux / pick, 1.0)
    };
    let (direct, emission, cos, infinite) = start_densities(scene, li, pick, dir, cos);
    if !positive(emission) {
        return None;
    }
    Some(Start {
        ray: PathRay { origin, dir, weight },
        partial: LightPartial::start(direct, emission, cos, f),
        infinite,
        hittable: cos.is_some(),
    })
}

/// A light sample seen from a camera vertex, visibility not yet tested.
#[derive(Clone, Copy, Debug)]
pub struct Direct {
    /// Unit direction towards the light.
    pub w: Vec3,
    /// The far end of the shadow ray.
    pub far: Vec3,
    /// The incident radiance over the sample's density in solid angle
    /// (for a light without area: its irradiance on a surface facing it
    /// over the choice probability); times the BSDF and the cosine at the
    /// vertex it is the estimate.
    pub li: Vec3,
    /// The sample's density in solid angle (infinite for a light without
    /// area or extent in direction).
    pub pdf: f32,
    /// The density of a light path from the sampled point reaching the
    /// vertex (area measure there, the vertex's cosine left out) over the
    /// light sample's density.
    pub emission_ratio: f32,
    /// Which light of the scene's light distribution, and its choice
    /// probability.
    pub light: (usize, f32),
}

/// A light sample for the point `x`.
pub fn sample_direct(scene: &Scene, x: Vec3, s: &mut PathSampler) -> Option<Direct> {
    let (li, pick) = scene.light_distribution.sample(s.next_1d());
    let pick = pick as f32;
    let u = s.next2();
    if let Some(&t) = scene.lights.get(li) {
        let tri = &scene.triangles[t as usize];
        let (b1, b2) = uniform_triangle(u);
        let [v0, v1, v2] = tri.vertices;
        let y = v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2;
        let to = y - x;
        let d2 = to.length_squared();
        if !(d2 > 0.0 && d2.is_finite()) {
            return None;
        }
        let w = to / d2.sqrt();
        let cos_l = -tri.normal.dot(w);
        if cos_l <= 0.0 {
            return None;
        }
        let ke = scene.materials[tri.material as usize].ke;
        let pdf = pick * d2 / (cos_l * tri.area);
        return Some(Direct {
            w,
            far: y,
            li: ke / pdf,
            pdf,
            // (pick/A · cos_l/π) / (pick/A · d²/cos_l · cos_l)
            emission_ratio: cos_l / (PI * d2),
            light: (li, pick),
        });
    }
    match scene.delta_lights.get(li - scene.lights.len()) {
        Some(light) => {
            let (w, e, far) = light.incident(x)?;
            let ratio = match light {
                DeltaLight::Directional { .. } => light.emission_pdf(-w),
                DeltaLight::Point { position, .. } | DeltaLight::Spot { position, .. } => {
                    light.emission_pdf(-w) / (*position - x).length_squared()
                }
            };
            Some(Direct {
                w,
                far,
                li: e / pick,
                pdf: f32::INFINITY,
                emission_ratio: ratio,
                light: (li, pick),
            })
        }
        None => {
            let env = scene.environment.as_ref()?;
            let (w, pdf) = env.sample_direction(s)?;
            if !(pdf > 0.0 && pdf.is_finite()) {
                return None;
            }
            let pdf = pdf * pick;
            Some(Direct {
                w,
                far: env.far_point(x, w),
                li: env.radiance(w) / pdf,
                pdf,
                emission_ratio: 1.0 / env.footprint_area(w),
                light: (li, pick),
            })
        }
    }
}

/// The densities of the emitting point `hit` that a camera path found
/// arriving along `w`: a light sample's (area measure) and a light path's
/// leaving towards the camera path (choice, point and direction); `None`
/// where the triangle is no light.
pub fn area_hit(scene: &Scene, hit: &SurfaceHit, w: Vec3) -> Option<(f32, f32)> {
    let k = scene.lights.binary_search(&hit.triangle).ok()?;
    let tri = &scene.triangles[hit.triangle as usize];
    let cos = -tri.normal.dot(w);
    let direct = scene.light_distribution.pdf(k) as f32 / tri.area;
    Some((direct, direct * cos.max(0.0) / PI))
}

/// The densities of the environment seen in direction `d`: a light
/// sample's (solid angle) and a light path's arriving from it.
pub fn environment_hit(scene: &Scene, d: Vec3) -> (f32, f32) {
    let Some(env) = &scene.environment else {
        return (0.0, 0.0);
    };
    let k = scene.lights.len() + scene.delta_lights.len();
    let direct = scene.light_distribution.pdf(k) as f32 * env.pdf(d);
    (direct, direct / env.footprint_area(d))
}
