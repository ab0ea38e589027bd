"""Build the project's Digit v3 model on ``mujoco.MjSpec``, or load Agility's.

The embedded model is built from :mod:`melp.digit.figures`: the base, then the
left leg and left arm as written there, then the right leg and right arm as
their mirror images in the base's x-z plane. Either model then gets the same
hopping features (:func:`add_hopping_features`): foot and base sites, an IMU
on the base, shin-spring sensors and, where missing, a floor.

World frame: z up, the floor is the plane z = 0.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import mujoco
import numpy as np

from melp._core import MIRROR_AXIAL_SIGN, MIRROR_HINGE_SIGN, MIRROR_POLAR_SIGN

from . import figures as fig
from .figures import Joint, Link, Shape

SIDES = ("left", "right")


def _joint_names(links: tuple[Link, ...], side: str) -> tuple[str, ...]:
    return tuple(f"{side}-{link.name}" for link in links if link.joint is not None)


LEG_JOINTS: dict[str, tuple[str, ...]] = {s: _joint_names(fig.LEFT_LEG, s) for s in SIDES}
"""Per side, the 14 leg joints in model order (hinges, and the 3 rod ball joints)."""
ARM_JOINTS: dict[str, tuple[str, ...]] = {s: _joint_names(fig.LEFT_ARM, s) for s in SIDES}
"""Per side, the 4 arm joints in model order."""
JOINT_NAMES: tuple[str, ...] = tuple(name for s in SIDES for name in LEG_JOINTS[s] + ARM_JOINTS[s])
"""The 36 named joints in model order; the base's free joint (first) is unnamed."""
MOTOR_NAMES: tuple[str, ...] = tuple(
    f"{s}-{joint}" for s in SIDES for joint, _, _ in fig.LEG_MOTORS + fig.ARM_MOTORS
)
"""The 20 motors in the reference's actuator order; each is named like its joint."""
SPRING_JOINTS: dict[str, str] = {s: f"{s}-shin" for s in SIDES}
"""Per side, the shin-spring joint (stiffness 6000 N m/rad, rest angle 0)."""

BASE_BODY = "base"
FOOT_BODIES: dict[str, str] = {s: f"{s}-toe-roll" for s in SIDES}
"""Per side, the body carrying the foot's sole plate."""
FLOOR_GEOM = "ground"
"""Name of the floor plane, in both models (a terrain option edits it)."""
BASE_SITE = "base-imu"
"""Site at the base-body origin, axes of the base body; the IMU sensors use it."""
FOOT_SITES: dict[str, str] = {s: f"{s}-sole" for s in SIDES}
"""Per side, a site at the sole centre on the toe-roll body: x forward, z normal
to the sole, pointing out of the foot (up when the foot is flat)."""
IMU_SENSORS: dict[str, str] = {
    "quat": "base-quat",  # framequat of BASE_SITE, world frame (w, x, y, z)
    "gyro": "base-gyro",  # angular velocity, site frame, rad/s
    "velocimeter": "base-velocimeter",  # linear velocity, site frame, m/s
    "accelerometer": "base-accelerometer",  # proper acceleration, site frame, m/s^2
    "pos": "base-pos",  # framepos of BASE_SITE, world frame, m
}
"""IMU-style sensors on the base, by kind."""
SPRING_SENSORS: dict[str, str] = {s: f"{s}-shin-pos" for s in SIDES}
"""Per side, a jointpos sensor on the shin spring (rad; 0 at rest)."""

REQUIRED_JOINTS: tuple[str, ...] = JOINT_NAMES
REQUIRED_BODIES: tuple[str, ...] = (BASE_BODY, *FOOT_BODIES.values())

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}
_JOINT_TYPES = {"hinge": mujoco.mjtJoint.mjJNT_HINGE, "ball": mujoco.mjtJoint.mjJNT_BALL}
_VISUAL_GROUP = 2  # stick-figure links, non-colliding
_VISUAL_RGBA = (0.9, 0.5, 0.1, 1.0)


# --- mirroring --------------------------------------------------------------


# The signs are the core's (digit_control::mirror): the one statement of the mirror.
_POLAR = tuple(MIRROR_POLAR_SIGN)
_AXIAL = tuple(MIRROR_AXIAL_SIGN)


def _flip(v: tuple[float, ...]) -> tuple[float, float, float]:
    """Mirror a point or direction in the x-z plane: negate y (a polar vector)."""
    return (_POLAR[0] * v[0], _POLAR[1] * v[1], _POLAR[2] * v[2])


def _flip_euler(e: tuple[float, ...]) -> tuple[float, float, float]:
    """Mirror an x-y-z Euler rotation R into S R S with S = diag(1, -1, 1): the
    angles change as an axial vector does."""
    return (_AXIAL[0] * e[0], _AXIAL[1] * e[1], _AXIAL[2] * e[2])


def mirrored(link: Link) -> Link:
    """The mirror image of ``link`` in its parent's x-z plane.

    Positions and directions get y negated, rotations R become S R S
    (S = diag(1, -1, 1)), the inertia tensor S I S, and hinge angles change
    sign (the range (lo, hi) becomes (-hi, -lo)).
    """
    joint = link.joint
    if joint is not None:
        lo_hi = joint.range_deg
        joint = dataclasses.replace(
            joint,
            axis=_flip(joint.axis),
            range_deg=None
            if lo_hi is None
            else tuple(sorted(MIRROR_HINGE_SIGN * v for v in lo_hi)),
        )
    ixx, iyy, izz, ixy, ixz, iyz = link.inertia
    return dataclasses.replace(
        link,
        pos=_flip(link.pos),
        euler=_flip_euler(link.euler),
        com=_flip(link.com),
        inertia=(
            ixx,
            iyy,
            izz,
            _POLAR[0] * _POLAR[1] * ixy,
            _POLAR[0] * _POLAR[2] * ixz,
            _POLAR[1] * _POLAR[2] * iyz,
        ),  # S I S
        joint=joint,
        shapes=tuple(
            dataclasses.replace(s, pos=_flip(s.pos), euler=_flip_euler(s.euler))
            for s in link.shapes
        ),
    )


# --- building the embedded model ----------------------------------------------


def _add_shape(body: mujoco.MjsBody, shape: Shape, collision: tuple[int, int]) -> None:
    size = list(shape.size) + [0.0] * (3 - len(shape.size))
    body.add_geom(
        type=_GEOM_TYPES[shape.type],
        size=size,
        pos=shape.pos,
        euler=shape.euler,
        contype=collision[0],
        conaffinity=collision[1],
        condim=3,
        friction=fig.FRICTION,
        solref=fig.GEOM_SOLREF,
    )


def _add_joint(body: mujoco.MjsBody, name: str, joint: Joint) -> None:
    body.add_joint(
        name=name,
        type=_JOINT_TYPES[joint.kind],
        axis=joint.axis,
        limited=mujoco.mjtLimited.mjLIMITED_FALSE
        if joint.range_deg is None
        else mujoco.mjtLimited.mjLIMITED_TRUE,
        range=joint.range_deg or (0.0, 0.0),
        damping=joint.damping,
        frictionloss=joint.frictionloss,
        armature=joint.armature,
        stiffness=joint.stiffness,
        solref_limit=fig.JOINT_SOLREF_LIMIT,
    )


def _add_link(
    parent: mujoco.MjsBody, link: Link, name: str, collision: tuple[int, int]
) -> mujoco.MjsBody:
    body = parent.add_body(name=name, pos=link.pos, euler=link.euler)
    if link.mass > 0:
        body.mass = link.mass
        body.ipos = link.com
        body.fullinertia = link.inertia
        body.explicitinertial = True
    if link.joint is not None:
        _add_joint(body, name, link.joint)
    for shape in link.shapes:
        _add_shape(body, shape, collision)
    # a visual stick from the parent's origin to this body's origin
    if link.mass > 0 and np.linalg.norm(link.pos) > 1e-3:
        parent.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=(0.0, 0.0, 0.0, *link.pos),
            size=(0.012, 0.0, 0.0),
            contype=0,
            conaffinity=0,
            group=_VISUAL_GROUP,
            rgba=_VISUAL_RGBA,
        )
    return body


def _add_limb(
    base: mujoco.MjsBody, links: tuple[Link, ...], side: str, collision: tuple[int, int]
) -> None:
    bodies = {"base": base}
    for link in links:
        placed = mirrored(link) if side == "right" else link
        bodies[link.name] = _add_link(bodies[link.parent], placed, f"{side}-{link.name}", collision)


def _add_floor(spec: mujoco.MjSpec) -> None:
    spec.worldbody.add_geom(
        name=FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=(0.0, 0.0, 1.0),
        contype=fig.FLOOR_COLLISION[0],
        conaffinity=fig.FLOOR_COLLISION[1],
        condim=3,
        friction=fig.FRICTION,
        priority=fig.FLOOR_PRIORITY,
        solref=fig.GEOM_SOLREF,
        rgba=(0.25, 0.25, 0.25, 1.0),
    )


def build_digit_spec() -> mujoco.MjSpec:
    """The embedded Digit v3 model, as Agility defines it (robot and floor).

    Same kinematic tree, names, inertias, joint and contact parameters,
    closed chains, motors and solver options as the reference; primitive
    stick-figure visuals instead of meshes. No hopping features.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "digit-v3-melp"
    spec.compiler.degree = True
    spec.compiler.eulerseq = "xyz"
    spec.option.timestep = fig.TIMESTEP
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.iterations = fig.SOLVER_ITERATIONS
    spec.option.gravity = fig.GRAVITY
    spec.nconmax = fig.NCONMAX

    _add_floor(spec)
    base_link = fig.BASE
    base = spec.worldbody.add_body(
        name=BASE_BODY,
        mass=base_link.mass,
        ipos=base_link.com,
        fullinertia=base_link.inertia,
        explicitinertial=True,
    )
    base.add_freejoint().solref_limit = fig.JOINT_SOLREF_LIMIT
    for shape in base_link.shapes:
        _add_shape(base, shape, fig.BODY_COLLISION)
    for side in SIDES:
        _add_limb(base, fig.LEFT_LEG, side, fig.LEG_COLLISION[side])
        _add_limb(base, fig.LEFT_ARM, side, fig.BODY_COLLISION)

    for side in SIDES:
        for name, body1, body2, anchor in fig.LEFT_CONNECTS:
            connect = spec.add_equality(
                name=f"{side}-{name}",
                type=mujoco.mjtEq.mjEQ_CONNECT,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1=f"{side}-{body1}",
                name2=f"{side}-{body2}",
                solref=fig.EQUALITY_SOLREF,
                solimp=fig.EQUALITY_SOLIMP,
            )
            connect.data[:3] = anchor if side == "left" else _flip(anchor)
    for side in SIDES:
        for joint, gear, limit in fig.LEG_MOTORS + fig.ARM_MOTORS:
            name = f"{side}-{joint}"
            motor = spec.add_actuator(
                name=name,
                target=name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gear=[gear, 0.0, 0.0, 0.0, 0.0, 0.0],
                ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                ctrlrange=(-limit, limit),
            )
            motor.set_to_motor()
    return spec


# --- hopping features (both models) -----------------------------------------


def _quat(euler_deg: tuple[float, ...]) -> np.ndarray:
    """Quaternion (w, x, y, z) of intrinsic x-y-z Euler angles in degrees."""
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.deg2rad(euler_deg), "xyz")
    return quat


def _foot_box(side: str) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """The foot box of ``side`` in the toe-roll frame: centre (m), rotation
    matrix (box axes as columns) and half-sizes (m)."""
    box = fig.FOOT_BOX
    if side == "right":
        box = dataclasses.replace(box, pos=_flip(box.pos), euler=_flip_euler(box.euler))
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, _quat(box.euler))
    return np.array(box.pos), rotation.reshape(3, 3), box.size


def _sole_frame(side: str) -> tuple[np.ndarray, np.ndarray]:
    """Sole-centre position (m) and orientation quaternion in the toe-roll frame.

    The sole is the -z face of the foot box; the frame has the orientation of
    the reference's ``foot`` marker body (x forward along the foot, z normal).
    """
    centre, rotation, size = _foot_box(side)
    foot = fig.FOOT_MARKER if side == "left" else mirrored(fig.FOOT_MARKER)
    return centre - rotation[:, 2] * size[2], _quat(foot.euler)


def sole_corners(side: str = "left") -> np.ndarray:
    """The four corners of a sole (the -z face of the foot box), (4, 3), in
    metres in the toe-roll body's frame, the same in both models. The phase
    controller finds a foot's height above the ground from them."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    centre, rotation, (sx, sy, sz) = _foot_box(side)
    face = np.array([[x, y, -sz] for x in (-sx, sx) for y in (-sy, sy)])
    return centre + face @ rotation.T


def _check_required(spec: mujoco.MjSpec, source: str) -> None:
    missing = [f"joint '{j}'" for j in REQUIRED_JOINTS if spec.joint(j) is None]
    missing += [f"body '{b}'" for b in REQUIRED_BODIES if spec.body(b) is None]
    missing += [f"motor '{a}'" for a in MOTOR_NAMES if spec.actuator(a) is None]
    if missing:
        raise ValueError(f"{source} is not a Digit v3 model: missing {', '.join(missing)}")


def add_hopping_features(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Add what the hopping environment needs to a Digit spec, in place.

    Adds :data:`BASE_SITE` and :data:`FOOT_SITES`, the :data:`IMU_SENSORS` on
    the base site, the :data:`SPRING_SENSORS` and, if the world has no plane,
    a floor named :data:`FLOOR_GEOM` at z = 0. Call it once per spec; returns
    ``spec``. Raises ``ValueError`` if a required joint, body or motor is missing.
    """
    _check_required(spec, f"spec '{spec.modelname}'")
    if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in spec.worldbody.geoms):
        _add_floor(spec)

    spec.body(BASE_BODY).add_site(name=BASE_SITE, size=(0.02, 0.0, 0.0), group=4)
    for side in SIDES:
        pos, quat = _sole_frame(side)
        spec.body(FOOT_BODIES[side]).add_site(
            name=FOOT_SITES[side], pos=pos, quat=quat, size=(0.01, 0.0, 0.0), group=4
        )

    s = mujoco.mjtSensor
    site = mujoco.mjtObj.mjOBJ_SITE
    for kind, sensor_type in (
        ("quat", s.mjSENS_FRAMEQUAT),
        ("gyro", s.mjSENS_GYRO),
        ("velocimeter", s.mjSENS_VELOCIMETER),
        ("accelerometer", s.mjSENS_ACCELEROMETER),
        ("pos", s.mjSENS_FRAMEPOS),
    ):
        spec.add_sensor(name=IMU_SENSORS[kind], type=sensor_type, objtype=site, objname=BASE_SITE)
    for side in SIDES:
        spec.add_sensor(
            name=SPRING_SENSORS[side],
            type=s.mjSENS_JOINTPOS,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=SPRING_JOINTS[side],
        )
    return spec


# --- public entry points ----------------------------------------------------


def build_spec(path: str | os.PathLike[str] | None = None) -> mujoco.MjSpec:
    """A Digit v3 spec with the hopping features, not yet compiled.

    ``path=None`` builds the embedded model; otherwise ``path`` is Agility's
    ``digit-v3.xml`` (meshes resolved relative to the file; a relative path is
    relative to the working directory). Edit the result (e.g. the floor
    :data:`FLOOR_GEOM`) before ``spec.compile()``.

    Raises ``ValueError`` if the file does not exist or is not a Digit model.
    """
    if path is None:
        return add_hopping_features(build_digit_spec())
    file = Path(path)
    if not file.is_file():
        raise ValueError(f"Digit model file not found: '{file}'")
    spec = mujoco.MjSpec.from_file(str(file))
    _check_required(spec, f"'{file}'")
    return add_hopping_features(spec)


def load_model(path: str | os.PathLike[str] | None = None) -> mujoco.MjModel:
    """The compiled Digit v3 model with the hopping features; see :func:`build_spec`."""
    return build_spec(path).compile()
