"""Batched closed-loop rollouts: B policies on B simulations at once.

    from melp.rollout import BatchRollout

    rollout = BatchRollout(nsim=64)                    # HopOptions as keywords
    result = rollout.run(weights)                      # weights: (64, 14, 14)
    result.returns, result.lengths, result.diverged    # (64,) each

Each control step is one call into the Rust core — observation, policy,
phase logic, SLIP re-planning, inverse kinematics and PD for every
simulation, in parallel — and one ``mujoco.batch.Batch.step`` of the
simulations still running. Episodes end independently. The single
environment ``melp/DigitHop-v0`` runs the same step loop
(:class:`melp.hopping.HopLoop`) with a batch of one and gives the same
observations and rewards for the same seed and policy.

Rules that matter:

* ``weights[b]`` is the 14 × 14 matrix of simulation ``b``'s policy, applied
  to ``(observation - mean) / std`` (ARS V2's normalizer; identity by default).
* ``BatchRollout(nsim, law="raibert")`` or ``law="slip"`` runs a hand-tuned
  baseline of the paper's Table I instead (``melp.hopping.LAWS``): then
  ``run(weights=None, ...)``; weights given are a ValueError.
* ``commands`` (B, 3) are (heading velocity m/s, lateral velocity m/s,
  heading yaw rad) per simulation; ``seeds[b]`` seeds simulation ``b`` as
  ``env.reset(seed=seeds[b])`` seeds the environment (default ``0..B-1``).
* A simulation that goes unstable (any MuJoCo instability warning, bad
  controls included) ends its episode with ``diverged`` set; the others run on.
* ``log=True`` returns per-step arrays (T, B, ...) of observations, actions
  are not logged (they are ``W s``), rewards, flight flags and base positions,
  and of ``time`` (s), ``qpos``, ``qvel``, ``command`` (the held command) and
  ``phase`` (1 flight, 0 stance: the controller's phase), ``airborne`` (the
  phase machine's estimate that the feet are off the ground: its flight from
  the moment the soles clear it, a few ms after the law's liftoff;
  ``airborne_sole_speed``), and ``foot_contact``
  (T, B, 2): whether each sole touches the ground, from MuJoCo's collision
  detection at the logged state (:mod:`melp.digit.contacts`).
* ``on_step(report, stepped)``, if given, is called after every control step
  with the controller's report and the (B,) mask of the simulations stepped;
  it may read ``rollout.batch`` bindings (how ``melp.eval`` measures).
* ``schedule`` is one name of ``melp.hopping.SCHEDULES`` for every simulation,
  or one per simulation.
* ``initial_qvel`` (B, nv) replaces the standing state's zero velocity;
  ``torque_limit_scales`` (B,) and ``pushes`` (B, 3) (N, world frame, on the
  base in every stance) replace the options' ``torque_limit_scale`` and
  ``push_force``, per simulation; ``mass_scales`` (B,) multiply simulation
  ``b``'s every body mass and inertia (the option ``mass_scale`` does it to all,
  the same to rounding), while the controller keeps the nominal model;
  ``slopes_deg`` (B,) tilt simulation ``b``'s floor plane to a slope (deg,
  positive uphill along +x; the terrain ``slope`` does it to all) and start it
  from that slope's standing state, on the ``flat`` and ``slope`` terrains.
* The option ``actuation_delay`` holds each control output back that long.
* Sizes are bounded before anything is allocated: ``nsim`` <=
  ``melp._core.MAX_NSIM``, ``max_steps`` <= the episode's length, and
  ``nsim × steps`` <= :data:`MAX_ROWS` (the observations kept for the normalizer).
* One rollout runs at a time: ``run`` from several threads at once is
  serialized (each call gets its own correct result).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Sequence

import numpy as np
from gymnasium.utils import seeding

from melp.digit.contacts import FootContacts
from melp.hopping import BatchSimulations, HopLoop, HopOptions, HopWorld

MAX_ROWS = 20_000_000
"""Most (simulation, step) rows one ``run`` may keep (``observations_seen``: 14
floats each, about 2.2 GB at the bound)."""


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


def _floats(name: str, value: object) -> np.ndarray:
    """``value`` as a float64 array; anything else is a ValueError naming ``name``."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r:.80}") from None


def _seed(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be non-negative integers, got {value!r}")
    return int(value)


class BatchRollout:
    """``nsim`` hopping simulations on ``mujoco.batch`` with the Rust controller."""

    def __init__(self, nsim: int, nthread: int = 0, **options):
        self.world = HopWorld(HopOptions.from_kwargs(**options))
        self.controller = self.world.controller(nsim)  # checks nsim first
        self.nsim = self.controller.nsim
        if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) \
                or not 0 <= nthread <= 1024:  # fmt: skip
            raise ValueError(f"nthread must be an integer in [0, 1024], got {nthread!r}")
        self.simulations = BatchSimulations(self.world.model, self.nsim, int(nthread))
        self.batch = self.simulations.batch
        self.loop = HopLoop(self.world, self.simulations, self.controller)
        self._lock = threading.Lock()

    def run(
        self,
        weights: np.ndarray | None = None,
        mean: np.ndarray | None = None,
        std: np.ndarray | None = None,
        commands: np.ndarray | Sequence[Sequence[float]] | None = None,
        schedule: str | Sequence[str] = "constant",
        seeds: Sequence[int] | None = None,
        log: bool = False,
        max_steps: int | None = None,
        on_step: Callable[[dict, np.ndarray], None] | None = None,
        initial_qvel: np.ndarray | None = None,
        torque_limit_scales: Sequence[float] | None = None,
        pushes: np.ndarray | Sequence[Sequence[float]] | None = None,
        mass_scales: Sequence[float] | None = None,
        slopes_deg: Sequence[float] | None = None,
    ) -> RolloutResult:
        """Runs one episode per simulation to its end (or ``max_steps`` control steps)."""
        n, world = self.nsim, self.world
        if world.options.law != "melp":
            if weights is not None:
                raise ValueError(f"law {world.options.law!r} is a hand-tuned baseline: "
                                 "it takes no weights (pass weights=None)")  # fmt: skip
        else:
            weights = _floats("weights", weights)
            if weights.shape != (n, 14, 14):
                raise ValueError(f"weights must have shape ({n}, 14, 14), got {weights.shape}")
            if not np.all(np.isfinite(weights)):
                raise ValueError("weights must be finite")
        commands = np.zeros((n, 3)) if commands is None else _floats("commands", commands)
        if commands.shape != (n, 3):
            raise ValueError(f"commands must have shape ({n}, 3), got {commands.shape}")
        seeds = list(range(n)) if seeds is None else [_seed("seeds", s) for s in seeds]
        if len(seeds) != n:
            raise ValueError(f"seeds must have {n} entries, got {len(seeds)}")
        if max_steps is None:
            steps = world.max_steps
        elif isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)):
            raise ValueError(f"max_steps must be an integer, got {max_steps!r}")
        elif not 1 <= max_steps <= world.max_steps:
            raise ValueError(
                f"max_steps must be >= 1 and at most the episode's {world.max_steps} "
                f"steps (max_seconds / control_dt), got {max_steps}"
            )
        else:
            steps = int(max_steps)
        if n * (steps + 1) > MAX_ROWS:
            raise ValueError(
                f"nsim × max_steps = {n} × {steps} exceeds {MAX_ROWS} rows; "
                "run fewer simulations or shorter episodes"
            )
        if initial_qvel is not None:
            initial_qvel = np.asarray(initial_qvel, dtype=np.float64)
            shape = (n, world.model.nv)
            if initial_qvel.shape != shape or not np.all(np.isfinite(initial_qvel)):
                raise ValueError(f"initial_qvel must be finite with shape {shape}")
        if not isinstance(schedule, (str, Sequence)):
            raise ValueError(f"schedule must be a name or {n} names, got {schedule!r:.80}")
        names = [schedule] * n if isinstance(schedule, str) else list(schedule)
        if len(names) != n:
            raise ValueError(f"schedule must be a name or {n} names, got {len(names)}")
        if torque_limit_scales is not None:
            torque_limit_scales = _floats("torque_limit_scales", torque_limit_scales)
            if torque_limit_scales.shape != (n,):
                raise ValueError(f"torque_limit_scales must have shape ({n},), "
                                 f"got {torque_limit_scales.shape}")  # fmt: skip
            torque_limit_scales = torque_limit_scales.tolist()
        if pushes is not None:
            pushes = _floats("pushes", pushes)
            if pushes.shape != (n, 3) or not np.all(np.isfinite(pushes)):
                raise ValueError(f"pushes must be finite with shape ({n}, 3), got {pushes.shape}")
        if mass_scales is not None:
            mass_scales = _floats("mass_scales", mass_scales)
            positive = np.all(np.isfinite(mass_scales) & (mass_scales > 0))
            if mass_scales.shape != (n,) or not positive:
                raise ValueError(f"mass_scales must be {n} finite numbers > 0, "
                                 f"got shape {mass_scales.shape}")  # fmt: skip
        initial_qpos = None
        if slopes_deg is not None:
            slopes_deg = _floats("slopes_deg", slopes_deg)
            if slopes_deg.shape != (n,) or not np.all(np.abs(slopes_deg) < 45.0):
                raise ValueError(f"slopes_deg must be {n} finite numbers in (-45, 45) deg, "
                                 f"got shape {slopes_deg.shape}")  # fmt: skip
            if world.options.terrain not in ("flat", "slope"):
                raise ValueError("slopes_deg tilts the floor plane: it needs the terrain "
                                 f"flat or slope, not {world.options.terrain!r}")  # fmt: skip
            initial_qpos = np.array([world.standing_on_slope(s) for s in slopes_deg])
        seeds = [world.episode_seed(seeding.np_random(s)[0]) for s in seeds]
        schedules = [world.schedule(c, name, s)
                     for c, name, s in zip(commands, names, seeds, strict=True)]  # fmt: skip
        episode = (seeds, initial_qvel, torque_limit_scales, pushes, initial_qpos)
        with self._lock:
            self.simulations.set_models(mass_scales, slopes_deg)
            return self._run(weights, mean, std, schedules, episode, log, steps, on_step)

    def _run(self, weights, mean, std, schedules, episode, log, steps, on_step) -> RolloutResult:
        n, loop = self.nsim, self.loop
        report = loop.reset(schedules, *episode)
        # The first action, from the first observation, without a reward.
        policy = None if loop.acts_alone else (weights, mean, std)
        ctrl = loop.first_controls(policy)

        returns = np.zeros(n)
        lengths = np.zeros(n, dtype=np.int64)
        seen = [report["observation"]]
        log_keys = ("observation", "reward", "flight", "airborne", "base_position", "time", "qpos",
                    "qvel", "command", "phase")  # fmt: skip
        logs = {k: [] for k in log_keys} if log else None
        if logs is not None:  # the soles' contacts, for melp.digit.contacts.phase_agreement
            feet, logs["foot_contact"] = FootContacts(self.world.model), []
        for _ in range(steps):
            running = ~report["terminated"]  # the controller's flags are sticky
            if not running.any():
                break
            report, ctrl = loop.step(ctrl, policy)
            if on_step is not None:
                on_step(report, running)
            returns[running] += report["reward"][running]
            lengths[running] += 1
            seen.append(report["observation"][running])
            if logs is not None:
                logs["observation"].append(report["observation"])
                logs["reward"].append(report["reward"])
                logs["flight"].append(report["flight"])
                logs["airborne"].append(report["airborne"])
                qpos = self.simulations.qpos
                logs["base_position"].append(qpos[:, :3].copy())
                logs["time"].append(report["time"].copy())
                logs["qpos"].append(qpos.copy())
                logs["qvel"].append(self.simulations.qvel.copy())
                logs["command"].append(report["command"].copy())
                logs["phase"].append(report["flight"].astype(np.int8))
                logs["foot_contact"].append(feet.flags(qpos))
        return RolloutResult(
            returns=returns,
            lengths=lengths,
            terminated=report["terminated"].copy(),
            diverged=report["diverged"].copy(),
            touchdowns=report["touchdowns"].astype(np.int64),
            observations_seen=np.concatenate(seen),
            logs=None if logs is None else {k: np.stack(v) for k, v in logs.items()},
        )
