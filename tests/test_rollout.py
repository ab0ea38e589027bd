"""Tests of melp.rollout.BatchRollout: result shapes and logs, episodes that end
independently, divergence of one simulation in a batch, bad input and
determinism. Episodes are short (``max_seconds`` 0.05–0.6 s).

Two hand-made stance policies set the pace: STANDING (knee torque on the height
error, hip pitch on the torso pitch) keeps the robot up for more than a second;
FALLING (the same with the wrong sign on the pitch) topples it in about 0.2 s.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from melp._core import ACTION_NAMES, OBSERVATION_NAMES
from melp.digit.controller import DEFAULT_CONFIG, REWARD_FORMS
from melp.hopping import BatchSimulations, HopLoop, HopOptions, HopWorld
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import MAX_ROWS, BatchRollout

_A = {name: i for i, name in enumerate(ACTION_NAMES)}
_O = {name: i for i, name in enumerate(OBSERVATION_NAMES)}


def _stance_policy(height_gain: float, pitch_gain: float) -> np.ndarray:
    weights = np.zeros((14, 14))
    weights[_A["stiffness"], _O["bias"]] = 1.0
    weights[_A["knee_p"], _O["z_error"]] = height_gain
    weights[_A["knee_v"], _O["zdot_error"]] = height_gain / 10
    weights[_A["hip_pitch_p"], _O["pitch"]] = pitch_gain
    weights[_A["hip_pitch_v"], _O["pitch_rate"]] = pitch_gain / 10
    return weights


STANDING = _stance_policy(5.0, 5.0)
FALLING = _stance_policy(20.0, -5.0)
SECONDS = 0.6
STEPS = 600  # control steps of SECONDS


@pytest.fixture(scope="module")
def pair() -> BatchRollout:
    return BatchRollout(nsim=2, max_seconds=SECONDS)


def test_results_have_one_entry_per_simulation_and_logs_on_request() -> None:
    rollout = BatchRollout(nsim=3, max_seconds=0.05)
    weights = np.stack([STANDING] * 3)
    result = rollout.run(weights)
    for name in ("returns", "lengths", "terminated", "diverged", "touchdowns"):
        assert getattr(result, name).shape == (3,), name
    assert result.terminated.dtype == bool and result.diverged.dtype == bool
    assert result.logs is None
    np.testing.assert_array_equal(result.lengths, [50, 50, 50])
    assert result.observations_seen.shape == (3 + 150, 14)  # the first ones, then each step
    logged = rollout.run(weights, log=True)
    shapes = {k: v.shape for k, v in logged.logs.items()}
    assert shapes == {
        "observation": (50, 3, 14), "reward": (50, 3), "flight": (50, 3), "airborne": (50, 3),
        "base_position": (50, 3, 3), "time": (50, 3), "qpos": (50, 3, rollout.world.model.nq),
        "qvel": (50, 3, rollout.world.model.nv), "command": (50, 3, 3), "phase": (50, 3),
        "foot_contact": (50, 3, 2),
    }, shapes  # fmt: skip
    np.testing.assert_array_equal(logged.returns, result.returns)
    np.testing.assert_allclose(logged.logs["reward"].sum(axis=0), logged.returns, rtol=1e-12)
    short = rollout.run(weights, max_steps=7, log=True)
    np.testing.assert_array_equal(short.lengths, [7, 7, 7])
    assert short.logs["reward"].shape == (7, 3)


@pytest.mark.parametrize("form", REWARD_FORMS)
def test_each_step_is_rewarded_with_eq_13s_kernels_combined_as_reward_form(form: str) -> None:
    """Per step, the reward is the kernels exp(-w e^2) of roll, pitch, yaw error and hop
    velocity error (the logged observation: no noise by default) summed (eq. 13) or
    velocity-gated, plus the flight bonus; hopping at 0.2 m/s, so that the hop velocity
    error is not 0."""
    rollout = BatchRollout(nsim=1, max_seconds=2.0, controller={"reward_form": form})
    weights = SparseLinearPolicy.load(DIGIT_WARM_START).weights[None]
    logs = rollout.run(weights, commands=np.array([[0.2, 0.0, 0.0]]), log=True).logs
    observation, flight = logs["observation"][:, 0], logs["flight"][:, 0]
    kernels = np.exp(-np.asarray(DEFAULT_CONFIG["reward_weights"])
                     * observation[:, [_O["roll"], _O["pitch"], _O["yaw_error"],
                                       _O["hop_velocity_error"]]] ** 2)  # fmt: skip
    attitude, velocity = kernels[:, :3].sum(axis=1), kernels[:, 3]
    tracking = attitude + velocity if form == "sum" else velocity * (1.0 + attitude)
    expected = tracking + DEFAULT_CONFIG["flight_reward"] * flight
    assert np.ptp(velocity) > 0.1  # the velocity kernel varies, so the forms differ
    np.testing.assert_allclose(logs["reward"][:, 0], expected, rtol=1e-12, atol=1e-12)


def test_episodes_end_independently_and_an_ended_one_stops_accumulating(pair) -> None:
    result = pair.run(np.stack([FALLING, STANDING]), log=True)
    fell, stood = result.lengths
    assert fell < STEPS // 2 and stood == STEPS, result.lengths
    np.testing.assert_array_equal(result.terminated, [True, False])
    rewards = result.logs["reward"]
    assert result.returns[0] == pytest.approx(rewards[:fell, 0].sum(), rel=1e-12)
    assert np.all(rewards[fell:, 0] == 0.0), "rewards after the end"
    observations = result.logs["observation"][fell - 1 :, 0]
    assert np.all(observations == observations[0]), "observation changed after the end"
    positions = result.logs["base_position"][fell:, 0]
    assert np.all(positions == positions[0]), "the ended simulation was stepped on"
    assert len(result.observations_seen) == 2 + fell + stood
    # the other simulation of the batch changes nothing
    alone = BatchRollout(nsim=1, max_seconds=SECONDS).run(FALLING[None], seeds=[0])
    assert alone.lengths[0] == fell and alone.returns[0] == result.returns[0]


def test_enormous_finite_weights_saturate_the_motors_without_diverging(pair) -> None:
    rng = np.random.default_rng(0)
    weights = np.stack([1e8 * rng.normal(size=(14, 14)), STANDING])
    result = pair.run(weights)
    assert not result.diverged.any(), result.diverged
    np.testing.assert_array_equal(result.terminated, [True, False])
    assert result.lengths[1] == STEPS


def test_a_diverging_simulation_is_flagged_while_the_others_finish(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its instability warnings to MUJOCO_LOG.TXT
    weights = np.stack([STANDING] * 3)
    clean = BatchRollout(nsim=3, max_seconds=SECONDS).run(weights)
    rollout = BatchRollout(nsim=3, max_seconds=SECONDS)
    rollout.batch.expand("actuator_gear")[1] *= 1e3  # simulation 1's motors absurdly strong
    result = rollout.run(weights)
    np.testing.assert_array_equal(result.diverged, [False, True, False])
    np.testing.assert_array_equal(result.terminated, [False, True, False])
    assert result.lengths[1] < 50 and list(result.lengths[[0, 2]]) == [STEPS, STEPS]
    assert np.isfinite(result.returns).all(), result.returns
    np.testing.assert_array_equal(result.returns[[0, 2]], clean.returns[[0, 2]])
    np.testing.assert_array_equal(result.touchdowns[[0, 2]], clean.touchdowns[[0, 2]])


def test_nan_controls_end_that_simulation_as_diverged(tmp_path, monkeypatch) -> None:
    """MuJoCo zeroes controls that are NaN, inf or huge ("Nan, Inf or huge value in
    CTRL", mjWARN_BADCTRL) and runs on; the loop reports that simulation diverged."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT
    world = HopWorld(HopOptions(max_seconds=SECONDS))
    loop = HopLoop(world, BatchSimulations(world.model, 3, 1), world.controller(3))
    loop.reset([world.schedule((0.0, 0.0, 0.0))] * 3, [0, 1, 2])
    ctrl = loop.controller.act_policy(np.stack([STANDING] * 3))
    ctrl[1, 0] = np.nan
    report, _ = loop.step(ctrl)
    np.testing.assert_array_equal(report["diverged"], [False, True, False])
    np.testing.assert_array_equal(report["terminated"], [False, True, False])
    ctrl = loop.controller.act_policy(np.stack([STANDING] * 3))
    ctrl[2, 3] = np.nan  # (inf and huge values are clamped to ctrlrange here)
    report, _ = loop.step(ctrl)
    np.testing.assert_array_equal(report["diverged"], [False, True, True])


def test_one_rollout_used_from_two_threads_gives_each_its_own_result(pair) -> None:
    weights = {"standing": np.stack([STANDING] * 2), "falling": np.stack([FALLING] * 2)}
    expected = {k: pair.run(w).returns for k, w in weights.items()}
    results: dict[str, list[np.ndarray]] = {k: [] for k in weights}

    def work(name: str) -> None:
        for _ in range(2):
            results[name].append(pair.run(weights[name]).returns)

    threads = [threading.Thread(target=work, args=(k,)) for k in weights]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for name, returns in results.items():
        assert len(returns) == 2, name
        for r in returns:
            np.testing.assert_array_equal(r, expected[name], err_msg=name)


def test_the_rows_kept_are_bounded_before_anything_runs() -> None:
    rollout = BatchRollout(nsim=8, max_seconds=3600.0)
    with pytest.raises(ValueError, match=f"exceeds {MAX_ROWS} rows"):
        rollout.run(np.stack([STANDING] * 8))


# --- bad input -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"weights": np.zeros((2, 14, 13))}, r"weights must have shape \(2, 14, 14\)"),
        ({"weights": np.zeros((14, 14))}, r"weights must have shape \(2, 14, 14\)"),
        ({"weights": np.full((2, 14, 14), np.nan)}, "weights must be finite"),
        ({"commands": np.zeros((2, 2))}, r"commands must have shape \(2, 3\)"),
        ({"commands": np.zeros(3)}, r"commands must have shape \(2, 3\)"),
        ({"seeds": [0, 1, 2]}, "seeds must have 2 entries"),
        ({"seeds": [0]}, "seeds must have 2 entries"),
        ({"max_steps": 0}, "max_steps must be >= 1"),
        ({"max_steps": 10**12}, "at most the episode's 600 steps"),
        ({"max_steps": 2.5}, "max_steps must be an integer"),
        ({"seeds": [0, -1]}, "seeds must be non-negative integers, got -1"),
        ({"commands": [[np.nan, 0.0, 0.0]] * 2}, "command must be finite"),
        ({"commands": [[1e6, 0.0, 0.0]] * 2}, "command.heading_velocity"),
        ({"std": np.zeros(14)}, "std"),
        ({"mean": np.zeros(13)}, "mean"),
        ({"schedule": "zigzag"}, "schedule must be one of"),
        ({"schedule": ["constant"] * 3}, "schedule must be a name or 2 names, got 3"),
        ({"schedule": ["constant", "zigzag"]}, "schedule must be one of"),
        ({"schedule": 5}, "schedule must be a name or 2 names, got 5"),
        ({"schedule": ["constant", 5]}, "schedule must be one of"),
        ({"torque_limit_scales": [1.0]}, r"torque_limit_scales must have shape \(2,\)"),
        ({"torque_limit_scales": [1.0, 0.0]}, "torque_limit_scale"),
        ({"torque_limit_scales": [1.0, np.nan]}, "torque_limit_scale"),
        ({"torque_limit_scales": ["a", 1.0]}, "torque_limit_scales must be an array of numbers"),
        ({"pushes": np.zeros((2, 2))}, r"pushes must be finite with shape \(2, 3\)"),
        ({"pushes": [[np.inf, 0, 0]] * 2}, r"pushes must be finite with shape \(2, 3\)"),
        ({"mass_scales": [1.0]}, r"mass_scales must be 2 finite numbers > 0, got shape \(1,\)"),
        ({"mass_scales": [1.0, 0.0]}, "mass_scales must be 2 finite numbers > 0"),
        ({"mass_scales": [1.0, -1.1]}, "mass_scales must be 2 finite numbers > 0"),
        ({"mass_scales": [np.nan, 1.0]}, "mass_scales must be 2 finite numbers > 0"),
        ({"mass_scales": [1.0, "x"]}, "mass_scales must be an array of numbers"),
        ({"slopes_deg": [0.0]}, r"slopes_deg must be 2 finite numbers in \(-45, 45\) deg"),
        ({"slopes_deg": [0.0, 45.0]}, r"slopes_deg must be 2 finite numbers in \(-45, 45\)"),
        ({"slopes_deg": [np.nan, 0.0]}, r"slopes_deg must be 2 finite numbers in \(-45, 45\)"),
        ({"slopes_deg": [0.0, "x"]}, "slopes_deg must be an array of numbers"),
    ],
)
def test_bad_run_arguments_are_value_errors_naming_them(pair, change, match) -> None:
    arguments = {"weights": np.stack([STANDING] * 2), "max_steps": 3, **change}
    with pytest.raises(ValueError, match=match):
        pair.run(**arguments)
    assert pair.run(np.stack([STANDING] * 2), max_steps=3).lengths.tolist() == [3, 3]


def test_mass_scales_give_each_simulation_the_robot_of_the_mass_scale_option(pair) -> None:
    weights = np.stack([STANDING] * 2)
    nominal = pair.run(weights, log=True)
    mixed = pair.run(weights, log=True, mass_scales=[1.0, 1.3])
    heavy = BatchRollout(nsim=2, max_seconds=SECONDS, mass_scale=1.3).run(weights, log=True)
    positions = "base_position"
    np.testing.assert_array_equal(mixed.logs[positions][:, 0], nominal.logs[positions][:, 0])
    steps = heavy.lengths[1]  # the heavier robot falls sooner
    assert mixed.lengths[1] == steps < nominal.lengths[1]
    np.testing.assert_allclose(mixed.logs[positions][:steps, 1],
                               heavy.logs[positions][:steps, 1], atol=1e-9)  # fmt: skip
    masses = pair.batch.expanded("body_mass")
    np.testing.assert_allclose(masses[1], 1.3 * pair.world.model.body_mass)
    again = pair.run(weights, log=True)  # None: every simulation back to the nominal robot
    np.testing.assert_array_equal(again.logs[positions], nominal.logs[positions])


def test_slopes_give_each_simulation_the_floor_and_standing_state_of_the_slope_terrain(pair):
    weights = np.stack([STANDING] * 2)
    nominal = pair.run(weights, log=True)
    mixed = pair.run(weights, log=True, slopes_deg=[0.0, -10.0], mass_scales=[1.0, 1.1])
    downhill = BatchRollout(nsim=2, max_seconds=SECONDS, terrain="slope", slope_deg=-10.0,
                            mass_scale=1.1).run(weights, log=True)  # fmt: skip
    positions = "base_position"
    np.testing.assert_array_equal(mixed.logs[positions][:, 0], nominal.logs[positions][:, 0])
    steps = downhill.lengths[1]
    assert mixed.lengths[1] == steps
    np.testing.assert_allclose(mixed.logs[positions][:steps, 1],
                               downhill.logs[positions][:steps, 1], atol=1e-9)  # fmt: skip
    assert not np.allclose(mixed.logs[positions][:steps, 1], nominal.logs[positions][:steps, 1])
    again = pair.run(weights, log=True)  # None: every simulation back on the flat floor
    np.testing.assert_array_equal(again.logs[positions], nominal.logs[positions])


def test_slopes_need_a_plane_floor() -> None:
    steps = BatchRollout(nsim=1, max_seconds=SECONDS, terrain="steps")
    with pytest.raises(ValueError, match="slopes_deg tilts the floor plane: it needs the terrain"):
        steps.run(STANDING[None], slopes_deg=[5.0])


def test_initial_qvels_add_each_base_velocity_to_the_standing_state(pair) -> None:
    world = pair.world
    qvel = world.initial_qvels([(0.1, -0.02), (0.0, 0.0)])
    assert qvel.shape == (2, world.model.nv)
    np.testing.assert_array_equal(qvel[1], world.initial_qvel)
    np.testing.assert_array_equal(qvel[0, :2], world.initial_qvel[:2] + [0.1, -0.02])
    np.testing.assert_array_equal(qvel[0, 2:], world.initial_qvel[2:])
    for bad in ([(0.1,)], [(np.nan, 0.0)], [0.1, 0.2], [(0.0, np.inf)]):
        with pytest.raises(ValueError, match="base_velocities must be finite with shape"):
            world.initial_qvels(bad)


@pytest.mark.parametrize(
    ("arguments", "match"),
    [
        ({"nsim": 0}, r"nsim: must be in \[1, 4096\], got 0"),
        ({"nsim": 10**6}, r"nsim: must be in \[1, 4096\]"),
        ({"nsim": -2}, "nsim must be a non-negative integer, got -2"),
        ({"nsim": 1.5}, "nsim must be a non-negative integer, got 1.5"),
        ({"nsim": True}, "nsim must be a non-negative integer, got True"),
        ({"nsim": 1, "terrain": "lava"}, "terrain must be one of"),
        ({"nsim": 1, "max_seconds": 0.0}, r"max_seconds must be in \(0, 3600"),
        (
            {"nsim": 1, "controller": {"control_dt": 1e6}},
            r"control_dt: must be finite and in \[0, 0.1\]",
        ),
        (
            {"nsim": 1, "controller": {"control_dt": float("nan")}},
            "control_dt must be finite and > 0, got NaN",
        ),
        (
            {"nsim": 1, "controller": {"leg_kp": [1.0, "x", 3.0]}},
            r"controller.leg_kp\[1\] must be a number",
        ),
        ({"nsim": 1, "nthread": -1}, r"nthread must be an integer in \[0, 1024\]"),
        ({"nsim": 1, "horizon": 3.0}, r"unknown options \['horizon'\]"),
    ],
)
def test_bad_construction_is_a_value_error_naming_it(arguments, match) -> None:
    with pytest.raises(ValueError, match=match):
        BatchRollout(**arguments)


# --- determinism -------------------------------------------------------------------


def _noisy_runs(nthread: int, seeds: list[int]):
    rollout = BatchRollout(nsim=3, nthread=nthread, max_seconds=0.3, obs_noise=0.05,
                           randomize_scales=0.2)  # fmt: skip
    weights = np.stack([STANDING, FALLING, 0.5 * STANDING])
    commands = [(0.1, 0.0, 0.0), (0.0, 0.1, 0.2), (-0.1, 0.0, -0.2)]
    return [rollout.run(weights, commands=commands, seeds=seeds, log=True) for _ in range(2)]


def _assert_same_bits(a, b) -> None:
    for name in ("returns", "lengths", "terminated", "diverged", "touchdowns",
                 "observations_seen"):  # fmt: skip
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in a.logs:
        assert np.array_equal(a.logs[name], b.logs[name]), name


def test_same_seeds_give_the_same_bits_at_any_thread_count() -> None:
    first, again = _noisy_runs(nthread=1, seeds=[3, 4, 5])
    _assert_same_bits(first, again)  # the same rollout, run twice
    for result in _noisy_runs(nthread=2, seeds=[3, 4, 5]):
        _assert_same_bits(first, result)
    other, _ = _noisy_runs(nthread=2, seeds=[6, 4, 5])
    assert not np.array_equal(other.logs["observation"][:, 0], first.logs["observation"][:, 0])
    np.testing.assert_array_equal(
        other.logs["observation"][:, 1:], first.logs["observation"][:, 1:]
    )
