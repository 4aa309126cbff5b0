//! Wavefront OBJ and MTL files: read ([`crate::io::input::read_file`]:
//! regular files of bounded size), checked ([`crate::scene::wavefront`]),
//! parsed by `tobj`, and their diffuse textures decoded. Every texture file
//! an MTL names is one of the scene's files, decoded or not.

use crate::error::{Error, Result};
use crate::io::input::{read_file, MAX_IMAGE_BYTES, MAX_MTL_BYTES, MAX_OBJ_BYTES};
use crate::scene::description::RawMesh;
use crate::scene::digest::{fnv1a, FNV_OFFSET};
use crate::scene::texture::{check_reflectance_texture, Texture, Wrap};
use crate::scene::wavefront;
use glam::Vec2;
use std::io::BufReader;
use std::path::{Path, PathBuf};

fn load_options() -> tobj::LoadOptions {
    tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    }
}

/// The file a texture statement of an MTL names: relative to the OBJ's
/// directory `dir`, backslashes read as slashes.
fn map_file(dir: &Path, file: &str) -> PathBuf {
    dir.join(file.replace('\\', "/"))
}

pub(crate) fn load_obj_file(path: &Path) -> Result<RawMesh> {
    let bytes = read_file(path, "OBJ mesh", MAX_OBJ_BYTES)?;
    let dir = path.parent().unwrap_or(Path::new(".")).to_owned();
    let mut mesh = parse_obj(&bytes, path, |mtl| {
        let full = dir.join(mtl);
        match read_file(&full, "material library", MAX_MTL_BYTES) {
            Ok(b) => Ok((full, b)),
            // The error names the file.
            Err(e) => Err(e.to_string()),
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
        let file = map_file(dir, &map.file);
        let key = (file.clone(), map.clamp, map.scale, map.offset);
        let index = match seen.iter().position(|k| *k == key) {
            Some(k) => k,
            None => {
                let bytes = read_file(&file, "texture", MAX_IMAGE_BYTES).map_err(|e| Error::Mtl {
                    path: mesh.path.clone(),
                    message: format!("material '{}': map_Kd {e}", m.name),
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

/// Parses OBJ bytes (checked first by [`wavefront`]) with the material
/// libraries `read_mtl` finds for each `mtllib` name (the path to report and
/// the bytes, or a message). The mesh's `files` are the OBJ, its material
/// libraries and every texture file they name (relative to the OBJ's
/// directory), whether the renderer reads it or not: no output may
/// replace any of them.
pub(crate) fn parse_obj(
    bytes: &[u8],
    path: &Path,
    read_mtl: impl Fn(&Path) -> std::result::Result<(PathBuf, Vec<u8>), String>,
) -> Result<RawMesh> {
    let hash = std::cell::Cell::new(fnv1a(FNV_OFFSET, bytes));
    let dir = path.parent().unwrap_or(Path::new("."));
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
            Ok(checked) => {
                // Every texture it names, read or not, is an input.
                let mut files = files.borrow_mut();
                for map in &checked.maps {
                    let file = map_file(dir, map);
                    if !files.contains(&file) {
                        files.push(file);
                    }
                }
                tobj::load_mtl_buf(&mut BufReader::new(checked.text.as_bytes()))
                    .or_else(|e| fail(format!("{}: {e}", full.display())))
            }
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
    // Colours after a `v` line's coordinates are no part of the OBJ format
    // (some tools write them); the renderer does not read them.
    let mut models = models;
    for m in &mut models {
        m.mesh.vertex_color.clear();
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
