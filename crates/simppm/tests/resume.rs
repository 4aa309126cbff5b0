//! Long renders that survive: resume, sharding and merge give the image of an
//! uninterrupted render bit for bit; states from other settings or scenes,
//! and overlapping or missing pass ranges, are refused with a message naming
//! what differs; SIGINT stops cleanly and SIGKILL at any moment leaves a
//! valid image and state.

use simppm::film::state::RenderState;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKe 5 5 5\n";
const OBJ: &str = "mtllib s.mtl\n\
v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl white\nf 1 2 3 4\n\
v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nv -0.2 1 0.2\nusemtl lamp\nf 5 6 7 8\n";
const TOML: &str =
    "obj = \"s.obj\"\n[camera]\neye = [0.0, 2.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [24, 16]\n";

fn scene(dir: &Path) {
    std::fs::write(dir.join("s.obj"), OBJ).expect("obj");
    std::fs::write(dir.join("s.mtl"), MTL).expect("mtl");
    std::fs::write(dir.join("s.toml"), TOML).expect("toml");
}

fn simppm(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run simppm")
}

fn ok(dir: &Path, args: &[&str]) {
    let out = simppm(dir, args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn fails(dir: &Path, args: &[&str], needles: &[&str]) {
    let out = simppm(dir, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: message lacks '{n}': {err}");
    }
}

fn bytes(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

const BASE: [&str; 4] = ["render", "s.toml", "--photons", "3000"];

fn args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    BASE.iter().copied().chain(extra.iter().copied()).collect()
}

#[test]
fn resumed_render_equals_the_uninterrupted_one() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d);
    ok(d, &args(&["--passes", "7", "--out", "full.exr"]));
    // An "interrupted" render: one that stopped after pass 3.
    ok(d, &args(&["--passes-to", "3", "--out", "part.exr"]));
    let part = RenderState::read(&d.join("part.state")).expect("state");
    assert_eq!((part.film.first_pass(), part.film.passes()), (1, 3));
    ok(
        d,
        &args(&["--passes", "7", "--out", "part.exr", "--resume", "part.state"]),
    );
    assert_eq!(bytes(d, "full.exr"), bytes(d, "part.exr"), "resumed EXR differs");
    let (a, b) = (
        RenderState::read(&d.join("full.state")).expect("state"),
        RenderState::read(&d.join("part.state")).expect("state"),
    );
    assert_eq!(a.film, b.film);
    // The path tracer too.
    ok(
        d,
        &args(&["--integrator", "path", "--passes", "5", "--out", "pt.exr"]),
    );
    ok(
        d,
        &args(&["--integrator", "path", "--passes-to", "2", "--out", "pt2.exr"]),
    );
    ok(
        d,
        &args(&[
            "--integrator",
            "path",
            "--passes",
            "5",
            "--out",
            "pt2.exr",
            "--resume",
            "pt2.state",
        ]),
    );
    assert_eq!(bytes(d, "pt.exr"), bytes(d, "pt2.exr"));
}

#[test]
fn a_state_from_other_settings_or_another_scene_is_refused() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d);
    ok(d, &args(&["--passes", "2", "--out", "a.exr"]));
    fails(
        d,
        &[
            "render",
            "s.toml",
            "--photons",
            "4000",
            "--resume",
            "a.state",
            "--out",
            "b.exr",
        ],
        &["a.state", "photons: state has 3000, this render 4000"],
    );
    fails(
        d,
        &args(&["--seed", "9", "--resume", "a.state", "--out", "b.exr"]),
        &["seed: state has 0, this render 9"],
    );
    fails(
        d,
        &args(&["--integrator", "path", "--resume", "a.state", "--out", "b.exr"]),
        &["integrator"],
    );
    std::fs::write(d.join("s.mtl"), MTL.replace("Ke 5 5 5", "Ke 6 5 5")).expect("mtl");
    fails(
        d,
        &args(&["--resume", "a.state", "--out", "b.exr"]),
        &["scene: the scene files differ"],
    );
    std::fs::write(d.join("junk.state"), b"SPPMSTAT garbage").expect("junk");
    fails(
        d,
        &args(&["--resume", "junk.state", "--out", "b.exr"]),
        &["junk.state"],
    );
    let mut state = bytes(d, "a.state");
    let mid = state.len() / 2;
    state[mid] ^= 1;
    std::fs::write(d.join("flipped.state"), state).expect("flipped");
    fails(
        d,
        &args(&["--resume", "flipped.state", "--out", "b.exr"]),
        &["flipped.state", "checksum"],
    );
}

#[test]
fn merged_shards_equal_the_single_machine_render() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d);
    ok(d, &args(&["--passes", "6", "--out", "one.exr"]));
    for splits in [
        vec![(1, 2), (3, 5), (6, 6)],
        vec![(1, 1), (2, 6)],
        vec![(1, 3), (4, 4), (5, 5), (6, 6)],
    ] {
        let mut states = Vec::new();
        for (a, b) in &splits {
            let out = format!("shard{a}-{b}.exr");
            ok(
                d,
                &args(&[
                    "--passes-from",
                    &a.to_string(),
                    "--passes-to",
                    &b.to_string(),
                    "--out",
                    &out,
                ]),
            );
            states.push(format!("shard{a}-{b}.state"));
        }
        // Merge in scrambled order: the ranges, not the argument order, decide.
        states.reverse();
        let mut merge: Vec<&str> = vec!["merge"];
        merge.extend(states.iter().map(String::as_str));
        merge.extend(["--out", "merged.exr"]);
        ok(d, &merge);
        assert_eq!(
            bytes(d, "one.exr"),
            bytes(d, "merged.exr"),
            "merge of {splits:?} differs"
        );
    }
    // Overlaps, gaps and mismatched settings are errors naming the parts.
    ok(
        d,
        &args(&["--passes-from", "2", "--passes-to", "4", "--out", "over.exr"]),
    );
    fails(
        d,
        &["merge", "shard1-3.state", "over.state", "--out", "m.exr"],
        &["over.state", "overlaps", "shard1-3.state"],
    );
    fails(
        d,
        &["merge", "shard1-1.state", "shard6-6.state", "--out", "m.exr"],
        &["passes 2..5 are missing"],
    );
    fails(
        d,
        &["merge", "shard2-6.state", "--out", "m.exr"],
        &["passes 1..1 are missing"],
    );
    ok(
        d,
        &args(&[
            "--seed",
            "3",
            "--passes-from",
            "4",
            "--passes-to",
            "6",
            "--out",
            "seed3.exr",
        ]),
    );
    fails(
        d,
        &["merge", "shard1-3.state", "seed3.state", "--out", "m.exr"],
        &["seed3.state", "seed"],
    );
    assert!(!d.join("m.exr").exists());
}

fn wait_for(path: &Path) {
    for _ in 0..400 {
        if path.exists() {
            return;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    panic!("{} never appeared", path.display());
}

#[test]
fn sigkill_at_any_moment_leaves_a_valid_image_and_state() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d);
    let mut seed = 12345u32;
    for round in 0..4 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_simppm"))
            .args(args(&[
                "--passes",
                "100000",
                "--write-every",
                "0.01",
                "--out",
                "k.exr",
            ]))
            .current_dir(d)
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        wait_for(&d.join("k.state"));
        seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
        std::thread::sleep(Duration::from_millis(u64::from(seed >> 16) % 300));
        child.kill().expect("SIGKILL");
        let _ = child.wait();
        let state = RenderState::read(&d.join("k.state")).unwrap_or_else(|e| panic!("round {round}: {e}"));
        assert!(state.film.passes() >= 1);
        let (w, h, _) =
            simppm::io::image::read_exr(&d.join("k.exr")).unwrap_or_else(|e| panic!("round {round}: {e}"));
        assert_eq!((w, h), (24, 16));
        std::fs::remove_file(d.join("k.state")).expect("rm");
    }
}

#[test]
fn sigint_stops_cleanly_and_the_render_resumes_to_the_same_image() {
    let d = tempfile::tempdir().expect("tempdir");
    let d = d.path();
    scene(d);
    let target = "400";
    let child = Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args(&[
            "--passes",
            target,
            "--write-every",
            "0.01",
            "--out",
            "i.exr",
        ]))
        .current_dir(d)
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for(&d.join("i.state"));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(status.success());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    let state = RenderState::read(&d.join("i.state")).expect("state after SIGINT");
    assert!(state.film.passes() < 400, "the render was not interrupted");
    ok(
        d,
        &args(&["--passes", target, "--out", "i.exr", "--resume", "i.state"]),
    );
    ok(d, &args(&["--passes", target, "--out", "ref.exr"]));
    assert_eq!(bytes(d, "i.exr"), bytes(d, "ref.exr"));
}
