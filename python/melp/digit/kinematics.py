"""Leg kinematics and the ankle transmission of Digit, fitted on a MuJoCo model.

The phase controller (Rust, every control step) needs two maps that the
closed chains of Digit's leg make implicit; this module reads and fits them
on a compiled ``mujoco.MjModel`` (ours or Agility's) and builds the Rust
objects of :mod:`melp._core`:

* :func:`leg_kinematics` -> ``LegKinematics``: the sole-site position of the
  left leg in the base frame from ``q = [hip_roll, hip_yaw, hip_pitch, knee]``
  and its inverse (Levenberg-Marquardt, a few microseconds). The chain is
  hip-roll, hip-yaw, hip-pitch, knee, shin (spring at rest), tarsus, toe-pitch
  and toe-roll (both at 0), then the ``left-sole`` site. The tarsus is passive:
  the achilles rod closes the loop hip-pitch -> knee -> shin -> tarsus -> heel
  spring -> rod, so with the shin and heel springs at rest the tarsus angle is
  a function of the knee angle only (the hip joints are outside the loop);
  :func:`fit_tarsus_coupling` fits it as a polynomial.
* :func:`ankle_transmission` -> ``AnkleTransmission``: toe-A/toe-B motor joint
  targets from desired toe pitch and roll, a polynomial of total degree
  :data:`ANKLE_DEGREE` fitted by :func:`fit_ankle_transmission`.

All data come from MuJoCo's own solution of the closed chains
(:func:`melp.digit.standing.solve_chains`, on a chosen set of free joints).

Right leg: Digit's right limbs are the left ones mirrored in the base's x-z
plane, and right joint angles are the negatives of the mirrored left ones. So
``foot_right(q) = [x, -y, z]`` of ``foot_left(-q)``, the right IK solves the
left one for ``[x, -y, z]``, ``-hip_yaw``, ``-guess`` and negates the result,
and ``(A, B)_right(pitch, roll) = -(A, B)_left(-pitch, -roll)``. The Rust
objects do this with ``side="right"``; fits are made on the left leg only.

Fits are cached per model (keyed on a digest of the model arrays they read);
the first call on a model takes about 0.6 s (tarsus 0.03 s, ankle 0.55 s).
"""

from __future__ import annotations

import collections
import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from .. import _core
from .model import BASE_BODY, FOOT_SITES
from .standing import ChainSolver, solve_chains

LEG_CHAIN: tuple[str, ...] = (
    "hip-roll",
    "hip-yaw",
    "hip-pitch",
    "knee",
    "shin",
    "tarsus",
    "toe-pitch",
    "toe-roll",
)
"""The leg bodies (each with its hinge) from the base to the foot, without side prefix."""
IK_JOINTS: tuple[str, ...] = ("hip-roll", "hip-yaw", "hip-pitch", "knee")
"""The joints of ``q`` in ``LegKinematics``, in order."""
TARSUS_DEGREE = 7
"""Degree of the tarsus(knee) polynomial (max error on the samples ~1e-5 rad)."""
ANKLE_DEGREE = 6
"""Total degree of the ankle-transmission polynomial."""

_MAX_STEP = 0.25  # rad per Gauss-Newton step: warm starts stay on their branch
_KNEE_SAMPLES = 49
_MOTOR_SAMPLES = 25  # per toe motor, over its range
_FIT_MARGIN = np.deg2rad(3.0)  # ankle samples kept this far beyond the toe ranges


# --- MuJoCo's solution of the closed chains ------------------------------------


def _leg_chain(side: str) -> tuple[list[str], list[str]]:
    """Free joints and constraints of a leg with its motor joints, springs and toes fixed.

    The tarsus, the achilles rod, the toe motors and the toe rods: what
    :func:`closed_leg_qpos` solves.
    """
    free = [
        f"{side}-{j}"
        for j in ("tarsus", "achilles-rod", "toe-A", "toe-A-rod", "toe-B", "toe-B-rod")
    ]
    return free, [f"{side}-{c}" for c in ("achilles-rod", "toe-A-rod", "toe-B-rod")]


def closed_leg_qpos(
    model: mujoco.MjModel,
    side: str,
    q: np.ndarray,
    qpos: np.ndarray | None = None,
) -> np.ndarray:
    """MuJoCo's configuration of a leg at ``q = [hip_roll, hip_yaw, hip_pitch, knee]``.

    Shin and heel springs at rest, toe pitch and roll at 0; the tarsus, rods
    and toe motors solved so that the leg's closed chains hold. ``qpos`` (the
    model's ``qpos0`` when None) gives the other joints and the warm start;
    the knee moves from its ``qpos`` value to ``q[3]`` in steps of at most
    0.2 rad, the chains solved at each, so the linkage stays on its branch.
    """
    start = model.qpos0.copy() if qpos is None else np.array(qpos, dtype=float)
    for name, angle in zip(IK_JOINTS[:3], q[:3], strict=True):
        start[_qadr(model, f"{side}-{name}")] = angle
    for name in ("shin", "heel-spring", "toe-pitch", "toe-roll"):
        start[_qadr(model, f"{side}-{name}")] = 0.0
    solver = ChainSolver(model, *_leg_chain(side), max_step=_MAX_STEP)
    knee = _qadr(model, f"{side}-knee")
    steps = max(1, int(np.ceil(abs(q[3] - start[knee]) / 0.2)))
    for angle in np.linspace(start[knee], q[3], steps + 1)[1:]:
        start[knee] = angle
        solved = solver.solve(start)
        if solved is None:
            raise RuntimeError(f"the {side} leg's chains did not close at knee {angle:.4g} rad")
        start = solved
    return start


def sole_in_base(model: mujoco.MjModel, data: mujoco.MjData, side: str) -> np.ndarray:
    """Sole-site position (m) in the base-body frame, from ``data``'s kinematics."""
    base = model.body(BASE_BODY).id
    offset = data.site(FOOT_SITES[side]).xpos - data.xpos[base]
    return data.xmat[base].reshape(3, 3).T @ offset


def close_ankle(
    model: mujoco.MjModel,
    side: str,
    *,
    toe: tuple[float, float] | None = None,
    motors: tuple[float, float] | None = None,
    qpos: np.ndarray | None = None,
) -> np.ndarray:
    """MuJoCo's configuration of an ankle, from its toe angles or from its motors.

    Exactly one of ``toe = (pitch, roll)`` (rad; the toe-A/B motors and rods
    are solved) or ``motors = (toe_A, toe_B)`` (rad; the toe pitch/roll and
    rods are solved). ``qpos`` (default ``qpos0``) gives the other joints and
    the warm start: for ``motors``, a closed ankle near the answer keeps the
    solution on the linkage's branch. Raises ``RuntimeError`` if the chain
    cannot close.
    """
    if (toe is None) == (motors is None):
        raise ValueError("close_ankle needs exactly one of toe and motors")
    start = model.qpos0.copy() if qpos is None else np.array(qpos, dtype=float)
    fixed = ("toe-pitch", "toe-roll") if motors is None else ("toe-A", "toe-B")
    for joint, angle in zip(fixed, toe if motors is None else motors, strict=True):
        start[_qadr(model, f"{side}-{joint}")] = angle
    free = ("toe-A", "toe-B") if motors is None else ("toe-pitch", "toe-roll")
    free_joints = [f"{side}-{j}" for j in (*free, "toe-A-rod", "toe-B-rod")]
    rods = [f"{side}-toe-A-rod", f"{side}-toe-B-rod"]
    return solve_chains(model, start, free_joints, rods, max_step=_MAX_STEP)


def _qadr(model: mujoco.MjModel, joint: str) -> int:
    return int(model.joint(joint).qposadr[0])


def _range(model: mujoco.MjModel, joint: str) -> tuple[float, float]:
    j = model.joint(joint).id
    if not model.jnt_limited[j]:
        return (-np.pi, np.pi)
    lo, hi = model.jnt_range[j]
    return float(lo), float(hi)


# --- caching ------------------------------------------------------------------

_CACHE: dict[tuple[str, str, int], object] = {}


def _digest(model: mujoco.MjModel) -> str:
    """A digest of the model arrays the fits and the description read."""
    h = hashlib.sha1()
    for array in (
        model.body_pos,
        model.body_quat,
        model.body_parentid,
        model.jnt_type,
        model.jnt_bodyid,
        model.jnt_axis,
        model.jnt_pos,
        model.jnt_range,
        model.jnt_limited,
        model.jnt_qposadr,
        model.qpos0,
        model.eq_type,
        model.eq_obj1id,
        model.eq_obj2id,
        model.eq_data,
        model.site_bodyid,
        model.site_pos,
    ):
        h.update(np.ascontiguousarray(array).tobytes())
    h.update(bytes(model.names))
    return h.hexdigest()


def _read_only(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


# --- the tarsus coupling ----------------------------------------------------------


@dataclass(frozen=True)
class TarsusFit:
    """``tarsus(knee) = sum_i coefficients[i] * knee**i`` (rad), for the left leg."""

    coefficients: np.ndarray  # (degree + 1,)
    knee_range: tuple[float, float]  # rad: knee range with the tarsus within its own range
    max_error: float  # rad, largest |fit - MuJoCo| on the samples
    knees: np.ndarray  # (n,) sampled knee angles, rad
    tarsi: np.ndarray  # (n,) MuJoCo's tarsus angles there, rad


def fit_tarsus_coupling(model: mujoco.MjModel, degree: int = TARSUS_DEGREE) -> TarsusFit:
    """Fit the left tarsus angle as a polynomial of the knee angle (least squares).

    Samples the knee over its range (:data:`_KNEE_SAMPLES` points), solves the
    achilles chain with MuJoCo (tarsus and rod free; shin and heel springs at
    rest; hip joints at 0 -- they are outside the loop), continuing from
    the knee at 0 outwards. ``knee_range`` is the knee range within which the
    fitted tarsus stays within the tarsus joint range. Cached per model.
    """
    key = ("tarsus", _digest(model), degree)
    if key not in _CACHE:
        _CACHE[key] = _fit_tarsus(model, degree)
    return _CACHE[key]  # type: ignore[return-value]


def _fit_tarsus(model: mujoco.MjModel, degree: int) -> TarsusFit:
    solver = ChainSolver(model, ["left-tarsus", "left-achilles-rod"], ["left-achilles-rod"],
                         max_step=_MAX_STEP)  # fmt: skip
    knee_adr, tarsus_adr = _qadr(model, "left-knee"), _qadr(model, "left-tarsus")
    lo, hi = _range(model, "left-knee")
    grid = np.linspace(lo, hi, _KNEE_SAMPLES)
    start = model.qpos0.copy()
    for name in ("shin", "heel-spring"):
        start[_qadr(model, f"left-{name}")] = 0.0
    centre = int(np.argmin(np.abs(grid)))
    solved: dict[int, float] = {}
    for direction in (1, -1):
        qpos = start
        for i in range(centre, len(grid) if direction > 0 else -1, direction):
            trial = qpos.copy()
            trial[knee_adr] = grid[i]
            result = solver.solve(trial)
            if result is None:
                break
            qpos = result
            solved[i] = float(result[tarsus_adr])
    index = sorted(solved)
    knees, tarsi = grid[index], np.array([solved[i] for i in index])
    coefficients = np.polynomial.polynomial.polyfit(knees, tarsi, degree)
    error = float(np.max(np.abs(np.polynomial.polynomial.polyval(knees, coefficients) - tarsi)))
    knee_range = _knee_range(coefficients, (knees[0], knees[-1]), _range(model, "left-tarsus"))
    _read_only(coefficients, knees, tarsi)
    return TarsusFit(coefficients, knee_range, error, knees, tarsi)


def _knee_range(
    coefficients: np.ndarray,
    sampled: tuple[float, float],
    tarsus_range: tuple[float, float],
) -> tuple[float, float]:
    """The sampled knee interval cut where the fitted tarsus leaves its range."""
    knees = np.linspace(*sampled, 2001)
    inside = np.flatnonzero(
        (np.polynomial.polynomial.polyval(knees, coefficients) >= tarsus_range[0])
        & (np.polynomial.polynomial.polyval(knees, coefficients) <= tarsus_range[1])
    )
    if inside.size == 0:
        raise ValueError("the tarsus leaves its joint range over the whole knee range")
    return float(knees[inside[0]]), float(knees[inside[-1]])


# --- the ankle transmission -----------------------------------------------------


@dataclass(frozen=True)
class AnkleFit:
    """``[A, B](pitch, roll)`` = monomials @ ``coefficients``, for the left ankle.

    Monomial order: for each total degree ``k = 0..degree``, ``pitch**(k-j) *
    roll**j`` for ``j = 0..k``, as :func:`ankle_monomials` (the core's) gives them.
    """

    coefficients: np.ndarray  # (n_terms, 2): column 0 toe-A, column 1 toe-B
    degree: int
    pitch_range: tuple[float, float]  # rad, the toe-pitch joint range (the fit's box)
    roll_range: tuple[float, float]  # rad, the toe-roll joint range
    motor_ranges: tuple[tuple[float, float], tuple[float, float]]  # toe-A, toe-B, rad
    max_error: float  # rad, largest |fit - MuJoCo| in A or B over the reachable samples
    samples: np.ndarray  # (n, 4): MuJoCo's (pitch, roll, A, B) used in the fit


def ankle_monomials(pitch: np.ndarray, roll: np.ndarray, degree: int) -> np.ndarray:
    """The design matrix (n, n_terms) of the ankle polynomial (see :class:`AnkleFit`),
    computed by the core (``melp._core.ankle_monomials``): the one statement of the
    monomial order, shared with ``AnkleTransmission``."""
    return _core.ankle_monomials(np.atleast_1d(pitch), np.atleast_1d(roll), degree)


def fit_ankle_transmission(model: mujoco.MjModel, degree: int = ANKLE_DEGREE) -> AnkleFit:
    """Fit the left ankle's (pitch, roll) -> (toe-A, toe-B) map by polynomial least squares.

    Samples the toe-A and toe-B motor joints on a grid over their ranges
    (:data:`_MOTOR_SAMPLES` each), solves the toe-A/B rod chains with MuJoCo
    for the passive toe pitch and roll (continuing outwards from the motors
    at 0; grid points where the rods cannot close are dropped), keeps the
    samples whose toe angles lie within the toe joint ranges (plus a 3 deg
    margin) and fits the inverse map. Cached per model.
    """
    key = ("ankle", _digest(model), degree)
    if key not in _CACHE:
        _CACHE[key] = _fit_ankle(model, degree)
    return _CACHE[key]  # type: ignore[return-value]


def _fit_ankle(model: mujoco.MjModel, degree: int) -> AnkleFit:
    solver = ChainSolver(
        model,
        [f"left-{j}" for j in ("toe-pitch", "toe-roll", "toe-A-rod", "toe-B-rod")],
        ["left-toe-A-rod", "left-toe-B-rod"],
        max_step=_MAX_STEP,
    )
    adr = {j: _qadr(model, f"left-{j}") for j in ("toe-A", "toe-B", "toe-pitch", "toe-roll")}
    motor_ranges = (_range(model, "left-toe-A"), _range(model, "left-toe-B"))
    grids = [np.linspace(*r, _MOTOR_SAMPLES) for r in motor_ranges]
    start = (int(np.argmin(np.abs(grids[0]))), int(np.argmin(np.abs(grids[1]))))

    # breadth-first from the motors near 0, each point warm-started from its parent
    solved: dict[tuple[int, int], np.ndarray] = {}
    queue = collections.deque([(start, model.qpos0.copy())])
    seen = {start}
    while queue:
        (i, j), parent = queue.popleft()
        trial = parent.copy()
        trial[adr["toe-A"]], trial[adr["toe-B"]] = grids[0][i], grids[1][j]
        result = solver.solve(trial)
        if result is None:
            continue
        solved[(i, j)] = result
        for ni, nj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= ni < _MOTOR_SAMPLES and 0 <= nj < _MOTOR_SAMPLES and (ni, nj) not in seen:
                seen.add((ni, nj))
                queue.append(((ni, nj), result))

    samples = np.array(
        [
            [q[adr["toe-pitch"]], q[adr["toe-roll"]], q[adr["toe-A"]], q[adr["toe-B"]]]
            for q in solved.values()
        ]
    )
    pitch_range, roll_range = _range(model, "left-toe-pitch"), _range(model, "left-toe-roll")
    near = (
        (samples[:, 0] >= pitch_range[0] - _FIT_MARGIN)
        & (samples[:, 0] <= pitch_range[1] + _FIT_MARGIN)
        & (samples[:, 1] >= roll_range[0] - _FIT_MARGIN)
        & (samples[:, 1] <= roll_range[1] + _FIT_MARGIN)
    )
    samples = samples[near]
    design = ankle_monomials(samples[:, 0], samples[:, 1], degree)
    coefficients = np.linalg.lstsq(design, samples[:, 2:], rcond=None)[0]
    inside = (
        (samples[:, 0] >= pitch_range[0])
        & (samples[:, 0] <= pitch_range[1])
        & (samples[:, 1] >= roll_range[0])
        & (samples[:, 1] <= roll_range[1])
    )
    error = float(np.max(np.abs(design[inside] @ coefficients - samples[inside, 2:])))
    _read_only(coefficients, samples)
    return AnkleFit(coefficients, degree, pitch_range, roll_range, motor_ranges, error, samples)


# --- the chain description and the Rust objects -------------------------------------


def leg_description(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """The left leg's chain numbers, as keyword arguments of ``melp._core.LegKinematics``.

    ``positions`` (8, 3) and ``quaternions`` (8, 4) of the :data:`LEG_CHAIN`
    bodies in their parents' frames (the first in the base frame), hinge
    ``axes`` (8, 3) in the body frames, the ``sole`` site (3,) in the
    toe-roll frame, the ``tarsus`` polynomial (:func:`fit_tarsus_coupling`)
    and the ``ranges`` (4, 2) of :data:`IK_JOINTS` (the knee's cut to the
    fit's ``knee_range``). Raises ``ValueError`` if the model's leg is not
    such a chain.
    """
    bodies = [model.body(f"left-{name}").id for name in LEG_CHAIN]
    parent = model.body(BASE_BODY).id
    axes = []
    for name, body in zip(LEG_CHAIN, bodies, strict=True):
        if model.body_parentid[body] != parent:
            raise ValueError(f"body 'left-{name}' is not a child of the previous chain body")
        joint = model.joint(f"left-{name}").id
        if model.jnt_bodyid[joint] != body or model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint 'left-{name}' is not a hinge of body 'left-{name}'")
        if np.any(model.jnt_pos[joint] != 0.0):
            raise ValueError(f"joint 'left-{name}' is not at its body's origin")
        axes.append(model.jnt_axis[joint])
        parent = body
    site = model.site(FOOT_SITES["left"]).id
    if model.site_bodyid[site] != bodies[-1]:
        raise ValueError(f"site '{FOOT_SITES['left']}' is not on body 'left-toe-roll'")
    tarsus = fit_tarsus_coupling(model)
    ranges = np.array([_range(model, f"left-{j}") for j in IK_JOINTS])
    ranges[3] = (max(ranges[3, 0], tarsus.knee_range[0]), min(ranges[3, 1], tarsus.knee_range[1]))
    return {
        "positions": model.body_pos[bodies].copy(),
        "quaternions": model.body_quat[bodies].copy(),
        "axes": np.array(axes),
        "sole": model.site_pos[site].copy(),
        "tarsus": np.array(tarsus.coefficients),
        "ranges": ranges,
    }


def leg_kinematics(model: mujoco.MjModel) -> _core.LegKinematics:
    """``melp._core.LegKinematics`` of the model's left leg (right: ``side="right"``)."""
    return _core.LegKinematics(**leg_description(model))


def ankle_transmission(
    model: mujoco.MjModel, degree: int = ANKLE_DEGREE
) -> _core.AnkleTransmission:
    """``melp._core.AnkleTransmission`` of the model's left ankle (right: ``side="right"``)."""
    fit = fit_ankle_transmission(model, degree)
    return _core.AnkleTransmission(fit.coefficients, fit.pitch_range, fit.roll_range)
