"""`melp.version.code_version`: the commit, and `+dirty` for any edited source file."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from melp import __version__
from melp.version import REPOSITORY, code_version

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def git(repository: Path, *args: str) -> str:
    command = ["git", "-C", str(repository), "-c", "user.name=t", "-c", "user.email=t@t", *args]
    return subprocess.run(command, check=True, capture_output=True, text=True).stdout.strip()


@pytest.fixture
def checkout(tmp_path: Path) -> Path:
    """A git repository shaped like melp's: python/, crates/, pyproject.toml and docs."""
    for name in ("python/melp/eval/run.py", "python/melp/train/loop.py", "crates/core/lib.rs",
                 "pyproject.toml", "README.md"):  # fmt: skip
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("x\n")
    git(tmp_path, "init", "-q")
    git(tmp_path, "add", ".")
    git(tmp_path, "commit", "-q", "-m", "init")
    return tmp_path


def test_clean_checkout_gives_version_and_commit(checkout: Path) -> None:
    assert code_version(checkout) == f"melp {__version__} {git(checkout, 'rev-parse', 'HEAD')}"


@pytest.mark.parametrize("edited", ["python/melp/eval/run.py", "python/melp/train/loop.py",
                                    "crates/core/lib.rs", "pyproject.toml"])  # fmt: skip
def test_any_edited_source_file_is_dirty(checkout: Path, edited: str) -> None:
    (checkout / edited).write_text("y\n")
    assert code_version(checkout).endswith("+dirty")


def test_new_source_file_is_dirty(checkout: Path) -> None:
    (checkout / "crates/core/new.rs").write_text("y\n")
    assert code_version(checkout).endswith("+dirty")


def test_docs_and_run_outputs_are_not_source(checkout: Path) -> None:
    (checkout / "README.md").write_text("y\n")
    (checkout / "runs").mkdir()
    (checkout / "runs/progress.csv").write_text("y\n")
    assert not code_version(checkout).endswith("+dirty")


def test_outside_a_checkout_is_just_the_version(tmp_path: Path) -> None:
    assert code_version(tmp_path) == f"melp {__version__}"


def test_this_checkout_names_its_commit() -> None:
    if not (REPOSITORY / ".git").exists():
        pytest.skip("melp is not a git checkout here")
    assert code_version().split()[2].removesuffix("+dirty") == git(REPOSITORY, "rev-parse", "HEAD")
