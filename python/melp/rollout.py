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
* ``commands`` (B, 3) are (heading velocity m/s, lateral velocity m/s,
  heading yaw rad) per simulation; ``seeds[b]`` seeds simulation ``b`` as
  ``env.reset(seed=seeds[b])`` seeds the environment (default ``0..B-1``).
* A simulation that goes unstable ends its episode with ``diverged`` set;
  the others run on.
* ``log=True`` returns per-step arrays (T, B, ...) of observations, actions
  are not logged (they are ``W s``), rewards, flight flags and base positions,
  and of ``time`` (s), ``qpos``, ``qvel``, ``command`` (the held command) and
  ``phase`` (1 flight, 0 stance: the controller's phase).
* ``on_step(report, stepped)``, if given, is called after every control step
  with the controller's report and the (B,) mask of the simulations stepped;
  it may read ``rollout.batch`` bindings (how ``melp.eval`` measures).
* ``initial_qvel`` (B, nv) replaces the standing state's zero velocity.
* The option ``actuation_delay`` holds each control output back that long.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Sequence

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
        weights: np.ndarray,
        mean: np.ndarray | None = None,
        std: np.ndarray | None = None,
        commands: np.ndarray | Sequence[Sequence[float]] | None = None,
        schedule: str = "constant",
        seeds: Sequence[int] | None = None,
        log: bool = False,
        max_steps: int | None = None,
        on_step: Callable[[dict, np.ndarray], None] | None = None,
        initial_qvel: np.ndarray | None = None,
    ) -> RolloutResult:
        """Runs one episode per simulation to its end (or ``max_steps`` control steps)."""
        n, world = self.nsim, self.world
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
        if initial_qvel is not None:
            initial_qvel = np.asarray(initial_qvel, dtype=np.float64)
            if initial_qvel.shape != self._qvel.shape or not np.all(np.isfinite(initial_qvel)):
                raise ValueError(f"initial_qvel must be finite with shape {self._qvel.shape}")

        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[:] = world.initial_qpos
        self._qvel[:] = world.initial_qvel if initial_qvel is None else initial_qvel
        self._xfrc[:] = 0.0
        schedules = [world.schedule(c, schedule, s) for c, s in zip(commands, seeds, strict=True)]
        report = world.reset_controller(self.controller, range(n), self._qpos, self._qvel,
                                        schedules, seeds)  # fmt: skip
        # The first action, from the first observation, without a reward.
        ctrl = self.controller.act_policy(weights, mean, std)

        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        running = ~report["terminated"]  # the controller's flags are sticky
        seen = [report["observation"]]
        log_keys = ("observation", "reward", "flight", "base_position", "time", "qpos", "qvel",
                    "command", "phase")  # fmt: skip
        logs = {k: [] for k in log_keys} if log else None
        pending = deque([ctrl] * (world.delay_steps + 1), maxlen=world.delay_steps + 1)
        for _ in range(steps):
            ids = np.flatnonzero(running)
            if ids.size == 0:
                break
            self._ctrl[ids] = pending[0][ids]
            world.push(self._xfrc, running & ~report["flight"])
            unstable = self._step(ids)
            qpos = self._qpos.copy()
            qpos[unstable] = np.nan
            report, ctrl = self.controller.step_policy(qpos, self._qvel, weights, mean, std)
            pending.append(ctrl.copy())
            if on_step is not None:
                on_step(report, running)
            returns[running] += report["reward"][running]
            lengths[running] += 1
            seen.append(report["observation"][running])
            running = ~report["terminated"]
            if logs is not None:
                logs["observation"].append(report["observation"])
                logs["reward"].append(report["reward"])
                logs["flight"].append(report["flight"])
                logs["base_position"].append(self._qpos[:, :3].copy())
                logs["time"].append(report["time"].copy())
                logs["qpos"].append(self._qpos.copy())
                logs["qvel"].append(self._qvel.copy())
                logs["command"].append(report["command"].copy())
                logs["phase"].append(report["flight"].astype(np.int8))
        return RolloutResult(
            returns=returns,
            lengths=lengths,
            terminated=report["terminated"].copy(),
            diverged=report["diverged"].copy(),
            touchdowns=report["touchdowns"].astype(np.int64),
            observations_seen=np.concatenate(seen),
            logs=None if logs is None else {k: np.stack(v) for k, v in logs.items()},
        )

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
