//! Assembly: a loaded mesh, the camera keys, the lights and the environment
//! of a scene's description checked and turned into a [`Scene`].

use crate::error::{Error, Result};
use crate::geometry::bvh::Bvh;
use crate::geometry::hit::Triangle;
use crate::lights::delta::DeltaLight;
use crate::lights::environment::Environment;
use crate::materials::material::Material;
use crate::sampling::Distribution;
use crate::scene::camera::Camera;
use crate::scene::description::{CameraDescription, EnvironmentDescription, LightDescription, RawMesh};
use crate::scene::limits::{MAX_POWER, MAX_RADIANCE, MAX_RESOLUTION};
use crate::scene::materials::convert_material;
use crate::scene::world::Scene;
use glam::{Vec2, Vec3};
use std::path::Path;

/// Each object's name and its triangles' range.
type Objects<'a> = Vec<(&'a str, std::ops::Range<usize>)>;

impl Scene {
    pub(crate) fn assemble(
        mesh: RawMesh,
        cam: &CameraDescription,
        light_descriptions: &[LightDescription],
        environment: Option<(&EnvironmentDescription, Vec<Vec3>, usize, usize)>,
        description_path: &Path,
        description_hash: u64,
    ) -> Result<Self> {
        let mut warnings = mesh.warnings.clone();
        let materials = convert_materials(&mesh, &mut warnings)?;
        let (triangles, objects) = build_triangles(&mesh, &materials, &mut warnings)?;
        let (bounds_min, bounds_max) = bounds(&triangles);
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
            Environment::new(pixels, w, h, rotation, bounds_min, bounds_max)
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
        let light_distribution = light_distribution(
            &triangles,
            &materials,
            &lights,
            &delta_lights,
            environment.as_ref(),
            &mesh.path,
        )?;
        let camera = build_camera(cam, bounds_min, bounds_max, description_path)?;
        let background = build_background(cam, description_path)?;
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
}

/// The mesh's materials converted, then the default diffuse one (last: the
/// material of faces that name none).
fn convert_materials(mesh: &RawMesh, warnings: &mut Vec<String>) -> Result<Vec<Material>> {
    let mut materials: Vec<Material> = mesh
        .materials
        .iter()
        .zip(&mesh.kd_maps)
        .map(|(m, &map)| convert_material(m, map, &mesh.path, warnings))
        .collect::<Result<_>>()?;
    materials.push(Material::default_diffuse());
    Ok(materials)
}

/// Every object's triangles, degenerate ones dropped (with one warning for
/// them all), and each object's name and triangle range; an error for a
/// non-finite vertex or when no triangle is left.
fn build_triangles<'m>(
    mesh: &'m RawMesh,
    materials: &[Material],
    warnings: &mut Vec<String>,
) -> Result<(Vec<Triangle>, Objects<'m>)> {
    let mut triangles = Vec::new();
    let mut degenerate = 0usize;
    let mut objects = Vec::with_capacity(mesh.models.len());
    for model in &mesh.models {
        let first = triangles.len();
        let material = object_triangles(mesh, model, materials, &mut triangles, &mut degenerate)?;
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
            "{}: dropped {degenerate} degenerate triangle(s): zero area, or an area beyond a 32-bit float's range (coordinates so far apart that their products overflow)",
            mesh.path.display()
        ));
    }
    if triangles.is_empty() {
        return Err(Error::Geometry {
            path: mesh.path.clone(),
            message: "no triangle has a finite, non-zero area (each has zero area, or coordinates so far apart that their products overflow a 32-bit float): nothing to render".into(),
        });
    }
    Ok((triangles, objects))
}

/// Appends `model`'s triangles to `triangles` (counting the degenerate ones
/// dropped in `degenerate`) and returns its material: the mesh's material
/// it names, else the default (the last of `materials`).
fn object_triangles(
    mesh: &RawMesh,
    model: &tobj::Model,
    materials: &[Material],
    triangles: &mut Vec<Triangle>,
    degenerate: &mut usize,
) -> Result<u32> {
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
    // Vertex colours (from a glTF's COLOR_0; the OBJ loader reads none).
    let color_at = |i: u32| {
        let i = i as usize * 3;
        m.vertex_color.get(i..i + 3).map(|c| Vec3::new(c[0], c[1], c[2]))
    };
    // OBJ's `v` points up the image; image space's down.
    let uv_at = |i: u32| {
        let i = i as usize * 2;
        m.texcoords.get(i..i + 2).map(|t| Vec2::new(t[0], 1.0 - t[1]))
    };
    let default_material = materials.len() as u32 - 1;
    let material = m
        .material_id
        .filter(|&id| id < mesh.materials.len())
        .map_or(default_material, |id| id as u32);
    for f in m.indices.chunks_exact(3) {
        let v = [vertex(f[0]), vertex(f[1]), vertex(f[2])];
        let cross = (v[1] - v[0]).cross(v[2] - v[0]);
        let len = cross.length();
        if len.is_nan() || len <= 0.0 || !len.is_finite() {
            *degenerate += 1;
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
            (Some(a), Some(b), Some(c)) if a.is_finite() && b.is_finite() && c.is_finite() => Some([a, b, c]),
            _ => None,
        };
        let colors = match (color_at(f[0]), color_at(f[1]), color_at(f[2])) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        triangles.push(Triangle {
            vertices: v,
            normal,
            vertex_normals,
            uvs,
            colors,
            material,
            area: 0.5 * len,
        });
    }
    Ok(material)
}

/// The box of the triangles' vertices: (min, max).
fn bounds(triangles: &[Triangle]) -> (Vec3, Vec3) {
    let mut bounds_min = Vec3::splat(f32::INFINITY);
    let mut bounds_max = Vec3::splat(f32::NEG_INFINITY);
    for t in triangles {
        for v in t.vertices {
            bounds_min = bounds_min.min(v);
            bounds_max = bounds_max.max(v);
        }
    }
    (bounds_min, bounds_max)
}

/// The distribution photons are emitted by: the emissive triangles (`lights`)
/// by power, then the delta lights, then the environment; an error when the
/// total power is beyond what 32-bit photon flux can carry.
fn light_distribution(
    triangles: &[Triangle],
    materials: &[Material],
    lights: &[u32],
    delta_lights: &[DeltaLight],
    environment: Option<&Environment>,
    mesh_path: &Path,
) -> Result<Distribution> {
    let light_distribution = Distribution::new(
        lights
            .iter()
            .map(|&t| {
                let tri = &triangles[t as usize];
                let ke = materials[tri.material as usize].ke;
                f64::from(tri.area) * f64::from(ke.x + ke.y + ke.z) / 3.0
            })
            .chain(delta_lights.iter().map(DeltaLight::weight))
            .chain(environment.into_iter().map(Environment::weight)),
    );
    // Photon flux is carried in 32-bit floats: the emitted power must
    // stay far from their range (area × radiance; radiance is bounded by
    // MAX_RADIANCE, so only a vast scene gets here).
    let power = light_distribution.total() * std::f64::consts::PI;
    if power.is_nan() || power > MAX_POWER {
        return Err(Error::Geometry {
            path: mesh_path.to_owned(),
            message: format!(
                "the lights emit {power:e} W in all, above {MAX_POWER:e}, beyond which photon flux \
                 overflows 32-bit floats: scale the scene or its emission down"
            ),
        });
    }
    Ok(light_distribution)
}

/// `camera.background` (black when absent), checked.
fn build_background(cam: &CameraDescription, path: &Path) -> Result<Vec3> {
    let background = Vec3::from(cam.background.unwrap_or([0.0; 3]));
    if !background.is_finite() || background.min_element() < 0.0 || background.max_element() > MAX_RADIANCE {
        return Err(Error::SceneDescription {
            path: path.to_owned(),
            message: format!("camera.background must be finite, non-negative and at most {MAX_RADIANCE:e}"),
        });
    }
    Ok(background)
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
