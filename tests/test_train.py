"""Tests of melp.train: config, masks, episodes, the loop and the command line.

Runs are tiny (2–4 directions, 0.3–2 s episodes) so the suite stays short;
runs that must be killed or interrupted go through ``python -m melp.train``
in a subprocess, the rest call the CLI's ``main`` or the Trainer in-process.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from checks import REPO_ROOT, user_error
from melp._core import ACTION_NAMES, ACTION_PARITY, OBSERVATION_NAMES, OBSERVATION_PARITY
from melp.digit import FLOOR_GEOM
from melp.digit.controller import DEFAULT_CONFIG as DEFAULT_CONTROLLER
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.train import Trainer, initial_checkpoint, load_config, policy_of
from melp.train.__main__ import main
from melp.train.checkpoint import (
    CHECKPOINT,
    DIE_IN_CHECKPOINT,
    PROGRESS,
    Checkpoint,
    RunDirectory,
)
from melp.train.config import DEFAULT_CONFIG_PATH, read_toml
from melp.train.episodes import (
    EpisodeRollout,
    evaluation_episodes,
    iteration_episodes,
    training_episodes,
)
from melp.train.loop import DIE_AFTER_ROLLOUT, PROGRESS_COLUMNS
from melp.train.masks import PHYSICAL, trainable_mask

TINY = ["--iterations", "3", "--episode-seconds", "0.3", "--directions", "2", "--top", "1",
        "--eval-episodes", "1", "--no-tensorboard"]  # fmt: skip
"""A CLI run of a few seconds: 3 iterations of 5 simulations of 0.3 s."""


def tiny_config(**changes):
    values = {"iterations": 3, "episode_seconds": 0.3, "directions": 2, "top": 1,
              "eval_episodes": 1, "tensorboard": False}  # fmt: skip
    return load_config(overrides={**values, **changes})


def cli(*args: str, env: dict | None = None, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "melp.train", *args], capture_output=True,
                          text=True, env={**os.environ, **(env or {})}, **kwargs)  # fmt: skip


def snapshot(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes()
            for p in sorted(directory.rglob("*")) if p.is_file()}  # fmt: skip


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> Path:
    """An uninterrupted TINY run: the bytes every resumed run must end with."""
    out = tmp_path_factory.mktemp("reference") / "run"
    result = cli("--out", str(out), *TINY)
    assert result.returncode == 0, result.stderr
    return out


# --- config ----------------------------------------------------------------------


def test_the_shipped_default_file_documents_every_key_and_loads_as_the_defaults():
    config = load_config()
    assert set(read_toml(DEFAULT_CONFIG_PATH)) == set(config.to_dict())
    text = DEFAULT_CONFIG_PATH.read_text()
    for key in config.to_dict():
        line = next(line for line in text.splitlines() if line.startswith(f"{key} "))
        assert "#" in line, f"{key} has no comment in default.toml"


RECORDED_CONFIGS = sorted((REPO_ROOT / "training").glob("**/*.toml"))


@pytest.mark.parametrize("path", RECORDED_CONFIGS, ids=lambda p: p.parent.name + "/" + p.name)
def test_every_recorded_training_config_loads_with_its_initial_policy(path):
    """training/README's commands rerun these files: each must stay a valid config
    whose initial policy (a path from the repository root) is a 14 x 14 policy."""
    config = load_config(path)
    if config.initial_policy:
        policy = SparseLinearPolicy.load(REPO_ROOT / config.initial_policy)
        assert policy.weights.shape == (len(ACTION_NAMES), len(OBSERVATION_NAMES))


def test_a_config_written_by_a_run_reads_back_to_the_same_config(tmp_path):
    config = load_config(overrides={"seed": 7, "noise": 0.125, "heading_velocity": [0.1, 0.3]})
    path = tmp_path / "c.toml"
    path.write_text(config.to_toml())
    assert load_config(path) == config


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"directons": 8}, "unknown config key"),
        ({"directions": 0}, "directions must be >= 1"),
        ({"directions": 4, "top": 5}, "top must be in"),
        ({"top": -1}, "top must be in"),
        ({"noise": -0.1}, "noise must be > 0"),
        ({"noise": float("nan")}, "noise must be finite"),
        ({"seed": "one"}, "seed must be an integer"),
        ({"seed": True}, "seed must be an integer"),
        ({"version": "v3"}, "version must be one of"),
        ({"mask": "everything"}, "mask must be one of"),
        ({"heading_velocity": [0.3, 0.1]}, "heading_velocity must be"),
        ({"heading_velocity": 0.2}, "heading_velocity must be two numbers"),
        ({"torque_limit_min": 0.0}, "torque_limit_min must be in"),
        ({"terrain": "lava"}, "terrain must be one of"),
        ({"initial_policy": "/no/such/policy.json"}, "initial_policy must be"),
        ({"timestep": 0.0007}, "timestep must be 0 .* or a divisor of the 1 ms control step"),
        ({"timestep": -0.001}, "timestep must be 0"),
        ({"timestep": 0.002}, "timestep must be 0"),
        ({"reward_weights": [100.0, 100.0, 30.0]}, "reward_weights must be four numbers"),
        ({"reward_weights": [100.0, 100.0, 30.0, 0.0]}, "reward_weights must be four numbers > 0"),
        ({"hip_yaw_in_stance": "twist"}, "hip_yaw_in_stance must be one of"),
        ({"flight_residual": "late"}, "flight_residual must be one of"),
        ({"reward_form": "product"}, "reward_form must be one of"),
        ({"turn_probability": 1.5}, "turn_probability must be in"),
        ({"turn_probability": -0.1}, "turn_probability must be in"),
        ({"zero_command_probability": 2.0}, "zero_command_probability must be in"),
        ({"command_acceleration": -0.1}, "command_acceleration must be in"),
        ({"command_acceleration": 1e4}, "command_acceleration must be in"),
        ({"observation_speed_gains": [0.0] * 13}, "observation_speed_gains must be 14 numbers"),
        ({"observation_speed_gains": [0.0, 0.0, 11.0] + [0.0] * 11}, "observation_speed_gains"),
        ({"observation_speed_gains": "roll_rate"}, "observation_speed_gains must be a list"),
        ({"velocity_trim_gain": 1.5}, "velocity_trim_gain: must be finite and in"),
        ({"velocity_trim_limits": [0.05, 0.1]}, "velocity_trim_limits: must be"),
        ({"velocity_trim_limits": [-0.1]}, "velocity_trim_limits must be two numbers"),
        ({"leg_kp": [1500.0, 300.0]}, "leg_kp must be three numbers"),
        ({"leg_kd": [20.0, 0.0, 8.0]}, "leg_kd must be three numbers > 0"),
        ({"leg_kp": [1500.0, float("inf"), 300.0]}, "leg_kp must be finite"),
        ({"jump_height": [0.04]}, "jump_height must be two numbers"),
        ({"jump_height": [0.04, 2.0]}, "jump_height: must be finite and in"),
        ({"jump_height": [float("nan"), 0.1]}, "jump_height"),
        ({"mass_scale": [0.0, 1.1]}, r"mass_scale must be \[lo, hi\] with 0 < lo <= hi <= 10"),
        ({"mass_scale": [1.1, 0.9]}, "mass_scale must be"),
        ({"mass_scale": [1.0, 50.0]}, "mass_scale must be"),
        ({"mass_scale": 1.1}, "mass_scale must be two numbers"),
        ({"slope_probability": 1.5}, r"slope_probability must be in \[0, 1\]"),
        (
            {"slope_probability": 0.5, "terrain": "steps"},
            'slope_probability must be 0 unless terrain = "flat"',
        ),
        ({"slope_range": [-50.0, 0.0]}, r"slope_range must be \[lo, hi\] deg with -45 < lo"),
        ({"slope_range": [5.0, -5.0]}, "slope_range must be"),
        ({"initial_speed_std": -0.1}, r"initial_speed_std must be in \[0, 1\] m/s"),
    ],
)
def test_bad_config_values_are_value_errors_naming_the_key(values, match):
    with pytest.raises(ValueError, match=match):
        load_config(overrides=values)


# --- masks and episodes ----------------------------------------------------------


def test_the_physical_mask_holds_the_warm_start_and_respects_the_mirror():
    physical, warm = trainable_mask("physical"), trainable_mask("warm_start")
    assert warm.sum() == 27 and physical.sum() == 38
    assert not np.any(warm & ~physical), "every warm-start entry is trainable"
    assert not np.any(SparseLinearPolicy.load(DIGIT_WARM_START).weights[~physical])
    parity = np.outer(ACTION_PARITY, OBSERVATION_PARITY)
    assert np.all(parity[physical] == 1), "an entry would break the left-right mirror"
    for action, reasons in PHYSICAL.items():
        assert action in ACTION_NAMES and set(reasons) <= set(OBSERVATION_NAMES)
        assert all(len(why) > 10 for why in reasons.values())


def test_both_signs_of_a_direction_run_the_same_episode_and_evaluation_is_fixed():
    config = load_config(overrides={"directions": 5, "eval_episodes": 3})
    episodes = iteration_episodes(config, 4)
    assert len(episodes) == config.nsim == 13
    assert episodes[:5] == episodes[5:10]
    assert len({e.seed for e in episodes[:5]}) == 5
    assert episodes[10:] == iteration_episodes(config, 9)[10:] == evaluation_episodes(config)
    assert iteration_episodes(config, 4) == episodes
    assert iteration_episodes(config, 5)[:5] != episodes[:5]
    speeds = [e.heading_velocity for e in episodes[10:]]
    assert speeds == [0.0, 0.1, 0.2]
    for e in episodes[:5]:
        assert 0.0 <= e.heading_velocity <= 0.2 and -0.05 <= e.lateral_velocity <= 0.05
        assert 0.9 <= e.torque_limit_scale <= 1.0 and e.push == (0.0, 0.0, 0.0)
    shared = iteration_episodes(config.replace(shared_episodes=True), 4)
    assert len(set(shared[:5])) == 1


def test_turn_episodes_come_with_their_probability_and_leave_other_runs_alone():
    config = load_config(overrides={"directions": 40, "eval_episodes": 2})
    turning = config.replace(turn_probability=0.5)
    plain, mixed = training_episodes(config, 3), training_episodes(turning, 3)
    assert "quasi_static_turn" not in {e.schedule for e in plain}
    turns = [e.schedule == "quasi_static_turn" for e in mixed]
    assert 10 <= sum(turns) <= 30, sum(turns)
    assert (mixed[0].command, mixed[0].seed) == (plain[0].command, plain[0].seed)
    assert all(e.schedule == "quasi_static_turn"
               for e in training_episodes(config.replace(turn_probability=1.0), 3))  # fmt: skip
    assert evaluation_episodes(turning) == evaluation_episodes(config)


def test_zero_command_episodes_hop_in_place_and_leave_other_runs_alone():
    config = load_config(overrides={"directions": 40, "eval_episodes": 2})
    mixed = training_episodes(config.replace(zero_command_probability=0.5), 3)
    plain = training_episodes(config, 3)
    zero = [e.command == (0.0, 0.0, 0.0) for e in mixed]
    assert 10 <= sum(zero) <= 30, sum(zero)
    assert not any(e.command == (0.0, 0.0, 0.0) for e in plain)
    assert all("ramp" not in e.schedule for e, z in zip(mixed, zero, strict=True) if z)
    # Drawn only when asked for (runs without it keep their episodes), after an
    # episode's other draws.
    assert mixed[0].seed == plain[0].seed
    assert mixed[0].torque_limit_scale == plain[0].torque_limit_scale
    assert evaluation_episodes(config.replace(zero_command_probability=0.5)) == \
        evaluation_episodes(config)  # fmt: skip
    everything = training_episodes(config.replace(zero_command_probability=1.0), 3)
    assert all(e.command == (0.0, 0.0, 0.0) for e in everything)


def test_mass_scales_come_with_their_range_and_leave_other_runs_alone():
    config = load_config(overrides={"directions": 40, "eval_episodes": 2})
    plain = training_episodes(config, 3)
    heavy = training_episodes(config.replace(mass_scale=[0.9, 1.1]), 3)
    assert all(e.mass_scale == 1.0 for e in plain)
    masses = [e.mass_scale for e in heavy]
    assert all(0.9 <= m <= 1.1 for m in masses) and len(set(masses)) == 40
    assert min(masses) < 0.95 and max(masses) > 1.05
    # Drawn only when asked for, from a stream of their own: every other draw of
    # every episode stays as it was; the evaluation episodes keep the nominal robot.
    for e, h in zip(plain, heavy, strict=True):
        assert (e.command, e.seed, e.torque_limit_scale, e.push) == \
            (h.command, h.seed, h.torque_limit_scale, h.push)  # fmt: skip
    assert evaluation_episodes(config.replace(mass_scale=[0.9, 1.1])) == evaluation_episodes(config)
    fixed = training_episodes(config.replace(mass_scale=[1.1, 1.1]), 3)
    assert {e.mass_scale for e in fixed} == {1.1}


def test_each_episode_runs_on_its_own_mass_scale():
    config = tiny_config(directions=2, eval_episodes=1, mass_scale=[0.8, 1.2])
    episodes = iteration_episodes(config, 0)
    rollout = EpisodeRollout(config)
    weights = np.stack([policy_of(initial_checkpoint(config)).weights] * len(episodes))
    rollout.run(weights, None, None, episodes, max_steps=2)
    masses = rollout.rollout.batch.expanded("body_mass")
    scales = masses[:, 1:].sum(axis=1) / rollout.world.model.body_mass[1:].sum()
    np.testing.assert_allclose(scales, [e.mass_scale for e in episodes])
    assert scales[-1] == pytest.approx(1.0) and len(set(np.round(scales[:2], 9))) == 2


def test_slopes_come_with_their_chance_and_range_and_leave_other_runs_alone():
    config = load_config(overrides={"directions": 40, "eval_episodes": 2})
    plain = training_episodes(config, 3)
    mixed_config = config.replace(slope_probability=0.5, slope_range=[-12.0, -6.0])
    mixed = training_episodes(mixed_config, 3)
    assert all(e.slope_deg == 0.0 for e in plain)
    slopes = [e.slope_deg for e in mixed if e.slope_deg != 0.0]
    assert 10 <= len(slopes) <= 30 and all(-12.0 <= s <= -6.0 for s in slopes)
    for e, m in zip(plain, mixed, strict=True):  # a stream of their own
        if m.slope_deg == 0.0:
            assert m == e
        else:  # in place on the slope
            assert (m.command, m.schedule) == ((0.0, 0.0, 0.0), "quasi_static_yaw")
            assert (m.seed, m.torque_limit_scale, m.push) == (e.seed, e.torque_limit_scale, e.push)
    assert evaluation_episodes(mixed_config) == evaluation_episodes(config)
    always = config.replace(slope_probability=1.0, slope_range=[5.0, 5.0], slope_in_place=False)
    assert {e.slope_deg for e in training_episodes(always, 3)} == {5.0}
    assert [dataclasses.replace(e, slope_deg=0.0) for e in training_episodes(always, 3)] == plain


def test_each_episode_runs_on_its_own_slope_from_rest_on_it():
    config = tiny_config(directions=2, eval_episodes=1, slope_probability=1.0,
                         slope_range=[-12.0, 8.0])  # fmt: skip
    episodes = iteration_episodes(config, 0)
    rollout = EpisodeRollout(config)
    weights = np.stack([policy_of(initial_checkpoint(config)).weights] * len(episodes))
    rollout.run(weights, None, None, episodes, max_steps=1)
    floor = rollout.world.model.geom(FLOOR_GEOM).id
    normals = [mujoco_quat_z(q) for q in rollout.rollout.batch.expanded("geom_quat")[:, floor]]
    slopes = [-np.degrees(np.arctan2(x, z)) for x, z in normals]
    np.testing.assert_allclose(slopes, [e.slope_deg for e in episodes], atol=1e-9)
    assert episodes[-1].slope_deg == 0.0 and episodes[0].slope_deg != episodes[1].slope_deg


def test_initial_speeds_come_with_their_spread_and_leave_other_runs_alone():
    config = load_config(overrides={"directions": 40, "eval_episodes": 2})
    plain = training_episodes(config, 3)
    moving = training_episodes(config.replace(initial_speed_std=0.05), 3)
    assert all(e.initial_velocity == (0.0, 0.0) for e in plain)
    velocities = np.array([e.initial_velocity for e in moving])
    assert 0.03 < velocities.std() < 0.07 and len(set(velocities.ravel())) == 80
    for e, m in zip(plain, moving, strict=True):  # a stream of their own
        assert dataclasses.replace(m, initial_velocity=(0.0, 0.0)) == e
    assert evaluation_episodes(config.replace(initial_speed_std=0.05)) == \
        evaluation_episodes(config)  # fmt: skip


def test_each_episode_starts_with_its_own_base_velocity():
    config = tiny_config(directions=2, eval_episodes=1, initial_speed_std=0.05)
    episodes = iteration_episodes(config, 0)
    rollout = EpisodeRollout(config)
    started = []
    simulations = rollout.rollout.simulations
    reset = simulations.reset
    simulations.reset = lambda qpos, qvel: started.append(qvel.copy()) or reset(qpos, qvel)
    weights = np.stack([policy_of(initial_checkpoint(config)).weights] * len(episodes))
    rollout.run(weights, None, None, episodes, max_steps=1)
    expected = [e.initial_velocity for e in episodes]
    np.testing.assert_array_equal(started[0][:, :2], np.add(rollout.world.initial_qvel[:2],
                                                            expected))  # fmt: skip
    np.testing.assert_array_equal(started[0][:, 2:], np.broadcast_to(
        rollout.world.initial_qvel[2:], (len(episodes), rollout.world.model.nv - 2)))  # fmt: skip
    assert expected[-1] == (0.0, 0.0) and expected[0] != expected[1]


def mujoco_quat_z(quat) -> tuple[float, float]:
    """The x and z of the unit z axis rotated by ``quat`` (w, x, y, z)."""
    w, x, y, z = quat
    return 2 * (x * z + w * y), 1 - 2 * (x * x + y * y)


def test_each_episode_gets_its_own_torque_limit_and_push():
    config = tiny_config(directions=2, eval_episodes=0, push_forward_max=40.0,
                         torque_limit_min=0.5)  # fmt: skip
    episodes = iteration_episodes(config, 0)
    rollout = EpisodeRollout(config)
    world, simulations = rollout.world, rollout.rollout.simulations
    seen, pushed = [], []
    world_options = world.episode_options
    world.episode_options = lambda *a: seen.append(world_options(*a)) or seen[-1]
    weights = np.stack([policy_of(initial_checkpoint(config)).weights] * 4)

    def on_step(report, stepped):  # the force on each base during the step just taken
        pushed.append(simulations.xfrc_applied[:, world.base_body, 0].copy())

    rollout.rollout.run(
        weights,
        commands=[e.command for e in episodes],
        schedule=[e.schedule for e in episodes],
        seeds=[e.seed for e in episodes],
        torque_limit_scales=[e.torque_limit_scale for e in episodes],
        pushes=[e.push for e in episodes],
        max_steps=2,
        on_step=on_step,
    )
    scales = [o["torque_limit_scale"] for o in seen]
    assert scales == [e.torque_limit_scale for e in episodes] and len(set(scales)) == 2
    forces = np.array([e.push[0] for e in episodes])
    np.testing.assert_array_equal(pushed[0], forces)  # the first steps are in stance
    assert np.all(np.abs(forces) <= 40.0) and len(set(forces)) == 2
    seen.clear()
    rollout.run(weights, None, None, episodes, max_steps=2)  # the same through EpisodeRollout
    assert [o["torque_limit_scale"] for o in seen] == scales


def test_training_rollouts_run_on_the_configured_timestep():
    assert EpisodeRollout(tiny_config()).world.model.opt.timestep == 0.0005  # the model's
    coarse = EpisodeRollout(tiny_config(timestep=0.001)).world
    assert coarse.model.opt.timestep == 0.001 and coarse.substeps == 1


def test_training_rollouts_score_with_the_configured_reward_weights():
    default, shaped = tiny_config(), tiny_config(reward_weights=[100.0, 100.0, 30.0, 1000.0])
    assert default.reward_weights == tuple(DEFAULT_CONTROLLER["reward_weights"])  # eq. 13's
    episodes = iteration_episodes(default, 0)
    weights = np.stack([policy_of(initial_checkpoint(default)).weights] * len(episodes))
    returns = []
    for config in (default, shaped):
        rollout = EpisodeRollout(config)
        assert rollout.world.options.controller["reward_weights"] == list(config.reward_weights)
        returns.append(rollout.run(weights, None, None, episodes).returns)
    # Only the hop-velocity kernel changed, and it is <= 1 per step: the shaped return is lower.
    assert np.all(returns[1] < returns[0]) and np.all(returns[0] - returns[1] <= 300 + 1e-9)
    gated = EpisodeRollout(tiny_config(reward_form="velocity_gated"))
    assert gated.world.options.controller["reward_form"] == "velocity_gated"
    assert default.reward_form == "sum"  # eq. 13's
    # k_4 (1 + k_1 + k_2 + k_3) <= k_1 + ... + k_4 per step: the gated return is lower.
    assert np.all(gated.run(weights, None, None, episodes).returns < returns[0])


@pytest.mark.parametrize(
    "option",
    [{"hip_yaw_in_stance": "neutral"}, {"command_acceleration": 0.1},
     {"flight_residual": "ramped"},
     {"leg_kp": [1500.0, 300.0, 300.0], "leg_kd": [20.0, 8.0, 8.0]}, {"jump_height": [0.04, 0.15]},
     {"observation_speed_gains": [0.0, 0.0, 1.5] + [0.0] * 11},
     {"velocity_trim_gain": 0.5, "velocity_trim_limits": [-0.1, 0.0]}],
    ids=["hip_yaw_in_stance", "command_acceleration", "flight_residual", "leg_gains", "jump_height",
         "observation_speed_gains", "velocity_trim"],
)  # fmt: skip
def test_the_controller_options_reach_the_rollouts_and_the_run_s_policy_files(option):
    default, changed = tiny_config(), tiny_config(**option)
    assert default.controller_options == {}  # the controller's default: nothing recorded
    assert policy_of(initial_checkpoint(default)).controller_options == {}
    assert changed.controller_options == option
    rollout = EpisodeRollout(changed)
    for name, value in option.items():
        assert rollout.world.options.controller[name] == value
    policy = policy_of(initial_checkpoint(changed))
    assert policy.controller_options == option
    assert SparseLinearPolicy.from_json(policy.to_json()) == policy


# --- the loop --------------------------------------------------------------------


def test_the_initial_policy_is_the_warm_start_and_the_search_scale_is_per_entry():
    checkpoint = initial_checkpoint(tiny_config())
    warm = SparseLinearPolicy.load(DIGIT_WARM_START).weights
    np.testing.assert_allclose(policy_of(checkpoint).weights, warm, rtol=1e-15, atol=1e-18)
    mask = trainable_mask("physical")
    np.testing.assert_array_equal(checkpoint.scale[mask], np.maximum(np.abs(warm[mask]), 0.05))
    assert np.all(checkpoint.scale[~mask] == 1.0)


def test_a_short_run_improves_the_return_over_the_warm_start(tmp_path):
    # One deterministic task (a 0.2 m/s command, no noise, every direction on the
    # same episode), so that a few ARS steps are a clear ascent on one objective.
    config = load_config(overrides={
        "iterations": 6, "directions": 4, "top": 2, "noise": 0.03, "step_size": 0.02,
        "episode_seconds": 2.0, "eval_episodes": 0, "velocity_ramp_probability": 0.0,
        "heading_velocity": [0.2, 0.2], "lateral_velocity": [0.0, 0.0],
        "command_acceleration": 0.1,  # the warm start's own (its controller_options)
        "quasi_static_yaw": False, "shared_episodes": True,
        "obs_noise": 0.0, "randomize_scales": 0.0, "torque_limit_min": 1.0, "tensorboard": False,
    })  # fmt: skip
    trainer = Trainer.start(config, tmp_path / "run", ["test"], log=io.StringIO())
    trainer.train()
    judge = config.replace(eval_episodes=8)  # 8 fixed episodes of that task
    episodes = evaluation_episodes(judge)
    before = policy_of(initial_checkpoint(config)).weights
    after = trainer.current_policy().weights
    result = EpisodeRollout(judge, nsim=16).run(
        np.stack([before] * 8 + [after] * 8), None, None, episodes + episodes
    )
    warm, trained = result.returns[:8].mean(), result.returns[8:].mean()
    assert trained > 1.01 * warm, (warm, trained)  # measured: +8.9 %


def test_a_diverged_simulation_counts_as_a_fall_and_training_goes_on(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its instability warnings to MUJOCO_LOG.TXT
    trainer = Trainer.start(tiny_config(), tmp_path / "run", ["test"], log=io.StringIO())
    batch = trainer.backend.runner.rollout(trainer.config.nsim).rollout.batch
    batch.expand("actuator_gear")[1] *= 1e4  # direction 1, + sign (× 1e3 only falls)
    row = trainer.iterate()
    assert row["diverged"] == 1 and row["falls"] >= 1
    assert Checkpoint.from_json((tmp_path / "run" / CHECKPOINT).read_text()).iteration == 1
    trainer.iterate()
    assert trainer.checkpoint.iteration == 2


def test_one_and_two_threads_give_the_same_policy_bytes(tmp_path, reference_run):
    for threads in ("1", "2"):
        out = tmp_path / f"threads{threads}"
        result = cli("--out", str(out), *TINY, "--threads", threads)
        assert result.returncode == 0, result.stderr
        assert (out / "policy.json").read_bytes() == (reference_run / "policy.json").read_bytes()


def test_progress_has_one_row_per_iteration_and_the_split_is_printed(reference_run):
    lines = (reference_run / PROGRESS).read_text().splitlines()
    assert lines[0].split(",") == list(PROGRESS_COLUMNS)
    rows = [dict(zip(PROGRESS_COLUMNS, line.split(","), strict=True)) for line in lines[1:]]
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert all(float(r["wall_s"]) > 0 and float(r["rollout_s"]) > 0 for r in rows)
    checkpoint = RunDirectory.open(reference_run).load()
    assert checkpoint.iteration == 3 and checkpoint.best_policy is not None
    best = SparseLinearPolicy.load(reference_run / "best_policy.json")
    assert best.to_json() == SparseLinearPolicy.from_json(checkpoint.best_policy).to_json()
    assert "melp" in checkpoint.code_version


# --- kill, resume, interrupt ---------------------------------------------------------


@pytest.mark.parametrize(
    "hook",
    [{DIE_IN_CHECKPOINT: "2"}, {DIE_AFTER_ROLLOUT: "1"}, {DIE_IN_CHECKPOINT: "0"}],
    ids=["during-checkpoint-write", "after-a-rollout", "during-the-first-checkpoint"],
)
def test_a_killed_run_resumes_to_the_same_policy_bytes(tmp_path, reference_run, hook):
    out = tmp_path / "run"
    killed = cli("--out", str(out), *TINY, env=hook)
    assert killed.returncode == -signal.SIGKILL
    assert (out / CHECKPOINT).is_file() == (hook.get(DIE_IN_CHECKPOINT) != "0")
    resumed = cli("--resume", str(out))
    assert resumed.returncode == 0, resumed.stderr
    for name in ("policy.json", "best_policy.json", "progress.csv"):
        mine, theirs = (out / name).read_bytes(), (reference_run / name).read_bytes()
        if name == "progress.csv":  # timings differ; everything else is the same
            mine, theirs = (b"\n".join(r.split(b",")[0] for r in t.split(b"\n"))
                            for t in (mine, theirs))  # fmt: skip
        assert mine == theirs, name
    assert not list(out.glob("*.tmp"))


def test_ctrl_c_keeps_the_checkpoint_and_the_run_resumes_to_the_same_bytes(tmp_path, reference_run):
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "melp.train", "--out", str(out), *TINY],
                               stderr=subprocess.PIPE, text=True)  # fmt: skip
    for line in process.stderr:
        if line.startswith("it 1/"):
            process.send_signal(signal.SIGINT)
            break
    rest = process.stderr.read()
    assert process.wait(timeout=60) == 130, rest
    assert "interrupted" in rest and "Traceback" not in rest
    assert RunDirectory.open(out).load().iteration >= 1
    assert cli("--resume", str(out)).returncode == 0
    assert (out / "policy.json").read_bytes() == (reference_run / "policy.json").read_bytes()


def test_snapshots_keep_the_policy_of_every_nth_iteration(tmp_path, reference_run):
    out = tmp_path / "run"
    two = [*TINY[:1], "2", *TINY[2:], "--snapshot-every", "2"]  # 2 iterations
    assert cli("--out", str(out), *two).returncode == 0
    snapshots = out / "snapshots"
    assert sorted(p.name for p in snapshots.iterdir()) == ["iteration-0000.json",
                                                           "iteration-0002.json"]  # fmt: skip
    policy = (out / "policy.json").read_bytes()
    assert (snapshots / "iteration-0002.json").read_bytes() == policy
    assert main(["--resume", str(out), "--iterations", "3", "--snapshot-every", "3"]) == 0
    reference = (reference_run / "policy.json").read_bytes()
    assert (snapshots / "iteration-0003.json").read_bytes() == reference
    assert not (reference_run / "snapshots").exists(), "none by default"


def test_resume_can_extend_a_finished_run(tmp_path, reference_run):
    out = tmp_path / "run"
    assert cli("--out", str(out), *TINY[:1], "2", *TINY[2:]).returncode == 0  # 2 iterations
    assert main(["--resume", str(out), "--iterations", "3"]) == 0
    assert (out / "policy.json").read_bytes() == (reference_run / "policy.json").read_bytes()


# --- bad input -------------------------------------------------------------------------


def _one_line_exit_2(capsys, argv) -> str:
    return user_error(main, argv, capsys)


def test_bad_config_files_and_flags_are_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("directons = 8\n")
    assert "unknown config key" in _one_line_exit_2(capsys, ["--config", str(bad)])
    bad.write_text("noise = 'high'\n")
    assert "noise must be a number" in _one_line_exit_2(capsys, ["--config", str(bad)])
    bad.write_text("noise = [\n")
    assert "not valid TOML" in _one_line_exit_2(capsys, ["--config", str(bad)])
    assert "does not exist" in _one_line_exit_2(capsys, ["--config", str(tmp_path / "no")])
    assert "top must be" in _one_line_exit_2(capsys, ["--out", str(tmp_path / "o"), "--top", "9"])
    assert not (tmp_path / "o").exists()
    _one_line_exit_2(capsys, ["--seed", "x"])  # argparse's SystemExit(2)


def test_out_never_writes_into_an_existing_run(tmp_path, capsys, reference_run):
    before = snapshot(reference_run)
    err = _one_line_exit_2(capsys, ["--out", str(reference_run), *TINY])
    assert "already holds files" in err
    assert snapshot(reference_run) == before


def test_bad_resume_directories_are_one_line_exit_2_and_change_nothing(
    tmp_path, capsys, reference_run
):
    assert "not a directory" in _one_line_exit_2(capsys, ["--resume", str(tmp_path / "none")])
    (tmp_path / "empty").mkdir()
    assert "no checkpoint.json" in _one_line_exit_2(capsys, ["--resume", str(tmp_path / "empty")])
    run = tmp_path / "run"
    cases = {
        "corrupt": lambda text: text[: len(text) // 2],
        "not-json-object": lambda text: "[1, 2]",
        "incompatible": lambda text: text.replace('"version": 1', '"version": 99', 1),
        "inconsistent": lambda text: text.replace('"seed": 0', '"seed": 5', 1),
    }
    for name, damage in cases.items():
        subprocess.run(["cp", "-r", str(reference_run), str(run)], check=True)
        path = run / CHECKPOINT
        path.write_text(damage(path.read_text()))
        before = snapshot(run)
        err = _one_line_exit_2(capsys, ["--resume", str(run), "--iterations", "5"])
        assert "checkpoint" in err, (name, err)
        assert snapshot(run) == before, name
        subprocess.run(["rm", "-r", str(run)], check=True)
    err = _one_line_exit_2(capsys, ["--resume", str(reference_run), "--seed", "3"])
    assert "--seed" in err


def test_the_learning_curve_is_drawn_from_progress(tmp_path, reference_run):
    pytest.importorskip("matplotlib")
    from melp.train.curve import main as curve

    assert curve([str(reference_run), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert curve([str(tmp_path / "nothing")]) == 2


def test_a_resumed_checkpoint_reads_what_was_written(tmp_path, reference_run):
    checkpoint = RunDirectory.open(reference_run).load()
    data = json.loads((reference_run / CHECKPOINT).read_text())
    assert data["iteration"] == checkpoint.iteration == 3
    assert checkpoint.config == load_config(reference_run / "config.toml")


def test_v2_feeds_the_visited_observations_to_the_normalizer(tmp_path):
    trainer = Trainer.start(
        tiny_config(version="v2"), tmp_path / "run", ["test"], log=io.StringIO()
    )
    trainer.iterate()
    assert trainer.checkpoint.ars.stats.count > 100
    policy = trainer.current_policy()
    assert np.any(policy.observation_mean != 0.0) and policy.observation_std[-1] == 1.0
    saved = SparseLinearPolicy.load(tmp_path / "run" / "policy.json")
    np.testing.assert_array_equal(saved.observation_mean, policy.observation_mean)


def test_tensorboard_scalars_are_written_when_tensorboard_is_installed(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    trainer = Trainer.start(tiny_config(iterations=2, tensorboard=True), tmp_path / "run",
                            ["test"], log=io.StringIO())  # fmt: skip
    trainer.train()
    trainer.scalars.close()
    events = EventAccumulator(str(tmp_path / "run" / "tensorboard"))
    events.Reload()
    assert [e.step for e in events.Scalars("train/eval_return")] == [0, 1]
    assert "train/falls" in events.Tags()["scalars"]


def test_a_run_in_use_cannot_be_resumed_twice(capsys, reference_run):
    held = RunDirectory.open(reference_run)
    before = snapshot(reference_run)
    assert "in use" in _one_line_exit_2(capsys, ["--resume", str(reference_run)])
    assert snapshot(reference_run) == before
    held.close()
    RunDirectory.open(reference_run).close()


def test_with_no_out_a_run_goes_to_runs_timestamp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(TINY[:1] + ["1"] + TINY[2:]) == 0
    assert main(TINY[:1] + ["1"] + TINY[2:]) == 0  # a second run in the same second
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all((r / CHECKPOINT).is_file() for r in runs)


def test_an_interrupt_during_the_checkpoint_waits_for_it():
    from melp.train.loop import deferred_interrupts

    finished = []
    with pytest.raises(KeyboardInterrupt), deferred_interrupts():
        os.kill(os.getpid(), signal.SIGINT)
        finished.append("checkpoint written")
    assert finished == ["checkpoint written"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_ignored_interrupt_stays_ignored_during_the_checkpoint():
    # A background job of a script starts with SIGINT ignored; SIGTERM still stops it.
    from melp.train.loop import deferred_interrupts

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        with pytest.raises(KeyboardInterrupt), deferred_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert signal.getsignal(signal.SIGTERM) is not signal.SIG_IGN
