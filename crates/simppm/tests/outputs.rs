//! What a careless command line or a signal must not cost: no output may
//! overwrite an input or another output (refused before any work, the
//! input's bytes unchanged), every output is checked before the first pass,
//! SIGTERM and SIGHUP end a render as Ctrl-C does (final image and a state
//! that resumes), two renders never write one output, and pass numbers and
//! time budgets cannot wrap or panic.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const MTL: &str = "newmtl white\nKd 0.7 0.7 0.7\nnewmtl lamp\nKe 5 5 5\n";
const OBJ: &str = "mtllib s.mtl\n\
v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nusemtl white\nf 1 2 3 4\n\
v -0.2 1 -0.2\nv 0.2 1 -0.2\nv 0.2 1 0.2\nv -0.2 1 0.2\nusemtl lamp\nf 5 6 7 8\n";
const TOML: &str =
    "obj = \"s.obj\"\n[camera]\neye = [0.0, 2.0, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nresolution = [16, 12]\n";

fn scene() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, text) in [("s.obj", OBJ), ("s.mtl", MTL), ("s.toml", TOML)] {
        std::fs::write(dir.path().join(name), text).expect("write");
    }
    dir
}

fn simppm(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run simppm")
}

fn spawn(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_simppm"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn simppm")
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

fn bytes(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_default()
}

const BASE: [&str; 6] = ["render", "s.toml", "--photons", "2000", "--passes", "2"];

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_before_any_work() {
    let d = scene();
    let p = d.path();
    let before: Vec<Vec<u8>> = ["s.toml", "s.obj", "s.mtl"].iter().map(|n| bytes(p, n)).collect();
    for (state, needle) in [
        ("s.toml", "would overwrite the scene file"),
        ("s.obj", "would overwrite the scene file"),
        ("s.mtl", "would overwrite the scene file"),
        ("./o.exr", "the state and the image would be the same file"),
        ("o.png", "the state and the preview would be the same file"),
    ] {
        let out = simppm(&[&BASE[..], &["--out", "o.exr", "--state", state]].concat(), p);
        refused(&out, &[needle, state.trim_start_matches("./")]);
        assert!(!p.join("o.exr").exists(), "--state {state}: the render ran");
    }
    for out_name in ["s.toml", "s.obj"] {
        let out = simppm(&["dump-pass", "s.toml", "--out", out_name], p);
        refused(&out, &["the dump would overwrite the scene file"]);
    }
    let after: Vec<Vec<u8>> = ["s.toml", "s.obj", "s.mtl"].iter().map(|n| bytes(p, n)).collect();
    assert!(before == after, "an input changed");
    // Merging into one of the merged states.
    for (from, to, name) in [("1", "1", "p1.exr"), ("2", "2", "p2.exr")] {
        let out = simppm(
            &[
                "render",
                "s.toml",
                "--photons",
                "2000",
                "--passes-from",
                from,
                "--passes-to",
                to,
                "--out",
                name,
            ],
            p,
        );
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let state = bytes(p, "p1.state");
    let out = simppm(&["merge", "--out", "p1.exr", "p1.state", "p2.state"], p);
    refused(&out, &["would overwrite the merged state", "p1.state"]);
    assert!(bytes(p, "p1.state") == state, "the merged state was replaced");
}

#[test]
fn outputs_that_cannot_be_written_are_found_before_the_first_pass() {
    let d = scene();
    let p = d.path();
    std::fs::create_dir(p.join("dir.state")).expect("mkdir");
    let out = simppm(
        &[&BASE[..], &["--out", "o.exr", "--state", "dir.state"]].concat(),
        p,
    );
    refused(&out, &["the state names a directory"]);
    std::fs::create_dir(p.join("o.png")).expect("mkdir");
    let out = simppm(&[&BASE[..], &["--out", "o.exr"]].concat(), p);
    refused(&out, &["o.png", "the preview names a directory"]);
    let out = simppm(&[&BASE[..], &["--out", "no/such/o.exr"]].concat(), p);
    assert!(!out.status.success());
    assert!(!p.join("o.exr").exists());
    // Nothing half-written or temporary left behind.
    let names: Vec<String> = std::fs::read_dir(p)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| !n.ends_with(".tmp") && !n.ends_with(".lock")),
        "{names:?}"
    );
}

/// Waits until the render has written its first periodic state.
fn wait_for(path: &Path, child: &mut Child) {
    let t = Instant::now();
    while !path.exists() {
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the render ended early"
        );
        assert!(t.elapsed() < Duration::from_secs(60), "no state after a minute");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn sigterm_and_sighup_end_a_render_with_a_final_write_that_resumes() {
    for signal in ["-TERM", "-HUP"] {
        let d = scene();
        let p = d.path();
        let mut child = spawn(
            &[
                "render",
                "s.toml",
                "--photons",
                "2000",
                "--passes",
                "1000000",
                "--out",
                "t.exr",
                "--write-every",
                "0.2",
            ],
            p,
        );
        wait_for(&p.join("t.state"), &mut child);
        let kill = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .expect("kill");
        assert!(kill.success());
        let out = child.wait_with_output().expect("wait");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {stderr}");
        assert!(
            stderr.contains("interrupted: continue with"),
            "{signal}: {stderr}"
        );
        let state = simppm::film::state::RenderState::read(&p.join("t.state")).expect("a valid state");
        let done = state.film.next_pass() - 1;
        assert!(done >= 1, "{signal}: no pass in the state");
        assert!(!p.join(".t.exr.lock").exists(), "{signal}: lock left behind");
        // It resumes to a fixed end.
        let to = (done + 1).to_string();
        let out = simppm(
            &[
                "render",
                "s.toml",
                "--photons",
                "2000",
                "--out",
                "t.exr",
                "--resume",
                "t.state",
                "--passes-to",
                &to,
            ],
            p,
        );
        assert!(
            out.status.success(),
            "{signal}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn a_second_render_of_the_same_output_is_refused_while_the_first_runs() {
    let d = scene();
    let p = d.path();
    let mut first = spawn(
        &[
            "render",
            "s.toml",
            "--photons",
            "2000",
            "--passes",
            "1000000",
            "--out",
            "c.exr",
            "--write-every",
            "0.2",
        ],
        p,
    );
    wait_for(&p.join("c.state"), &mut first);
    let out = simppm(&[&BASE[..], &["--out", "c.exr"]].concat(), p);
    refused(&out, &["another simppm (pid", "c.exr"]);
    // The same state through another image name.
    let out = simppm(
        &[&BASE[..], &["--out", "d.exr", "--state", "c.state"]].concat(),
        p,
    );
    refused(&out, &["another simppm (pid"]);
    Command::new("kill")
        .args(["-INT", &first.id().to_string()])
        .status()
        .expect("kill");
    let out = first.wait_with_output().expect("wait");
    assert_eq!(out.status.code(), Some(130));
    simppm::film::state::RenderState::read(&p.join("c.state")).expect("the first render's state");
    // Its locks are gone: the output is free again.
    let out = simppm(&[&BASE[..], &["--out", "c.exr"]].concat(), p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn pass_numbers_and_time_budgets_cannot_wrap_or_panic() {
    let d = scene();
    let p = d.path();
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes-from",
            "4294967295",
            "--passes-to",
            "4294967295",
            "--out",
            "o.exr",
        ],
        p,
    );
    refused(&out, &["--passes-from must be at most 4294967294"]);
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes-from",
            "4294967294",
            "--passes",
            "4",
            "--out",
            "o.exr",
        ],
        p,
    );
    refused(&out, &["would go past the last pass number 4294967294"]);
    for t in ["1e300", "1e20"] {
        let out = simppm(&["render", "s.toml", "--time", t, "--out", "o.exr"], p);
        refused(&out, &["--time", "too long"]);
    }
    // Pass options that disagree are an error naming both.
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes-to",
            "4",
            "--passes",
            "2",
            "--out",
            "o.exr",
        ],
        p,
    );
    refused(&out, &["--passes 2 and --passes-to 4 disagree"]);
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--passes-from",
            "3",
            "--passes-to",
            "4",
            "--passes",
            "10",
            "--out",
            "o.exr",
        ],
        p,
    );
    refused(
        &out,
        &["--passes 10 and --passes-to 4 disagree", "end at pass 12"],
    );
    assert!(!p.join("o.exr").exists());
    // The very last pass renders and ends.
    let out = simppm(
        &[
            "render",
            "s.toml",
            "--photons",
            "500",
            "--passes-from",
            "4294967294",
            "--passes-to",
            "4294967294",
            "--out",
            "l.exr",
        ],
        p,
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A hand-edited or corrupted state whose pass range would wrap, or whose
/// target lies before the passes it holds, is refused on load by resume and
/// merge alike, naming the file.
#[test]
fn states_with_impossible_pass_ranges_are_refused_on_load() {
    use simppm::film::state::RenderState;
    use simppm::film::Film;
    let d = scene();
    let p = d.path();
    let out = simppm(&[&BASE[..], &["--out", "o.exr"]].concat(), p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let good = RenderState::read(&p.join("o.state")).expect("state");
    let f = &good.film;
    let film = |first: u32, passes: u32| {
        Film::from_parts(f.width, f.height, first, passes, f.sums().to_vec()).expect("film")
    };
    for (name, first, passes, target, needle) in [
        (
            "wrap.state",
            5,
            u32::MAX - 2,
            None,
            "is not within passes 1..4294967294",
        ),
        ("last.state", u32::MAX, 1, None, "is not within passes"),
        (
            "target.state",
            1,
            3,
            Some(2),
            "target pass 2 does not fit its passes 1..3",
        ),
        ("beyond.state", 1, 2, Some(u32::MAX), "target pass 4294967295"),
    ] {
        RenderState {
            fingerprint: good.fingerprint.clone(),
            film: film(first, passes),
            target_last_pass: target,
        }
        .write(&p.join(name))
        .expect("write");
        let out = simppm(&["merge", "--out", "m.exr", name], p);
        refused(&out, &[name, needle]);
        let out = simppm(&[&BASE[..], &["--out", "r.exr", "--resume", name]].concat(), p);
        refused(&out, &[name, needle]);
    }
    assert!(!p.join("m.exr").exists() && !p.join("r.exr").exists());
}

/// Messages say each thing once and name the real problem: an I/O error
/// gives the OS's words once, a radius beyond f32 says so, `--gpu-memory`
/// too large or too small says which, `--out .exr` asks for a name.
#[test]
fn messages_name_the_problem_once() {
    let d = scene();
    let p = d.path();
    let out = simppm(&["render", "missing.toml", "--out", "o.exr"], p);
    refused(&out, &["missing.toml: No such file or directory"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("No such file or directory").count(), 1, "{stderr}");
    let usage = |args: &[&str], needle: &str| {
        let out = simppm(args, p);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    };
    usage(
        &["render", "s.toml", "--radius", "1e39", "--out", "o.exr"],
        "beyond a 32-bit float's range",
    );
    usage(
        &["render", "s.toml", "--gpu-memory", "99999999T", "--out", "o.exr"],
        "too large",
    );
    usage(
        &["render", "s.toml", "--gpu-memory", "1", "--out", "o.exr"],
        "too small",
    );
    let out = simppm(&["render", "s.toml", "--out", ".exr"], p);
    refused(&out, &["the name is only an extension"]);
    assert!(!p.join("o.exr").exists() && !p.join(".exr").exists());
}

/// An output path that holds a FIFO is refused before the render, by
/// `--out`, `--state`, `--error-map` and `dump-pass --out` alike, and the
/// FIFO stays a FIFO; a symbolic link to a regular file is written through
/// (the link stays a link); a dangling one is refused. (`/dev/null` is
/// checked in `io::output`'s unit tests, which never write to it.)
#[cfg(unix)]
#[test]
fn outputs_replace_only_regular_files_and_write_through_links_to_them() {
    use std::os::unix::fs::FileTypeExt;
    let d = scene();
    let p = d.path();
    let mkfifo = |name: &str| {
        let made = Command::new("mkfifo").arg(p.join(name)).status().expect("mkfifo");
        assert!(made.success());
    };
    mkfifo("f.state");
    mkfifo("f.exr");
    let out = simppm(
        &[&BASE[..], &["--out", "o.exr", "--state", "f.state"]].concat(),
        p,
    );
    refused(
        &out,
        &["f.state: the state is a FIFO (named pipe), not a regular file"],
    );
    let out = simppm(&[&BASE[..], &["--out", "f.exr"]].concat(), p);
    refused(&out, &["f.exr", "is a FIFO"]);
    let out = simppm(&["dump-pass", "s.toml", "--out", "f.state"], p);
    refused(&out, &["f.state", "is a FIFO"]);
    assert!(!p.join("o.exr").exists(), "the render ran");
    // A real render through links: the image and its state.
    std::fs::create_dir(p.join("real")).expect("mkdir");
    for name in ["r.exr", "r.png", "r.state"] {
        std::fs::write(p.join("real").join(name), b"old").expect("write");
        std::os::unix::fs::symlink(Path::new("real").join(name), p.join(name)).expect("symlink");
    }
    let out = simppm(&[&BASE[..], &["--out", "r.exr"]].concat(), p);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for name in ["r.exr", "r.png", "r.state"] {
        let link = std::fs::symlink_metadata(p.join(name)).expect("link");
        assert!(link.file_type().is_symlink(), "{name} is no longer a link");
        assert_ne!(bytes(&p.join("real"), name), b"old", "{name} not written through");
    }
    simppm::film::state::RenderState::read(&p.join("r.state")).expect("a state through the link");
    // compare --error-map into a FIFO and through a dangling link.
    let out = simppm(&["compare", "r.exr", "r.exr", "--error-map", "f.exr"], p);
    refused(&out, &["f.exr", "is a FIFO"]);
    std::os::unix::fs::symlink("nowhere.png", p.join("e.png")).expect("symlink");
    let out = simppm(&["compare", "r.exr", "r.exr", "--error-map", "e.png"], p);
    refused(&out, &["e.png", "dangling symbolic link"]);
    assert!(!p.join("nowhere.png").exists());
    for name in ["f.state", "f.exr"] {
        let meta = std::fs::symlink_metadata(p.join(name)).expect("still there");
        assert!(meta.file_type().is_fifo(), "{name} was replaced");
    }
}
