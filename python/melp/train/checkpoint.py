"""A training run's directory and its checkpoint, written so that a kill never corrupts it.

    from melp.train.checkpoint import RunDirectory

    run = RunDirectory.create("runs/a")          # refuses a directory with files in it
    run.save(checkpoint)                         # atomic: the run's commit point
    checkpoint = RunDirectory.open("runs/a").load()   # ValueError if missing/corrupt

Layout of a run directory:

| file | what |
|---|---|
| ``config.toml`` | every config key (``--config`` of it reproduces the run) |
| ``command.txt`` | the command line(s) that ran it, one per start or resume |
| ``checkpoint.json`` | the full state after the last completed iteration (below) |
| ``policy.json`` | the current policy (``melp.policy.SparseLinearPolicy``) |
| ``best_policy.json`` | the policy with the best evaluation return so far |
| ``progress.csv`` | one row per completed iteration (``melp.train.loop.PROGRESS_COLUMNS``) |
| ``tensorboard/`` | TensorBoard scalars, when ``tensorboard`` is installed |

Rules that matter:

* ``checkpoint.json`` holds everything a resume needs: the ARS state (policy
  in the search space, normalizer, iteration = the counter of the
  counter-based RNG), the search scale, the best policy, the config, the
  code version and totals. It is written to a temporary file, fsynced and
  renamed over the old one, then the directory is fsynced; a kill at any
  moment leaves either the old or the new checkpoint.
* A run killed before its first checkpoint resumes from ``config.toml``
  (written first, atomically) at iteration 0.
* ``policy.json``, ``best_policy.json`` and ``progress.csv`` are derived
  from it and rewritten (progress rows past the checkpoint dropped) on resume.
* A process holds an exclusive ``flock`` on the directory while it uses it:
  a second ``--resume`` of a running run is refused.
* Test hook: with ``MELP_TRAIN_DIE_IN_CHECKPOINT=i`` in the environment the
  process kills itself (SIGKILL) half-way through writing the checkpoint of
  iteration ``i``.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import signal
from pathlib import Path
from typing import Any

import numpy as np

from melp.ars import ARS
from melp.train.config import TrainConfig

FORMAT, FORMAT_VERSION = "melp-train-checkpoint", 1
CONFIG, COMMAND, CHECKPOINT = "config.toml", "command.txt", "checkpoint.json"
POLICY, BEST_POLICY, PROGRESS, TENSORBOARD, SNAPSHOTS = (
    "policy.json", "best_policy.json", "progress.csv", "tensorboard", "snapshots"
)  # fmt: skip
DIE_IN_CHECKPOINT = "MELP_TRAIN_DIE_IN_CHECKPOINT"


def write_atomic(path: Path, text: str, die_half_way: bool = False) -> None:
    """Writes ``text`` to ``path`` through a fsynced temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    data = text.encode()
    with open(tmp, "wb") as f:
        if die_half_way:
            f.write(data[: len(data) // 2])
            f.flush()
            os.fsync(f.fileno())
            os.kill(os.getpid(), signal.SIGKILL)
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    directory = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)


@dataclasses.dataclass
class Checkpoint:
    """Everything a run needs to continue bit for bit after ``ars.iteration`` iterations."""

    config: TrainConfig
    ars: ARS
    scale: np.ndarray
    """(14, 14) search scale s: the policy's weights are ``s * ars.policy.weights``."""
    best_return: float | None = None
    """Best mean evaluation return so far (None before the first evaluation)."""
    best_iteration: int | None = None
    best_policy: str | None = None
    """JSON of the best policy (``SparseLinearPolicy.to_json``)."""
    sim_seconds: float = 0.0
    """Simulated seconds of every rollout so far."""
    wall_seconds: float = 0.0
    code_version: str = ""

    @property
    def iteration(self) -> int:
        return self.ars.iteration

    def to_json(self) -> str:
        return json.dumps({
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "code_version": self.code_version,
            "iteration": self.iteration,
            "config": self.config.to_dict(),
            "ars": json.loads(self.ars.to_json()),
            "scale": self.scale.tolist(),
            "best_return": self.best_return,
            "best_iteration": self.best_iteration,
            "best_policy": None if self.best_policy is None else json.loads(self.best_policy),
            "sim_seconds": self.sim_seconds,
            "wall_seconds": self.wall_seconds,
        }, indent=1)  # fmt: skip

    @classmethod
    def from_json(cls, text: str) -> Checkpoint:
        """The checkpoint in ``text``; anything missing or inconsistent is a ValueError."""
        try:
            data: dict[str, Any] = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"corrupt checkpoint (not JSON: {error})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} file")
        if data.get("version") != FORMAT_VERSION:
            raise ValueError(f"incompatible checkpoint version {data.get('version')!r} "
                             f"(this melp reads version {FORMAT_VERSION})")  # fmt: skip
        try:
            config = TrainConfig.from_mapping(data["config"])
            ars = ARS.from_json(json.dumps(data["ars"]))
            scale = np.asarray(data["scale"], dtype=np.float64)
            best_policy = data["best_policy"]
            checkpoint = cls(
                config=config, ars=ars, scale=scale,
                best_return=data["best_return"], best_iteration=data["best_iteration"],
                best_policy=None if best_policy is None else json.dumps(best_policy),
                sim_seconds=float(data["sim_seconds"]), wall_seconds=float(data["wall_seconds"]),
                code_version=str(data["code_version"]),
            )  # fmt: skip
        except KeyError as error:
            raise ValueError(f"corrupt checkpoint (no {error.args[0]!r})") from None
        except (TypeError, ValueError) as error:
            raise ValueError(f"corrupt checkpoint ({error})") from None
        if ars.iteration != data["iteration"]:
            raise ValueError("corrupt checkpoint (iteration disagrees with the ARS state)")
        if scale.shape != ars.policy.shape or not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValueError("corrupt checkpoint (scale must be positive, shaped like the policy)")
        ars_config = ars.config
        expected = {"n_directions": config.directions, "top_directions": config.top_directions,
                    "seed": config.seed, "version": config.version,
                    "step_size": config.step_size, "noise": config.noise}  # fmt: skip
        for key, value in expected.items():
            if ars_config.get(key) != value:
                raise ValueError(f"incompatible checkpoint: ARS {key} {ars_config.get(key)!r} "
                                 f"but config {value!r}")  # fmt: skip
        return checkpoint


class RunDirectory:
    """A run's directory: created fresh, or opened to resume."""

    def __init__(self, path: str | Path):
        """``path``, locked for this process (a ValueError if another holds it)."""
        self.path = Path(path)
        self._lock = os.open(self.path, os.O_RDONLY)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock)
            self._lock = -1
            raise ValueError(f"{str(self.path)!r} is in use by another training process") from None

    def close(self) -> None:
        """Releases the lock (also released when the object is dropped or the process ends)."""
        if getattr(self, "_lock", -1) >= 0:
            os.close(self._lock)
            self._lock = -1

    __del__ = close

    @classmethod
    def create(cls, path: str | Path) -> RunDirectory:
        """A new run directory; an existing one that holds anything is a ValueError."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise ValueError(f"--out {str(path)!r} exists and is not a directory")
        if path.is_dir() and any(path.iterdir()):
            raise ValueError(f"--out {str(path)!r} already holds files (a run?); "
                             "choose a new directory or --resume it")  # fmt: skip
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ValueError(f"cannot create --out {str(path)!r}: {error.strerror}") from None
        return cls(path)

    @classmethod
    def open(cls, path: str | Path) -> RunDirectory:
        """An existing run directory (its checkpoint is read by :meth:`load`)."""
        path = Path(path)
        if not path.is_dir():
            raise ValueError(f"--resume {str(path)!r} is not a directory")
        if not (path / CHECKPOINT).is_file() and not (path / CONFIG).is_file():
            raise ValueError(f"--resume {str(path)!r} holds no {CHECKPOINT} (nor {CONFIG})")
        return cls(path)

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def load(self) -> Checkpoint:
        try:
            text = (self / CHECKPOINT).read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"cannot read {self / CHECKPOINT}: {error}") from None
        try:
            return Checkpoint.from_json(text)
        except ValueError as error:
            raise ValueError(f"{self / CHECKPOINT}: {error}") from None

    def save(self, checkpoint: Checkpoint) -> None:
        """Commits ``checkpoint`` (atomically), then rewrites the files derived from it."""
        die = os.environ.get(DIE_IN_CHECKPOINT) == str(checkpoint.iteration)
        write_atomic(self / CHECKPOINT, checkpoint.to_json(), die_half_way=die)

    def log_command(self, argv: list[str]) -> None:
        with open(self / COMMAND, "a") as f:
            f.write(" ".join(argv) + "\n")
