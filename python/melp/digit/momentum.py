"""The robot's whole-body angular momentum, from MuJoCo, and how much of the
torso's pitch in flight it sets.

    from melp.digit.momentum import (Flights, angular_momentum, episode_flights,
                                     fit_pitch_change, limb_momentum)

    momentum = angular_momentum(model, qpos, qvel)   # (3,) N m s, world axes, about the CoM
    shares = limb_momentum(model, qpos, qvel)        # {"torso", "arms", "legs"}: they sum to it
    flights = flight_pitch(result.logs, model, dt)   # after BatchRollout.run(log=True)
    episodes = episode_flights([0.0, 0.2], seconds=15.0, controller="trained")
    fit = fit_pitch_change(Flights.concatenate([f for f, _ in episodes]))
    print(flight_pitch_table([0.0, 0.1, 0.2], seconds=15.0, controller="trained"))

Rules that matter:

* In flight only gravity acts on the robot, so its angular momentum about its
  centre of mass stays the one it left the ground with; the torso's pitch rate
  does not, because the leg controller swings the legs. A torso whose pitch rate
  is zero at liftoff still pitches in flight when the legs carry momentum.
* :func:`angular_momentum` is MuJoCo's ``subtree_angmom`` of the robot's root
  body (the base: the subtree is the whole robot), computed on a private
  ``MjData`` from ``qpos`` and ``qvel``: the caller's data is never written.
* A flight is a spell of at least ``min_flight_s`` with no sole touching the
  ground, from MuJoCo's contacts (the rollout's ``foot_contact`` log, as in
  :mod:`melp.digit.contacts`), that starts after ``settle_s`` and ends with a
  landing in the log. Its angular momentum is taken at its first step, in the
  heading frame of the torso then (``pitch_momentum``: about the heading
  frame's y axis, the axis the torso pitches about, positive nose down as
  the pitch).
* :func:`limb_momentum` splits it among the robot's parts (:data:`LIMBS`):
  the base body (``torso``), both arms and both legs (each the subtree of its
  first link), each about the whole robot's centre of mass, so that the three
  sum to :func:`angular_momentum`. Each flight records the legs' share at its
  first and last step. The total being conserved in flight, what the legs'
  share gains the torso and arms lose.
* :func:`fit_pitch_change` regresses each flight's torso pitch change on the
  angular momentum times the flight's duration (the rotation a rigid robot
  would make) and on the duration (the legs' swing, whatever the momentum),
  and gives the share of the variance each explains (R²).

``python -m melp.digit.momentum [--controller trained] [--commands 0,0.1,0.2]
[--seconds 15]`` prints, per heading velocity, the flights' angular momentum at
liftoff and the torso's pitch change over them, the legs' share of it at
liftoff and at the flight's last step, and the fit over all flights.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import mujoco
import numpy as np

from . import figures
from .contacts import check_logs, diagnostic_parser, flight_spells, run_diagnostic
from .model import BASE_BODY, SIDES

LIMBS = ("torso", "arms", "legs")
"""The parts of :func:`limb_momentum`: the base body, both arms, both legs."""
_LIMB_ROOTS = {"arms": figures.LEFT_ARM[0].name, "legs": figures.LEFT_LEG[0].name}


def angular_momentum(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(3,) N m s: the angular momentum of the robot (the subtree of the body
    ``base``) about its centre of mass, world axes, at ``qpos`` (nq,) and
    ``qvel`` (nv,)."""
    data, base = _subtree_state(model, qpos, qvel)
    return data.subtree_angmom[base].copy()


def limb_momentum(model: mujoco.MjModel, qpos: np.ndarray,
                  qvel: np.ndarray) -> dict[str, np.ndarray]:  # fmt: skip
    """Per part of :data:`LIMBS`, its angular momentum (3,) N m s about the
    whole robot's centre of mass, world axes, at ``qpos`` (nq,) and ``qvel``
    (nv,): a subtree's own (MuJoCo's ``subtree_angmom``, about its centre of
    mass) plus its mass times its centre of mass's position × velocity
    relative to the robot's. The torso's is the rest, so the parts sum to
    :func:`angular_momentum`."""
    data, base = _subtree_state(model, qpos, qvel)
    com, velocity = data.subtree_com[base], data.subtree_linvel[base]
    shares = {}
    for limb, root in _LIMB_ROOTS.items():
        shares[limb] = np.zeros(3)
        for side in SIDES:
            name = f"{side}-{root}"
            try:
                body = model.body(name).id
            except KeyError:
                raise ValueError(f"the model has no body {name!r}") from None
            offset = data.subtree_com[body] - com
            relative = data.subtree_linvel[body] - velocity
            mass = model.body_subtreemass[body]
            shares[limb] += data.subtree_angmom[body] + mass * np.cross(offset, relative)
    shares["torso"] = data.subtree_angmom[base] - shares["arms"] - shares["legs"]
    return {limb: shares[limb] for limb in LIMBS}


def _subtree_state(model: mujoco.MjModel, qpos: np.ndarray,
                   qvel: np.ndarray) -> tuple[mujoco.MjData, int]:  # fmt: skip
    """A private ``MjData`` at ``qpos``, ``qvel`` with MuJoCo's subtree
    momenta computed, and the id of the body ``base``."""
    qpos, qvel = np.asarray(qpos, dtype=np.float64), np.asarray(qvel, dtype=np.float64)
    if qpos.shape != (model.nq,) or qvel.shape != (model.nv,):
        raise ValueError(f"qpos and qvel must have shapes ({model.nq},) and ({model.nv},), "
                         f"got {qpos.shape} and {qvel.shape}")  # fmt: skip
    if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
        raise ValueError("qpos and qvel must be finite")
    try:
        base = model.body(BASE_BODY).id
    except KeyError:
        raise ValueError(f"the model has no body {BASE_BODY!r}") from None
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    return data, base


@dataclasses.dataclass(frozen=True)
class Flights:
    """The flights of one episode, one entry per flight."""

    start_s: np.ndarray
    """When each flight starts (s from the episode's start)."""
    duration_s: np.ndarray
    pitch_momentum: np.ndarray
    """Angular momentum at liftoff about the torso's heading-frame y axis (N m s)."""
    liftoff_pitch_deg: np.ndarray
    touchdown_pitch_deg: np.ndarray
    liftoff_leg_momentum: np.ndarray
    """The legs' share of it (:func:`limb_momentum`) at the flight's first step (N m s)."""
    landing_leg_momentum: np.ndarray
    """The legs' share at the flight's last step, about that step's heading y axis (N m s)."""

    @property
    def pitch_change_deg(self) -> np.ndarray:
        return self.touchdown_pitch_deg - self.liftoff_pitch_deg

    @classmethod
    def concatenate(cls, parts: list[Flights]) -> Flights:
        """The flights of several episodes, in order."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts])
                     for f in dataclasses.fields(cls)))  # fmt: skip


def flight_pitch(logs: dict, model: mujoco.MjModel, dt: float, sim: int = 0,
                 length: int | None = None, settle_s: float = 1.0,
                 min_flight_s: float = 0.05) -> Flights:  # fmt: skip
    """The flights of simulation ``sim`` of a ``BatchRollout.run(log=True)``'s
    ``logs`` (its first ``length`` control steps of ``dt`` s; default: all)."""
    from melp.eval.trials import attitude_from_quaternion

    check_logs(logs, ("qpos", "qvel", "foot_contact"), dt, sim, min_flight_s)

    qpos, qvel = logs["qpos"][:length, sim], logs["qvel"][:length, sim]
    touching = np.asarray(logs["foot_contact"][:length, sim]).any(axis=1)
    attitude = attitude_from_quaternion(qpos[:, 3:7])
    rows = []
    for start, end in zip(*flight_spells(touching, round(min_flight_s / dt)), strict=True):
        if start * dt < settle_s:
            continue
        first, last = (_pitch_shares(model, qpos[step], qvel[step], attitude[step, 2])
                       for step in (start, end - 1))  # fmt: skip
        rows.append((start * dt, (end - start) * dt, first["robot"],
                     math.degrees(attitude[start, 1]), math.degrees(attitude[end, 1]),
                     first["legs"], last["legs"]))  # fmt: skip
    fields = len(dataclasses.fields(Flights))
    return Flights(*np.array(rows, dtype=np.float64).reshape(-1, fields).T)


def _pitch_shares(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray,
                  yaw: float) -> dict[str, float]:  # fmt: skip
    """:func:`limb_momentum` and the whole robot's (``robot``) about the y axis
    of the heading frame of ``yaw`` (rad), N m s."""
    shares = limb_momentum(model, qpos, qvel)
    shares["robot"] = sum(shares.values())
    return {part: -math.sin(yaw) * v[0] + math.cos(yaw) * v[1] for part, v in shares.items()}


@dataclasses.dataclass(frozen=True)
class PitchFit:
    """pitch change (deg) ≈ ``per_momentum`` × L × T + ``per_second`` × T +
    ``offset``, over ``flights`` flights."""

    flights: int
    per_momentum: float
    """deg per (N m s × s)."""
    per_second: float
    offset: float
    r_squared: float
    r_squared_momentum: float
    """R² of L × T alone (the squared correlation)."""


def fit_pitch_change(flights: Flights) -> PitchFit:
    """The least-squares fit of :class:`PitchFit` (at least 4 flights)."""
    n = len(flights.duration_s)
    if n < 4:
        raise ValueError(f"a fit needs at least 4 flights, got {n}")
    rotation = flights.pitch_momentum * flights.duration_s
    change = flights.pitch_change_deg
    design = np.column_stack([rotation, flights.duration_s, np.ones(n)])
    coefficients, *_ = np.linalg.lstsq(design, change, rcond=None)
    spread = ((change - change.mean()) ** 2).sum()
    r_squared = 1.0 - ((change - design @ coefficients) ** 2).sum() / spread if spread else 1.0
    correlation = np.corrcoef(rotation, change)[0, 1] if spread and rotation.std() else 0.0
    return PitchFit(n, *map(float, coefficients), float(r_squared), float(correlation**2))


def episode_flights(commands: list[float], seconds: float,
                    controller: str = "trained") -> list[tuple[Flights, float]]:  # fmt: skip
    """The flights of ``controller`` (a name or policy file of
    :func:`melp.eval.controllers.resolve_controller`) and the seconds it
    survived, per heading velocity (m/s): one batched rollout of ``seconds`` on
    flat ground from rest."""
    from melp.eval.controllers import resolve_controller
    from melp.rollout import BatchRollout

    chosen = resolve_controller(controller)
    n = len(commands)
    rollout = BatchRollout(nsim=n, **chosen.world_options({"max_seconds": seconds}))
    result = rollout.run(**chosen.run_arguments(n), commands=[(v, 0.0, 0.0) for v in commands],
                         log=True)  # fmt: skip
    model, dt = rollout.world.model, rollout.world.control_dt
    lengths = [int(length) for length in result.lengths]
    return [(flight_pitch(result.logs, model, dt, sim=b, length=length), length * dt)
            for b, length in enumerate(lengths)]  # fmt: skip


def flight_pitch_table(commands: list[float], seconds: float, controller: str = "trained") -> str:
    """A Markdown table of :func:`episode_flights` and the fit of
    :func:`fit_pitch_change` over all their flights."""
    rows = ["| command (m/s) | flights | survived (s) | duration (s) "
            "| angular momentum at liftoff (N m s) | pitch at touchdown (deg) "
            "| pitch change (deg) | legs' share at liftoff (N m s) "
            "| legs' share at the last flight step (N m s) |",
            "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    span = lambda a, f="+.2f": f"{a.min():{f}} … {a.max():{f}}" if a.size else "–"  # noqa: E731
    episodes = episode_flights(commands, seconds, controller)
    for command, (f, survived) in zip(commands, episodes, strict=True):
        rows.append(f"| {command:.2f} | {len(f.duration_s)} | {survived:.2f} "
                    f"| {span(f.duration_s, '.3f')} | {span(f.pitch_momentum)} "
                    f"| {span(f.touchdown_pitch_deg)} | {span(f.pitch_change_deg)} "
                    f"| {span(f.liftoff_leg_momentum)} "
                    f"| {span(f.landing_leg_momentum)} |")  # fmt: skip
    flights = Flights.concatenate([f for f, _ in episodes])
    try:
        fit = fit_pitch_change(flights)
    except ValueError as error:
        return "\n".join([*rows, "", f"no fit: {error}"])
    rows += ["", f"pitch change (deg) ≈ {fit.per_momentum:.1f} × L × T {fit.per_second:+.1f} × T "
                 f"{fit.offset:+.1f} over {fit.flights} flights: R² {fit.r_squared:.2f}; "
                 f"L × T alone: R² {fit.r_squared_momentum:.2f}"]  # fmt: skip
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = diagnostic_parser("python -m melp.digit.momentum",
                               "Angular momentum at liftoff and the torso's pitch change in "
                               "flight.", "0,0.1,0.2", "trained")  # fmt: skip
    return run_diagnostic(parser, argv, lambda args, commands: flight_pitch_table(
        commands, args.seconds, args.controller))  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
