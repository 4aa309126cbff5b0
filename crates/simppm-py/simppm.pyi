"""simppm: a progressive photon mapping renderer (Python bindings of the Rust library).

Load a scene, render passes into a renderer's film, take the image as a numpy
array::

    import simppm
    scene = simppm.Scene.builtin("cornell-box")     # or simppm.Scene.load("scene.toml")
    r = simppm.Renderer(scene, integrator="ppm", photons=200_000, seed=1, threads=2, backend="cpu")
    r.render(passes=16)
    img = r.image()                                  # float32, shape (H, W, 3)
    r.save("out.exr")

The settings take the names and defaults of ``simppm render``'s flags, and the
same settings give the same bytes as the command line. See docs/PYTHON.md.
"""

import os
from typing import Any, Callable, Literal, Optional, Sequence, Tuple, TypedDict, Union, final

import numpy as np
import numpy.typing as npt

__version__: str

__all__ = [
    "BACKENDS",
    "BUILTIN_SCENES",
    "INTEGRATORS",
    "Error",
    "IoError",
    "ImageError",
    "OutputError",
    "Renderer",
    "Scene",
    "SceneError",
    "SettingsError",
    "StateError",
    "VulkanError",
    "__version__",
    "compare",
    "merge",
    "read_exr",
]

#: The integrators ``Renderer(integrator=...)`` takes.
INTEGRATORS: Tuple[str, ...]
#: The search backends ``Renderer(backend=...)`` takes.
BACKENDS: Tuple[str, ...]
#: The names ``Scene.builtin`` takes (the first is the default).
BUILTIN_SCENES: Tuple[str, ...]

_Path = Union[str, "os.PathLike[str]"]
_Image = npt.NDArray[np.float32]
_Integrator = Literal["ppm", "path", "hybrid", "vcm"]
_Backend = Literal["auto", "cpu", "vulkan"]
_Direct = Literal["nee", "photons"]

class Error(Exception):
    """Base class of every error of the simppm library."""

class SceneError(Error):
    """A scene file is malformed, or its scene lights nothing."""

class SettingsError(Error, ValueError):
    """A render setting is out of range (also a ValueError)."""

class StateError(Error):
    """A render state is malformed or comes from another render."""

class ImageError(Error):
    """An image could not be read or written."""

class OutputError(Error):
    """An output path that cannot or must not be written."""

class IoError(Error, OSError):
    """A file could not be read or written, or is not a regular file (also an OSError)."""

class VulkanError(Error):
    """The Vulkan search failed and SIMPPM_REQUIRE_VULKAN=1 forbids the CPU fallback."""

@final
class Scene:
    """A loaded scene: immutable, shared by any number of renderers."""

    @staticmethod
    def load(path: _Path) -> "Scene":
        """Loads a TOML description (.toml), a glTF 2.0 scene (.gltf/.glb) or a bare OBJ.

        The loader's warnings are emitted as ``UserWarning`` (and kept in ``warnings``).
        Raises ``IoError`` (a missing or unreadable file) or ``SceneError``.
        """

    @staticmethod
    def builtin(name: str = "cornell-box") -> "Scene":
        """A built-in scene by name (``BUILTIN_SCENES``); ``SettingsError`` for another name."""

    @property
    def source(self) -> str:
        """The scene's name in messages: its file, or ``(embedded NAME)``."""
    @property
    def width(self) -> int:
        """Image width in pixels (the camera's)."""
    @property
    def height(self) -> int:
        """Image height in pixels (the camera's)."""
    @property
    def triangles(self) -> int:
        """Number of triangles."""
    @property
    def warnings(self) -> list[str]:
        """The loader's warnings."""
    @property
    def files(self) -> list[str]:
        """The files the scene was read from."""

# What one pass did (``Renderer.render_pass``); "pass" is a keyword, hence this form.
_PassReport = TypedDict(
    "_PassReport",
    {
        "pass": int,
        "radius": float,
        "queries": int,
        "glossy_queries": int,
        "photons": int,
        "glossy_photons": int,
        "photon_paths": int,
        "camera_s": float,
        "photon_tracing_s": float,
        "search_s": float,
        "search": Optional[Literal["cpu", "vulkan"]],
        "notices": list[str],
    },
)

class _Comparison(TypedDict):
    """``compare``'s result: the keys of ``simppm compare --json``."""

    pixels: int
    rel_mse: float
    rmse: float
    luminance_ratio: float
    worst_percent_share: float

@final
class Renderer:
    """A render in progress: passes accumulated into a film.

    Each renderer has its own worker threads (``threads``, default all cores);
    the GIL is released while a pass renders. Ctrl-C raises ``KeyboardInterrupt``
    at once; the pass in progress still completes into the film.
    """

    def __new__(
        cls,
        scene: Scene,
        *,
        integrator: _Integrator = "ppm",
        photons: Optional[int] = None,
        radius: Optional[float] = None,
        alpha: float = 0.6666667,
        seed: int = 0,
        max_depth: int = 16,
        direct: _Direct = "nee",
        light_samples: int = 1,
        boundary_correction: bool = True,
        glossy_gather: Union[float, Literal["off"], None] = 0.3,
        pilot_passes: int = 8,
        threads: Optional[int] = None,
        backend: _Backend = "auto",
        gpu_memory: Union[int, str, None] = None,
        passes_from: int = 1,
    ) -> "Renderer":
        """A renderer of ``scene`` with an empty film.

        The settings are ``simppm render``'s flags, with their defaults:
        ``integrator`` ("ppm", "path", "hybrid" or "vcm"), ``photons`` (light
        paths) per pass (None: 200 000, or one per pixel for "hybrid" and
        "vcm"), ``radius`` (r0 in scene units; None: from the scene), ``alpha`` (radius schedule), ``seed``,
        ``max_depth`` (at most 1024), ``direct`` ("nee" or "photons"),
        ``light_samples``, ``boundary_correction``, ``glossy_gather`` (a roughness
        from 0 to 1, or None/"off"), ``pilot_passes`` ("vcm": the passes that
        choose each pixel's techniques; 0: all everywhere), ``threads``, ``backend`` ("auto", "cpu",
        "vulkan"), ``gpu_memory`` (bytes, or "512M", "4G"), ``passes_from`` (the
        first pass, for splitting a render; see ``merge``).

        Raises ``ValueError`` for an unknown name (listing the valid ones),
        ``SettingsError`` for a setting out of range, ``SceneError`` for a scene
        whose lights emit nothing, ``VulkanError``.
        """

    @classmethod
    def resume(cls, scene: Scene, state: _Path, **settings: Any) -> "Renderer":
        """Continues the render saved in ``state`` (``save_state`` or ``simppm render``'s .state).

        ``scene`` and ``settings`` must be those of the render that wrote it:
        ``StateError`` lists what differs. ``render()`` without a count goes on to
        the state's target, as ``simppm render --resume``.
        """

    def render_pass(self) -> _PassReport:
        """Renders the next pass and returns what it did."""

    def render(
        self,
        passes: Optional[int] = None,
        *,
        time: Optional[float] = None,
        passes_to: Optional[int] = None,
        callback: Optional[Callable[[int, _Image], Optional[bool]]] = None,
    ) -> int:
        """Renders passes progressively; returns how many it rendered.

        ``passes``: this many more; ``passes_to``: up to this pass number
        (included); ``time``: a budget in seconds, stopping after the last pass
        that fits (at least one). With none of them: on to the target (a resumed
        state's, or the last count asked for), else 128 passes in all.
        ``callback(k, image)`` runs after each pass ``k``; returning False stops.
        Ctrl-C raises ``KeyboardInterrupt``, the passes rendered kept in the film.
        """

    def image(self) -> _Image:
        """The image so far: linear radiance, float32, shape (height, width, 3), row 0 at the top."""

    def save(self, path: _Path) -> None:
        """Writes the image: .exr (linear float32, as ``simppm render``) or .png (sRGB preview)."""

    def save_state(self, path: _Path) -> None:
        """Writes the render state (exact sums, settings, scene) for ``resume`` and ``merge``."""

    @property
    def passes(self) -> int:
        """Passes accumulated in the film."""
    @property
    def first_pass(self) -> int:
        """The film's first pass."""
    @property
    def next_pass(self) -> int:
        """The pass the next ``render_pass`` renders."""
    @property
    def width(self) -> int:
        """Image width in pixels."""
    @property
    def height(self) -> int:
        """Image height in pixels."""
    @property
    def initial_radius(self) -> float:
        """The initial radius r0."""
    @property
    def threads(self) -> int:
        """Worker threads of this renderer."""
    @property
    def search_backend(self) -> str:
        """The range search in use, in words."""
    @property
    def notices(self) -> list[str]:
        """Notices so far (a Vulkan backend that fell back to the CPU)."""
    @property
    def scene(self) -> Scene:
        """The scene rendered."""
    @property
    def settings(self) -> dict[str, Any]:
        """The settings in effect, by the constructor's names."""

def merge(states: Sequence[_Path], out: Optional[_Path] = None) -> _Image:
    """Sums the states of disjoint, contiguous pass ranges into one image (bit for bit the
    uninterrupted render's). With ``out`` (.exr), writes it with a PNG preview and the merged
    state beside it, as ``simppm merge -o``."""

def compare(image: Union[npt.ArrayLike, _Path], reference: Union[npt.ArrayLike, _Path]) -> _Comparison:
    """Compares an image with a reference (arrays of shape (H, W, 3) or EXR paths), as
    ``simppm compare``."""

def read_exr(path: _Path) -> _Image:
    """Reads an EXR's RGB channels as float32, shape (height, width, 3)."""
