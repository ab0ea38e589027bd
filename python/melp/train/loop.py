"""The ARS training loop over the hopping rollouts, one checkpoint per iteration.

    from melp.train.loop import Trainer, initial_checkpoint

    trainer = Trainer.start(config, "runs/a", argv)     # or Trainer.resume("runs/a", argv)
    trainer.train()                                     # until config.iterations
    trainer.current_policy()                            # melp.policy.SparseLinearPolicy

One iteration reads against ARS (Mania et al. 2018, Alg. 2), line by line:

1. ``ask``: sample N directions; the 2N policies ``theta ± nu delta_k``;
2. map them to weights ``W = s * theta`` (``Checkpoint.scale``, the search scale);
3. evaluate all 2N, plus E episodes of the current policy: in ONE batched run
   (``backend = "local"``), or in blocks on Ray actors (``"ray"``), through
   :mod:`melp.train.backend` (1.-3. happen there, from the ARS state);
4. ``tell``: sort by max(r+, r−), keep the top b, step with the reward std,
   update the normalizer (V2);
5. bookkeeping: progress line, ``progress.csv`` row, TensorBoard scalars, the
   best policy, and the checkpoint (the commit point of the iteration).

Rules that matter:

* Search space: with ``search_scale = "relative"`` ARS searches
  ``theta = W / s`` with ``s = max(|W0|, scale_floor)`` per trainable entry
  (``s = 1`` elsewhere), so the noise is a fraction of each weight: the warm
  start's weights span five orders of magnitude, and absolute noise destroys it.
* A diverged simulation counts as a fall, its return is what it earned before
  diverging, and training goes on.
* Determinism: an iteration is a pure function of the checkpoint it starts
  from (ARS's counter-based directions, episodes from (seed, iteration)), and
  of nothing else: not the thread count, not the backend or its worker
  count, not a restart.
* Interrupts (SIGINT, SIGTERM) during the rollout stop the run at the last
  checkpoint; during the bookkeeping they wait until the checkpoint is written.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from melp._core import ACTION_NAMES, OBSERVATION_NAMES
from melp.ars import ARS
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.train.backend import Backend, open_backend
from melp.train.checkpoint import (
    BEST_POLICY,
    CHECKPOINT,
    CONFIG,
    POLICY,
    PROGRESS,
    SNAPSHOTS,
    TENSORBOARD,
    Checkpoint,
    RunDirectory,
    write_atomic,
)
from melp.train.config import TrainConfig, load_config
from melp.train.masks import trainable_mask
from melp.train.scalars import ScalarLog
from melp.version import code_version

PROGRESS_COLUMNS = (
    "iteration",          # 0-based iteration just completed
    "mean_return",        # mean return of the 2N perturbed policies
    "max_return",         # their maximum
    "eval_return",        # mean return of the current policy on the evaluation episodes
    "best_eval_return",   # best eval_return so far
    "mean_length_s",      # mean episode length of the perturbed rollouts (s)
    "eval_length_s",      # mean episode length of the evaluation episodes (s)
    "falls",              # perturbed rollouts that ended early (diverged included)
    "diverged",           # perturbed and evaluation rollouts whose simulation diverged
    "eval_falls",         # evaluation episodes that ended early
    "reward_std",         # sigma_R of the returns kept by the update
    "step_norm",          # norm of the update in the search space
    "rollout_s",          # wall time of the backend's evaluate: ask, the batched rollouts and,
                          #   on Ray, shipping the state and the results (s)
    "update_s",           # wall time of ARS tell (s)
    "bookkeeping_s",      # wall time of everything else up to this row (s)
    "wall_s",             # wall time of the iteration up to this row (s); the row's and
                          #   checkpoint's writes count in the split printed at the end
    "sim_seconds_total",  # simulated seconds of every rollout of the run so far
)  # fmt: skip
RESUMABLE = ("iterations", "threads", "tensorboard", "backend", "address", "workers",
             "snapshot_every")  # fmt: skip
"""Config keys a resumed run may change."""
DIE_AFTER_ROLLOUT = "MELP_TRAIN_DIE_AFTER_ROLLOUT"
"""Test hook: the process kills itself (SIGKILL) after the rollout of this iteration."""


def initial_checkpoint(config: TrainConfig) -> Checkpoint:
    """The state before the first iteration: the initial policy in the search space."""
    initial = SparseLinearPolicy.load(config.initial_policy or DIGIT_WARM_START)
    if initial.shape != (len(ACTION_NAMES), len(OBSERVATION_NAMES)):
        raise ValueError(f"initial_policy must be a {len(ACTION_NAMES)} x "
                         f"{len(OBSERVATION_NAMES)} policy, got {initial.shape}")  # fmt: skip
    mask = trainable_mask(config.mask)
    w0 = initial.weights
    if config.search_scale == "relative":
        scale = np.where(mask, np.maximum(np.abs(w0), config.scale_floor), 1.0)
    else:
        scale = np.ones_like(w0)
    theta = SparseLinearPolicy(w0 / scale, mask, observation_names=OBSERVATION_NAMES,
                               action_names=ACTION_NAMES)  # fmt: skip
    ars = ARS(theta, n_directions=config.directions, top_directions=config.top_directions,
              step_size=config.step_size, noise=config.noise, version=config.version,
              seed=config.seed, unnormalized=["bias"])  # fmt: skip
    return Checkpoint(config=config, ars=ars, scale=scale, code_version=code_version())


def policy_of(checkpoint: Checkpoint) -> SparseLinearPolicy:
    """The current policy, in raw-observation weights, with ARS's normalization and the
    run's controller options."""
    theta = checkpoint.ars.policy
    policy = SparseLinearPolicy(theta.weights * checkpoint.scale, theta.mask,
                                observation_names=theta.observation_names,
                                action_names=theta.action_names)  # fmt: skip
    policy.set_normalization(theta.observation_mean, theta.observation_std)
    policy.set_controller_options(checkpoint.config.controller_options)
    return policy


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """SIGINT/SIGTERM wait until the block is done, then raise KeyboardInterrupt.
    A signal the process ignores (SIGINT in a background job of a script) stays
    ignored here too."""
    received: list[int] = []
    signals = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) != signal.SIG_IGN]
    old = {s: signal.signal(s, lambda signum, _frame: received.append(signum)) for s in signals}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if received:
            raise KeyboardInterrupt


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}h{rest // 60:02d}m" if h else f"{rest // 60}m{rest % 60:02d}s"


class Trainer:
    """Runs iterations on a run directory, committing a checkpoint after each."""

    def __init__(self, run: RunDirectory, checkpoint: Checkpoint, log: TextIO | None = None,
                 backend: Backend | None = None):  # fmt: skip
        self.run = run
        self.checkpoint = checkpoint
        self.config = checkpoint.config
        self.log = sys.stderr if log is None else log
        self.backend = open_backend(self.config, checkpoint.scale) if backend is None else backend
        self.control_dt = self.backend.control_dt
        self.scalars = ScalarLog.open(run / TENSORBOARD, checkpoint.iteration,
                                      enabled=self.config.tensorboard)  # fmt: skip
        self.totals = {"rollout_s": 0.0, "transfer_s": 0.0, "update_s": 0.0,
                       "bookkeeping_s": 0.0}  # fmt: skip
        self.iterations_this_session = 0
        self.retries = 0
        """Blocks of episodes re-run after a Ray worker died, this session."""

    # ------------------------------------------------------------ lifecycle
    @classmethod
    def start(cls, config: TrainConfig, out: str | Path, argv: Sequence[str],
              log: TextIO | None = None, backend: Backend | None = None) -> Trainer:  # fmt: skip
        """A new run in ``out`` (which must be new or empty), at iteration 0; on
        ``backend`` if given (it must be open for this config), else on a new one."""
        checkpoint = initial_checkpoint(config)  # validates before anything is written
        opened = open_backend(config, checkpoint.scale) if backend is None else None
        try:  # reaching the cluster (above) validates too, before anything is written
            run = RunDirectory.create(out)
        except BaseException:
            if opened is not None:
                opened.close()
            raise
        backend = opened or backend
        write_atomic(run / CONFIG, config.to_toml())
        run.log_command(list(argv))
        (run / PROGRESS).write_text(",".join(PROGRESS_COLUMNS) + "\n")
        run.save(checkpoint)
        trainer = cls(run, checkpoint, log, backend)
        trainer._write_policies()
        return trainer

    @classmethod
    def resume(cls, out: str | Path, argv: Sequence[str], log: TextIO | None = None,
               **changes) -> Trainer:  # fmt: skip
        """The run in ``out`` from its checkpoint, with config ``changes`` (keys of
        :data:`RESUMABLE`: they do not change what an iteration computes)."""
        bad = sorted(set(changes) - set(RESUMABLE))
        if bad:
            raise ValueError(f"a resumed run keeps its config; {bad} cannot change")
        run = RunDirectory.open(out)
        if (run / CHECKPOINT).is_file():
            checkpoint = run.load()
        else:  # killed before its first checkpoint: start it again from its config
            checkpoint = initial_checkpoint(load_config(run / CONFIG))
        for stale in run.path.glob("*.tmp"):  # a write a kill cut short
            stale.unlink()
        if changes:
            checkpoint.config = checkpoint.config.replace(**changes)
        code = code_version()
        log = sys.stderr if log is None else log
        if checkpoint.code_version != code:
            print(f"warning: checkpoint written by {checkpoint.code_version!r}, running {code!r}; "
                  "bit-identical continuation holds only for the same code", file=log)  # fmt: skip
        trainer = cls(run, checkpoint, log)
        with deferred_interrupts():
            if not (run / CHECKPOINT).is_file():
                run.save(checkpoint)
            trainer._truncate_progress()
            if changes:
                write_atomic(run / CONFIG, checkpoint.config.to_toml())
            run.log_command(list(argv))
            trainer._write_policies()
        return trainer

    def _truncate_progress(self) -> None:
        """Drops the rows of iterations the checkpoint does not hold (and a torn last row)."""
        path = self.run / PROGRESS
        text = path.read_text() if path.is_file() else ""
        kept = [",".join(PROGRESS_COLUMNS)]
        for line in text.split("\n")[1:-1]:  # the last piece is "" or a torn row
            fields = line.split(",")
            if len(fields) == len(PROGRESS_COLUMNS) and fields[0].isdigit() \
                    and int(fields[0]) < self.checkpoint.iteration:  # fmt: skip
                kept.append(line)
        write_atomic(path, "\n".join(kept) + "\n")

    def _write_policies(self) -> None:
        policy = policy_of(self.checkpoint)
        policy.save(self.run / POLICY)
        every, iteration = self.config.snapshot_every, self.checkpoint.iteration
        if every and iteration % every == 0:
            (self.run / SNAPSHOTS).mkdir(exist_ok=True)
            policy.save(self.run / SNAPSHOTS / f"iteration-{iteration:04d}.json")
        if self.checkpoint.best_policy is not None:
            best = SparseLinearPolicy.from_json(self.checkpoint.best_policy)
            best.save(self.run / BEST_POLICY)

    def close(self) -> None:
        """Stops the backend's workers and closes the TensorBoard log."""
        self.scalars.close()
        self.backend.close()

    def current_policy(self) -> SparseLinearPolicy:
        return policy_of(self.checkpoint)

    # ------------------------------------------------------------ the loop
    def train(self) -> None:
        """Iterations until ``config.iterations``; KeyboardInterrupt propagates
        with the last checkpoint intact."""
        while self.checkpoint.iteration < self.config.iterations:
            self.iterate()

    def iterate(self) -> dict[str, float]:
        """One ARS iteration, committed; returns its progress row."""
        ck, config = self.checkpoint, self.config
        ars, n2, i = ck.ars, 2 * config.directions, ck.iteration
        start = time.perf_counter()

        evaluated = policy_of(ck)  # the current policy, raw-observation weights
        # 1.-3. the 2N perturbed policies (ask, W = s * theta) and E copies of the
        # current one, on the episodes of iteration i, through the backend
        evaluation = self.backend.evaluate(ars)
        result = evaluation.result
        rolled = time.perf_counter()
        if os.environ.get(DIE_AFTER_ROLLOUT) == str(i):
            os.kill(os.getpid(), signal.SIGKILL)

        returns = np.where(np.isfinite(result.returns), result.returns, 0.0)
        observations = result.observations_seen if config.version == "v2" else None
        report = ars.tell(returns[:n2], observations)  # 4. the update
        told = time.perf_counter()

        row = self._record(i, result, returns, report, evaluated)  # 5. bookkeeping
        row.update(rollout_s=rolled - start, update_s=told - rolled,
                   bookkeeping_s=time.perf_counter() - told)  # fmt: skip
        row["wall_s"] = time.perf_counter() - start
        self._commit(row)
        commit_s = time.perf_counter() - start - row["wall_s"]
        self.totals["rollout_s"] += evaluation.rollout_s
        self.totals["transfer_s"] += row["rollout_s"] - evaluation.rollout_s
        retried, self.retries = self.backend.retries - self.retries, self.backend.retries
        if retried:
            print(f"ray: {retried} block(s) of episodes re-run on a new actor after a worker "
                  f"died ({self.retries} this session); the iteration's result is unchanged",
                  file=self.log, flush=True)  # fmt: skip
        self.totals["update_s"] += row["update_s"]
        self.totals["bookkeeping_s"] += row["bookkeeping_s"] + commit_s
        self.iterations_this_session += 1
        self._print(row, row["wall_s"] + commit_s)
        return row

    def _record(self, i, result, returns, report, evaluated) -> dict[str, float]:
        """The progress row of iteration ``i`` (timings aside); updates the best
        policy and the simulated time in the checkpoint."""
        ck, config = self.checkpoint, self.config
        n2, dt = 2 * config.directions, self.control_dt
        ended = result.terminated | result.diverged
        train, ev = slice(0, n2), slice(n2, None)
        eval_return = float(np.mean(returns[ev])) if config.eval_episodes else report["mean_return"]
        if ck.best_return is None or eval_return > ck.best_return:
            ck.best_return, ck.best_iteration = eval_return, i
            ck.best_policy = evaluated.to_json()
        ck.sim_seconds += float(result.lengths.sum()) * dt
        return {
            "iteration": i,
            "mean_return": report["mean_return"],
            "max_return": report["max_return"],
            "eval_return": eval_return,
            "best_eval_return": ck.best_return,
            "mean_length_s": float(result.lengths[train].mean()) * dt,
            "eval_length_s": float(result.lengths[ev].mean()) * dt if config.eval_episodes else 0.0,
            "falls": int(ended[train].sum()),
            "diverged": int(result.diverged.sum()),
            "eval_falls": int(ended[ev].sum()),
            "reward_std": report["reward_std"],
            "step_norm": report["step_norm"],
            "sim_seconds_total": ck.sim_seconds,
        }

    def _commit(self, row: dict[str, float]) -> None:
        """Writes the iteration: progress row, TensorBoard, checkpoint (the commit
        point), policies; an interrupt waits until they are written."""
        with deferred_interrupts():
            self._append_progress(row)
            self.scalars.add(row["iteration"], row)
            self.checkpoint.wall_seconds += row["wall_s"]
            self.run.save(self.checkpoint)
            self._write_policies()

    def _append_progress(self, row: dict[str, float]) -> None:
        buffer = io.StringIO()
        full = {c: row.get(c, float("nan")) for c in PROGRESS_COLUMNS}
        csv.writer(buffer, lineterminator="\n").writerow(
            [repr(v) if isinstance(v, float) else v for v in full.values()]
        )
        with open(self.run / PROGRESS, "a") as f:
            f.write(buffer.getvalue())
            f.flush()
            os.fsync(f.fileno())

    def _print(self, row: dict[str, float], wall_s: float) -> None:
        c = self.config
        done = self.checkpoint.iteration
        per_iteration = sum(self.totals.values()) / max(self.iterations_this_session, 1)
        eta = per_iteration * (c.iterations - done)
        print(
            f"it {done}/{c.iterations} | eta {_duration(eta)}"
            f" | return mean {row['mean_return']:.1f} max {row['max_return']:.1f}"
            f" | eval {row['eval_return']:.1f}"
            f" (best {row['best_eval_return']:.1f}) | len {row['mean_length_s']:.2f} s"
            f" | falls {row['falls']}/{2 * c.directions} | diverged {row['diverged']}"
            f"{f' | retries {self.retries}' if self.retries else ''} | {wall_s:.1f} s",
            file=self.log, flush=True,
        )  # fmt: skip

    def split(self) -> str:
        """Where this session's wall time went: rollouts against ARS and bookkeeping."""
        total = sum(self.totals.values())
        if total <= 0:
            return "time split: no iteration ran"
        parts = [f"{name[:-2]} {seconds:.2f} s ({100 * seconds / total:.2f} %)"
                 for name, seconds in self.totals.items()]  # fmt: skip
        return f"time split over {self.iterations_this_session} iterations: " + ", ".join(parts)
