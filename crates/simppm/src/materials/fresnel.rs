//! Mirror reflection and the exact Fresnel equations of a smooth dielectric
//! interface, shared by the smooth and the microfacet materials.

use glam::Vec3;

/// Mirror reflection of direction `d` about unit normal `n`.
#[inline]
pub fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

/// Exact unpolarised Fresnel reflectance for light going from index `eta_i`
/// to `eta_t` with cosine `cos_i` (> 0) to the normal. Returns the
/// reflectance and the cosine of the refracted ray (`None`: total internal
/// reflection).
pub fn fresnel(cos_i: f32, eta_i: f32, eta_t: f32) -> (f32, Option<f32>) {
    let eta = eta_i / eta_t;
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return (1.0, None);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    (0.5 * (rs * rs + rp * rp), Some(cos_t))
}
