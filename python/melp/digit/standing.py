"""A standing initial state for either Digit model.

Agility's nominal standing angles (:data:`melp.digit.figures.NOMINAL_STANDING`)
fix the motor joints, shin springs, tarsi and toe joints, but leave the closed
chains open: the achilles, toe-A and toe-B rods (ball joints), the heel springs
and the toe motors must be solved so that every ``connect`` constraint holds.
:func:`standing_state` does that by Gauss-Newton on the constraint residual,
then lowers the upright base until the lowest foot point touches the ground:
the floor plane (``ground``), level or sloped by a terrain, or z = 0 in a model
without one.
"""

from __future__ import annotations

import mujoco
import numpy as np

from . import figures as fig
from .model import BASE_BODY, FLOOR_GEOM, FOOT_BODIES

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
        k
        for k in range(model.neq)
        if model.eq_type[k] == mujoco.mjtEq.mjEQ_CONNECT
        and model.eq_objtype[k] == mujoco.mjtObj.mjOBJ_BODY
        and model.eq_active0[k]
    ]


def _anchor_points(
    model: mujoco.MjModel, data: mujoco.MjData, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (m) of constraint k's anchor on body1 and on body2."""
    points = []
    for body, local in (
        (model.eq_obj1id[k], model.eq_data[k, 0:3]),
        (model.eq_obj2id[k], model.eq_data[k, 3:6]),
    ):
        points.append(data.xpos[body] + data.xmat[body].reshape(3, 3) @ local)
    return points[0], points[1]


class ChainSolver:
    """Gauss-Newton on the gaps of the ``connect`` constraints named, over the
    dofs of the joints ``free`` (the other joints keep their values).

    Analytic Jacobian (``mj_jac``) and the minimum-norm step (a rod's spin
    about its own axis is left alone); each step is scaled down to change no
    joint by more than ``max_step`` (rad), which keeps a warm start on its
    branch of the linkage.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        free: list[str],
        constraints: list[str],
        max_step: float = np.inf,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.max_step = max_step
        dofs = []
        for name in free:
            j = model.joint(name).id
            width = 3 if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1
            dofs.extend(range(model.jnt_dofadr[j], model.jnt_dofadr[j] + width))
        self.dofs = np.array(dofs, dtype=int)
        self.constraints = [model.equality(name).id for name in constraints]
        self.jacp = np.zeros((3, model.nv))
        self.jacp2 = np.zeros((3, model.nv))

    def solve(self, qpos: np.ndarray, max_iter: int = 50) -> np.ndarray | None:
        """The closed ``qpos`` near ``qpos`` (gap < CHAIN_TOLERANCE), or None."""
        model, data = self.model, self.data
        data.qpos[:] = qpos
        step = np.zeros(model.nv)
        for _ in range(max_iter):
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)  # mj_jac needs cdof and subtree_com
            residual, jacobian = [], []
            for k in self.constraints:
                p1, p2 = _anchor_points(model, data, k)
                mujoco.mj_jac(model, data, self.jacp, None, p1, model.eq_obj1id[k])
                mujoco.mj_jac(model, data, self.jacp2, None, p2, model.eq_obj2id[k])
                residual.append(p1 - p2)
                jacobian.append((self.jacp - self.jacp2)[:, self.dofs])
            r = np.concatenate(residual)
            if np.max(np.abs(r)) < CHAIN_TOLERANCE:
                return data.qpos.copy()
            delta = -np.linalg.lstsq(np.vstack(jacobian), r, rcond=None)[0]
            largest = np.max(np.abs(delta))
            if largest > self.max_step:
                delta *= self.max_step / largest
            step[self.dofs] = delta
            mujoco.mj_integratePos(model, data.qpos, step, 1.0)
        return None


def solve_chains(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    free: list[str],
    constraints: list[str],
    max_iter: int = 50,
    max_step: float = np.inf,
) -> np.ndarray:
    """:class:`ChainSolver` once: a new closed qpos; ``RuntimeError`` if it
    does not converge."""
    solved = ChainSolver(model, free, constraints, max_step).solve(qpos, max_iter)
    if solved is None:
        raise RuntimeError(f"closed chains {constraints} did not converge")
    return solved


def close_chains(model: mujoco.MjModel, qpos: np.ndarray, max_iter: int = 50) -> np.ndarray:
    """Solve the joints the nominal pose leaves free (rods, heel springs, toe
    motors) so that every connect constraint holds. Returns a new qpos;
    raises ``RuntimeError`` if it does not converge."""
    free = [
        model.joint(j).name
        for j in range(model.njnt)
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE
        and model.joint(j).name not in fig.NOMINAL_STANDING
    ]
    constraints = [model.equality(k).name for k in _connects(model)]
    return solve_chains(model, qpos, free, constraints, max_iter)


def lowest_foot_point(
    model: mujoco.MjModel, data: mujoco.MjData, normal: np.ndarray | None = None
) -> float:
    """Height (m) of the lowest point of the foot collision boxes along the unit
    ``normal`` (default: world z), from the kinematics in ``data``."""
    up = np.array([0.0, 0.0, 1.0]) if normal is None else np.asarray(normal, dtype=np.float64)
    feet = [model.body(name).id for name in FOOT_BODIES.values()]
    lowest = np.inf
    for g in range(model.ngeom):
        colliding = model.geom_contype[g] | model.geom_conaffinity[g]
        if model.geom_bodyid[g] not in feet or not colliding:
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            raise ValueError(f"foot geom {g} is not a box")
        # box support point along -up: centre minus the half-extents projected on up
        reach = np.abs(up @ data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]
        lowest = min(lowest, up @ data.geom_xpos[g] - reach)
    return float(lowest)


def ground_plane(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, float]:
    """The floor plane ``ground`` as (unit normal, offset): the points ``p`` with
    ``normal @ p == offset``, world frame; z = 0 where the model has none."""
    try:
        floor = model.geom(FLOOR_GEOM).id
    except KeyError:
        return np.array([0.0, 0.0, 1.0]), 0.0
    normal = data.geom_xmat[floor].reshape(3, 3)[:, 2].copy()
    return normal, float(normal @ data.geom_xpos[floor])


def standing_state(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """A standing state ``(qpos, qvel)`` of a Digit model (ours or Agility's).

    The base is upright at the origin, joints at the nominal standing angles,
    the closed chains solved (gap < 1e-10 m), and the base height chosen so
    the lowest foot point touches the floor plane (:func:`ground_plane`). On a
    slope the soles stay level, one edge of each on the slope; before, the
    lowest point was put at z = 0 on every terrain, 12–36 mm inside the
    slopes of ±8° to −12°. qvel is zero.
    """
    qpos = model.qpos0.copy()
    base_joint = model.body(BASE_BODY).jntadr[0]
    adr = model.jnt_qposadr[base_joint]
    qpos[adr : adr + 7] = (0.0, 0.0, fig.STANDING_BASE_HEIGHT, 1.0, 0.0, 0.0, 0.0)
    for name, angle in fig.NOMINAL_STANDING.items():
        qpos[model.joint(name).qposadr[0]] = angle
    qpos = close_chains(model, qpos)

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    normal, offset = ground_plane(model, data)
    qpos[adr + 2] -= (lowest_foot_point(model, data, normal) - offset) / normal[2]
    return qpos, np.zeros(model.nv)
