//! What a glossy query location needs to weigh each photon by its BSDF, as
//! a flat record of [`WORDS`] words that the Vulkan radiance kernel reads
//! (`glsl/bfs_radiance.comp`, binding 9) and the CPU searches use alike.
//!
//! [`Lobe::eval`] is GGX (Trowbridge–Reitz) with Smith's height-correlated
//! masking–shadowing, the model of the renderer's `microfacet` module,
//! written as a kernel twin: scalar operations in a fixed order that the
//! GLSL repeats with `precise` (no fused multiply–add, no reassociation),
//! divisions and square roots spelled out rather than `normalize`. On a
//! driver whose division and square root are correctly rounded (lavapipe)
//! the kernel's sums equal the CPU's bit for bit; on a GPU whose are not
//! (GLSL allows 2.5 ulp for division) they agree within rounding.

use crate::layout::{decode_normal, Photon, Query, NORMAL_COS2_MIN};
use bytemuck::{Pod, Zeroable};

/// Words of one record.
pub const WORDS: usize = 20;

/// [`Lobe::kind`] values (`LOBE_*` in the kernel).
pub mod kind {
    /// A rough metal, Schlick's Fresnel from the reflectance `a` at normal
    /// incidence.
    pub const SCHLICK: u32 = 1;
    /// A rough metal, the exact Fresnel of the complex index `a + i·c`.
    pub const COMPLEX: u32 = 2;
    /// A rough dielectric reflector of index `a[0]` seen from outside (a
    /// coat on its own), reflection only.
    pub const COAT: u32 = 3;
    /// Rough glass of index `a[0]` on the side the normal points away from:
    /// reflection and transmission.
    pub const DIELECTRIC: u32 = 4;
    /// A Lambertian base `a` under a rough coat of index `c[0]`, one-sided.
    pub const PLASTIC: u32 = 5;
}

/// One glossy query location's BSDF: its shading frame, the direction
/// towards the camera in that frame, the GGX width and the surface's
/// parameters ([`kind`] says what `a` and `c` hold).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Lobe {
    /// Tangent (world, unit).
    pub t: [f32; 3],
    /// Bitangent (world, unit).
    pub b: [f32; 3],
    /// Shading normal (world, unit): the frame's `z`.
    pub n: [f32; 3],
    /// Unit direction towards the camera, in the frame.
    pub wo: [f32; 3],
    /// GGX width (roughness²).
    pub alpha: f32,
    /// One of [`kind`].
    pub kind: u32,
    /// First parameter triple.
    pub a: [f32; 3],
    /// Second parameter triple.
    pub c: [f32; 3],
}

const _: () = assert!(std::mem::size_of::<Lobe>() == 4 * WORDS);

/// π as f32 (the kernel spells it by its bits, 0x40490FDB).
const PI: f32 = std::f32::consts::PI;

#[inline(always)]
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `v / |v|` (zero length gives NaNs, which every caller rules out).
#[inline(always)]
fn unit(v: [f32; 3]) -> [f32; 3] {
    let len = dot(v, v).sqrt();
    [v[0] / len, v[1] / len, v[2] / len]
}

/// GGX normal density of unit `h` (projected).
#[inline(always)]
fn ggx_d(alpha: f32, hz: f32) -> f32 {
    if hz <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let t = hz * hz * (a2 - 1.0) + 1.0;
    a2 / (PI * t * t)
}

/// Smith's Λ of a direction whose `z²` is `c2 > 0`.
#[inline(always)]
fn lambda(alpha: f32, c2: f32) -> f32 {
    let s2 = (1.0 - c2).max(0.0);
    let a2t2 = alpha * alpha * s2 / c2;
    0.5 * ((1.0 + a2t2).sqrt() - 1.0)
}

/// Height-correlated masking–shadowing; 0 at grazing directions.
#[inline(always)]
fn ggx_g2(alpha: f32, oz: f32, iz: f32) -> f32 {
    let (co, ci) = (oz * oz, iz * iz);
    if co <= 0.0 || ci <= 0.0 {
        return 0.0;
    }
    1.0 / (1.0 + lambda(alpha, co) + lambda(alpha, ci))
}

/// Unpolarised Fresnel reflectance of a dielectric interface from index
/// `eta_i` (the side of cosine `c`) into `eta_t`; 1 beyond the critical
/// angle.
#[inline(always)]
fn fresnel_dielectric(c: f32, eta_i: f32, eta_t: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    let eta = eta_i / eta_t;
    let sin2_t = eta * eta * (1.0 - c * c).max(0.0);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta_i * c - eta_t * cos_t) / (eta_i * c + eta_t * cos_t);
    let rp = (eta_t * c - eta_i * cos_t) / (eta_t * c + eta_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Unpolarised Fresnel reflectance from a dielectric of index 1 into a
/// conductor `eta + ik` at incidence cosine `c` (clamped to 0..1; Born &
/// Wolf's closed form with a² + b² = |n̂² − sin²θ|). The renderer's
/// `microfacet` model uses this one too.
#[inline(always)]
pub fn fresnel_complex(c: f32, eta: f32, k: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    let c2 = c * c;
    let s2 = 1.0 - c2;
    let t0 = eta * eta - k * k - s2;
    let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
    let a = (0.5 * (a2b2 + t0)).max(0.0).sqrt();
    let t1 = a2b2 + c2;
    let t2 = 2.0 * c * a;
    let rs = (t1 - t2) / (t1 + t2);
    let t3 = c2 * a2b2 + s2 * s2;
    let t4 = t2 * s2;
    let rp = rs * (t3 - t4) / (t3 + t4);
    0.5 * (rs + rp)
}

/// `D · G2 / (4 |cos θo| |cos θi|)` of the reflection half vector, with
/// both directions above the surface; `h` is returned for Fresnel.
#[inline(always)]
fn reflection(alpha: f32, wo: [f32; 3], wi: [f32; 3]) -> ([f32; 3], f32) {
    let h = unit([wo[0] + wi[0], wo[1] + wi[1], wo[2] + wi[2]]);
    let v = ggx_d(alpha, h[2]) * ggx_g2(alpha, wo[2], wi[2]) / (4.0 * wo[2] * wi[2]);
    (h, v)
}

impl Lobe {
    /// The world direction `w` in the frame.
    #[inline(always)]
    pub fn to_local(&self, w: [f32; 3]) -> [f32; 3] {
        [dot(w, self.t), dot(w, self.b), dot(w, self.n)]
    }

    /// `f(ωo, ωi)` for light arriving from world direction `dir` (unit,
    /// pointing away from the surface): the camera's BSDF, refraction into
    /// the denser side scaled by `(η_o/η_i)²` as in the renderer.
    pub fn eval(&self, dir: [f32; 3]) -> [f32; 3] {
        let wi = self.to_local(dir);
        let wo = self.wo;
        match self.kind {
            kind::SCHLICK | kind::COMPLEX | kind::COAT => {
                if wo[2] * wi[2] <= 0.0 {
                    return [0.0; 3];
                }
                // Two-sided: the frame turned so that both are above.
                let s = if wo[2] > 0.0 { 1.0 } else { -1.0 };
                let wo = [wo[0] * s, wo[1] * s, wo[2] * s];
                let wi = [wi[0] * s, wi[1] * s, wi[2] * s];
                let (h, v) = reflection(self.alpha, wo, wi);
                let oh = dot(wo, h);
                let f = match self.kind {
                    kind::SCHLICK => {
                        let m = 1.0 - oh.clamp(0.0, 1.0);
                        let m2 = m * m;
                        let m5 = m2 * m2 * m;
                        let a = self.a;
                        [
                            a[0] + (1.0 - a[0]) * m5,
                            a[1] + (1.0 - a[1]) * m5,
                            a[2] + (1.0 - a[2]) * m5,
                        ]
                    }
                    kind::COMPLEX => {
                        let (a, c) = (self.a, self.c);
                        [
                            fresnel_complex(oh, a[0], c[0]),
                            fresnel_complex(oh, a[1], c[1]),
                            fresnel_complex(oh, a[2], c[2]),
                        ]
                    }
                    _ => [fresnel_dielectric(oh, 1.0, self.a[0]); 3],
                };
                [f[0] * v, f[1] * v, f[2] * v]
            }
            kind::DIELECTRIC => {
                if wo[2] == 0.0 || wi[2] == 0.0 {
                    return [0.0; 3];
                }
                let ior = self.a[0];
                let s = if wo[2] > 0.0 { 1.0 } else { -1.0 };
                let wo = [wo[0] * s, wo[1] * s, wo[2] * s];
                let wi = [wi[0] * s, wi[1] * s, wi[2] * s];
                let (eta_o, eta_i) = if s > 0.0 { (1.0, ior) } else { (ior, 1.0) };
                if wi[2] > 0.0 {
                    let (h, v) = reflection(self.alpha, wo, wi);
                    return [fresnel_dielectric(dot(wo, h), eta_o, eta_i) * v; 3];
                }
                // The microfacet normal that refracts wi into wo, on wo's side.
                let g = [
                    -(wo[0] * eta_o + wi[0] * eta_i),
                    -(wo[1] * eta_o + wi[1] * eta_i),
                    -(wo[2] * eta_o + wi[2] * eta_i),
                ];
                let len = dot(g, g).sqrt();
                if len.is_nan() || len <= 0.0 {
                    return [0.0; 3];
                }
                let mut h = [g[0] / len, g[1] / len, g[2] / len];
                if g[2] < 0.0 {
                    h = [-h[0], -h[1], -h[2]];
                }
                let (oh, ih) = (dot(wo, h), dot(wi, h));
                if !(oh > 0.0 && ih < 0.0) {
                    return [0.0; 3];
                }
                let f = fresnel_dielectric(oh, eta_o, eta_i);
                let den = eta_i * ih + eta_o * oh;
                let num = (ih * oh).abs()
                    * eta_o
                    * eta_o
                    * (1.0 - f)
                    * ggx_g2(self.alpha, wo[2], wi[2])
                    * ggx_d(self.alpha, h[2]);
                [num / ((wo[2] * wi[2]).abs() * den * den); 3]
            }
            kind::PLASTIC => {
                if wo[2] <= 0.0 || wi[2] <= 0.0 {
                    return [0.0; 3];
                }
                let ior = self.c[0];
                let (h, v) = reflection(self.alpha, wo, wi);
                let spec = fresnel_dielectric(dot(wo, h), 1.0, ior) * v;
                let diffuse = (1.0 - fresnel_dielectric(wo[2], 1.0, ior))
                    * (1.0 - fresnel_dielectric(wi[2], 1.0, ior))
                    / PI;
                let kd = self.a;
                [
                    spec + kd[0] * diffuse,
                    spec + kd[1] * diffuse,
                    spec + kd[2] * diffuse,
                ]
            }
            _ => [0.0; 3],
        }
    }

    /// What photon `p` (in range) adds at the glossy query `q` of this lobe:
    /// `f(ωo, ωp) · φp` when it landed on a surface whose normal agrees with
    /// the query's within the acceptance rule's 60° and within its depth
    /// limit, else zero. Unlike [`crate::accepts`] there is no facing test:
    /// the BSDF decides which side counts (glass transmits).
    pub fn weight(&self, q: &Query, p: &Photon) -> [f32; 3] {
        if accepts_glossy(q.normal, q.depth_limit, decode_normal(p.normal), p.depth) {
            let f = self.eval(p.direction);
            [p.flux[0] * f[0], p.flux[1] * f[1], p.flux[2] * f[2]]
        } else {
            [0.0; 3]
        }
    }
}

/// The records as the words a device buffer holds.
pub fn words(lobes: &[Lobe]) -> &[u32] {
    bytemuck::cast_slice(lobes)
}

/// [`crate::accepts_parts`] less its facing test: the rule at glossy query
/// locations (query normal `qn`, its depth limit, the photon's decoded
/// surface normal `pn` and its depth).
#[inline(always)]
pub fn accepts_glossy(qn: [f32; 3], depth_limit: u32, pn: [f32; 3], depth: u32) -> bool {
    let c = dot(qn, pn);
    let nn = dot(pn, pn);
    (c > 0.0) & (c * c > NORMAL_COS2_MIN * nn) & (depth <= depth_limit)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lobe(kind: u32, alpha: f32, wo: [f32; 3]) -> Lobe {
        Lobe {
            t: [1.0, 0.0, 0.0],
            b: [0.0, 1.0, 0.0],
            n: [0.0, 0.0, 1.0],
            wo,
            alpha,
            kind,
            a: [1.5, 1.5, 1.5],
            c: [1.5, 1.5, 1.5],
        }
    }

    /// A mirror-like lobe peaks at the mirror direction, and the
    /// acceptance at glossy queries ignores which side a photon arrives
    /// from (glass transmits) but keeps the normal and depth rules.
    #[test]
    fn peaks_at_the_mirror_direction_and_transmits_through_glass() {
        let s = 0.5f32.sqrt();
        let wo = [s, 0.0, s];
        let l = lobe(kind::SCHLICK, 0.1, wo);
        let mirror = l.eval([-s, 0.0, s])[0];
        let off = l.eval([0.0, s, s])[0];
        assert!(mirror > 10.0 * off && off > 0.0, "{mirror} {off}");
        assert_eq!(l.eval([-s, 0.0, -s]), [0.0; 3], "metal does not transmit");
        let glass = lobe(kind::DIELECTRIC, 0.3, [0.0, 0.0, 1.0]);
        assert!(glass.eval([0.0, 0.0, -1.0])[0] > 0.0, "glass transmits");
        assert!(accepts_glossy([0.0, 0.0, 1.0], 3, [0.0, 0.0, 1.0], 3));
        assert!(!accepts_glossy([0.0, 0.0, 1.0], 3, [0.0, 0.0, 1.0], 4));
        assert!(!accepts_glossy([0.0, 0.0, 1.0], 3, [1.0, 0.0, 0.0], 0));
    }
}
