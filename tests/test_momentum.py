"""Tests of melp.digit.momentum: the robot's angular momentum from MuJoCo and
the flights' pitch change it explains."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from checks import STAGE_8_SHIPPED
from melp.digit.model import load_model
from melp.digit.momentum import (
    Flights,
    angular_momentum,
    episode_flights,
    fit_pitch_change,
    flight_pitch,
    limb_momentum,
    main,
)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


def test_the_angular_momentum_is_conserved_in_free_fall_and_zero_at_rest(model) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    data.qpos[2] += 3.0  # far above the ground: gravity is the only outside force
    assert np.allclose(angular_momentum(model, data.qpos, data.qvel), 0.0)
    rng = np.random.default_rng(0)
    data.qvel[3:6] = [0.3, -1.0, 0.2]  # the base spins, the joints move
    data.qvel[6:] = rng.normal(0.0, 0.5, model.nv - 6)
    before = angular_momentum(model, data.qpos, data.qvel)
    mujoco.mj_step(model, data, nstep=200)  # 0.1 s, the joints' motors off
    assert data.ncon == 0
    after = angular_momentum(model, data.qpos, data.qvel)
    assert np.linalg.norm(before) > 0.5
    assert np.allclose(after, before, atol=1e-3 * np.linalg.norm(before)), (before, after)


def test_the_parts_momenta_sum_to_the_robots_and_are_their_bodies(model) -> None:
    """Against a sum over the bodies, each m (r - c) x (v - v_c) + I w about the
    robot's centre of mass c, from MuJoCo's body velocities."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    rng = np.random.default_rng(2)
    data.qvel[:] = rng.normal(0.0, 0.7, model.nv)
    shares = limb_momentum(model, data.qpos, data.qvel)
    assert list(shares) == ["torso", "arms", "legs"]
    assert np.allclose(sum(shares.values()), angular_momentum(model, data.qpos, data.qvel))
    mujoco.mj_forward(model, data)
    bodies = range(1, model.nbody)
    mass = model.body_mass[1:].sum()
    com = sum(model.body_mass[b] * data.xipos[b] for b in bodies) / mass
    velocity = np.zeros(6)
    velocities = {}
    for b in bodies:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, velocity, 0)
        velocities[b] = velocity.copy()  # (angular, linear) at the body's centre of mass
    com_velocity = sum(model.body_mass[b] * velocities[b][3:] for b in bodies) / mass

    def own(b: int) -> np.ndarray:
        frame = data.ximat[b].reshape(3, 3)
        inertia = frame @ np.diag(model.body_inertia[b]) @ frame.T
        return (model.body_mass[b] * np.cross(data.xipos[b] - com, velocities[b][3:] - com_velocity)
                + inertia @ velocities[b][:3])  # fmt: skip

    names = {b: model.body(b).name for b in bodies}
    arms = [b for b in bodies if any(k in names[b] for k in ("shoulder", "elbow", "hand"))]
    legs = [b for b in bodies if b not in arms and names[b] != "base"]
    assert np.linalg.norm(shares["legs"]) > 0.1
    for part, members in (("arms", arms), ("legs", legs), ("torso", [model.body("base").id])):
        assert np.allclose(shares[part], sum(own(b) for b in members), atol=1e-9), part


def test_bad_states_are_refused_by_name(model) -> None:
    qpos, qvel = model.qpos0.copy(), np.zeros(model.nv)
    bad = [(np.zeros(3), qvel, "shapes"), (qpos, np.zeros(2), "shapes"),
           (np.full(model.nq, np.nan), qvel, "finite")]  # fmt: skip
    for bad_qpos, bad_qvel, message in bad:
        for measure in (angular_momentum, limb_momentum):
            with pytest.raises(ValueError, match=message):
                measure(model, bad_qpos, bad_qvel)


def test_flights_are_the_spells_without_a_sole_on_the_ground(model) -> None:
    steps, dt = 2000, 1e-3
    qpos = np.tile(model.qpos0, (steps, 1, 1))
    qvel = np.zeros((steps, 1, model.nv))
    contact = np.ones((steps, 1, 2), dtype=bool)
    contact[500:520] = False  # before settle_s = 1 s: not counted
    contact[1200:1400] = False  # a flight of 0.2 s
    contact[1500:1530] = False  # shorter than min_flight_s
    contact[1700:1800, :, 0] = False  # one sole still touching: no flight
    contact[1900:] = False  # no landing in the log
    logs = {"qpos": qpos, "qvel": qvel, "foot_contact": contact}
    flights = flight_pitch(logs, model, dt)
    assert np.allclose(flights.start_s, [1.2]) and np.allclose(flights.duration_s, [0.2])
    assert np.allclose(flights.pitch_momentum, 0.0) and np.allclose(flights.pitch_change_deg, 0.0)
    assert np.allclose(flights.liftoff_leg_momentum, 0.0)
    assert np.allclose(flights.landing_leg_momentum, 0.0)
    with pytest.raises(ValueError, match="log=True"):
        flight_pitch({"qpos": qpos}, model, dt)
    with pytest.raises(ValueError, match="sim"):
        flight_pitch(logs, model, dt, sim=1)
    with pytest.raises(ValueError, match="min_flight_s"):
        flight_pitch(logs, model, dt, min_flight_s=float("nan"))


def test_the_fit_recovers_a_known_law_and_needs_four_flights() -> None:
    rng = np.random.default_rng(1)
    duration, momentum = rng.uniform(0.15, 0.3, 12), rng.uniform(-3.0, 1.0, 12)
    change = 30.0 * momentum * duration + 80.0 * duration - 17.0
    flights = Flights(np.arange(12.0), duration, momentum, np.zeros(12), change, *np.zeros((2, 12)))
    fit = fit_pitch_change(flights)
    assert (fit.flights, round(fit.per_momentum, 6), round(fit.per_second, 6)) == (12, 30.0, 80.0)
    assert fit.offset == pytest.approx(-17.0) and fit.r_squared == pytest.approx(1.0)
    assert 0.0 < fit.r_squared_momentum < 1.0
    with pytest.raises(ValueError, match="at least 4 flights"):
        fit_pitch_change(Flights(*(np.asarray(getattr(flights, f.name))[:3]
                                   for f in dataclasses.fields(Flights))))  # fmt: skip


@pytest.mark.parametrize(
    "argv",
    [["--commands", "fast"], ["--seconds", "0"], ["--controller", "lava"],
     ["--seconds", "401"]],  # 3 commands of 401 s: more than a diagnostic logs
)  # fmt: skip
def test_the_command_line_answers_bad_input_with_one_line_and_exit_code_2(argv, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err


def test_the_command_line_measures_a_baseline(capsys) -> None:
    assert main(["--controller", "raibert", "--commands", "0,0.2", "--seconds", "4"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert "angular momentum at liftoff" in out[0]
    assert [row.split("|")[1].strip() for row in out[2:4]] == ["0.00", "0.20"]
    assert all(int(row.split("|")[2]) >= 8 for row in out[2:4]), out  # about 3 hops a second
    assert out[-1].startswith("pitch change (deg) ≈") and "R²" in out[-1]


@pytest.mark.slow
def test_the_angular_momentum_at_liftoff_sets_the_trained_policys_pitch_in_flight() -> None:
    """The README's figures ("What pitches the torso"), of the policy shipped until
    stage 9: the momentum at liftoff times the flight's duration, with the
    duration, explains most of the pitch change (0.84; the momentum term alone 0.25)."""
    episodes = episode_flights([0.0, 0.1, 0.2], seconds=15.0, controller=str(STAGE_8_SHIPPED))
    assert [(len(f.duration_s), survived) for f, survived in episodes] == [
        (33, 15.0), (31, 15.0), (29, 15.0)]  # fmt: skip
    fit = fit_pitch_change(Flights.concatenate([f for f, _ in episodes]))
    assert fit.r_squared_momentum > 0.2 and fit.r_squared > 0.8, fit
    assert 15.0 < fit.per_momentum < 40.0, fit  # deg per N m s per s: the torso alone turns
