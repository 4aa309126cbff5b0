"""Tests of the Python module simppm (run by scripts/python-test.sh in CI).

The determinism and error-message tests run the command-line renderer too:
$SIMPPM_BIN, else target/release/simppm of this repository (without either,
those tests are skipped; with SIMPPM_BIN set to a missing file they fail).
"""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import simppm

REPO = Path(__file__).resolve().parents[3]
SCENES = REPO / "scenes"

# Small, fast settings every test starts from (the built-in Cornell box is 256x256).
FAST = dict(photons=20_000, seed=1, threads=2, backend="cpu")


@pytest.fixture(scope="session")
def cli():
    """The simppm binary."""
    given = os.environ.get("SIMPPM_BIN")
    path = Path(given) if given else REPO / "target" / "release" / "simppm"
    if not path.is_file():
        if given:
            pytest.fail(f"SIMPPM_BIN={given} does not exist")
        pytest.skip(f"no simppm binary at {path} (cargo build --release -p simppm)")
    return path


def run_cli(cli, *args, cwd, ok=True):
    """Runs `simppm ARGS` in `cwd` on the CPU; returns the completed process."""
    env = dict(os.environ)
    env.pop("SIMPPM_REQUIRE_VULKAN", None)
    p = subprocess.run([str(cli), *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True)
    if ok:
        assert p.returncode == 0, p.stderr
    return p


def cli_error(cli, *args, cwd):
    """The message the CLI prints after `error: ` for `simppm ARGS`."""
    p = run_cli(cli, *args, cwd=cwd, ok=False)
    assert p.returncode != 0, p.stderr
    _, sep, message = p.stderr.partition("error: ")
    assert sep, p.stderr
    return message[:-1] if message.endswith("\n") else message  # eprintln!'s newline


@pytest.fixture(scope="module")
def box():
    return simppm.Scene.builtin("cornell-box")


# --- the module and rendering into numpy ------------------------------------


def test_import():
    assert simppm.__version__
    assert simppm.INTEGRATORS[:2] == ("ppm", "path")
    assert simppm.BACKENDS == ("auto", "cpu", "vulkan")
    assert simppm.BUILTIN_SCENES[0] == "cornell-box"
    for name in ["SceneError", "SettingsError", "StateError", "ImageError", "OutputError", "IoError", "VulkanError"]:
        assert issubclass(getattr(simppm, name), simppm.Error)
    assert issubclass(simppm.SettingsError, ValueError)
    assert issubclass(simppm.IoError, OSError)


def test_defaults_are_the_cli_flags(box):
    s = simppm.Renderer(box).settings
    assert s["integrator"] == "ppm" and s["backend"] == "auto" and s["direct"] == "nee"
    assert s["photons"] == 200_000 and s["max_depth"] == 16 and s["seed"] == 0
    assert s["light_samples"] == 1 and s["boundary_correction"] is True
    assert s["alpha"] == pytest.approx(2 / 3) and s["glossy_gather"] == pytest.approx(0.3)
    assert s["radius"] is None and s["threads"] is None and s["gpu_memory"] is None
    assert s["pilot_passes"] == 8


def test_render_to_numpy(box):
    assert (box.width, box.height, box.source) == (256, 256, "(embedded cornell-box)")
    r = simppm.Renderer(box, **FAST)
    black = r.image()
    assert black.shape == (256, 256, 3) and black.dtype == np.float32 and not black.any()
    report = r.render_pass()
    assert report["pass"] == 1 and report["photon_paths"] == 20_000 and report["search"] == "cpu"
    assert r.render(passes=2) == 2
    assert (r.passes, r.first_pass, r.next_pass, r.threads) == (3, 1, 4, 2)
    img = r.image()
    assert img.shape == (256, 256, 3) and img.dtype == np.float32 and img.flags.writeable
    assert np.isfinite(img).all() and (img >= 0).all() and img.mean() > 0.01
    assert "cornell-box" in repr(r) and "3 passes" in repr(r)


def test_path_tracer_and_callback(box):
    r = simppm.Renderer(box, integrator="path", threads=2, backend="cpu")
    seen = []

    def callback(k, img):
        seen.append((k, img.shape, float(img.mean())))
        return k < 3  # False after pass 3 stops

    assert r.render(passes=10, callback=callback) == 3
    assert [k for k, _, _ in seen] == [1, 2, 3] and seen[-1][1] == (256, 256, 3)


def test_time_budget(box):
    r = simppm.Renderer(box, **FAST)
    start = time.monotonic()
    n = r.render(time=0.6)
    assert n >= 1 and r.passes == n
    assert time.monotonic() - start < 3.0


def test_gil_released_during_passes(box):
    r = simppm.Renderer(box, integrator="path", threads=1, backend="cpu")
    t = threading.Thread(target=r.render, kwargs=dict(passes=4))
    t.start()
    ticks, seen = 0, []
    while t.is_alive():
        ticks += 1
        if ticks % 25 == 0:
            seen.append(r.passes)  # another thread's call waits its turn
        time.sleep(0.001)
    t.join()
    assert r.passes == 4 and ticks > 20
    assert seen == sorted(seen) and all(0 <= p <= 4 for p in seen)


def test_threads_do_not_change_the_image(box):
    images = []
    for threads in (1, 2):
        r = simppm.Renderer(box, **{**FAST, "threads": threads})
        r.render(passes=2)
        images.append(r.image())
    assert np.array_equal(images[0], images[1])


# --- the same bytes as the command line --------------------------------------


def test_bit_identical_to_the_cli(cli, box, tmp_path):
    run_cli(cli, "render", "--backend", "cpu", "--threads", 2, "--photons", 20000, "--seed", 1,
            "--passes", 3, "-o", "cli.exr", cwd=tmp_path)
    r = simppm.Renderer(box, **FAST)
    r.render(passes=3)
    r.save(tmp_path / "py.exr")
    r.save(tmp_path / "py.png")
    r.save_state(tmp_path / "py.state")
    for ext in ("exr", "png", "state"):
        assert (tmp_path / f"py.{ext}").read_bytes() == (tmp_path / f"cli.{ext}").read_bytes(), ext
    assert np.array_equal(r.image(), simppm.read_exr(tmp_path / "cli.exr"))


def test_bit_identical_scene_file_path_tracer(cli, tmp_path):
    scene_file = SCENES / "cornell-glass" / "cornell-glass.toml"
    run_cli(cli, "render", scene_file, "--integrator", "path", "--backend", "cpu", "--seed", 7,
            "--max-depth", 8, "--passes", 2, "-o", "cli.exr", cwd=tmp_path)
    scene = simppm.Scene.load(scene_file)
    assert scene.files and scene.triangles > 0
    r = simppm.Renderer(scene, integrator="path", seed=7, max_depth=8, threads=2, backend="cpu")
    r.render(passes=2)
    r.save(tmp_path / "py.exr")
    assert (tmp_path / "py.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes()


def test_cli_resumes_a_python_state(cli, box, tmp_path):
    settings = dict(FAST, radius=0.05, direct="photons", glossy_gather=None)
    r = simppm.Renderer(box, **settings)
    r.render(passes=2)
    r.save_state(tmp_path / "half.state")
    run_cli(cli, "render", "--backend", "cpu", "--photons", 20000, "--seed", 1, "--radius", 0.05,
            "--direct", "photons", "--glossy-gather", "off", "--resume", "half.state", "--passes", 4,
            "-o", "cli.exr", cwd=tmp_path)
    r.render(passes=2)
    assert np.array_equal(r.image(), simppm.read_exr(tmp_path / "cli.exr"))


def test_vulkan_search_bit_identical_to_the_cli(cli, box, tmp_path):
    r = simppm.Renderer(box, **{**FAST, "backend": "vulkan"})
    if not r.search_backend.startswith("vulkan"):
        # Without a Vulkan device the search falls back to the CPU (with
        # SIMPPM_REQUIRE_VULKAN=1, as in CI, the constructor raises instead).
        pytest.skip(f"no Vulkan device: {r.notices}")
    run_cli(cli, "render", "--backend", "vulkan", "--threads", 2, "--photons", 20000, "--seed", 1,
            "--passes", 1, "-o", "cli.exr", cwd=tmp_path)
    assert r.render_pass()["search"] == "vulkan"
    r.save(tmp_path / "py.exr")
    assert (tmp_path / "py.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes()


# --- states: resume and merge --------------------------------------------------


def test_resume_equals_uninterrupted(box, tmp_path):
    whole = simppm.Renderer(box, **FAST)
    whole.render(passes=4)
    half = simppm.Renderer(box, **FAST)
    half.render(passes=4, callback=lambda k, img: k < 2)
    assert half.passes == 2
    half.save_state(tmp_path / "half.state")
    resumed = simppm.Renderer.resume(box, tmp_path / "half.state", **FAST)
    assert (resumed.passes, resumed.next_pass) == (2, 3)
    assert resumed.render() == 2  # on to the state's target, pass 4
    assert np.array_equal(resumed.image(), whole.image())


def test_merge_equals_uninterrupted(box, tmp_path):
    whole = simppm.Renderer(box, **FAST)
    whole.render(passes=4)
    states = []
    for first in (3, 1):
        shard = simppm.Renderer(box, passes_from=first, **FAST)
        shard.render(passes=2)
        states.append(tmp_path / f"from{first}.state")
        shard.save_state(states[-1])
    merged = simppm.merge(states, out=tmp_path / "merged.exr")
    assert np.array_equal(merged, whole.image())
    assert np.array_equal(simppm.read_exr(tmp_path / "merged.exr"), merged)
    assert (tmp_path / "merged.png").exists() and (tmp_path / "merged.state").exists()


def test_compare(box, tmp_path):
    r = simppm.Renderer(box, **FAST)
    r.render(passes=2)
    img = r.image()
    same = simppm.compare(img, img)
    assert same["rel_mse"] == 0 and same["rmse"] == 0 and same["luminance_ratio"] == 1
    assert same["pixels"] == 256 * 256
    r.save(tmp_path / "a.exr")
    brighter = simppm.compare(img * 2, tmp_path / "a.exr")
    assert brighter["luminance_ratio"] == pytest.approx(2, rel=1e-6) and brighter["rmse"] > 0


def test_compare_matches_the_cli(cli, box, tmp_path):
    import json

    for seed, name in ((1, "a.exr"), (2, "b.exr")):
        r = simppm.Renderer(box, **{**FAST, "seed": seed})
        r.render(passes=1)
        r.save(tmp_path / name)
    want = json.loads(run_cli(cli, "compare", "a.exr", "b.exr", "--json", cwd=tmp_path).stdout)
    got = simppm.compare(tmp_path / "a.exr", tmp_path / "b.exr")
    for key in ("pixels", "rel_mse", "rmse", "luminance_ratio", "worst_percent_share"):
        assert got[key] == want[key], key


# --- errors: exceptions with the command line's messages ----------------------


def test_missing_scene_file(cli, tmp_path):
    with pytest.raises(simppm.IoError) as e:
        simppm.Scene.load(tmp_path / "missing.toml")
    assert isinstance(e.value, OSError) and e.value.errno == 2
    assert str(e.value) == cli_error(cli, "render", tmp_path / "missing.toml", "-o", "x.exr", cwd=tmp_path)


def test_malformed_scene_description(cli, tmp_path):
    (tmp_path / "bad.toml").write_text("obj = \n")
    with pytest.raises(simppm.SceneError) as e:
        simppm.Scene.load(tmp_path / "bad.toml")
    assert "TOML parse error" in str(e.value)
    assert str(e.value) == cli_error(cli, "render", tmp_path / "bad.toml", "-o", "x.exr", cwd=tmp_path)


def test_scene_without_lights(tmp_path):
    (tmp_path / "dark.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(simppm.SceneError, match="no light"):
        simppm.Scene.load(tmp_path / "dark.obj")


def test_unknown_builtin_scene():
    with pytest.raises(simppm.SettingsError, match="no built-in scene named \"nowhere\" .*cornell-box"):
        simppm.Scene.builtin("nowhere")


@pytest.mark.parametrize(
    "setting, flag",
    [
        (dict(alpha=1.5), ["--alpha", "1.5"]),
        (dict(light_samples=0), ["--light-samples", "0"]),
        (dict(photons=0), ["--photons", "0"]),
        (dict(glossy_gather=1.5), None),
        (dict(radius=100.0), ["--radius", "100"]),
        (dict(threads=0), ["--threads", "0"]),
    ],
)
def test_bad_settings(cli, box, tmp_path, setting, flag):
    with pytest.raises(simppm.SettingsError) as e:
        simppm.Renderer(box, **{**FAST, **setting})
    assert isinstance(e.value, ValueError)
    if flag:
        assert str(e.value) == cli_error(cli, "render", "--backend", "cpu", *flag, "-o", "x.exr", cwd=tmp_path)


def test_unknown_names_list_the_valid_ones(box):
    with pytest.raises(ValueError, match="integrator must be one of \"ppm\", \"path\".*got \"hybridd\""):
        simppm.Renderer(box, integrator="hybridd")
    with pytest.raises(ValueError, match="backend must be one of \"auto\", \"cpu\", \"vulkan\""):
        simppm.Renderer(box, backend="gpu")
    with pytest.raises(ValueError, match="direct must be one of"):
        simppm.Renderer(box, direct="none")
    with pytest.raises(TypeError):
        simppm.Renderer(box, photons="many")


def test_bad_render_arguments(box, tmp_path):
    r = simppm.Renderer(box, **FAST)
    with pytest.raises(simppm.SettingsError, match="--passes must be at least 1"):
        r.render(passes=0)
    with pytest.raises(simppm.SettingsError, match="--time must be a positive number of seconds"):
        r.render(time=-1)
    with pytest.raises(simppm.SettingsError, match="disagree"):
        r.render(passes=2, passes_to=5)
    with pytest.raises(ValueError, match="save writes .exr"):
        r.save(tmp_path / "x.jpg")
    with pytest.raises(simppm.OutputError, match="does not exist"):
        r.save(tmp_path / "no" / "such" / "dir.exr")


def test_bad_state_file(cli, box, tmp_path):
    (tmp_path / "bad.state").write_text("garbage\n")
    with pytest.raises(simppm.StateError) as e:
        simppm.Renderer.resume(box, tmp_path / "bad.state", **FAST)
    assert str(e.value) == cli_error(cli, "render", "--backend", "cpu", "--resume", tmp_path / "bad.state",
                                     "-o", "x.exr", cwd=tmp_path)
    with pytest.raises(simppm.IoError):
        simppm.Renderer.resume(box, tmp_path / "missing.state", **FAST)


def test_state_of_another_render(cli, box, tmp_path):
    r = simppm.Renderer(box, **FAST)
    r.render(passes=1)
    r.save_state(tmp_path / "s.state")
    with pytest.raises(simppm.StateError) as e:
        simppm.Renderer.resume(box, tmp_path / "s.state", **{**FAST, "seed": 2})
    assert "seed: state has 1, this render 2" in str(e.value)
    assert str(e.value) == cli_error(cli, "render", "--backend", "cpu", "--photons", 20000, "--seed", 2,
                                     "--resume", tmp_path / "s.state", "-o", "x.exr", cwd=tmp_path)


def test_merge_errors(box, tmp_path):
    shard = simppm.Renderer(box, passes_from=3, **FAST)
    shard.render(passes=1)
    shard.save_state(tmp_path / "late.state")
    with pytest.raises(simppm.SettingsError, match="passes 1..2 are missing"):
        simppm.merge([tmp_path / "late.state"])
    with pytest.raises(simppm.SettingsError, match="at least one state"):
        simppm.merge([])


def test_compare_errors(tmp_path):
    a = np.zeros((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="the image is 4x4 but the reference is 5x4"):
        simppm.compare(a, np.zeros((4, 5, 3)))
    with pytest.raises(ValueError, match="shape"):
        simppm.compare(np.zeros((4, 4)), a)
    bad = a.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(simppm.ImageError, match="not finite .* x 2 y 1"):
        simppm.compare(bad, a)
    with pytest.raises(simppm.IoError):
        simppm.compare(tmp_path / "missing.exr", a)


# --- Ctrl-C --------------------------------------------------------------------

INTERRUPTED = textwrap.dedent(
    """
    import signal, sys, time, simppm
    # Python leaves SIGINT ignored where its parent ignored it (a job started
    # in the background by a non-interactive shell): Ctrl-C raises here.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    r = simppm.Renderer(simppm.Scene.builtin(), photons=200_000, threads=2, backend="cpu")
    def started(k, img):
        if k == 2:
            print("RENDERING", flush=True)
    try:
        r.render(passes=100_000, callback=started)
    except KeyboardInterrupt:
        print("INTERRUPTED", flush=True)
        print("PASSES", r.passes, flush=True)
        r.save(sys.argv[1])
        sys.exit(0)
    sys.exit(3)
    """
)


def test_ctrl_c_ends_a_long_render_with_the_image_so_far(tmp_path):
    out = tmp_path / "interrupted.exr"
    child = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED, str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # A child that never ends (a lost signal) fails the test instead of
    # hanging it.
    watchdog = threading.Timer(120, child.kill)
    watchdog.start()
    try:
        assert child.stdout.readline().strip() == "RENDERING", child.stderr.read()
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        assert child.stdout.readline().strip() == "INTERRUPTED"
        raised = time.monotonic() - sent
        passes = int(child.stdout.readline().split()[1])
        assert child.wait(timeout=10) == 0, child.stderr.read()
        ended = time.monotonic() - sent
    finally:
        watchdog.cancel()
        child.kill()
    assert raised < 1.0, f"KeyboardInterrupt {raised:.2f} s after SIGINT"
    assert ended < 1.0, f"the process ended {ended:.2f} s after SIGINT"
    assert 2 <= passes < 100_000
    img = simppm.read_exr(out)
    assert img.shape == (256, 256, 3) and img.mean() > 0.01


# --- the example ------------------------------------------------------------------


def test_convergence_example_runs(tmp_path):
    script = REPO / "examples" / "python" / "convergence.py"
    p = subprocess.run(
        [sys.executable, str(script), "--scene", "cornell-box", "--time", "0.4", "--reference-time", "0.6",
         "--threads", "2", "--out", str(tmp_path / "plot.png")],
        capture_output=True, text=True, timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert "  ppm:" in p.stdout and " path:" in p.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in p.stdout
    else:
        assert (tmp_path / "plot.png").stat().st_size > 0
