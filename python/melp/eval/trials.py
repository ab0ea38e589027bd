"""Trials of ``melp.eval``: what one run is, and the batched rollouts that run many.

    from melp.eval.trials import Trial, run_trials

    trials = [Trial(command=(v, 0.0, 0.0), seed=s) for v in (0.0, 0.1) for s in range(3)]
    records = run_trials(controller, trials, seconds=30.0)   # one TrialRecord per trial
    records[0].position, records[0].contact, records[0].fell

Rules that matter:

* Trials with the same world options and command schedule run together in one
  :class:`melp.rollout.BatchRollout` (at most :data:`MAX_BATCH` at a time);
  a slope, a step height or a transfer perturbation is its own world.
* Everything recorded is the simulator's state, not the controller's view:
  base position (``qpos[:3]``), torso roll/pitch/yaw from the base quaternion
  (``qpos[3:7]``), contacts (``ncon``: flight = no contact at all), sole
  heights (``site_xpos``), joint speeds (``qvel``) and motor power
  (``actuator_force * actuator_velocity``).
* Seed ``s`` draws the initial horizontal base velocity from
  N(0, :data:`INITIAL_SPEED_STD`²) per axis with ``numpy.random.default_rng(s)``
  and seeds the episode's noise (``BatchRollout.run(seeds=...)``): the seeds
  differ even where the world has no noise.
* ``run_trials(..., pool=WorkerPool(TrialRunner))`` runs the same batches on
  Ray actors (``python -m melp.eval --backend ray``); a batch's records do not
  depend on where it ran.
* A trial falls when its episode terminates before the trial's end (tilt,
  height, or a diverged simulation).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from melp.digit import FOOT_SITES, SIDES
from melp.digit.controller import LEG_MOTOR_ORDER
from melp.policy import SparseLinearPolicy
from melp.rollout import BatchRollout

from .controllers import Controller

if TYPE_CHECKING:
    from melp.cluster import WorkerPool

MAX_BATCH = 48
"""Most simulations in one batched rollout (bounds the recorded memory)."""
INITIAL_SPEED_STD = 0.05  # m/s
BLOCK_STEPS = 100
"""Control steps per block of the recorded peaks (joint speed, motor power)."""


@dataclasses.dataclass(frozen=True)
class Trial:
    """One episode: world options, command (m/s, m/s, rad), schedule and seed."""

    command: tuple[float, float, float] = (0.0, 0.0, 0.0)
    world: tuple[tuple[str, Any], ...] = ()
    """World options beyond the evaluation's base options, as sorted (name, value) pairs."""
    schedule: str = "constant"
    seed: int = 0

    @staticmethod
    def make(command: Sequence[float] = (0.0, 0.0, 0.0), world: Mapping[str, Any] | None = None,
             schedule: str = "constant", seed: int = 0) -> Trial:  # fmt: skip
        vx, vy, yaw = (float(c) for c in command)
        return Trial((vx, vy, yaw), tuple(sorted((world or {}).items())), schedule, int(seed))


@dataclasses.dataclass
class TrialRecord:
    """What the simulator did in one trial, per control step (``dt`` s) up to
    its end or fall (``steps`` rows)."""

    trial: Trial
    dt: float
    steps: int
    max_steps: int
    fell: bool
    diverged: bool
    position: np.ndarray
    """(steps, 3) base position, world frame (m)."""
    attitude: np.ndarray
    """(steps, 3) torso roll, pitch, yaw (rad), intrinsic z-y-x of the base quaternion."""
    command: np.ndarray
    """(steps, 3) the held command (heading m/s, lateral m/s, heading yaw rad)."""
    contact: np.ndarray
    """(steps,) bool: any contact (False = flight)."""
    clearance: np.ndarray
    """(steps,) height of the lower sole above z = 0 (m; flat ground only)."""
    joint_speed_peaks: np.ndarray
    """(blocks, 6) per :data:`BLOCK_STEPS` steps, the largest |joint speed| (rad/s)
    of each leg motor's joint, both sides, in ``LEG_MOTOR_ORDER``."""
    motor_power_peaks: np.ndarray
    """(blocks, 6) likewise the largest |motor power| (W)."""

    @property
    def duration(self) -> float:
        """Time hopped (s): the trial length, or the time of the fall."""
        return self.steps * self.dt

    @property
    def time(self) -> np.ndarray:
        return (np.arange(self.steps) + 1) * self.dt


def attitude_from_quaternion(quat: np.ndarray) -> np.ndarray:
    """(…, 3) roll, pitch, yaw (rad) of (…, 4) quaternions (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


class _Recorder:
    """The ``on_step`` observer of one batched rollout: records the simulator's state."""

    def __init__(self, rollout: BatchRollout, steps: int):
        model, batch, n = rollout.world.model, rollout.batch, rollout.nsim
        self.qpos, self.ncon = batch.bind("qpos"), batch.bind("ncon")
        self.site_xpos = batch.bind("site_xpos")
        self.force, self.velocity = batch.bind("actuator_force"), batch.bind("actuator_velocity")
        self.qvel = batch.bind("qvel")
        self.soles = [model.site(FOOT_SITES[s]).id for s in SIDES]
        motors = [[model.actuator(f"{s}-{m}").id for s in SIDES] for m in LEG_MOTOR_ORDER]
        self.motors = np.array(motors)  # (6, 2)
        joints = model.actuator_trnid[self.motors, 0]
        self.dofs = model.jnt_dofadr[joints]  # (6, 2)
        blocks = math.ceil(steps / BLOCK_STEPS)
        self.position = np.zeros((steps, n, 3))
        self.attitude = np.zeros((steps, n, 3), np.float32)
        self.command = np.zeros((steps, n, 3), np.float32)
        self.contact = np.zeros((steps, n), bool)
        self.clearance = np.zeros((steps, n), np.float32)
        self.joint_speed = np.zeros((blocks, n, 6), np.float32)
        self.motor_power = np.zeros((blocks, n, 6), np.float32)
        self.k = 0

    def __call__(self, report: dict, stepped: np.ndarray) -> None:
        k, qpos = self.k, self.qpos
        self.position[k] = qpos[:, :3]
        self.attitude[k] = attitude_from_quaternion(qpos[:, 3:7])
        self.command[k] = report["command"]
        self.contact[k] = self.ncon.reshape(len(qpos), -1)[:, 0] > 0
        self.clearance[k] = self.site_xpos[:, self.soles, 2].min(axis=1)
        speed = np.abs(self.qvel[:, self.dofs]).max(axis=2)  # (n, 6)
        power = np.abs(self.force[:, self.motors] * self.velocity[:, self.motors]).max(axis=2)
        b = k // BLOCK_STEPS
        np.maximum(self.joint_speed[b], speed, out=self.joint_speed[b])
        np.maximum(self.motor_power[b], power, out=self.motor_power[b])
        self.k += 1


def initial_qvels(rollout: BatchRollout, seeds: Sequence[int]) -> np.ndarray:
    """(len(seeds), nv): the starting velocities of trials of ``seeds`` in
    ``rollout``: the standing state's, the base given a horizontal velocity
    ~ N(0, :data:`INITIAL_SPEED_STD`²) m/s per axis from
    ``numpy.random.default_rng(seed)``."""
    return rollout.world.initial_qvels(
        [np.random.default_rng(seed).normal(0.0, INITIAL_SPEED_STD, 2) for seed in seeds]
    )


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_trials(
    controller: Controller,
    trials: Sequence[Trial],
    seconds: float,
    base_options: Mapping[str, Any] | None = None,
    label: str = "",
    progress: Callable[[str], None] | None = _progress,
    pool: WorkerPool | None = None,
) -> list[TrialRecord]:
    """Runs ``trials`` of ``seconds`` each for ``controller``, batched by world and
    schedule; returns their records in the order of ``trials``. With ``pool``
    (a :class:`melp.cluster.WorkerPool` of :class:`TrialRunner`) the batches run
    on its Ray actors, the same batches as here, so the records are identical."""
    groups: dict[tuple, list[int]] = {}
    for i, trial in enumerate(trials):
        groups.setdefault((trial.world, trial.schedule), []).append(i)
    records: list[TrialRecord | None] = [None] * len(trials)
    chunks = [(key, ids[i : i + MAX_BATCH]) for key, ids in groups.items()
              for i in range(0, len(ids), MAX_BATCH)]  # fmt: skip
    remote: list[list[TrialRecord]] | None = None
    if pool is not None:
        start = time.perf_counter()
        state = controller_state(controller)
        remote = pool.map("run_batch", [(state, [trials[i] for i in ids], world, schedule,
                                         seconds, dict(base_options or {}))
                                        for (world, schedule), ids in chunks])  # fmt: skip
    for c, ((world, schedule), ids) in enumerate(chunks):
        if remote is None:
            start = time.perf_counter()
        batch_trials = [trials[i] for i in ids]
        if remote is not None:
            batch = remote[c]
        else:
            batch = _run_batch(controller, batch_trials, dict(world), schedule, seconds,
                               base_options or {})  # fmt: skip
        for i, record in zip(ids, batch, strict=True):
            records[i] = record
        if progress is not None:
            where = ", ".join(f"{k}={v}" for k, v in world) or "nominal"
            simulated = sum(records[i].duration for i in ids)
            progress(f"[eval {label}] batch {c + 1}/{len(chunks)}: {len(ids)} trials, "
                     f"{where}, {schedule}: {simulated:.0f} s simulated in "
                     f"{time.perf_counter() - start:.1f} s")  # fmt: skip
    return records  # type: ignore[return-value]


def controller_state(controller: Controller) -> tuple[Controller, str | None]:
    """``controller`` in a picklable form: without its policy, and the policy's JSON."""
    policy = controller.policy
    return dataclasses.replace(
        controller, policy=None
    ), None if policy is None else policy.to_json()


class TrialRunner:
    """Runs batches of trials in a Ray actor (``WorkerPool(TrialRunner)``)."""

    def run_batch(self, state: tuple[Controller, str | None], trials: Sequence[Trial],
                  world: tuple, schedule: str, seconds: float,
                  base_options: Mapping[str, Any]) -> list[TrialRecord]:  # fmt: skip
        controller, policy = state
        if policy is not None:
            controller = dataclasses.replace(
                controller, policy=SparseLinearPolicy.from_json(policy)
            )
        return list(_run_batch(controller, trials, dict(world), schedule, seconds, base_options))


def _run_batch(
    controller: Controller,
    trials: Sequence[Trial],
    world: dict[str, Any],
    schedule: str,
    seconds: float,
    base_options: Mapping[str, Any],
) -> Iterable[TrialRecord]:
    n = len(trials)
    options = controller.world_options({**base_options, **world, "max_seconds": seconds})
    rollout = BatchRollout(nsim=n, **options)
    steps = rollout.world.max_steps
    recorder = _Recorder(rollout, steps)
    qvel = initial_qvels(rollout, [t.seed for t in trials])
    result = rollout.run(
        **controller.run_arguments(n),
        commands=[t.command for t in trials],
        schedule=schedule,
        seeds=[t.seed for t in trials],
        on_step=recorder,
        initial_qvel=qvel,
    )
    dt = rollout.world.control_dt
    for b, trial in enumerate(trials):
        length = int(result.lengths[b])
        blocks = math.ceil(length / BLOCK_STEPS)
        yield TrialRecord(
            trial=trial,
            dt=dt,
            steps=length,
            max_steps=steps,
            fell=bool(result.terminated[b]),
            diverged=bool(result.diverged[b]),
            position=recorder.position[:length, b].copy(),
            attitude=recorder.attitude[:length, b].astype(np.float64),
            command=recorder.command[:length, b].astype(np.float64),
            contact=recorder.contact[:length, b].copy(),
            clearance=recorder.clearance[:length, b].astype(np.float64),
            joint_speed_peaks=recorder.joint_speed[:blocks, b].astype(np.float64),
            motor_power_peaks=recorder.motor_power[:blocks, b].astype(np.float64),
        )
