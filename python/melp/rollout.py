"""Batched closed-loop rollouts: B policies on B simulations at once.

    from melp.rollout import BatchRollout

    rollout = BatchRollout(nsim=64)                    # HopOptions as keywords
    result = rollout.run(weights)                      # weights: (64, 14, 14)
    result.returns, result.lengths, result.diverged    # (64,) each

Each control step is one call into the Rust core — observation, policy,
phase logic, SLIP re-planning, inverse kinematics and PD for every
simulation, in parallel — and one ``mujoco.batch.Batch.step`` of the
simulations still running. Episodes end independently. The single
environment ``melp/DigitHop-v0`` is the same code with a batch of one and
gives the same observations and rewards for the same seed and policy.

Rules that matter:

* ``weights[b]`` is the 14 × 14 matrix of simulation ``b``'s policy, applied
  to ``(observation - mean) / std`` (ARS V2's normalizer; identity by default).
* ``BatchRollout(nsim, law="raibert")`` or ``law="slip"`` runs a hand-tuned
  baseline of the paper's Table I instead (``melp.hopping.LAWS``): then
  ``run(weights=None, ...)``; weights given are a ValueError.
* ``commands`` (B, 3) are (heading velocity m/s, lateral velocity m/s,
  heading yaw rad) per simulation; ``seeds[b]`` seeds simulation ``b`` as
  ``env.reset(seed=seeds[b])`` seeds the environment (default ``0..B-1``).
* A simulation that goes unstable ends its episode with ``diverged`` set;
  the others run on.
* ``log=True`` returns per-step arrays (T, B, ...) of observations, actions
  are not logged (they are ``W s``), rewards, flight flags and base positions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np
from gymnasium.utils import seeding

from melp.hopping import UNSTABLE, HopOptions, HopWorld


@dataclasses.dataclass
class RolloutResult:
    """Returns (B,), episode lengths in control steps (B,), flags (B,) and logs."""

    returns: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray
    diverged: np.ndarray
    touchdowns: np.ndarray
    observations_seen: np.ndarray
    """Every observation visited, (n, 14): for ARS V2's normalizer."""
    logs: dict[str, np.ndarray] | None = None


class BatchRollout:
    """``nsim`` hopping simulations on ``mujoco.batch`` with the Rust controller."""

    def __init__(self, nsim: int, nthread: int = 0, **options):
        if not isinstance(nsim, int) or nsim < 1:
            raise ValueError(f"nsim must be a positive integer, got {nsim!r}")
        self.world = HopWorld(HopOptions.from_kwargs(**options))
        self.nsim = nsim
        self.batch = mujoco.batch.Batch(self.world.model, nsim, nthread)
        self.controller = self.world.controller(nsim)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._xfrc = self.batch.bind("xfrc_applied")

    def run(
        self,
        weights: np.ndarray | None = None,
        mean: np.ndarray | None = None,
        std: np.ndarray | None = None,
        commands: np.ndarray | Sequence[Sequence[float]] | None = None,
        schedule: str = "constant",
        seeds: Sequence[int] | None = None,
        log: bool = False,
        max_steps: int | None = None,
    ) -> RolloutResult:
        """Runs one episode per simulation to its end (or ``max_steps`` control steps)."""
        n, world = self.nsim, self.world
        if world.options.law != "melp":
            if weights is not None:
                raise ValueError(f"law {world.options.law!r} is a hand-tuned baseline: "
                                 "it takes no weights (pass weights=None)")  # fmt: skip
        else:
            weights = np.asarray(weights, dtype=np.float64)
            if weights.shape != (n, 14, 14):
                raise ValueError(f"weights must have shape ({n}, 14, 14), got {weights.shape}")
            if not np.all(np.isfinite(weights)):
                raise ValueError("weights must be finite")
        commands = np.zeros((n, 3)) if commands is None else np.asarray(commands, float)
        if commands.shape != (n, 3):
            raise ValueError(f"commands must have shape ({n}, 3), got {commands.shape}")
        seeds = list(range(n)) if seeds is None else [int(s) for s in seeds]
        if len(seeds) != n:
            raise ValueError(f"seeds must have {n} entries, got {len(seeds)}")
        seeds = [world.episode_seed(seeding.np_random(s)[0]) for s in seeds]
        steps = world.max_steps if max_steps is None else int(max_steps)
        if steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")

        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[:] = world.initial_qpos
        self._qvel[:] = world.initial_qvel
        self._xfrc[:] = 0.0
        schedules = [world.schedule(c, schedule, s) for c, s in zip(commands, seeds, strict=True)]
        report = world.reset_controller(self.controller, range(n), self._qpos, self._qvel,
                                        schedules, seeds)  # fmt: skip
        # The first action, from the first observation, without a reward.
        _, ctrl = self._control(weights, mean, std)

        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        running = ~report["terminated"]  # the controller's flags are sticky
        seen = [report["observation"]]
        logs = {"observation": [], "reward": [], "flight": [], "base_position": []} if log else None
        for _ in range(steps):
            ids = np.flatnonzero(running)
            if ids.size == 0:
                break
            self._ctrl[ids] = ctrl[ids]
            world.push(self._xfrc, running & ~report["flight"])
            unstable = self._step(ids)
            qpos = self._qpos.copy()
            qpos[unstable] = np.nan
            report, ctrl = self._control(weights, mean, std, qpos)
            returns[running] += report["reward"][running]
            lengths[running] += 1
            seen.append(report["observation"][running])
            running = ~report["terminated"]
            if logs is not None:
                logs["observation"].append(report["observation"])
                logs["reward"].append(report["reward"])
                logs["flight"].append(report["flight"])
                logs["base_position"].append(self._qpos[:, :3].copy())
        return RolloutResult(
            returns=returns,
            lengths=lengths,
            terminated=report["terminated"].copy(),
            diverged=report["diverged"].copy(),
            touchdowns=report["touchdowns"].astype(np.int64),
            observations_seen=np.concatenate(seen),
            logs=None if logs is None else {k: np.stack(v) for k, v in logs.items()},
        )

    def _control(self, weights, mean, std, qpos: np.ndarray | None = None):
        """``(reports, ctrl)`` of the law in force: the policies ``weights`` (MELP) or
        the baseline; with ``qpos``, the controller first observes that state (else
        ``reports`` is None)."""
        controller, melp = self.controller, self.world.options.law == "melp"
        if qpos is None:
            return None, controller.act_policy(weights, mean, std) if melp else controller.act_law()
        if melp:
            return controller.step_policy(qpos, self._qvel, weights, mean, std)
        return controller.step_law(qpos, self._qvel)

    def _step(self, ids: np.ndarray) -> np.ndarray:
        """Steps the simulations ``ids``; returns a (nsim,) mask of those that
        MuJoCo found unstable (they are reported as diverged)."""
        unstable = np.zeros(self.nsim, dtype=bool)
        counts = self.batch.warning[:, UNSTABLE, 0]  # (nsim, 3) warning counts
        before = counts.sum(axis=1)
        try:
            self.batch.step(ids, nstep=self.world.substeps)
        except mujoco.batch.SimulationError as error:
            unstable[error.ids] = True
        unstable |= self.batch.warning[:, UNSTABLE, 0].sum(axis=1) > before
        return unstable
