//! What a scene file says, as read (the TOML tables), and a mesh as its
//! loader left it (OBJ/MTL or glTF, as `tobj` models and materials), before
//! [`super::assemble`] turns them into a [`crate::scene::Scene`].

use crate::scene::texture::Texture;
use serde::Deserialize;
use std::path::PathBuf;

/// The `[camera]` table of a scene file; every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CameraDescription {
    pub(crate) eye: Option<[f32; 3]>,
    pub(crate) look_at: Option<[f32; 3]>,
    pub(crate) up: Option<[f32; 3]>,
    pub(crate) fov_y_deg: Option<f32>,
    pub(crate) resolution: Option<[u32; 2]>,
    pub(crate) background: Option<[f32; 3]>,
}

impl CameraDescription {
    /// These keys, and `other`'s where these are missing.
    pub(crate) fn or(self, other: Self) -> Self {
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
pub(crate) struct SceneDescription {
    pub(crate) obj: PathBuf,
    #[serde(default)]
    pub(crate) camera: CameraDescription,
    /// Lights without area (`[[light]]` tables).
    #[serde(default)]
    pub(crate) light: Vec<LightDescription>,
    /// Light from infinitely far away.
    pub(crate) environment: Option<EnvironmentDescription>,
    /// Materials of the OBJ/MTL or glTF made glossy (`[[material]]`).
    #[serde(default)]
    pub(crate) material: Vec<MaterialDescription>,
}

/// A `[[material]]` table: replaces how a named material of the mesh
/// scatters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MaterialDescription {
    /// The material's name in the MTL or glTF.
    pub(crate) name: String,
    /// `diffuse`, `plastic`, `metal`, `mirror` or `glass`.
    #[serde(rename = "type")]
    pub(crate) kind: String,
    /// Reflectance (diffuse, plastic), reflectance at normal incidence
    /// (metal, mirror) or transmission filter (glass).
    pub(crate) color: Option<[f32; 3]>,
    /// A metal's complex index preset (`gold`, `silver`, `copper`,
    /// `aluminium`), instead of `color`.
    pub(crate) metal: Option<String>,
    /// glTF-style roughness in [0, 1] (GGX α = roughness²).
    pub(crate) roughness: Option<f32>,
    /// Index of refraction (glass; a plastic's coat).
    pub(crate) ior: Option<f32>,
}

/// The `[environment]` table: a constant colour or an equirectangular map.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct EnvironmentDescription {
    /// Constant radiance.
    pub(crate) color: Option<[f32; 3]>,
    /// An equirectangular EXR (relative to the scene file).
    pub(crate) map: Option<PathBuf>,
    /// Multiplies the colour or the map (default 1).
    pub(crate) scale: Option<f32>,
    /// Turns the map about +y (degrees, default 0).
    pub(crate) rotation_deg: Option<f32>,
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

pub(crate) struct RawMesh {
    pub(crate) path: PathBuf,
    /// The OBJ and the MTL files it read.
    pub(crate) files: Vec<PathBuf>,
    pub(crate) models: Vec<tobj::Model>,
    pub(crate) materials: Vec<tobj::Material>,
    /// Hash of the OBJ and MTL bytes.
    pub(crate) hash: u64,
    /// What the checks of the text found ([`wavefront`]).
    pub(crate) warnings: Vec<String>,
    /// Decoded textures.
    pub(crate) textures: Vec<Texture>,
    /// Each material's diffuse texture (an index into `textures`).
    pub(crate) kd_maps: Vec<Option<u32>>,
}
