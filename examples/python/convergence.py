# %% [markdown]
# # Convergence of two integrators, in Python
#
# Renders a built-in scene progressively with the photon mapper (`ppm`) and
# the path tracer (`path`) for the same time, measures each pass's image
# against a reference, and plots the relative MSE against render time.
#
# Run it as a script (`python examples/python/convergence.py --help`) or cell
# by cell (`# %%`) in an editor that runs such cells (VS Code, Spyder,
# Jupyter with jupytext). It needs the module (`pip install
# ./crates/simppm-py`, docs/PYTHON.md); the plot needs matplotlib (`pip
# install matplotlib`), without which it prints the table and says so.

# %%
import argparse
import sys
import time

import simppm

parser = argparse.ArgumentParser(description=__doc__ or "convergence of ppm and path against a reference")
parser.add_argument("--scene", default="cornell-glass", help=f"a built-in scene: {', '.join(simppm.BUILTIN_SCENES)}")
parser.add_argument("--time", type=float, default=10.0, help="seconds of rendering per integrator")
parser.add_argument("--reference-time", type=float, default=40.0, help="seconds of the path-traced reference")
parser.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
parser.add_argument("--out", default="convergence.png", help="where the plot goes")
# In a notebook there are no command-line arguments to parse.
args = parser.parse_args([] if "ipykernel" in sys.modules else None)

scene = simppm.Scene.builtin(args.scene)
print(scene)

# %% [markdown]
# ## The reference
#
# A long path-traced render with a seed of its own: the path tracer is
# unbiased, and a different seed keeps the reference's noise independent of
# the renders measured against it.

# %%
reference_renderer = simppm.Renderer(scene, integrator="path", seed=1_000_003, threads=args.threads, backend="cpu")
reference_renderer.render(time=args.reference_time)
reference = reference_renderer.image()
print(f"reference: {reference_renderer.passes} path-traced passes in about {args.reference_time:g} s")

# %% [markdown]
# ## Progressive renders
#
# `render(time=…, callback=…)` calls the callback after each pass with the
# pass number and the image so far; the time spent measuring is left out of
# the render time.


# %%
def convergence(integrator, seconds):
    """(render seconds, rel MSE) after each pass of `integrator`."""
    r = simppm.Renderer(scene, integrator=integrator, seed=1, threads=args.threads, backend="cpu")
    points = []
    start = time.monotonic()
    measuring = 0.0

    def measure(k, image):
        nonlocal measuring
        t = time.monotonic()
        points.append((t - start - measuring, simppm.compare(image, reference)["rel_mse"]))
        measuring += time.monotonic() - t

    r.render(time=seconds, callback=measure)
    return points


curves = {name: convergence(name, args.time) for name in ("ppm", "path")}
for name, points in curves.items():
    t, e = points[-1]
    print(f"{name:>5}: {len(points):4d} passes, rel MSE {e:.3e} after {t:.1f} s")

# %% [markdown]
# ## The plot
#
# Relative MSE against time, both axes logarithmic: an unbiased estimator's
# error falls as 1/t (a slope of -1); progressive photon mapping trades a
# bias that shrinks with the radius for much less noise where light comes
# through glass and mirrors.

# %%
try:
    import matplotlib

    if "ipykernel" not in sys.modules:
        matplotlib.use("Agg")  # a file, no window
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
except ImportError:
    print("matplotlib is not installed (pip install matplotlib): no plot; the numbers are above")
else:
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, points in curves.items():
        ax.loglog([t for t, _ in points], [e for _, e in points], marker=".", label=name)
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("render time (s)")
    ax.set_ylabel("relative MSE")
    ax.set_title(f"{args.scene}: error against a {args.reference_time:g} s path-traced reference")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
