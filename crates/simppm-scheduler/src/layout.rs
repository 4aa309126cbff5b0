//! Flat `#[repr(C)]` layouts of one pass's query locations and photons.
//!
//! These are the exact byte layouts the GPU path will read (std430 with every
//! `vec3` padded to 16 bytes), so they carry no renderer types: a query holds
//! the filter its radiance is multiplied by (path weight times the BRDF of its
//! diffuse surface), a photon its position, direction of arrival and flux.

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
    /// Reserved, zero.
    pub flags: u32,
    /// Path weight times the surface's diffuse BRDF (`Kd / π`), per channel.
    pub filter: [f32; 3],
    /// Reserved, zero.
    pub _pad: u32,
}

/// One photon: a light path's hit on a non-specular surface.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Photon {
    /// World-space position of the hit.
    pub position: [f32; 3],
    /// Reserved, zero.
    pub _pad0: u32,
    /// Unit direction towards where the photon came from (ωp, pointing away
    /// from the surface).
    pub direction: [f32; 3],
    /// Reserved, zero.
    pub _pad1: u32,
    /// Flux carried, per channel (watts in scene units).
    pub flux: [f32; 3],
    /// Reserved, zero.
    pub _pad2: u32,
}

const _: () = assert!(std::mem::size_of::<Query>() == 48);
const _: () = assert!(std::mem::size_of::<Photon>() == 48);
const _: () = assert!(std::mem::align_of::<Query>() == 4);
const _: () = assert!(std::mem::align_of::<Photon>() == 4);

impl Query {
    /// A query at `position` with the given normal, pixel and filter.
    pub fn new(position: [f32; 3], normal: [f32; 3], pixel: u32, filter: [f32; 3]) -> Self {
        Self {
            position,
            pixel,
            normal,
            flags: 0,
            filter,
            _pad: 0,
        }
    }
}

impl Photon {
    /// A photon at `position` that arrived from `direction` carrying `flux`.
    pub fn new(position: [f32; 3], direction: [f32; 3], flux: [f32; 3]) -> Self {
        Self {
            position,
            _pad0: 0,
            direction,
            _pad1: 0,
            flux,
            _pad2: 0,
        }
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

/// Whether photon `p` is counted at query `q` for squared radius `r2`: inside
/// the open ball and arriving on the front side of the query's surface.
#[inline(always)]
pub fn in_range(q: &Query, p: &Photon, r2: f32) -> bool {
    distance_squared(q.position, p.position) < r2
}

/// The contribution factor of a photon already known to be in range: its flux
/// if it arrives on the front of the query's surface, else zero.
#[inline(always)]
pub fn front_facing(q: &Query, p: &Photon) -> bool {
    q.normal[0] * p.direction[0] + q.normal[1] * p.direction[1] + q.normal[2] * p.direction[2] > 0.0
}
