//! A loaded scene, ready to trace: its triangles, materials, textures,
//! lights and camera, and the ray queries the integrators ask of it.

use crate::geometry::bvh::{Bvh, Hit};
use crate::geometry::hit::{SurfaceHit, Triangle};
use crate::lights::delta::DeltaLight;
use crate::lights::environment::Environment;
use crate::materials::material::{Material, Surface};
use crate::materials::microfacet::Glossy;
use crate::sampling::Distribution;
use crate::scene::camera::Camera;
use crate::scene::texture::Texture;
use glam::{Vec2, Vec3};
use std::path::PathBuf;

/// A loaded scene, ready to trace.
#[derive(Debug)]
pub struct Scene {
    /// Where it came from (for messages).
    pub source: String,
    /// Triangles in OBJ order (degenerate ones dropped).
    pub triangles: Vec<Triangle>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Textures, indexed by [`Material::kd_map`].
    pub textures: Vec<Texture>,
    /// The camera.
    pub camera: Camera,
    /// Radiance of rays that leave the scene (seen directly or through
    /// specular bounces; it does not light the scene).
    pub background: Vec3,
    /// Emissive triangles.
    pub lights: Vec<u32>,
    /// Point, spot and directional lights (from the scene file).
    pub delta_lights: Vec<DeltaLight>,
    /// Light from infinitely far away (from the scene file).
    pub environment: Option<Environment>,
    /// Light choice, proportional to emitted power: the emissive triangles
    /// in [`Scene::lights`] order, then the [`Scene::delta_lights`], then
    /// the [`Scene::environment`].
    pub light_distribution: Distribution,
    /// The lower corner of the geometry's bounding box.
    pub bounds_min: Vec3,
    /// The upper corner of the geometry's bounding box.
    pub bounds_max: Vec3,
    /// Warnings gathered while loading (ignored MTL keys, dropped triangles).
    pub warnings: Vec<String>,
    /// FNV-1a hash of every byte the scene was loaded from (TOML, OBJ, MTL):
    /// render states record it so a state is never resumed on another scene.
    pub content_hash: u64,
    /// The files it was loaded from (TOML, OBJ, MTL; none for a built-in
    /// scene): no command may write over them.
    pub files: Vec<PathBuf>,
    pub(crate) epsilon: f32,
    pub(crate) bvh: Bvh,
}

impl Scene {
    /// Radiance seen along a ray leaving the scene in direction `d`: the
    /// background or the environment.
    pub fn escaped(&self, d: Vec3) -> Vec3 {
        match &self.environment {
            Some(e) => e.radiance(d),
            None => self.background,
        }
    }

    /// Length of the bounding box diagonal.
    pub fn diagonal(&self) -> f32 {
        (self.bounds_max - self.bounds_min).length()
    }

    /// The closest surface hit along the ray, if any.
    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<SurfaceHit> {
        let hit = self
            .bvh
            .intersect(origin, dir, self.ray_epsilon(origin), f32::INFINITY)?;
        Some(self.surface_hit(origin, dir, &hit))
    }

    /// The closest surface hit along the ray within `t_max`, if any.
    pub fn intersect_within(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<SurfaceHit> {
        let hit = self.bvh.intersect(origin, dir, self.ray_epsilon(origin), t_max)?;
        Some(self.surface_hit(origin, dir, &hit))
    }

    /// Whether the segment from `a` to `b` is blocked.
    pub fn occluded(&self, a: Vec3, b: Vec3) -> bool {
        let d = b - a;
        let len = d.length();
        let eps = self.ray_epsilon(a);
        self.bvh
            .occluded(a, d / len, eps, len - eps.max(self.ray_epsilon(b)))
    }

    /// Offset along rays that keeps them from hitting the surface they leave.
    /// A fixed part from the scene size plus a few ulps of the coordinate.
    #[inline]
    pub fn ray_epsilon(&self, p: Vec3) -> f32 {
        self.epsilon + p.abs().max_element() * 4e-6
    }

    fn surface_hit(&self, origin: Vec3, dir: Vec3, hit: &Hit) -> SurfaceHit {
        let tri = &self.triangles[hit.triangle as usize];
        let ng = tri.normal;
        let front = dir.dot(ng) < 0.0;
        let ns = match tri.vertex_normals {
            Some(n) => {
                let s = (n[0] * (1.0 - hit.u - hit.v) + n[1] * hit.u + n[2] * hit.v).normalize_or_zero();
                if s.dot(ng) > 0.0 {
                    s
                } else {
                    ng
                }
            }
            None => ng,
        };
        let uv = match tri.uvs {
            Some(uv) => uv[0] * (1.0 - hit.u - hit.v) + uv[1] * hit.u + uv[2] * hit.v,
            None => Vec2::ZERO,
        };
        let color = match tri.colors {
            Some(c) => c[0] * (1.0 - hit.u - hit.v) + c[1] * hit.u + c[2] * hit.v,
            None => Vec3::ONE,
        };
        SurfaceHit {
            position: origin + dir * hit.t,
            geometric_normal: ng,
            shading_normal: ns,
            front,
            material: tri.material,
            triangle: hit.triangle,
            uv,
            color,
            t: hit.t,
        }
    }

    /// A metal's colour at a hit: its texture there (a glTF base colour
    /// texture on a metal), else white, times the vertex colour; it
    /// multiplies `ks`.
    #[inline]
    pub fn specular_tint(&self, hit: &SurfaceHit) -> Vec3 {
        let m = &self.materials[hit.material as usize];
        match (m.kd_map, m.surface) {
            (Some(t), Surface::Mirror | Surface::Glossy(Glossy::Conductor { .. })) => {
                self.textures[t as usize].sample(hit.uv) * hit.color
            }
            (None, Surface::Mirror | Surface::Glossy(Glossy::Conductor { .. })) => hit.color,
            _ => Vec3::ONE,
        }
    }

    /// The diffuse reflectance at a hit: the material's `kd`, or its
    /// texture looked up at the hit's coordinates, times the vertex colour
    /// (white, an exact 1, where the mesh has none).
    #[inline]
    pub fn reflectance(&self, hit: &SurfaceHit) -> Vec3 {
        let m = &self.materials[hit.material as usize];
        let kd = match m.kd_map {
            Some(t) => m.kd * self.textures[t as usize].sample(hit.uv),
            None => m.kd,
        };
        kd * hit.color
    }

    /// Total area of diffuse triangles that reflect light.
    pub fn diffuse_area(&self) -> f32 {
        self.triangles
            .iter()
            .filter(|t| {
                let m = &self.materials[t.material as usize];
                m.stores_photons()
            })
            .map(|t| t.area)
            .sum()
    }

    /// Number of BVH nodes.
    pub fn bvh_nodes(&self) -> usize {
        self.bvh.node_count()
    }
}
