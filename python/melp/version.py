"""Which code made a result: melp's version and, in a git checkout, its commit.

Checkpoints (:mod:`melp.train`) and evaluation records (:mod:`melp.eval`) both
store :func:`code_version`, so a figure can be traced to the source that made it.
"""

import subprocess
from pathlib import Path

from melp._core import __version__

REPOSITORY = Path(__file__).resolve().parents[2]
SOURCE = ("python", "crates", "Cargo.toml", "Cargo.lock", "pyproject.toml")
"""What ``+dirty`` covers: everything that is built or imported, not docs or runs."""


def code_version(repository: Path = REPOSITORY) -> str:
    """``melp <version> <commit>``, with ``+dirty`` if any of :data:`SOURCE` differs from it.

    Outside a git checkout of melp (an installed wheel), just ``melp <version>``.
    """
    if not (repository / "crates").is_dir():
        return f"melp {__version__}"
    git = ["git", "-C", str(repository)]
    try:
        commit = subprocess.run([*git, "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10)  # fmt: skip
        dirty = subprocess.run([*git, "status", "--porcelain", "--", *SOURCE],
                               capture_output=True, text=True, timeout=10)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return f"melp {__version__}"
    if commit.returncode != 0 or dirty.returncode != 0:
        return f"melp {__version__}"
    return f"melp {__version__} {commit.stdout.strip()}{'+dirty' if dirty.stdout.strip() else ''}"
