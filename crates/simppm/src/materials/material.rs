//! Materials read from MTL and their scattering.
//!
//! | MTL            | meaning                                                      |
//! |----------------|--------------------------------------------------------------|
//! | `Kd r g b`     | Lambertian reflectance, one-sided (default 0.8 0.8 0.8)      |
//! | `Ke r g b`     | emitted radiance, front side, cosine-weighted: an area light |
//! | `illum 5`      | perfect mirror with reflectance `Ks` (default 1 1 1)         |
//! | `illum 7`      | smooth dielectric: index `Ni` (default 1.5), filter `Tf`     |
//! | `map_Kd file`  | reflectance texture of a diffuse surface, in place of `Kd`   |
//!
//! `Tf` filters light once per passage through the object (on entering).
//!
//! Every other key is ignored with one warning per material.

use crate::materials::fresnel::{fresnel, reflect};
use glam::Vec3;

/// How a surface scatters light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Surface {
    /// Lambertian, reflectance `kd`; absorbs light on its back side.
    Diffuse,
    /// Perfect mirror, reflectance `ks`, both sides.
    Mirror,
    /// Smooth dielectric with index `ior` inside (1.0 outside), transmission
    /// filter `tf`.
    Dielectric,
    /// A rough metal, rough glass or plastic ([`crate::materials::microfacet`]); a
    /// plastic's base reflectance is the material's `kd` (or its texture),
    /// which replaces the one stored here at each hit.
    Glossy(crate::materials::microfacet::Glossy),
}

/// A material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name in the MTL file.
    pub name: String,
    /// Scattering model.
    pub surface: Surface,
    /// Diffuse reflectance.
    pub kd: Vec3,
    /// Emitted radiance (front side).
    pub ke: Vec3,
    /// Mirror reflectance.
    pub ks: Vec3,
    /// Index of refraction of a dielectric.
    pub ior: f32,
    /// Transmission filter of a dielectric.
    pub tf: Vec3,
    /// A texture (index into [`crate::scene::Scene::textures`]) that
    /// multiplies `kd`: the reflectance at a hit is
    /// [`crate::scene::Scene::reflectance`].
    pub kd_map: Option<u32>,
}

impl Material {
    /// The material of triangles without one: grey Lambertian.
    pub fn default_diffuse() -> Self {
        Self {
            name: "(default)".into(),
            surface: Surface::Diffuse,
            kd: Vec3::splat(0.8),
            ke: Vec3::ZERO,
            ks: Vec3::ONE,
            ior: 1.5,
            tf: Vec3::ONE,
            kd_map: None,
        }
    }

    /// Whether the triangle emits light.
    pub fn is_emissive(&self) -> bool {
        self.ke.max_element() > 0.0
    }

    /// Whether paths continue deterministically (mirror, glass).
    pub fn is_specular(&self) -> bool {
        matches!(self.surface, Surface::Mirror | Surface::Dielectric)
    }

    /// Whether photons are stored on it and camera paths gather them there:
    /// Lambertian surfaces and the base of a plastic, when they reflect.
    pub fn stores_photons(&self) -> bool {
        let diffuse = matches!(
            self.surface,
            Surface::Diffuse | Surface::Glossy(crate::materials::microfacet::Glossy::Plastic { .. })
        );
        diffuse && self.kd.max_element() > 0.0
    }
}

/// Which way a path leaves a specular surface.
#[derive(Clone, Copy, Debug)]
pub struct SpecularEvent {
    /// New direction (unit).
    pub direction: Vec3,
    /// Throughput multiplier for a photon (flux).
    pub weight: Vec3,
    /// Extra factor for radiance carried towards the camera: `(η_from/η_to)²`
    /// on refraction, 1 otherwise.
    pub radiance_scale: f32,
}

/// The specular surfaces: what [`scatter_specular`] can scatter off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Specular {
    /// [`Surface::Mirror`].
    Mirror,
    /// [`Surface::Dielectric`].
    Dielectric,
}

impl Surface {
    /// The specular kind of this surface; `None` for a diffuse one.
    pub fn specular(self) -> Option<Specular> {
        match self {
            Surface::Diffuse | Surface::Glossy(_) => None,
            Surface::Mirror => Some(Specular::Mirror),
            Surface::Dielectric => Some(Specular::Dielectric),
        }
    }
}

/// Scatters direction `d` off a specular surface of material `m` (of kind
/// `kind`, from [`Surface::specular`]: a diffuse surface cannot be passed)
/// with unit shading normal `n` on the front side; `front` tells which side
/// the ray arrives on; `u` picks reflection or refraction by Fresnel.
pub fn scatter_specular(
    kind: Specular,
    m: &Material,
    d: Vec3,
    n: Vec3,
    front: bool,
    u: f32,
) -> SpecularEvent {
    let facing = if front { n } else { -n };
    match kind {
        Specular::Mirror => SpecularEvent {
            direction: reflect(d, facing).normalize(),
            weight: m.ks,
            radiance_scale: 1.0,
        },
        Specular::Dielectric => {
            let (eta_i, eta_t) = if front { (1.0, m.ior) } else { (m.ior, 1.0) };
            let cos_i = (-d.dot(facing)).clamp(0.0, 1.0);
            let (f, cos_t) = fresnel(cos_i, eta_i, eta_t);
            match cos_t {
                Some(cos_t) if u >= f => {
                    let eta = eta_i / eta_t;
                    let t = d * eta + facing * (eta * cos_i - cos_t);
                    SpecularEvent {
                        direction: t.normalize(),
                        // The filter applies once per passage: on the way in.
                        weight: if front { m.tf } else { Vec3::ONE },
                        radiance_scale: eta * eta,
                    }
                }
                _ => SpecularEvent {
                    direction: reflect(d, facing).normalize(),
                    weight: Vec3::ONE,
                    radiance_scale: 1.0,
                },
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_at_normal_incidence_is_the_closed_form() {
        let (f, t) = fresnel(1.0, 1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        assert_eq!(t, Some(1.0));
    }

    #[test]
    fn fresnel_total_internal_reflection_beyond_the_critical_angle() {
        let critical = (1.0f32 / 1.5).asin();
        let (f, t) = fresnel((critical + 0.01).cos(), 1.5, 1.0);
        assert_eq!((f, t), (1.0, None));
        let (f, t) = fresnel((critical - 0.01).cos(), 1.5, 1.0);
        assert!(f < 1.0 && t.is_some());
    }

    #[test]
    fn refraction_obeys_snell() {
        let m = Material {
            surface: Surface::Dielectric,
            ..Material::default_diffuse()
        };
        let theta = 0.6f32;
        let d = Vec3::new(theta.sin(), -theta.cos(), 0.0);
        let e = scatter_specular(Specular::Dielectric, &m, d, Vec3::Y, true, 0.999);
        let sin_t = e.direction.x;
        assert!((sin_t * 1.5 - theta.sin()).abs() < 1e-5);
        assert!(e.direction.y < 0.0);
    }
}
