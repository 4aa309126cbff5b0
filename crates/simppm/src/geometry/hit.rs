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
    /// Ray distance.
    pub t: f32,
}
