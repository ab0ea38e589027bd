"""The fuzz suite of the core (targets in tests/fuzz_core.py, runner in
tests/fuzz_runner.py): every public entry point of melp.slip, melp.policy and
melp.ars, each in its own subprocess, gives a clear error or a correct finite
answer; no abort, panic, hang, slow call or silent non-finite result.

``MELP_FUZZ_EXAMPLES`` sets the hypothesis examples per target (default 200);
``MELP_FUZZ_REPORT=path.jsonl`` appends each target's tally there.
"""

from __future__ import annotations

import os

import pytest

import fuzz_core
import melp._core
from fuzz_runner import assert_target_clean
from melp import ars, policy, slip

EXAMPLES = int(os.environ.get("MELP_FUZZ_EXAMPLES", "200"))


@pytest.mark.parametrize("name", [t.name for t in fuzz_core.TARGETS])
def test_entry_point_gives_a_clear_error_or_a_finite_answer(name):
    assert_target_clean("fuzz_core", name, EXAMPLES)


def test_the_targets_cover_every_public_entry_point():
    """melp.slip, melp.policy and melp.ars re-export melp._core's own objects,
    so fuzzing the first fuzzes the second; each callable is a target."""
    names = {t.name.split(".")[1] for t in fuzz_core.TARGETS}
    for module in (slip, policy, ars):
        for public in module.__all__:
            value = getattr(module, public)
            if not callable(value):
                continue
            assert value is getattr(melp._core, public)
            if public not in {"HopReference", "StanceResult"}:
                assert public in names, f"{module.__name__}.{public} has no fuzz target"
