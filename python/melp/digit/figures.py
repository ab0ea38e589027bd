"""Figures of Agility Robotics' Digit v3 MuJoCo model, written as Python data.

The numbers are read off Agility's published ``digit-v3.xml`` (the reference).
Only the left limbs are written out; :mod:`melp.digit.model` mirrors them in the
sagittal (x-z) plane of the base to get the right limbs, exactly as the
reference does (its right side is the left side with ``y`` negated).

Conventions (those of the reference):

* lengths in m, masses in kg, inertias in kg m^2, angles in **degrees**;
* a body's ``pos``/``euler`` place its frame in its parent's frame, with
  intrinsic x-y-z Euler angles (MuJoCo ``eulerseq="xyz"``);
* ``com`` and ``inertia`` are the centre of mass and the full inertia tensor
  about it, in the body frame: ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)``;
* every joint sits at its body's origin and has the body's name;
* joint ``damping`` in N m s/rad, ``frictionloss`` in N m, ``armature`` in
  kg m^2, ``stiffness`` in N m/rad (spring rest angle 0).
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Joint:
    """A joint at the origin of its body, named like the body."""

    kind: str = "hinge"  # "hinge" or "ball"
    axis: Vec3 = (0.0, 0.0, 1.0)  # hinge axis, body frame
    range_deg: tuple[float, float] | None = None  # None: unlimited
    damping: float = 0.0
    frictionloss: float = 0.0
    armature: float = 0.0
    stiffness: float = 0.0


@dataclass(frozen=True)
class Shape:
    """A collision primitive; ``size`` follows MuJoCo's per-type meaning."""

    type: str  # "box", "cylinder", "capsule" or "sphere"
    size: tuple[float, ...]
    pos: Vec3
    euler: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Link:
    """A rigid body of the tree, named without its ``left-``/``right-`` prefix."""

    name: str
    parent: str
    pos: Vec3
    euler: Vec3
    mass: float = 0.0  # 0: a massless marker body (no inertial, no joint)
    com: Vec3 = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float, float, float, float] = (0.0,) * 6
    joint: Joint | None = None
    shapes: tuple[Shape, ...] = ()


# --- simulation options and contact parameters --------------------------------

TIMESTEP = 0.0005  # s
SOLVER_ITERATIONS = 50
GRAVITY: Vec3 = (0.0, 0.0, -9.806)  # m/s^2
NCONMAX = 100

FRICTION: Vec3 = (0.7, 0.01, 0.005)  # sliding, torsional, rolling
GEOM_SOLREF = (0.005, 1.0)  # every geom (the reference's default)
JOINT_SOLREF_LIMIT = (0.001, 1.0)  # every joint limit
EQUALITY_SOLREF = (0.001, 1.1)
EQUALITY_SOLIMP = (0.9, 0.95, 0.001, 0.1, 2.0)

# contype/conaffinity bits: the two legs collide with each other and with the
# base, arms and floor, but not with themselves.
BODY_COLLISION = (1, 1)  # base and arms
LEG_COLLISION = {"left": (4, 3), "right": (2, 1)}
FLOOR_COLLISION = (0, 15)  # the floor collides with everything
FLOOR_PRIORITY = 100  # the floor's friction/solref win in contacts

# --- the tree ---------------------------------------------------------------
# Links in depth-first order (the reference's body order); ``parent`` names the
# parent link (without side prefix) or "base".

_MOTOR = {"damping": 1.0, "frictionloss": 1.0}  # hip roll/yaw and toe motors
_ROD = Joint(kind="ball", damping=0.01)  # rod ends are passive ball joints
_TOE_OUTPUT = {  # toe-A and toe-B motor outputs are the same part
    "mass": 0.139557,
    "com": (0.005161, 1e-06, -0.002248),
    "inertia": (2.9e-05, 5.8e-05, 7.4e-05, 0.0, -4e-06, 0.0),
}

# the sole plate of the foot, in the toe-roll frame; its -z face is the sole
FOOT_BOX = Shape("box", (0.04, 0.1175, 0.0115), (0.0, -0.0437, -0.0255), (-60.0, 0.0, 0.0))

# a massless marker frame just under the sole: x forward, z normal to the sole
FOOT_MARKER = Link(
    name="foot", parent="toe-roll", pos=(0.0, -0.05456, -0.0315), euler=(-60.0, 0.0, -90.0)
)

BASE = Link(
    name="base",
    parent="world",
    pos=(0.0, 0.0, 0.0),
    euler=(0.0, 0.0, 0.0),
    mass=15.028392,
    com=(0.001637, 0.0002, 0.259307),
    inertia=(0.375905, 0.344193, 0.098732, -8.8e-05, 0.0085, 6.6e-05),
    shapes=(
        Shape("box", (0.0975, 0.087, 0.245), (0.008, 0.0, 0.21)),
        Shape("cylinder", (0.05, 0.0325), (0.02, 0.0, 0.49)),
    ),
)

LEFT_LEG: tuple[Link, ...] = (
    Link(
        name="hip-roll",
        parent="base",
        pos=(-0.001, 0.091, 0.0),
        euler=(21.5, -90.0, 0.0),
        mass=0.915088,
        com=(-0.001967, 0.000244, 0.031435),
        inertia=(0.001017, 0.001148, 0.000766, -3e-06, 1.3e-05, -4e-06),
        joint=Joint(range_deg=(-60.0, 60.0), armature=0.173824, **_MOTOR),
    ),
    Link(
        name="hip-yaw",
        parent="hip-roll",
        pos=(-0.0505, 0.0, 0.044),
        euler=(0.0, -90.0, 0.0),
        mass=0.818753,
        com=(1e-05, -0.001945, 0.042033),
        inertia=(0.001627, 0.001929, 0.00077, -1e-06, 2e-06, 5.3e-05),
        joint=Joint(range_deg=(-40.0, 40.0), armature=0.0679, **_MOTOR),
    ),
    Link(
        name="hip-pitch",
        parent="hip-yaw",
        pos=(0.0, 0.004, 0.068),
        euler=(90.0, 0.0, 135.0),
        mass=6.244279,
        com=(0.060537, 0.000521, -0.038857),
        inertia=(0.011533, 0.033345, 0.033958, -0.000171, 0.000148, 0.000178),
        joint=Joint(
            axis=(0.0, 0.0, -1.0),
            range_deg=(-60.0, 90.0),
            damping=1.0,
            frictionloss=0.5,
            armature=0.120473,
        ),
        shapes=(
            Shape("cylinder", (0.05, 0.072), (0.0, 0.0, -0.04)),
            Shape("cylinder", (0.05, 0.072), (0.12, 0.0, -0.04)),
            Shape("box", (0.06, 0.05, 0.072), (0.06, 0.0, -0.04)),
        ),
    ),
    Link(
        name="achilles-rod",
        parent="hip-pitch",
        pos=(0.0, 0.0, 0.046),
        euler=(4.09, 0.05, -82.27),
        mass=0.178148,
        com=(0.2506, 0.0, 0.0),
        inertia=(3e-06, 0.004501, 0.004501, 0.0, 0.0, 0.0),
        joint=_ROD,
        shapes=(Shape("capsule", (0.007, 0.25), (0.25, 0.0, 0.0), (4.0, 90.0, 0.0)),),
    ),
    Link(
        name="knee",
        parent="hip-pitch",
        pos=(0.12, 0.0, 0.0045),
        euler=(0.0, 0.0, -90.0),
        mass=1.227077,
        com=(0.045641, 0.042154, 0.001657),
        inertia=(0.002643, 0.005098, 0.007019, -0.001832, 6.6e-05, 4.5e-05),
        joint=Joint(range_deg=(-80.0, 58.4), damping=1.0, frictionloss=0.5, armature=0.120473),
    ),
    Link(
        name="shin",
        parent="knee",
        pos=(0.060677, 0.047406, 0.0),
        euler=(0.0, 0.0, 0.0),
        mass=0.895793,
        com=(0.174265, 0.010265, 0.00107),
        inertia=(0.001128, 0.022492, 0.022793, 0.001098, 0.000196, -3e-06),
        joint=Joint(stiffness=6000.0),  # the shin spring, unlimited
        shapes=(
            Shape("cylinder", (0.03, 0.1715), (0.23, 0.0, 0.0), (0.0, 90.0, 0.0)),
            Shape("cylinder", (0.05, 0.1), (0.125, 0.009, 0.0), (90.0, 84.0, -3.042764221e-14)),
        ),
    ),
    Link(
        name="tarsus",
        parent="shin",
        pos=(0.434759, 0.02, 0.0),
        euler=(0.0, 0.0, 103.0),
        mass=1.322865,
        com=(0.100777, -0.029183, 0.000678),
        inertia=(0.000932, 0.016409, 0.016501, 0.00061, 0.000102, 9e-06),
        joint=Joint(range_deg=(-50.3, 71.6)),
        shapes=(
            Shape("capsule", (0.02, 0.18), (0.21, -0.03, 0.0), (0.0, 90.0, 0.0)),
            Shape("box", (0.007, 0.07, 0.03), (-0.07, -0.012, 0.0), (5.0, 3.975693352e-16, 65.0)),
        ),
    ),
    Link(
        name="heel-spring",
        parent="tarsus",
        pos=(-0.01766, -0.029456, 0.00104),
        euler=(4.47, 0.32, 155.8),
        mass=0.230018,
        com=(0.049086, 0.004739, -4.5e-05),
        inertia=(5.5e-05, 0.00074, 0.000701, 1.5e-05, 1e-06, 0.0),
        joint=Joint(range_deg=(-6.0, 6.0), stiffness=4375.0),  # the heel spring
    ),
    Link(
        name="toe-A",
        parent="tarsus",
        pos=(0.059, -0.034, -0.0276),
        euler=(-180.0, 0.0, 88.96),
        joint=Joint(range_deg=(-46.2755, 44.9815), armature=0.036089, **_MOTOR),
        **_TOE_OUTPUT,
    ),
    Link(
        name="toe-A-rod",
        parent="toe-A",
        pos=(0.057, 0.0, -0.008),
        euler=(0.34, 2.14, -88.45),
        mass=0.090983,
        com=(0.171071, 0.0, 0.0),
        inertia=(1e-06, 0.001182, 0.001182, 0.0, 0.0, 0.0),
        joint=_ROD,
        shapes=(Shape("capsule", (0.007, 0.17), (0.17, 0.0, 0.0), (4.0, 90.0, 0.0)),),
    ),
    Link(
        name="toe-B",
        parent="tarsus",
        pos=(0.111, -0.034, 0.0276),
        euler=(0.0, 0.0, -88.96),
        joint=Joint(range_deg=(-45.8918, 45.5476), armature=0.036089, **_MOTOR),
        **_TOE_OUTPUT,
    ),
    Link(
        name="toe-B-rod",
        parent="toe-B",
        pos=(0.057, 0.0, -0.008),
        euler=(-0.22, -3.08, 88.34),
        mass=0.079507,
        com=(0.142991, 0.0, 0.0),
        inertia=(1e-06, 0.000768, 0.000768, 0.0, 0.0, 0.0),
        joint=_ROD,
        shapes=(Shape("capsule", (0.007, 0.144), (0.144, 0.0, 0.0), (4.0, 90.0, 0.0)),),
    ),
    Link(
        name="toe-pitch",
        parent="tarsus",
        pos=(0.408, -0.04, 0.0),
        euler=(0.0, 0.0, 71.75),
        mass=0.043881,
        com=(-0.000141, 2e-06, 3e-06),
        inertia=(5e-06, 8e-06, 4e-06, 0.0, 0.0, 0.0),
        joint=Joint(range_deg=(-44.0, 34.0)),
    ),
    Link(
        name="toe-roll",
        parent="toe-pitch",
        pos=(0.0, 0.0, 0.0),
        euler=(0.0, 90.0, 0.0),
        mass=0.531283,
        com=(9e-06, -0.028084, -0.023204),
        inertia=(0.00187, 0.001616, 0.000843, 0.0, 0.0, 0.000566),
        joint=Joint(range_deg=(-37.0, 33.0)),
        shapes=(FOOT_BOX,),
    ),
    FOOT_MARKER,
)

LEFT_ARM: tuple[Link, ...] = (
    Link(
        name="shoulder-roll",
        parent="base",
        pos=(-0.001, 0.12, 0.4),
        euler=(-10.0, -90.0, 0.0),
        mass=0.535396,
        com=(-0.000819, -0.003158, 0.023405),
        inertia=(0.000704, 0.00075, 0.000298, 1.4e-05, 1.2e-05, 3.5e-05),
        joint=Joint(range_deg=(-75.0, 75.0), damping=2.0, frictionloss=2.0, armature=0.173824),
    ),
    Link(
        name="shoulder-pitch",
        parent="shoulder-roll",
        pos=(-0.00317, -0.011055, 0.0555),
        euler=(90.0, -16.0, -45.0),
        mass=1.440357,
        com=(-4.2e-05, -0.061882, -0.073788),
        inertia=(0.006761, 0.002087, 0.005778, -6e-06, -3e-06, -0.002046),
        joint=Joint(
            axis=(0.0, 0.0, -1.0),
            range_deg=(-145.0, 145.0),
            damping=2.0,
            frictionloss=2.0,
            armature=0.173824,
        ),
        shapes=(Shape("cylinder", (0.038, 0.07), (0.0, -0.093, -0.1), (90.0, 0.0, 0.0)),),
    ),
    Link(
        name="shoulder-yaw",
        parent="shoulder-pitch",
        pos=(0.0, -0.165, -0.1),
        euler=(90.0, 0.0, 0.0),
        mass=1.065387,
        com=(-3e-05, 0.001937, 0.11407),
        inertia=(0.006967, 0.007003, 0.000673, -1e-06, -1e-06, -1.5e-05),
        joint=Joint(range_deg=(-100.0, 100.0), damping=1.0, frictionloss=2.0, armature=0.0679),
        shapes=(
            Shape("cylinder", (0.038, 0.0675), (0.0, 0.0, 0.092558)),
            Shape("cylinder", (0.03, 0.04), (0.0, 0.0035, 0.185), (90.0, 1.590277341e-15, 22.5)),
        ),
    ),
    Link(
        name="elbow",
        parent="shoulder-yaw",
        pos=(0.0, -0.0385, 0.185),
        euler=(90.0, 1.590277341e-15, 22.5),
        mass=0.550582,
        com=(0.107996, 0.000521, -0.017765),
        inertia=(0.000476, 0.009564, 0.009437, -2.9e-05, 0.001403, 9e-06),
        joint=Joint(range_deg=(-77.5, 77.5), damping=1.0, frictionloss=2.0, armature=0.173824),
        shapes=(
            Shape("cylinder", (0.013, 0.1565), (0.184, 0.01, -0.026), (170.0, 78.0, -180.0)),
            Shape("sphere", (0.015,), (0.37937, 0.0, -0.061912)),
        ),
    ),
    Link(name="hand", parent="elbow", pos=(0.369, 0.0, -0.07912), euler=(90.0, 0.0, -10.0)),
)

# --- closed chains: (name, body1, body2, anchor in body1's frame, m) ----------
# Each ball-jointed rod's free end is pinned to a point of another body.
LEFT_CONNECTS: tuple[tuple[str, str, str, Vec3], ...] = (
    ("achilles-rod", "heel-spring", "achilles-rod", (0.113789, -0.011056, 0.0)),
    ("toe-A-rod", "toe-roll", "toe-A-rod", (0.0179, -0.009551, -0.054164)),
    ("toe-B-rod", "toe-roll", "toe-B-rod", (-0.0181, -0.009551, -0.054164)),
)

# --- motors: (joint, gear, |ctrl| limit) per side, in the reference's order ------
# ctrl is the motor-side torque (N m); joint torque = gear * ctrl.
LEG_MOTORS: tuple[tuple[str, float, float], ...] = (
    ("hip-roll", 80.0, 1.583530725),
    ("hip-yaw", 50.0, 1.58353072),
    ("hip-pitch", 16.0, 13.557993625),
    ("knee", 16.0, 14.457309375),
    ("toe-A", 50.0, 0.8395188400000001),
    ("toe-B", 50.0, 0.8395188400000001),
)
ARM_MOTORS: tuple[tuple[str, float, float], ...] = (
    ("shoulder-roll", 80.0, 1.583530725),
    ("shoulder-pitch", 80.0, 1.583530725),
    ("shoulder-yaw", 50.0, 1.58353072),
    ("elbow", 80.0, 1.583530725),
)

# --- nominal standing pose (rad), from Agility; the closed chains still need ---
# solving (see melp.digit.standing). Right values are given, not mirrored.
STANDING_BASE_HEIGHT = 1.03  # m, before the feet are put on the ground
NOMINAL_STANDING: dict[str, float] = {
    "left-hip-roll": 0.302,
    "right-hip-roll": -0.308,
    "left-hip-yaw": -0.03,
    "right-hip-yaw": 0.0147,
    "left-hip-pitch": 0.335,
    "right-hip-pitch": -0.308,
    "left-knee": 0.366,
    "right-knee": -0.367,
    "left-shin": -0.0129,
    "right-shin": 0.012,
    "left-tarsus": -0.339,
    "right-tarsus": 0.340,
    "left-toe-pitch": 0.149,
    "right-toe-pitch": -0.122,
    "left-toe-roll": -0.082,
    "right-toe-roll": 0.0787,
    "left-shoulder-roll": -0.15,
    "right-shoulder-roll": 0.15,
    "left-shoulder-pitch": 1.08,
    "right-shoulder-pitch": -1.1,
    "left-shoulder-yaw": 0.0,
    "right-shoulder-yaw": 0.0,
    "left-elbow": -0.145,
    "right-elbow": 0.145,
}
