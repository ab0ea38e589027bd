"""Assertions shared by the test modules, and the repository's root."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
STAGE_8_SHIPPED = (
    REPO_ROOT
    / "training"
    / "probes"
    / (
        "stage8-it105-lateral-gain-5-foot-lift-flight-hip-roll-flight-knee-pitch-placement-0.65"
        "-sideways-push.json"
    )
)
"""The policy shipped until stage 9 (``melp.policy.DIGIT_TRAINED`` before it), whose
measurements some README figures and tests keep."""


def bits(a) -> np.ndarray:
    """The raw 64-bit patterns of a float array."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_same_bits(a, b, message: str = "") -> None:
    """``a`` and ``b`` are the same floats, bit for bit."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, message
    assert np.array_equal(bits(a), bits(b)), message


def user_error(main: Callable[[list[str]], int], argv: Sequence[str], capsys) -> str:
    """Runs a CLI's ``main(argv)`` and asserts it answered as a CLI answers bad
    input: exit code 2 (returned, or argparse's ``SystemExit``), one line on
    stderr, no traceback. Returns that line."""
    try:
        code = main(list(argv))
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err
