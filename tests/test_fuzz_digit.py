"""The fuzz suite of the Digit side (targets in tests/fuzz_digit.py, runner in
tests/fuzz_runner.py): HopOptions, BatchRollout and its run, the
melp/DigitHop-v0 environment, melp._core.BatchController's methods and
controller_config, each in its own subprocess, give a clear error or a
correct finite answer; no abort, panic, hang, slow call or silent non-finite
result.

``MELP_FUZZ_EXAMPLES`` sets the hypothesis examples per target (default 30:
each target process compiles the model); ``MELP_FUZZ_REPORT=path.jsonl``
appends each target's tally there.
"""

from __future__ import annotations

import json
import os

import pytest

import fuzz_digit
from fuzz_runner import run_target
from melp._core import BatchController

EXAMPLES = int(os.environ.get("MELP_FUZZ_EXAMPLES", "30"))


@pytest.mark.parametrize("name", [t.name for t in fuzz_digit.TARGETS])
def test_entry_point_gives_a_clear_error_or_a_finite_answer(name):
    report = run_target("fuzz_digit", name, examples=EXAMPLES, timeout_s=300.0)
    if path := os.environ.get("MELP_FUZZ_REPORT"):
        with open(path, "a") as out:
            record = {"target": name, "outcomes": report.outcomes, "wall_s": report.wall_s}
            out.write(json.dumps(record) + "\n")
    assert report.cases > 0, report.describe()
    assert report.bad == {}, report.describe()


def test_the_controller_target_calls_every_public_method():
    """Each public method of BatchController is drawn by the controller target."""
    methods = {m for m in dir(BatchController) if not m.startswith("_")}
    methods -= {"nsim", "config"}  # properties
    drawn = fuzz_digit.CONTROLLER_METHODS
    assert methods <= drawn, f"no fuzz case calls {sorted(methods - drawn)}"
