"""The hopping world shared by the gymnasium environment and the batched rollouts.

    from melp.hopping import BatchSimulations, HopLoop, HopOptions, HopWorld

    world = HopWorld(HopOptions(terrain="slope", slope_deg=5.0))
    world.model, world.initial_qpos, world.initial_qvel   # standing Digit
    controller = world.controller(nsim=64)                # melp._core.BatchController

    loop = HopLoop(world, BatchSimulations(world.model, 64), world.controller(64))
    report = loop.reset(schedules, seeds)                 # first observations
    report, ctrl = loop.step(ctrl, policy=(weights, None, None))

One implementation of everything around the controller: the options and their
checks, the model with its terrain, the standing initial state, the command
schedules of the paper's curriculum, the per-episode perturbations, and the
closed loop itself (:class:`HopLoop`: controls in, physics, instability
detection, the controller's observation). Both :class:`melp.envs.DigitHopEnv`
(one ``MjData``, :class:`SingleSimulation`) and
:class:`melp.rollout.BatchRollout` (``mujoco.batch``, :class:`BatchSimulations`)
build on it.

Rules that matter:

* The controller's constants and the per-episode options are checked by the
  Rust core (``melp._core.controller_config``, ``check_episode_options``), the
  one place of those checks; this module checks only what the core does not
  know (terrain, model path, push force, episode length).
* Any MuJoCo instability warning (:data:`UNSTABLE`, bad ``CTRL`` included)
  during a control period ends that simulation's episode as diverged: the
  mask travels to the controller explicitly (``observe(..., diverged=mask)``).
* Sizes are bounded: ``max_seconds`` <= :data:`MAX_EPISODE_SECONDS`, physics
  steps per control period <= :data:`MAX_SUBSTEPS`, ``control_dt`` <=
  ``melp._core.MAX_CONTROL_DT``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import mujoco
import mujoco.batch
import numpy as np

from melp._core import BatchController, check_episode_options
from melp.digit import BASE_BODY, FLOOR_GEOM, build_spec, standing_state
from melp.digit.controller import controller_config, make_controller
from melp.digit.terrain import TERRAINS, apply_terrain, slope_quat

SCHEDULES = (
    "constant",
    "velocity_ramp",
    "quasi_static_yaw",
    "velocity_ramp_and_yaw",
    "quasi_static_turn",
)
"""Command schedules (the paper's training curriculum, section II.D.2):

* ``constant``: the command is held;
* ``velocity_ramp``: heading velocity +0.1 m/s every 5 s, up to 0.2 m/s above its start;
* ``quasi_static_yaw``: heading yaw moves linearly to a new random target within
  ±0.5 rad every 5 s;
* ``velocity_ramp_and_yaw``: both;
* ``quasi_static_turn``: heading yaw turns steadily by 90° (to the left) over the
  first 20 s, then holds (the issue's "quasi-static 0 → 90° turn").
"""
UNSTABLE = tuple(
    int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                     mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)
)  # fmt: skip
"""MuJoCo warnings that mean a simulation went unstable: a bad position, velocity or
acceleration (MuJoCo then resets the simulation), or "Nan, Inf or huge value in
CTRL" (MuJoCo then zeroes the controls). Each ends the episode as diverged."""
MAX_EPISODE_SECONDS = 3600.0
"""Longest episode (s)."""
MAX_SUBSTEPS = 1000
"""Most physics steps per control period (``control_dt`` over the model's timestep)."""
RAMP_STEP, RAMP_PERIOD, RAMP_SPAN = 0.1, 5.0, 0.2  # m/s, s, m/s
LAWS = ("melp", "raibert", "slip")
"""Control laws (option ``law``): the MELP phase controller driven by a policy, and
the paper's two hand-tuned baselines, which take no actions: Raibert's hopping
controller and task-space SLIP trajectory tracking (``digit_control::raibert``,
``digit_control::slip_tracking``; their gains are the controller options
``raibert`` and ``slip_tracking``)."""
YAW_AMPLITUDE, YAW_PERIOD = 0.5, 5.0  # rad, s
TURN_ANGLE, TURN_TIME = math.pi / 2, 20.0  # rad, s


def _vector(
    name: str, value: Sequence[float], size: int, finite: bool = False
) -> tuple[float, ...]:
    what = f"{size} finite numbers" if finite else f"{size} numbers"
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None
    if array.shape != (size,) or (finite and not np.all(np.isfinite(array))):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return tuple(float(v) for v in array)


def _finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float (not a bool; an int too large
    for a float is not finite)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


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
    # Transfer perturbations (melp.eval's transfer rows); the defaults change nothing.
    timestep: float | None = None
    """Physics timestep (s); None: the model's (0.5 ms). Must divide the control step."""
    mass_scale: float = 1.0
    """Every body's mass and inertia × this; the controller keeps the nominal model."""
    floor_friction: float | None = None
    """Sliding friction of the floor (and terrain); None: the model's (0.7)."""
    actuation_delay: float = 0.0
    """Delay (s) from the controller's output to the motors; a multiple of the control step."""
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
        set_(self, "push_force", _vector("push_force", self.push_force, 3, finite=True))
        for name in ("slope_deg", "step_height", "max_seconds"):
            value = getattr(self, name)
            if not _finite_number(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if not -45.0 < self.slope_deg < 45.0:
            raise ValueError(f"slope_deg must be in (-45, 45), got {self.slope_deg}")
        if not 0.0 < self.step_height <= 0.5:
            raise ValueError(f"step_height must be in (0, 0.5] m, got {self.step_height}")
        if not 0.0 < self.max_seconds <= MAX_EPISODE_SECONDS:
            raise ValueError(
                f"max_seconds must be in (0, {MAX_EPISODE_SECONDS}] s, got {self.max_seconds}"
            )
        if not isinstance(self.controller, Mapping):
            raise ValueError(f"controller must be a dict of options, got {self.controller!r}")
        check_episode_options(self._episode_options(seed=0), "HopOptions")
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {self.law!r}")
        if self.controller.get("law", self.law) != self.law:
            raise ValueError("set the control law with the law option, not controller['law']")
        set_(self, "controller", controller_config({**self.controller, "law": self.law}))
        _check_transfer(self)

    def _episode_options(self, seed: int) -> dict:
        """The per-episode perturbations, as the controller takes them."""
        return {
            "obs_noise": self.obs_noise,
            "randomize_scales": self.randomize_scales,
            "torque_limit_scale": self.torque_limit_scale,
            "seed": int(seed) % 2**64,
        }


def _check_transfer(o: HopOptions) -> None:
    """Checks the transfer perturbations of ``o`` (ValueError naming the option)."""
    for name in ("timestep", "mass_scale", "floor_friction", "actuation_delay"):
        value = getattr(o, name)
        if value is None and name in ("timestep", "floor_friction"):
            continue
        if not _finite_number(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        if name == "actuation_delay" and value < 0.0:
            raise ValueError(f"actuation_delay must be >= 0 s, got {value}")
        if name != "actuation_delay" and value <= 0.0:
            raise ValueError(f"{name} must be > 0, got {value}")


def apply_transfer(spec: mujoco.MjSpec, o: HopOptions) -> mujoco.MjSpec:
    """Edits the physics perturbations of ``o`` into ``spec`` (before the terrain,
    which copies the floor's friction); returns ``spec``."""
    if o.timestep is not None:
        spec.option.timestep = o.timestep
    if o.mass_scale != 1.0:
        for body in spec.bodies[1:]:  # not the world
            body.mass *= o.mass_scale
            body.fullinertia = [v * o.mass_scale for v in body.fullinertia]
            body.inertia = [v * o.mass_scale for v in body.inertia]
    if o.floor_friction is not None:
        for geom in spec.geoms:
            if geom.name == FLOOR_GEOM:
                geom.friction = (o.floor_friction, *geom.friction[1:])
    return spec


MAX_SLOPES_KEPT = 256
"""The standing states on slopes :meth:`HopWorld.standing_on_slope` keeps (a few ms each)."""


class HopWorld:
    """The compiled model, its standing state and the controller's settings."""

    def __init__(self, options: HopOptions):
        self.options = options
        spec = build_spec(options.model_path)
        apply_transfer(spec, options)
        apply_terrain(spec, options.terrain, options.slope_deg, options.step_height,
                      options.terrain_seed)  # fmt: skip
        self.model: mujoco.MjModel = spec.compile()
        # The controller is built for the nominal robot, whatever the transfer row.
        self._controller_model = self.model if options.mass_scale == 1.0 else \
            HopWorld(dataclasses.replace(options, mass_scale=1.0)).model  # fmt: skip
        self.initial_qpos, self.initial_qvel = standing_state(self.model)
        control_dt = options.controller["control_dt"]
        self.substeps = max(1, round(control_dt / self.model.opt.timestep))
        if self.substeps > MAX_SUBSTEPS:
            raise ValueError(
                f"control_dt = {control_dt} s is {self.substeps} timesteps of the model "
                f"({self.model.opt.timestep} s); at most {MAX_SUBSTEPS} are allowed"
            )
        if not math.isclose(self.substeps * self.model.opt.timestep, control_dt):
            raise ValueError(
                f"control_dt = {control_dt} s is not a multiple of the model's "
                f"timestep {self.model.opt.timestep} s"
            )
        self.control_dt = control_dt
        self.max_steps = math.ceil(options.max_seconds / control_dt - 1e-9)
        self.delay_steps = round(options.actuation_delay / control_dt)
        if not math.isclose(self.delay_steps * control_dt, options.actuation_delay, abs_tol=1e-12):
            raise ValueError(
                f"actuation_delay = {options.actuation_delay} s is not a multiple of the "
                f"control step {control_dt} s"
            )
        self.base_body = self.model.body(BASE_BODY).id
        self._standing_on_slope: dict[float, np.ndarray] = {}

    def standing_on_slope(self, slope_deg: float) -> np.ndarray:
        """The standing ``qpos`` of :func:`melp.digit.standing_state` with the floor
        plane tilted to ``slope_deg`` (deg, positive uphill along +x; the flat and
        slope terrains' floor), as :class:`BatchSimulations` ``set_models`` tilts it."""
        slope_deg = float(slope_deg)
        if slope_deg not in self._standing_on_slope:
            if len(self._standing_on_slope) >= MAX_SLOPES_KEPT:  # training draws new ones
                self._standing_on_slope.clear()
            model = copy.copy(self.model)
            model.geom_quat[model.geom(FLOOR_GEOM).id] = slope_quat(slope_deg)
            mujoco.mj_setConst(model, mujoco.MjData(model))  # the static floor's pose
            self._standing_on_slope[slope_deg] = standing_state(model)[0]
        return self._standing_on_slope[slope_deg]

    def initial_qvels(self, base_velocities: Sequence[Sequence[float]]) -> np.ndarray:
        """The standing state's ``qvel`` for each simulation, (n, nv), with that
        simulation's horizontal base velocity ``base_velocities[b]`` (vx, vy, m/s,
        world frame) added: how training episodes and evaluation trials start moving."""
        velocities = np.asarray(base_velocities, dtype=np.float64)
        if velocities.ndim != 2 or velocities.shape[1] != 2 or not np.all(np.isfinite(velocities)):
            raise ValueError(
                f"base_velocities must be finite with shape (n, 2), got shape {velocities.shape}"
            )
        qvel = np.repeat(self.initial_qvel[None], len(velocities), axis=0)
        qvel[:, :2] += velocities
        return qvel

    def controller(self, nsim: int) -> BatchController:
        return make_controller(self._controller_model, nsim, self.options.controller)

    @staticmethod
    def schedule(command: Sequence[float], schedule: str = "constant", seed: int = 0) -> dict:
        """A command schedule (the controller's ``CommandSchedule`` as a dict) from
        ``(heading velocity m/s, lateral velocity m/s, heading yaw rad)`` and one of
        :data:`SCHEDULES`; the controller checks the values when it starts the episode."""
        vx, vy, yaw = _vector("command", command, 3)
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        ramp = schedule in ("velocity_ramp", "velocity_ramp_and_yaw")
        wander = schedule in ("quasi_static_yaw", "velocity_ramp_and_yaw")
        turn = schedule == "quasi_static_turn"
        return {
            "initial": {"heading_velocity": vx, "lateral_velocity": vy, "heading_yaw": yaw},
            "velocity_step": RAMP_STEP if ramp else 0.0,
            "velocity_period": RAMP_PERIOD,
            "velocity_max": vx + RAMP_SPAN,
            "yaw_amplitude": YAW_AMPLITUDE if wander else 0.0,
            "yaw_period": YAW_PERIOD,
            "yaw_turn": TURN_ANGLE if turn else 0.0,
            "yaw_turn_time": TURN_TIME,
            "seed": int(seed) % 2**64,
        }

    @staticmethod
    def episode_seed(rng: np.random.Generator) -> int:
        """The seed of an episode's noise and perturbations, drawn from ``rng``
        (the environment's ``np_random``; a rollout seeded ``s`` uses
        ``gymnasium.utils.seeding.np_random(s)[0]``, as ``env.reset(seed=s)`` does)."""
        return int(rng.integers(2**63))

    def episode_options(self, seed: int, torque_limit_scale: float | None = None) -> dict:
        """The per-episode perturbations (the controller's ``EpisodeOptions`` as a
        dict) with their seed, and ``torque_limit_scale`` in place of the option's
        if given."""
        options = self.options._episode_options(seed)
        if torque_limit_scale is not None:
            options["torque_limit_scale"] = torque_limit_scale
        return options

    def reset_controller(
        self,
        controller: BatchController,
        sims: Sequence[int],
        qpos: np.ndarray,
        qvel: np.ndarray,
        schedules: Sequence[dict],
        seeds: Sequence[int],
        torque_limit_scales: Sequence[float] | None = None,
    ) -> dict:
        """Starts episodes of ``sims`` in ``controller``, each with its torque limit
        scale if given (else the option's); returns their reports."""
        scales = [None] * len(seeds) if torque_limit_scales is None else torque_limit_scales
        options = [self.episode_options(s, t) for s, t in zip(seeds, scales, strict=True)]
        return controller.reset(list(sims), qpos, qvel, list(schedules), options)

    def push(
        self, xfrc_applied: np.ndarray, in_stance: np.ndarray, forces: np.ndarray | None = None
    ) -> None:
        """Writes the push force (N, world frame) on the base of the simulations in
        stance: ``forces`` (n, 3) per simulation, or the option's ``push_force``
        (``xfrc_applied``: (n, nbody, 6); ``in_stance``: (n,) bool)."""
        forces = np.asarray(self.options.push_force) if forces is None else forces
        xfrc_applied[:, self.base_body, :3] = np.where(in_stance[:, None], forces, 0.0)


def instabilities(data: mujoco.MjData) -> int:
    """How many times MuJoCo found ``data`` unstable so far (warnings of :data:`UNSTABLE`)."""
    return sum(data.warning[w].number for w in UNSTABLE)


class Simulations(Protocol):
    """The simulator side of :class:`HopLoop`: ``n`` simulations of one model."""

    qpos: np.ndarray
    """(n, nq), live."""
    qvel: np.ndarray
    """(n, nv), live."""
    ctrl: np.ndarray
    """(n, nu), live."""
    xfrc_applied: np.ndarray
    """(n, nbody, 6), live."""

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Every simulation back to the model's defaults, then at ``qpos`` (n, nq),
        ``qvel`` (n, nv)."""

    def step(self, ids: np.ndarray, nstep: int) -> np.ndarray:
        """Steps simulations ``ids`` ``nstep`` times; returns the (n,) mask of those
        that raised a warning of :data:`UNSTABLE` meanwhile."""


class SingleSimulation:
    """One ``MjData`` as a batch of one (the arrays are views of ``data``)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self.qpos, self.qvel = data.qpos[None], data.qvel[None]
        self.ctrl, self.xfrc_applied = data.ctrl[None], data.xfrc_applied[None]

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.qpos[:], self.qvel[:] = qpos, qvel  # (1, nq) views of data
        mujoco.mj_forward(self.model, self.data)

    def step(self, ids: np.ndarray, nstep: int) -> np.ndarray:
        unstable = np.zeros(1, dtype=bool)
        if ids.size:
            before = instabilities(self.data)
            mujoco.mj_step(self.model, self.data, nstep=nstep)
            unstable[0] = instabilities(self.data) > before
        return unstable


class BatchSimulations:
    """``nsim`` simulations on ``mujoco.batch`` (``nthread`` threads, 0: all CPUs)."""

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int = 0):
        self.batch = mujoco.batch.Batch(model, nsim, nthread)
        self.nsim = nsim
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.ctrl, self.xfrc_applied = self.batch.bind("ctrl"), self.batch.bind("xfrc_applied")
        self._nominal_inertia = (model.body_mass.copy(), model.body_inertia.copy())
        self._floor = model.geom(FLOOR_GEOM).id
        self._nominal_floor = model.geom_quat[self._floor].copy()
        self._mass_scales = np.ones(nsim)
        self._floor_quats = np.broadcast_to(self._nominal_floor, (nsim, 4)).copy()

    def set_models(
        self, mass_scales: np.ndarray | None = None, slopes_deg: np.ndarray | None = None
    ) -> None:
        """Simulation ``b`` runs with every body's mass and inertia × ``mass_scales[b]``
        and its floor plane tilted to ``slopes_deg[b]`` (deg, positive uphill along
        +x), as ``HopOptions``' ``mass_scale`` and slope terrain do to the whole
        model, to rounding (``None``: the model's masses; its floor). The batch's
        model is left shared until one differs from the model's."""
        n = self.nsim
        scales = np.ones(n) if mass_scales is None else np.asarray(mass_scales, dtype=np.float64)
        quats = np.broadcast_to(self._nominal_floor, (n, 4)) if slopes_deg is None else \
            np.array([slope_quat(s) for s in slopes_deg])  # fmt: skip
        changed = False
        if not np.array_equal(scales, self._mass_scales):
            mass, inertia = self._nominal_inertia
            self.batch.expand("body_mass")[:] = scales[:, None] * mass
            self.batch.expand("body_inertia")[:] = scales[:, None, None] * inertia
            self._mass_scales, changed = scales.copy(), True
        if not np.array_equal(quats, self._floor_quats):
            self.batch.expand("geom_quat")[:, self._floor] = quats
            self._floor_quats, changed = quats.copy(), True
        if changed:  # the subtree masses, the static floor's pose and the rest derived
            self.batch.set_const()

    def _warnings(self) -> np.ndarray:
        # (nsim,) counts: the last axis of warning is MuJoCo's (lastinfo, number)
        return self.batch.warning[:, UNSTABLE, 1].sum(axis=1)

    def reset(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[:], self.qvel[:] = qpos, qvel

    def step(self, ids: np.ndarray, nstep: int) -> np.ndarray:
        unstable = np.zeros(self.nsim, dtype=bool)
        before = self._warnings()
        try:
            self.batch.step(ids, nstep=nstep)
        except mujoco.batch.SimulationError as error:
            unstable[error.ids] = True
        unstable |= self._warnings() > before
        return unstable


class HopLoop:
    """The closed loop of the controller and ``n`` simulations of ``world``: the one
    step loop of the environment and of the batched rollouts.

    Each :meth:`step` writes the controls of the simulations still running, the push
    force on those in stance, steps them one control period, and has the controller
    observe them, with the mask of those MuJoCo found unstable. Ended simulations
    are not stepped (the controller's flags are sticky)."""

    def __init__(self, world: HopWorld, simulations: Simulations, controller: BatchController):
        self.world, self.simulations, self.controller = world, simulations, controller
        self.report: dict[str, np.ndarray] | None = None
        self._pending: deque[np.ndarray] | None = None  # controls held back (actuation delay)
        self._pushes: np.ndarray | None = None  # (n, 3) per-episode pushes, N

    def reset(
        self,
        schedules: Sequence[dict],
        seeds: Sequence[int],
        initial_qvel: np.ndarray | None = None,
        torque_limit_scales: Sequence[float] | None = None,
        pushes: np.ndarray | None = None,
        initial_qpos: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """Starts an episode in every simulation, from the standing state (with
        ``initial_qpos`` (n, nq) and ``initial_qvel`` (n, nv) in place of its pose
        and zero velocity, if given), with its
        command schedule and episode seed, and, if given, its own torque limit scale
        and push force (``pushes`` (n, 3), N) in place of the options'; returns the
        first reports. The controller checks the schedules and options first: a
        failed reset changes nothing."""
        n = self.controller.nsim
        world = self.world
        qpos = np.broadcast_to(world.initial_qpos if initial_qpos is None else initial_qpos,
                               (n, world.model.nq))  # fmt: skip
        qvel = np.broadcast_to(world.initial_qvel if initial_qvel is None else initial_qvel,
                               (n, world.model.nv))  # fmt: skip
        report = world.reset_controller(self.controller, range(n), qpos, qvel, schedules, seeds,
                                        torque_limit_scales)  # fmt: skip
        self.simulations.reset(qpos, qvel)
        self.simulations.xfrc_applied[:] = 0.0
        self.report = report
        self._pushes = None if pushes is None else np.array(pushes, dtype=np.float64)
        self._pending = None
        return report

    @property
    def acts_alone(self) -> bool:
        """Whether the law in force is a hand-tuned baseline (``law`` not "melp"),
        which acts on the state alone: no actions, no policy."""
        return self.world.options.law != "melp"

    def first_controls(
        self, policy: tuple[np.ndarray, np.ndarray | None, np.ndarray | None] | None = None
    ) -> np.ndarray:
        """The controls (n, nu) from the reports of :meth:`reset`: of ``policy``
        ``(weights, mean, std)`` under MELP, of the baseline law otherwise."""
        if self.acts_alone:
            return self.controller.act_law()
        if policy is None:
            raise ValueError("the MELP law needs a policy (weights, mean, std)")
        return self.controller.act_policy(*policy)

    def step(
        self,
        ctrl: np.ndarray,
        policy: tuple[np.ndarray, np.ndarray | None, np.ndarray | None] | None = None,
    ) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
        """One control period with motor controls ``ctrl`` (n, nu). With ``policy``
        ``(weights, mean, std)`` the controller also acts (one Rust call) and the
        next controls come back; so do they under a baseline law (which takes no
        policy: ``step_law``); otherwise ``None`` does."""
        if self.report is None:
            raise ValueError("call reset() before step()")
        if policy is not None and self.acts_alone:
            raise ValueError(f"law {self.world.options.law!r} takes no policy")
        sims, world = self.simulations, self.world
        running = ~self.report["terminated"]
        ids = np.flatnonzero(running)
        # The actuation delay: the motors get the controls of world.delay_steps ago.
        if self._pending is None:
            self._pending = deque([ctrl.copy()] * (world.delay_steps + 1))
        else:
            self._pending.append(ctrl.copy())
            self._pending.popleft()
        sims.ctrl[ids] = self._pending[0][ids]
        world.push(sims.xfrc_applied, running & ~self.report["flight"], self._pushes)
        diverged = sims.step(ids, world.substeps)
        if self.acts_alone:
            report, ctrl_next = self.controller.step_law(sims.qpos, sims.qvel, diverged)
        elif policy is None:
            report = self.controller.observe(sims.qpos, sims.qvel, diverged)
            ctrl_next = None
        else:
            report, ctrl_next = self.controller.step_policy(
                sims.qpos, sims.qvel, *policy, diverged=diverged
            )
        self.report = report
        return report, ctrl_next
