//! Helpers shared by the integration tests: scenes written to temporary
//! directories, the built-in scenes, and image comparisons.

#![allow(dead_code)]

use simppm::{RenderSettings, Renderer, Scene};
use std::path::{Path, PathBuf};

/// Writes `name.obj`, `name.mtl` and `name.toml` into `dir`; returns the TOML path.
pub fn write_scene(dir: &Path, name: &str, obj: &str, mtl: &str, camera: &str) -> PathBuf {
    std::fs::write(
        dir.join(format!("{name}.obj")),
        format!("mtllib {name}.mtl\n{obj}"),
    )
    .expect("write obj");
    std::fs::write(dir.join(format!("{name}.mtl")), mtl).expect("write mtl");
    let toml = dir.join(format!("{name}.toml"));
    std::fs::write(&toml, format!("obj = \"{name}.obj\"\n[camera]\n{camera}\n")).expect("write toml");
    toml
}

/// OBJ text of an axis-aligned quad: four vertices (counter-clockwise seen
/// from the front) appended after `base` existing vertices.
pub fn quad(v: [[f32; 3]; 4], base: usize, material: &str) -> String {
    let mut s = String::new();
    for p in v {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    s += &format!(
        "usemtl {material}\nf {} {} {} {}\n",
        base + 1,
        base + 2,
        base + 3,
        base + 4
    );
    s
}

/// The inside of the cube [-1, 1]^3, every face facing inwards.
pub fn closed_cube(material: &str) -> String {
    let faces = [
        [[-1., -1., -1.], [-1., -1., 1.], [1., -1., 1.], [1., -1., -1.]], // floor, +y
        [[-1., 1., -1.], [1., 1., -1.], [1., 1., 1.], [-1., 1., 1.]],     // ceiling, -y
        [[-1., -1., -1.], [1., -1., -1.], [1., 1., -1.], [-1., 1., -1.]], // back, +z
        [[-1., -1., 1.], [-1., 1., 1.], [1., 1., 1.], [1., -1., 1.]],     // front, -z
        [[-1., -1., -1.], [-1., 1., -1.], [-1., 1., 1.], [-1., -1., 1.]], // left, +x
        [[1., -1., -1.], [1., -1., 1.], [1., 1., 1.], [1., 1., -1.]],     // right, -x
    ];
    faces
        .iter()
        .enumerate()
        .map(|(i, f)| quad(*f, 4 * i, material))
        .collect()
}

/// OBJ text of a UV sphere (vertex normals, outward) of radius `r` about
/// `c`, after `base` vertices and `normal_base` normals: 25 × 48 of each.
pub fn sphere(c: glam::Vec3, r: f32, base: usize, normal_base: usize, material: &str) -> String {
    let (rings, segments) = (24usize, 48usize);
    let mut s = String::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            let n = glam::Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            let p = c + n * r;
            s += &format!("v {} {} {}\nvn {} {} {}\n", p.x, p.y, p.z, n.x, n.y, n.z);
        }
    }
    s += &format!("usemtl {material}\n");
    let at = |i: usize, j: usize| base + i * segments + j % segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            // Counter-clockwise seen from outside.
            // Normals are numbered on from those before.
            let [na, nb, nc, nd] = [a, b, c, d].map(|v| v - base + normal_base);
            if i > 0 {
                s += &format!("f {a}//{na} {b}//{nb} {c}//{nc}\n");
            }
            if i + 1 < rings {
                s += &format!("f {a}//{na} {c}//{nc} {d}//{nd}\n");
            }
        }
    }
    s
}

/// A binary glTF (`.glb`): the JSON chunk (padded with spaces) and the
/// binary chunk (padded with zeros) in the 12-byte container.
pub fn glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let mut json = json.to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&((12 + 8 + json.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&bin);
    glb
}

/// Renders `passes` passes and returns the image.
pub fn render(scene: &Scene, settings: RenderSettings, passes: u32) -> Vec<[f32; 3]> {
    let mut r = Renderer::new(scene, settings).expect("settings");
    for _ in 0..passes {
        r.render_pass().expect("pass");
    }
    r.film().image()
}

/// Mean of the channel average over pixels.
pub fn mean(image: &[[f32; 3]]) -> f64 {
    image
        .iter()
        .map(|p| f64::from(p[0] + p[1] + p[2]) / 3.0)
        .sum::<f64>()
        / image.len() as f64
}

/// Root-mean-square difference over all channels.
pub fn rmse(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (0..3).map(|c| f64::from(x[c] - y[c]).powi(2)).sum::<f64>())
        .sum();
    (s / (3 * a.len()) as f64).sqrt()
}

/// Every built-in scene (`scenes/NAME/NAME.toml`), by name, sorted.
pub fn built_in_scenes() -> Vec<(String, Scene)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("scenes/")
        .map(|e| e.expect("entry").path())
        .collect();
    dirs.sort();
    dirs.iter()
        .map(|d| {
            let name = d.file_name().expect("name").to_string_lossy().into_owned();
            let scene = Scene::load(&d.join(format!("{name}.toml"))).expect("scene loads");
            (name, scene)
        })
        .collect()
}

/// `scene` seen by its own camera at `width` × `height` pixels.
pub fn small(mut scene: Scene, width: u32, height: u32) -> Scene {
    let c = scene.camera.clone();
    scene.camera =
        simppm::scene::camera::Camera::new(c.eye, c.look_at, glam::Vec3::Y, c.fov_y_deg, width, height);
    scene
}
