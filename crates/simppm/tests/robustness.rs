//! What a user, a wrapper or a batch system hands the `simppm` binary never
//! stalls it or costs the render: repeated termination signals still write
//! the image and a resumable state, a stalled live viewer slows neither the
//! passes nor the end, and out-of-range options, corrupt states, images with
//! non-finite pixels and lights of zero power are refused with a clear
//! message naming the file.

use simppm::film::state::RenderState;
use simppm::film::Film;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKe 5 5 5\n";
const UNLIT_MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKd 0.5 0.5 0.5\n";
const OBJ: &str = "mtllib s.mtl\n\
v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl white\nf 1 2 3 4\n\
v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nv -0.2 1 0.2\nusemtl lamp\nf 5 6 7 8\n";

fn camera(w: u32, h: u32) -> String {
    format!("[camera]\neye = [0.0, 2.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [{w}, {h}]\n")
}

/// The test scene at `w`×`h`, with `extra` TOML (lights) and `mtl`.
fn scene(dir: &Path, w: u32, h: u32, mtl: &str, extra: &str) {
    std::fs::write(dir.join("s.obj"), OBJ).expect("obj");
    std::fs::write(dir.join("s.mtl"), mtl).expect("mtl");
    std::fs::write(
        dir.join("s.toml"),
        format!("obj = \"s.obj\"\n{}{extra}", camera(w, h)),
    )
    .expect("toml");
}

fn simppm(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run simppm")
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let out = simppm(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {err}");
    err
}

/// A clean refusal (exit 1, or clap's 2), no panic, a message holding every
/// needle.
fn fails(dir: &Path, args: &[&str], needles: &[&str]) {
    let out = simppm(dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        matches!(out.status.code(), Some(1 | 2)),
        "{args:?}: exit {:?}: {err}",
        out.status.code()
    );
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: message lacks '{n}': {err}");
    }
}

/// Spawns `program args` in `dir` with stderr read by a thread: returns the
/// child, a receiver of the banner line (`simppm: ...`, printed once the
/// render is about to start) and a receiver of all of stderr at the end.
fn spawn(dir: &Path, program: &str, args: &[&str]) -> (Child, mpsc::Receiver<()>, mpsc::Receiver<String>) {
    let mut child = Command::new(program)
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let stderr = child.stderr.take().expect("stderr");
    let (started, started_rx) = mpsc::channel();
    let (all, all_rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut text = String::new();
        for line in BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if line.starts_with("simppm: ") && line.contains("triangles") {
                let _ = started.send(());
            }
            text.push_str(&line);
            text.push('\n');
        }
        let _ = all.send(text);
    });
    (child, started_rx, all_rx)
}

/// Waits for `child` at most `limit`; kills it (and fails) past that.
fn wait_at_most(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn kill(signal: &str, pid: u32) {
    let status = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .expect("kill");
    assert!(status.success(), "kill {signal} {pid}");
}

/// A small pseudo-random generator (the seed is printed on failure).
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 33) % n
    }
}

fn seed() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64)
}

/// The state and image left in `dir` after a stopped render: both valid,
/// the state holding at least `min_passes`; returns its pass count.
fn check_left(dir: &Path, what: &str, min_passes: u32, size: (u32, u32)) -> u32 {
    let state = RenderState::read(&dir.join("t.state")).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        state.film.passes() >= min_passes,
        "{what}: {} passes",
        state.film.passes()
    );
    let (w, h, _) = simppm::io::image::read_exr(&dir.join("t.exr")).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!((w, h), size, "{what}");
    state.film.passes()
}

const LONG: [&str; 8] = [
    "render",
    "s.toml",
    "--photons",
    "2000",
    "--passes",
    "100000",
    "--out",
    "t.exr",
];

/// Several SIGTERMs, at random moments in the first 3 s of a render (a
/// wrapper and a batch system each forward theirs; `timeout` signals the
/// child and then its whole process group): the render stops once, writes
/// the image and the state (the default --write-every of 30 s wrote none
/// before), exits 130, and the state resumes.
#[test]
fn repeated_sigterm_never_discards_the_render() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d, 24, 16, MTL, "");
    let seed = seed();
    let mut rng = Lcg(seed);
    for round in 0..3 {
        let what = format!("round {round} (seed {seed})");
        let (mut child, started, stderr) = spawn(d, env!("CARGO_BIN_EXE_simppm"), &LONG);
        started
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| panic!("{what}: the render never started"));
        let mut moments: Vec<u64> = (0..2 + rng.below(3)).map(|_| rng.below(3000)).collect();
        moments.sort_unstable();
        let t0 = Instant::now();
        for &ms in &moments {
            let at = Duration::from_millis(ms);
            std::thread::sleep(at.saturating_sub(t0.elapsed()));
            if child.try_wait().expect("wait").is_some() {
                break;
            }
            kill("-TERM", child.id());
        }
        let status = wait_at_most(&mut child, Duration::from_secs(30), &what);
        let err = stderr.recv_timeout(Duration::from_secs(10)).unwrap_or_default();
        assert_eq!(
            status.code(),
            Some(130),
            "{what}, signals at {moments:?} ms: {err}"
        );
        assert!(
            err.contains("SIGTERM") && err.contains("--resume t.state"),
            "{what}: {err}"
        );
        let passes = check_left(d, &what, 0, (24, 16));
        // Resumable: two more passes continue from the passes written.
        let target = (passes + 2).to_string();
        let resumed = ok(
            d,
            &[
                "render",
                "s.toml",
                "--photons",
                "2000",
                "--passes",
                &target,
                "--out",
                "t.exr",
                "--resume",
                "t.state",
            ],
        );
        let state = RenderState::read(&d.join("t.state")).expect("resumed state");
        assert_eq!(state.film.passes(), passes + 2, "{what}: {resumed}");
        for f in ["t.exr", "t.png", "t.state"] {
            std::fs::remove_file(d.join(f)).expect("rm");
        }
    }
}

/// The report of issue 32: `timeout 60 simppm render ... &` and `kill -TERM`
/// of the `timeout`, which forwards it to simppm and to its process group
/// (simppm gets two): the image and state are always written.
#[test]
fn sigterm_through_timeout_keeps_the_render() {
    if Command::new("timeout").arg("--version").output().is_err() {
        eprintln!("no `timeout` here: skipped");
        return;
    }
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d, 24, 16, MTL, "");
    let mut args = vec!["60", env!("CARGO_BIN_EXE_simppm")];
    args.extend(LONG);
    let seed = seed();
    let mut rng = Lcg(seed);
    for round in 0..3 {
        let what = format!("round {round} (seed {seed})");
        let (mut child, started, stderr) = spawn(d, "timeout", &args);
        started
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| panic!("{what}: the render never started"));
        std::thread::sleep(Duration::from_millis(rng.below(1500)));
        kill("-TERM", child.id());
        let status = wait_at_most(&mut child, Duration::from_secs(30), &what);
        let err = stderr.recv_timeout(Duration::from_secs(10)).unwrap_or_default();
        assert_eq!(status.code(), Some(130), "{what}: {err}");
        assert!(err.contains("wrote t.exr"), "{what}: {err}");
        check_left(d, &what, 0, (24, 16));
        std::fs::remove_file(d.join("t.state")).expect("rm");
    }
}

/// A stand-in for a stalled tev: accepts every connection and never reads.
fn stalled_viewer() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = listener.local_addr().expect("address").to_string();
    std::thread::spawn(move || {
        let mut held = Vec::new();
        while let Ok((s, _)) = listener.accept() {
            held.push(s);
        }
    });
    address
}

/// A live viewer that accepts and never reads: the passes run as fast as
/// without it (each blocked write used to hold a pass up to 10 s), the end
/// waits for it a bounded time, and a SIGTERM still writes the image
/// promptly.
#[test]
fn a_stalled_viewer_never_stalls_the_render() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    // 3.7 MB a frame: a few fill the sockets' buffers.
    scene(d, 640, 480, MTL, "");
    let base = [
        "render",
        "s.toml",
        "--photons",
        "1000",
        "--passes",
        "20",
        "--out",
        "t.exr",
    ];
    let start = Instant::now();
    ok(d, &base);
    let alone = start.elapsed();
    let address = stalled_viewer();
    let mut args = base.to_vec();
    args.extend(["--display-server", &address, "--display-every", "0.001"]);
    let start = Instant::now();
    let err = ok(d, &args);
    let viewed = start.elapsed();
    // Generous (a noisy machine): the old client took 10 s a blocked write.
    assert!(
        viewed < 2 * alone + Duration::from_secs(8),
        "with a stalled viewer {viewed:?}, without {alone:?}: {err}"
    );
    assert!(err.contains("did not take the final image"), "{err}");
    check_left(d, "stalled viewer", 20, (640, 480));

    // SIGTERM with the stalled viewer: the image and state, at once.
    for f in ["t.exr", "t.png", "t.state"] {
        std::fs::remove_file(d.join(f)).expect("rm");
    }
    let mut args = LONG.to_vec();
    args.extend(["--display-server", &address, "--display-every", "0.05"]);
    let (mut child, started, stderr) = spawn(d, env!("CARGO_BIN_EXE_simppm"), &args);
    started
        .recv_timeout(Duration::from_secs(60))
        .expect("the render never started");
    std::thread::sleep(Duration::from_millis(1500));
    kill("-TERM", child.id());
    let status = wait_at_most(
        &mut child,
        Duration::from_secs(8),
        "SIGTERM with a stalled viewer",
    );
    let err = stderr.recv_timeout(Duration::from_secs(10)).unwrap_or_default();
    assert_eq!(status.code(), Some(130), "{err}");
    check_left(d, "SIGTERM with a stalled viewer", 1, (640, 480));
}

/// A scene whose every light has zero power renders black: refused as a
/// scene without light is.
#[test]
fn lights_of_zero_power_are_refused_like_none() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    let render = [
        "render",
        "s.toml",
        "--passes",
        "1",
        "--photons",
        "1000",
        "--out",
        "t.exr",
    ];
    simppm::io::image::write_exr(&d.join("black.exr"), 4, 2, &[[0.0; 3]; 8]).expect("black map");
    for extra in [
        "[environment]\ncolor = [0.5, 0.5, 0.5]\nscale = 0.0\n",
        "[environment]\nmap = \"black.exr\"\n",
        "[[light]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = 0.0\n",
        "[[light]]\ntype = \"spot\"\nposition = [0.0, 1.0, 0.0]\ndirection = [0.0, -1.0, 0.0]\nintensity = 0.0\n",
    ] {
        scene(d, 16, 12, UNLIT_MTL, extra);
        fails(d, &render, &["s.toml", "no light", "zero power"]);
        assert!(!d.join("t.exr").exists(), "{extra}: an image was written");
    }
    // A light of some power renders.
    scene(
        d,
        16,
        12,
        UNLIT_MTL,
        "[[light]]\ntype = \"point\"\nposition = [0.0, 1.0, 0.0]\nintensity = 1.0\n",
    );
    ok(d, &render);
}

/// Out-of-range options are refused, each naming its limit.
#[test]
fn options_beyond_their_range_are_refused() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d, 16, 12, MTL, "");
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        let mut a = vec!["render", "s.toml", "--photons", "1000", "--out", "t.exr"];
        a.extend(extra);
        a
    };
    fails(
        d,
        &with(&["--time", "1e13"]),
        &["--time 1e13 is too long", "at most 1e12 seconds"],
    );
    let out = simppm(d, &with(&["--time", "1e300"]));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--time 1e300 is too long") && !err.contains("0000000000"),
        "{err}"
    );
    fails(
        d,
        &with(&["--max-depth", "5000"]),
        &["--max-depth", "5000", "0..=1024"],
    );
    fails(
        d,
        &with(&["--radius", "3e38"]),
        &["--radius 3e38", "at most 1e15"],
    );
    // The scene spans a diagonal of about 2.9 units.
    fails(
        d,
        &with(&["--radius", "50"]),
        &["--radius 50", "larger than the scene", "s.toml"],
    );
    fails(
        d,
        &["dump-pass", "s.toml", "--pass", "4294967295", "--out", "d.bin"],
        &["--pass 4294967295", "4294967294"],
    );
    assert!(!d.join("d.bin").exists() && !d.join("t.exr").exists());
    // Within range, they render.
    ok(
        d,
        &with(&[
            "--time",
            "1e12",
            "--passes",
            "1",
            "--max-depth",
            "1024",
            "--radius",
            "0.5",
        ]),
    );
}

/// A state whose sums do not fit its pass count (a crafted state of no
/// passes holding one pass's light would double the resumed image) is
/// refused, naming the file.
#[test]
fn a_state_whose_sums_do_not_fit_its_passes_is_refused() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d, 16, 12, MTL, "");
    let render = ["render", "s.toml", "--photons", "1000", "--out", "t.exr"];
    let mut args = render.to_vec();
    args.extend(["--passes", "1"]);
    ok(d, &args);
    let good = RenderState::read(&d.join("t.state")).expect("state");
    let crafted = RenderState {
        film: Film::from_parts(16, 12, 1, 0, good.film.sums().to_vec()).expect("film"),
        ..good
    };
    crafted.write(&d.join("crafted.state")).expect("write");
    let args = [
        "render",
        "s.toml",
        "--photons",
        "1000",
        "--passes",
        "2",
        "--resume",
        "crafted.state",
        "--out",
        "u.exr",
    ];
    fails(d, &args, &["crafted.state", "no passes", "corrupt"]);
    assert!(!d.join("u.exr").exists());
}

/// `compare` refuses images with NaN, infinite or negative pixels (every
/// measure would be NaN) naming the file and the count, and writes the
/// error map in the format its extension names.
#[test]
fn compare_refuses_non_finite_pixels_and_writes_the_error_map_it_is_asked_for() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    let write =
        |name: &str, px: &[[f32; 3]]| simppm::io::image::write_exr(&d.join(name), 2, 2, px).expect(name);
    write("r.exr", &[[0.5; 3]; 4]);
    write("a.exr", &[[0.6; 3]; 4]);
    write("nan.exr", &[[0.5; 3], [f32::NAN, 0.5, 0.5], [0.5; 3], [0.5; 3]]);
    write(
        "inf.exr",
        &[[0.5; 3], [0.5; 3], [0.5, f32::INFINITY, 0.5], [0.5; 3]],
    );
    write("neg.exr", &[[0.5; 3], [0.5; 3], [0.5; 3], [0.5, 0.5, -0.1]]);
    for (image, reference, needles) in [
        (
            "nan.exr",
            "r.exr",
            ["nan.exr", "1 pixel(s) not finite", "x 1 y 0"],
        ),
        (
            "a.exr",
            "inf.exr",
            ["inf.exr", "1 pixel(s) not finite", "x 0 y 1"],
        ),
        ("neg.exr", "r.exr", ["neg.exr", "1 negative", "x 1 y 1"]),
    ] {
        fails(d, &["compare", image, reference], &needles);
        fails(d, &["compare", image, reference, "--json"], &needles);
    }
    ok(d, &["compare", "a.exr", "r.exr", "--error-map", "m.exr"]);
    let (w, h, map) = simppm::io::image::read_exr(&d.join("m.exr")).expect("the map is an EXR");
    assert_eq!((w, h), (2, 2));
    // (0.6 - 0.5)^2 / (0.25 + 0.01) in every pixel.
    assert!(
        map.iter().flatten().all(|&v| (v - 0.01 / 0.26).abs() < 1e-5),
        "{map:?}"
    );
    ok(d, &["compare", "a.exr", "r.exr", "--error-map", "m.png"]);
    assert_eq!(&std::fs::read(d.join("m.png")).expect("png")[1..4], b"PNG");
    fails(
        d,
        &["compare", "a.exr", "r.exr", "--error-map", "m.jpg"],
        &["m.jpg", ".png", ".exr"],
    );
    assert!(!d.join("m.jpg").exists());
}
