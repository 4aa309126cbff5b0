//! What a user hands a render must not stall it, exhaust it or be lost to
//! it: special files (FIFOs, `/dev/zero`) as scene inputs are refused at
//! once, naming the file and what it is; every texture an MTL names, read
//! or not, is an input no output may replace; out-of-range values are
//! refused naming the material and key.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKe 5 5 5\n";
const OBJ: &str = "mtllib s.mtl\n\
v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl white\nf 1 2 3 4\n\
v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nv -0.2 1 0.2\nusemtl lamp\nf 5 6 7 8\n";
const TOML: &str =
    "obj = \"s.obj\"\n[camera]\neye = [0.0, 2.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [16, 12]\n";

fn scene(obj: &str, mtl: &str, toml: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, text) in [("s.obj", obj), ("s.mtl", mtl), ("s.toml", toml)] {
        std::fs::write(dir.path().join(name), text).expect("write");
    }
    dir
}

/// Runs simppm, killed after 60 s (a regression that reads a FIFO or
/// `/dev/zero` would otherwise hang the tests).
fn simppm(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run simppm");
    let t = Instant::now();
    while child.try_wait().expect("wait").is_none() {
        if t.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let out = child.wait_with_output().expect("wait");
            panic!(
                "simppm {args:?} still ran after 60 s: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// Asserts a clean refusal (exit 1, no panic) whose message holds `needles`.
fn refused(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "message lacks '{n}': {stderr}");
    }
}

fn mkfifo(path: &Path) {
    let made = Command::new("mkfifo").arg(path).status().expect("mkfifo");
    assert!(made.success(), "mkfifo {}", path.display());
}

const RENDER: [&str; 7] = ["render", "s.toml", "--photons", "500", "--passes", "1", "--out"];

#[test]
fn textures_the_renderer_ignores_are_inputs_no_output_may_replace() {
    let mtl = format!(
        "{MTL}newmtl shiny\nKd 0.5 0.5 0.5\nmap_Bump -bm 0.3 render.png\nmap_Ks spec.png\n\
         disp sub\\height.png\nrefl -type sphere o.png\nnorm n.png\n"
    );
    let d = scene(OBJ, &mtl, TOML);
    let p = d.path();
    std::fs::create_dir(p.join("sub")).expect("mkdir");
    for name in ["render.png", "spec.png", "sub/height.png", "o.png", "n.png"] {
        std::fs::write(p.join(name), b"a texture").expect("write");
    }
    // render.exr writes the preview render.png: the MTL's bump map.
    let out = simppm(&[&RENDER[..], &["render.exr"]].concat(), p);
    refused(&out, &["render.png", "would overwrite the scene file"]);
    for (exr, state) in [
        ("a.exr", "spec.png"),
        ("b.exr", "sub/height.png"),
        ("c.exr", "n.png"),
    ] {
        let out = simppm(&[&RENDER[..], &[exr, "--state", state]].concat(), p);
        refused(&out, &[state, "would overwrite the scene file"]);
    }
    // o.exr's preview is o.png, the reflection map.
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["o.png", "would overwrite the scene file"]);
    for name in ["render.png", "spec.png", "sub/height.png", "o.png", "n.png"] {
        assert_eq!(std::fs::read(p.join(name)).expect("read"), b"a texture", "{name}");
    }
    // The dump as well.
    let out = simppm(&["dump-pass", "s.toml", "--out", "spec.png"], p);
    refused(&out, &["the dump would overwrite the scene file"]);
    assert_eq!(std::fs::read(p.join("spec.png")).expect("read"), b"a texture");
    // An output elsewhere renders (the textures it ignores need not exist
    // to be protected, nor to render).
    let out = simppm(&[&RENDER[..], &["fine.exr"]].concat(), p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn special_files_as_scene_inputs_are_refused_at_once_naming_what_they_are() {
    let env_toml = |map: &str| format!("{TOML}[environment]\nmap = \"{map}\"\n");
    // /dev/zero as an environment map, through a link that has the right
    // extension (by its own name it is refused for its extension first).
    let d = scene(OBJ, MTL, &env_toml("zero.hdr"));
    let p = d.path();
    std::os::unix::fs::symlink("/dev/zero", p.join("zero.hdr")).expect("symlink");
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["zero.hdr: the environment map is a character device"]);
    std::fs::write(p.join("s.toml"), env_toml("/dev/zero")).expect("write");
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(
        &out,
        &["/dev/zero", "environment maps are equirectangular .exr or .hdr"],
    );
    // A FIFO as the OBJ, its material library, a texture, the scene file.
    std::fs::write(p.join("s.toml"), TOML.replace("s.obj", "pipe.obj")).expect("write");
    mkfifo(&p.join("pipe.obj"));
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(
        &out,
        &["pipe.obj: the OBJ mesh is a FIFO (named pipe), not a regular file"],
    );
    std::fs::write(p.join("s.toml"), TOML).expect("write");
    std::fs::write(p.join("s.obj"), OBJ.replace("s.mtl", "pipe.mtl")).expect("write");
    mkfifo(&p.join("pipe.mtl"));
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["pipe.mtl: the material library is a FIFO"]);
    std::fs::write(p.join("s.obj"), OBJ).expect("write");
    std::fs::write(p.join("s.mtl"), format!("{MTL}newmtl t\nmap_Kd tex.png\n")).expect("write");
    std::os::unix::fs::symlink("/dev/zero", p.join("tex.png")).expect("symlink");
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["tex.png: the texture is a character device"]);
    mkfifo(&p.join("pipe.toml"));
    let out = simppm(&["render", "pipe.toml", "--out", "o.exr"], p);
    refused(&out, &["pipe.toml: the scene file is a FIFO"]);
    assert!(!p.join("o.exr").exists());
}

#[test]
fn empty_paths_and_out_of_range_values_are_refused_by_name() {
    let d = scene(OBJ, MTL, &format!("{TOML}[environment]\nmap = \"\"\n"));
    let p = d.path();
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["s.toml", "map is an empty path"]);
    std::fs::write(p.join("s.toml"), TOML.replace("s.obj", "")).expect("write");
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
    refused(&out, &["s.toml", "obj is an empty path"]);
    std::fs::write(p.join("s.toml"), TOML).expect("write");
    for (line, needle) in [
        (
            "Ks 1 1 1\nNs 10\nPr 5",
            "material 'white': Pr must be a number from 0 to 1, got '5'",
        ),
        ("Pm 2", "material 'white': Pm must be a number from 0 to 1"),
        (
            "Ks 1 1 1\nNs -3",
            "material 'white': Ns must be a non-negative number",
        ),
        ("d 1.5", "material 'white': d must be a number from 0 to 1"),
    ] {
        std::fs::write(
            p.join("s.mtl"),
            MTL.replace("Kd 0.7 0.7 0.7", &format!("Kd 0.7 0.7 0.7\n{line}")),
        )
        .expect("write");
        let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
        refused(&out, &["s.obj", needle]);
    }
    std::fs::write(p.join("s.mtl"), MTL).expect("write");
    for (table, needle) in [
        (
            "roughness = 5.0",
            "material 'white': roughness must be from 0 to 1, got 5",
        ),
        ("ior = 0.0", "material 'white': ior must be a number above 1"),
        ("ior = -2.0", "material 'white': ior must be a number above 1"),
    ] {
        std::fs::write(
            p.join("s.toml"),
            format!("{TOML}[[material]]\nname = \"white\"\ntype = \"plastic\"\n{table}\n"),
        )
        .expect("write");
        let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), p);
        refused(&out, &["s.toml", needle]);
    }
    assert!(!p.join("o.exr").exists());
}

#[test]
fn triangles_whose_products_overflow_are_not_called_zero_area() {
    let obj = "v -1e30 0 -1e30\nv -1e30 0 1e30\nv 1e30 0 1e30\nf 1 2 3\n";
    let d = scene(obj, MTL, TOML);
    let out = simppm(&[&RENDER[..], &["o.exr"]].concat(), d.path());
    refused(&out, &["s.obj", "overflow"]);
}

/// A turn is a turn however many are given: `rotation_deg` is reduced
/// before it meets the map's 32-bit azimuths.
#[test]
fn huge_environment_rotations_turn_the_map_by_what_they_say() {
    let d = scene(OBJ, MTL, TOML);
    let p = d.path();
    // 8 x 4 pixels, each column its own red.
    let pixels: Vec<image::Rgb<f32>> = (0..4)
        .flat_map(|_| (0..8).map(|x| image::Rgb([x as f32 + 1.0, 1.0, 1.0])))
        .collect();
    let mut hdr = Vec::new();
    image::codecs::hdr::HdrEncoder::new(&mut hdr)
        .encode(&pixels, 8, 4)
        .expect("encode");
    std::fs::write(p.join("sky.hdr"), hdr).expect("write");
    let load = |rotation: &str| {
        let toml = format!("{TOML}[environment]\nmap = \"sky.hdr\"\nrotation_deg = {rotation}\n");
        std::fs::write(p.join("s.toml"), toml).expect("write");
        simppm::Scene::load(&p.join("s.toml")).expect("loads")
    };
    let dirs: Vec<glam::Vec3> = (0..16)
        .map(|i| {
            let phi = i as f32 * 0.39 + 0.1;
            glam::Vec3::new(phi.sin(), 0.3, -phi.cos()).normalize()
        })
        .collect();
    let radiance = |s: &simppm::Scene| -> Vec<glam::Vec3> {
        let env = s.environment.as_ref().expect("an environment");
        dirs.iter().map(|&d| env.radiance(d)).collect()
    };
    // 360 · 2^20 + 96 is exact in f32; it is 96 degrees.
    let exact = radiance(&load("96.0"));
    let turned = radiance(&load("377487456.0"));
    assert_eq!(exact, turned);
    let plain = radiance(&load("0.0"));
    assert_ne!(exact, plain, "the rotation turns the map");
    // 1e30 degrees: whatever it is modulo 360, the map keeps its columns.
    let r = (f64::from(1e30f32)).rem_euclid(360.0) as f32;
    assert_eq!(radiance(&load("1e30")), radiance(&load(&format!("{r:?}"))));
    let columns: std::collections::BTreeSet<u32> =
        radiance(&load("1e30")).iter().map(|c| c.x as u32).collect();
    assert!(columns.len() > 4, "{columns:?}");
}
