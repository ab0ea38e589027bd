"""Assertions shared by the test modules."""

from __future__ import annotations

import numpy as np


def bits(a) -> np.ndarray:
    """The raw 64-bit patterns of a float array."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_same_bits(a, b, message: str = "") -> None:
    """``a`` and ``b`` are the same floats, bit for bit."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, message
    assert np.array_equal(bits(a), bits(b)), message
