//! Scenes: a TOML description naming an OBJ (with its MTL) and a camera, or
//! a bare OBJ framed by a default camera, or the embedded Cornell box.

use crate::bvh::{Bvh, Hit};
use crate::camera::Camera;
use crate::environment::Environment;
use crate::error::{Error, Result};
use crate::light::DeltaLight;
use crate::material::{Material, Surface};
use crate::microfacet::{ConductorFresnel, Glossy};
use crate::sampling::Distribution;
use crate::texture::{Texture, Wrap};
use crate::wavefront;
use glam::{Vec2, Vec3};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Largest image side accepted.
pub const MAX_RESOLUTION: u32 = 16384;

/// The embedded default scene.
/// The scenes built into the binary: (name, TOML, OBJ, MTL).
const BUILTIN: [(&str, &str, &str, &str); 3] = [
    (
        "cornell-box",
        include_str!("../../../scenes/cornell-box/cornell-box.toml"),
        include_str!("../../../scenes/cornell-box/cornell-box.obj"),
        include_str!("../../../scenes/cornell-box/cornell-box.mtl"),
    ),
    (
        "cornell-glass",
        include_str!("../../../scenes/cornell-glass/cornell-glass.toml"),
        include_str!("../../../scenes/cornell-glass/cornell-glass.obj"),
        include_str!("../../../scenes/cornell-glass/cornell-glass.mtl"),
    ),
    (
        "spot-room",
        include_str!("../../../scenes/spot-room/spot-room.toml"),
        include_str!("../../../scenes/spot-room/spot-room.obj"),
        include_str!("../../../scenes/spot-room/spot-room.mtl"),
    ),
];

/// Names of the built-in scenes (the first is the default).
pub const BUILTIN_SCENES: [&str; 3] = [BUILTIN[0].0, BUILTIN[1].0, BUILTIN[2].0];

/// The `[camera]` table of a scene file; every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraDescription {
    eye: Option<[f32; 3]>,
    look_at: Option<[f32; 3]>,
    up: Option<[f32; 3]>,
    fov_y_deg: Option<f32>,
    resolution: Option<[u32; 2]>,
    background: Option<[f32; 3]>,
}

impl CameraDescription {
    /// These keys, and `other`'s where these are missing.
    fn or(self, other: Self) -> Self {
        Self {
            eye: self.eye.or(other.eye),
            look_at: self.look_at.or(other.look_at),
            up: self.up.or(other.up),
            fov_y_deg: self.fov_y_deg.or(other.fov_y_deg),
            resolution: self.resolution.or(other.resolution),
            background: self.background.or(other.background),
        }
    }
}

/// A scene file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneDescription {
    obj: PathBuf,
    #[serde(default)]
    camera: CameraDescription,
    /// Lights without area (`[[light]]` tables).
    #[serde(default)]
    light: Vec<LightDescription>,
    /// Light from infinitely far away.
    environment: Option<EnvironmentDescription>,
    /// Materials of the OBJ/MTL or glTF made glossy (`[[material]]`).
    #[serde(default)]
    material: Vec<MaterialDescription>,
}

/// A `[[material]]` table: replaces how a named material of the mesh
/// scatters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialDescription {
    /// The material's name in the MTL or glTF.
    name: String,
    /// `diffuse`, `plastic`, `metal`, `mirror` or `glass`.
    #[serde(rename = "type")]
    kind: String,
    /// Reflectance (diffuse, plastic), reflectance at normal incidence
    /// (metal, mirror) or transmission filter (glass).
    color: Option<[f32; 3]>,
    /// A metal's complex index preset (`gold`, `silver`, `copper`,
    /// `aluminium`), instead of `color`.
    metal: Option<String>,
    /// glTF-style roughness in [0, 1] (GGX α = roughness²).
    roughness: Option<f32>,
    /// Index of refraction (glass; a plastic's coat).
    ior: Option<f32>,
}

/// The `[environment]` table: a constant colour or an equirectangular map.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentDescription {
    /// Constant radiance.
    color: Option<[f32; 3]>,
    /// An equirectangular EXR (relative to the scene file).
    map: Option<PathBuf>,
    /// Multiplies the colour or the map (default 1).
    scale: Option<f32>,
    /// Turns the map about +y (degrees, default 0).
    rotation_deg: Option<f32>,
}

/// A `[[light]]` table: a point, spot or directional light (also what a
/// glTF's `KHR_lights_punctual` lights become).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LightDescription {
    /// `point`, `spot` or `directional`.
    #[serde(rename = "type")]
    pub(crate) kind: String,
    /// Where (point and spot).
    pub(crate) position: Option<[f32; 3]>,
    /// Where it shines (spot: the cone's axis; directional: the direction
    /// the light travels).
    pub(crate) direction: Option<[f32; 3]>,
    /// Instead of `direction`: a point it shines at.
    pub(crate) look_at: Option<[f32; 3]>,
    /// Colour, multiplied by `intensity` (default white).
    pub(crate) color: Option<[f32; 3]>,
    /// W/sr (point, spot) or W/m² (directional).
    pub(crate) intensity: f32,
    /// Spot: half-angle of full intensity (default 0).
    pub(crate) inner_cone_deg: Option<f32>,
    /// Spot: half-angle beyond which nothing is emitted (default 45).
    pub(crate) outer_cone_deg: Option<f32>,
}

/// One triangle's shading data.
#[derive(Clone, Copy, Debug)]
pub struct Triangle {
    /// Vertices, counter-clockwise seen from the front.
    pub vertices: [Vec3; 3],
    /// Unit geometric normal (front side).
    pub normal: Vec3,
    /// Unit vertex normals, if the OBJ has them.
    pub vertex_normals: Option<[Vec3; 3]>,
    /// Image-space texture coordinates of the vertices ([`crate::texture`]),
    /// if the mesh has them.
    pub uvs: Option<[Vec2; 3]>,
    /// Index into [`Scene::materials`].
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
    /// Triangle index (into [`Scene::triangles`]).
    pub triangle: u32,
    /// Image-space texture coordinates (zero where the mesh has none).
    pub uv: Vec2,
    /// Ray distance.
    pub t: f32,
}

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
    epsilon: f32,
    bvh: Bvh,
}

impl Scene {
    /// Loads a TOML scene description (`.toml`), a glTF 2.0 scene (`.gltf`,
    /// `.glb`) or a bare OBJ (anything else).
    pub fn load(path: &Path) -> Result<Self> {
        let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if is_toml {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
            let desc: SceneDescription = toml::from_str(&text).map_err(|e| Error::SceneDescription {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
            let obj = path.parent().unwrap_or(Path::new(".")).join(&desc.obj);
            let (mut mesh, gltf) = if is_gltf(&obj) {
                let (mesh, camera, lights) = load_gltf_file(&obj)?;
                (mesh, Some((camera, lights)))
            } else {
                (load_obj_file(&obj)?, None)
            };
            mesh.files.insert(0, path.to_owned());
            // The glTF's camera, key by key where the TOML is silent; its
            // lights before the TOML's.
            let mut desc = desc;
            if let Some((gltf_camera, gltf_lights)) = gltf {
                desc.camera = std::mem::take(&mut desc.camera).or(gltf_camera);
                desc.light.splice(0..0, gltf_lights);
            }
            let dir = path.parent().unwrap_or(Path::new("."));
            let (env, env_hash) = match &desc.environment {
                Some(e) => {
                    let (pixels, w, h, file, hash) = read_environment(e, dir, path)?;
                    mesh.files.extend(file);
                    (Some((e, pixels, w, h)), hash)
                }
                None => (None, 0),
            };
            let hash = fnv1a(FNV_OFFSET, text.as_bytes()) ^ env_hash;
            let mut scene = Self::assemble(mesh, &desc.camera, &desc.light, env, path, hash)?;
            for d in &desc.material {
                apply_material(&mut scene.materials, d, path)?;
            }
            Ok(scene)
        } else if is_gltf(path) {
            let (mesh, camera, lights) = load_gltf_file(path)?;
            Self::assemble(mesh, &camera, &lights, None, path, 0)
        } else {
            let mesh = load_obj_file(path)?;
            Self::assemble(mesh, &CameraDescription::default(), &[], None, path, 0)
        }
    }

    /// The embedded Cornell box with two blocks and a ceiling light.
    pub fn default_scene() -> Result<Self> {
        Self::builtin(BUILTIN_SCENES[0])
    }

    /// A scene built into the binary, by name ([`BUILTIN_SCENES`]):
    /// `cornell-box` (the default), `cornell-glass` (a glass sphere's
    /// caustic and a mirror block) or `spot-room` (a tiny lamp over the
    /// floor of a large dim room: strongly varying photon density).
    pub fn builtin(which: &str) -> Result<Self> {
        let Some(&(_, toml_text, obj_text, mtl_text)) = BUILTIN.iter().find(|b| b.0 == which) else {
            return Err(Error::Settings(format!(
                "no built-in scene named {which:?} (there are: {})",
                BUILTIN_SCENES.join(", ")
            )));
        };
        let name = PathBuf::from(format!("(embedded {which})"));
        let desc: SceneDescription = toml::from_str(toml_text).map_err(|e| Error::SceneDescription {
            path: name.clone(),
            message: e.to_string(),
        })?;
        let mesh = parse_obj(obj_text.as_bytes(), &name, |_| {
            Ok((name.clone(), mtl_text.as_bytes().to_vec()))
        })?;
        Self::assemble(
            RawMesh {
                files: Vec::new(),
                ..mesh
            },
            &desc.camera,
            &desc.light,
            None,
            &name,
            fnv1a(FNV_OFFSET, toml_text.as_bytes()),
        )
    }

    fn assemble(
        mesh: RawMesh,
        cam: &CameraDescription,
        light_descriptions: &[LightDescription],
        environment: Option<(&EnvironmentDescription, Vec<Vec3>, usize, usize)>,
        description_path: &Path,
        description_hash: u64,
    ) -> Result<Self> {
        let mut warnings = mesh.warnings.clone();
        let materials: Vec<Material> = mesh
            .materials
            .iter()
            .zip(&mesh.kd_maps)
            .map(|(m, &map)| convert_material(m, map, &mesh.path, &mut warnings))
            .collect::<Result<_>>()?;
        let mut materials = materials;
        let default_material = materials.len() as u32;
        materials.push(Material::default_diffuse());

        let mut triangles = Vec::new();
        let mut degenerate = 0usize;
        // Each object's name and triangle range.
        let mut objects = Vec::with_capacity(mesh.models.len());
        for model in &mesh.models {
            let first = triangles.len();
            let m = &model.mesh;
            let pos = &m.positions;
            if let Some(i) = pos.iter().position(|c| !c.is_finite()) {
                return Err(Error::Geometry {
                    path: mesh.path.clone(),
                    message: format!(
                        "object '{}': vertex {} has a non-finite coordinate",
                        model.name,
                        i / 3 + 1
                    ),
                });
            }
            let vertex = |i: u32| {
                let i = i as usize * 3;
                Vec3::new(pos[i], pos[i + 1], pos[i + 2])
            };
            let normal_at = |i: u32| {
                let i = i as usize * 3;
                m.normals.get(i..i + 3).map(|n| Vec3::new(n[0], n[1], n[2]))
            };
            // OBJ's `v` points up the image; image space's down.
            let uv_at = |i: u32| {
                let i = i as usize * 2;
                m.texcoords.get(i..i + 2).map(|t| Vec2::new(t[0], 1.0 - t[1]))
            };
            let material = m
                .material_id
                .filter(|&id| id < mesh.materials.len())
                .map_or(default_material, |id| id as u32);
            for f in m.indices.chunks_exact(3) {
                let v = [vertex(f[0]), vertex(f[1]), vertex(f[2])];
                let cross = (v[1] - v[0]).cross(v[2] - v[0]);
                let len = cross.length();
                if len.is_nan() || len <= 0.0 || !len.is_finite() {
                    degenerate += 1;
                    continue;
                }
                let normal = cross / len;
                let vertex_normals = match (normal_at(f[0]), normal_at(f[1]), normal_at(f[2])) {
                    (Some(a), Some(b), Some(c)) => {
                        let ns = [a, b, c].map(|n| n.normalize_or_zero());
                        ns.iter().all(|n| n.length_squared() > 0.5).then_some(ns)
                    }
                    _ => None,
                };
                let uvs = match (uv_at(f[0]), uv_at(f[1]), uv_at(f[2])) {
                    (Some(a), Some(b), Some(c)) if a.is_finite() && b.is_finite() && c.is_finite() => {
                        Some([a, b, c])
                    }
                    _ => None,
                };
                triangles.push(Triangle {
                    vertices: v,
                    normal,
                    vertex_normals,
                    uvs,
                    material,
                    area: 0.5 * len,
                });
            }
            let textured = materials[material as usize].kd_map.is_some();
            if textured && triangles[first..].iter().any(|t| t.uvs.is_none()) {
                warnings.push(format!(
                    "{}: object '{}': material '{}' has a texture but the object has no texture \
                     coordinates (vt / TEXCOORD): it reads the texture's top left corner",
                    mesh.path.display(),
                    model.name,
                    materials[material as usize].name
                ));
            }
            objects.push((model.name.as_str(), first..triangles.len()));
        }
        if degenerate > 0 {
            warnings.push(format!(
                "{}: dropped {degenerate} degenerate triangle(s) (zero area)",
                mesh.path.display()
            ));
        }
        if triangles.is_empty() {
            return Err(Error::Geometry {
                path: mesh.path.clone(),
                message: "no triangles with non-zero area: nothing to render".into(),
            });
        }

        let mut bounds_min = Vec3::splat(f32::INFINITY);
        let mut bounds_max = Vec3::splat(f32::NEG_INFINITY);
        for t in &triangles {
            for v in t.vertices {
                bounds_min = bounds_min.min(v);
                bounds_max = bounds_max.max(v);
            }
        }
        let lights: Vec<u32> = (0..triangles.len() as u32)
            .filter(|&t| materials[triangles[t as usize].material as usize].is_emissive())
            .collect();
        let delta_lights = light_descriptions
            .iter()
            .enumerate()
            .map(|(i, d)| build_light(d, i, bounds_min, bounds_max, description_path))
            .collect::<Result<Vec<_>>>()?;
        let environment = environment.map(|(e, pixels, w, h)| {
            let rotation = e.rotation_deg.unwrap_or(0.0).to_radians();
            let centre = (bounds_min + bounds_max) * 0.5;
            let radius = ((bounds_max - bounds_min).length() * 0.5).max(1e-3);
            Environment::new(pixels, w, h, rotation, centre, radius)
        });
        if environment.is_some() && cam.background.is_some() {
            return Err(Error::SceneDescription {
                path: description_path.to_owned(),
                message: "camera.background and [environment] both say what rays leaving the scene see: \
                          give one (the environment also lights the scene; the background does not)"
                    .into(),
            });
        }
        if lights.is_empty() && delta_lights.is_empty() && environment.is_none() {
            return Err(Error::NoLights {
                path: mesh.path.clone(),
            });
        }
        let light_distribution = Distribution::new(
            lights
                .iter()
                .map(|&t| {
                    let tri = &triangles[t as usize];
                    let ke = materials[tri.material as usize].ke;
                    f64::from(tri.area) * f64::from(ke.x + ke.y + ke.z) / 3.0
                })
                .chain(delta_lights.iter().map(DeltaLight::weight))
                .chain(environment.iter().map(Environment::weight)),
        );

        // Photon flux is carried in 32-bit floats: the emitted power must
        // stay far from their range (area × radiance; radiance is bounded by
        // MAX_RADIANCE, so only a vast scene gets here).
        let power = light_distribution.total() * std::f64::consts::PI;
        if power.is_nan() || power > MAX_POWER {
            return Err(Error::Geometry {
                path: mesh.path.clone(),
                message: format!(
                    "the lights emit {power:e} W in all, above {MAX_POWER:e}, beyond which photon flux \
                     overflows 32-bit floats: scale the scene or its emission down"
                ),
            });
        }

        let camera = build_camera(cam, bounds_min, bounds_max, description_path)?;
        let background = Vec3::from(cam.background.unwrap_or([0.0; 3]));
        if !background.is_finite()
            || background.min_element() < 0.0
            || background.max_element() > MAX_RADIANCE
        {
            return Err(Error::SceneDescription {
                path: description_path.to_owned(),
                message: format!(
                    "camera.background must be finite, non-negative and at most {MAX_RADIANCE:e}"
                ),
            });
        }
        warnings.extend(facing_away(
            &objects, &triangles, &materials, camera.eye, &mesh.path,
        ));
        let bvh = Bvh::build(&triangles.iter().map(|t| t.vertices).collect::<Vec<_>>());
        Ok(Self {
            source: description_path.display().to_string(),
            triangles,
            materials,
            textures: mesh.textures,
            camera,
            background,
            lights,
            delta_lights,
            environment,
            light_distribution,
            bounds_min,
            bounds_max,
            warnings,
            content_hash: mesh.hash ^ description_hash,
            files: mesh.files,
            epsilon: 1e-5 * (bounds_max - bounds_min).length(),
            bvh,
        })
    }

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
        SurfaceHit {
            position: origin + dir * hit.t,
            geometric_normal: ng,
            shading_normal: ns,
            front,
            material: tri.material,
            triangle: hit.triangle,
            uv,
            t: hit.t,
        }
    }

    /// A metal's colour at a hit: its texture there (a glTF base colour
    /// texture on a metal), else white; it multiplies `ks`.
    #[inline]
    pub fn specular_tint(&self, hit: &SurfaceHit) -> Vec3 {
        let m = &self.materials[hit.material as usize];
        match (m.kd_map, m.surface) {
            (Some(t), Surface::Mirror | Surface::Glossy(Glossy::Conductor { .. })) => {
                self.textures[t as usize].sample(hit.uv)
            }
            _ => Vec3::ONE,
        }
    }

    /// The diffuse reflectance at a hit: the material's `kd`, or its
    /// texture looked up at the hit's coordinates.
    #[inline]
    pub fn reflectance(&self, hit: &SurfaceHit) -> Vec3 {
        let m = &self.materials[hit.material as usize];
        match m.kd_map {
            Some(t) => m.kd * self.textures[t as usize].sample(hit.uv),
            None => m.kd,
        }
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

struct RawMesh {
    path: PathBuf,
    /// The OBJ and the MTL files it read.
    files: Vec<PathBuf>,
    models: Vec<tobj::Model>,
    materials: Vec<tobj::Material>,
    /// Hash of the OBJ and MTL bytes.
    hash: u64,
    /// What the checks of the text found ([`wavefront`]).
    warnings: Vec<String>,
    /// Decoded textures.
    textures: Vec<Texture>,
    /// Each material's diffuse texture (an index into `textures`).
    kd_maps: Vec<Option<u32>>,
}

/// The largest emitted radiance (per channel of `Ke`, and of the
/// background) a scene may have. Pixel sums are 64.64 fixed point
/// ([`crate::film`]): a pixel's sum over all passes overflows at 2^63 ≈ 9.2e18.
/// At 1e10 per pass that is 9e8 passes of a pixel that sees the light, and
/// still ~1e6 passes where noise in a caustic estimate peaks at a thousand
/// times the light's radiance. (`Ke 2e38` once rendered black, and `Ke 1e20`
/// saturated every pixel.)
pub const MAX_RADIANCE: f32 = 1e10;

/// The largest total emitted power (W) of a scene's lights: photon flux is
/// carried in 32-bit floats, whose range ends at 3.4e38.
pub const MAX_POWER: f64 = 1e30;

/// FNV-1a offset basis.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Continues an FNV-1a 64 hash over `bytes`.
pub fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn load_options() -> tobj::LoadOptions {
    tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    }
}

fn is_gltf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// A glTF's meshes and materials, its first perspective camera as camera
/// keys, and its lights.
fn load_gltf_file(path: &Path) -> Result<(RawMesh, CameraDescription, Vec<LightDescription>)> {
    let g = crate::gltf_scene::load(path)?;
    let camera = match g.camera {
        Some(c) => CameraDescription {
            eye: Some(c.eye),
            look_at: Some(c.look_at),
            up: Some(c.up),
            fov_y_deg: Some(c.fov_y_deg),
            resolution: c
                .aspect
                .filter(|a| a.is_finite() && *a > 0.0)
                .map(|a| [((512.0 * a).round() as u32).clamp(1, MAX_RESOLUTION), 512]),
            background: None,
        },
        None => CameraDescription::default(),
    };
    Ok((
        RawMesh {
            path: path.to_owned(),
            files: g.files,
            models: g.models,
            materials: g.materials,
            hash: g.hash,
            warnings: g.warnings,
            textures: g.textures,
            kd_maps: g.kd_maps,
        },
        camera,
        g.lights,
    ))
}

fn load_obj_file(path: &Path) -> Result<RawMesh> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_owned();
    let mut mesh = parse_obj(&bytes, path, |mtl| {
        let full = dir.join(mtl);
        match std::fs::read(&full) {
            Ok(b) => Ok((full, b)),
            Err(e) => Err(format!("{}: {e}", full.display())),
        }
    })?;
    load_mtl_textures(&mut mesh, &dir)?;
    Ok(mesh)
}

/// Reads the `map_Kd` textures of a mesh's MTL materials (image files
/// relative to `dir`, the OBJ's directory; each file and set of options
/// decoded once). A textured material's reflectance is its texture alone:
/// `Kd` is then taken as 1, the way Blender reads `map_Kd` (and writes it,
/// with the unused colour of its Base Color socket as `Kd`), not the MTL
/// specification's product.
fn load_mtl_textures(mesh: &mut RawMesh, dir: &Path) -> Result<()> {
    let mut seen: Vec<(PathBuf, bool, [f32; 2], [f32; 2])> = Vec::new();
    for (i, m) in mesh.materials.iter_mut().enumerate() {
        let Some(text) = &m.diffuse_texture else {
            continue;
        };
        let map = wavefront::parse_map(text).map_err(|message| Error::Mtl {
            path: mesh.path.clone(),
            message: format!("material '{}': map_Kd {text}: {message}", m.name),
        })?;
        if !map.ignored.is_empty() {
            mesh.warnings.push(format!(
                "{}: material '{}': map_Kd options not modelled: {}",
                mesh.path.display(),
                m.name,
                map.ignored.join(", ")
            ));
        }
        let file = dir.join(map.file.replace('\\', "/"));
        let key = (file.clone(), map.clamp, map.scale, map.offset);
        let index = match seen.iter().position(|k| *k == key) {
            Some(k) => k,
            None => {
                let bytes = std::fs::read(&file).map_err(|e| Error::Mtl {
                    path: mesh.path.clone(),
                    message: format!("material '{}': map_Kd {}: {e}", m.name, file.display()),
                })?;
                mesh.hash = fnv1a(mesh.hash, &bytes);
                let mut t = Texture::decode(&file, &bytes)?;
                t.wrap = [if map.clamp { Wrap::Clamp } else { Wrap::Repeat }; 2];
                t.scale = Vec2::from(map.scale);
                // OBJ's offset moves `v` up the image: down in image space.
                t.offset = Vec2::new(map.offset[0], -map.offset[1]);
                check_reflectance_texture(&mut t, &m.name, &mut mesh.warnings);
                if !mesh.files.contains(&file) {
                    mesh.files.push(file.clone());
                }
                mesh.textures.push(t);
                seen.push(key);
                seen.len() - 1
            }
        };
        mesh.kd_maps[i] = Some(index as u32);
        m.diffuse = Some([1.0; 3]);
    }
    Ok(())
}

/// Clamps a reflectance texture's texels to 1 (with a warning).
pub(crate) fn check_reflectance_texture(t: &mut Texture, material: &str, warnings: &mut Vec<String>) {
    if t.max_element() > 1.0 {
        warnings.push(format!(
            "material '{material}': texture {} has texels above 1 (it would reflect more than it \
             receives); clamped to 1",
            t.name
        ));
        t.clamp_to_one();
    }
}

/// Parses OBJ bytes (checked first by [`wavefront`]) with the material
/// libraries `read_mtl` finds for each `mtllib` name (the path to report and
/// the bytes, or a message).
fn parse_obj(
    bytes: &[u8],
    path: &Path,
    read_mtl: impl Fn(&Path) -> std::result::Result<(PathBuf, Vec<u8>), String>,
) -> Result<RawMesh> {
    let hash = std::cell::Cell::new(fnv1a(FNV_OFFSET, bytes));
    let checked = wavefront::check_obj(bytes, path)?;
    let mtl_error: std::cell::RefCell<Option<String>> = Default::default();
    let files = std::cell::RefCell::new(vec![path.to_owned()]);
    let mut reader = BufReader::new(checked.text.as_bytes());
    let (models, materials) = tobj::load_obj_buf(&mut reader, &load_options(), |mtl| {
        let fail = |message: String| {
            mtl_error.borrow_mut().get_or_insert(message);
            Err(tobj::LoadError::OpenFileFailed)
        };
        let (full, b) = match read_mtl(mtl) {
            Ok(found) => found,
            Err(message) => return fail(message),
        };
        files.borrow_mut().push(full.clone());
        hash.set(fnv1a(hash.get(), &b));
        match wavefront::check_mtl(&b) {
            Ok(text) => tobj::load_mtl_buf(&mut BufReader::new(text.as_bytes()))
                .or_else(|e| fail(format!("{}: {e}", full.display()))),
            Err(message) => fail(format!("{}: {message}", full.display())),
        }
    })
    .map_err(|e| Error::Obj {
        path: path.to_owned(),
        message: match e {
            tobj::LoadError::OpenFileFailed | tobj::LoadError::ReadError => {
                format!("{e} (is it a text OBJ file?)")
            }
            other => other.to_string(),
        },
    })?;
    let materials = materials.map_err(|e| Error::Mtl {
        path: path.to_owned(),
        message: mtl_error.take().unwrap_or_else(|| e.to_string()),
    })?;
    if models.iter().all(|m| m.mesh.indices.is_empty()) {
        return Err(Error::Geometry {
            path: path.to_owned(),
            message: "no faces found (is this an OBJ file?)".into(),
        });
    }
    let mut warnings = checked.warnings;
    for (name, line) in &checked.usemtl {
        if !materials.iter().any(|m| &m.name == name) {
            let libraries = if checked.has_mtllib {
                "its material libraries"
            } else {
                "no material library (no mtllib)"
            };
            warnings.push(format!(
                "{}: line {line}: usemtl '{name}' names no material in {libraries}; its faces are grey diffuse",
                path.display()
            ));
        }
    }
    Ok(RawMesh {
        path: path.to_owned(),
        files: files.into_inner(),
        models,
        kd_maps: vec![None; materials.len()],
        materials,
        hash: hash.get(),
        warnings,
        textures: Vec::new(),
    })
}

fn color(v: Option<[f32; 3]>, default: [f32; 3], key: &str, m: &tobj::Material, path: &Path) -> Result<Vec3> {
    let c = Vec3::from(v.unwrap_or(default));
    if !c.is_finite() || c.min_element() < 0.0 {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!(
                "material '{}': {key} must be finite and non-negative, got {:?}",
                m.name,
                c.to_array()
            ),
        });
    }
    Ok(c)
}

/// A material from its MTL terms; `kd_map` is its decoded diffuse texture,
/// if it has one (which then gives the reflectance, times `Kd` for glTF's
/// factor but in place of `Kd` for an MTL file: see [`load_mtl_textures`]).
fn convert_material(
    m: &tobj::Material,
    kd_map: Option<u32>,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Material> {
    let illum = m.illumination_model.unwrap_or(2);
    let surface = match illum {
        5 => Surface::Mirror,
        7 => Surface::Dielectric,
        _ => Surface::Diffuse,
    };
    let mut ignored = BTreeSet::new();
    let mut kd = color(m.diffuse, [0.8; 3], "Kd", m, path)?;
    if kd.max_element() > 1.0 {
        warnings.push(format!(
            "material '{}': Kd {:?} reflects more than it receives; clamped to 1",
            m.name,
            kd.to_array()
        ));
        kd = kd.min(Vec3::ONE);
    }
    let ke = color(m.emissive, [0.0; 3], "Ke", m, path)?;
    if ke.max_element() > MAX_RADIANCE {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!(
                "material '{}': Ke {:?} is above {MAX_RADIANCE:e}, beyond which the image's sums \
                 can overflow: scale the emission down (images are linear, so scale them back after)",
                m.name,
                ke.to_array()
            ),
        });
    }
    let mut ks = color(m.specular, [1.0; 3], "Ks", m, path)?;
    if surface != Surface::Diffuse && ks.max_element() > 1.0 {
        warnings.push(format!(
            "material '{}': Ks {:?} reflects more than it receives; clamped to 1",
            m.name,
            ks.to_array()
        ));
        ks = ks.min(Vec3::ONE);
    }
    let tf = match m.unknown_param.get("Tf") {
        Some(text) => {
            let parts: Vec<f32> = text.split_whitespace().filter_map(|w| w.parse().ok()).collect();
            let v = match parts.as_slice() {
                [g] => [*g; 3],
                [r, g, b] => [*r, *g, *b],
                _ => {
                    return Err(Error::Mtl {
                        path: path.to_owned(),
                        message: format!("material '{}': Tf '{text}' is not one or three numbers", m.name),
                    })
                }
            };
            let tf = color(Some(v), [1.0; 3], "Tf", m, path)?;
            if surface == Surface::Dielectric && tf.max_element() > 1.0 {
                warnings.push(format!(
                    "material '{}': Tf {:?} transmits more than it receives; clamped to 1",
                    m.name,
                    tf.to_array()
                ));
            }
            tf.min(Vec3::ONE)
        }
        None => Vec3::ONE,
    };
    let ior = m.optical_density.unwrap_or(1.5);
    if surface == Surface::Dielectric && !(ior.is_finite() && ior > 0.0) {
        return Err(Error::Mtl {
            path: path.to_owned(),
            message: format!("material '{}': Ni must be a positive number, got {ior}", m.name),
        });
    }
    // Roughness: `Pr` (the PBR extension's roughness, α = Pr²) for metals,
    // glass and plastic; for a plastic also the Phong exponent `Ns`, by
    // Walter et al.'s (2007) match α = √(2 / (Ns + 2)).
    let pr = match m.unknown_param.get("Pr") {
        Some(text) => Some(
            text.trim()
                .parse::<f32>()
                .ok()
                .filter(|r| r.is_finite() && *r >= 0.0)
                .ok_or_else(|| Error::Mtl {
                    path: path.to_owned(),
                    message: format!(
                        "material '{}': Pr must be a number from 0 to 1, got '{text}'",
                        m.name
                    ),
                })?,
        ),
        None => None,
    };
    let alpha_pr = pr.map(|r| r.min(1.0) * r.min(1.0));
    // `Pm` ≥ ½ (the PBR extension's metallic): a metal of the colour `Kd`.
    let metallic = match m.unknown_param.get("Pm") {
        Some(text) => {
            text.trim()
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::Mtl {
                    path: path.to_owned(),
                    message: format!(
                        "material '{}': Pm must be a number from 0 to 1, got '{text}'",
                        m.name
                    ),
                })?
                >= 0.5
        }
        None => false,
    };
    let surface = if metallic && surface == Surface::Diffuse {
        ks = kd;
        Surface::Mirror
    } else {
        surface
    };
    let has_ks = m.specular.is_some_and(|s| s.iter().any(|&c| c > 0.0));
    let ggx = |alpha: f32| crate::microfacet::Ggx {
        alpha: alpha.max(crate::microfacet::MIN_ALPHA),
    };
    let surface = match surface {
        Surface::Mirror => match alpha_pr {
            Some(a) if a >= crate::microfacet::MIN_ALPHA => Surface::Glossy(Glossy::Conductor {
                ggx: ggx(a),
                fresnel: ConductorFresnel::Schlick(ks),
            }),
            _ => Surface::Mirror,
        },
        Surface::Dielectric => match alpha_pr {
            Some(a) if a >= crate::microfacet::MIN_ALPHA => {
                Surface::Glossy(Glossy::Dielectric { ggx: ggx(a), ior })
            }
            _ => Surface::Dielectric,
        },
        _ if has_ks && illum >= 2 => {
            let alpha = alpha_pr.or(m.shininess.map(|n| (2.0 / (n.max(0.0) + 2.0)).sqrt()));
            match alpha {
                Some(a) => Surface::Glossy(Glossy::Plastic {
                    ggx: ggx(a),
                    ior: if ior.is_finite() && ior > 1.0 { ior } else { 1.5 },
                    kd,
                }),
                None => {
                    ignored.insert("Ks without Ns or Pr (diffuse here)".to_string());
                    Surface::Diffuse
                }
            }
        }
        other => other,
    };
    if has_ks && illum < 2 {
        ignored.insert(format!("Ks (illum {illum} has no highlight)"));
    }
    if matches!(surface, Surface::Mirror | Surface::Dielectric) && m.shininess.is_some() {
        ignored.insert("Ns (a perfectly smooth mirror or glass; Pr makes it rough)".to_string());
    }
    if matches!(surface, Surface::Diffuse) && alpha_pr.is_some() {
        ignored.insert("Pr (no specular lobe: Ks)".to_string());
    }
    if !matches!(
        surface,
        Surface::Dielectric | Surface::Glossy(Glossy::Dielectric { .. })
    ) {
        let coated = matches!(surface, Surface::Glossy(Glossy::Plastic { .. }));
        if !coated && m.optical_density.is_some_and(|n| n != 1.0) {
            ignored.insert("Ni (only glass, illum 7, refracts, and a plastic's coat)".to_string());
        }
        if m.unknown_param.contains_key("Tf") {
            ignored.insert("Tf".to_string());
        }
    }
    if m.ambient.is_some_and(|a| a.iter().any(|&c| c > 0.0)) {
        ignored.insert("Ka".to_string());
    }
    if m.dissolve.is_some_and(|d| d < 1.0) {
        ignored.insert("d (transparency)".to_string());
    }
    if !matches!(illum, 0..=2 | 5 | 7) {
        let as_what = if matches!(surface, Surface::Glossy(Glossy::Plastic { .. })) {
            "treated as illum 2: a plastic"
        } else {
            "treated as diffuse"
        };
        ignored.insert(format!("illum {illum} ({as_what})"));
    }
    for (key, tex) in [
        ("map_Ka", &m.ambient_texture),
        ("map_Ks", &m.specular_texture),
        ("map_Bump/norm", &m.normal_texture),
        ("map_Ns", &m.shininess_texture),
        ("map_d", &m.dissolve_texture),
    ] {
        if tex.is_some() {
            ignored.insert(key.to_string());
        }
    }
    // Textured: diffuse surfaces and plastic bases; a glTF metal's base
    // colour too (MTL's map_Kd is not a mirror's colour).
    let textured = match surface {
        Surface::Diffuse | Surface::Glossy(Glossy::Plastic { .. }) => true,
        Surface::Mirror
        | Surface::Glossy(Glossy::Conductor {
            fresnel: ConductorFresnel::Schlick(_),
            ..
        }) => m.diffuse_texture.is_none(),
        _ => false,
    };
    if m.diffuse_texture.is_some() && (kd_map.is_none() || !textured) {
        ignored.insert("map_Kd (only diffuse surfaces are textured)".to_string());
    }
    for key in m.unknown_param.keys() {
        if !matches!(key.as_str(), "Tf" | "Pr" | "Pm") {
            ignored.insert(key.clone());
        }
    }
    if !ignored.is_empty() {
        warnings.push(format!(
            "{}: material '{}': ignored {}",
            path.display(),
            m.name,
            ignored.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    Ok(Material {
        name: m.name.clone(),
        surface,
        kd,
        ke,
        ks,
        ior,
        tf,
        kd_map: kd_map.filter(|_| textured),
    })
}

/// Applies a `[[material]]` table to the scene's material of its name.
fn apply_material(materials: &mut [Material], d: &MaterialDescription, path: &Path) -> Result<()> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message: format!("material '{}': {message}", d.name),
    };
    let Some(m) = materials.iter_mut().find(|m| m.name == d.name) else {
        let names: Vec<&str> = materials
            .iter()
            .map(|m| m.name.as_str())
            .filter(|n| *n != "(default)")
            .collect();
        return Err(err(format!(
            "the mesh has no material of this name (it has: {})",
            names.join(", ")
        )));
    };
    let roughness = d.roughness.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&roughness) {
        return Err(err(format!("roughness must be from 0 to 1, got {roughness}")));
    }
    let ior = d.ior.unwrap_or(1.5);
    if !(ior.is_finite() && ior > 1.0 && ior < 10.0) {
        return Err(err(format!(
            "ior must be a number above 1 (and below 10), got {ior}"
        )));
    }
    let color = match d.color {
        Some(c) => {
            let c = Vec3::from(c);
            if !c.is_finite() || c.min_element() < 0.0 || c.max_element() > 1.0 {
                return Err(err(format!(
                    "color must be from 0 to 1 per channel, got {:?}",
                    c.to_array()
                )));
            }
            Some(c)
        }
        None => None,
    };
    let alpha = roughness * roughness;
    let ggx = crate::microfacet::Ggx {
        alpha: alpha.max(crate::microfacet::MIN_ALPHA),
    };
    let rough = alpha >= crate::microfacet::MIN_ALPHA;
    if d.metal.is_some() && d.kind != "metal" {
        return Err(err("metal = … is for type = \"metal\"".into()));
    }
    m.surface = match d.kind.as_str() {
        "diffuse" => {
            m.kd = color.unwrap_or(m.kd);
            Surface::Diffuse
        }
        "plastic" => {
            m.kd = color.unwrap_or(m.kd);
            Surface::Glossy(Glossy::Plastic { ggx, ior, kd: m.kd })
        }
        "mirror" => {
            m.ks = color.unwrap_or(Vec3::ONE);
            m.kd_map = None;
            Surface::Mirror
        }
        "metal" => {
            let fresnel = match (&d.metal, color) {
                (Some(_), Some(_)) => return Err(err("give color or metal, not both".into())),
                (Some(name), None) => {
                    let Some(&(_, preset)) = crate::microfacet::Metal::ALL.iter().find(|(n, _)| n == name)
                    else {
                        let names: Vec<&str> =
                            crate::microfacet::Metal::ALL.iter().map(|(n, _)| *n).collect();
                        return Err(err(format!(
                            "no metal preset '{name}' (there are: {})",
                            names.join(", ")
                        )));
                    };
                    let (eta, k) = preset.index();
                    ConductorFresnel::Complex { eta, k }
                }
                (None, c) => ConductorFresnel::Schlick(c.unwrap_or(m.ks)),
            };
            m.kd_map = None;
            m.ks = match fresnel {
                ConductorFresnel::Schlick(c) => c,
                _ => fresnel.eval(1.0),
            };
            if rough {
                Surface::Glossy(Glossy::Conductor { ggx, fresnel })
            } else if let ConductorFresnel::Schlick(_) = fresnel {
                Surface::Mirror
            } else {
                // A smooth metal of a complex index: the narrowest lobe.
                Surface::Glossy(Glossy::Conductor { ggx, fresnel })
            }
        }
        "glass" => {
            m.tf = color.unwrap_or(Vec3::ONE);
            m.ior = ior;
            m.kd_map = None;
            if rough {
                Surface::Glossy(Glossy::Dielectric { ggx, ior })
            } else {
                Surface::Dielectric
            }
        }
        other => {
            return Err(err(format!(
                "type '{other}' is not one of diffuse, plastic, metal, mirror, glass"
            )))
        }
    };
    Ok(())
}

/// The pixels of an `[environment]` (scaled, row 0 at the top), their
/// size, the map file if any and the hash of its bytes.
type EnvironmentPixels = (Vec<Vec3>, usize, usize, Option<PathBuf>, u64);

/// Reads and checks an `[environment]` table's colour or map.
fn read_environment(e: &EnvironmentDescription, dir: &Path, path: &Path) -> Result<EnvironmentPixels> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message: format!("environment: {message}"),
    };
    let scale = e.scale.unwrap_or(1.0);
    if !(scale.is_finite() && scale >= 0.0) {
        return Err(err(format!("scale must be a non-negative number, got {scale}")));
    }
    if e.rotation_deg.is_some_and(|r| !r.is_finite()) {
        return Err(err("rotation_deg must be finite".into()));
    }
    let (pixels, w, h, file, hash) = match (&e.color, &e.map) {
        (Some(_), Some(_)) => return Err(err("give color or map, not both".into())),
        (None, None) => return Err(err("needs a color or a map".into())),
        (Some(c), None) => (vec![Vec3::from(*c) * scale], 1, 1, None, 0),
        (None, Some(map)) => {
            let file = dir.join(map);
            let ext = file.extension().map(|x| x.to_ascii_lowercase());
            let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
            let (w, h, px) = match ext.as_ref().and_then(|x| x.to_str()) {
                Some("exr") => crate::film::read_exr(&file)?,
                Some("hdr") => read_hdr(&file, &bytes)?,
                _ => {
                    return Err(Error::SceneDescription {
                        path: file.clone(),
                        message: "environment maps are equirectangular .exr or .hdr (Radiance RGBE) files"
                            .into(),
                    })
                }
            };
            if w < 2 || h < 1 {
                return Err(Error::SceneDescription {
                    path: file.clone(),
                    message: format!("an environment map of {w}x{h} pixels: it needs at least 2x1"),
                });
            }
            let pixels = px.into_iter().map(|p| Vec3::from(p) * scale).collect();
            (
                pixels,
                w as usize,
                h as usize,
                Some(file),
                fnv1a(FNV_OFFSET, &bytes),
            )
        }
    };
    let place = file.as_deref().unwrap_or(path).to_owned();
    if let Some(i) = pixels
        .iter()
        .position(|p: &Vec3| !p.is_finite() || p.min_element() < 0.0)
    {
        return Err(Error::SceneDescription {
            path: place,
            message: format!(
                "environment pixel ({}, {}) is {:?}: radiance must be finite and non-negative",
                i % w,
                i / w,
                pixels[i].to_array()
            ),
        });
    }
    if pixels.iter().any(|p| p.max_element() > MAX_RADIANCE) {
        return Err(Error::SceneDescription {
            path: place,
            message: format!("environment radiance (× scale) above {MAX_RADIANCE:e}, beyond which the image's sums can overflow"),
        });
    }
    Ok((pixels, w, h, file, hash))
}

/// A Radiance HDR (RGBE) image's pixels, row 0 at the top.
fn read_hdr(path: &Path, bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let image =
        image::load_from_memory_with_format(bytes, image::ImageFormat::Hdr).map_err(|e| Error::Image {
            path: path.to_owned(),
            message: format!("cannot read it as a Radiance HDR image: {e}"),
        })?;
    let rgb = image.to_rgb32f();
    let (w, h) = rgb.dimensions();
    Ok((w, h, rgb.pixels().map(|p| p.0).collect()))
}

/// A point, spot or directional light from its `[[light]]` table (the
/// `index`-th), checked.
fn build_light(d: &LightDescription, index: usize, lo: Vec3, hi: Vec3, path: &Path) -> Result<DeltaLight> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message: format!("light {} ({}): {message}", index + 1, d.kind),
    };
    let color = Vec3::from(d.color.unwrap_or([1.0; 3]));
    if !color.is_finite() || color.min_element() < 0.0 {
        return Err(err("color must be finite and non-negative".into()));
    }
    if !(d.intensity.is_finite() && d.intensity >= 0.0) {
        return Err(err(format!(
            "intensity must be a non-negative number, got {}",
            d.intensity
        )));
    }
    let power = color * d.intensity;
    if power.max_element() > MAX_RADIANCE {
        return Err(err(format!(
            "color × intensity {:?} is above {MAX_RADIANCE:e}, beyond which the image's sums can overflow",
            power.to_array()
        )));
    }
    let position = || -> Result<Vec3> {
        let p = Vec3::from(d.position.ok_or_else(|| err("needs a position".into()))?);
        if p.is_finite() {
            Ok(p)
        } else {
            Err(err("position must be finite".into()))
        }
    };
    let direction = |from: Option<Vec3>| -> Result<Vec3> {
        let v = match (d.direction, d.look_at, from) {
            (Some(_), Some(_), _) => return Err(err("give direction or look_at, not both".into())),
            (Some(v), None, _) => Vec3::from(v),
            (None, Some(t), Some(p)) => Vec3::from(t) - p,
            (None, Some(_), None) => return Err(err("look_at needs a position; give a direction".into())),
            (None, None, _) => return Err(err("needs a direction (or look_at)".into())),
        };
        let n = v.normalize_or_zero();
        if v.is_finite() && n != Vec3::ZERO {
            Ok(n)
        } else {
            Err(err("direction must be finite and non-zero".into()))
        }
    };
    let unused = |keys: &[(&str, bool)]| -> Result<()> {
        match keys.iter().find(|(_, given)| *given) {
            Some((key, _)) => Err(err(format!("{key} does not apply to a {} light", d.kind))),
            None => Ok(()),
        }
    };
    let cones = [
        ("inner_cone_deg", d.inner_cone_deg.is_some()),
        ("outer_cone_deg", d.outer_cone_deg.is_some()),
    ];
    match d.kind.as_str() {
        "point" => {
            unused(&[
                ("direction", d.direction.is_some()),
                ("look_at", d.look_at.is_some()),
            ])?;
            unused(&cones)?;
            Ok(DeltaLight::Point {
                position: position()?,
                intensity: power,
            })
        }
        "spot" => {
            let p = position()?;
            let inner = d.inner_cone_deg.unwrap_or(0.0);
            let outer = d.outer_cone_deg.unwrap_or(45.0);
            if !(0.0 <= inner && inner < outer && outer <= 90.0) {
                return Err(err(format!(
                    "the cone angles must satisfy 0 ≤ inner_cone_deg < outer_cone_deg ≤ 90, got {inner} and {outer}"
                )));
            }
            Ok(DeltaLight::Spot {
                position: p,
                direction: direction(Some(p))?,
                intensity: power,
                cos_inner: inner.to_radians().cos(),
                cos_outer: outer.to_radians().cos(),
            })
        }
        "directional" => {
            unused(&[("position", d.position.is_some())])?;
            unused(&cones)?;
            Ok(DeltaLight::Directional {
                direction: direction(None)?,
                irradiance: power,
                centre: (lo + hi) * 0.5,
                radius: ((hi - lo).length() * 0.5).max(1e-3),
            })
        }
        other => Err(err(format!(
            "unknown light type {other:?} (there are: point, spot, directional)"
        ))),
    }
}

/// A warning for each object whose diffuse faces all turn their backs to
/// the eye: one-sided Lambertian surfaces are black from behind, so such an
/// object is most likely wound (or its normals given) the wrong way round.
fn facing_away(
    objects: &[(&str, std::ops::Range<usize>)],
    triangles: &[Triangle],
    materials: &[Material],
    eye: Vec3,
    path: &Path,
) -> Vec<String> {
    let mut warnings = Vec::new();
    for (name, range) in objects {
        let diffuse: Vec<&Triangle> = triangles[range.clone()]
            .iter()
            .filter(|t| {
                let m = &materials[t.material as usize];
                // Lights face where they shine; black faces show nothing.
                m.stores_photons() && !m.is_emissive()
            })
            .collect();
        if !diffuse.is_empty() && diffuse.iter().all(|t| t.normal.dot(eye - t.vertices[0]) <= 0.0) {
            warnings.push(format!(
                "{}: object '{name}': all {} of its diffuse faces point away from the camera, and \
                 diffuse surfaces are black from behind; is its winding (or are its normals) reversed?",
                path.display(),
                diffuse.len()
            ));
        }
    }
    warnings
}

fn build_camera(c: &CameraDescription, lo: Vec3, hi: Vec3, path: &Path) -> Result<Camera> {
    let err = |message: String| Error::SceneDescription {
        path: path.to_owned(),
        message,
    };
    let fov = c.fov_y_deg.unwrap_or(40.0);
    if !(fov > 0.0 && fov < 179.0) {
        return Err(err(format!(
            "camera.fov_y_deg must be between 0 and 179 degrees, got {fov}"
        )));
    }
    let [w, h] = c.resolution.unwrap_or([512, 512]);
    if w == 0 || h == 0 || w > MAX_RESOLUTION || h > MAX_RESOLUTION {
        return Err(err(format!(
            "camera.resolution {w}x{h} is out of range (each side 1 to {MAX_RESOLUTION})"
        )));
    }
    let centre = (lo + hi) * 0.5;
    let look_at = c.look_at.map_or(centre, Vec3::from);
    let up = c.up.map_or(Vec3::Y, Vec3::from);
    let eye = match c.eye {
        Some(e) => Vec3::from(e),
        None => {
            // Frame the bounding sphere from +z with a 10% margin.
            let radius = ((hi - lo).length() * 0.5).max(1e-3);
            // Half the vertical and the horizontal field of view: the narrower
            // one must hold the sphere.
            let half_y = fov.to_radians() * 0.5;
            let half_x = (half_y.tan() * w as f32 / h as f32).atan();
            let half = half_y.min(half_x);
            let dist = radius / half.sin() * 1.1;
            look_at + Vec3::Z * dist
        }
    };
    for (name, v) in [("eye", eye), ("look_at", look_at), ("up", up)] {
        if !v.is_finite() {
            return Err(err(format!("camera.{name} must be finite")));
        }
    }
    let forward = look_at - eye;
    if forward.length() <= 0.0 {
        return Err(err("camera.eye and camera.look_at coincide".into()));
    }
    if forward.normalize().cross(up.normalize_or_zero()).length() < 1e-4 {
        return Err(err(
            "camera.up is parallel to the viewing direction (or zero)".into()
        ));
    }
    Ok(Camera::new(eye, look_at, up, fov, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default framing holds the bounding sphere, with its 10% margin,
    /// in the narrower of the two fields of view: for a tall image the
    /// horizontal half-angle `atan(tan(θ/2) · w/h)`.
    #[test]
    fn default_framing_fits_the_narrower_field_of_view() {
        let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
        let radius = (hi - lo).length() * 0.5;
        for (w, h) in [(100, 1000), (1000, 100), (256, 256)] {
            let desc = CameraDescription {
                resolution: Some([w, h]),
                ..CameraDescription::default()
            };
            let cam = build_camera(&desc, lo, hi, Path::new("t.toml")).expect("camera");
            let half_y = 20f32.to_radians();
            let half = half_y.min((half_y.tan() * w as f32 / h as f32).atan());
            let seen = (radius / (cam.eye - cam.look_at).length()).asin();
            assert!(
                (seen.sin() * 1.1 - half.sin()).abs() < 1e-5 * half.sin(),
                "{w}x{h}: sphere at {seen} rad in a half-angle of {half}"
            );
        }
    }
}
