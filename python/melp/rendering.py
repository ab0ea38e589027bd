"""Which OpenGL backend MuJoCo renders with, chosen before MuJoCo loads.

    import melp                      # selects a backend (or none) before mujoco loads
    from melp import rendering
    rendering.BACKEND                # "egl", "osmesa", the user's MUJOCO_GL, or None
    rendering.require_backend()      # raises RenderingUnavailable saying what to install

Rules that matter:

* ``MUJOCO_GL`` is read once, by the first ``import mujoco`` of the process:
  :func:`select_backend` runs when ``melp`` is imported and only helps if that
  comes first. A ``MUJOCO_GL`` set by the user is kept as it is.
* With a display (``DISPLAY`` set) nothing is chosen: MuJoCo uses GLFW.
  Nor if mujoco was imported first; then, without a display, rendering
  raises :class:`RenderingUnavailable` saying so.
* Without a display, a backend is chosen only if its libraries load
  (``ctypes.util.find_library`` then ``ctypes.CDLL``, without importing
  mujoco): EGL (``libEGL`` and ``libOpenGL``/``libGL``) first, then OSMesa
  (``libOSMesa``). If neither loads, ``MUJOCO_GL`` stays unset, ``import
  mujoco`` works as usual, and rendering raises :class:`RenderingUnavailable`
  naming the package to install. (Setting ``MUJOCO_GL=osmesa`` without
  libOSMesa would make ``import mujoco`` itself fail.)
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

#: Headless backends in order of preference: (MUJOCO_GL value, library
#: alternatives that must each load, Debian packages that provide them).
HEADLESS_BACKENDS: tuple[tuple[str, tuple[tuple[str, ...], ...], str], ...] = (
    ("egl", (("EGL",), ("OpenGL", "GL")), "libegl1 libgl1"),
    ("osmesa", (("OSMesa",),), "libosmesa6"),
)

INSTALL_HINT = (
    "headless rendering needs EGL or OSMesa: on Debian/Ubuntu "
    + " or ".join(f"`apt-get install {packages}`" for *_, packages in HEADLESS_BACKENDS)
    + ", or set MUJOCO_GL before the first `import mujoco`"
)

#: The backend in use: the user's ``MUJOCO_GL``, the one chosen by
#: :func:`select_backend`, "glfw" with a display, or None (no rendering).
BACKEND: str | None = None
_WHY_NONE = INSTALL_HINT


class RenderingUnavailable(RuntimeError):
    """No OpenGL backend can load in this process; the message says what to install."""


def library_loads(name: str) -> bool:
    """Whether the shared library ``name`` (as for ``find_library``: "EGL") loads."""
    path = ctypes.util.find_library(name)
    if path is None:
        return False
    try:
        ctypes.CDLL(path)
    except OSError:
        return False
    return True


def loadable_headless_backend() -> str | None:
    """The first backend of :data:`HEADLESS_BACKENDS` whose libraries all load."""
    for backend, libraries, _packages in HEADLESS_BACKENDS:
        if all(any(library_loads(name) for name in alternatives) for alternatives in libraries):
            return backend
    return None


def select_backend() -> str | None:
    """Sets ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) to a headless backend that
    loads, unless the user chose one, a display exists, or mujoco is already
    imported (too late to choose); returns :data:`BACKEND`."""
    global BACKEND, _WHY_NONE
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if os.environ.get("MUJOCO_GL"):
        BACKEND = os.environ["MUJOCO_GL"].lower().strip()
        _WHY_NONE = f"MUJOCO_GL={BACKEND!r} turns rendering off"
    elif display:
        BACKEND = "glfw"
    elif "mujoco" in sys.modules:
        BACKEND = None  # MuJoCo chose GLFW, which needs a display
        _WHY_NONE = (
            "mujoco was imported before melp, with no display and MUJOCO_GL unset: "
            "import melp first, or set MUJOCO_GL=egl (or osmesa) before importing mujoco"
        )
    else:
        BACKEND = loadable_headless_backend()
        if BACKEND is not None:
            os.environ["MUJOCO_GL"] = BACKEND
            os.environ.setdefault("PYOPENGL_PLATFORM", BACKEND)
        _WHY_NONE = INSTALL_HINT
    if BACKEND in ("disable", "disabled", "off", "false", "0"):
        BACKEND = None
    return BACKEND


def require_backend() -> str:
    """The backend in use; raises :class:`RenderingUnavailable` (saying what to
    install or change) when there is none."""
    if BACKEND is None:
        raise RenderingUnavailable(f"no OpenGL backend for MuJoCo: {_WHY_NONE}")
    return BACKEND
