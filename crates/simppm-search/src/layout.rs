//! Flat `#[repr(C)]` layouts of one pass's query locations and photons.
//!
//! These are the exact byte layouts the Vulkan search reads (std430 with every
//! `vec3` padded to 16 bytes), so they carry no renderer types: a query holds
//! the filter its radiance is multiplied by (path weight times the BRDF of its
//! diffuse surface), a photon its position, direction of arrival, surface
//! normal and flux.
//!
//! Whether a photon in range counts at a query is one rule, [`accepts`],
//! that every search form applies (see its documentation).

use bytemuck::{Pod, Zeroable};

/// One query location: a camera path's first non-specular hit.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Query {
    /// World-space position of the hit.
    pub position: [f32; 3],
    /// Index of the pixel the radiance is added to.
    pub pixel: u32,
    /// Shading normal on the front side of the surface. A photon whose
    /// direction of arrival lies behind it does not contribute (one-sided
    /// diffuse surfaces absorb light on their back).
    pub normal: [f32; 3],
    /// The most bounces a photon may have made before reaching this
    /// surface for the whole path to stay within the render's maximum
    /// depth (see [`Photon::depth`] and [`accepts`]).
    pub depth_limit: u32,
    /// Path weight times the surface's diffuse BRDF (`Kd / π`), per channel.
    pub filter: [f32; 3],
    /// Search radius of this query in scene units: photons strictly closer
    /// than this count ([`in_range`]), and the density estimate divides by
    /// `π radius²` ([`crate::kernel_normalization`]). Queries of one pass may
    /// have different radii; a search grows a query set's box by the
    /// largest radius in it.
    pub radius: f32,
}

/// One photon: a light path's hit on a non-specular surface.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Photon {
    /// World-space position of the hit.
    pub position: [f32; 3],
    /// Shading normal of the surface the photon landed on (front side),
    /// octahedral in two 16-bit fixed-point halves ([`encode_normal`]).
    pub normal: u32,
    /// Unit direction towards where the photon came from (ωp, pointing away
    /// from the surface).
    pub direction: [f32; 3],
    /// Reserved, zero.
    pub _pad1: u32,
    /// Flux carried, per channel (watts in scene units).
    pub flux: [f32; 3],
    /// Bounces (scattering events, specular ones included) between the
    /// light and this surface: 0 for a photon straight from the light.
    pub depth: u32,
}

const _: () = assert!(std::mem::size_of::<Query>() == 48);
const _: () = assert!(std::mem::size_of::<Photon>() == 48);
const _: () = assert!(std::mem::align_of::<Query>() == 4);
const _: () = assert!(std::mem::align_of::<Photon>() == 4);

impl Query {
    /// A query at `position` with the given normal, pixel, filter and search
    /// radius, that accepts photons of any depth.
    pub fn new(position: [f32; 3], normal: [f32; 3], pixel: u32, filter: [f32; 3], radius: f32) -> Self {
        Self {
            position,
            pixel,
            normal,
            depth_limit: u32::MAX,
            filter,
            radius,
        }
    }

    /// The query with its search radius set.
    pub fn with_radius(self, radius: f32) -> Self {
        Self { radius, ..self }
    }

    /// Its squared search radius, `radius · radius` in f32, as every search
    /// form (and the radiance kernel) computes it.
    #[inline(always)]
    pub fn radius_squared(&self) -> f32 {
        self.radius * self.radius
    }

    /// The query with its photon depth limit set.
    pub fn with_depth_limit(self, depth_limit: u32) -> Self {
        Self { depth_limit, ..self }
    }
}

impl Photon {
    /// A photon at `position` on a surface of normal `normal` (unit, front
    /// side) that arrived from `direction` carrying `flux`, after `depth`
    /// bounces.
    pub fn new(
        position: [f32; 3],
        normal: [f32; 3],
        direction: [f32; 3],
        flux: [f32; 3],
        depth: u32,
    ) -> Self {
        Self {
            position,
            normal: encode_normal(normal),
            direction,
            _pad1: 0,
            flux,
            depth,
        }
    }

    /// A photon whose normal is its direction of arrival (tests and
    /// synthetic clouds: it is accepted by every query that it faces within
    /// 60°), straight from the light.
    pub fn facing(position: [f32; 3], direction: [f32; 3], flux: [f32; 3]) -> Self {
        Self::new(position, direction, direction, flux, 0)
    }
}

/// Squared distance between two points.
#[inline(always)]
pub fn distance_squared(a: [f32; 3], b: [f32; 3]) -> f32 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

/// Whether photon `p` is in range of query `q`: inside the open ball of the
/// query's own radius (`|p − q|² < r_q²`, [`Query::radius_squared`]). The
/// search's pair counts count these; whether the photon's flux counts is
/// [`accepts`].
#[inline(always)]
pub fn in_range(q: &Query, p: &Photon) -> bool {
    distance_squared(q.position, p.position) < q.radius_squared()
}

/// The squared cosine of the widest angle between a query's normal and a
/// photon's surface normal at which the photon still counts (60°).
pub const NORMAL_COS2_MIN: f32 = 0.25;

/// Encodes a unit normal octahedrally into two 16-bit fixed-point halves
/// (low half x, high half y, each `round(v · 32768)` clamped to ±32767).
/// [`decode_normal`] inverts it to within 2^-15 per component, with no
/// rounding of its own: the decoded components are exact multiples of
/// 2^-15, so every search form (and the GPU) decodes the same bits.
pub fn encode_normal(n: [f32; 3]) -> u32 {
    let l1 = n[0].abs() + n[1].abs() + n[2].abs();
    if !(l1 > 0.0 && l1.is_finite()) {
        return 0;
    }
    let (mut x, mut y) = (n[0] / l1, n[1] / l1);
    if n[2] < 0.0 {
        let sx = if x >= 0.0 { 1.0 } else { -1.0 };
        let sy = if y >= 0.0 { 1.0 } else { -1.0 };
        (x, y) = ((1.0 - y.abs()) * sx, (1.0 - x.abs()) * sy);
    }
    let q = |v: f32| ((v * 32768.0).round().clamp(-32767.0, 32767.0) as i32 as i16) as u16 as u32;
    q(x) | (q(y) << 16)
}

/// Decodes [`encode_normal`]: a vector of length about 1 (not normalised;
/// [`accepts`] compares squares so that no square root enters the rule).
/// `bfs_radiance.comp` does the same arithmetic.
#[inline(always)]
pub fn decode_normal(bits: u32) -> [f32; 3] {
    let x = f32::from(bits as u16 as i16) * (1.0 / 32768.0);
    let y = f32::from((bits >> 16) as u16 as i16) * (1.0 / 32768.0);
    let z = 1.0 - x.abs() - y.abs();
    if z < 0.0 {
        let sx = if x >= 0.0 { 1.0 } else { -1.0 };
        let sy = if y >= 0.0 { 1.0 } else { -1.0 };
        [(1.0 - y.abs()) * sx, (1.0 - x.abs()) * sy, z]
    } else {
        [x, y, z]
    }
}

/// Whether a photon in range counts at a query, from its parts: the query's
/// normal `qn` and depth limit, the photon's direction of arrival `dir`,
/// decoded surface normal `pn` and depth. Three conditions, all needed:
///
/// 1. It arrives on the front of the query's surface (`qn · ωp > 0`):
///    one-sided diffuse surfaces absorb light on their back.
/// 2. It landed on a surface facing the same way within 60°
///    (`qn · np > 0` and `(qn · np)² > ¼ |np|²`): a query on one face of a
///    box does not gather the photons of the face that meets it at the edge,
///    which made convex edges glow (the error falls only like r there) and
///    let a wall's photons light the ceiling at a corner. 60° rejects every
///    crease sharper than that and keeps every photon of a curved surface
///    whose radius of curvature exceeds the gather radius (the normals of
///    such a surface differ by less than r/R radians within the radius).
/// 3. The whole path stays within the maximum depth: `depth ≤ depth_limit`.
///
/// Plain products and sums in a fixed order (no fused multiply-add, no
/// square root), so the GPU kernel evaluates the same bits.
#[inline(always)]
pub fn accepts_parts(qn: [f32; 3], depth_limit: u32, dir: [f32; 3], pn: [f32; 3], depth: u32) -> bool {
    let facing = qn[0] * dir[0] + qn[1] * dir[1] + qn[2] * dir[2];
    let c = qn[0] * pn[0] + qn[1] * pn[1] + qn[2] * pn[2];
    let nn = pn[0] * pn[0] + pn[1] * pn[1] + pn[2] * pn[2];
    (facing > 0.0) & (c > 0.0) & (c * c > NORMAL_COS2_MIN * nn) & (depth <= depth_limit)
}

/// Whether photon `p`, already known to be in range, counts at query `q`
/// (see [`accepts_parts`]).
#[inline(always)]
pub fn accepts(q: &Query, p: &Photon) -> bool {
    accepts_parts(
        q.normal,
        q.depth_limit,
        p.direction,
        decode_normal(p.normal),
        p.depth,
    )
}
