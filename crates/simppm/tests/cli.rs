//! The `simppm` binary as a user meets it: bad input gives a clear message
//! naming the file and the problem, a non-zero exit and no panic, and leaves
//! no output behind; good input writes the EXR, the PNG preview and dumps.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn simppm(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run simppm")
}

const GOOD_MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKe 5 5 5\n";
const GOOD_OBJ: &str = "\
v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl white\nf 1 2 3 4\n\
v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nv -0.2 1 0.2\nusemtl lamp\nf 5 6 7 8\n";
const CAMERA: &str = "[camera]\neye = [0.0, 2.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [16, 12]\n";

struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new() -> Self {
        Self {
            dir: tempfile::tempdir().expect("tempdir"),
        }
    }
    fn path(&self) -> &Path {
        self.dir.path()
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path().join(name);
        std::fs::write(&p, text).expect("write");
        p
    }
    /// A scene with the given OBJ body (mtllib added), MTL and camera table.
    fn scene(&self, obj: &str, mtl: &str, camera: &str) {
        self.write("s.obj", &format!("mtllib s.mtl\n{obj}"));
        self.write("s.mtl", mtl);
        self.write("s.toml", &format!("obj = \"s.obj\"\n{camera}"));
    }
    /// Runs `render s.toml` and asserts a clean failure whose message holds
    /// every one of `needles`.
    fn fails(&self, args: &[&str], needles: &[&str]) {
        let out = simppm(args, self.path());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "expected failure for {args:?}; stderr: {stderr}"
        );
        // 1 for bad input, 2 for a malformed command line (clap's usage error).
        assert!(
            matches!(out.status.code(), Some(1 | 2)),
            "exit code for {args:?}; stderr: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "panic for {args:?}: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "message for {args:?} lacks '{n}': {stderr}");
        }
        assert!(
            !self.path().join("out.exr").exists(),
            "output left behind for {args:?}"
        );
        assert!(
            !self.path().join("out.png").exists(),
            "preview left behind for {args:?}"
        );
    }
}

const RENDER: [&str; 6] = ["render", "s.toml", "--passes", "2", "--out", "out.exr"];

#[test]
fn missing_scene_file() {
    let c = Case::new();
    c.fails(
        &["render", "nowhere.toml", "--out", "out.exr"],
        &["nowhere.toml", "No such file"],
    );
    c.fails(&["render", "nowhere.obj", "--out", "out.exr"], &["nowhere.obj"]);
}

#[test]
fn missing_obj_named_by_the_toml() {
    let c = Case::new();
    c.write("s.toml", &format!("obj = \"gone.obj\"\n{CAMERA}"));
    c.fails(&RENDER, &["gone.obj"]);
}

#[test]
fn malformed_obj() {
    let c = Case::new();
    c.scene("v 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 9\n", GOOD_MTL, CAMERA);
    c.fails(
        &RENDER,
        &["s.obj", "line 5", "face refers to vertex 9, but the file has 3"],
    );
    c.scene("v 1 zero 0\nf 1 1 1\n", GOOD_MTL, CAMERA);
    c.fails(&RENDER, &["s.obj", "line 2", "'zero' where a number belongs"]);
    c.write("s.obj", "this is not an obj file\n");
    c.fails(&RENDER, &["s.obj"]);
}

#[test]
fn missing_mtl() {
    let c = Case::new();
    c.write("s.obj", &format!("mtllib absent.mtl\n{GOOD_OBJ}"));
    c.write("s.toml", &format!("obj = \"s.obj\"\n{CAMERA}"));
    c.fails(&RENDER, &["s.obj", "absent.mtl"]);
}

#[test]
fn no_emissive_triangle() {
    let c = Case::new();
    c.scene(
        GOOD_OBJ,
        "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.5 0.5 0.5\n",
        CAMERA,
    );
    c.fails(&RENDER, &["s.obj", "no emissive triangle"]);
}

#[test]
fn non_finite_coordinates() {
    let c = Case::new();
    for bad in ["nan", "inf", "-inf"] {
        c.scene(
            &GOOD_OBJ.replacen("v -1 0 -1", &format!("v -1 {bad} -1"), 1),
            GOOD_MTL,
            CAMERA,
        );
        c.fails(&RENDER, &["s.obj", "non-finite", "line 2"]);
    }
}

#[test]
fn degenerate_triangles() {
    let c = Case::new();
    // Only degenerate triangles: an error.
    c.scene(
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nusemtl lamp\nf 1 2 3\n",
        GOOD_MTL,
        CAMERA,
    );
    c.fails(&RENDER, &["s.obj", "non-zero area"]);
    // Some degenerate triangles: dropped with a warning, the render goes on.
    c.scene(
        &format!("{GOOD_OBJ}v 0 0 0\nv 1 0 0\nv 2 0 0\nf 9 10 11\n"),
        GOOD_MTL,
        CAMERA,
    );
    let out = simppm(&RENDER, c.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("dropped 1 degenerate triangle"), "{stderr}");
}

/// Renders `s.toml` (2 passes) and returns stderr and the EXR's bytes.
fn render_ok(c: &Case) -> (String, Vec<u8>) {
    let out = simppm(&RENDER, c.path());
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let exr = std::fs::read(c.path().join("out.exr")).expect("out.exr");
    for f in ["out.exr", "out.png"] {
        std::fs::remove_file(c.path().join(f)).expect("remove output");
    }
    (stderr, exr)
}

/// What tobj drops in silence or reports without a place is found with
/// its file and line: byte-order marks, unknown materials, short faces,
/// one-number colours (a panic in tobj), emission the film cannot sum,
/// transmission above 1.
#[test]
fn obj_and_mtl_problems_name_their_file_and_line() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    let (_, reference) = render_ok(&c);

    // A UTF-8 byte-order mark before `mtllib` (OBJ) and `newmtl` (MTL)
    // once dropped that line: "no emissive triangle".
    c.write("s.obj", &format!("\u{feff}mtllib s.mtl\n{GOOD_OBJ}"));
    c.write("s.mtl", &format!("\u{feff}{GOOD_MTL}"));
    let (_, image) = render_ok(&c);
    assert!(image == reference, "a byte-order mark changed the image");

    // `Kd 0.7` means 0.7 0.7 0.7 (tobj panicked on it).
    c.scene(GOOD_OBJ, &GOOD_MTL.replace("Kd 0.7 0.7 0.7", "Kd 0.7"), CAMERA);
    let (_, image) = render_ok(&c);
    assert!(image == reference, "Kd with one number differs from three");

    // An unknown material and faces of one and two vertices: warnings
    // with the line, and the image of the good faces.
    c.scene(
        &format!("{GOOD_OBJ}usemtl nosuch\nf 1 2\nf 3\n"),
        GOOD_MTL,
        CAMERA,
    );
    let (stderr, _) = render_ok(&c);
    for needle in [
        "s.obj: line 14: usemtl 'nosuch' names no material",
        "s.obj: dropped 2 face(s) of fewer than 3 vertices (line 15, 16)",
    ] {
        assert!(stderr.contains(needle), "lacks {needle:?}: {stderr}");
    }
    assert!(
        !stderr.contains("degenerate"),
        "short faces counted twice: {stderr}"
    );

    // A bad value in the MTL names the MTL and its line.
    c.scene(
        GOOD_OBJ,
        &GOOD_MTL.replace("Kd 0.7 0.7 0.7", "Kd 0.7 0.7"),
        CAMERA,
    );
    c.fails(
        &RENDER,
        &["s.mtl: line 2: Kd takes one or three numbers, found 2"],
    );

    // Emission beyond what the film's fixed point can sum is refused
    // (2e38 rendered black, 1e20 saturated every pixel).
    for ke in ["2e38", "1e20", "2e10"] {
        c.scene(
            GOOD_OBJ,
            &GOOD_MTL.replace("Ke 5 5 5", &format!("Ke {ke} 1 1")),
            CAMERA,
        );
        c.fails(&RENDER, &["s.obj", "material 'lamp'", "Ke", "above 1e10"]);
    }
    c.scene(GOOD_OBJ, &GOOD_MTL.replace("Ke 5 5 5", "Ke 1e9 1e9 1e9"), CAMERA);
    render_ok(&c);

    // Tf above 1 is clamped with a warning, as Kd is.
    let glass = "newmtl white\nillum 7\nNi 1.5\nTf 5 5 5\nnewmtl lamp\nKe 5 5 5\n";
    c.scene(GOOD_OBJ, glass, CAMERA);
    let (stderr, clamped) = render_ok(&c);
    assert!(
        stderr.contains("material 'white': Tf [5.0, 5.0, 5.0] transmits more than it receives; clamped to 1"),
        "{stderr}"
    );
    c.scene(GOOD_OBJ, &glass.replace("Tf 5 5 5", "Tf 1 1 1"), CAMERA);
    let (_, one) = render_ok(&c);
    assert!(clamped == one, "Tf 5 was not clamped to 1");
}

/// What changes the look and is left out gets one warning: `Ks` without a
/// roughness, `Ni` on a diffuse surface, `Ns` on a mirror, an object whose
/// diffuse faces all turn their backs to the camera (reversed winding
/// renders black).
#[test]
fn warnings_name_what_is_left_out() {
    let c = Case::new();
    let mtl =
        "newmtl white\nKd 0.7 0.7 0.7\nKs 0.5 0.5 0.5\nNi 1.45\nnewmtl lamp\nKe 5 5 5\nillum 5\nNs 200\n";
    // The floor wound clockwise seen from above: it faces down, away from
    // the camera above it.
    let reversed = GOOD_OBJ.replacen("f 1 2 3 4", "o floor\nf 4 3 2 1", 1);
    c.scene(&reversed, mtl, CAMERA);
    let (stderr, _) = render_ok(&c);
    for needle in [
        "material 'white': ignored Ks without Ns or Pr (diffuse here), Ni (only glass, illum 7, refracts, and a plastic's coat)",
        "material 'lamp': ignored Ns (a perfectly smooth mirror or glass; Pr makes it rough)",
        "object 'floor': all 2 of its diffuse faces point away from the camera",
    ] {
        assert!(stderr.contains(needle), "lacks {needle:?}: {stderr}");
    }
    // Wound the right way, it gets no such warning.
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    let (stderr, _) = render_ok(&c);
    assert!(!stderr.contains("warning"), "{stderr}");
    #[cfg(not(feature = "bench"))]
    c.fails(&["bench-search"], &["bench-search", "--features bench"]);
    #[cfg(feature = "bench")]
    c.fails(
        &["bench-search", "--methods", "octree"],
        &["unknown method \"octree\" (there are: recursive, whole-pass, bfs-cpu, vulkan, grid, kdtree, brute-force)"],
    );
    #[cfg(feature = "bench")]
    c.fails(
        &["bench-search", "--rounds", "0"],
        &["--rounds must be at least 1"],
    );
}

/// A stand-in for tev: reads its protocol's packets until the renderer
/// closes the connection, and returns the packet types in order and the
/// image they leave (width, height, interleaved RGB).
fn fake_tev(listener: std::net::TcpListener) -> std::thread::JoinHandle<(Vec<u8>, u32, u32, Vec<f32>)> {
    use std::io::Read;
    std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().expect("accept");
        let (mut types, mut w, mut h, mut image) = (Vec::new(), 0u32, 0u32, Vec::new());
        loop {
            let mut len = [0u8; 4];
            if stream.read_exact(&mut len).is_err() {
                break;
            }
            let mut body = vec![0u8; u32::from_le_bytes(len) as usize - 4];
            stream.read_exact(&mut body).expect("a whole packet");
            let mut at = 1;
            let i32_at = |at: &mut usize| {
                let v = i32::from_le_bytes(body[*at..*at + 4].try_into().expect("4 bytes"));
                *at += 4;
                v
            };
            let str_at = |at: &mut usize| {
                let end = *at + body[*at..].iter().position(|&b| b == 0).expect("NUL");
                let s = String::from_utf8(body[*at..end].to_vec()).expect("UTF-8");
                *at = end + 1;
                s
            };
            types.push(body[0]);
            at += 1; // grab focus
            assert_eq!(str_at(&mut at), "out.exr");
            match body[0] {
                4 => {
                    w = i32_at(&mut at) as u32;
                    h = i32_at(&mut at) as u32;
                    image = vec![f32::NAN; 3 * (w * h) as usize];
                    assert_eq!(i32_at(&mut at), 3);
                    let names: Vec<String> = (0..3).map(|_| str_at(&mut at)).collect();
                    assert_eq!(names, ["R", "G", "B"]);
                }
                6 => {
                    assert_eq!(i32_at(&mut at), 3);
                    let names: Vec<String> = (0..3).map(|_| str_at(&mut at)).collect();
                    assert_eq!(names, ["R", "G", "B"]);
                    let [x, y, rw, rh] = [0; 4].map(|_| i32_at(&mut at) as usize);
                    let words: Vec<i64> = (0..6)
                        .map(|k| {
                            i64::from_le_bytes(body[at + 8 * k..at + 8 * k + 8].try_into().expect("8 bytes"))
                        })
                        .collect();
                    at += 48;
                    let data: Vec<f32> = body[at..]
                        .chunks_exact(4)
                        .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
                        .collect();
                    for py in 0..rh {
                        for px in 0..rw {
                            for c in 0..3 {
                                let v = data[(words[c] + (py * rw + px) as i64 * words[3 + c]) as usize];
                                image[3 * ((y + py) * w as usize + x + px) + c] = v;
                            }
                        }
                    }
                }
                t => panic!("unexpected packet type {t}"),
            }
        }
        (types, w, h, image)
    })
}

/// `--display-server` shows the render in tev (its protocol, checked by a
/// stand-in that rebuilds the image: the last one shown is the EXR written);
/// a tev that is not listening is a warning and the render goes on.
#[test]
fn display_server_shows_the_image_in_tev() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = listener.local_addr().expect("address").to_string();
    let tev = fake_tev(listener);
    let mut args = RENDER.to_vec();
    args.extend(["--display-server", &address, "--display-every", "1000"]);
    let out = simppm(&args, c.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let (types, w, h, shown) = tev.join().expect("fake tev");
    // Create, the first pass (unless the final image replaced it in the
    // one-frame queue before it was sent), the final image.
    assert!(
        types[0] == 4 && types[1..].iter().all(|&t| t == 6) && (2..=3).contains(&types.len()),
        "packets {types:?}"
    );
    let (ew, eh, written) = simppm::io::image::read_exr(&c.path().join("out.exr")).expect("out.exr");
    assert_eq!((w, h), (ew, eh));
    let written: Vec<f32> = written.into_iter().flatten().collect();
    assert!(
        shown
            .iter()
            .zip(&written)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "the image shown is not the image written"
    );

    // --display-every: an update after every pass when the interval is tiny.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = listener.local_addr().expect("address").to_string();
    let tev = fake_tev(listener);
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes",
            "3",
            "--out",
            "out.exr",
            "--display-server",
            &address,
            "--display-every",
            "1e-9",
        ],
        c.path(),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (types, ..) = tev.join().expect("fake tev");
    // Create, then up to three passes and the final image (a newer frame
    // replaces one not yet sent): at least the final one.
    assert!(
        types[0] == 4 && types[1..].iter().all(|&t| t == 6) && (2..=5).contains(&types.len()),
        "packets {types:?}"
    );
    for f in ["out.exr", "out.png"] {
        std::fs::remove_file(c.path().join(f)).expect("remove");
    }

    // Nobody listening: a warning, and the render goes on.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = closed.local_addr().expect("address").to_string();
    drop(closed);
    let mut args = RENDER.to_vec();
    args.extend(["--display-server", &address]);
    let out = simppm(&args, c.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let needle = format!("warning: display server {address}: cannot connect");
    assert!(
        stderr.contains(&needle) && stderr.contains("the render goes on"),
        "{stderr}"
    );
    assert_eq!(
        stderr.matches("warning: display server").count(),
        1,
        "warned more than once: {stderr}"
    );
    std::fs::remove_file(c.path().join("out.exr")).expect("remove");
    std::fs::remove_file(c.path().join("out.png")).expect("remove");
    c.fails(
        &[
            "render",
            "s.toml",
            "--display-server",
            "14158",
            "--out",
            "out.exr",
        ],
        &["--display-server", "HOST:PORT"],
    );
}

/// A scene lit only by a `[[light]]` renders; a bad light table names the
/// light and what is wrong.
#[test]
fn lights_of_the_scene_file() {
    let c = Case::new();
    let unlit = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.5 0.5 0.5\n";
    let point = "[[light]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = 2.0\n";
    c.scene(GOOD_OBJ, unlit, &format!("{CAMERA}{point}"));
    let (_, exr) = render_ok(&c);
    assert!(!exr.is_empty());
    for (light, needle) in [
        ("type = \"area\"\nintensity = 1.0", "light 1 (area): unknown light type \"area\" (there are: point, spot, directional)"),
        ("type = \"point\"\nintensity = 1.0", "light 1 (point): needs a position"),
        ("type = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = -1.0", "intensity must be a non-negative number"),
        ("type = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = 1.0\nouter_cone_deg = 30.0", "outer_cone_deg does not apply to a point light"),
        ("type = \"spot\"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\nintensity = 1.0\ninner_cone_deg = 40.0\nouter_cone_deg = 30.0", "0 ≤ inner_cone_deg < outer_cone_deg ≤ 90"),
        ("type = \"spot\"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nintensity = 1.0", "direction or look_at, not both"),
        ("type = \"directional\"\ndirection = [0.0, 0.0, 0.0]\nintensity = 1.0", "direction must be finite and non-zero"),
        ("type = \"directional\"\nintensity = 1e11\ndirection = [0.0, -1.0, 0.0]", "above 1e10"),
        ("type = \"point\"\nposition = [0.0, 1.0, 0.0]\npower = 1.0", "unknown field `power`"),
    ] {
        c.scene(GOOD_OBJ, unlit, &format!("{CAMERA}[[light]]\n{light}\n"));
        c.fails(&RENDER, &["s.toml", needle]);
    }
    // An environment alone lights the scene; bad ones name the problem.
    c.scene(
        GOOD_OBJ,
        unlit,
        &format!("{CAMERA}[environment]\ncolor = [0.5, 0.5, 0.5]\n"),
    );
    render_ok(&c);
    c.write("sky.png", "not an image");
    c.write("sky.exr", "not an image either");
    c.write("sky.hdr", "#?RADIANCE\nnot really\n");
    for (environment, needles) in [
        ("map = \"missing.exr\"", ["missing.exr", "No such file"]),
        ("map = \"sky.png\"", ["sky.png", ".exr or .hdr"]),
        ("map = \"sky.exr\"", ["sky.exr", "cannot read it as an EXR image"]),
        (
            "map = \"sky.hdr\"",
            ["sky.hdr", "cannot read it as a Radiance HDR image"],
        ),
        (
            "color = [1.0, 1.0, 1.0]\nmap = \"sky.exr\"",
            ["s.toml", "color or map, not both"],
        ),
        ("scale = 2.0", ["s.toml", "needs a color or a map"]),
        ("color = [1.0, -1.0, 1.0]", ["s.toml", "finite and non-negative"]),
    ] {
        c.scene(
            GOOD_OBJ,
            unlit,
            &format!("{CAMERA}[environment]\n{environment}\n"),
        );
        c.fails(&RENDER, &needles);
    }
    let camera = CAMERA.replace("resolution", "background = [1.0, 1.0, 1.0]\nresolution");
    c.scene(
        GOOD_OBJ,
        unlit,
        &format!("{camera}[environment]\ncolor = [0.5, 0.5, 0.5]\n"),
    );
    c.fails(&RENDER, &["s.toml", "camera.background and [environment]"]);
}

#[test]
fn bad_resolution() {
    let c = Case::new();
    for res in ["[0, 10]", "[10, 0]", "[100000, 100]"] {
        c.scene(GOOD_OBJ, GOOD_MTL, &CAMERA.replace("[16, 12]", res));
        c.fails(&RENDER, &["s.toml", "resolution"]);
    }
    c.scene(GOOD_OBJ, GOOD_MTL, &CAMERA.replace("[16, 12]", "[-4, 10]"));
    c.fails(&RENDER, &["s.toml", "resolution"]);
}

#[test]
fn bad_toml() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, "[camera\neye = 3");
    c.fails(&RENDER, &["s.toml"]);
    c.scene(GOOD_OBJ, GOOD_MTL, "[camera]\nfov = 30\n");
    c.fails(&RENDER, &["s.toml", "fov"]);
    c.write("s.toml", "obj = \"s.obj\"\ncamera = 1\n");
    c.fails(&RENDER, &["s.toml", "camera"]);
    c.write("s.toml", "[camera]\n");
    c.fails(&RENDER, &["s.toml", "missing field `obj`"]);
    c.scene(
        GOOD_OBJ,
        GOOD_MTL,
        &CAMERA.replace("resolution", "fov_y_deg = 0.0\nresolution"),
    );
    c.fails(&RENDER, &["s.toml", "fov_y_deg"]);
    c.scene(
        GOOD_OBJ,
        GOOD_MTL,
        "[camera]\neye = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\n",
    );
    c.fails(&RENDER, &["s.toml", "coincide"]);
}

#[test]
fn bad_mtl_values_and_settings() {
    let c = Case::new();
    c.scene(
        GOOD_OBJ,
        "newmtl white\nKd 0.7 -1 0.7\nnewmtl lamp\nKe 5 5 5\n",
        CAMERA,
    );
    c.fails(&RENDER, &["s.obj", "Kd", "white"]);
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    c.fails(
        &["render", "s.toml", "--alpha", "1.5", "--out", "out.exr"],
        &["alpha"],
    );
    c.fails(
        &["render", "s.toml", "--radius=-1", "--out", "out.exr"],
        &["radius"],
    );
    c.fails(
        &["render", "s.toml", "--photons", "0", "--out", "out.exr"],
        &["photons"],
    );
    c.fails(
        &["render", "s.toml", "--out", "missing-dir/out.exr"],
        &["missing-dir"],
    );
    c.fails(&["render", "s.toml", "--out", "out.png"], &["out.png", ".exr"]);
    c.fails(
        &["render", "s.toml", "--backend", "cuda", "--out", "out.exr"],
        &["--backend", "cuda", "vulkan"],
    );
    c.fails(
        &["render", "s.toml", "--gpu-memory", "lots", "--out", "out.exr"],
        &["--gpu-memory", "lots", "512M"],
    );
    c.fails(
        &["render", "s.toml", "--glossy-gather", "1.5", "--out", "out.exr"],
        &["--glossy-gather", "1.5", "roughness from 0 to 1", "off"],
    );
    c.fails(
        &["render", "s.toml", "--glossy-gather", "rough", "--out", "out.exr"],
        &["--glossy-gather", "rough", "not a number"],
    );
}

/// `--backend vulkan` renders the same image as `--backend cpu` and says so
/// at the start; `--gpu-memory` small enough to force batching changes
/// nothing.
#[test]
fn both_backends_render_the_same_image() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    let mut images = Vec::new();
    for extra in [
        &["--backend", "cpu"][..],
        &["--backend", "vulkan"],
        &["--backend", "vulkan", "--gpu-memory", "64K"],
    ] {
        let mut args = vec![
            "render",
            "s.toml",
            "--passes",
            "2",
            "--photons",
            "3000",
            "--out",
            "out.exr",
            "--stats",
        ];
        args.extend_from_slice(extra);
        let out = simppm(&args, c.path());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        let want = format!("search: {}", extra[1]);
        assert!(stderr.contains(&want), "{want:?} not in {stderr}");
        // Every pass ran on the search asked for (a fallback would compare
        // the CPU with itself).
        let ran = format!("({})", extra[1]);
        let passes = stderr
            .lines()
            .filter(|l| l.starts_with("pass ") && l.contains(" r="))
            .collect::<Vec<_>>();
        assert_eq!(passes.len(), 2, "{stderr}");
        assert!(passes.iter().all(|l| l.contains(&ran)), "{stderr}");
        images.push(
            simppm::io::image::read_exr(&c.path().join("out.exr"))
                .expect("read exr")
                .2,
        );
    }
    assert!(images[0] == images[1], "cpu and vulkan images differ");
    assert!(images[0] == images[2], "batching changed the image");
}

/// A Vulkan device that does not finish a submission in time
/// (`SIMPPM_VK_TIMEOUT_S`, here a nanosecond) ends in a typed error, not a
/// hang: the render goes on with the CPU search, says so, and reports at the
/// end how many passes each search ran; the image is the CPU's.
#[test]
fn a_hung_device_falls_back_to_the_cpu_and_says_so() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    let base = [
        "render",
        "s.toml",
        "--passes",
        "2",
        "--photons",
        "3000",
        "--stats",
    ];
    let cpu = simppm(
        &[&base[..], &["--out", "cpu.exr", "--backend", "cpu"]].concat(),
        c.path(),
    );
    assert!(cpu.status.success());
    let out = Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args([&base[..], &["--out", "gpu.exr", "--backend", "vulkan"]].concat())
        .env("SIMPPM_VK_TIMEOUT_S", "1e-9")
        .env_remove("SIMPPM_REQUIRE_VULKAN")
        .current_dir(c.path())
        .output()
        .expect("run simppm");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("did not finish"), "no hang reported: {stderr}");
    assert!(
        stderr.contains("warning: the Vulkan search failed mid-render: 0 passes ran on Vulkan, 2 on the CPU"),
        "{stderr}"
    );
    let read = |name: &str| {
        simppm::io::image::read_exr(&c.path().join(name))
            .expect("read exr")
            .2
    };
    assert!(
        read("cpu.exr") == read("gpu.exr"),
        "the fallback changed the image"
    );
    // Where Vulkan is required, the hang is an error naming it.
    let out = Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args([&base[..], &["--out", "req.exr", "--backend", "vulkan"]].concat())
        .env("SIMPPM_VK_TIMEOUT_S", "1e-9")
        .env("SIMPPM_REQUIRE_VULKAN", "1")
        .current_dir(c.path())
        .output()
        .expect("run simppm");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("did not finish") && stderr.contains("SIMPPM_REQUIRE_VULKAN"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn renders_writes_exr_and_png_and_dumps_a_pass() {
    let c = Case::new();
    c.scene(
        GOOD_OBJ,
        &format!("{GOOD_MTL}newmtl odd\nKd 1 1 1\nNs 50\nmap_Ks wood.png\n"),
        CAMERA,
    );
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes",
            "3",
            "--photons",
            "5000",
            "--out",
            "out.exr",
            "--stats",
        ],
        c.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("pairs tested"),
        "--stats prints the search counters: {stderr}"
    );
    let (w, h, px) = simppm::io::image::read_exr(&c.path().join("out.exr")).expect("read exr");
    assert_eq!((w, h), (16, 12));
    assert!(px.iter().all(|p| p.iter().all(|v| v.is_finite() && *v >= 0.0)));
    assert!(px.iter().any(|p| p[0] > 0.0), "the lit floor is not black");
    let png = std::fs::read(c.path().join("out.png")).expect("png preview");
    assert_eq!(&png[1..4], b"PNG");
    // No temporary files remain.
    let names: Vec<String> = std::fs::read_dir(c.path())
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");

    let out = simppm(
        &[
            "dump-pass",
            "s.toml",
            "--pass",
            "2",
            "--photons",
            "5000",
            "--out",
            "p.dump",
        ],
        c.path(),
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let dump = simppm_search::dump::PassDump::read(&c.path().join("p.dump")).expect("dump");
    assert_eq!(dump.pass, 2);
    assert!(!dump.queries.is_empty() && !dump.photons.is_empty());
    assert!(dump.radius > 0.0);
}

#[test]
fn bare_obj_gets_a_default_camera_and_time_budget_stops() {
    let c = Case::new();
    c.write("s.obj", &format!("mtllib s.mtl\n{GOOD_OBJ}"));
    c.write("s.mtl", GOOD_MTL);
    let out = simppm(
        &[
            "render",
            "s.obj",
            "--time",
            "1",
            "--photons",
            "2000",
            "--out",
            "out.exr",
        ],
        c.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let (w, h, _) = simppm::io::image::read_exr(&c.path().join("out.exr")).expect("read exr");
    assert_eq!((w, h), (512, 512));
}

#[test]
fn devices_lists_the_vulkan_devices() {
    let c = Case::new();
    let out = simppm(&["devices"], c.path());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "simppm devices failed (is a Vulkan driver installed?): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("subgroup size"), "{stdout}");
}

/// `bench-kernels --json` prints one object with every algorithm at every
/// size asked for, each with positive times and bandwidths; `--profile`
/// names the kernels that ran; a size past the limit is refused.
#[test]
fn bench_kernels_reports_every_algorithm() {
    let c = Case::new();
    let out = simppm(
        &[
            "bench-kernels",
            "--json",
            "--log2-sizes",
            "10,12",
            "--reps",
            "1",
            "--profile",
        ],
        c.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert!(v["device"].as_str().is_some_and(|d| !d.is_empty()), "{v}");
    let results = v["results"].as_array().expect("results");
    for kernel in ["scan", "segmented_scan", "segmented_boxes", "compaction"] {
        for elements in [1024u64, 4096] {
            let r = results
                .iter()
                .find(|r| r["kernel"] == kernel && r["elements"] == elements)
                .unwrap_or_else(|| panic!("{kernel} at {elements} missing: {v}"));
            for key in ["median_s", "gbps", "copy_gbps", "shader_copy_gbps"] {
                assert!(r[key].as_f64().is_some_and(|x| x > 0.0), "{kernel} {key}: {r}");
            }
        }
    }
    assert!(
        stderr.contains("segscan_local") && stderr.contains("compact_downsweep"),
        "{stderr}"
    );
    let out = simppm(&["bench-kernels", "--log2-sizes", "27"], c.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("at most 26"));
}

/// `compare`: identical images give zero error, an image against another
/// render gives the same numbers as text and JSON, an error map is written,
/// and bad input (a missing file, different sizes, a map over an input)
/// fails cleanly, naming the file.
#[test]
fn compare_reports_errors_and_refuses_bad_input() {
    let c = Case::new();
    c.scene(GOOD_OBJ, GOOD_MTL, CAMERA);
    for (out, seed) in [("a.exr", "1"), ("b.exr", "2")] {
        let r = simppm(
            &[
                "render",
                "s.toml",
                "--passes",
                "2",
                "--photons",
                "2000",
                "--seed",
                seed,
                "--out",
                out,
            ],
            c.path(),
        );
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let same = simppm(&["compare", "a.exr", "a.exr", "--json"], c.path());
    assert!(same.status.success());
    let v: serde_json::Value = serde_json::from_slice(&same.stdout).expect("json");
    assert_eq!(v["rel_mse"], 0.0);
    assert_eq!(v["luminance_ratio"], 1.0);
    let diff = simppm(
        &["compare", "a.exr", "b.exr", "--json", "--error-map", "e.png"],
        c.path(),
    );
    assert!(diff.status.success(), "{}", String::from_utf8_lossy(&diff.stderr));
    let v: serde_json::Value = serde_json::from_slice(&diff.stdout).expect("json");
    assert!(v["rel_mse"].as_f64().is_some_and(|x| x > 0.0), "{v}");
    assert!(c.path().join("e.png").exists());
    let text = simppm(&["compare", "a.exr", "b.exr"], c.path());
    assert!(String::from_utf8_lossy(&text.stdout).contains("rel MSE"));
    c.fails(&["compare", "a.exr", "missing.exr"], &["missing.exr"]);
    c.fails(
        &["compare", "a.exr", "b.exr", "--error-map", "a.exr"],
        &["a.exr", "overwrite"],
    );
    // A reference of another size.
    let mut small = String::from(CAMERA);
    small = small.replace("[16, 12]", "[8, 8]");
    c.write("t.toml", &format!("obj = \"s.obj\"\n{small}"));
    let r = simppm(
        &[
            "render",
            "t.toml",
            "--passes",
            "1",
            "--photons",
            "1000",
            "--out",
            "small.exr",
        ],
        c.path(),
    );
    assert!(r.status.success());
    c.fails(&["compare", "a.exr", "small.exr"], &["small.exr", "16x12", "8x8"]);
}

/// A reader that goes away (`simppm compare … | head`) ends the command
/// quietly: exit status 0, no panic, nothing on standard error.
#[test]
fn a_closed_standard_output_ends_quietly() {
    let c = Case::new();
    let (reader, writer) = std::io::pipe().expect("pipe");
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(["devices"])
        .current_dir(c.path())
        .stdout(writer)
        .output()
        .expect("run simppm");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
