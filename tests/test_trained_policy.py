"""The shipped trained policy (``melp.policy.DIGIT_TRAINED``) hops, from MuJoCo's state."""

from __future__ import annotations

import numpy as np
import pytest

from melp.policy import DIGIT_TRAINED, DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout, RolloutResult


def _hop_10_s(commands: list[tuple[float, float, float]]) -> tuple[BatchRollout, RolloutResult]:
    """The shipped policy, with its own controller options, 10 s from rest per command."""
    policy = SparseLinearPolicy.load(DIGIT_TRAINED)
    rollout = BatchRollout(nsim=len(commands), max_seconds=10.0,
                           controller=policy.controller_options)  # fmt: skip
    weights = np.stack([policy.weights] * len(commands))
    return rollout, rollout.run(weights, commands=commands, log=True)


def _last_5_s_velocity(rollout: BatchRollout, result: RolloutResult, axis: int) -> np.ndarray:
    """Each simulation's mean base velocity (m/s) along world ``axis`` over the last 5 s."""
    position = result.logs["base_position"][:, :, axis]
    steps = round(5.0 / rollout.world.control_dt)
    return (position[-1] - position[-1 - steps]) / 5.0


@pytest.mark.slow
def test_the_trained_policy_hops_10_s_in_place_and_at_0_1_to_0_3_m_per_s_with_real_flights():
    commands = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.2, 0.0, 0.0), (0.3, 0.0, 0.0)]
    rollout, result = _hop_10_s(commands)
    assert not result.diverged.any()
    np.testing.assert_array_equal(result.lengths, rollout.world.max_steps)  # no fall
    airborne = ~result.logs["foot_contact"].any(axis=2)  # (T, 4): neither sole down
    flights = (np.diff(airborne.astype(int), axis=0) == 1).sum(axis=0)
    assert np.all(flights >= 15), flights  # a hop every ~0.4 s, both feet off the floor
    base_height = result.logs["base_position"][:, :, 2]
    assert base_height.min() > 0.8, base_height.min()
    # It goes where it is told: the base's mean velocity over the last 5 s (from MuJoCo).
    velocity = _last_5_s_velocity(rollout, result, axis=0)
    # In place: 0.001 m/s here, from rest without the evaluation's initial speed
    # perturbation. At 0.1-0.3 m/s: 0.108, 0.217 and 0.325 m/s, with the speed trim
    # (velocity_trim_gain) still converging after the 3 s ramp (before the knee and
    # speed-lean weights: 0.006, 0.114, 0.219, 0.328); without the trim, 0.166,
    # 0.275 and 0.362 m/s (the policy shipped before it; melp.eval's sweep then
    # failed 0.1-0.35 m/s).
    np.testing.assert_allclose(velocity[0], 0.0, atol=0.05)
    speeds = [c[0] for c in commands[1:]]
    assert np.all(np.diff(velocity) > 0.05), velocity  # faster at each larger command
    # Within melp.eval's tolerance, 0.05 m/s, of each command.
    np.testing.assert_allclose(velocity[1:], speeds, atol=0.05)


def test_the_trained_policy_is_the_warm_start_improved_on_its_mask():
    trained = SparseLinearPolicy.load(DIGIT_TRAINED)
    warm = SparseLinearPolicy.load(DIGIT_WARM_START)
    assert trained.weights.shape == warm.weights.shape == (14, 14)
    assert np.all(np.isfinite(trained.weights))
    assert not np.array_equal(trained.weights, warm.weights)
    assert np.all(trained.weights[~trained.mask] == 0.0)


@pytest.mark.slow
def test_the_trained_policy_follows_0_1_m_per_s_sideways():
    rollout, result = _hop_10_s([(0.0, 0.1, 0.0), (0.0, -0.1, 0.0)])
    np.testing.assert_array_equal(result.lengths, rollout.world.max_steps)  # no fall
    velocity = _last_5_s_velocity(rollout, result, axis=1)  # from MuJoCo
    # Within melp.eval's 0.05 m/s of the command (a level of its lateral row): 0.065
    # and -0.066 m/s here (stage 8's policy, shipped before it: 0.068 and -0.068);
    # stage 8's iteration 105, before its hip-roll gain x 5, moves 0.041 and -0.030 m/s.
    np.testing.assert_allclose(velocity, [0.1, -0.1], atol=0.05)
