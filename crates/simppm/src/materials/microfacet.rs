//! Glossy scattering: the GGX (Trowbridge–Reitz) microfacet distribution
//! with Smith's height-correlated masking–shadowing, sampled by its visible
//! normals (Heitz 2018, "Sampling the GGX Distribution of Visible Normals",
//! JCGT 7(4)), and three surfaces built on it:
//!
//! - [`Glossy::Conductor`], a rough metal: Fresnel of a complex index
//!   (presets in [`Metal`]) or Schlick's of a colour;
//! - [`Glossy::Dielectric`], rough glass: reflection and transmission
//!   (Walter et al. 2007, "Microfacet Models for Refraction through Rough
//!   Surfaces");
//! - [`Glossy::Plastic`], a Lambertian base under a smooth-to-rough
//!   dielectric coat: the coat's microfacet reflection plus the base's
//!   `kd/π · (1 − F(cosθi)) (1 − F(cosθo))`, light entering and leaving the
//!   coat (reciprocal; interreflection inside the coat is left out, so a
//!   white base reflects at most ~91% at IOR 1.5).
//!
//! Everything here works in a local frame whose `z` is the shading normal.
//! Directions point away from the surface: `wo` towards where the path came
//! from (the camera side for camera paths, the light side for photons),
//! `wi` the other one. `alpha` is GGX's width, glTF's roughness squared.

use glam::Vec3;
use simppm_search::lobe::Lobe;
use std::f32::consts::PI;

/// The narrowest lobe modelled: below it a surface is a perfect mirror or
/// smooth glass (and takes the specular path), and the distribution's
/// numbers stay well inside f32.
pub const MIN_ALPHA: f32 = 1e-3;

/// The GGX distribution of microfacet normals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ggx {
    /// Width (`roughness²`).
    pub alpha: f32,
}

impl Ggx {
    /// Normal density `D(h)` (per solid angle of `h`, projected: ∫ D cosθh dω = 1).
    pub fn d(&self, h: Vec3) -> f32 {
        if h.z <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let t = h.z * h.z * (a2 - 1.0) + 1.0;
        a2 / (PI * t * t)
    }

    /// Smith's Λ for direction `w` (either hemisphere).
    pub fn lambda(&self, w: Vec3) -> f32 {
        let c2 = w.z * w.z;
        let s2 = (1.0 - c2).max(0.0);
        if c2 <= 0.0 {
            return f32::INFINITY;
        }
        let a2t2 = self.alpha * self.alpha * s2 / c2;
        0.5 * ((1.0 + a2t2).sqrt() - 1.0)
    }

    /// Masking of one direction.
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking and shadowing of two directions.
    pub fn g2(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// The density of visible normals seen from `wo` (`wo.z > 0`).
    pub fn visible_pdf(&self, wo: Vec3, h: Vec3) -> f32 {
        let c = wo.dot(h);
        if c <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        self.g1(wo) * c * self.d(h) / wo.z
    }

    /// A visible normal seen from `wo` (`wo.z > 0`) for sample values `u`.
    pub fn sample_visible(&self, wo: Vec3, u: [f32; 2]) -> Vec3 {
        let a = self.alpha;
        // The view direction in the stretched space of a unit-width lobe.
        let v = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
        let len2 = v.x * v.x + v.y * v.y;
        let t1 = if len2 > 0.0 {
            Vec3::new(-v.y, v.x, 0.0) / len2.sqrt()
        } else {
            Vec3::X
        };
        let t2 = v.cross(t1);
        // A point on the disc, its half facing away from v compressed onto
        // the projected hemisphere.
        let r = u[0].sqrt();
        let phi = 2.0 * PI * u[1];
        let p1 = r * phi.cos();
        let mut p2 = r * phi.sin();
        let s = 0.5 * (1.0 + v.z);
        p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
        let n = t1 * p1 + t2 * p2 + v * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
        // Back to the lobe's width.
        Vec3::new(a * n.x, a * n.y, n.z.max(0.0)).normalize()
    }
}

/// Complex refractive indices of metals near 650, 550 and 450 nm (red,
/// green, blue), read (rounded) from the tables on refractiveindex.info:
/// gold and silver from Johnson & Christy (1972), copper from Hagemann,
/// Gudat & Kunz (1974), aluminium from Rakić (1995).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metal {
    /// Au.
    Gold,
    /// Ag.
    Silver,
    /// Cu.
    Copper,
    /// Al.
    Aluminium,
}

impl Metal {
    /// Every preset with its name in scene files.
    pub const ALL: [(&'static str, Metal); 4] = [
        ("gold", Metal::Gold),
        ("silver", Metal::Silver),
        ("copper", Metal::Copper),
        ("aluminium", Metal::Aluminium),
    ];

    /// `(η, k)` per channel.
    pub fn index(self) -> (Vec3, Vec3) {
        match self {
            Metal::Gold => (Vec3::new(0.16, 0.43, 1.38), Vec3::new(3.60, 2.46, 1.80)),
            Metal::Silver => (Vec3::new(0.140, 0.120, 0.130), Vec3::new(4.15, 3.35, 2.48)),
            Metal::Copper => (Vec3::new(0.214, 0.95, 1.17), Vec3::new(3.67, 2.59, 2.36)),
            Metal::Aluminium => (Vec3::new(1.49, 0.958, 0.625), Vec3::new(7.82, 6.69, 5.32)),
        }
    }
}

/// How a conductor reflects at each angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConductorFresnel {
    /// Schlick's approximation from the reflectance at normal incidence.
    Schlick(Vec3),
    /// The exact unpolarised Fresnel reflectance of a complex index `η + ik`.
    Complex {
        /// Real part per channel.
        eta: Vec3,
        /// Extinction per channel.
        k: Vec3,
    },
    /// A dielectric's reflectance from outside (a plastic's coat on its own).
    Dielectric(f32),
}

impl ConductorFresnel {
    /// Reflectance at cosine `c` (> 0) to the microfacet normal.
    pub fn eval(&self, c: f32) -> Vec3 {
        let c = c.clamp(0.0, 1.0);
        match *self {
            ConductorFresnel::Schlick(f0) => f0 + (Vec3::ONE - f0) * (1.0 - c).powi(5),
            ConductorFresnel::Complex { eta, k } => Vec3::new(
                fresnel_complex(c, eta.x, k.x),
                fresnel_complex(c, eta.y, k.y),
                fresnel_complex(c, eta.z, k.z),
            ),
            ConductorFresnel::Dielectric(ior) => Vec3::splat(fresnel_dielectric(c, 1.0, ior)),
        }
    }
}

/// Unpolarised Fresnel reflectance from a dielectric of index 1 into a
/// conductor `η + ik` at incidence cosine `c` (the search's lobe record
/// evaluates the same function).
pub use simppm_search::lobe::fresnel_complex;

/// Exact unpolarised Fresnel reflectance of a dielectric interface, from
/// index `eta_i` (the side of cosine `c > 0`) into `eta_t`; 1 beyond the
/// critical angle.
pub fn fresnel_dielectric(c: f32, eta_i: f32, eta_t: f32) -> f32 {
    crate::materials::fresnel::fresnel(c.clamp(0.0, 1.0), eta_i, eta_t).0
}

/// A glossy surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Glossy {
    /// A rough metal, two-sided.
    Conductor {
        /// The microfacets.
        ggx: Ggx,
        /// Their reflectance.
        fresnel: ConductorFresnel,
    },
    /// Rough glass of index `ior` on the side the normal points away from
    /// (1.0 on the other).
    Dielectric {
        /// The microfacets.
        ggx: Ggx,
        /// Index inside.
        ior: f32,
    },
    /// Lambertian `kd` under a dielectric coat of index `ior`; one-sided.
    Plastic {
        /// The coat's microfacets.
        ggx: Ggx,
        /// The coat's index.
        ior: f32,
        /// The base's reflectance.
        kd: Vec3,
    },
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct GlossySample {
    /// The new direction (local frame, unit).
    pub wi: Vec3,
    /// `f · |cosθi| / pdf` for flux (photons); camera paths multiply by
    /// [`GlossySample::radiance_scale`] too.
    pub weight: Vec3,
    /// Density in solid angle of the strategy that drew it.
    pub pdf: f32,
    /// `(η_o / η_i)²` when refracted from index η_o into η_i, else 1.
    pub radiance_scale: f32,
}

impl Glossy {
    /// `f(wo, wi)` for radiance leaving along `wo`, arriving along `wi`
    /// (the camera's BSDF: a refraction into a denser medium is scaled
    /// `(η_o/η_i)²`, Walter et al. eq. 21).
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match *self {
            Glossy::Conductor { ggx, fresnel } => {
                if wo.z * wi.z <= 0.0 {
                    return Vec3::ZERO;
                }
                let s = wo.z.signum();
                let (wo, wi) = (wo * s, wi * s);
                let h = (wo + wi).normalize();
                fresnel.eval(wo.dot(h)) * (ggx.d(h) * ggx.g2(wo, wi) / (4.0 * wo.z * wi.z))
            }
            Glossy::Plastic { ggx, ior, kd } => {
                if wo.z <= 0.0 || wi.z <= 0.0 {
                    return Vec3::ZERO;
                }
                let h = (wo + wi).normalize();
                let spec =
                    fresnel_dielectric(wo.dot(h), 1.0, ior) * ggx.d(h) * ggx.g2(wo, wi) / (4.0 * wo.z * wi.z);
                let diffuse = (1.0 - fresnel_dielectric(wo.z, 1.0, ior))
                    * (1.0 - fresnel_dielectric(wi.z, 1.0, ior))
                    / PI;
                Vec3::splat(spec) + kd * diffuse
            }
            Glossy::Dielectric { ggx, ior } => {
                if wo.z == 0.0 || wi.z == 0.0 {
                    return Vec3::ZERO;
                }
                // The frame turned so that wo is above.
                let s = wo.z.signum();
                let (wo, wi) = (wo * s, wi * s);
                let (eta_o, eta_i) = if s > 0.0 { (1.0, ior) } else { (ior, 1.0) };
                if wi.z > 0.0 {
                    let h = (wo + wi).normalize();
                    let f = fresnel_dielectric(wo.dot(h), eta_o, eta_i);
                    return Vec3::splat(f * ggx.d(h) * ggx.g2(wo, wi) / (4.0 * wo.z * wi.z));
                }
                let Some(h) = refraction_half_vector(wo, wi, eta_o, eta_i) else {
                    return Vec3::ZERO;
                };
                let (oh, ih) = (wo.dot(h), wi.dot(h));
                let f = fresnel_dielectric(oh, eta_o, eta_i);
                let den = eta_i * ih + eta_o * oh;
                let v = (ih * oh).abs() * eta_o * eta_o * (1.0 - f) * ggx.g2(wo, wi) * ggx.d(h)
                    / ((wo.z * wi.z).abs() * den * den);
                Vec3::splat(v)
            }
        }
    }

    /// The density in solid angle with which [`Glossy::sample`] draws `wi`
    /// from `wo`.
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Glossy::Conductor { ggx, .. } => {
                if wo.z * wi.z <= 0.0 {
                    return 0.0;
                }
                let s = wo.z.signum();
                let (wo, wi) = (wo * s, wi * s);
                reflection_pdf(ggx, wo, wi)
            }
            Glossy::Plastic { ggx, ior, kd } => {
                if wo.z <= 0.0 || wi.z <= 0.0 {
                    return 0.0;
                }
                let p = plastic_spec_probability(wo.z, ior, kd);
                p * reflection_pdf(ggx, wo, wi) + (1.0 - p) * wi.z / PI
            }
            Glossy::Dielectric { ggx, ior } => {
                if wo.z == 0.0 || wi.z == 0.0 {
                    return 0.0;
                }
                let s = wo.z.signum();
                let (wo, wi) = (wo * s, wi * s);
                let (eta_o, eta_i) = if s > 0.0 { (1.0, ior) } else { (ior, 1.0) };
                if wi.z > 0.0 {
                    let h = (wo + wi).normalize();
                    let f = fresnel_dielectric(wo.dot(h), eta_o, eta_i);
                    return f * reflection_pdf(ggx, wo, wi);
                }
                let Some(h) = refraction_half_vector(wo, wi, eta_o, eta_i) else {
                    return 0.0;
                };
                let (oh, ih) = (wo.dot(h), wi.dot(h));
                let f = fresnel_dielectric(oh, eta_o, eta_i);
                let den = eta_i * ih + eta_o * oh;
                (1.0 - f) * ggx.visible_pdf(wo, h) * eta_i * eta_i * ih.abs() / (den * den)
            }
        }
    }

    /// Draws `wi` for `wo` with sample values `u`; `None` where the drawn
    /// direction leaves on the wrong side (the energy single scattering
    /// loses).
    pub fn sample(&self, wo: Vec3, u: [f32; 3]) -> Option<GlossySample> {
        match *self {
            Glossy::Conductor { ggx, fresnel } => {
                if wo.z == 0.0 {
                    return None;
                }
                let s = wo.z.signum();
                let wo = wo * s;
                let h = ggx.sample_visible(wo, [u[0], u[1]]);
                let wi = reflect(wo, h);
                if wi.z <= 0.0 {
                    return None;
                }
                Some(GlossySample {
                    wi: wi * s,
                    weight: fresnel.eval(wo.dot(h)) * (ggx.g2(wo, wi) / ggx.g1(wo)),
                    pdf: reflection_pdf(ggx, wo, wi),
                    radiance_scale: 1.0,
                })
            }
            Glossy::Plastic { ggx, ior, kd } => {
                if wo.z <= 0.0 {
                    return None;
                }
                let p = plastic_spec_probability(wo.z, ior, kd);
                let wi = if u[2] < p {
                    reflect(wo, ggx.sample_visible(wo, [u[0], u[1]]))
                } else {
                    let r = u[0].sqrt();
                    let phi = 2.0 * PI * u[1];
                    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u[0]).max(0.0).sqrt())
                };
                if wi.z <= 0.0 {
                    return None;
                }
                let pdf = self.pdf(wo, wi);
                if pdf.is_nan() || pdf <= 0.0 {
                    return None;
                }
                Some(GlossySample {
                    wi,
                    weight: self.eval(wo, wi) * (wi.z / pdf),
                    pdf,
                    radiance_scale: 1.0,
                })
            }
            Glossy::Dielectric { ggx, ior } => {
                if wo.z == 0.0 {
                    return None;
                }
                let s = wo.z.signum();
                let wo = wo * s;
                let (eta_o, eta_i) = if s > 0.0 { (1.0, ior) } else { (ior, 1.0) };
                let h = ggx.sample_visible(wo, [u[0], u[1]]);
                let oh = wo.dot(h);
                let (f, cos_t) = crate::materials::fresnel::fresnel(oh.clamp(0.0, 1.0), eta_o, eta_i);
                let vis = ggx.visible_pdf(wo, h);
                match cos_t {
                    Some(cos_t) if u[2] >= f => {
                        let eta = eta_o / eta_i;
                        let wi = -wo * eta + h * (eta * oh - cos_t);
                        if wi.z >= 0.0 {
                            return None;
                        }
                        let ih = wi.dot(h);
                        let den = eta_i * ih + eta_o * oh;
                        Some(GlossySample {
                            wi: wi * s,
                            weight: Vec3::splat(ggx.g2(wo, wi) / ggx.g1(wo)),
                            pdf: (1.0 - f) * vis * eta_i * eta_i * ih.abs() / (den * den),
                            radiance_scale: eta * eta,
                        })
                    }
                    _ => {
                        let wi = reflect(wo, h);
                        if wi.z <= 0.0 {
                            return None;
                        }
                        Some(GlossySample {
                            wi: wi * s,
                            weight: Vec3::splat(ggx.g2(wo, wi) / ggx.g1(wo)),
                            pdf: f * vis / (4.0 * oh),
                            radiance_scale: 1.0,
                        })
                    }
                }
            }
        }
    }

    /// Whether the lobe is narrow enough that a camera path continues
    /// through it rather than gathering photons there; all are: see
    /// docs/ARCHITECTURE.md ("Glossy surfaces").
    pub fn alpha(&self) -> f32 {
        match *self {
            Glossy::Conductor { ggx, .. } | Glossy::Dielectric { ggx, .. } | Glossy::Plastic { ggx, .. } => {
                ggx.alpha
            }
        }
    }
}

impl Glossy {
    /// This BSDF as the record a glossy query location carries into the
    /// range search ([`simppm_search::lobe::Lobe`], which the Vulkan kernel
    /// evaluates too): shading frame `axes` (tangent, bitangent, normal;
    /// world) and `wo` in it.
    pub fn lobe(&self, axes: [Vec3; 3], wo: Vec3) -> Lobe {
        use simppm_search::lobe::kind;
        let (kind, ggx, a, c) = match *self {
            Glossy::Conductor { ggx, fresnel } => match fresnel {
                ConductorFresnel::Schlick(f0) => (kind::SCHLICK, ggx, f0, Vec3::ZERO),
                ConductorFresnel::Complex { eta, k } => (kind::COMPLEX, ggx, eta, k),
                ConductorFresnel::Dielectric(ior) => (kind::COAT, ggx, Vec3::splat(ior), Vec3::ZERO),
            },
            Glossy::Dielectric { ggx, ior } => (kind::DIELECTRIC, ggx, Vec3::splat(ior), Vec3::ZERO),
            Glossy::Plastic { ggx, ior, kd } => (kind::PLASTIC, ggx, kd, Vec3::splat(ior)),
        };
        Lobe {
            t: axes[0].to_array(),
            b: axes[1].to_array(),
            n: axes[2].to_array(),
            wo: wo.to_array(),
            alpha: ggx.alpha,
            kind,
            a: a.to_array(),
            c: c.to_array(),
        }
    }
}

impl Glossy {
    /// A plastic's coat alone: its microfacet reflection (used with
    /// [`Glossy::sample`], [`Glossy::eval`] and [`Glossy::pdf`] for `wo`
    /// above the surface).
    pub fn plastic_coat(ggx: Ggx, ior: f32) -> Glossy {
        Glossy::Conductor {
            ggx,
            fresnel: ConductorFresnel::Dielectric(ior),
        }
    }
}

/// The share of light crossing a plastic's coat at cosine `c` (> 0) to the
/// normal: `1 − F(c)`; the base's part of the BSDF is
/// `kd/π · coat_transmission(cosθo) · coat_transmission(cosθi)`.
pub fn coat_transmission(c: f32, ior: f32) -> f32 {
    1.0 - fresnel_dielectric(c, 1.0, ior)
}

/// The probability with which a plastic's sampling picks its coat's lobe,
/// from the light each lobe returns at normal-ish incidence.
pub fn plastic_spec_probability(cos_o: f32, ior: f32, kd: Vec3) -> f32 {
    let f = fresnel_dielectric(cos_o, 1.0, ior);
    let diffuse = (1.0 - f) * (kd.x + kd.y + kd.z) / 3.0;
    if diffuse <= 0.0 {
        return 1.0;
    }
    (f / (f + diffuse)).clamp(0.1, 0.9)
}

/// Mirror of `w` about `h` (both away from the surface).
#[inline]
fn reflect(w: Vec3, h: Vec3) -> Vec3 {
    h * (2.0 * w.dot(h)) - w
}

/// Density of reflecting `wo` into `wi` through a visible normal.
fn reflection_pdf(ggx: Ggx, wo: Vec3, wi: Vec3) -> f32 {
    let h = (wo + wi).normalize();
    let oh = wo.dot(h);
    if oh <= 0.0 {
        return 0.0;
    }
    ggx.visible_pdf(wo, h) / (4.0 * oh)
}

/// The microfacet normal that refracts `wi` (index `eta_i`, below) into
/// `wo` (index `eta_o`, above), on `wo`'s side; `None` if no facet facing
/// both could.
fn refraction_half_vector(wo: Vec3, wi: Vec3, eta_o: f32, eta_i: f32) -> Option<Vec3> {
    let h = -(wo * eta_o + wi * eta_i);
    let len = h.length();
    if len <= 0.0 || !len.is_finite() {
        return None;
    }
    let h = if h.z < 0.0 { -h / len } else { h / len };
    (wo.dot(h) > 0.0 && wi.dot(h) < 0.0).then_some(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Independent uniform values (hashed, not low-discrepancy: the χ²
    /// statistic assumes independent samples).
    fn uniform3(i: u64, seed: u32) -> [f32; 3] {
        let h = |k: u32| {
            let x = crate::sampling::hash_words(&[i as u32, (i >> 32) as u32, k, seed]);
            (x >> 8) as f32 / (1u32 << 24) as f32
        };
        [h(0), h(1), h(2)]
    }

    fn direction(theta: f32, phi: f32) -> Vec3 {
        Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())
    }

    fn models() -> Vec<(String, Glossy)> {
        let mut out = Vec::new();
        for alpha in [0.05f32, 0.3, 0.7, 1.0] {
            let ggx = Ggx { alpha };
            out.push((
                format!("gold α={alpha}"),
                Glossy::Conductor {
                    ggx,
                    fresnel: {
                        let (eta, k) = Metal::Gold.index();
                        ConductorFresnel::Complex { eta, k }
                    },
                },
            ));
            out.push((
                format!("white conductor α={alpha}"),
                Glossy::Conductor {
                    ggx,
                    fresnel: ConductorFresnel::Schlick(Vec3::ONE),
                },
            ));
            out.push((format!("glass α={alpha}"), Glossy::Dielectric { ggx, ior: 1.5 }));
            out.push((
                format!("plastic α={alpha}"),
                Glossy::Plastic {
                    ggx,
                    ior: 1.5,
                    kd: Vec3::new(1.0, 0.5, 0.1),
                },
            ));
        }
        out
    }

    /// Mean of `weight` over `n` samples (the directional albedo), each
    /// sample also checked against `eval · |cos| / pdf`.
    fn albedo(m: &Glossy, wo: Vec3, n: u64) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for i in 0..n {
            let u = uniform3(i, 7);
            let Some(x) = m.sample(wo, u) else {
                continue;
            };
            let expected = m.eval(wo, x.wi) * (x.wi.z.abs() / x.pdf) / x.radiance_scale;
            let pdf = m.pdf(wo, x.wi);
            assert!(
                (pdf - x.pdf).abs() <= 1e-3 * pdf.max(1.0),
                "{m:?}: pdf {} vs sampled {}",
                pdf,
                x.pdf
            );
            assert!(
                (expected - x.weight).abs().max_element() <= 2e-3 * x.weight.max_element().max(1.0),
                "{m:?} wo {wo} wi {}: weight {} vs f·cos/pdf {}",
                x.wi,
                x.weight,
                expected
            );
            sum += x.weight;
        }
        sum / n as f32
    }

    /// The search's record of every model ([`Glossy::lobe`], evaluated by
    /// the range search's leaves and the Vulkan kernel) is the model: its
    /// value equals [`Glossy::eval`] within rounding over both hemispheres
    /// of `wo` and `wi`, in the axis-aligned frame and in a tilted one.
    #[test]
    fn the_search_lobe_of_every_model_evaluates_as_the_model() {
        let frames = [
            crate::geometry::Frame::new(Vec3::Z),
            crate::geometry::Frame::new(Vec3::new(0.3, -0.8, 0.52).normalize()),
        ];
        let mut compared = 0;
        for (name, m) in models() {
            for frame in &frames {
                for i in 0..2000u64 {
                    let [u0, u1, u2] = uniform3(i, 11);
                    let [v0, v1, _] = uniform3(i, 12);
                    let wo = direction((2.0 * u0 - 1.0).acos(), 2.0 * PI * u1);
                    let wi = direction((2.0 * v0 - 1.0).acos(), 2.0 * PI * v1);
                    // Half of the pairs near the mirror direction (the peak).
                    let wi = if u2 < 0.5 {
                        (Vec3::new(-wo.x, -wo.y, wo.z) + wi * 0.05).normalize()
                    } else {
                        wi
                    };
                    let lobe = m.lobe(frame.axes(), wo);
                    // The world direction, and back: what the search sees.
                    let dir = frame.to_world(wi);
                    let expected = m.eval(wo, frame.to_local(dir));
                    let got = Vec3::from(lobe.eval(dir.to_array()));
                    let tol = 2e-4 * expected.abs().max_element().max(1.0);
                    assert!(
                        (got - expected).abs().max_element() <= tol,
                        "{name}: wo {wo} wi {wi}: lobe {got} model {expected}"
                    );
                    compared += usize::from(expected.max_element() > 0.0);
                }
            }
        }
        assert!(compared > 20_000, "{compared} non-zero values compared");
    }

    #[test]
    fn white_furnace_every_model_reflects_at_most_what_it_receives() {
        for (name, m) in models() {
            for theta_deg in [0.0f32, 30.0, 60.0, 80.0] {
                let wo = direction(theta_deg.to_radians(), 0.4);
                let a = albedo(&m, wo, 40_000);
                eprintln!("{name}, θo {theta_deg}°: albedo {a}");
                assert!(a.max_element() <= 1.01, "{name}, θo {theta_deg}: albedo {a}");
                // What the roughness costs single scattering (reflections
                // that would leave below the horizon, masking): little when
                // smooth; at normal incidence about the GGX fraction of
                // visible normals tilted past 45°, α²/(1 + α²).
                let lossless = |alpha: f32| 1.0 / (1.0 + alpha * alpha);
                match m {
                    Glossy::Conductor {
                        fresnel: ConductorFresnel::Schlick(_),
                        ggx,
                    } => {
                        let floor = match (ggx.alpha <= 0.05, theta_deg <= 60.0) {
                            (true, true) => 0.98,
                            (true, false) => 0.9,
                            _ => 0.55 * lossless(ggx.alpha),
                        };
                        assert!(a.min_element() >= floor, "{name}, θo {theta_deg}: albedo {a}");
                        if theta_deg == 0.0 {
                            assert!(a.x <= lossless(ggx.alpha) + 0.01, "{name}: albedo {a}");
                        }
                    }
                    Glossy::Dielectric { ggx, .. } => {
                        let floor = match (ggx.alpha <= 0.05, theta_deg <= 60.0) {
                            (true, true) => 0.98,
                            (true, false) => 0.9,
                            _ => 0.75 * lossless(ggx.alpha).max(0.6),
                        };
                        assert!(a.x >= floor, "{name}, θo {theta_deg}: albedo {a}");
                        // From inside too.
                        let inside = albedo(&m, -wo, 20_000);
                        eprintln!("{name}, θo {theta_deg}° inside: albedo {inside}");
                        assert!(
                            inside.x <= 1.01 && inside.x >= 0.5 * floor,
                            "{name} inside: {inside}"
                        );
                    }
                    _ => {}
                }
            }
        }
    }

    #[test]
    fn the_bsdfs_are_reciprocal() {
        for (name, m) in models() {
            for (a, b) in [(0.2f32, 1.1f32), (0.9, 0.3), (1.3, 0.6)] {
                let wo = direction(a, 0.3);
                let wi = direction(b, 2.5);
                let (f, g) = (m.eval(wo, wi), m.eval(wi, wo));
                assert!(
                    (f - g).abs().max_element() <= 1e-4 * f.max_element().max(1e-3),
                    "{name}: {f} vs {g}"
                );
                if let Glossy::Dielectric { ior, .. } = m {
                    // Across the interface, for directions the lobe
                    // refracts between (drawn from it), Veach's generalized
                    // reciprocity f(i→o) / η_o² = f(o→i) / η_i²: with o
                    // outside (η 1) and i inside, eval(o, i) · η² = eval(i, o).
                    let refracted = (0..1000u64)
                        .filter_map(|k| m.sample(wo, uniform3(k, 3)))
                        .find(|x| x.wi.z < 0.0)
                        .expect("a refraction");
                    let wi = refracted.wi;
                    let (f, g) = (m.eval(wo, wi).x, m.eval(wi, wo).x);
                    assert!(f > 0.0, "{name}: no transmission");
                    assert!((f * ior * ior - g).abs() <= 1e-3 * g, "{name}: {f}·η² vs {g}");
                }
            }
        }
    }

    /// Pearson's χ² of sampled directions against the pdf integrated over
    /// bins of (cosθ, φ) on the whole sphere, as Mitsuba's and pbrt's BSDF
    /// tests do; bins expecting fewer than 5 samples are pooled.
    #[test]
    fn sampling_follows_the_pdf_chi_square() {
        const CT: usize = 20;
        const PH: usize = 40;
        const N: u64 = 400_000;
        for (name, m) in models() {
            // Glass from inside too (θ > 90°: below the surface).
            let angles: &[f32] = match m {
                Glossy::Dielectric { .. } => &[10.0, 55.0, 85.0, 150.0],
                _ => &[10.0, 55.0, 85.0],
            };
            for &theta_deg in angles {
                let wo = direction(theta_deg.to_radians(), 0.7);
                let mut observed = vec![0.0f64; CT * PH];
                for i in 0..N {
                    let u = uniform3(i, 11);
                    if let Some(x) = m.sample(wo, u) {
                        let ct = ((x.wi.z.clamp(-1.0, 1.0) + 1.0) * 0.5 * CT as f32) as usize;
                        let ph =
                            (x.wi.y.atan2(x.wi.x).rem_euclid(2.0 * PI) / (2.0 * PI) * PH as f32) as usize;
                        observed[ct.min(CT - 1) * PH + ph.min(PH - 1)] += 1.0;
                    }
                }
                // The pdf integrated by the midpoint rule, 8 × 8 per bin (24 × 24 for narrow lobes)
                // (solid angle = d(cosθ) dφ).
                let sub = if m.alpha() < 0.1 { 48 } else { 16 };
                let mut expected = vec![0.0f64; CT * PH];
                for ct in 0..CT {
                    for ph in 0..PH {
                        let mut e = 0.0f64;
                        for a in 0..sub {
                            for b in 0..sub {
                                let z = -1.0 + 2.0 * (ct as f32 + (a as f32 + 0.5) / sub as f32) / CT as f32;
                                let phi = 2.0 * PI * (ph as f32 + (b as f32 + 0.5) / sub as f32) / PH as f32;
                                let r = (1.0 - z * z).max(0.0).sqrt();
                                let wi = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                                e += f64::from(m.pdf(wo, wi));
                            }
                        }
                        let d_omega = (2.0 / CT as f64) * (2.0 * std::f64::consts::PI / PH as f64);
                        expected[ct * PH + ph] = e / f64::from(sub * sub) * d_omega * N as f64;
                    }
                }
                if std::env::var("SIMPPM_CHI2_BINS").is_ok() {
                    let mut v: Vec<(f64, usize)> = observed
                        .iter()
                        .zip(&expected)
                        .enumerate()
                        .map(|(i, (o, e))| ((o - e) * (o - e) / e.max(1e-9), i))
                        .collect();
                    v.sort_by(|a, b| b.0.total_cmp(&a.0));
                    for (c, i) in v.iter().take(8) {
                        eprintln!(
                            "  bin ct {} ph {}: o {} e {:.1} ({c:.0})",
                            i / PH,
                            i % PH,
                            observed[*i],
                            expected[*i]
                        );
                    }
                }
                let mut chi2 = 0.0;
                let mut dof = 0usize;
                let (mut pool_o, mut pool_e) = (0.0, 0.0);
                for (o, e) in observed.iter().zip(&expected) {
                    if *e < 5.0 {
                        pool_o += o;
                        pool_e += e;
                    } else {
                        chi2 += (o - e) * (o - e) / e;
                        dof += 1;
                    }
                }
                if pool_e >= 5.0 {
                    chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                    dof += 1;
                }
                let dof = dof.saturating_sub(1).max(1) as f64;
                // Wilson–Hilferty: the χ² quantile at p = 1e-4 (z = 3.72),
                // loosened by 25% for the midpoint rule's error in bins where
                // a narrow lobe peaks.
                let h = 2.0 / (9.0 * dof);
                let critical = dof * (1.0 - h + 3.72 * h.sqrt()).powi(3) * 1.25;
                eprintln!("{name}, θo {theta_deg}°: χ² {chi2:.0}, dof {dof}, critical {critical:.0}");
                assert!(
                    chi2 < critical,
                    "{name}, θo {theta_deg}°: χ² {chi2:.0} > {critical:.0} (dof {dof})"
                );
            }
        }
    }

    #[test]
    fn complex_fresnel_meets_its_limits() {
        // Normal incidence: ((η−1)² + k²) / ((η+1)² + k²).
        let (eta, k) = (0.2f32, 3.9f32);
        let r0 = ((eta - 1.0).powi(2) + k * k) / ((eta + 1.0).powi(2) + k * k);
        assert!((fresnel_complex(1.0, eta, k) - r0).abs() < 1e-5);
        // k = 0 is the dielectric.
        for c in [1.0f32, 0.7, 0.3] {
            assert!((fresnel_complex(c, 1.5, 0.0) - fresnel_dielectric(c, 1.0, 1.5)).abs() < 1e-4);
        }
        // Grazing: 1.
        assert!(fresnel_complex(1e-4, eta, k) > 0.99);
    }
}
