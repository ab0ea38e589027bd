"""Tests of the paper's two hand-tuned baselines (law "raibert" and law "slip").

The physical test reads MuJoCo's own state every control step of a 30 s episode
at a zero command on flat ground: the base's height and tilt, and the contacts
between the robot and the floor, so that a flight phase is a stretch of time in
which no part of the robot touches the floor (a real hop, not the controller's
opinion of one).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import melp  # noqa: F401  (registers melp/DigitHop-v0)
from checks import assert_same_bits
from melp.digit import FLOOR_GEOM
from melp.digit.contacts import phase_agreement
from melp.digit.controller import DEFAULT_CONFIG, controller_config, robot_layout
from melp.hopping import LAWS, HopOptions
from melp.rollout import BatchRollout

BASELINES = ("raibert", "slip")
GAIN_GROUP = {"raibert": "raibert", "slip": "slip_tracking"}  # each law's controller option
HOP_SECONDS = 30.0
MIN_FLIGHT = 0.02  # s: the shortest airborne stretch counted as a flight phase


def _tilt(quaternion: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad) of a base orientation (w, x, y, z)."""
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return float(roll), float(pitch)


def _hop_in_place(law: str, seconds: float) -> dict[str, np.ndarray]:
    """Per control step of one episode at a zero command: base position, roll,
    pitch and the number of robot–floor contacts, from the simulator."""
    env = gymnasium.make("melp/DigitHop-v0", law=law, max_seconds=seconds)
    model, data = env.unwrapped.model, env.unwrapped.data
    floor = model.geom(FLOOR_GEOM).id
    env.reset(seed=0)
    rows = []
    action = np.zeros(14)  # ignored by a baseline law
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
        contacts = sum(floor in (c.geom1, c.geom2) for c in data.contact[: data.ncon])
        rows.append((*data.qpos[:3], *_tilt(data.qpos[3:7]), contacts, terminated))
    env.close()
    table = np.array(rows)
    return {
        "position": table[:, :3],
        "roll": table[:, 3],
        "pitch": table[:, 4],
        "contacts": table[:, 5],
        "terminated": table[:, 6].astype(bool),
    }


def _flight_phases(contacts: np.ndarray, dt: float) -> list[float]:
    """Durations (s) of the stretches with no robot–floor contact."""
    airborne = np.concatenate([[False], contacts == 0, [False]])
    edges = np.flatnonzero(np.diff(airborne.astype(int)))
    return [(end - start) * dt for start, end in zip(edges[::2], edges[1::2], strict=True)]


@pytest.mark.slow
@pytest.mark.parametrize("law", BASELINES)
def test_baseline_hops_thirty_seconds_in_place(law: str) -> None:
    run = _hop_in_place(law, HOP_SECONDS)
    dt = HopOptions().controller["control_dt"]
    steps = len(run["contacts"])
    assert steps == round(HOP_SECONDS / dt) and not run["terminated"].any(), (
        f"{law} fell after {steps * dt:.2f} s"
    )
    height = run["position"][:, 2]
    assert height.min() > 0.8, f"{law}: base down to {height.min():.3f} m"
    tilt = max(np.abs(run["roll"]).max(), np.abs(run["pitch"]).max())
    assert tilt < 0.35, f"{law}: torso tilted {np.degrees(tilt):.1f} deg"
    flights = [f for f in _flight_phases(run["contacts"], dt) if f >= MIN_FLIGHT]
    assert len(flights) >= HOP_SECONDS, f"{law}: {len(flights)} flight phases in 30 s"
    last_second = run["contacts"][-round(1.0 / dt) :]
    assert (last_second == 0).any(), f"{law}: no flight in the last second"
    drift = np.hypot(*(run["position"][-1, :2] - run["position"][0, :2])) / HOP_SECONDS
    assert drift < 0.25, f"{law}: drifted {drift:.3f} m/s at a zero command"


@pytest.mark.parametrize("law", BASELINES)
def test_baseline_rollout_takes_no_weights(law: str) -> None:
    rollout = BatchRollout(nsim=2, law=law, max_seconds=0.05)
    result = rollout.run(commands=[(0.0, 0.0, 0.0), (0.2, 0.0, 0.0)])
    assert (result.lengths == 50).all() and not result.terminated.any()
    with pytest.raises(ValueError, match="weights"):
        rollout.run(np.zeros((2, 14, 14)))


def test_melp_rollout_still_needs_weights() -> None:
    with pytest.raises(ValueError, match="weights"):
        BatchRollout(nsim=1, max_seconds=0.01).run()


@pytest.mark.parametrize("law", BASELINES)
def test_baseline_env_ignores_the_action(law: str) -> None:
    trajectories = []
    for action in (np.zeros(14), np.full(14, 5.0)):
        env = gymnasium.make("melp/DigitHop-v0", law=law, max_seconds=0.1)
        env.reset(seed=3)
        for _ in range(100):
            env.step(action)
        trajectories.append(env.unwrapped.data.qpos.copy())
        env.close()
    np.testing.assert_array_equal(*trajectories)


def test_law_option_is_checked() -> None:
    assert LAWS == ("melp", "raibert", "slip")
    with pytest.raises(ValueError, match="law"):
        HopOptions(law="pid")
    with pytest.raises(ValueError, match="law"):
        HopOptions(law="raibert", controller={"law": "slip"})
    with pytest.raises(ValueError, match="law"):
        gymnasium.make("melp/DigitHop-v0", law="raibert ")
    with pytest.raises(ValueError, match="raibert"):
        BatchRollout(nsim=1, law="raibert", controller={"raibert": {"leg_stiffness": -1.0}})


def test_partial_gain_groups_keep_the_other_tuned_gains() -> None:
    tuned = DEFAULT_CONFIG["raibert"]
    config = controller_config({"raibert": {"balance": {"pitch_reference": 0.07}}})
    assert config["raibert"]["balance"] == {**tuned["balance"], "pitch_reference": 0.07}
    assert config["raibert"]["jump_height"] == tuned["jump_height"]
    with pytest.raises(ValueError, match="bogus"):
        controller_config({"slip_tracking": {"bogus": 1.0}})
    with pytest.raises(ValueError, match=r"controller\.raibert\.balance\.roll_gains\[1\]"):
        controller_config({"raibert": {"balance": {"roll_gains": [1.0, "stiff"]}}})
    with pytest.raises(ValueError, match=r"controller\.law must be one of"):
        controller_config({"law": "pid"})
    with pytest.raises(ValueError, match="table_step"):  # the table's size is bounded
        controller_config({"slip_tracking": {"table_step": 1e-9}})


def test_one_centre_of_mass_measured_on_the_standing_model() -> None:
    """The layout's ``com_offset`` (the baselines' point and the SLIP origin
    ``centre_of_mass``) is MuJoCo's centre of mass of the standing robot; the
    controller's options hold no second one."""
    assert "com_offset" not in DEFAULT_CONFIG
    rollout = BatchRollout(nsim=1, max_seconds=0.01)
    offset = robot_layout(rollout.world.model)["com_offset"]
    np.testing.assert_allclose(offset, [-0.047, 0.0, -0.045], atol=0.005)


def test_controller_refuses_the_other_kind_of_step() -> None:
    melp_rollout = BatchRollout(nsim=1, max_seconds=0.01)
    with pytest.raises(ValueError, match="act_policy"):
        melp_rollout.controller.act_law()
    raibert = BatchRollout(nsim=1, law="raibert", max_seconds=0.01)
    with pytest.raises(ValueError, match="act_law"):
        raibert.controller.act(np.zeros((1, 14)))
    qpos = np.zeros((1, raibert.world.model.nq))
    qvel = np.zeros((1, raibert.world.model.nv))
    with pytest.raises(ValueError, match="act_law"):
        raibert.controller.step_policy(qpos, qvel, np.zeros((1, 14, 14)))


@pytest.mark.parametrize("law", BASELINES)
def test_baseline_rollouts_are_bitwise_reproducible_at_any_thread_count(law: str) -> None:
    commands = [(0.0, 0.0, 0.0), (0.2, 0.05, 0.1)]
    runs = []
    for nthread in (1, 2, 2):
        rollout = BatchRollout(nsim=2, nthread=nthread, law=law, max_seconds=0.4)
        result = rollout.run(commands=commands, log=True)
        runs.append(result.logs["base_position"])
    alone = BatchRollout(nsim=1, law=law, max_seconds=0.4).run(commands=commands[1:], log=True)
    for other in runs[1:]:
        assert_same_bits(runs[0], other)
    assert_same_bits(runs[0][:, 1], alone.logs["base_position"][:, 0])


def _agreement(law: str, retraction: list[float]) -> float:
    """The phase agreement with MuJoCo's contacts over 8 s at 0.1 m/s."""
    gains = {GAIN_GROUP[law]: {"balance": {"liftoff_retraction": retraction}}}
    rollout = BatchRollout(nsim=1, law=law, max_seconds=8.0, controller=gains)
    result = rollout.run(commands=[(0.1, 0.0, 0.0)], log=True)
    assert not result.terminated[0]
    flight, touching = result.logs["flight"][:, 0], result.logs["foot_contact"][:, 0]
    measured = phase_agreement(flight, touching, rollout.world.control_dt)
    assert measured.false_touchdowns == 0
    return measured.agreement


@pytest.mark.parametrize("law", BASELINES)
def test_the_liftoff_retraction_raises_the_phase_agreement(law: str) -> None:
    """Lifting the flight feet at liftoff ends the contact the controller
    already calls flight sooner (the baselines' main disagreement)."""
    key = GAIN_GROUP[law]
    tuned = DEFAULT_CONFIG[key]["balance"]["liftoff_retraction"]
    assert tuned[0] > 0 and tuned[1] > 0
    without, with_it = _agreement(law, [0.0, 0.0]), _agreement(law, tuned)
    assert with_it > without + 0.004, (without, with_it)  # measured: +0.012, +0.006
    with pytest.raises(ValueError, match="liftoff_retraction"):
        controller_config({key: {"balance": {"liftoff_retraction": [0.05, -0.01]}}})
