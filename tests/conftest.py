"""Fixtures shared by the test modules: the two Digit models; rendering tests
skip (saying what to install) on a machine with no OpenGL backend, unless
MELP_REQUIRE_RENDERING is set (CI sets it, so there they run or fail). The
Ctrl-C tests get Python's own SIGINT handler even where pytest was started as a
background job of a script (which starts with SIGINT ignored, inherited by the
processes the tests start)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

# isort: off
import melp  # noqa: F401  (first: it picks the headless GL backend before mujoco loads)

# isort: on
import mujoco
import pytest

from checks import REPO_ROOT
from melp.digit import load_model
from melp.rendering import RenderingUnavailable

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def reference_path() -> Path | None:
    """Agility's digit-v3.xml from MELP_REFERENCE_DIGIT (relative paths are
    taken from the repository root, as CI gives them), or None if unset."""
    value = os.environ.get("MELP_REFERENCE_DIGIT")
    if not value:
        return None
    path = Path(value)
    if path.is_absolute() or path.exists():
        return path
    return REPO_ROOT / path


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    """A test that needs rendering skips, with the reason, where no OpenGL
    backend loads (see melp.rendering); with MELP_REQUIRE_RENDERING it fails."""
    try:
        return (yield)
    except RenderingUnavailable as error:
        if os.environ.get("MELP_REQUIRE_RENDERING"):
            raise
        pytest.skip(str(error))


@pytest.fixture(scope="session")
def ours() -> mujoco.MjModel:
    """The embedded Digit model."""
    return load_model()


@pytest.fixture(scope="session")
def reference() -> mujoco.MjModel:
    """Agility's model; skips when MELP_REFERENCE_DIGIT is unset (CI sets it,
    and a wrong path fails here rather than skipping)."""
    path = reference_path()
    if path is None:
        pytest.skip("MELP_REFERENCE_DIGIT is not set (path to Agility's digit-v3.xml)")
    if not path.is_file():
        pytest.fail(f"MELP_REFERENCE_DIGIT names no file: {str(path)!r}", pytrace=False)
    return load_model(path)
