"""Targets that misbehave on purpose, for tests/test_fuzz_runner.py: the
runner must see each defect."""

from __future__ import annotations

import math
import os
import time

from hypothesis import strategies as st

from fuzz_runner import BadResult, Target


def aborts(case):
    if case["x"] > 5:
        os.abort()
    return case["x"]


def hangs(case):
    time.sleep(3600)


def corrupts(case):
    raise BadResult("state changed by a failed call")


def unnamed(case):
    raise ValueError("something is wrong")


def named(case):
    raise ValueError(f"x must be small, got {case['x']}")


CASES = st.fixed_dictionaries({"x": st.integers(0, 10)})

TARGETS = [
    Target("aborts", CASES, aborts),
    Target("hangs", CASES, hangs),
    Target("corrupts", CASES, corrupts),
    Target("unnamed", CASES, unnamed),
    Target("named", CASES, named),
    Target("nan", CASES, lambda case: math.nan, lambda r, c: None if r == r else "NaN result"),
]
