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
//! modes; its `texCoord` set) times the factor → textured reflectance;
//! `COLOR_0` multiplies the base colour per vertex (interpolated over each
//! triangle; glass takes the primitive's average into its filter, with a
//! warning when it varies); the
//! default morph weights (the node's, else the mesh's) move positions and
//! normals; `EXT_mesh_gpu_instancing` places each instance.
//! Numbers are radiometric in the renderer's units (no 683 lm/W). Other
//! textures are not read: their factors are used, with a warning per
//! material; every other extension in `extensionsUsed` gets a warning.
//!
//! Nothing the file says is trusted before it is checked: the document is
//! validated (cameras, images, strides, the node hierarchy, factor ranges)
//! before the `gltf` crate's accessors that unwrap touch it, accessors are
//! read here with every bound checked, the hierarchy is walked without
//! recursion and the instanced size is bounded before anything is expanded.
//!
//! URIs: one resolver ([`resolve_uri`]) serves loading and the inputs list
//! ([`GltfScene::files`], every buffer and image file the glTF names, read
//! or not). `data:` URIs are decoded in place; any other URI is a relative
//! reference, percent-decoded per RFC 3986 and resolved against the glTF's
//! folder. Absolute paths and URIs with a scheme (`/x`, `C:\x`, `file:`,
//! `http:`) are refused: they point outside what the user handed over and
//! make the scene unportable. `..` that leaves the folder is read, with a
//! warning (asset libraries share texture folders that way). Files must be
//! regular files; a buffer reads at most its `byteLength`.

use crate::error::{Error, Result};
use crate::scene::texture::{Texture, Wrap};
use glam::{Mat3, Mat4, Quat, Vec3};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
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
    /// The files the glTF names (itself, every external buffer and image,
    /// read or not): the command's inputs.
    pub files: Vec<PathBuf>,
    /// FNV-1a of every byte read.
    pub hash: u64,
    /// Decoded base colour textures.
    pub textures: Vec<Texture>,
    /// Each material's base colour texture (an index into `textures`).
    pub kd_maps: Vec<Option<u32>>,
}

/// Extensions whose absence would change the look, that simppm reads.
const SUPPORTED_REQUIRED: [&str; 6] = [
    "KHR_lights_punctual",
    "KHR_texture_transform",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
    "EXT_mesh_gpu_instancing",
];

/// The most triangles (and vertices) a glTF may expand to, instances
/// counted: about 8 GiB of triangles, checked before anything is expanded.
pub(crate) const MAX_TRIANGLES: u64 = 1 << 26;

/// How far a node matrix's last row may be from 0 0 0 1.
const AFFINE_TOLERANCE: f32 = 1e-5;

/// What the `gltf` crate drops without its `extensions` feature: the
/// nodes' `EXT_mesh_gpu_instancing`.
#[derive(serde::Deserialize, Default)]
struct RawRoot {
    #[serde(default)]
    nodes: Vec<RawNode>,
}

#[derive(serde::Deserialize, Default)]
struct RawNode {
    #[serde(default)]
    extensions: Option<RawNodeExtensions>,
}

#[derive(serde::Deserialize, Default)]
struct RawNodeExtensions {
    #[serde(rename = "EXT_mesh_gpu_instancing")]
    instancing: Option<RawInstancing>,
}

#[derive(serde::Deserialize, Default)]
struct RawInstancing {
    #[serde(default)]
    attributes: BTreeMap<String, usize>,
}

/// Where a buffer's or an image's bytes are.
enum Source {
    /// The `.glb`'s binary chunk.
    Blob,
    /// A buffer view (images only): its buffer, offset and length.
    View {
        buffer: usize,
        offset: usize,
        length: usize,
    },
    /// A base64 `data:` URI's payload.
    Data(String),
    /// A file.
    File(PathBuf),
}

pub(crate) fn load(path: &Path) -> Result<GltfScene> {
    let err = |message: String| Error::Gltf {
        path: path.to_owned(),
        message,
    };
    let bytes = read_regular(path, None).map_err(err)?;
    let mut hash = crate::scene::digest::fnv1a(crate::scene::digest::FNV_OFFSET, &bytes);
    let gltf = gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| err(e.to_string()))?;
    {
        // The crate's validation, less its refusal of required extensions
        // it does not know but simppm reads.
        use gltf::json::validation::{Error as Invalid, Validate};
        let root = gltf.document.as_json();
        let mut errors = Vec::new();
        root.validate(root, gltf::json::Path::new, &mut |p, e| errors.push((p(), e)));
        errors.retain(|(p, e)| {
            !(matches!(e, Invalid::Unsupported)
                && p.as_str().starts_with("extensionsRequired")
                && p.as_str().ends_with("= \"EXT_mesh_gpu_instancing\""))
        });
        if !errors.is_empty() {
            return Err(err(gltf::Error::Validation(errors).to_string()));
        }
    }
    let raw: RawRoot = {
        let json = if bytes.starts_with(b"glTF") {
            gltf::binary::Glb::from_slice(&bytes)
                .map_err(|e| err(e.to_string()))?
                .json
                .into_owned()
        } else {
            bytes.clone()
        };
        serde_json::from_slice(&json).map_err(|e| err(format!("EXT_mesh_gpu_instancing: {e}")))?
    };
    let document = gltf.document;
    for ext in document.extensions_required() {
        if !SUPPORTED_REQUIRED.contains(&ext) {
            return Err(err(format!(
                "it requires the extension {ext}, which simppm does not read"
            )));
        }
    }
    let mut warnings = Vec::new();
    for ext in document.extensions_used().collect::<BTreeSet<_>>() {
        if !SUPPORTED_REQUIRED.contains(&ext) {
            warnings.push(format!(
                "{}: extension {ext} (in extensionsUsed) is not implemented: ignored, so the scene \
                 may look other than intended",
                path.display()
            ));
        }
    }
    validate(&document).map_err(err)?;
    if document.animations().next().is_some() {
        warnings.push(format!(
            "{}: animations are not played: the scene renders as its nodes stand, with the \
             default morph weights",
            path.display()
        ));
    }
    if document.skins().next().is_some() {
        warnings.push(format!(
            "{}: skins are not applied: skinned meshes render in their bind pose",
            path.display()
        ));
    }

    // Every file the glTF names, through the one resolver.
    let base = path.parent().unwrap_or(Path::new("."));
    let mut files = vec![path.to_owned()];
    let add_file = |source: &Source, files: &mut Vec<PathBuf>| {
        if let Source::File(f) = source {
            if !files.contains(f) {
                files.push(f.clone());
            }
        }
    };
    let mut buffer_sources = Vec::new();
    for b in document.buffers() {
        let what = format!("buffer {}", b.index());
        let source = match b.source() {
            gltf::buffer::Source::Bin => Source::Blob,
            gltf::buffer::Source::Uri(uri) => {
                resolve_uri(uri, base, &what, path, &mut warnings).map_err(err)?
            }
        };
        add_file(&source, &mut files);
        buffer_sources.push(source);
    }
    let mut image_sources = Vec::new();
    for (i, image) in document.as_json().images.iter().enumerate() {
        let what = format!("image {i}");
        let source = match (&image.uri, image.buffer_view) {
            (Some(uri), None) => resolve_uri(uri, base, &what, path, &mut warnings).map_err(err)?,
            (None, Some(view)) => {
                let v = document
                    .views()
                    .nth(view.value())
                    .ok_or_else(|| err(format!("{what}: no buffer view {}", view.value())))?;
                Source::View {
                    buffer: v.buffer().index(),
                    offset: v.offset(),
                    length: v.length(),
                }
            }
            (Some(_), Some(_)) => {
                return Err(err(format!(
                    "{what} has both a uri and a bufferView; glTF allows one"
                )))
            }
            (None, None) => return Err(err(format!("{what} has neither a uri nor a bufferView"))),
        };
        add_file(&source, &mut files);
        image_sources.push(source);
    }

    let mut blob = gltf.blob;
    let mut buffers: Vec<Vec<u8>> = Vec::with_capacity(buffer_sources.len());
    for (b, source) in document.buffers().zip(&buffer_sources) {
        let i = b.index();
        let length = b.length();
        let mut data = match source {
            Source::Blob => blob.take().ok_or_else(|| {
                err(format!(
                    "buffer {i} has no uri, and the file has no binary chunk (or it serves an earlier buffer)"
                ))
            })?,
            Source::Data(encoded) => {
                base64::decode(encoded).map_err(|e| err(format!("buffer {i}: data URI: {e}")))?
            }
            Source::File(file) => {
                read_regular(file, Some(length as u64)).map_err(|e| err(format!("buffer {i}: {e}")))?
            }
            Source::View { .. } => Vec::new(),
        };
        if data.len() < length {
            return Err(err(format!(
                "buffer {i} holds {} bytes, fewer than its byteLength {length}",
                data.len()
            )));
        }
        data.truncate(length);
        hash = crate::scene::digest::fnv1a(hash, &data);
        buffers.push(data);
    }
    check_accessors(&document, &buffers).map_err(err)?;

    let materials = document
        .materials()
        .map(|m| material(&m, path, &mut warnings))
        .collect::<Result<Vec<_>>>()?;
    let mut textures = Textures::default();
    let mut kd_maps = Vec::with_capacity(materials.len());
    for (m, converted) in document.materials().zip(&materials) {
        // Diffuse surfaces and metals take the base colour texture.
        let textured = matches!(converted.illumination_model, Some(2 | 5));
        kd_maps.push(match m.pbr_metallic_roughness().base_color_texture() {
            Some(info) if textured => {
                let index = textures.get(&info, &buffers, &image_sources, path, &mut hash)?;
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
    check_hierarchy(&document, &scene).map_err(err)?;
    let mut loader = Loader {
        path,
        buffers: &buffers,
        raw: &raw,
        out: &mut out,
        coloured: BTreeMap::new(),
        range_warned: false,
    };
    loader.check_size(&document, &scene).map_err(err)?;
    // Depth first, parents before children, without recursion (the
    // hierarchy is a forest: check_hierarchy).
    let mut stack: Vec<(gltf::Node<'_>, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse();
    while let Some((node, parent)) = stack.pop() {
        let world = loader.node(&document, &node, parent)?;
        let children: Vec<_> = node.children().collect();
        stack.extend(children.into_iter().rev().map(|c| (c, world)));
    }
    if out.models.is_empty() {
        return Err(err("no triangles in its scene".into()));
    }
    Ok(out)
}

/// A file's bytes, if it is a regular file (not a FIFO, a device or a
/// directory), at most `declared` of them (a buffer's `byteLength`; it must
/// hold that many), else the size it had when looked at.
fn read_regular(file: &Path, declared: Option<u64>) -> std::result::Result<Vec<u8>, String> {
    let meta = std::fs::metadata(file).map_err(|e| format!("{}: {e}", file.display()))?;
    if !meta.is_file() {
        return Err(format!(
            "{} is not a regular file (a device, a FIFO or a directory): simppm reads only files",
            file.display()
        ));
    }
    let limit = match declared {
        Some(n) if meta.len() < n => {
            return Err(format!(
                "{} holds {} bytes, fewer than its byteLength {n}",
                file.display(),
                meta.len()
            ))
        }
        Some(n) => n,
        None => meta.len(),
    };
    let f = std::fs::File::open(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut bytes = Vec::with_capacity(limit.min(1 << 30) as usize);
    f.take(limit)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{}: {e}", file.display()))?;
    if declared.is_some_and(|n| (bytes.len() as u64) < n) {
        return Err(format!(
            "{} holds {} bytes, fewer than its byteLength {limit}",
            file.display(),
            bytes.len()
        ));
    }
    Ok(bytes)
}

/// Where a buffer's or an image's `uri` points: a `data:` URI's base64
/// payload, or a file: the URI as a relative reference (RFC 3986: ends at
/// `?` or `#`, `.` and `..` segments removed, each segment
/// percent-decoded) resolved against `base`, the glTF's folder. Absolute
/// references and URIs with a scheme are refused; `..` leaving the folder
/// is followed, with a warning.
fn resolve_uri(
    uri: &str,
    base: &Path,
    what: &str,
    path: &Path,
    warnings: &mut Vec<String>,
) -> std::result::Result<Source, String> {
    if uri.get(..5).is_some_and(|s| s.eq_ignore_ascii_case("data:")) {
        let Some((_, encoded)) = uri[5..].split_once(";base64,") else {
            return Err(format!("{what}: a data URI that is not base64"));
        };
        return Ok(Source::Data(encoded.to_owned()));
    }
    let reference = &uri[..uri.find(['?', '#']).unwrap_or(uri.len())];
    let first_segment = &reference[..reference.find('/').unwrap_or(reference.len())];
    if reference.starts_with('/') || reference.starts_with('\\') || first_segment.contains(':') {
        return Err(format!(
            "{what}: uri {uri:?} is absolute or has a scheme; simppm reads only files named \
             relative to the glTF's folder"
        ));
    }
    let mut segments: Vec<String> = Vec::new();
    let mut up = 0usize;
    for raw in reference.split('/') {
        let segment = percent_decode(raw).ok_or_else(|| {
            format!("{what}: uri {uri:?}: its percent-escapes decode to bytes that are not UTF-8")
        })?;
        match segment.as_str() {
            "" | "." => {}
            ".." => {
                if segments.pop().is_none() {
                    up += 1;
                }
            }
            _ if segment.contains(['/', '\0']) => {
                return Err(format!(
                    "{what}: uri {uri:?}: a segment decodes to a '/' or a NUL, which no file name holds"
                ))
            }
            _ => segments.push(segment),
        }
    }
    if segments.is_empty() {
        return Err(format!("{what}: uri {uri:?} names no file"));
    }
    let mut file = base.to_path_buf();
    for _ in 0..up {
        file.push("..");
    }
    file.extend(&segments);
    if up > 0 {
        warnings.push(format!(
            "{}: {what}: uri {uri:?} leaves the glTF's folder: reading {}",
            path.display(),
            file.display()
        ));
    }
    Ok(Source::File(file))
}

/// A URI segment's `%XX` escapes decoded (`my%20wood.png`); a `%` not
/// followed by two hex digits is kept as it is. `None` when the result is
/// not UTF-8.
fn percent_decode(segment: &str) -> Option<String> {
    let b = segment.as_bytes();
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
    String::from_utf8(out).ok()
}

/// What the `gltf` crate's accessors unwrap, and what glTF bounds:
/// cameras (the projection their type names, a field of view and aspect
/// ratio in range), node matrices (affine), lights (colour, intensity,
/// range, cone angles).
fn validate(document: &gltf::Document) -> std::result::Result<(), String> {
    use gltf::json::camera::Type;
    use gltf::json::validation::Checked;
    let json = document.as_json();
    for (i, c) in json.cameras.iter().enumerate() {
        match (&c.type_, &c.perspective, &c.orthographic) {
            (Checked::Valid(Type::Perspective), Some(p), _) => {
                if !(p.yfov.is_finite() && p.yfov > 0.0 && p.yfov < std::f32::consts::PI) {
                    return Err(format!(
                        "camera {i}: perspective.yfov is {}; it must lie between 0 and π radians",
                        p.yfov
                    ));
                }
                if let Some(a) = p.aspect_ratio {
                    if !(a.is_finite() && a > 0.0) {
                        return Err(format!(
                            "camera {i}: perspective.aspectRatio is {a}; it must be positive"
                        ));
                    }
                }
            }
            (Checked::Valid(Type::Orthographic), _, Some(_)) => {}
            (Checked::Valid(t), _, _) => {
                let t = if matches!(t, Type::Perspective) {
                    "perspective"
                } else {
                    "orthographic"
                };
                return Err(format!("camera {i} has type \"{t}\" but no \"{t}\" object"));
            }
            (Checked::Invalid, _, _) => return Err(format!("camera {i} has an invalid type")),
        }
    }
    for (i, n) in json.nodes.iter().enumerate() {
        if let Some(m) = n.matrix {
            if !m.iter().all(|v| v.is_finite()) {
                return Err(format!("node {i}: matrix has a non-finite element"));
            }
            let row = [m[3], m[7], m[11], m[15] - 1.0];
            if row.iter().any(|v| v.abs() > AFFINE_TOLERANCE) {
                return Err(format!(
                    "node {i}: matrix's last row is {} {} {} {}, not 0 0 0 1: glTF node matrices \
                     are affine (column-major: elements 3, 7, 11 and 15)",
                    m[3], m[7], m[11], m[15]
                ));
            }
        }
    }
    for light in document.lights().into_iter().flatten() {
        use gltf::khr_lights_punctual::Kind;
        let i = light.index();
        let name = light.name().map_or_else(String::new, |n| format!(" '{n}'"));
        let what = format!("KHR_lights_punctual light {i}{name}");
        let color = Vec3::from(light.color());
        if !color.is_finite() || color.min_element() < 0.0 {
            return Err(format!(
                "{what}: color {:?} must be finite and non-negative",
                color.to_array()
            ));
        }
        let intensity = light.intensity();
        if !(intensity.is_finite() && intensity >= 0.0) {
            return Err(format!(
                "{what}: intensity must be a non-negative number, got {intensity}"
            ));
        }
        if (color * intensity).max_element() > crate::scene::limits::MAX_RADIANCE {
            return Err(format!(
                "{what}: color × intensity is above {:e}, beyond which the image's sums can overflow",
                crate::scene::limits::MAX_RADIANCE
            ));
        }
        if let Some(range) = light.range() {
            if !(range.is_finite() && range > 0.0) {
                return Err(format!("{what}: range must be a positive number, got {range}"));
            }
        }
        if let Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } = light.kind()
        {
            let (inner, outer) = (inner_cone_angle, outer_cone_angle);
            if !(0.0 <= inner && inner < outer && outer <= std::f32::consts::FRAC_PI_2) {
                return Err(format!(
                    "{what}: spot.innerConeAngle {inner} and spot.outerConeAngle {outer} must \
                     satisfy 0 ≤ inner < outer ≤ π/2"
                ));
            }
        }
    }
    Ok(())
}

/// The node hierarchy is a forest (glTF: "disjoint, strict trees"): no
/// node listed twice among one node's children, none with two parents,
/// no cycle, and the scene's roots listed once and parentless.
fn check_hierarchy(document: &gltf::Document, scene: &gltf::Scene<'_>) -> std::result::Result<(), String> {
    let n = document.nodes().len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for node in document.nodes() {
        for child in node.children() {
            let c = child.index();
            match parent[c] {
                Some(p) if p == node.index() => {
                    return Err(format!(
                        "node {p} lists node {c} twice among its children: the node hierarchy must be a tree"
                    ))
                }
                Some(p) => {
                    return Err(format!(
                        "node {c} is a child of node {p} and of node {}: a glTF node has at most one parent",
                        node.index()
                    ))
                }
                None => parent[c] = Some(node.index()),
            }
        }
    }
    // 0: not seen; 1: on the current walk up; 2: reaches a root.
    let mut state = vec![0u8; n];
    for start in 0..n {
        let mut walk = Vec::new();
        let mut at = Some(start);
        while let Some(i) = at {
            match state[i] {
                2 => break,
                1 => {
                    return Err(format!(
                        "node {i} is its own ancestor: the node hierarchy must be a tree"
                    ))
                }
                _ => {
                    state[i] = 1;
                    walk.push(i);
                    at = parent[i];
                }
            }
        }
        for i in walk {
            state[i] = 2;
        }
    }
    let s = scene.index();
    let mut root = vec![false; n];
    for r in scene.nodes() {
        let i = r.index();
        if std::mem::replace(&mut root[i], true) {
            return Err(format!("scene {s} lists node {i} twice"));
        }
        if let Some(p) = parent[i] {
            return Err(format!(
                "node {i} is a root of scene {s} and a child of node {p}: a scene's nodes must be roots"
            ));
        }
    }
    Ok(())
}

/// Every accessor lies within its buffer view and every view within its
/// buffer, with a stride no shorter than an element.
fn check_accessors(document: &gltf::Document, buffers: &[Vec<u8>]) -> std::result::Result<(), String> {
    for view in document.views() {
        let len = buffers.get(view.buffer().index()).map_or(0, Vec::len);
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
        if a.count() == 0 {
            return Err(format!(
                "accessor {}: count is 0; glTF requires at least 1",
                a.index()
            ));
        }
        let Some(view) = a.view() else {
            // All zeros: bounded, since nothing backs them.
            if a.count() as u64 > 3 * MAX_TRIANGLES {
                return Err(format!(
                    "accessor {} has no bufferView and {} elements: more than simppm expands",
                    a.index(),
                    a.count()
                ));
            }
            continue;
        };
        let size = a.size();
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(format!(
                "accessor {}: buffer view {}'s byteStride {stride} is shorter than its element ({size} bytes)",
                a.index(),
                view.index()
            ));
        }
        let end = (a.count() - 1)
            .checked_mul(stride)
            .and_then(|v| v.checked_add(size))
            .and_then(|v| v.checked_add(a.offset()));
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

/// An accessor's elements, each as its bytes (`None`: no buffer view, all
/// zeros). check_accessors has bounded them; this checks again rather
/// than index.
fn elements<'b>(
    a: &gltf::Accessor<'_>,
    buffers: &'b [Vec<u8>],
) -> std::result::Result<Option<Vec<&'b [u8]>>, String> {
    let Some(view) = a.view() else {
        return Ok(None);
    };
    let past = || format!("accessor {} reaches past its buffer view", a.index());
    let data = buffers
        .get(view.buffer().index())
        .and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?))
        .ok_or_else(past)?;
    let size = a.size();
    let stride = view.stride().unwrap_or(size);
    (0..a.count())
        .map(|i| {
            let start = i.checked_mul(stride).and_then(|s| s.checked_add(a.offset()));
            start
                .and_then(|s| data.get(s..s.checked_add(size)?))
                .ok_or_else(past)
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map(Some)
}

/// An accessor's components as floats (normalized integers mapped to
/// [0, 1] or [−1, 1] as glTF says), element after element.
fn read_floats(a: &gltf::Accessor<'_>, buffers: &[Vec<u8>]) -> std::result::Result<Vec<f32>, String> {
    use gltf::accessor::DataType as D;
    let n = a.dimensions().multiplicity();
    let Some(elements) = elements(a, buffers)? else {
        return Ok(vec![0.0; n * a.count()]);
    };
    let (kind, norm) = (a.data_type(), a.normalized());
    let mut out = Vec::with_capacity(n * elements.len());
    for e in elements {
        for c in e.chunks_exact(kind.size()) {
            let v = match (kind, c) {
                (D::I8, [x]) if norm => (*x as i8 as f32 / 127.0).max(-1.0),
                (D::I8, [x]) => *x as i8 as f32,
                (D::U8, [x]) if norm => *x as f32 / 255.0,
                (D::U8, [x]) => *x as f32,
                (D::I16, [x, y]) if norm => (i16::from_le_bytes([*x, *y]) as f32 / 32767.0).max(-1.0),
                (D::I16, [x, y]) => i16::from_le_bytes([*x, *y]) as f32,
                (D::U16, [x, y]) if norm => u16::from_le_bytes([*x, *y]) as f32 / 65535.0,
                (D::U16, [x, y]) => u16::from_le_bytes([*x, *y]) as f32,
                (D::U32, [x, y, z, w]) => u32::from_le_bytes([*x, *y, *z, *w]) as f32,
                (D::F32, [x, y, z, w]) => f32::from_le_bytes([*x, *y, *z, *w]),
                _ => return Err(format!("accessor {}: malformed component", a.index())),
            };
            out.push(v);
        }
    }
    Ok(out)
}

/// An index accessor's values (unsigned integer scalars: checked by the caller).
fn read_indices(a: &gltf::Accessor<'_>, buffers: &[Vec<u8>]) -> std::result::Result<Vec<u32>, String> {
    let Some(elements) = elements(a, buffers)? else {
        return Ok(vec![0; a.count()]);
    };
    elements
        .into_iter()
        .map(|e| match *e {
            [x] => Ok(u32::from(x)),
            [x, y] => Ok(u32::from(u16::from_le_bytes([x, y]))),
            [x, y, z, w] => Ok(u32::from_le_bytes([x, y, z, w])),
            _ => Err(format!("accessor {}: malformed index", a.index())),
        })
        .collect()
}

/// Vec3s from a flat list.
fn vec3s(v: &[f32]) -> Vec<Vec3> {
    v.chunks_exact(3).map(Vec3::from_slice).collect()
}

fn material(m: &gltf::Material<'_>, path: &Path, warnings: &mut Vec<String>) -> Result<tobj::Material> {
    let name = m
        .name()
        .map_or_else(|| format!("material {}", m.index().unwrap_or(0)), str::to_owned);
    let err = |message: String| Error::Gltf {
        path: path.to_owned(),
        message: format!("material '{name}': {message}"),
    };
    let unit = |property: &str, value: f32| {
        if (0.0..=1.0).contains(&value) {
            Ok(())
        } else {
            Err(err(format!("{property} is {value}; glTF allows 0 to 1")))
        }
    };
    let pbr = m.pbr_metallic_roughness();
    let [r, g, b, a] = pbr.base_color_factor();
    for v in [r, g, b, a] {
        unit("pbrMetallicRoughness.baseColorFactor", v)?;
    }
    unit("pbrMetallicRoughness.metallicFactor", pbr.metallic_factor())?;
    unit("pbrMetallicRoughness.roughnessFactor", pbr.roughness_factor())?;
    for v in m.emissive_factor() {
        unit("emissiveFactor", v)?;
    }
    let base = [r, g, b];
    let strength = m.emissive_strength().unwrap_or(1.0);
    if !(strength.is_finite() && strength >= 0.0) {
        return Err(err(format!(
            "KHR_materials_emissive_strength.emissiveStrength is {strength}; it must be a non-negative number"
        )));
    }
    let emissive = m.emissive_factor().map(|c| c * strength);
    if emissive.iter().any(|&c| c > crate::scene::limits::MAX_RADIANCE) {
        return Err(err(format!(
            "emissiveFactor × KHR_materials_emissive_strength {emissive:?} is above {:e}, beyond \
             which the image's sums can overflow: scale the emission down",
            crate::scene::limits::MAX_RADIANCE
        )));
    }
    let mut ignored = BTreeSet::new();
    let mut out = tobj::Material {
        name: name.clone(),
        emissive: Some(emissive),
        ..Default::default()
    };
    let transmission = m.transmission().map_or(0.0, |t| t.transmission_factor());
    unit("KHR_materials_transmission.transmissionFactor", transmission)?;
    let ior = m.ior().unwrap_or(1.5);
    if !(ior.is_finite() && ior >= 1.0) {
        return Err(err(format!(
            "KHR_materials_ior.ior is {ior}; it must be a number of at least 1"
        )));
    }
    if transmission > 0.0 {
        out.illumination_model = Some(7);
        out.optical_density = Some(ior);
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
    if m.occlusion_texture().is_some() {
        ignored.insert("occlusionTexture".to_string());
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
    Ok(out)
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
    /// transform, decoding its image (from `images`, each image's source).
    fn get(
        &mut self,
        info: &gltf::texture::Info<'_>,
        buffers: &[Vec<u8>],
        images: &[Source],
        path: &Path,
        hash: &mut u64,
    ) -> Result<u32> {
        let err = |message: String| Error::Gltf {
            path: path.to_owned(),
            message,
        };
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
            return Err(err(format!(
                "texture {}: KHR_texture_transform has a non-finite value",
                t.index()
            )));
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
        let index = t.source().index();
        let what = format!("image {index}");
        let embedded = || PathBuf::from(format!("{} ({what})", path.display()));
        let (bytes, named) = match images.get(index) {
            Some(&Source::View {
                buffer,
                offset,
                length,
            }) => {
                let data = buffers
                    .get(buffer)
                    .and_then(|b| b.get(offset..offset.checked_add(length)?))
                    .ok_or_else(|| err(format!("{what}: its buffer view reaches past its buffer")))?;
                (data.to_vec(), embedded())
            }
            Some(Source::Data(encoded)) => {
                let bytes = base64::decode(encoded).map_err(|e| err(format!("{what}: data URI: {e}")))?;
                (bytes, embedded())
            }
            Some(Source::File(file)) => {
                let bytes = read_regular(file, None).map_err(|e| err(format!("{what}: {e}")))?;
                (bytes, file.clone())
            }
            Some(Source::Blob) | None => return Err(err(format!("{what}: no such image"))),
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

/// Whether `accessor` holds elements of `dimensions` with one of `types`.
fn accessor_is(
    accessor: &gltf::Accessor<'_>,
    dimensions: gltf::accessor::Dimensions,
    types: &[gltf::accessor::DataType],
) -> bool {
    accessor.dimensions() == dimensions && types.contains(&accessor.data_type()) && !accessor.normalized()
}

/// Whether `accessor` holds normalized 8- or 16-bit integers of `dimensions`
/// (`signed`: I8/I16, else U8/U16).
fn normalized_is(
    accessor: &gltf::Accessor<'_>,
    dimensions: gltf::accessor::Dimensions,
    signed: bool,
) -> bool {
    use gltf::accessor::DataType as D;
    let types = if signed { [D::I8, D::I16] } else { [D::U8, D::U16] };
    accessor.dimensions() == dimensions && accessor.normalized() && types.contains(&accessor.data_type())
}

/// A primitive in its mesh's space, morphed by the default weights.
struct Local {
    name: String,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    indices: Vec<u32>,
    texcoords: Vec<f32>,
    /// `COLOR_0` (linear RGB, 3 per vertex), empty where the primitive has
    /// none or its material is glass (whose filter takes the mean instead).
    colors: Vec<f32>,
    material_id: Option<usize>,
}

/// The walk over the scene's nodes.
struct Loader<'a> {
    path: &'a Path,
    buffers: &'a [Vec<u8>],
    raw: &'a RawRoot,
    out: &'a mut GltfScene,
    /// Materials made for `COLOR_0`: (glTF material, colour bits) → index.
    coloured: BTreeMap<(Option<usize>, [u32; 3]), usize>,
    range_warned: bool,
}

impl Loader<'_> {
    fn err(&self, message: String) -> Error {
        Error::Gltf {
            path: self.path.to_owned(),
            message,
        }
    }

    /// A node's `EXT_mesh_gpu_instancing` attributes, if it has any.
    fn instancing(&self, node: &gltf::Node<'_>) -> Option<&BTreeMap<String, usize>> {
        self.raw
            .nodes
            .get(node.index())
            .and_then(|n| n.extensions.as_ref())
            .and_then(|e| e.instancing.as_ref())
            .map(|i| &i.attributes)
            .filter(|a| {
                ["TRANSLATION", "ROTATION", "SCALE"]
                    .iter()
                    .any(|k| a.contains_key(*k))
            })
    }

    /// The accessor an instancing attribute names.
    fn instance_accessor<'d>(
        &self,
        document: &'d gltf::Document,
        node: &gltf::Node<'_>,
        attribute: &str,
    ) -> std::result::Result<Option<gltf::Accessor<'d>>, String> {
        let Some(&index) = self.instancing(node).and_then(|a| a.get(attribute)) else {
            return Ok(None);
        };
        document.accessors().nth(index).map(Some).ok_or_else(|| {
            format!(
                "node {}: EXT_mesh_gpu_instancing {attribute} names accessor {index}, which does not exist",
                node.index()
            )
        })
    }

    /// How many instances of its mesh a node places.
    fn instance_count(
        &self,
        document: &gltf::Document,
        node: &gltf::Node<'_>,
    ) -> std::result::Result<usize, String> {
        for attribute in ["TRANSLATION", "ROTATION", "SCALE"] {
            if let Some(a) = self.instance_accessor(document, node, attribute)? {
                return Ok(a.count());
            }
        }
        Ok(1)
    }

    /// The triangles and vertices the scene expands to, instances counted,
    /// bounded before anything is read.
    fn check_size(
        &self,
        document: &gltf::Document,
        scene: &gltf::Scene<'_>,
    ) -> std::result::Result<(), String> {
        let (mut triangles, mut vertices) = (0u64, 0u64);
        let mut stack: Vec<gltf::Node<'_>> = scene.nodes().collect();
        while let Some(node) = stack.pop() {
            if let Some(mesh) = node.mesh() {
                let instances = self.instance_count(document, &node)? as u64;
                for prim in mesh.primitives() {
                    let Some(positions) = prim.get(&gltf::Semantic::Positions) else {
                        continue;
                    };
                    let corners = prim.indices().map_or(positions.count(), |i| i.count());
                    triangles = triangles.saturating_add((corners as u64 / 3).saturating_mul(instances));
                    vertices = vertices.saturating_add((positions.count() as u64).saturating_mul(instances));
                }
            }
            stack.extend(node.children());
        }
        if triangles > MAX_TRIANGLES || vertices > MAX_TRIANGLES {
            return Err(format!(
                "its scene expands to {triangles} triangles and {vertices} vertices (instances \
                 counted), more than simppm loads ({MAX_TRIANGLES} of each)"
            ));
        }
        Ok(())
    }

    /// Each instance's transform: `world`, or `world` × each
    /// `EXT_mesh_gpu_instancing` translation × rotation × scale.
    fn instances(&self, document: &gltf::Document, node: &gltf::Node<'_>, world: Mat4) -> Result<Vec<Mat4>> {
        use gltf::accessor::{DataType as D, Dimensions as Dim};
        if self.instancing(node).is_none() {
            return Ok(vec![world]);
        }
        let i = node.index();
        let mut columns: [Vec<f32>; 3] = Default::default();
        let mut count = None;
        for (k, attribute) in ["TRANSLATION", "ROTATION", "SCALE"].iter().enumerate() {
            let Some(a) = self
                .instance_accessor(document, node, attribute)
                .map_err(|m| self.err(m))?
            else {
                continue;
            };
            let ok = if k == 1 {
                accessor_is(&a, Dim::Vec4, &[D::F32]) || normalized_is(&a, Dim::Vec4, true)
            } else {
                accessor_is(&a, Dim::Vec3, &[D::F32])
            };
            if !ok {
                return Err(self.err(format!(
                    "node {i}: EXT_mesh_gpu_instancing {attribute} is {:?} of {:?}; it must be {}",
                    a.dimensions(),
                    a.data_type(),
                    if k == 1 {
                        "VEC4 of floats or of normalized signed 8- or 16-bit integers"
                    } else {
                        "VEC3 of floats"
                    }
                )));
            }
            if count.is_some_and(|c| c != a.count()) {
                return Err(self.err(format!(
                    "node {i}: EXT_mesh_gpu_instancing's accessors differ in count"
                )));
            }
            count = Some(a.count());
            columns[k] = read_floats(&a, self.buffers).map_err(|m| self.err(m))?;
        }
        let n = count.unwrap_or(1);
        (0..n)
            .map(|j| {
                let t = columns[0]
                    .get(3 * j..3 * j + 3)
                    .map_or(Vec3::ZERO, Vec3::from_slice);
                let r = columns[1].get(4 * j..4 * j + 4).map_or(Quat::IDENTITY, |q| {
                    Quat::from_xyzw(q[0], q[1], q[2], q[3]).normalize()
                });
                let s = columns[2]
                    .get(3 * j..3 * j + 3)
                    .map_or(Vec3::ONE, Vec3::from_slice);
                let m = world * Mat4::from_scale_rotation_translation(s, r, t);
                if m.is_finite() {
                    Ok(m)
                } else {
                    Err(self.err(format!(
                        "node {i}: EXT_mesh_gpu_instancing instance {j} has a non-finite transform"
                    )))
                }
            })
            .collect()
    }

    /// A node's mesh, camera and light; its world transform.
    fn node(&mut self, document: &gltf::Document, node: &gltf::Node<'_>, parent: Mat4) -> Result<Mat4> {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            return Err(self.err(format!("node {} has a non-finite transform", node.index())));
        }
        if let Some(mesh) = node.mesh() {
            let instances = self.instances(document, node, world)?;
            for (k, prim) in mesh.primitives().enumerate() {
                let Some(local) = self.primitive(node, &mesh, k, &prim)? else {
                    continue;
                };
                for (j, &m) in instances.iter().enumerate() {
                    let name = if instances.len() > 1 {
                        format!("{} instance {j}", local.name)
                    } else {
                        local.name.clone()
                    };
                    self.place(&local, m, name)?;
                }
            }
        }
        let position = world.transform_point3(Vec3::ZERO);
        // glTF cameras and lights look along their node's −z, up along +y.
        let forward = world.transform_vector3(-Vec3::Z).normalize_or_zero();
        if let Some(camera) = node.camera() {
            if self.out.camera.is_none() {
                // validate() has matched each camera's type and projection.
                if let gltf::camera::Projection::Perspective(p) = camera.projection() {
                    let up = world.transform_vector3(Vec3::Y).normalize_or_zero();
                    if forward == Vec3::ZERO || up.cross(forward).length_squared() < 1e-12 {
                        return Err(self.err(format!(
                            "node {}: its transform collapses camera {}'s view (no direction or no up)",
                            node.index(),
                            camera.index()
                        )));
                    }
                    self.out.camera = Some(GltfCamera {
                        eye: position.to_array(),
                        look_at: (position + forward).to_array(),
                        up: up.to_array(),
                        fov_y_deg: p.yfov().to_degrees(),
                        aspect: p.aspect_ratio(),
                    });
                } else {
                    self.out.warnings.push(format!(
                        "{}: an orthographic camera is not supported: skipped",
                        self.path.display()
                    ));
                }
            }
        }
        if let Some(light) = node.light() {
            use gltf::khr_lights_punctual::Kind;
            if light.range().is_some() && !std::mem::replace(&mut self.range_warned, true) {
                self.out.warnings.push(format!(
                    "{}: KHR_lights_punctual range is ignored: lights fall off physically, with the \
                     inverse square of the distance, and reach everywhere",
                    self.path.display()
                ));
            }
            let mut spec = crate::scene::description::LightDescription {
                kind: String::new(),
                position: Some(position.to_array()),
                direction: Some(forward.to_array()),
                look_at: None,
                color: Some(light.color()),
                intensity: light.intensity(),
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
            if spec.direction.is_some() && forward == Vec3::ZERO {
                return Err(self.err(format!(
                    "node {}: its transform collapses light {}'s direction",
                    node.index(),
                    light.index()
                )));
            }
            self.out.lights.push(spec);
        }
        Ok(world)
    }

    /// A primitive's vertices (morphed), indices, texture coordinates and
    /// material (its `COLOR_0` folded in); `None` when it is not triangles.
    fn primitive(
        &mut self,
        node: &gltf::Node<'_>,
        mesh: &gltf::Mesh<'_>,
        k: usize,
        prim: &gltf::Primitive<'_>,
    ) -> Result<Option<Local>> {
        use gltf::accessor::{DataType, Dimensions};
        let name = format!("{} primitive {k}", mesh.name().unwrap_or("mesh"));
        let err = |message: String| self.err(format!("{name}: {message}"));
        if prim.mode() != gltf::mesh::Mode::Triangles {
            self.out.warnings.push(format!(
                "{}: {name}: mode {:?} is not triangles: skipped",
                self.path.display(),
                prim.mode()
            ));
            return Ok(None);
        }
        let vec3_f32 = |a: &gltf::Accessor<'_>| accessor_is(a, Dimensions::Vec3, &[DataType::F32]);
        for (semantic, accessor) in prim.attributes() {
            let ok = match semantic {
                gltf::Semantic::Positions | gltf::Semantic::Normals => vec3_f32(&accessor),
                gltf::Semantic::TexCoords(_) => {
                    accessor_is(&accessor, Dimensions::Vec2, &[DataType::F32])
                        || normalized_is(&accessor, Dimensions::Vec2, false)
                }
                gltf::Semantic::Colors(0) => [Dimensions::Vec3, Dimensions::Vec4].iter().any(|&d| {
                    accessor_is(&accessor, d, &[DataType::F32]) || normalized_is(&accessor, d, false)
                }),
                _ => true,
            };
            if !ok {
                let wanted = match semantic {
                    gltf::Semantic::TexCoords(_) => {
                        "VEC2 of 32-bit floats or of normalized 8- or 16-bit integers"
                    }
                    gltf::Semantic::Colors(_) => {
                        "VEC3 or VEC4 of 32-bit floats or of normalized 8- or 16-bit integers"
                    }
                    _ => "VEC3 of 32-bit floats (quantized meshes are not supported)",
                };
                return Err(err(format!(
                    "{semantic:?} is {:?} of {:?}; simppm reads {wanted}",
                    accessor.dimensions(),
                    accessor.data_type()
                )));
            }
        }
        let indices = match prim.indices() {
            Some(indices) => {
                if !accessor_is(
                    &indices,
                    Dimensions::Scalar,
                    &[DataType::U8, DataType::U16, DataType::U32],
                ) {
                    return Err(err(format!(
                        "indices are {:?} of {:?}; glTF indices are unsigned integer scalars",
                        indices.dimensions(),
                        indices.data_type()
                    )));
                }
                Some(read_indices(&indices, self.buffers).map_err(err)?)
            }
            None => None,
        };
        let Some(positions) = prim.get(&gltf::Semantic::Positions) else {
            return Err(err("no POSITION".into()));
        };
        let mut positions = vec3s(&read_floats(&positions, self.buffers).map_err(err)?);
        let mut normals = match prim.get(&gltf::Semantic::Normals) {
            Some(n) => vec3s(&read_floats(&n, self.buffers).map_err(err)?),
            None => Vec::new(),
        };
        if !normals.is_empty() && normals.len() != positions.len() {
            return Err(err("NORMAL and POSITION differ in count".into()));
        }
        // Morph targets, at the default weights (the node's, else the mesh's).
        let targets: Vec<_> = prim.morph_targets().collect();
        if let Some(weights) = node.weights().or(mesh.weights()) {
            if weights.len() != targets.len() {
                return Err(err(format!(
                    "{} morph weights for {} morph targets",
                    weights.len(),
                    targets.len()
                )));
            }
            if let Some(w) = weights.iter().find(|w| !w.is_finite()) {
                return Err(err(format!("a morph weight is {w}")));
            }
            for (t, (&w, target)) in weights.iter().zip(&targets).enumerate() {
                if w == 0.0 {
                    continue;
                }
                for (what, accessor, onto) in [
                    ("POSITION", target.positions(), &mut positions),
                    ("NORMAL", target.normals(), &mut normals),
                ] {
                    let Some(accessor) = accessor else {
                        continue;
                    };
                    if !vec3_f32(&accessor) {
                        return Err(err(format!(
                            "morph target {t}: {what} is {:?} of {:?}; simppm reads VEC3 of 32-bit floats",
                            accessor.dimensions(),
                            accessor.data_type()
                        )));
                    }
                    if onto.is_empty() {
                        continue; // NORMAL displacements without normals
                    }
                    let d = vec3s(&read_floats(&accessor, self.buffers).map_err(err)?);
                    if d.len() != onto.len() {
                        return Err(err(format!(
                            "morph target {t}: {what} and the primitive's differ in count"
                        )));
                    }
                    for (v, d) in onto.iter_mut().zip(d) {
                        *v += w * d;
                    }
                }
            }
        }
        let indices = indices.unwrap_or_else(|| (0..positions.len() as u32).collect());
        if let Some(&i) = indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(err(format!(
                "index {i} is out of range ({} vertices)",
                positions.len()
            )));
        }
        if !indices.len().is_multiple_of(3) {
            return Err(err(format!(
                "{} indices do not make whole triangles",
                indices.len()
            )));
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
        let texcoords: Vec<f32> = match set.and_then(|set| prim.get(&gltf::Semantic::TexCoords(set))) {
            Some(t) => read_floats(&t, self.buffers)
                .map_err(err)?
                .chunks_exact(2)
                .flat_map(|uv| [uv[0], 1.0 - uv[1]])
                .collect(),
            None => Vec::new(),
        };
        if !texcoords.is_empty() && texcoords.len() != positions.len() * 2 {
            return Err(err("TEXCOORD and POSITION differ in count".into()));
        }
        let mut material_id = prim.material().index();
        let mut colors = Vec::new();
        if let Some(accessor) = prim.get(&gltf::Semantic::Colors(0)) {
            let n = accessor.dimensions().multiplicity();
            let values = read_floats(&accessor, self.buffers).map_err(err)?;
            if values.len() / n != positions.len() {
                return Err(err("COLOR_0 and POSITION differ in count".into()));
            }
            let rgb: Vec<Vec3> = values
                .chunks_exact(n)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect();
            if rgb
                .iter()
                .any(|c| !c.is_finite() || c.min_element() < 0.0 || c.max_element() > 1.0)
            {
                return Err(err("COLOR_0 has a value outside 0 to 1".into()));
            }
            let glass = material_id
                .and_then(|i| self.out.materials.get(i))
                .is_some_and(|m| m.illumination_model == Some(7));
            if glass {
                // Glass filters once per passage, by its material's filter:
                // the primitive's mean colour.
                let mean = rgb.iter().copied().sum::<Vec3>() / rgb.len().max(1) as f32;
                if rgb.iter().any(|c| (*c - mean).abs().max_element() > 1e-3) {
                    self.out.warnings.push(format!(
                        "{}: {name}: COLOR_0 varies over the vertices of a glass primitive; its \
                         transmission filter is multiplied by the average {:?}",
                        self.path.display(),
                        mean.to_array()
                    ));
                }
                material_id = self.coloured(material_id, mean);
            } else {
                colors = rgb.iter().flat_map(|c| c.to_array()).collect();
                if material_id.is_none() {
                    // glTF's default material is white (simppm's grey).
                    material_id = self.coloured(None, Vec3::ONE);
                }
            }
        }
        Ok(Some(Local {
            name,
            positions,
            normals,
            indices,
            texcoords,
            colors,
            material_id,
        }))
    }

    /// The material `material` (glTF's default: white diffuse, when none)
    /// with its base colour multiplied by `color` (`COLOR_0`).
    fn coloured(&mut self, material: Option<usize>, color: Vec3) -> Option<usize> {
        if color == Vec3::ONE && material.is_some() {
            return material;
        }
        let key = (material, color.to_array().map(f32::to_bits));
        if let Some(&m) = self.coloured.get(&key) {
            return Some(m);
        }
        let (mut m, map) = match material.and_then(|i| self.out.materials.get(i).map(|m| (i, m))) {
            Some((i, m)) => (m.clone(), self.out.kd_maps.get(i).copied().flatten()),
            None => (
                tobj::Material {
                    name: "(default)".into(),
                    illumination_model: Some(2),
                    diffuse: Some([1.0; 3]),
                    ..Default::default()
                },
                None,
            ),
        };
        let times = |c: [f32; 3]| (Vec3::from(c) * color).to_array();
        match m.illumination_model {
            Some(5) => m.specular = m.specular.map(times),
            Some(7) => {
                let tf = m.unknown_param.get("Tf").map(|t| {
                    let v: Vec<f32> = t.split_whitespace().filter_map(|w| w.parse().ok()).collect();
                    let [r, g, b] = times([v.first(), v.get(1), v.get(2)].map(|x| x.copied().unwrap_or(1.0)));
                    format!("{r} {g} {b}")
                });
                if let Some(tf) = tf {
                    m.unknown_param.insert("Tf".into(), tf);
                }
            }
            _ => m.diffuse = m.diffuse.map(times),
        }
        let [r, g, b] = color.to_array();
        m.name = format!("{} × COLOR_0 ({r:.3} {g:.3} {b:.3})", m.name);
        self.out.materials.push(m);
        self.out.kd_maps.push(map);
        let index = self.out.materials.len() - 1;
        self.coloured.insert(key, index);
        Some(index)
    }

    /// A primitive placed by `world`, as a model.
    fn place(&mut self, local: &Local, world: Mat4, name: String) -> Result<()> {
        let positions: Vec<Vec3> = local
            .positions
            .iter()
            .map(|&p| world.transform_point3(p))
            .collect();
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(self.err(format!("{name}: vertex {i} has a non-finite coordinate")));
        }
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        let normals = local
            .normals
            .iter()
            .flat_map(|&n| (normal_matrix * n).normalize_or_zero().to_array())
            .collect();
        let mut indices = local.indices.clone();
        if world.determinant() < 0.0 {
            // A mirroring transform turns the winding: keep the front.
            for t in indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
        self.out.models.push(tobj::Model {
            mesh: tobj::Mesh {
                positions: positions.iter().flat_map(|p| p.to_array()).collect(),
                normals,
                texcoords: local.texcoords.clone(),
                vertex_color: local.colors.clone(),
                indices,
                material_id: local.material_id,
                ..Default::default()
            },
            name,
        });
        Ok(())
    }
}
