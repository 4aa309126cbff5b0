//! Lights without area, from a scene file's `[[light]]` tables or a glTF's
//! `KHR_lights_punctual`: points, spots and directional lights, what each
//! casts on a point and how each emits photons.

use crate::sampling::basis;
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

    /// The density with which [`DeltaLight::emit`] draws a photon leaving
    /// in direction `dir` (unit): for a point or spot light, in solid angle
    /// (0 outside a spot's outer cone); for a directional light, the area
    /// density of its start on the disc it is emitted from.
    pub fn emission_pdf(&self, dir: Vec3) -> f32 {
        match *self {
            DeltaLight::Point { .. } => 1.0 / (4.0 * PI),
            DeltaLight::Spot {
                direction, cos_outer, ..
            } => {
                if dir.dot(direction) >= cos_outer {
                    1.0 / (2.0 * PI * (1.0 - cos_outer))
                } else {
                    0.0
                }
            }
            DeltaLight::Directional { radius, .. } => {
                let r = radius * 1.01;
                1.0 / (PI * r * r)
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
