"""Timing statistics shared by the benchmarks: interleaved repeats, median and range.

    from melp.bench.timing import measure, per_repeat_ratio, spread, format_spread

    times = measure({"old": old, "new": new}, repeats=9, number={"old": 10, "new": 2000})
    speedup = spread(per_repeat_ratio(times["old"], times["new"]))
    print(format_spread(speedup, "{:.0f}"), "x")   # "250 (203–275) x"
    json.dumps(speedup)                        # {"median": .., "min": .., "max": .., "n": 9}

Rules that matter:

* Report the median and the range (min–max) over the repeats, never the best:
  on a shared machine the best run is the luckiest one, not the typical one.
* :func:`measure` runs the cases round-robin (repeat 1 of each case, then
  repeat 2, ...), so a burst of load from elsewhere slows baseline and new
  code alike, and a ratio is taken per repeat (:func:`per_repeat_ratio`)
  before its spread is summarised: the spread of a ratio is then the spread
  actually seen between two codes measured side by side, not the ratio of
  two independent extremes.
* One warm-up call of every case precedes the timed repeats (imports,
  caches, thread pools).
* Times are seconds per call (the mean over ``number`` calls in one repeat).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping, Sequence

#: Default number of repeats of each case.
REPEATS = 9


def measure(
    cases: Mapping[str, Callable[[], object]],
    *,
    repeats: int = REPEATS,
    number: Mapping[str, int] | None = None,
) -> dict[str, list[float]]:
    """Seconds per call of each case, one value per repeat, the cases interleaved.

    ``number[name]`` (default 1) calls of case ``name`` make one repeat; the
    value recorded is their mean. Returns ``{name: [s, ...]}`` with ``repeats``
    values each."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    number = dict(number or {})
    unknown = set(number) - set(cases)
    if unknown:
        raise ValueError(f"number names unknown cases: {sorted(unknown)}")
    if any(n < 1 for n in number.values()):
        raise ValueError(f"number must be >= 1 for every case, got {number}")
    for fn in cases.values():  # warm-up
        fn()
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            calls = number.get(name, 1)
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            times[name].append((time.perf_counter() - start) / calls)
    return times


def per_repeat_ratio(numerator: Sequence[float], denominator: Sequence[float]) -> list[float]:
    """``numerator[i] / denominator[i]`` for each repeat ``i`` (e.g. baseline
    time over new time: the speedup seen in that repeat)."""
    if len(numerator) != len(denominator) or not numerator:
        raise ValueError(
            f"numerator and denominator need the same non-zero length, "
            f"got {len(numerator)} and {len(denominator)}"
        )
    return [a / b for a, b in zip(numerator, denominator, strict=True)]


def spread(values: Sequence[float]) -> dict[str, float]:
    """``{"median", "min", "max", "n"}`` of ``values`` (one per repeat)."""
    if not values:
        raise ValueError("values is empty")
    return {
        "median": statistics.median(values),
        "min": min(values),
        "max": max(values),
        "n": len(values),
    }


def rates(count: float, seconds: Sequence[float]) -> list[float]:
    """``count / s`` for each repeat (e.g. steps per second)."""
    return [count / s for s in seconds]


def format_spread(s: Mapping[str, float], fmt: str = "{:.3g}", scale: float = 1.0) -> str:
    """``"median (min–max)"`` of a :func:`spread`, each figure multiplied by
    ``scale`` (a unit: 1e6 prints seconds as microseconds) and formatted by ``fmt``."""
    low, mid, high = (fmt.format(s[key] * scale) for key in ("min", "median", "max"))
    return f"{mid} ({low}–{high})"
