//! Light sampling shared by the path tracer and the photon mapper's
//! next-event estimation, and the cosine-weighted diffuse bounce with
//! shading normals that both integrators (and the photons) take.

use crate::sampling::{cosine_hemisphere, uniform_triangle, PathSampler};
use crate::scene::{Scene, SurfaceHit};
use glam::Vec3;

/// Irradiance-weighted incident radiance from one light sample at the
/// diffuse point `hit`: `Le · cosθx · cosθl / (d² · pdf_area)`, with θx
/// against the shading normal. Light arriving from below the geometric
/// surface (possible when the shading normal tilts) is blocked by the
/// surface itself and counts zero.
pub fn direct_light(scene: &Scene, hit: &SurfaceHit, s: &mut PathSampler) -> Vec3 {
    let (li, pdf) = scene.light_distribution.sample(s.next_1d());
    let (b1, b2) = uniform_triangle(s.next2());
    let tri = &scene.triangles[scene.lights[li] as usize];
    let [v0, v1, v2] = tri.vertices;
    let x = hit.position;
    let y = v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2;
    let to = y - x;
    let d2 = to.length_squared();
    if d2.is_nan() || d2 <= 0.0 {
        return Vec3::ZERO;
    }
    let w = to / d2.sqrt();
    let cos_x = hit.shading_normal.dot(w);
    let cos_l = -tri.normal.dot(w);
    if cos_x <= 0.0 || cos_l <= 0.0 || hit.geometric_normal.dot(w) <= 0.0 || scene.occluded(x, y) {
        return Vec3::ZERO;
    }
    let ke = scene.materials[tri.material as usize].ke;
    ke * (cos_x * cos_l * tri.area / (d2 * pdf as f32))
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
