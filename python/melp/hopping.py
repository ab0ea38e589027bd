"""The hopping world shared by the gymnasium environment and the batched rollouts.

    from melp.hopping import HopOptions, HopWorld

    world = HopWorld(HopOptions(terrain="slope", slope_deg=5.0))
    world.model, world.initial_qpos, world.initial_qvel   # standing Digit
    controller = world.controller(nsim=64)                # melp._core.BatchController

One implementation of everything around the controller: the options and their
checks, the model with its terrain, the standing initial state, the command
schedules of the paper's curriculum, and the per-episode perturbations. Both
:class:`melp.envs.DigitHopEnv` (a batch of one) and
:class:`melp.rollout.BatchRollout` build on it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from melp._core import BatchController
from melp.digit import BASE_BODY, build_spec, standing_state
from melp.digit.controller import controller_config, make_controller
from melp.digit.terrain import TERRAINS, apply_terrain

SCHEDULES = ("constant", "velocity_ramp", "quasi_static_yaw", "velocity_ramp_and_yaw")
"""Command schedules (the paper's training curriculum, section II.D.2):

* ``constant``: the command is held;
* ``velocity_ramp``: heading velocity +0.1 m/s every 5 s, up to 0.2 m/s above its start;
* ``quasi_static_yaw``: heading yaw moves linearly to a new random target within
  ±0.5 rad every 5 s;
* ``velocity_ramp_and_yaw``: both.
"""
UNSTABLE = tuple(
    int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                     mujoco.mjtWarning.mjWARN_BADQACC)
)  # fmt: skip
"""MuJoCo warnings that mean a simulation went unstable (MuJoCo then resets it)."""
RAMP_STEP, RAMP_PERIOD, RAMP_SPAN = 0.1, 5.0, 0.2  # m/s, s, m/s
LAWS = ("melp", "raibert", "slip")
"""Control laws (option ``law``): the MELP phase controller driven by a policy, and
the paper's two hand-tuned baselines, which take no actions: Raibert's hopping
controller and task-space SLIP trajectory tracking (``digit_control::raibert``,
``digit_control::slip_tracking``; their gains are the controller options
``raibert`` and ``slip_tracking``)."""
YAW_AMPLITUDE, YAW_PERIOD = 0.5, 5.0  # rad, s


def _finite_vector(name: str, value: Sequence[float], size: int) -> tuple[float, ...]:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return tuple(float(v) for v in array)


@dataclasses.dataclass(frozen=True)
class HopOptions:
    """Options of the hopping world (see :class:`melp.envs.DigitHopEnv` for each)."""

    model_path: str | None = None
    terrain: str = "flat"
    slope_deg: float = 0.0
    step_height: float = 0.05
    push_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    obs_noise: float = 0.0
    randomize_scales: float = 0.0
    torque_limit_scale: float = 1.0
    max_seconds: float = 15.0
    terrain_seed: int = 0
    controller: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    law: str = "melp"

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> HopOptions:
        """Options by name; an unknown name is a ValueError listing the known ones."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ValueError(f"unknown options {unknown}; known: {known}")
        return cls(**kwargs)

    def __post_init__(self) -> None:
        if self.terrain not in TERRAINS:
            raise ValueError(f"terrain must be one of {TERRAINS}, got {self.terrain!r}")
        set_ = object.__setattr__
        set_(self, "push_force", _finite_vector("push_force", self.push_force, 3))
        for name in ("slope_deg", "step_height", "obs_noise", "randomize_scales",
                     "torque_limit_scale", "max_seconds"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):  # fmt: skip
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if not -45.0 < self.slope_deg < 45.0:
            raise ValueError(f"slope_deg must be in (-45, 45), got {self.slope_deg}")
        if not 0.0 < self.step_height <= 0.5:
            raise ValueError(f"step_height must be in (0, 0.5] m, got {self.step_height}")
        if self.obs_noise < 0.0:
            raise ValueError(f"obs_noise must be >= 0, got {self.obs_noise}")
        if not 0.0 <= self.randomize_scales < 1.0:
            raise ValueError(f"randomize_scales must be in [0, 1), got {self.randomize_scales}")
        if not 0.0 < self.torque_limit_scale <= 1.0:
            raise ValueError(f"torque_limit_scale must be in (0, 1], got {self.torque_limit_scale}")
        if self.max_seconds <= 0.0:
            raise ValueError(f"max_seconds must be > 0, got {self.max_seconds}")
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {self.law!r}")
        if self.controller.get("law", self.law) != self.law:
            raise ValueError("set the control law with the law option, not controller['law']")
        set_(self, "controller", {**controller_config(self.controller), "law": self.law})


def instabilities(data: mujoco.MjData) -> int:
    """How many times MuJoCo found ``data`` unstable so far."""
    return sum(data.warning[w].number for w in UNSTABLE)


class HopWorld:
    """The compiled model, its standing state and the controller's settings."""

    def __init__(self, options: HopOptions):
        self.options = options
        spec = build_spec(options.model_path)
        apply_terrain(spec, options.terrain, options.slope_deg, options.step_height,
                      options.terrain_seed)  # fmt: skip
        self.model: mujoco.MjModel = spec.compile()
        self.initial_qpos, self.initial_qvel = standing_state(self.model)
        control_dt = options.controller["control_dt"]
        self.substeps = max(1, round(control_dt / self.model.opt.timestep))
        if not math.isclose(self.substeps * self.model.opt.timestep, control_dt):
            raise ValueError(
                f"control_dt = {control_dt} s is not a multiple of the model's "
                f"timestep {self.model.opt.timestep} s"
            )
        self.control_dt = control_dt
        self.max_steps = math.ceil(options.max_seconds / control_dt - 1e-9)
        self.base_body = self.model.body(BASE_BODY).id

    def controller(self, nsim: int) -> BatchController:
        return make_controller(self.model, nsim, self.options.controller)

    @staticmethod
    def schedule(command: Sequence[float], schedule: str = "constant", seed: int = 0) -> dict:
        """A command schedule (JSON-ready) from ``(heading velocity m/s, lateral
        velocity m/s, heading yaw rad)`` and one of :data:`SCHEDULES`."""
        vx, vy, yaw = _finite_vector("command", command, 3)
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        ramp = schedule in ("velocity_ramp", "velocity_ramp_and_yaw")
        turn = schedule in ("quasi_static_yaw", "velocity_ramp_and_yaw")
        return {
            "initial": {"heading_velocity": vx, "lateral_velocity": vy, "heading_yaw": yaw},
            "velocity_step": RAMP_STEP if ramp else 0.0,
            "velocity_period": RAMP_PERIOD,
            "velocity_max": vx + RAMP_SPAN,
            "yaw_amplitude": YAW_AMPLITUDE if turn else 0.0,
            "yaw_period": YAW_PERIOD,
            "seed": int(seed) % 2**64,
        }

    @staticmethod
    def episode_seed(rng: np.random.Generator) -> int:
        """The seed of an episode's noise and perturbations, drawn from ``rng``
        (the environment's ``np_random``; a rollout seeded ``s`` uses
        ``gymnasium.utils.seeding.np_random(s)[0]``, as ``env.reset(seed=s)`` does)."""
        return int(rng.integers(2**63))

    def episode_options(self, seed: int) -> dict:
        """The per-episode perturbations (JSON-ready) with their seed."""
        o = self.options
        return {
            "obs_noise": o.obs_noise,
            "randomize_scales": o.randomize_scales,
            "torque_limit_scale": o.torque_limit_scale,
            "seed": int(seed) % 2**64,
        }

    def reset_controller(
        self,
        controller: BatchController,
        sims: Sequence[int],
        qpos: np.ndarray,
        qvel: np.ndarray,
        schedules: Sequence[dict],
        seeds: Sequence[int],
    ) -> dict:
        """Starts episodes of ``sims`` in ``controller``; returns their reports."""
        options = [self.episode_options(s) for s in seeds]
        return controller.reset(list(sims), qpos, qvel, json.dumps(list(schedules)),
                                json.dumps(options))  # fmt: skip

    def push(self, xfrc_applied: np.ndarray, in_stance: np.ndarray) -> None:
        """Writes the push force on the base of the simulations in stance
        (``xfrc_applied``: (n, nbody, 6); ``in_stance``: (n,) bool)."""
        xfrc_applied[:, self.base_body, :3] = np.where(
            in_stance[:, None], np.asarray(self.options.push_force), 0.0
        )
