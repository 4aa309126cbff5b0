//! Textured reflectance (`map_Kd`, glTF `baseColorTexture`): the texture is
//! what the camera sees under a uniform sky, in the right place and
//! orientation, in every integrator; textures are looked up at photon
//! bounces too (a textured furnace reaches its closed form); glTF images in
//! a `.glb`'s buffer with a sampler's wrap modes; bad textures name their
//! file.

mod common;

use common::*;
use simppm::{Integrator, RenderSettings, Scene};
use std::path::Path;

/// sRGB-encoded 8-bit value to linear (IEC 61966-2-1), written out here so
/// that the test does not lean on the renderer's own decoder.
fn linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Quadrant colours of the test texture, top left, top right, bottom left,
/// bottom right as the image is stored (row 0 at the top).
const QUADRANTS: [[u8; 3]; 4] = [[200, 40, 40], [40, 200, 40], [40, 40, 200], [128, 128, 128]];

/// An 8 × 8 PNG whose 4 × 4 quadrants are [`QUADRANTS`].
fn quadrant_png() -> Vec<u8> {
    let mut pixels = Vec::new();
    for y in 0..8 {
        for x in 0..8 {
            pixels.extend_from_slice(&QUADRANTS[(y / 4) * 2 + x / 4]);
        }
    }
    let image = image::RgbImage::from_raw(8, 8, pixels).expect("8x8");
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .expect("encode png");
    png
}

/// A camera 5 above the plane [-1, 1]² (y = 0), looking down with −z up the
/// frame, framing the plane exactly: pixel (i, j) of 16 × 16 sees the
/// plane's point ((i + ½)/8 − 1, 0, (j + ½)/8 − 1).
const TOP_CAMERA: &str = "eye = [0.0, 5.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\n\
                          fov_y_deg = 22.619865\nresolution = [16, 16]";

/// Checks that each pixel of `image` away from the quadrant borders (where
/// the bilinear filter blends neighbours over half a texel, a pixel here)
/// shows its quadrant's reflectance times the sky's radiance `sky`.
fn assert_shows_quadrants(image: &[[f32; 3]], sky: f32, what: &str, quadrant_of: fn(usize) -> usize) {
    let mut worst = 0.0f32;
    let mut sums = [[0.0f64; 3]; 4];
    let mut counts = [0usize; 4];
    for j in 0..16 {
        for i in 0..16 {
            if matches!(i, 7 | 8) || matches!(j, 7 | 8) {
                continue;
            }
            let q = quadrant_of((j / 8) * 2 + i / 8);
            let p = image[j * 16 + i];
            for c in 0..3 {
                let expected = linear(QUADRANTS[q][c]) * sky;
                worst = worst.max((p[c] - expected).abs() / expected);
                sums[q][c] += f64::from(p[c]);
            }
            counts[q] += 1;
        }
    }
    for q in 0..4 {
        for c in 0..3 {
            let m = sums[q][c] / counts[q] as f64;
            let expected = f64::from(linear(QUADRANTS[q][c]) * sky);
            assert!(
                (m - expected).abs() < 0.03 * expected,
                "{what}: quadrant {q} channel {c}: mean {m}, texture × sky {expected}"
            );
        }
    }
    eprintln!("{what}: worst pixel off by {:.1}%", worst * 100.0);
    assert!(worst < 0.25, "{what}: a pixel is off by {:.1}%", worst * 100.0);
}

/// Renders with the three integrators and checks each shows the quadrants.
fn assert_all_integrators_show_quadrants(
    scene: &Scene,
    sky: f32,
    what: &str,
    quadrant_of: fn(usize) -> usize,
) {
    for (name, settings, passes) in [
        (
            "ppm --direct nee",
            RenderSettings {
                photons: 100_000,
                radius: Some(0.03),
                ..RenderSettings::default()
            },
            16,
        ),
        (
            "ppm --direct photons",
            RenderSettings {
                photons: 200_000,
                radius: Some(0.03),
                direct: simppm::integrators::ppm::DirectLight::Photons,
                ..RenderSettings::default()
            },
            32,
        ),
        (
            "path",
            RenderSettings {
                integrator: Integrator::Path,
                ..RenderSettings::default()
            },
            64,
        ),
    ] {
        let image = render(scene, settings, passes);
        assert_shows_quadrants(&image, sky, &format!("{what}, {name}"), quadrant_of);
    }
}

#[test]
fn a_map_kd_texture_shows_in_place_under_a_uniform_sky() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("quadrants.png"), quadrant_png()).expect("png");
    // Image top left (vt 0 1) at (−1, 0, −1), u along +x, the image's rows
    // down along +z. `-clamp on` keeps the frame's edge pixels from reading
    // the opposite side; Kd is replaced by the texture.
    let obj = "v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nvt 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n\
               usemtl tex\nf 1/1 2/2 3/3 4/4\n";
    let mtl = "newmtl tex\nKd 0.3 0.3 0.3\nmap_Kd -clamp on quadrants.png\n";
    let toml = write_scene(
        dir.path(),
        "plane",
        obj,
        mtl,
        &format!("{TOP_CAMERA}\n[environment]\ncolor = [2.0, 2.0, 2.0]"),
    );
    let scene = Scene::load(&toml).expect("textured scene");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert!(scene.files.iter().any(|f| f.ends_with("quadrants.png")));
    assert_all_integrators_show_quadrants(&scene, 2.0, "map_Kd", |q| q);

    // The texture's bytes are part of the scene's identity (resume checks).
    let before = scene.content_hash;
    let mut png = quadrant_png();
    png.extend_from_slice(b"trailing");
    std::fs::write(dir.path().join("quadrants.png"), png).expect("png");
    assert_ne!(Scene::load(&toml).expect("scene").content_hash, before);
}

/// A textured furnace: every face of a closed cube emits 1 and reflects by
/// a texture of 0.5 (an EXR, exact in half floats) where its `Kd` says 0.9,
/// so the radiance is 1 / (1 − 0.5) = 2 only if photons and paths bounce
/// by the texture (by `Kd` it would be 10).
#[test]
fn photon_bounces_read_the_texture_a_textured_furnace() {
    let dir = tempfile::tempdir().expect("tempdir");
    simppm::io::image::write_exr(&dir.path().join("half.exr"), 2, 2, &[[0.5; 3]; 4]).expect("exr");
    let faces = [
        [[-1., -1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., -1., -1.]],
        [[-1., 1., -1.], [1., 1., -1.], [1., 1., 1.], [-1., 1., 1.]],
        [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.]],
        [[-1., -1., 1.], [-1., 1., 1.], [1., 1., 1.], [1., -1., 1.]],
        [[-1., -1., -1.], [-1., 1., -1.], [-1., 1., 1.], [-1., -1., 1.]],
        [[1., -1., -1.], [1., -1., 1.], [1., 1., 1.], [1., 1., -1.]],
    ];
    let mut obj = String::from("vt 0 0\nvt 0 1\nvt 1 1\nvt 1 0\nusemtl glow\n");
    for (k, f) in faces.iter().enumerate() {
        for p in f {
            obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        let b = 4 * k;
        obj += &format!("f {}/1 {}/2 {}/3 {}/4\n", b + 1, b + 2, b + 3, b + 4);
    }
    let toml = write_scene(
        dir.path(),
        "furnace",
        &obj,
        "newmtl glow\nKd 0.9 0.9 0.9\nKe 1 1 1\nmap_Kd half.exr\n",
        "eye = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, -1.0]\nfov_y_deg = 30\nresolution = [16, 16]",
    );
    let scene = Scene::load(&toml).expect("furnace");
    for (name, settings, passes) in [
        (
            "ppm",
            RenderSettings {
                photons: 100_000,
                radius: Some(0.05),
                max_depth: 64,
                ..RenderSettings::default()
            },
            16,
        ),
        (
            "path",
            RenderSettings {
                integrator: Integrator::Path,
                max_depth: 64,
                ..RenderSettings::default()
            },
            512,
        ),
    ] {
        let m = mean(&render(&scene, settings, passes));
        eprintln!("textured furnace: {name} mean {m}, closed form 2");
        assert!(
            (m - 2.0).abs() < 0.02,
            "textured furnace, {name}: mean {m}, closed form 2"
        );
    }
}

/// The same plane as a `.glb`: the PNG in the binary chunk, a sampler that
/// clamps, coordinates in TEXCOORD_1 as the material's `texCoord` says
/// (TEXCOORD_0 holds nonsense), a base colour factor of ½ on top.
fn write_glb(path: &Path, sampler: &str, png: &[u8], metallic: f32, roughness: f32, info_extra: &str) {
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
    // glTF's uv: (0, 0) the image's top left.
    for uv in [[0.0f32, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]] {
        for c in uv {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for _ in 0..4 {
        for c in [0.9f32, 0.1] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let image_offset = bin.len();
    bin.extend_from_slice(png);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0", "generator": "simppm test"}},
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [{{"name": "plane", "mesh": 0}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0, "TEXCOORD_1": 1, "TEXCOORD_0": 2}}, "indices": 3, "material": 0}}]}}],
  "materials": [{{"name": "tex", "pbrMetallicRoughness": {{"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "baseColorTexture": {{"index": 0, "texCoord": 1{info_extra}}}, "metallicFactor": {metallic}, "roughnessFactor": {roughness}}}}}],
  "textures": [{{"source": 0, "sampler": 0}}],
  "samplers": [{sampler}],
  "images": [{{"bufferView": 4, "mimeType": "image/png"}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1.0, 0.0, -1.0], "max": [1.0, 0.0, 1.0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"}},
    {{"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"}},
    {{"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 32}},
    {{"buffer": 0, "byteOffset": 80, "byteLength": 32}},
    {{"buffer": 0, "byteOffset": 112, "byteLength": 12}},
    {{"buffer": 0, "byteOffset": {image_offset}, "byteLength": {}}}
  ],
  "buffers": [{{"byteLength": {}}}]
}}"#,
        png.len(),
        bin.len(),
    );
    let glb = glb(json.as_bytes(), &bin);
    std::fs::write(path, glb).expect("write glb");
}

#[test]
fn a_glb_base_colour_texture_shows_in_place_times_its_factor() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_glb(
        &dir.path().join("plane.glb"),
        r#"{"wrapS": 33071, "wrapT": 33071}"#,
        &quadrant_png(),
        0.0,
        1.0,
        "",
    );
    let toml = dir.path().join("plane.toml");
    std::fs::write(
        &toml,
        format!("obj = \"plane.glb\"\n[camera]\n{TOP_CAMERA}\n[environment]\ncolor = [4.0, 4.0, 4.0]\n"),
    )
    .expect("toml");
    let scene = Scene::load(&toml).expect("glb scene");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    // Factor ½ × sky 4.
    assert_all_integrators_show_quadrants(&scene, 2.0, "glb baseColorTexture", |q| q);

    // A smooth metal of that base colour mirrors the sky tinted by it: the
    // same picture.
    write_glb(
        &dir.path().join("plane.glb"),
        r#"{"wrapS": 33071, "wrapT": 33071}"#,
        &quadrant_png(),
        1.0,
        0.0,
        "",
    );
    let scene = Scene::load(&toml).expect("metal glb scene");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert_all_integrators_show_quadrants(&scene, 2.0, "glb metal baseColorTexture", |q| q);

    // KHR_texture_transform: turned half a turn about (0, 0) and moved
    // back by (1, 1), the image shows upside down: each quadrant shows the
    // opposite one.
    write_glb(
        &dir.path().join("plane.glb"),
        r#"{"wrapS": 33071, "wrapT": 33071}"#,
        &quadrant_png(),
        0.0,
        1.0,
        r#", "extensions": {"KHR_texture_transform": {"rotation": 3.14159265, "offset": [1.0, 1.0]}}"#,
    );
    let scene = Scene::load(&toml).expect("transformed glb scene");
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert_all_integrators_show_quadrants(&scene, 2.0, "glb KHR_texture_transform", |q| 3 - q);
}

/// Per quadrant (the border rows and columns left out), the mean colour.
fn quadrant_means(image: &[[f32; 3]]) -> [[f64; 3]; 4] {
    let mut sums = [[0.0f64; 3]; 4];
    let mut counts = [0usize; 4];
    for j in (0..16).filter(|j| !matches!(j, 7 | 8)) {
        for i in (0..16).filter(|i| !matches!(i, 7 | 8)) {
            let q = (j / 8) * 2 + i / 8;
            for c in 0..3 {
                sums[q][c] += f64::from(image[j * 16 + i][c]);
            }
            counts[q] += 1;
        }
    }
    sums.map(|s| s.map(|v| v / counts[0] as f64))
}

/// A rough textured metal: camera paths that continue through it weigh their
/// light samples and bounces by the textured BSDF (the tint looked up at the
/// hit), as the path tracer does. Regression: the photon mapper's camera
/// paths used the untextured BSDF there, so the plate came out the uniform
/// factor colour while the path tracer showed the texture.
#[test]
fn camera_paths_through_a_rough_textured_metal_see_its_texture() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_glb(
        &dir.path().join("plane.glb"),
        r#"{"wrapS": 33071, "wrapT": 33071}"#,
        &quadrant_png(),
        1.0,
        0.5,
        "",
    );
    let toml = dir.path().join("plane.toml");
    std::fs::write(
        &toml,
        format!("obj = \"plane.glb\"\n[camera]\n{TOP_CAMERA}\n[environment]\ncolor = [4.0, 4.0, 4.0]\n"),
    )
    .expect("toml");
    let scene = Scene::load(&toml).expect("rough metal glb scene");
    let ppm = quadrant_means(&render(
        &scene,
        RenderSettings {
            photons: 20_000,
            ..RenderSettings::default()
        },
        32,
    ));
    let path = quadrant_means(&render(
        &scene,
        RenderSettings {
            integrator: Integrator::Path,
            ..RenderSettings::default()
        },
        64,
    ));
    for q in 0..4 {
        for c in 0..3 {
            let (a, b) = (ppm[q][c], path[q][c]);
            assert!(
                (a - b).abs() < 0.05 * b,
                "quadrant {q} channel {c}: photon mapper {a}, path tracer {b}"
            );
        }
    }
    // The texture shows: the red quadrant is red, the blue one blue, in the
    // texture's proportions (a near-normal view of a metal reflects about
    // its colour at normal incidence).
    let (red, blue) = (path[0], path[2]);
    let want = f64::from(linear(QUADRANTS[0][0]) / linear(QUADRANTS[0][2]));
    assert!(
        (red[0] / red[2] / want - 1.0).abs() < 0.15 && (blue[2] / blue[0] / want - 1.0).abs() < 0.15,
        "red quadrant {red:?}, blue quadrant {blue:?}: the texture's ratio is {want}"
    );
}

#[test]
fn bad_textures_name_their_file_and_the_problem() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let obj = "v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nvt 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n\
               usemtl tex\nf 1/1 2/2 3/3 4/4\n";
    let sky = "eye = [0.0, 5.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\n\
               [environment]\ncolor = [1.0, 1.0, 1.0]";
    std::fs::write(d.join("broken.png"), b"\x89PNG\r\n\x1a\n truncated").expect("write");
    simppm::io::image::write_exr(&d.join("negative.exr"), 1, 1, &[[0.5, -1.0, 0.5]]).expect("exr");
    for (name, map, expect) in [
        ("missing", "map_Kd nowhere.png", "nowhere.png"),
        ("broken", "map_Kd broken.png", "broken.png"),
        ("negative", "map_Kd negative.exr", "negative.exr"),
        ("option", "map_Kd -clamp sometimes broken.png", "-clamp"),
        ("nofile", "map_Kd -s 2 2", "no image file"),
    ] {
        let toml = write_scene(d, name, obj, &format!("newmtl tex\n{map}\n"), sky);
        let e = Scene::load(&toml).expect_err(name).to_string();
        eprintln!("{name}: {e}");
        assert!(e.contains(expect), "{name}: {e}");
        assert!(
            e.contains(name) || e.contains(".png") || e.contains(".exr"),
            "{name}: {e}"
        );
    }
    // A texture without coordinates on the mesh: a warning naming the object.
    let toml = write_scene(
        d,
        "nouv",
        "o slab\nv -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl tex\nf 1 2 3 4\n",
        "newmtl tex\nmap_Kd negative.exr\n",
        sky,
    );
    assert!(Scene::load(&toml).is_err());
    simppm::io::image::write_exr(&d.join("grey.exr"), 1, 1, &[[0.5; 3]]).expect("exr");
    std::fs::write(d.join("nouv.mtl"), "newmtl tex\nmap_Kd grey.exr\n").expect("mtl");
    let scene = Scene::load(&toml).expect("nouv");
    assert!(
        scene
            .warnings
            .iter()
            .any(|w| w.contains("slab") && w.contains("no texture coordinates")),
        "{:?}",
        scene.warnings
    );
    // glTF: a corrupt embedded image, an image file that is not there, a
    // data URI that is not base64.
    write_glb(&d.join("bad.glb"), "{}", b"not a png at all", 0.0, 1.0, "");
    let e = Scene::load(&d.join("bad.glb")).expect_err("bad glb").to_string();
    assert!(e.contains("bad.glb") && e.contains("image 0"), "{e}");
    for (name, uri, expect) in [
        ("missing-image", "gone.png", "gone.png"),
        ("bad-data", "data:image/png;base64,!!!!", "image 0"),
    ] {
        let gltf = d.join(format!("{name}.gltf"));
        std::fs::write(
            &gltf,
            format!(
                r#"{{"asset": {{"version": "2.0"}}, "scenes": [{{"nodes": []}}],
  "materials": [{{"pbrMetallicRoughness": {{"baseColorTexture": {{"index": 0}}, "metallicFactor": 0.0}}}}],
  "textures": [{{"source": 0}}], "images": [{{"uri": "{uri}"}}]}}"#
            ),
        )
        .expect("gltf");
        let e = Scene::load(&gltf).expect_err(name).to_string();
        eprintln!("{name}: {e}");
        assert!(
            e.contains(&format!("{name}.gltf")) && e.contains(expect),
            "{name}: {e}"
        );
    }
}
