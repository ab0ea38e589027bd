"""Every ```python block of README.md runs as written.

Each block runs alone in a fresh interpreter (``python -c``) in an empty
directory, with a timeout: :data:`TIMEOUT_S`, or three times the duration a
block states in a comment such as ``# takes about 40 s`` / ``# about 2 min``
(whichever is longer); such a block (over 10 s) is marked slow. New README
sections are picked up automatically. A block that renders skips, with the
reason, where no OpenGL backend loads (as the rendering tests do; not under
MELP_REQUIRE_RENDERING, which CI sets). ```bash blocks are commands for the
reader (some are long jobs) and are not run here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
TIMEOUT_S = 120.0
SLOW_S = 10.0
_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
_STATED = re.compile(r"#.*?\babout (\d+(?:\.\d+)?) ?(s|min)\b")


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line number, code) of each ```python block of a Markdown text."""
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in _BLOCK.finditer(text)]


def stated_seconds(code: str) -> float | None:
    """The duration a block states in a comment ("# about 40 s", "# about 2 min")."""
    match = _STATED.search(code)
    if match is None:
        return None
    return float(match.group(1)) * (60.0 if match.group(2) == "min" else 1.0)


def rendering_skip_reason(stderr: str) -> str | None:
    """Why a block that failed for want of an OpenGL backend is skipped (its
    last stderr line, saying what to install), or None; never under
    MELP_REQUIRE_RENDERING (as the rendering tests in conftest.py)."""
    if "melp.rendering.RenderingUnavailable" not in stderr:
        return None
    if os.environ.get("MELP_REQUIRE_RENDERING"):
        return None
    return stderr.strip().splitlines()[-1]


def _params() -> list:
    params = []
    for line, code in python_blocks(README.read_text(encoding="utf-8")):
        seconds = stated_seconds(code)
        marks = [pytest.mark.slow] if seconds is not None and seconds > SLOW_S else []
        params.append(pytest.param(code, seconds, id=f"README.md:{line}", marks=marks))
    return params


def test_the_readme_has_python_blocks() -> None:
    assert len(python_blocks(README.read_text(encoding="utf-8"))) >= 3


def test_block_extraction_finds_code_and_its_line() -> None:
    text = "intro\n```python\nx = 1  # about 2 min\n```\n```bash\nls\n```\n```python\ny = 2\n```\n"
    assert python_blocks(text) == [(3, "x = 1  # about 2 min\n"), (9, "y = 2\n")]
    assert stated_seconds("x = 1  # about 2 min\n") == 120.0
    assert stated_seconds("y = 2\n") is None


def test_a_block_that_cannot_render_skips_only_where_rendering_is_optional(monkeypatch) -> None:
    stderr = "Traceback ...\nmelp.rendering.RenderingUnavailable: no OpenGL backend: apt-get ...\n"
    monkeypatch.delenv("MELP_REQUIRE_RENDERING", raising=False)
    assert rendering_skip_reason(stderr).endswith("apt-get ...")
    assert rendering_skip_reason("Traceback ...\nValueError: x\n") is None
    monkeypatch.setenv("MELP_REQUIRE_RENDERING", "1")
    assert rendering_skip_reason(stderr) is None


@pytest.mark.parametrize(("code", "seconds"), _params())
def test_readme_python_block_runs_as_written(code: str, seconds: float | None, tmp_path) -> None:
    timeout = max(TIMEOUT_S, 3.0 * seconds) if seconds else TIMEOUT_S
    try:
        done = subprocess.run(
            [sys.executable, "-c", code],
            cwd=tmp_path,
            env=os.environ.copy(),
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"the block ran past {timeout:.0f} s:\n{code}")
    reason = rendering_skip_reason(done.stderr)
    if reason is not None:
        pytest.skip(reason)
    assert done.returncode == 0, f"{code}\n--- stderr ---\n{done.stderr[-4000:]}"
