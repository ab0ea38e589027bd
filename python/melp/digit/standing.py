"""A standing initial state for either Digit model.

Agility's nominal standing angles (:data:`melp.digit.figures.NOMINAL_STANDING`)
fix the motor joints, shin springs, tarsi and toe joints, but leave the closed
chains open: the achilles, toe-A and toe-B rods (ball joints), the heel springs
and the toe motors must be solved so that every ``connect`` constraint holds.
:func:`standing_state` does that by Gauss-Newton on the constraint residual,
then lowers the upright base until the lowest foot point touches z = 0.
"""

from __future__ import annotations

import mujoco
import numpy as np

from . import figures as fig
from .model import BASE_BODY, FOOT_BODIES

CHAIN_TOLERANCE = 1e-10  # m, Gauss-Newton stops below this residual


def connect_residuals(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """World-frame gap (m) of each active body ``connect`` constraint, shape (n, 3).

    Row k is anchor-on-body1 minus anchor-on-body2, from ``data``'s current
    kinematics (call ``mj_kinematics`` first).
    """
    gaps = [np.subtract(*_anchor_points(model, data, k)) for k in _connects(model)]
    return np.array(gaps).reshape(-1, 3)


def _connects(model: mujoco.MjModel) -> list[int]:
    return [
        k for k in range(model.neq)
        if model.eq_type[k] == mujoco.mjtEq.mjEQ_CONNECT
        and model.eq_objtype[k] == mujoco.mjtObj.mjOBJ_BODY and model.eq_active0[k]
    ]


def _anchor_points(
    model: mujoco.MjModel, data: mujoco.MjData, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (m) of constraint k's anchor on body1 and on body2."""
    points = []
    for body, local in ((model.eq_obj1id[k], model.eq_data[k, 0:3]),
                        (model.eq_obj2id[k], model.eq_data[k, 3:6])):
        points.append(data.xpos[body] + data.xmat[body].reshape(3, 3) @ local)
    return points[0], points[1]


def _passive_dofs(model: mujoco.MjModel) -> np.ndarray:
    """Dofs of the joints the nominal pose leaves free (rods, heel springs, toe motors)."""
    dofs = []
    for j in range(model.njnt):
        kind = model.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE or model.joint(j).name in fig.NOMINAL_STANDING:
            continue
        width = 3 if kind == mujoco.mjtJoint.mjJNT_BALL else 1
        dofs.extend(range(model.jnt_dofadr[j], model.jnt_dofadr[j] + width))
    return np.array(dofs, dtype=int)


def close_chains(model: mujoco.MjModel, qpos: np.ndarray, max_iter: int = 50) -> np.ndarray:
    """Solve the passive joints so that every connect constraint holds.

    Gauss-Newton on the stacked residual of :func:`connect_residuals`, with
    the analytic Jacobian (``mj_jac``) restricted to the passive dofs and the
    minimum-norm step (the rods' spin about their own axis is left at 0).
    Returns a new qpos; raises ``RuntimeError`` if it does not converge.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    dofs = _passive_dofs(model)
    jacp = np.zeros((3, model.nv))
    jacp2 = np.zeros((3, model.nv))
    for _ in range(max_iter):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # mj_jac needs cdof and subtree_com
        residual, jacobian = [], []
        for k in _connects(model):
            p1, p2 = _anchor_points(model, data, k)
            mujoco.mj_jac(model, data, jacp, None, p1, model.eq_obj1id[k])
            mujoco.mj_jac(model, data, jacp2, None, p2, model.eq_obj2id[k])
            residual.append(p1 - p2)
            jacobian.append((jacp - jacp2)[:, dofs])
        r, jac = np.concatenate(residual), np.vstack(jacobian)
        if np.max(np.abs(r)) < CHAIN_TOLERANCE:
            return data.qpos.copy()
        step = np.zeros(model.nv)
        step[dofs] = -np.linalg.lstsq(jac, r, rcond=None)[0]
        mujoco.mj_integratePos(model, data.qpos, step, 1.0)
    raise RuntimeError(f"closed chains did not converge: residual {np.max(np.abs(r)):.3g} m")


def lowest_foot_point(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Height (m, world z) of the lowest point of the foot collision boxes."""
    feet = [model.body(name).id for name in FOOT_BODIES.values()]
    lowest = np.inf
    for g in range(model.ngeom):
        colliding = model.geom_contype[g] | model.geom_conaffinity[g]
        if model.geom_bodyid[g] not in feet or not colliding:
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            raise ValueError(f"foot geom {g} is not a box")
        # box support point in -z: centre minus the half-extents projected on z
        z_axis_reach = np.abs(data.geom_xmat[g].reshape(3, 3)[2]) @ model.geom_size[g]
        lowest = min(lowest, data.geom_xpos[g, 2] - z_axis_reach)
    return float(lowest)


def standing_state(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """A standing state ``(qpos, qvel)`` of a Digit model (ours or Agility's).

    The base is upright at the origin, joints at the nominal standing angles,
    the closed chains solved (gap < 1e-10 m), and the base height chosen so
    the lowest foot point is at z = 0. qvel is zero.
    """
    qpos = model.qpos0.copy()
    base_joint = model.body(BASE_BODY).jntadr[0]
    adr = model.jnt_qposadr[base_joint]
    qpos[adr:adr + 7] = (0.0, 0.0, fig.STANDING_BASE_HEIGHT, 1.0, 0.0, 0.0, 0.0)
    for name, angle in fig.NOMINAL_STANDING.items():
        qpos[model.joint(name).qposadr[0]] = angle
    qpos = close_chains(model, qpos)

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    qpos[adr + 2] -= lowest_foot_point(model, data)
    return qpos, np.zeros(model.nv)
