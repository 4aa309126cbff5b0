//! Loading a scene: a TOML description naming an OBJ (with its MTL) or a
//! glTF and a camera, a bare OBJ or glTF framed by a default camera, or one
//! of the scenes built into the binary.

use crate::error::{Error, Result};
use crate::io::input::{read_file, MAX_TOML_BYTES};
use crate::scene::description::{CameraDescription, LightDescription, RawMesh, SceneDescription};
use crate::scene::digest::{fnv1a, FNV_OFFSET};
use crate::scene::environment_map::{read_environment, reduce_rotation};
use crate::scene::limits::MAX_RESOLUTION;
use crate::scene::materials::apply_material;
use crate::scene::obj::{load_obj_file, parse_obj};
use crate::scene::world::Scene;
use std::path::{Path, PathBuf};

/// The embedded default scene.
/// The scenes built into the binary: (name, TOML, OBJ, MTL).
const BUILTIN: [(&str, &str, &str, &str); 3] = [
    (
        "cornell-box",
        include_str!("../../../../scenes/cornell-box/cornell-box.toml"),
        include_str!("../../../../scenes/cornell-box/cornell-box.obj"),
        include_str!("../../../../scenes/cornell-box/cornell-box.mtl"),
    ),
    (
        "cornell-glass",
        include_str!("../../../../scenes/cornell-glass/cornell-glass.toml"),
        include_str!("../../../../scenes/cornell-glass/cornell-glass.obj"),
        include_str!("../../../../scenes/cornell-glass/cornell-glass.mtl"),
    ),
    (
        "spot-room",
        include_str!("../../../../scenes/spot-room/spot-room.toml"),
        include_str!("../../../../scenes/spot-room/spot-room.obj"),
        include_str!("../../../../scenes/spot-room/spot-room.mtl"),
    ),
];

/// Names of the built-in scenes (the first is the default).
pub const BUILTIN_SCENES: [&str; 3] = [BUILTIN[0].0, BUILTIN[1].0, BUILTIN[2].0];

impl Scene {
    /// Loads a TOML scene description (`.toml`), a glTF 2.0 scene (`.gltf`,
    /// `.glb`) or a bare OBJ (anything else).
    pub fn load(path: &Path) -> Result<Self> {
        let is_toml = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if is_toml {
            let bytes = read_file(path, "scene file", MAX_TOML_BYTES)?;
            let text = String::from_utf8(bytes).map_err(|e| Error::SceneDescription {
                path: path.to_owned(),
                message: format!(
                    "not UTF-8 text (byte {}): is it a TOML file?",
                    e.utf8_error().valid_up_to()
                ),
            })?;
            let desc: SceneDescription = toml::from_str(&text).map_err(|e| Error::SceneDescription {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
            if desc.obj.as_os_str().is_empty() {
                return Err(Error::SceneDescription {
                    path: path.to_owned(),
                    message: "obj is an empty path: name the OBJ or glTF file".into(),
                });
            }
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
            // A turn is a turn: reduced here, in f64, before the map's
            // azimuths (f32) are offset by it.
            if let Some(e) = &mut desc.environment {
                e.rotation_deg = e
                    .rotation_deg
                    .map(|r| if r.is_finite() { reduce_rotation(r) } else { r });
            }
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
}

fn is_gltf(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
}

/// A glTF's meshes and materials, its first perspective camera as camera
/// keys, and its lights.
fn load_gltf_file(path: &Path) -> Result<(RawMesh, CameraDescription, Vec<LightDescription>)> {
    let g = crate::scene::gltf::load(path)?;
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
