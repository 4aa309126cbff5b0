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
    assert_eq!(glass.surface, simppm::materials::material::Surface::Dielectric);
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
        s.camera = simppm::scene::camera::Camera::new(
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

/// Adds buffer view 2 and accessor 2 (`bytes` after the 60 bytes of
/// `write_gltf`'s buffer) and grows the buffer.
fn with_accessor(j: &mut String, b: &mut Vec<u8>, bytes: &[u8], component_type: u32, count: usize, ty: &str) {
    b.extend_from_slice(bytes);
    *j = j.replacen(
        r#""count": 6, "type": "SCALAR"}"#,
        &format!(
            r#""count": 6, "type": "SCALAR"}}, {{"bufferView": 2, "componentType": {component_type}, "count": {count}, "type": "{ty}"}}"#
        ),
        1,
    );
    *j = j.replacen(
        r#"{"buffer": 0, "byteOffset": 48, "byteLength": 12}"#,
        &format!(
            r#"{{"buffer": 0, "byteOffset": 48, "byteLength": 12}}, {{"buffer": 0, "byteOffset": 60, "byteLength": {}}}"#,
            bytes.len()
        ),
        1,
    );
    *j = j.replacen(
        r#""byteLength": 60}]"#,
        &format!(r#""byteLength": {}}}]"#, b.len()),
        1,
    );
}

fn floats(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// Replaces the JSON from `"key"` up to `"next"` with `with`.
fn splice(j: &mut String, key: &str, next: &str, with: &str) {
    let a = j.find(&format!("\"{key}\"")).expect("key");
    let b = j.find(&format!("\"{next}\"")).expect("next");
    j.replace_range(a..b, with);
}

fn load_error(path: &Path) -> String {
    match Scene::load(path) {
        Ok(_) => String::new(),
        Err(e) => format!("{e:#}"),
    }
}

/// Every file a glTF names is an input, read or not: a normal texture, an
/// unused image and a glass material's texture (none of them decoded) are
/// protected from the outputs like the buffer.
#[test]
fn every_file_a_gltf_names_is_an_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, _| {
        *j = j.replacen(
            r#""roughnessFactor": 1.0}}]"#,
            r#""roughnessFactor": 1.0}, "normalTexture": {"index": 0}},
    {"name": "glass", "pbrMetallicRoughness": {"baseColorTexture": {"index": 1}}, "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}}],
  "textures": [{"source": 0}, {"source": 2}],
  "images": [{"uri": "render.png"}, {"uri": "unused%20image.png"}, {"uri": "tex/glass.png"}]"#,
            1,
        );
        *j = j.replacen(
            "\"extensionsUsed\": [\"KHR_lights_punctual\"",
            "\"extensionsUsed\": [\"KHR_lights_punctual\", \"KHR_materials_transmission\"",
            1,
        );
    });
    std::fs::write(dir.path().join("render.png"), b"the user's normal map").expect("png");
    let scene = Scene::load(&path).expect("glTF with unread images");
    for name in [
        "scene.gltf",
        "scene.bin",
        "render.png",
        "unused image.png",
        "tex/glass.png",
    ] {
        let file = dir.path().join(name);
        assert!(
            scene.files.contains(&file),
            "{name} is not an input: {:?}",
            scene.files
        );
    }
    let inputs: Vec<(&str, &Path)> = scene.files.iter().map(|f| ("scene file", f.as_path())).collect();
    let png = dir.path().join("render.png");
    let e = simppm::io::output::check_outputs(&[("PNG preview", &png)], &inputs)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("would overwrite the scene file"), "{e:?}");
}

/// A percent-encoded buffer URI (valid glTF) reads the decoded name, and
/// the decoded name is the input: a decoy of the literal name is neither
/// read nor protected.
#[test]
fn a_percent_encoded_buffer_uri_is_read_and_protected_as_decoded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, _| {
        *j = j.replace("\"scene.bin\"", "\"my%20scene.bin\"")
    });
    std::fs::rename(dir.path().join("scene.bin"), dir.path().join("my scene.bin")).expect("rename");
    std::fs::write(dir.path().join("my%20scene.bin"), floats(&[f32::NAN; 15])).expect("decoy");
    let scene = Scene::load(&path).expect("percent-encoded URI");
    assert_eq!(scene.triangles.len(), 2);
    assert!(scene.files.contains(&dir.path().join("my scene.bin")));
    assert!(!scene.files.contains(&dir.path().join("my%20scene.bin")));
}

/// Documents on which the gltf crate's own reader panicked are refused
/// with a message: a perspective camera carrying only `orthographic`, an
/// image with neither a uri nor a bufferView, a stride shorter than its
/// element.
#[test]
fn what_panicked_the_gltf_reader_is_refused() {
    type Edit = Box<dyn Fn(&mut String, &mut Vec<u8>)>;
    let cases: [(&str, Edit, &str); 3] = [
        (
            "camera type",
            Box::new(|j, _| {
                splice(
                    j,
                    "cameras",
                    "meshes",
                    r#""cameras": [{"type": "perspective", "orthographic": {"xmag": 1.0, "ymag": 1.0, "zfar": 10.0, "znear": 0.1}}],
  "#,
                )
            }),
            "camera 0 has type \"perspective\" but no \"perspective\" object",
        ),
        (
            "image source",
            Box::new(|j, _| {
                *j = j.replacen(
                    r#""roughnessFactor": 1.0}}]"#,
                    r#""roughnessFactor": 1.0}}], "images": [{"name": "nothing"}]"#,
                    1,
                )
            }),
            "image 0 has neither a uri nor a bufferView",
        ),
        (
            "stride",
            Box::new(|j, _| {
                *j = j.replacen(
                    r#""byteOffset": 0, "byteLength": 48}"#,
                    r#""byteOffset": 0, "byteLength": 48, "byteStride": 4}"#,
                    1,
                )
            }),
            "byteStride 4 is shorter than its element (12 bytes)",
        ),
    ];
    for (name, edit, needle) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let e = load_error(&write_gltf(dir.path(), edit));
        assert!(e.contains(needle) && e.contains("scene.gltf"), "{name}: {e:?}");
    }
}

/// `nodes` appended after the camera node (from node 3), the scene's
/// roots being `roots`.
fn add_nodes(j: &mut String, roots: &str, nodes: &[String]) {
    *j = j.replacen(r#""nodes": [0, 1, 2]"#, &format!(r#""nodes": [{roots}]"#), 1);
    if nodes.is_empty() {
        return;
    }
    *j = j.replacen(
        "\n  ],\n  \"cameras\"",
        &format!(",\n    {}\n  ],\n  \"cameras\"", nodes.join(",\n    ")),
        1,
    );
}

/// A chain of 5000 nodes loads (no recursion); a node listing a child
/// twice (the exponential case), a node with two parents and a root listed
/// twice are refused; a scene whose instanced size passes the bound is
/// refused before it is expanded.
#[test]
fn node_hierarchies_are_walked_flat_and_bounded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let chain: Vec<String> = (3..5003)
        .map(|i| {
            if i == 5002 {
                r#"{"mesh": 0, "translation": [0.0, -3.0, 0.0]}"#.to_string()
            } else {
                format!(r#"{{"children": [{}]}}"#, i + 1)
            }
        })
        .collect();
    let path = write_gltf(dir.path(), |j, _| add_nodes(j, "0, 1, 2, 3", &chain));
    let scene = std::thread::spawn(move || Scene::load(&path).map(|s| s.triangles.len()))
        .join()
        .expect("no stack overflow");
    assert_eq!(scene.expect("deep chain"), 4);

    let twice: Vec<String> = (3..40)
        .map(|i| format!(r#"{{"mesh": 0, "children": [{0}, {0}]}}"#, i + 1))
        .collect();
    let mut twice = twice;
    twice.push(r#"{"mesh": 0}"#.into());
    let cases: [(&str, String, Vec<String>, &str); 3] = [
        (
            "child twice",
            "0, 1, 2, 3".into(),
            twice,
            "node 3 lists node 4 twice among its children",
        ),
        (
            "two parents",
            "0, 1, 2, 3, 4".into(),
            vec![
                r#"{"children": [5]}"#.into(),
                r#"{"children": [5]}"#.into(),
                r#"{"mesh": 0}"#.into(),
            ],
            "node 5 is a child of node 3 and of node 4",
        ),
        (
            "root twice",
            "0, 1, 2, 0".into(),
            Vec::new(),
            "scene 0 lists node 0 twice",
        ),
    ];
    for (name, roots, nodes, needle) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let e = load_error(&write_gltf(dir.path(), |j, _| add_nodes(j, &roots, &nodes)));
        assert!(e.contains(needle), "{name}: {e:?}");
    }

    // 65 nodes of a mesh of 2^20 (degenerate) triangles: 65 · 2^20 > 2^26.
    let dir = tempfile::tempdir().expect("tempdir");
    let nodes: Vec<String> = (0..65).map(|_| r#"{"mesh": 1}"#.to_string()).collect();
    let roots = (0..68).map(|i| i.to_string()).collect::<Vec<_>>().join(", ");
    let path = write_gltf(dir.path(), |j, b| {
        with_accessor(j, b, &vec![0u8; 3 << 20], 5121, 3 << 20, "SCALAR");
        *j = j.replacen(
            r#""material": 0}]}]"#,
            r#""material": 0}]}, {"primitives": [{"attributes": {"POSITION": 0}, "indices": 2}]}]"#,
            1,
        );
        add_nodes(j, &roots, &nodes);
    });
    let e = load_error(&path);
    assert!(
        e.contains("expands to 68157442 triangles") && e.contains("more than simppm loads"),
        "{e:?}"
    );
}

/// Every extension in extensionsUsed that simppm does not implement is
/// named once in a warning; those it implements are not.
#[test]
fn unimplemented_extensions_are_named_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let unread = [
        "KHR_materials_clearcoat",
        "KHR_materials_volume",
        "KHR_materials_specular",
        "KHR_materials_unlit",
        "ACME_vendor_sparkle",
    ];
    let path = write_gltf(dir.path(), |j, _| {
        let list = unread.map(|e| format!("\"{e}\"")).join(", ");
        *j = j.replacen(
            "\"extensionsUsed\": [\"KHR_lights_punctual\"]",
            &format!("\"extensionsUsed\": [\"KHR_lights_punctual\", \"EXT_mesh_gpu_instancing\", {list}, \"KHR_materials_unlit\"]"),
            1,
        );
    });
    let scene = Scene::load(&path).expect("glTF");
    for ext in unread {
        let n = scene.warnings.iter().filter(|w| w.contains(ext)).count();
        assert_eq!(n, 1, "{ext}: {:?}", scene.warnings);
    }
    for ext in ["KHR_lights_punctual", "EXT_mesh_gpu_instancing"] {
        assert!(
            !scene.warnings.iter().any(|w| w.contains(ext)),
            "{ext}: {:?}",
            scene.warnings
        );
    }
}

/// The default morph weights move the vertices: the mesh's weights, or
/// the node's in their place.
#[test]
fn default_morph_weights_move_the_positions() {
    for (node_weights, y) in [("", 0.5f32), (r#", "weights": [0.25]"#, 0.25)] {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = write_gltf(dir.path(), |j, b| {
            with_accessor(j, b, &floats(&[0.0, 1.0, 0.0].repeat(4)), 5126, 4, "VEC3");
            *j = j.replacen(
                r#""indices": 1, "material": 0}]}]"#,
                r#""indices": 1, "material": 0, "targets": [{"POSITION": 2}]}], "weights": [0.5]}]"#,
                1,
            );
            *j = j.replacen(
                r#""scale": [2.0, 1.0, 2.0]}"#,
                &format!(r#""scale": [2.0, 1.0, 2.0]{node_weights}}}"#),
                1,
            );
        });
        let scene = Scene::load(&path).expect("morphed glTF");
        for t in &scene.triangles {
            for v in t.vertices {
                assert!((v.y - y).abs() < 1e-6, "{node_weights:?}: vertex {v}");
            }
        }
    }
}

/// `EXT_mesh_gpu_instancing` (required by the file) places one copy of the
/// mesh per instance, after the node's transform.
#[test]
fn gpu_instancing_places_every_instance() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, b| {
        let t = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 10.0];
        with_accessor(j, b, &floats(&t), 5126, 3, "VEC3");
        *j = j.replacen(
            r#""scale": [2.0, 1.0, 2.0]}"#,
            r#""scale": [2.0, 1.0, 2.0], "extensions": {"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": 2}}}}"#,
            1,
        );
        *j = j.replacen(
            "\"extensionsUsed\": [\"KHR_lights_punctual\"]",
            "\"extensionsUsed\": [\"KHR_lights_punctual\", \"EXT_mesh_gpu_instancing\"], \"extensionsRequired\": [\"EXT_mesh_gpu_instancing\"]",
            1,
        );
    });
    let scene = Scene::load(&path).expect("instanced glTF (the extension required)");
    assert_eq!(scene.triangles.len(), 6);
    let mut centres: Vec<[i32; 3]> = scene
        .triangles
        .chunks(2)
        .map(|q| {
            let c = (q[0].vertices[0] + q[0].vertices[2]) * 0.5;
            [c.x.round() as i32, c.y.round() as i32, c.z.round() as i32]
        })
        .collect();
    centres.sort();
    assert_eq!(centres, [[0, 0, 0], [0, 0, 20], [20, 0, 0]]);
}

/// `COLOR_0` multiplies the base colour per vertex, interpolated over each
/// triangle.
#[test]
fn color_0_multiplies_the_base_colour() {
    // The floor is the quad (±2, 0, ±2), triangles (0, 1, 2) and (0, 2, 3);
    // its base colour 0.5.
    let reflectance_at = |scene: &Scene, x: f32, z: f32| {
        let hit = scene
            .intersect(Vec3::new(x, 1.0, z), Vec3::NEG_Y)
            .expect("a ray down hits the floor");
        scene.reflectance(&hit)
    };
    // A uniform colour: the base colour times it everywhere.
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, b| {
        with_accessor(
            j,
            b,
            &floats([[1.0f32, 0.5, 0.25]; 4].as_flattened()),
            5126,
            4,
            "VEC3",
        );
        *j = j.replacen(r#"{"POSITION": 0}"#, r#"{"POSITION": 0, "COLOR_0": 2}"#, 1);
    });
    let scene = Scene::load(&path).expect("coloured glTF");
    for (x, z) in [(-1.5, 1.0), (1.0, -1.5), (0.3, 0.2)] {
        let r = reflectance_at(&scene, x, z);
        assert!(
            (r - Vec3::new(0.5, 0.25, 0.125)).abs().max_element() < 1e-6,
            "at ({x}, {z}): {r}"
        );
    }
    // Varying colours are interpolated over each triangle: white at
    // vertices 0 and 2, black at 1 and 3.
    let dir = tempfile::tempdir().expect("tempdir");
    let colors = [[1.0f32, 1.0, 1.0], [0.0; 3], [1.0; 3], [0.0; 3]];
    let path = write_gltf(dir.path(), |j, b| {
        with_accessor(j, b, &floats(colors.as_flattened()), 5126, 4, "VEC3");
        *j = j.replacen(r#"{"POSITION": 0}"#, r#"{"POSITION": 0, "COLOR_0": 2}"#, 1);
    });
    let scene = Scene::load(&path).expect("coloured glTF");
    assert!(
        !scene.warnings.iter().any(|w| w.contains("COLOR_0")),
        "{:?}",
        scene.warnings
    );
    let m = &scene.materials[scene.triangles[0].material as usize];
    assert!(
        (m.kd - Vec3::splat(0.5)).abs().max_element() < 1e-6,
        "kd {}",
        m.kd
    );
    // At triangle (0, 1, 2)'s centroid, the mean of white, black, white.
    let c = reflectance_at(&scene, -2.0 / 3.0, 2.0 / 3.0);
    assert!(
        (c - Vec3::splat(0.5 * 2.0 / 3.0)).abs().max_element() < 1e-5,
        "centroid {c}"
    );
    // Near the black vertex 1 (−2, 2) dark, near the white vertex 2 (2, 2) light.
    let dark = reflectance_at(&scene, -1.8, 1.9);
    let light = reflectance_at(&scene, 1.8, 1.9);
    assert!(
        dark.max_element() < 0.1 && light.min_element() > 0.4,
        "dark {dark}, light {light}"
    );
}

/// A light's `range` is ignored with one warning; a range of 0 is refused.
#[test]
fn light_range_is_warned_about_or_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, _| {
        *j = j.replace(r#""intensity": 2.0}"#, r#""intensity": 2.0, "range": 5.0}"#)
    });
    let scene = Scene::load(&path).expect("light with range");
    assert_eq!(
        scene
            .warnings
            .iter()
            .filter(|w| w.contains("range is ignored"))
            .count(),
        1,
        "{:?}",
        scene.warnings
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let path = write_gltf(dir.path(), |j, _| {
        *j = j.replace(r#""intensity": 2.0}"#, r#""intensity": 2.0, "range": 0.0}"#)
    });
    let e = load_error(&path);
    assert!(
        e.contains("KHR_lights_punctual light 0: range must be a positive number, got 0"),
        "{e:?}"
    );
}

/// Out-of-range glTF values are refused naming the glTF file and the glTF
/// property, also when a scene.toml names the glTF (not the TOML, not MTL
/// keys).
#[test]
fn bad_gltf_values_name_the_gltf_property() {
    type Edit = Box<dyn Fn(&mut String, &mut Vec<u8>)>;
    let material =
        |from: &'static str, to: &'static str| -> Edit { Box::new(move |j, _| *j = j.replacen(from, to, 1)) };
    let cases: [(&str, Edit, &str); 8] = [
        (
            "aspect ratio",
            material(r#""aspectRatio": 1.0"#, r#""aspectRatio": 0.0"#),
            "camera 0: perspective.aspectRatio is 0",
        ),
        (
            "non-affine matrix",
            material(
                r#""mesh": 0, "scale": [2.0, 1.0, 2.0]"#,
                r#""mesh": 0, "matrix": [2.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0]"#,
            ),
            "node 0: matrix's last row is 0.5 0 0 1",
        ),
        (
            "roughness",
            material(r#""roughnessFactor": 1.0"#, r#""roughnessFactor": 5.0"#),
            "material 'grey': pbrMetallicRoughness.roughnessFactor is 5; glTF allows 0 to 1",
        ),
        (
            "metallic",
            material(r#""metallicFactor": 0.0"#, r#""metallicFactor": -3.0"#),
            "material 'grey': pbrMetallicRoughness.metallicFactor is -3",
        ),
        (
            "transmission",
            material(
                r#""roughnessFactor": 1.0}"#,
                r#""roughnessFactor": 1.0}, "extensions": {"KHR_materials_transmission": {"transmissionFactor": 5.0}}"#,
            ),
            "material 'grey': KHR_materials_transmission.transmissionFactor is 5",
        ),
        (
            "ior",
            material(
                r#""roughnessFactor": 1.0}"#,
                r#""roughnessFactor": 1.0}, "extensions": {"KHR_materials_ior": {"ior": 0.5}}"#,
            ),
            "material 'grey': KHR_materials_ior.ior is 0.5",
        ),
        (
            "light intensity",
            material(r#""intensity": 2.0"#, r#""intensity": -2.0"#),
            "KHR_lights_punctual light 0: intensity must be a non-negative number",
        ),
        (
            "spot cone",
            material(
                r#""type": "point""#,
                r#""type": "spot", "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.25}"#,
            ),
            "spot.innerConeAngle 0.5 and spot.outerConeAngle 0.25",
        ),
    ];
    for (name, edit, needle) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        write_gltf(dir.path(), |j, b| {
            *j = j.replacen(
                "\"extensionsUsed\": [\"KHR_lights_punctual\"]",
                "\"extensionsUsed\": [\"KHR_lights_punctual\", \"KHR_materials_transmission\", \"KHR_materials_ior\"]",
                1,
            );
            edit(j, b);
        });
        let toml = dir.path().join("scene.toml");
        std::fs::write(&toml, "obj = \"scene.gltf\"\n").expect("toml");
        let e = load_error(&toml);
        assert!(e.contains(needle) && e.contains("scene.gltf"), "{name}: {e:?}");
        assert!(!e.contains("scene.toml"), "{name}: {e:?}");
        for mtl in ["Kd ", "Ks ", "Ni ", "Tf ", "Pr ", "Ke "] {
            assert!(!e.contains(mtl), "{name}: {e:?} names MTL's {mtl}");
        }
    }
}

/// URIs are relative to the glTF's folder: an absolute path or a scheme is
/// refused; `..` out of the folder is read, with a warning.
#[test]
fn uris_are_contained_in_the_gltf_folder_or_warned_about() {
    let dir = tempfile::tempdir().expect("tempdir");
    let absolute = dir.path().join("scene.bin").display().to_string();
    for uri in [absolute.as_str(), "file:///tmp/scene.bin", "C:/scene.bin"] {
        let path = write_gltf(dir.path(), |j, _| {
            *j = j.replace("\"scene.bin\"", &format!("{uri:?}"))
        });
        let e = load_error(&path);
        assert!(e.contains("is absolute or has a scheme"), "{uri}: {e:?}");
    }
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).expect("sub");
    let path = write_gltf(&sub, |j, _| *j = j.replace("\"scene.bin\"", "\"../scene.bin\""));
    std::fs::rename(sub.join("scene.bin"), dir.path().join("scene.bin")).expect("move bin");
    let scene = Scene::load(&path).expect("../ URI");
    assert!(
        scene
            .warnings
            .iter()
            .any(|w| w.contains("leaves the glTF's folder")),
        "{:?}",
        scene.warnings
    );
    assert!(
        scene.files.contains(&sub.join("../scene.bin")),
        "{:?}",
        scene.files
    );
}

/// A buffer or image naming a device or a FIFO is refused at once (no
/// endless read of /dev/zero, no wait for a FIFO's writer).
#[cfg(unix)]
#[test]
fn special_files_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.bin")).expect("symlink");
    let fifo = dir.path().join("fifo.bin");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo");
    assert!(made.success());
    for name in ["zero.bin", "fifo.bin"] {
        let path = write_gltf(dir.path(), |j, _| {
            *j = j.replace("\"scene.bin\"", &format!("\"{name}\""))
        });
        let e = load_error(&path);
        assert!(
            e.contains(name) && e.contains("is not a regular file"),
            "{name}: {e:?}"
        );
    }
    let path = write_gltf(dir.path(), |j, _| {
        *j = j.replacen(
            r#""roughnessFactor": 1.0}}]"#,
            r#""roughnessFactor": 1.0, "baseColorTexture": {"index": 0}}}], "textures": [{"source": 0}], "images": [{"uri": "zero.bin"}]"#,
            1,
        )
    });
    let e = load_error(&path);
    assert!(
        e.contains("image 0") && e.contains("is not a regular file"),
        "{e:?}"
    );
}
