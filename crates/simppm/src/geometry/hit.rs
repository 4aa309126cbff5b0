//! Triangles as the renderer shades them, and the surface point a ray hits.

use glam::{Vec2, Vec3};

/// One triangle's shading data.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    /// Vertices, counter-clockwise seen from the front.
    pub vertices: [Vec3; 3],
    /// Unit geometric normal (front side).
    pub normal: Vec3,
    /// Unit vertex normals, if the OBJ has them.
    pub vertex_normals: Option<[Vec3; 3]>,
    /// Image-space texture coordinates of the vertices ([`crate::scene::texture`]),
    /// if the mesh has them.
    pub uvs: Option<[Vec2; 3]>,
    /// Linear colours of the vertices that multiply the material's base
    /// colour (a glTF's `COLOR_0`), if the mesh has them.
    pub colors: Option<[Vec3; 3]>,
    /// Index into [`crate::scene::Scene::materials`].
    pub material: u32,
    /// Area.
    pub area: f32,
}

/// A surface point hit by a ray.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Position.
    pub position: Vec3,
    /// Geometric normal, front side.
    pub geometric_normal: Vec3,
    /// Shading normal, on the same side as the geometric normal.
    pub shading_normal: Vec3,
    /// Whether the ray arrived on the front side.
    pub front: bool,
    /// Material index.
    pub material: u32,
    /// Triangle index (into [`crate::scene::Scene::triangles`]).
    pub triangle: u32,
    /// Image-space texture coordinates (zero where the mesh has none).
    pub uv: Vec2,
    /// The vertex colour there ([`Triangle::colors`] interpolated; white
    /// where the mesh has none).
    pub color: Vec3,
    /// Ray distance.
    pub t: f32,
}

/// Whether world directions `wo` and `wi` lie on the same sides of the
/// geometric surface as the shading frame says (both above or both below
/// for a reflection, opposite for a transmission).
#[inline]
pub fn consistent(hit: &SurfaceHit, wo: Vec3, wi: Vec3) -> bool {
    let ng = hit.geometric_normal;
    let ns = hit.shading_normal;
    let geometric = wo.dot(ng) * wi.dot(ng);
    let shading = wo.dot(ns) * wi.dot(ns);
    geometric * shading > 0.0
}

/// The normal about which light samples at a glossy vertex are drawn: the
/// shading normal turned to `wo`'s side.
#[inline]
pub fn sampling_normal(hit: &SurfaceHit, wo: Vec3) -> Vec3 {
    if wo.dot(hit.shading_normal) >= 0.0 {
        hit.shading_normal
    } else {
        -hit.shading_normal
    }
}
