"""CI never passes by skipping the reference model: a missing one fails .ci/run
and the reference tests."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from checks import REPO_ROOT


def test_ci_fails_loudly_when_the_reference_model_is_missing(tmp_path: Path) -> None:
    # Only `dirname` on PATH: should the check ever regress, the script stops
    # at its next command instead of installing anything.
    (tmp_path / "dirname").symlink_to(shutil.which("dirname"))
    done = subprocess.run(
        [shutil.which("bash"), str(REPO_ROOT / ".ci" / "run")],
        env={"PATH": str(tmp_path), "CI": "true", "MELP_REFERENCE_DIGIT": "/no/digit-v3.xml"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1, (done.returncode, done.stderr)
    assert "reference model is missing: /no/digit-v3.xml" in done.stderr, done.stderr


def test_reference_tests_fail_rather_than_skip_when_the_path_is_missing() -> None:
    env = {**os.environ, "MELP_REFERENCE_DIGIT": "/no/digit-v3.xml"}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         "tests/test_digit_model.py", "-k", "test_total_mass_matches_reference"],
        cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 1, done.stdout[-3000:]
    assert "MELP_REFERENCE_DIGIT names no file" in done.stdout, done.stdout[-3000:]
    assert "skipped" not in done.stdout, done.stdout[-3000:]
