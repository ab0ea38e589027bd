"""The fuzz suite of the Digit side (targets in tests/fuzz_digit.py, runner in
tests/fuzz_runner.py): HopOptions, BatchRollout and its run, the
melp/DigitHop-v0 environment, melp._core.BatchController's methods and
controller_config, each in its own subprocess, give a clear error or a
correct finite answer; no abort, panic, hang, slow call or silent non-finite
result.

``MELP_FUZZ_EXAMPLES`` sets the hypothesis examples per target (default 40:
each target process compiles the model); ``MELP_FUZZ_REPORT=path.jsonl``
appends each target's tally there.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import fuzz_digit
from fuzz_runner import assert_target_clean
from melp._core import BatchController
from melp.digit.controller import make_controller
from melp.hopping import HopOptions, HopWorld

EXAMPLES = int(os.environ.get("MELP_FUZZ_EXAMPLES", "40"))


@pytest.mark.parametrize("name", [t.name for t in fuzz_digit.TARGETS])
def test_entry_point_gives_a_clear_error_or_a_finite_answer(name):
    assert_target_clean("fuzz_digit", name, EXAMPLES, timeout_s=300.0)


def test_the_controller_target_calls_every_public_method():
    """Each public method of BatchController is drawn by the controller target."""
    methods = {m for m in dir(BatchController) if not m.startswith("_")}
    methods -= {"nsim", "config"}  # properties
    drawn = fuzz_digit.CONTROLLER_METHODS
    assert methods <= drawn, f"no fuzz case calls {sorted(methods - drawn)}"


def test_a_step_policy_refuses_a_policy_too_large_for_finite_actions_and_changes_nothing():
    world = HopWorld(HopOptions(max_seconds=0.02))
    fuzzed, twin = (make_controller(world.model, 2, world.options.controller) for _ in "ab")
    qpos = np.broadcast_to(world.initial_qpos, (2, world.model.nq)).copy()
    qvel = np.zeros((2, world.model.nv))
    schedules = [world.schedule((0.3, 0.0, 0.0), seed=s) for s in (1, 2)]
    options = [world.episode_options(s) for s in (3, 4)]
    for controller in (fuzzed, twin):
        controller.reset([0, 1], qpos, qvel, schedules, options)
    with pytest.raises(ValueError, match="weights"):
        fuzzed.step_policy(qpos, qvel, np.full((2, 14, 14), 1.7e308))
    after, expected = fuzzed.observe(qpos, qvel), twin.observe(qpos, qvel)
    assert all(np.array_equal(after[k], expected[k]) for k in expected)
