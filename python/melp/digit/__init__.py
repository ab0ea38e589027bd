"""Digit v3 in MuJoCo: the project's own model (or Agility's) and a standing state.

    import mujoco
    from melp.digit import load_model, standing_state

    model = load_model()                  # embedded model; load_model("digit-v3.xml")
    data = mujoco.MjData(model)           #   loads Agility's file instead
    data.qpos, data.qvel = standing_state(model)
    mujoco.mj_forward(model, data)
    data.sensor("base-quat").data         # IMU on the base, see IMU_SENSORS

Rules that matter:

* Both models get the same hopping features (:func:`add_hopping_features`):
  sites ``base-imu``, ``left-sole``/``right-sole``, IMU sensors on the base,
  shin-spring jointpos sensors, and a floor plane ``ground`` at z = 0.
* ``build_spec(path)`` returns the uncompiled ``mujoco.MjSpec`` so callers can
  edit it (e.g. the floor, for terrain) before ``spec.compile()``.
* A missing file or a model lacking a Digit joint, body or motor raises
  ``ValueError`` naming it.
* Units SI, angles of the model in rad; ``ctrl`` is motor torque (N m), the
  joint torque is ``gear * ctrl``. Joint, body and motor names are Agility's
  (``left-knee``, ...); the base's free joint is unnamed and comes first.
"""

from .model import (
    ARM_JOINTS,
    BASE_BODY,
    BASE_SITE,
    FLOOR_GEOM,
    FOOT_BODIES,
    FOOT_SITES,
    IMU_SENSORS,
    JOINT_NAMES,
    LEG_JOINTS,
    MOTOR_NAMES,
    SIDES,
    SPRING_JOINTS,
    SPRING_SENSORS,
    add_hopping_features,
    build_digit_spec,
    build_spec,
    load_model,
)
from .standing import connect_residuals, lowest_foot_point, standing_state

__all__ = [
    "ARM_JOINTS",
    "BASE_BODY",
    "BASE_SITE",
    "FLOOR_GEOM",
    "FOOT_BODIES",
    "FOOT_SITES",
    "IMU_SENSORS",
    "JOINT_NAMES",
    "LEG_JOINTS",
    "MOTOR_NAMES",
    "SIDES",
    "SPRING_JOINTS",
    "SPRING_SENSORS",
    "add_hopping_features",
    "build_digit_spec",
    "build_spec",
    "connect_residuals",
    "load_model",
    "lowest_foot_point",
    "standing_state",
]

from .kinematics import (  # noqa: E402
    ankle_transmission,
    fit_ankle_transmission,
    fit_tarsus_coupling,
    leg_description,
    leg_kinematics,
)

__all__ += [
    "ankle_transmission",
    "fit_ankle_transmission",
    "fit_tarsus_coupling",
    "leg_description",
    "leg_kinematics",
]

from .symmetry import mirror_ctrl, mirror_state  # noqa: E402

__all__ += ["mirror_ctrl", "mirror_state"]
