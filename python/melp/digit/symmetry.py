"""The left–right mirror image of a Digit state and of its motor controls.

    from melp.digit import load_model, mirror_ctrl, mirror_state, standing_state

    model = load_model()
    qpos, qvel = standing_state(model)
    mqpos, mqvel = mirror_state(model, qpos, qvel)    # the mirrored robot
    mctrl = mirror_ctrl(model, ctrl)                  # the mirrored motor torques

The mirror plane is the world x-z plane (y → −y). Digit's right limbs are the
left ones mirrored in the base's x-z plane (:func:`melp.digit.model.mirrored`:
axes and positions get y negated), so the mirror image of a state is a state
of the same model:

* base (free joint): position y → −y; orientation quaternion (w, x, y, z) →
  (w, −x, y, −z) (roll and yaw negated, i.e. R → S R S with S = diag(1, −1, 1));
  linear velocity (world frame) vy → −vy; angular velocity (MuJoCo: body frame,
  a pseudovector) (ωx, ωy, ωz) → (−ωx, ωy, −ωz);
* every ``left-*`` joint takes the value of the corresponding ``right-*`` joint
  and vice versa: hinges negated (q → −q, q̇ → −q̇), ball joints (the rods)
  mirrored like the base orientation (quaternion (w, −x, y, −z), angular
  velocity (−ωx, ωy, −ωz));
* every ``left-*`` motor takes the negated control of the ``right-*`` one and
  vice versa (motors act on hinges, so their torques change sign).

The maps are signed permutations: linear, exact in floating point and their
own inverses (mirroring twice gives back the same bits). The velocity map
applies to any vector in dof space (``qacc``, ``qfrc_*``). Arrays may carry
leading batch dimensions (``(..., nq)``, ``(..., nv)``, ``(..., nu)``).
A joint or motor that is neither ``left-*`` nor ``right-*`` (other than a
free joint), a side without its partner, or a slide joint is a ``ValueError``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from melp._core import MIRROR_AXIAL_SIGN, MIRROR_HINGE_SIGN, MIRROR_POLAR_SIGN

from .model import SIDES

# The signs are the core's (digit_control::mirror), the one statement of the
# mirror that the controller's parities and leg signs derive from too.
_AXIAL_SIGN = tuple(MIRROR_AXIAL_SIGN)  # angular velocity, a pseudovector
_POLAR_SIGN = tuple(MIRROR_POLAR_SIGN)  # positions and linear velocities
_QUAT_SIGN = (1.0, *_AXIAL_SIGN)  # (w, x, y, z): the vector part is axial


@dataclass(frozen=True)
class _SignedPermutation:
    """``out[..., i] = sign[i] * x[..., source[i]]``."""

    source: np.ndarray
    sign: np.ndarray

    def __call__(self, name: str, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 0 or x.shape[-1] != self.source.size:
            raise ValueError(f"{name} must have shape (..., {self.source.size}), got {x.shape}")
        return self.sign * x[..., self.source]


def _partner(name: str, kind: str) -> str:
    left, right = (f"{s}-" for s in SIDES)
    if name.startswith(left):
        return right + name[len(left) :]
    if name.startswith(right):
        return left + name[len(right) :]
    raise ValueError(f"{kind} {name!r} is neither on the left nor on the right: no mirror image")


def _by_name(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> dict[str, int]:
    return {mujoco.mj_id2name(model, objtype, i) or "": i for i in range(count)}


def _partner_id(names: dict[str, int], name: str, kind: str) -> int:
    partner = _partner(name, kind)
    if partner not in names:
        raise ValueError(f"{kind} {name!r} has no mirror image {partner!r} in the model")
    return names[partner]


def _state_maps(model: mujoco.MjModel) -> tuple[_SignedPermutation, _SignedPermutation]:
    qsrc, qsign = np.arange(model.nq), np.ones(model.nq)
    vsrc, vsign = np.arange(model.nv), np.ones(model.nv)
    joints = _by_name(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    J = mujoco.mjtJoint
    for j in range(model.njnt):
        kind, qa, va = model.jnt_type[j], model.jnt_qposadr[j], model.jnt_dofadr[j]
        if kind == J.mjJNT_FREE:  # mirrored in place
            qsign[qa : qa + 7] = _POLAR_SIGN + _QUAT_SIGN
            vsign[va : va + 6] = _POLAR_SIGN + _AXIAL_SIGN
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
        k = _partner_id(joints, name, "joint")
        if model.jnt_type[k] != kind:
            raise ValueError(f"joint {name!r} and its mirror image differ in type")
        kq, kv = model.jnt_qposadr[k], model.jnt_dofadr[k]
        if kind == J.mjJNT_HINGE:
            qsrc[kq], qsign[kq] = qa, MIRROR_HINGE_SIGN
            vsrc[kv], vsign[kv] = va, MIRROR_HINGE_SIGN
        elif kind == J.mjJNT_BALL:
            qsrc[kq : kq + 4], qsign[kq : kq + 4] = np.arange(qa, qa + 4), _QUAT_SIGN
            vsrc[kv : kv + 3], vsign[kv : kv + 3] = np.arange(va, va + 3), _AXIAL_SIGN
        else:
            raise ValueError(f"joint {name!r}: cannot mirror a joint of type {J(kind).name}")
    return _SignedPermutation(qsrc, qsign), _SignedPermutation(vsrc, vsign)


def _ctrl_map(model: mujoco.MjModel) -> _SignedPermutation:
    motors = _by_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)
    joints = _by_name(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    source = np.arange(model.nu)
    for a in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
        b = _partner_id(motors, name, "motor")
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            raise ValueError(f"motor {name!r} does not drive a joint: cannot mirror it")
        joint = model.actuator_trnid[a, 0]
        jname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint) or f"#{joint}"
        if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE or (
            model.actuator_trnid[b, 0] != _partner_id(joints, jname, "joint")
        ):
            raise ValueError(f"motor {name!r} and its mirror image do not drive mirrored hinges")
        source[b] = a
    return _SignedPermutation(source, np.full(model.nu, MIRROR_HINGE_SIGN))


def mirror_state(
    model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The left–right mirror image ``(qpos, qvel)`` of a state of ``model``
    (new arrays; shapes ``(..., nq)`` and ``(..., nv)``)."""
    position, velocity = _state_maps(model)
    return position("qpos", qpos), velocity("qvel", qvel)


def mirror_ctrl(model: mujoco.MjModel, ctrl: np.ndarray) -> np.ndarray:
    """The left–right mirror image of motor controls ``ctrl`` (``(..., nu)``):
    left and right motors swapped, negated."""
    return _ctrl_map(model)("ctrl", ctrl)
