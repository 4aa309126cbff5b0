//! glTF 2.0 scenes (`.gltf` with its buffers, or `.glb`), read with the
//! `gltf` crate and turned into what the OBJ path produces: triangle
//! meshes in world space, materials in MTL terms, the first perspective
//! camera and the `KHR_lights_punctual` lights.
//!
//! Mapping (documented in the README): `pbrMetallicRoughness` base colour
//! factor → diffuse reflectance; metallic ≥ ½ → a metal of the base colour
//! and the roughness (a mirror when 0); `KHR_materials_transmission` (> 0)
//! → glass of `KHR_materials_ior` (default 1.5) and the roughness, filtered
//! by the base colour; emissive factor × `KHR_materials_emissive_strength` → an area
//! light of that radiance; a diffuse material's or a metal's `baseColorTexture` (sRGB,
//! PNG or JPEG, in a buffer view, a data URI or a file; its sampler's wrap
//! modes; its `texCoord` set) times the factor → textured reflectance.
//! Numbers are radiometric in the renderer's units (no 683 lm/W). Other
//! textures are not read: their factors are used, with a warning per
//! material.

use crate::error::{Error, Result};
use crate::scene::texture::{Texture, Wrap};
use glam::{Mat3, Mat4, Vec3};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A glTF perspective camera in world space.
pub(crate) struct GltfCamera {
    pub eye: [f32; 3],
    pub look_at: [f32; 3],
    pub up: [f32; 3],
    /// Vertical field of view (degrees).
    pub fov_y_deg: f32,
    pub aspect: Option<f32>,
}

/// What a glTF file gives the scene.
pub(crate) struct GltfScene {
    pub models: Vec<tobj::Model>,
    pub materials: Vec<tobj::Material>,
    /// The first perspective camera.
    pub camera: Option<GltfCamera>,
    /// `KHR_lights_punctual` lights, in world space.
    pub lights: Vec<crate::scene::description::LightDescription>,
    pub warnings: Vec<String>,
    /// The files read (the glTF and its external buffers).
    pub files: Vec<PathBuf>,
    /// FNV-1a of every byte read.
    pub hash: u64,
    /// Decoded base colour textures.
    pub textures: Vec<Texture>,
    /// Each material's base colour texture (an index into `textures`).
    pub kd_maps: Vec<Option<u32>>,
}

/// Extensions whose absence would change the look, that simppm reads.
const SUPPORTED_REQUIRED: [&str; 5] = [
    "KHR_lights_punctual",
    "KHR_texture_transform",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
];

pub(crate) fn load(path: &Path) -> Result<GltfScene> {
    let err = |message: String| Error::Gltf {
        path: path.to_owned(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut hash = crate::scene::digest::fnv1a(crate::scene::digest::FNV_OFFSET, &bytes);
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| err(e.to_string()))?;
    let document = gltf.document;
    for ext in document.extensions_required() {
        if !SUPPORTED_REQUIRED.contains(&ext) {
            return Err(err(format!(
                "it requires the extension {ext}, which simppm does not read"
            )));
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut files = vec![path.to_owned()];
    for b in document.buffers() {
        if let gltf::buffer::Source::Uri(uri) = b.source() {
            if !uri.starts_with("data:") {
                let file = base.join(uri);
                if !file.exists() {
                    return Err(err(format!(
                        "buffer {} names {}, which does not exist",
                        b.index(),
                        file.display()
                    )));
                }
                files.push(file);
            }
        }
    }
    let buffers = gltf::import_buffers(&document, Some(base), gltf.blob).map_err(|e| err(e.to_string()))?;
    for b in &buffers {
        hash = crate::scene::digest::fnv1a(hash, &b.0);
    }
    for (i, b) in document.buffers().enumerate() {
        if buffers[i].0.len() < b.length() {
            return Err(err(format!(
                "buffer {i} holds {} bytes, fewer than its byteLength {}",
                buffers[i].0.len(),
                b.length()
            )));
        }
    }
    check_accessors(&document, &buffers).map_err(err)?;

    let mut warnings = Vec::new();
    let materials = document
        .materials()
        .map(|m| material(&m, path, &mut warnings))
        .collect::<Vec<_>>();
    let mut textures = Textures::default();
    let mut kd_maps = Vec::with_capacity(materials.len());
    for (m, converted) in document.materials().zip(&materials) {
        // Diffuse surfaces and metals take the base colour texture.
        let textured = matches!(converted.illumination_model, Some(2 | 5));
        kd_maps.push(match m.pbr_metallic_roughness().base_color_texture() {
            Some(info) if textured => {
                let index = textures.get(&info, &buffers, base, path, &mut files, &mut hash)?;
                crate::scene::texture::check_reflectance_texture(
                    &mut textures.decoded[index as usize],
                    &converted.name,
                    &mut warnings,
                );
                Some(index)
            }
            _ => None,
        });
    }
    let mut out = GltfScene {
        models: Vec::new(),
        materials,
        camera: None,
        lights: Vec::new(),
        warnings,
        files,
        hash,
        textures: textures.decoded,
        kd_maps,
    };
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| err("it has no scene".into()))?;
    let mut ancestors = vec![false; document.nodes().len()];
    for node in scene.nodes() {
        visit(&node, Mat4::IDENTITY, &buffers, &mut out, path, &mut ancestors)?;
    }
    if out.models.is_empty() {
        return Err(err("no triangles in its scene".into()));
    }
    Ok(out)
}

/// Every accessor lies within its buffer view and every view within its
/// buffer (the `gltf` crate's readers index without checking).
fn check_accessors(
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
) -> std::result::Result<(), String> {
    for view in document.views() {
        let len = buffers[view.buffer().index()].0.len();
        if view
            .offset()
            .checked_add(view.length())
            .is_none_or(|end| end > len)
        {
            return Err(format!(
                "buffer view {} reaches past the end of its buffer",
                view.index()
            ));
        }
    }
    for a in document.accessors() {
        if a.sparse().is_some() {
            return Err(format!(
                "accessor {} is sparse, which simppm does not read",
                a.index()
            ));
        }
        let Some(view) = a.view() else {
            continue;
        };
        let size = a.size();
        let stride = view.stride().unwrap_or(size);
        let end = if a.count() == 0 {
            Some(0)
        } else {
            (a.count() - 1)
                .checked_mul(stride)
                .and_then(|v| v.checked_add(size))
                .and_then(|v| v.checked_add(a.offset()))
        };
        if end.is_none_or(|e| e > view.length()) {
            return Err(format!(
                "accessor {} ({} elements) reaches past the end of buffer view {}",
                a.index(),
                a.count(),
                view.index()
            ));
        }
    }
    Ok(())
}

fn material(m: &gltf::Material<'_>, path: &Path, warnings: &mut Vec<String>) -> tobj::Material {
    let name = m
        .name()
        .map_or_else(|| format!("material {}", m.index().unwrap_or(0)), str::to_owned);
    let pbr = m.pbr_metallic_roughness();
    let [r, g, b, _] = pbr.base_color_factor();
    let base = [r, g, b];
    let strength = m.emissive_strength().unwrap_or(1.0);
    let emissive = m.emissive_factor().map(|c| c * strength);
    let mut ignored = BTreeSet::new();
    let mut out = tobj::Material {
        name: name.clone(),
        emissive: Some(emissive),
        ..Default::default()
    };
    let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor());
    if transmission > 0.0 {
        out.illumination_model = Some(7);
        out.optical_density = Some(m.ior().unwrap_or(1.5));
        out.unknown_param.insert("Tf".into(), format!("{r} {g} {b}"));
        if transmission < 1.0 {
            ignored.insert(format!("transmission {transmission} (treated as 1)"));
        }
        // Rough glass (GGX α = roughness²), as MTL's Pr says it.
        out.unknown_param
            .insert("Pr".into(), pbr.roughness_factor().to_string());
    } else if pbr.metallic_factor() >= 0.5 {
        out.illumination_model = Some(5);
        out.specular = Some(base);
        // A rough metal of the base colour (Schlick's Fresnel from it).
        out.unknown_param
            .insert("Pr".into(), pbr.roughness_factor().to_string());
        if pbr.metallic_factor() < 1.0 {
            ignored.insert(format!("metallic {} (a mirror here)", pbr.metallic_factor()));
        }
    } else {
        out.illumination_model = Some(2);
        out.diffuse = Some(base);
        if pbr.metallic_factor() > 0.0 {
            ignored.insert(format!("metallic {} (diffuse here)", pbr.metallic_factor()));
        }
    }
    if pbr.base_color_texture().is_some() && out.illumination_model == Some(7) {
        ignored.insert("baseColorTexture of glass (its factor is used)".to_string());
    }
    if pbr.metallic_roughness_texture().is_some() {
        ignored.insert("metallicRoughnessTexture".to_string());
    }
    if m.normal_texture().is_some() {
        ignored.insert("normalTexture".to_string());
    }
    if m.emissive_texture().is_some() {
        ignored.insert("emissiveTexture (its factor is used)".to_string());
    }
    if m.alpha_mode() != gltf::material::AlphaMode::Opaque {
        ignored.insert("alphaMode (opaque here)".to_string());
    }
    if !ignored.is_empty() {
        warnings.push(format!(
            "{}: material '{name}': approximated or ignored {}",
            path.display(),
            ignored.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    out
}

/// The textures decoded so far: each glTF texture (image and sampler) with
/// each `KHR_texture_transform` once.
#[derive(Default)]
struct Textures {
    decoded: Vec<Texture>,
    /// glTF texture index and transform (offset, rotation, scale bits) of
    /// each of `decoded`.
    of: Vec<(usize, [u32; 5])>,
}

impl Textures {
    /// The index (in `decoded`) of the texture `info` names, with its
    /// transform, decoding its image.
    fn get(
        &mut self,
        info: &gltf::texture::Info<'_>,
        buffers: &[gltf::buffer::Data],
        base: &Path,
        path: &Path,
        files: &mut Vec<PathBuf>,
        hash: &mut u64,
    ) -> Result<u32> {
        let t = info.texture();
        let (offset, rotation, scale) = match info.texture_transform() {
            Some(x) => (x.offset(), x.rotation(), x.scale()),
            None => ([0.0; 2], 0.0, [1.0; 2]),
        };
        let key = (
            t.index(),
            [offset[0], offset[1], rotation, scale[0], scale[1]].map(f32::to_bits),
        );
        if ![offset[0], offset[1], rotation, scale[0], scale[1]]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(Error::Gltf {
                path: path.to_owned(),
                message: format!(
                    "texture {}: KHR_texture_transform has a non-finite value",
                    t.index()
                ),
            });
        }
        if let Some(k) = self.of.iter().position(|k| *k == key) {
            return Ok(k as u32);
        }
        if let Some(k) = self.of.iter().position(|k| k.0 == t.index()) {
            // The same image under another transform.
            let mut texture = self.decoded[k].clone();
            (texture.offset, texture.rotation, texture.scale) = (offset.into(), rotation, scale.into());
            self.decoded.push(texture);
            self.of.push(key);
            return Ok(self.decoded.len() as u32 - 1);
        }
        let err = |message: String| Error::Gltf {
            path: path.to_owned(),
            message,
        };
        let image = t.source();
        let what = format!("image {}", image.index());
        let embedded = || PathBuf::from(format!("{} ({what})", path.display()));
        let (bytes, named) = match image.source() {
            gltf::image::Source::View { view, .. } => {
                // check_accessors has checked every view against its buffer.
                let data = &buffers[view.buffer().index()].0;
                (
                    data[view.offset()..view.offset() + view.length()].to_vec(),
                    embedded(),
                )
            }
            gltf::image::Source::Uri { uri, .. } => match uri.strip_prefix("data:") {
                Some(rest) => {
                    let Some((_, encoded)) = rest.split_once(";base64,") else {
                        return Err(err(format!("{what}: a data URI that is not base64")));
                    };
                    let bytes = base64::decode(encoded).map_err(|e| err(format!("{what}: {e}")))?;
                    (bytes, embedded())
                }
                None => {
                    let file = base.join(percent_decode(uri));
                    let bytes = std::fs::read(&file)
                        .map_err(|e| err(format!("{what} names {}: {e}", file.display())))?;
                    files.push(file.clone());
                    (bytes, file)
                }
            },
        };
        *hash = crate::scene::digest::fnv1a(*hash, &bytes);
        let mut texture = Texture::decode(&named, &bytes)?;
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        };
        let sampler = t.sampler();
        texture.wrap = [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())];
        (texture.offset, texture.rotation, texture.scale) = (offset.into(), rotation, scale.into());
        self.decoded.push(texture);
        self.of.push(key);
        Ok(self.decoded.len() as u32 - 1)
    }
}

/// A relative URI's `%XX` escapes decoded (`my%20wood.png`); anything
/// malformed is kept as it is.
fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        match (
            b[i],
            b.get(i + 1).and_then(|&c| hex(c)),
            b.get(i + 2).and_then(|&c| hex(c)),
        ) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                i += 3;
            }
            (c, _, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8(out).unwrap_or_else(|_| uri.to_string())
}

/// Whether `accessor` holds elements of `dimensions` with one of `types`.
fn accessor_is(
    accessor: &gltf::Accessor<'_>,
    dimensions: gltf::accessor::Dimensions,
    types: &[gltf::accessor::DataType],
) -> bool {
    accessor.dimensions() == dimensions && types.contains(&accessor.data_type()) && !accessor.normalized()
}

fn visit(
    node: &gltf::Node<'_>,
    parent: Mat4,
    buffers: &[gltf::buffer::Data],
    out: &mut GltfScene,
    path: &Path,
    ancestors: &mut [bool],
) -> Result<()> {
    let err = |message: String| Error::Gltf {
        path: path.to_owned(),
        message,
    };
    if std::mem::replace(&mut ancestors[node.index()], true) {
        return Err(err(format!(
            "node {} is its own ancestor: the node hierarchy must be a tree",
            node.index()
        )));
    }
    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if !world.is_finite() {
        return Err(err(format!("node {} has a non-finite transform", node.index())));
    }
    if let Some(mesh) = node.mesh() {
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        let flip = world.determinant() < 0.0;
        for (k, prim) in mesh.primitives().enumerate() {
            let name = format!("{} primitive {k}", mesh.name().unwrap_or("mesh"));
            if prim.mode() != gltf::mesh::Mode::Triangles {
                out.warnings.push(format!(
                    "{}: {name}: mode {:?} is not triangles: skipped",
                    path.display(),
                    prim.mode()
                ));
                continue;
            }
            use gltf::accessor::{DataType, Dimensions};
            for (semantic, accessor) in prim.attributes() {
                let ok = match semantic {
                    gltf::Semantic::Positions | gltf::Semantic::Normals => {
                        accessor_is(&accessor, Dimensions::Vec3, &[DataType::F32])
                    }
                    gltf::Semantic::TexCoords(_) => {
                        accessor_is(&accessor, Dimensions::Vec2, &[DataType::F32])
                            || (accessor.dimensions() == Dimensions::Vec2
                                && accessor.normalized()
                                && [DataType::U8, DataType::U16].contains(&accessor.data_type()))
                    }
                    _ => true,
                };
                if !ok {
                    let wanted = if matches!(semantic, gltf::Semantic::TexCoords(_)) {
                        "VEC2 of 32-bit floats or of normalized 8- or 16-bit integers"
                    } else {
                        "VEC3 of 32-bit floats (quantized meshes are not supported)"
                    };
                    return Err(err(format!(
                        "{name}: {semantic:?} is {:?} of {:?}; simppm reads {wanted}",
                        accessor.dimensions(),
                        accessor.data_type()
                    )));
                }
            }
            if let Some(indices) = prim.indices() {
                if !accessor_is(
                    &indices,
                    Dimensions::Scalar,
                    &[DataType::U8, DataType::U16, DataType::U32],
                ) {
                    return Err(err(format!(
                        "{name}: indices are {:?} of {:?}; glTF indices are unsigned integer scalars",
                        indices.dimensions(),
                        indices.data_type()
                    )));
                }
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
            let Some(positions) = reader.read_positions() else {
                return Err(err(format!("{name} has no POSITION")));
            };
            let positions: Vec<Vec3> = positions.map(|p| world.transform_point3(Vec3::from(p))).collect();
            if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
                return Err(err(format!("{name}: vertex {i} has a non-finite coordinate")));
            }
            let normals: Vec<f32> = match reader.read_normals() {
                Some(n) => n
                    .flat_map(|n| (normal_matrix * Vec3::from(n)).normalize_or_zero().to_array())
                    .collect(),
                None => Vec::new(),
            };
            if !normals.is_empty() && normals.len() != positions.len() * 3 {
                return Err(err(format!("{name}: NORMAL and POSITION differ in count")));
            }
            let mut indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..positions.len() as u32).collect(),
            };
            if let Some(&i) = indices.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(err(format!(
                    "{name}: index {i} is out of range ({} vertices)",
                    positions.len()
                )));
            }
            if !indices.len().is_multiple_of(3) {
                return Err(err(format!(
                    "{name}: {} indices do not make whole triangles",
                    indices.len()
                )));
            }
            if flip {
                // A mirroring transform turns the winding: keep the front.
                for t in indices.chunks_exact_mut(3) {
                    t.swap(1, 2);
                }
            }
            // The base colour texture's coordinate set, flipped to OBJ's
            // convention (v up) as the rest of the mesh path expects.
            let set = prim
                .material()
                .pbr_metallic_roughness()
                .base_color_texture()
                .map(|info| {
                    info.texture_transform()
                        .and_then(|x| x.tex_coord())
                        .unwrap_or(info.tex_coord())
                });
            let texcoords: Vec<f32> = match set.and_then(|set| reader.read_tex_coords(set)) {
                Some(t) => t.into_f32().flat_map(|[u, v]| [u, 1.0 - v]).collect(),
                None => Vec::new(),
            };
            if !texcoords.is_empty() && texcoords.len() != positions.len() * 2 {
                return Err(err(format!("{name}: TEXCOORD and POSITION differ in count")));
            }
            out.models.push(tobj::Model {
                mesh: tobj::Mesh {
                    positions: positions.iter().flat_map(|p| p.to_array()).collect(),
                    normals,
                    texcoords,
                    indices,
                    material_id: prim.material().index(),
                    ..Default::default()
                },
                name,
            });
        }
    }
    let position = world.transform_point3(Vec3::ZERO);
    // glTF cameras and lights look along their node's −z, up along +y.
    let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
    if let Some(camera) = node.camera() {
        if out.camera.is_none() {
            if let gltf::camera::Projection::Perspective(p) = camera.projection() {
                let up = world.transform_vector3(Vec3::Y).normalize_or_zero();
                out.camera = Some(GltfCamera {
                    eye: position.to_array(),
                    look_at: (position + forward).to_array(),
                    up: up.to_array(),
                    fov_y_deg: p.yfov().to_degrees(),
                    aspect: p.aspect_ratio(),
                });
            } else {
                out.warnings.push(format!(
                    "{}: an orthographic camera is not supported: skipped",
                    path.display()
                ));
            }
        }
    }
    if let Some(light) = node.light() {
        use gltf::khr_lights_punctual::Kind;
        let color = light.color();
        let intensity = light.intensity();
        let mut spec = crate::scene::description::LightDescription {
            kind: String::new(),
            position: Some(position.to_array()),
            direction: Some(forward.to_array()),
            look_at: None,
            color: Some(color),
            intensity,
            inner_cone_deg: None,
            outer_cone_deg: None,
        };
        match light.kind() {
            Kind::Point => {
                spec.kind = "point".into();
                spec.direction = None;
            }
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                spec.kind = "spot".into();
                spec.inner_cone_deg = Some(inner_cone_angle.to_degrees());
                spec.outer_cone_deg = Some(outer_cone_angle.to_degrees());
            }
            Kind::Directional => {
                spec.kind = "directional".into();
                spec.position = None;
            }
        }
        out.lights.push(spec);
    }
    for child in node.children() {
        visit(&child, world, buffers, out, path, ancestors)?;
    }
    ancestors[node.index()] = false;
    Ok(())
}
