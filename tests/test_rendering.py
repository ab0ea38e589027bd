"""The OpenGL backend choice (melp.rendering): ``import melp`` never breaks
``import mujoco``, and on a machine where no backend loads rendering fails with
what to install and the rendering tests skip with that reason.

The bare machine is simulated in a subprocess whose ``ctypes.util.find_library``
finds nothing (no libEGL, no libOSMesa, no libGL), without a display or
``MUJOCO_GL``.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys

import pytest

from checks import REPO_ROOT
from melp import rendering

HIDE_GL = "import ctypes.util; ctypes.util.find_library = lambda name: None\n"


def bare_machine_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("MUJOCO_GL", "PYOPENGL"))}
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "MELP_REQUIRE_RENDERING"):
        env.pop(name, None)
    return env


def run_bare(code: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", HIDE_GL + code],
        cwd=REPO_ROOT,
        env=bare_machine_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_import_mujoco_works_after_melp_on_a_bare_machine() -> None:
    done = run_bare(
        "import os, melp, mujoco\n"
        "assert melp.rendering.BACKEND is None, melp.rendering.BACKEND\n"
        "assert 'MUJOCO_GL' not in os.environ, os.environ['MUJOCO_GL']\n"
        "mujoco.MjData(mujoco.MjModel.from_xml_string('<mujoco/>'))\n"
    )
    assert done.returncode == 0, done.stderr


def test_render_on_a_bare_machine_says_what_to_install() -> None:
    done = run_bare(
        "import gymnasium, melp\n"
        "env = gymnasium.make('melp/DigitHop-v0', render_mode='rgb_array', width=32, height=24)\n"
        "env.reset(seed=0)\n"
        "try:\n"
        "    env.render()\n"
        "except melp.rendering.RenderingUnavailable as error:\n"
        "    print(error)\n"
        "else:\n"
        "    raise SystemExit('render() worked without an OpenGL backend')\n"
    )
    assert done.returncode == 0, done.stderr
    assert "apt-get install libegl1" in done.stdout and "libosmesa6" in done.stdout, done.stdout


def test_rendering_tests_skip_with_the_reason_on_a_bare_machine() -> None:
    done = run_bare(
        "import sys, pytest\n"
        "sys.exit(pytest.main(['-q', '-rs', '-p', 'no:cacheprovider', "
        "'tests/test_env.py', '-k', 'render']))\n",
        timeout=300.0,
    )
    assert done.returncode == 0, done.stdout[-4000:]
    assert "skipped" in done.stdout and "failed" not in done.stdout, done.stdout[-4000:]
    assert "apt-get install libegl1" in done.stdout, done.stdout[-4000:]


@pytest.mark.parametrize(
    ("environment", "loadable", "chosen"),
    [
        ({"MUJOCO_GL": "osmesa"}, set(), "osmesa"),  # the user's choice is kept
        ({"MUJOCO_GL": "disable"}, {"EGL", "GL"}, None),
        ({"DISPLAY": ":0"}, {"EGL", "GL"}, "glfw"),
        ({}, {"EGL", "GL", "OSMesa"}, "egl"),
        ({}, {"EGL", "OpenGL"}, "egl"),
        ({}, {"EGL", "OSMesa"}, "osmesa"),  # EGL without libGL/libOpenGL cannot render
        ({}, {"OSMesa"}, "osmesa"),
        ({}, {"GL"}, None),
    ],
)
def test_select_backend_picks_one_whose_libraries_load(
    monkeypatch: pytest.MonkeyPatch, environment: dict, loadable: set, chosen: str | None
) -> None:
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    for name, value in environment.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setattr(rendering, "BACKEND", rendering.BACKEND)  # restored afterwards
    monkeypatch.setattr(rendering, "_WHY_NONE", rendering._WHY_NONE)
    monkeypatch.delitem(sys.modules, "mujoco")  # as before the first import of mujoco
    monkeypatch.setattr(rendering, "library_loads", lambda name: name in loadable)
    assert rendering.select_backend() == chosen
    if not environment:
        assert os.environ.get("MUJOCO_GL") == chosen
    if chosen is None:
        with pytest.raises(rendering.RenderingUnavailable, match="apt-get install|MUJOCO_GL="):
            rendering.require_backend()
    else:
        assert rendering.require_backend() == chosen


def test_mujoco_imported_first_without_a_display_is_explained() -> None:
    done = run_bare(
        "import mujoco, melp\n"
        "try:\n"
        "    melp.rendering.require_backend()\n"
        "except melp.rendering.RenderingUnavailable as error:\n"
        "    print(error)\n"
    )
    assert done.returncode == 0, done.stderr
    assert "mujoco was imported before melp" in done.stdout, done.stdout


def test_a_library_loads_only_if_found_and_loadable(monkeypatch: pytest.MonkeyPatch) -> None:
    found = {"c": ctypes.util.find_library("c") or "libc.so.6", "EGL": "/no/such/libEGL.so.1"}
    monkeypatch.setattr(ctypes.util, "find_library", found.get)
    assert rendering.library_loads("c")
    assert not rendering.library_loads("EGL")  # found, but it does not load
    assert not rendering.library_loads("OSMesa")  # not found
