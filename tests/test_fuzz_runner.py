"""The fuzz runner sees each kind of defect (targets in tests/fuzz_selftest.py)."""

from __future__ import annotations

import pytest

from fuzz_runner import run_target


@pytest.mark.parametrize(
    "name, outcome",
    [
        ("aborts", "abort"),
        ("corrupts", "silent_non_finite"),
        ("unnamed", "unnamed_error"),
        ("nan", "silent_non_finite"),
    ],
)
def test_the_runner_reports_each_defect(name, outcome):
    report = run_target("fuzz_selftest", name, examples=30)
    assert outcome in report.bad, report.describe()


def test_the_runner_reports_a_hang_with_its_case():
    report = run_target("fuzz_selftest", "hangs", examples=5, timeout_s=5.0)
    assert report.bad == {"hang": 1} and "x=" in report.examples[0], report.describe()


def test_a_clear_error_naming_the_argument_is_not_a_defect():
    report = run_target("fuzz_selftest", "named", examples=20)
    assert report.bad == {} and report.outcomes["value_error"] == report.cases
