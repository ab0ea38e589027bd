"""Tests of melp.digit.kinematics and the Rust LegKinematics / AnkleTransmission:
the IK against MuJoCo's own forward kinematics of the closed chains, the
ankle transmission against MuJoCo's toe linkage, both legs, bad input.

The reference-model variants need Agility's ``digit-v3.xml``: set
MELP_REFERENCE_DIGIT to its path. Without it they are skipped; with it they
never skip.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import pytest

from melp import _core
from melp.digit import kinematics as kin
from melp.digit import load_model

SIDES = ("left", "right")
SIGN = {"left": 1.0, "right": -1.0}

# The flight workspace of eqs. (10)-(12), foot relative to the base: x within
# +-0.3 m, |y| in [0.05, 0.2] m on the leg's side, z around Z_off = -1.0 m.
# Digit reaches z = -1.075 m over the whole x-y box (not -1.1 m at |x| = 0.3 m).
WORKSPACE_X = (-0.3, 0.3)
WORKSPACE_Y = (0.05, 0.2)
WORKSPACE_Z = (-1.075, -0.9)
HIP_YAW = 0.15  # rad, the hip yaw is drawn in +-HIP_YAW
TARGETS_PER_LEG = 60
ANKLE_SAMPLES_PER_LEG = 100
NOMINAL_Q = np.array([0.302, -0.03, 0.335, 0.366])  # left standing angles, the IK guess


@pytest.fixture(scope="module", params=["embedded", "reference"])
def any_model(request: pytest.FixtureRequest) -> mujoco.MjModel:
    return request.getfixturevalue("ours" if request.param == "embedded" else "reference")


def _joint(model: mujoco.MjModel, qpos: np.ndarray, name: str) -> float:
    return float(qpos[model.joint(name).qposadr[0]])


def _mujoco_foot(model: mujoco.MjModel, side: str, q: np.ndarray) -> np.ndarray:
    """MuJoCo's sole position in the base frame with the leg's chains closed at ``q``."""
    data = mujoco.MjData(model)
    data.qpos[:] = kin.closed_leg_qpos(model, side, q)
    mujoco.mj_kinematics(model, data)
    return kin.sole_in_base(model, data, side)


def test_tarsus_coupling_fits_mujoco_and_does_not_depend_on_the_hip_joints(
    any_model: mujoco.MjModel,
) -> None:
    fit = kin.fit_tarsus_coupling(any_model)
    assert fit.max_error < 2e-5  # rad (measured 1.15e-5 on both models)
    lo, hi = fit.knee_range
    assert lo < -1.0 and hi > 0.8  # the knee's working range is covered
    rng = np.random.default_rng(1)
    for knee in np.linspace(lo, hi, 5):
        tarsi = []
        for _ in range(3):
            q = [rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 1.0), knee]
            tarsi.append(
                _joint(any_model, kin.closed_leg_qpos(any_model, "left", q), "left-tarsus")
            )
        assert np.ptp(tarsi) < 1e-12  # measured 1e-14 rad
        fitted = np.polynomial.polynomial.polyval(knee, fit.coefficients)
        assert abs(fitted - tarsi[0]) < 1e-5  # measured 5.8e-6 rad


def test_ik_round_trip_through_mujoco_is_within_5_um_over_the_flight_workspace(
    any_model: mujoco.MjModel,
) -> None:
    leg = kin.leg_kinematics(any_model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for side in SIDES:
        s = SIGN[side]
        for _ in range(TARGETS_PER_LEG):
            target = np.array(
                [
                    rng.uniform(*WORKSPACE_X),
                    s * rng.uniform(*WORKSPACE_Y),
                    rng.uniform(*WORKSPACE_Z),
                ]
            )
            hip_yaw = rng.uniform(-HIP_YAW, HIP_YAW)
            q, residual, converged = leg.inverse(target, hip_yaw, s * NOMINAL_Q, side=side)
            assert converged and residual <= 1e-6, (side, target, residual)
            assert q[1] == hip_yaw
            mujoco_foot = _mujoco_foot(any_model, side, q)  # the right leg's own angles
            worst = max(worst, float(np.linalg.norm(mujoco_foot - target)))
            # the tarsus fit's error, measured 1.9 um at worst
            assert np.linalg.norm(leg.foot_position(q, side=side) - mujoco_foot) < 4e-6
    assert worst <= 5e-6, f"worst round-trip error {worst * 1e6:.2f} um"  # measured 2.2 um


def test_ik_solutions_respect_the_joint_ranges_and_unreachable_targets_do_not_converge(
    ours: mujoco.MjModel,
) -> None:
    leg = kin.leg_kinematics(ours)
    lo, hi = leg.ranges.T
    for side in SIDES:
        s = SIGN[side]
        target = np.array([0.0, s * 0.1, -1.4])  # beyond the leg's reach
        q, residual, converged = leg.inverse(target, 0.0, s * NOMINAL_Q, side=side)
        assert not converged and residual > 0.2
        mirrored = s * q  # the left-leg angles it mirrors
        assert np.all(mirrored >= lo - 1e-12) and np.all(mirrored <= hi + 1e-12)
    q, _, _ = leg.inverse([0.0, 0.1, -1.0], 5.0, NOMINAL_Q)
    assert q[1] == hi[1]  # the hip yaw is clamped too


def test_right_leg_kinematics_is_the_mirror_image_of_the_left_in_mujoco(
    ours: mujoco.MjModel,
) -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = NOMINAL_Q + rng.uniform(-0.3, 0.3, size=4)
        left = _mujoco_foot(ours, "left", q)
        right = _mujoco_foot(ours, "right", -q)  # mirror_joints(q) = -q
        np.testing.assert_allclose(right, left * [1.0, -1.0, 1.0], rtol=0, atol=1e-14)


def _ankle_errors(model: mujoco.MjModel, side: str, samples: int) -> tuple[float, int]:
    """Largest |toe angle - desired| (rad) over the reachable random samples, and their count."""
    transmission = kin.ankle_transmission(model)
    fit = kin.fit_ankle_transmission(model)
    s = SIGN[side]
    motor_lo = np.array([r[0] if s > 0 else -r[1] for r in fit.motor_ranges])
    motor_hi = np.array([r[1] if s > 0 else -r[0] for r in fit.motor_ranges])
    rng = np.random.default_rng(3)
    worst, reachable = 0.0, 0
    for _ in range(samples):
        desired = s * np.array([rng.uniform(*fit.pitch_range), rng.uniform(*fit.roll_range)])
        exact = kin.close_ankle(model, side, toe=tuple(desired))  # the motors that reach it
        exact_motors = np.array([_joint(model, exact, f"{side}-toe-{m}") for m in "AB"])
        if np.any(exact_motors < motor_lo) or np.any(exact_motors > motor_hi):
            continue  # beyond the motors' ranges
        reachable += 1
        motors = transmission.motor_targets(*desired, side=side)
        solved = kin.close_ankle(model, side, motors=motors, qpos=exact)
        toe = [_joint(model, solved, f"{side}-toe-{j}") for j in ("pitch", "roll")]
        worst = max(worst, float(np.max(np.abs(np.subtract(toe, desired)))))
    return worst, reachable


def test_ankle_transmission_error_is_below_0_015_degrees_over_the_reachable_ankle_range(
    any_model: mujoco.MjModel,
) -> None:
    for side in SIDES:
        worst, reachable = _ankle_errors(any_model, side, ANKLE_SAMPLES_PER_LEG)
        assert reachable >= 0.9 * ANKLE_SAMPLES_PER_LEG  # the motors reach most of the box
        # measured 0.0072 deg on both legs of both models
        assert np.rad2deg(worst) <= 0.015, f"{side}: {np.rad2deg(worst):.4f} deg"


def test_fits_are_cached_per_model_and_fast(ours: mujoco.MjModel) -> None:
    fresh = load_model()  # same arrays: the same cached fits
    assert kin.fit_ankle_transmission(fresh) is kin.fit_ankle_transmission(ours)
    assert kin.fit_tarsus_coupling(fresh) is kin.fit_tarsus_coupling(ours)
    started = time.perf_counter()
    kin.leg_kinematics(fresh)
    kin.ankle_transmission(fresh)
    assert time.perf_counter() - started < 0.1


def test_leg_description_reads_the_chain_of_the_model(ours: mujoco.MjModel) -> None:
    description = kin.leg_description(ours)
    assert description["positions"].shape == (8, 3)
    assert description["quaternions"].shape == (8, 4)
    assert description["axes"].shape == (8, 3)
    np.testing.assert_allclose(description["axes"][2], [0.0, 0.0, -1.0])  # hip pitch
    np.testing.assert_allclose(description["positions"][0], [-0.001, 0.091, 0.0])
    knee_range = kin.fit_tarsus_coupling(ours).knee_range
    np.testing.assert_allclose(description["ranges"][3], knee_range)


# --- bad input ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def description(ours: mujoco.MjModel) -> dict[str, np.ndarray]:
    return kin.leg_description(ours)


@pytest.mark.parametrize(
    ("argument", "value"),
    [
        ("positions", np.zeros((7, 3))),
        ("positions", np.zeros((8, 2))),
        ("quaternions", np.zeros((8, 4))),
        ("axes", np.full((8, 3), np.nan)),
        ("sole", np.zeros(2)),
        ("tarsus", np.zeros(0)),
        ("ranges", np.array([[1.0, -1.0]] * 4)),
        ("ranges", "not numbers"),
    ],
)
def test_bad_leg_descriptions_raise_value_error_naming_the_argument(
    description: dict[str, np.ndarray],
    argument: str,
    value: object,
) -> None:
    with pytest.raises(ValueError, match=rf"^{argument}\b"):
        _core.LegKinematics(**{**description, argument: value})


def test_bad_leg_queries_raise_value_error_naming_the_argument(ours: mujoco.MjModel) -> None:
    leg = kin.leg_kinematics(ours)
    with pytest.raises(ValueError, match=r"^target\b"):
        leg.inverse([0.0, 0.1], 0.0, NOMINAL_Q)
    with pytest.raises(ValueError, match=r"^target\b"):
        leg.inverse([0.0, np.nan, -1.0], 0.0, NOMINAL_Q)
    with pytest.raises(ValueError, match=r"^hip_yaw\b"):
        leg.inverse([0.0, 0.1, -1.0], np.inf, NOMINAL_Q)
    with pytest.raises(ValueError, match=r"^guess\b"):
        leg.inverse([0.0, 0.1, -1.0], 0.0, NOMINAL_Q[:3])
    with pytest.raises(ValueError, match=r"^side\b"):
        leg.inverse([0.0, 0.1, -1.0], 0.0, NOMINAL_Q, side="middle")
    with pytest.raises(ValueError, match=r"^q\b"):
        leg.foot_position([0.0, 0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match=r"^knee\b"):
        leg.tarsus_angle(np.nan)


def test_bad_ankle_transmissions_raise_value_error_naming_the_argument(
    ours: mujoco.MjModel,
) -> None:
    fit = kin.fit_ankle_transmission(ours)
    with pytest.raises(ValueError, match=r"^coefficients\b"):
        _core.AnkleTransmission(fit.coefficients[:-1], fit.pitch_range, fit.roll_range)
    with pytest.raises(ValueError, match=r"^coefficients\b"):
        _core.AnkleTransmission(np.zeros((6, 3)), fit.pitch_range, fit.roll_range)
    with pytest.raises(ValueError, match=r"^pitch_range\b"):
        _core.AnkleTransmission(fit.coefficients, fit.pitch_range[::-1], fit.roll_range)
    with pytest.raises(ValueError, match=r"^roll_range\b"):
        _core.AnkleTransmission(fit.coefficients, fit.pitch_range, (0.0, np.nan))
    transmission = kin.ankle_transmission(ours)
    with pytest.raises(ValueError, match=r"^pitch\b"):
        transmission.motor_targets(np.nan, 0.0)
    with pytest.raises(ValueError, match=r"^roll\b"):
        transmission.motor_targets(0.0, np.inf)
    with pytest.raises(ValueError, match=r"^side\b"):
        transmission.motor_targets(0.0, 0.0, side="up")
