//! glTF 2.0 scenes written the way exporters write them (a `.gltf` with an
//! external `.bin`, node transforms, a perspective camera, a
//! `KHR_lights_punctual` light, pbrMetallicRoughness materials): they load
//! with their transforms, camera and lights, render to the closed form, and
//! bad files give a message naming the file and the problem.

mod common;

use common::*;
use glam::{Mat4, Vec3};
use simppm::{Integrator, RenderSettings, Scene};
use std::path::Path;

/// A unit quad [-1, 1]² in the xz plane facing +y (scaled by its node to
/// 4 × 4), a point light of intensity 2 at (0, 1, 0), a camera at
/// (3, 1.5, 0) looking at (0.3, 0, 0) with an 8° vertical field of view;
/// `edit` may change the JSON and the buffer.
fn write_gltf(dir: &Path, edit: impl FnOnce(&mut String, &mut Vec<u8>)) -> std::path::PathBuf {
    let mut bin = Vec::new();
    for p in [
        [-1.0f32, 0.0, -1.0],
        [-1.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 0.0, -1.0],
    ] {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let camera = Mat4::look_at_rh(Vec3::new(3.0, 1.5, 0.0), Vec3::new(0.3, 0.0, 0.0), Vec3::Y).inverse();
    let matrix: Vec<String> = camera.to_cols_array().iter().map(|v| format!("{v}")).collect();
    let mut json = format!(
        r#"{{
  "asset": {{"version": "2.0", "generator": "simppm test"}},
  "extensionsUsed": ["KHR_lights_punctual"],
  "extensions": {{"KHR_lights_punctual": {{"lights": [{{"type": "point", "color": [1.0, 1.0, 1.0], "intensity": 2.0}}]}}}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 1, 2]}}],
  "nodes": [
    {{"name": "floor", "mesh": 0, "scale": [2.0, 1.0, 2.0]}},
    {{"name": "lamp", "translation": [0.0, 1.0, 0.0], "extensions": {{"KHR_lights_punctual": {{"light": 0}}}}}},
    {{"name": "camera", "camera": 0, "matrix": [{}]}}
  ],
  "cameras": [{{"type": "perspective", "perspective": {{"yfov": {}, "aspectRatio": 1.0, "znear": 0.01}}}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1, "material": 0}}]}}],
  "materials": [{{"name": "grey", "pbrMetallicRoughness": {{"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}}}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}
  ],
  "buffers": [{{"uri": "scene.bin", "byteLength": 60}}]
}}"#,
        matrix.join(", "),
        8f32.to_radians()
    );
    edit(&mut json, &mut bin);
    std::fs::write(dir.join("scene.bin"), &bin).expect("write bin");
    let path = dir.join("scene.gltf");
    std::fs::write(&path, json).expect("write gltf");
    path
}

#[test]
fn a_gltf_scene_renders_its_light_camera_and_transforms_to_the_closed_form() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_gltf(dir.path(), |_, _| {});
    // A TOML that names the glTF and sets only the resolution: the glTF's
    // camera keeps its position, orientation and field of view.
    let toml = dir.path().join("scene.toml");
    std::fs::write(&toml, "obj = \"scene.gltf\"\n[camera]\nresolution = [16, 16]\n").expect("toml");
    let scene = Scene::load(&toml).expect("glTF scene");
    let cam = &scene.camera;
    assert!(
        (cam.eye - Vec3::new(3.0, 1.5, 0.0)).length() < 1e-4,
        "eye {}",
        cam.eye
    );
    assert!((cam.fov_y_deg - 8.0).abs() < 1e-3, "fov {}", cam.fov_y_deg);
    assert_eq!((cam.width, cam.height), (16, 16));
    assert_eq!(scene.triangles.len(), 2);
    assert_eq!(scene.delta_lights.len(), 1);
    let lamp = Vec3::new(0.0, 1.0, 0.0);
    let expected: Vec<f32> = (0..cam.pixels())
        .map(|i| {
            let (x, y) = ((i % 16) as f32 + 0.5, (i / 16) as f32 + 0.5);
            let d = cam.direction(x, y);
            let hit = cam.eye + d * (-cam.eye.y / d.y);
            let to = lamp - hit;
            0.5 / std::f32::consts::PI * 2.0 * to.y / to.length().powi(3)
        })
        .collect();
    for (name, settings, passes) in [
        (
            "ppm",
            RenderSettings {
                photons: 100_000,
                radius: Some(0.03),
                ..RenderSettings::default()
            },
            8,
        ),
        (
            "path",
            RenderSettings {
                integrator: Integrator::Path,
                ..RenderSettings::default()
            },
            32,
        ),
    ] {
        let image = render(&scene, settings, passes);
        let worst = image
            .iter()
            .zip(&expected)
            .map(|(p, e)| ((p[1] - e) / e).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 0.02, "{name}: worst pixel off by {worst}");
    }
    // The bare glTF renders with its own camera (its aspect ratio: 512 × 512).
    let bare = Scene::load(&dir.path().join("scene.gltf")).expect("bare glTF");
    assert_eq!((bare.camera.width, bare.camera.height), (512, 512));
}

#[test]
fn bad_gltf_files_name_the_file_and_the_problem() {
    type Edit = Box<dyn Fn(&mut String, &mut Vec<u8>)>;
    let cases: [(&str, Edit, &str); 9] = [
        (
            "node cycle",
            Box::new(|j, _| {
                *j = j.replacen(
                    r#""mesh": 0, "scale": [2.0, 1.0, 2.0]}"#,
                    r#""mesh": 0, "scale": [2.0, 1.0, 2.0], "children": [0]}"#,
                    1,
                )
            }),
            "node 0 is its own ancestor",
        ),
        (
            "float indices",
            Box::new(|j, _| {
                *j = j.replace(
                    r#""componentType": 5123, "count": 6"#,
                    r#""componentType": 5126, "count": 3"#,
                )
            }),
            "indices are Scalar of F32",
        ),
        (
            "quantized positions",
            Box::new(|j, _| {
                *j = j.replace(
                    r#""componentType": 5126, "count": 4"#,
                    r#""componentType": 5123, "count": 4"#,
                )
            }),
            "Positions is Vec3 of U16",
        ),
        (
            "missing buffer",
            Box::new(|j, _| *j = j.replace("scene.bin", "gone.bin")),
            "gone.bin",
        ),
        (
            "short buffer",
            Box::new(|_, b| b.truncate(40)),
            "scene.bin holds 40 bytes, fewer than its byteLength 60",
        ),
        (
            "index out of range",
            Box::new(|_, b| b[48..50].copy_from_slice(&9u16.to_le_bytes())),
            "index 9 is out of range (4 vertices)",
        ),
        (
            "non-finite vertex",
            Box::new(|_, b| b[0..4].copy_from_slice(&f32::NAN.to_le_bytes())),
            "vertex 0 has a non-finite coordinate",
        ),
        (
            "required extension",
            Box::new(|j, _| {
                *j = j.replacen(
                    "\"extensionsUsed\": [\"KHR_lights_punctual\"],",
                    "\"extensionsUsed\": [\"KHR_lights_punctual\", \"KHR_draco_mesh_compression\"], \"extensionsRequired\": [\"KHR_draco_mesh_compression\"],",
                    1,
                )
            }),
            "extensionsRequired[0] = \"KHR_draco_mesh_compression\": Unsupported extension",
        ),
        (
            "accessor past its view",
            Box::new(|j, _| *j = j.replace("\"count\": 6,", "\"count\": 60,")),
            "accessor 1 (60 elements) reaches past the end of buffer view 1",
        ),
    ];
    for (name, edit, needle) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = write_gltf(dir.path(), edit);
        let e = Scene::load(&path)
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(e.contains(needle), "{name}: {e:?} lacks {needle:?}");
        assert!(
            e.contains("scene.gltf") || e.contains("gone.bin"),
            "{name}: {e:?} names no file"
        );
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("broken.gltf");
    std::fs::write(&path, "{ not json").expect("write");
    let e = Scene::load(&path)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("broken.gltf") && e.contains("cannot load glTF"), "{e}");
}

/// The shipped glTF example loads as written: its camera (with the TOML's
/// resolution), its spot light, glass and floor, and the TOML's sky, without
/// a warning.
#[test]
fn the_glass_spot_example_loads_without_warnings() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass-spot/glass-spot.toml");
    let scene = Scene::load(&path).expect("glass-spot");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert_eq!((scene.camera.width, scene.camera.height), (384, 256));
    assert!((scene.camera.eye - Vec3::new(0.0, 1.6, 4.2)).length() < 1e-4);
    assert_eq!(scene.delta_lights.len(), 1);
    assert!(scene.environment.is_some());
    assert!(scene.lights.is_empty(), "no emissive triangles");
    let glass = scene
        .materials
        .iter()
        .find(|m| m.name == "glass")
        .expect("the glass material");
    assert_eq!(glass.surface, simppm::material::Surface::Dielectric);
    assert!((glass.ior - 1.5).abs() < 1e-6);
}

/// The same scene as a binary `.glb` (JSON and buffer in one file), with the
/// floor instanced twice (a second node shifted below the first, out of the
/// camera's view, and a mirrored third): the triangles of every instance,
/// and the same image as the `.gltf`.
#[test]
fn a_glb_with_instances_loads_like_the_gltf() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut bin = Vec::new();
    let gltf = write_gltf(dir.path(), |json, b| {
        *json = json.replacen(
            r#"{"name": "floor", "mesh": 0, "scale": [2.0, 1.0, 2.0]},"#,
            r#"{"name": "floor", "mesh": 0, "scale": [2.0, 1.0, 2.0], "children": [3, 4]},"#,
            1,
        );
        *json = json.replacen(
            "\n  ],\n  \"cameras\"",
            ",\n    {\"name\": \"below\", \"mesh\": 0, \"translation\": [0.0, -5.0, 0.0]},\n    {\"name\": \"mirrored\", \"mesh\": 0, \"translation\": [0.0, -9.0, 0.0], \"scale\": [-1.0, 1.0, 1.0]}\n  ],\n  \"cameras\"",
            1,
        );
        bin.clone_from(b);
    });
    let text = std::fs::read_to_string(&gltf).expect("read gltf");
    let scene = Scene::load(&gltf).expect("instanced glTF");
    assert_eq!(scene.triangles.len(), 6, "three instances of two triangles");
    // Every instance faces +y (the mirrored one too: its winding was turned).
    assert!(
        scene.triangles.iter().all(|t| t.normal.y > 0.99),
        "a flipped instance"
    );
    // The .glb: the JSON without the buffer's URI, then the buffer.
    let json = text.replace(r#""uri": "scene.bin", "#, "");
    let glb = glb(json.as_bytes(), &bin);
    let glb_path = dir.path().join("scene.glb");
    std::fs::write(&glb_path, glb).expect("write glb");
    let from_glb = Scene::load(&glb_path).expect("glb");
    assert_eq!(from_glb.triangles.len(), 6);
    let settings = || RenderSettings {
        photons: 20_000,
        ..RenderSettings::default()
    };
    let mut a = scene;
    let mut b = from_glb;
    for s in [&mut a, &mut b] {
        s.camera = simppm::camera::Camera::new(
            s.camera.eye,
            s.camera.look_at,
            Vec3::Y,
            s.camera.fov_y_deg,
            16,
            16,
        );
    }
    assert!(
        render(&a, settings(), 2) == render(&b, settings(), 2),
        "the .glb renders differently"
    );
}
