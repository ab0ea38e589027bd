"""The MELP phase controller (Rust) wired to a Digit model.

    from melp.digit import load_model
    from melp.digit.controller import make_controller

    model = load_model()
    controller = make_controller(model, nsim=64)       # melp._core.BatchController

:func:`robot_layout` finds, by name, where the controller reads each joint in
``qpos``/``qvel`` and writes each motor in ``ctrl``; the leg kinematics and the
ankle transmission are fitted to the model (:mod:`melp.digit.kinematics`).
Controller constants (:data:`DEFAULT_CONFIG`, documented in
``digit_control::config::ControllerConfig``) can be overridden by name. The
layout, the constants, the command schedules and the episode options cross
into Rust as dicts, checked there field by field (the one place of their
checks): an error names the option.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco

from melp import _core
from melp._core import MIRROR_HINGE_SIGN, BatchController

from . import figures as fig
from .kinematics import ankle_transmission, leg_kinematics
from .model import BASE_BODY, SIDES, sole_corners
from .standing import standing_state

DEFAULT_CONFIG: dict[str, Any] = _core.default_controller_config()
"""The controller's constants (SI units, rad), by name."""
HIP_YAW_IN_STANCE = ("action", "neutral")
"""Values of the option ``hip_yaw_in_stance``, the hip-yaw target of the MELP law in
stance: ``action``, the policy's heading action as in flight (the default; the feet on
the ground then hold the torso, and the robot barely turns), or ``neutral``, back to 0
(the torso turns toward where the last flight aimed the feet). The baselines keep their
own heading law."""
FLIGHT_RESIDUALS = ("stepped", "ramped")
"""Values of the option ``flight_residual``, how the flight's foot target brings in
the placement residual ``S_xf' x_f'`` of eq. (10): ``stepped``, added whole from the
liftoff on (the paper's, the default), or ``ramped``, swept in along the straight line
from the liftoff position, so that the target starts where the foot is."""
REWARD_FORMS = ("sum", "velocity_gated")
"""Values of the option ``reward_form``: how the reward combines eq. (13)'s kernels,
``sum`` (the paper's, the default) or ``velocity_gated`` (reward shaping: the attitude
kernels earn only as far as the hop velocity tracks the command)."""
PAPER_PHASE_DETECTION: dict[str, Any] = {
    "touchdown_rule": "shin_spring",
    "touchdown_deflection": 0.01,
    "slip_origin": "base",
    "airborne_time": 0.0,
}
"""Overrides of :data:`DEFAULT_CONFIG` for the paper's phase detection exactly
(section II.C): touchdown on a shin spring's compression alone (10 mrad, as in
this project before), the SLIP hop planned from the base origin, the feet off
the ground from the liftoff. The default also asks the landing sole to be near
the ground (``touchdown_rule`` ``shin_spring_near_ground``), with a lower
threshold, and reports the feet off once the soles rise (``airborne_sole_speed``)."""

LEG_JOINT_ORDER = (
    "hip-roll", "hip-yaw", "hip-pitch", "knee", "shin", "tarsus",
    "toe-pitch", "toe-roll", "toe-A", "toe-B",
)  # fmt: skip
"""The leg joints the controller reads, in its order."""
LEG_MOTOR_ORDER = ("hip-roll", "hip-yaw", "hip-pitch", "knee", "toe-A", "toe-B")
"""The leg motors the controller drives, in its order."""
ARM_JOINTS = ("shoulder-roll", "shoulder-pitch", "shoulder-yaw", "elbow")


def _joint(model: mujoco.MjModel, name: str) -> int:
    try:
        return model.joint(name).id
    except KeyError:
        raise ValueError(f"the model has no joint {name!r}") from None


def _actuator(model: mujoco.MjModel, name: str) -> int:
    try:
        return model.actuator(name).id
    except KeyError:
        raise ValueError(f"the model has no actuator {name!r}") from None


def symmetric_arm_target(joint: str) -> float:
    """The nominal standing angle (rad) of an arm joint, made left–right
    symmetric (Agility's nominal arms differ by up to 0.02 rad between sides),
    so that the controller commands mirror images for mirrored states."""
    side, name = joint.split("-", 1)
    left, right = fig.NOMINAL_STANDING[f"left-{name}"], fig.NOMINAL_STANDING[f"right-{name}"]
    half = 0.5 * (left - right)
    return half if side == "left" else MIRROR_HINGE_SIGN * half


def robot_layout(model: mujoco.MjModel) -> dict[str, Any]:
    """Where the controller finds each leg and arm of ``model`` (a Digit)."""

    def qpos(names):
        return [int(model.jnt_qposadr[_joint(model, n)]) for n in names]

    def dof(names):
        return [int(model.jnt_dofadr[_joint(model, n)]) for n in names]

    legs = []
    for side in SIDES:
        joints = [f"{side}-{j}" for j in LEG_JOINT_ORDER]
        motors = [_actuator(model, f"{side}-{m}") for m in LEG_MOTOR_ORDER]
        legs.append({"qpos": qpos(joints), "dof": dof(joints), "motors": motors})
    arms = [f"{side}-{j}" for side in SIDES for j in ARM_JOINTS]
    return {
        "com_offset": standing_com_offset(model),
        "nq": model.nq,
        "nv": model.nv,
        "nu": model.nu,
        "legs": legs,
        "arm_qpos": qpos(arms),
        "arm_dof": dof(arms),
        "arm_motors": [_actuator(model, a) for a in arms],
        "arm_targets": [symmetric_arm_target(a) for a in arms],
        "gear": [float(g) for g in model.actuator_gear[:, 0]],
        "ctrl_limit": [float(c) for c in model.actuator_ctrlrange[:, 1]],
        "mass": float(mujoco.mj_getTotalmass(model)),
        "gravity": float(-model.opt.gravity[2]),
        "sole_corners": sole_corners("left").tolist(),
    }


def standing_com_offset(model: mujoco.MjModel) -> list[float]:
    """The robot's centre of mass in the base frame (m) in the standing pose
    (about 4.7 cm behind and 4.5 cm below the base origin in this model)."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = standing_state(model)
    mujoco.mj_forward(model, data)
    base = model.body(BASE_BODY).id
    offset = data.xmat[base].reshape(3, 3).T @ (data.subtree_com[base] - data.xpos[base])
    return [float(v) for v in offset]


def controller_config(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """:data:`DEFAULT_CONFIG` with ``overrides``, checked by the controller: an
    unknown name, a wrong type or a value out of its domain is a ValueError
    naming the option. Groups of constants (``raibert``, ``slip_tracking`` and
    their ``balance``) are merged name by name, so ``{"raibert": {"jump_height":
    0.05}}`` keeps the rest of the Raibert baseline's tuned gains."""
    if overrides is None:
        overrides = {}
    # The core names the argument for anything not a mapping.
    return _core.controller_config(dict(overrides) if isinstance(overrides, Mapping) else overrides)


def make_controller(
    model: mujoco.MjModel, nsim: int, config: Mapping[str, Any] | None = None
) -> BatchController:
    """The phase controller of ``nsim`` simulations of ``model``."""
    return BatchController(
        robot_layout(model),
        leg_kinematics(model),
        ankle_transmission(model),
        nsim,
        dict(config or {}),
    )
