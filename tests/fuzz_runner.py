"""Fuzzing public entry points in a subprocess, so that an abort, a hang or a
Rust panic fails one test instead of killing pytest.

    from fuzz_runner import Target, run_target

    TARGETS = [Target("slip.energy", energy_cases(), lambda case: slip.energy(**case),
                      check=finite_result)]
    report = run_target("fuzz_core", "slip.energy", examples=200)  # module, target
    assert report.bad == {}, report.describe()

Rules that matter:

* A target is a :class:`Target`: a name, a hypothesis strategy drawing one
  ``case`` (a dict of keyword arguments, hostile values welcome), a function
  ``call(case)`` that drives the entry point and returns what it returned,
  and an optional ``check(result, case)`` that returns ``None`` for a good
  result or a sentence saying what is wrong with it (a NaN passed off as an
  answer, a state changed by a failed call, ...). Stateful targets build
  their object inside ``call`` and check it there (raise
  :class:`BadResult`).
* ``known_cases`` (regressions, such as the examples of an issue) run first,
  then the hypothesis examples; ``setup()``, if given, runs before them all,
  untimed: it builds what the calls share (a cached, compiled model).
* Targets live in a module under ``tests/`` that defines ``TARGETS``, a list
  of them; :func:`run_target` imports that module in a fresh interpreter
  (``python tests/fuzz_runner.py MODULE NAME EXAMPLES``), runs the target
  for ``EXAMPLES`` hypothesis examples (derandomized: the same cases every
  run) and reads back a tally of outcomes as JSON.
* Outcomes per call: ``ok`` (a result that passed ``check``),
  ``value_error`` / ``type_error`` (a clear error: its message or notes
  name an argument of the case), and the bad ones: ``panic``
  (``PanicException`` reached Python), ``unnamed_error`` (a ValueError or
  TypeError that names no argument), ``other_error`` (any other exception),
  ``silent_non_finite`` (``check`` failed), ``slow`` (one call took more
  than :data:`SLOW_CALL_S` and cannot be interrupted: a target marked
  ``interruptible`` stops on Ctrl-C, so it may), and, for the whole process, ``abort`` (killed
  by a signal, e.g. exit 134 on a failed allocation) and ``hang`` (no end
  within the timeout). The case being run is written to a file before each
  call, so an abort or a hang reports the input that caused it.
* To fuzz another module (the env, rollouts, the controller), write
  ``tests/fuzz_<area>.py`` with its ``TARGETS`` and a test that calls
  ``run_target("fuzz_<area>", name, examples)`` for each, as
  ``tests/test_fuzz_core.py`` does.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

#: A single call slower than this (s) is a bad outcome: nothing may run long
#: without a way to interrupt it.
SLOW_CALL_S = 1.0

#: Outcomes that are not defects.
GOOD_OUTCOMES = ("ok", "value_error", "type_error")

TESTS_DIR = Path(__file__).resolve().parent


class BadResult(Exception):
    """Raised by a stateful target's ``call`` when a result or a state is wrong
    (counted as ``silent_non_finite``)."""


@dataclass(frozen=True)
class Target:
    """One entry point to fuzz (see the module docs)."""

    name: str
    cases: st.SearchStrategy[dict[str, Any]]
    call: Callable[[dict[str, Any]], Any]
    check: Callable[[Any, dict[str, Any]], str | None] | None = None
    #: Stops on Ctrl-C (may take longer than SLOW_CALL_S, within the timeout).
    interruptible: bool = False
    #: Cases run before the hypothesis examples: known regressions.
    known_cases: tuple[dict[str, Any], ...] = ()
    #: Builds, once and untimed before the first case, what the calls share
    #: (a compiled model), so that no case's time includes it.
    setup: Callable[[], Any] | None = None


@dataclass
class Report:
    """The tally of one target's run."""

    target: str
    outcomes: dict[str, int]
    examples: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def cases(self) -> int:
        return sum(self.outcomes.values())

    @property
    def bad(self) -> dict[str, int]:
        return {k: v for k, v in self.outcomes.items() if k not in GOOD_OUTCOMES}

    def describe(self) -> str:
        lines = [f"{self.target}: {self.cases} cases, {self.outcomes}"]
        lines += [f"  {e}" for e in self.examples]
        return "\n".join(lines)


# ---------------------------------------------------------------- strategies

#: Floats that break code: NaN, infinities, zeros, the extremes of f64.
NASTY_FLOATS = [
    math.nan,
    math.inf,
    -math.inf,
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    2.2e-308,
    1e-300,
    1e-12,
    1e12,
    1e300,
    -1e300,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    -1.0,
]


def hostile_floats(lo: float = -10.0, hi: float = 10.0) -> st.SearchStrategy[float]:
    """Mostly plausible floats in ``[lo, hi]``, often a nasty one."""
    return st.one_of(
        st.floats(lo, hi, allow_nan=False, allow_infinity=False),
        st.sampled_from(NASTY_FLOATS),
        st.floats(allow_nan=True, allow_infinity=True),
    )


#: Objects that are not what an argument wants.
WRONG_TYPES = [None, "1.0", b"x", [], {}, object(), 1j, [[1.0], [1.0, 2.0]], {"a": 1}]


def hostile_scalars(lo: float = -10.0, hi: float = 10.0) -> st.SearchStrategy[Any]:
    """A float argument: hostile floats, ints of any size, wrong types."""
    return st.one_of(
        hostile_floats(lo, hi),
        hostile_floats(lo, hi),
        st.integers(-(2**70), 2**70),
        st.sampled_from([10**400, -(10**400), True]),
        st.sampled_from(WRONG_TYPES),
    )


def hostile_ints(lo: int = 0, hi: int = 16) -> st.SearchStrategy[Any]:
    """An integer argument: plausible ints, negative and huge ones, numpy
    integers, floats and wrong types."""
    return st.one_of(
        st.integers(lo, hi),
        st.integers(lo, hi),
        st.sampled_from(
            [-1, -(2**63), 2**31, 2**63, 2**64, 10**30, 1.5, 2.0, True, np.int64(3), np.uint8(2)]
        ),
        st.sampled_from(WRONG_TYPES),
    )


def hostile_arrays(shape: tuple[int, ...], lo: float = -10.0, hi: float = 10.0) -> Any:
    """An array argument: the right shape with hostile values, the wrong
    shape, other dtypes (int, float32, bool, complex, object, str), nested
    lists, ragged lists, scalars and wrong types."""
    n = int(np.prod(shape)) if shape else 1

    def filled(values: list[float]) -> np.ndarray:
        return np.array(values, dtype=np.float64).reshape(shape)

    right = st.lists(hostile_floats(lo, hi), min_size=n, max_size=n).map(filled)
    plausible = st.lists(
        st.floats(lo, hi, allow_nan=False, allow_infinity=False), min_size=n, max_size=n
    ).map(filled)
    wrong_shape = st.sampled_from(
        [
            np.zeros(0),
            np.zeros((0,) + shape[1:]) if shape else np.zeros(0),
            np.zeros(shape + (1,)),
            np.zeros((n + 1,)),
            np.zeros((2, 3, 4, 5)),
            np.zeros((10**6,)) if n < 100 else np.zeros(3),
        ]
    )
    dtypes = plausible.flatmap(
        lambda a: st.sampled_from(
            [
                a.astype(np.float32),
                a.astype(np.int64),
                a.astype(bool),
                a.astype(np.complex128),
                a.astype(object),
                a.astype(str),
                a.tolist(),
                np.asfortranarray(a),
                a[::-1] if a.ndim else a,
            ]
        )
    )
    return st.one_of(
        plausible, right, right, wrong_shape, dtypes, st.sampled_from(WRONG_TYPES + [1.0])
    )


# ---------------------------------------------------------------- the child


def _names_argument(error: BaseException, case: dict[str, Any], extra: tuple[str, ...]) -> bool:
    text = " ".join([str(error), *getattr(error, "__notes__", [])])
    return any(name in text for name in (*case.keys(), *extra))


def _classify(
    target: Target, case: dict[str, Any], names: tuple[str, ...]
) -> tuple[str, str | None]:
    """The outcome of one call and, for a bad one, a line saying why."""
    try:
        result = target.call(case)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BadResult as error:
        return "silent_non_finite", str(error)
    except (ValueError, TypeError) as error:
        kind = "value_error" if isinstance(error, ValueError) else "type_error"
        if _names_argument(error, case, names):
            return kind, None
        return "unnamed_error", f"{type(error).__name__}: {error}"
    except Exception as error:  # noqa: BLE001 (the tally records it)
        return "other_error", f"{type(error).__name__}: {error}"
    except BaseException as error:
        if type(error).__name__ == "PanicException":
            return "panic", f"PanicException: {error}"
        raise
    problem = target.check(result, case) if target.check else None
    if problem:
        return "silent_non_finite", problem
    return "ok", None


def _child(module: str, name: str, examples: int, progress: Path, out: Path) -> None:
    from hypothesis import HealthCheck, given, settings

    targets = {t.name: t for t in importlib.import_module(module).TARGETS}
    target = targets[name]
    names = getattr(importlib.import_module(module), "ARGUMENT_NAMES", ())
    tally: Counter[str] = Counter()
    bad_examples: list[str] = []

    fuzz_settings = settings(
        max_examples=examples,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
    )

    def one(case: dict[str, Any]) -> None:
        progress.write_text(_describe(case))
        start = time.perf_counter()
        outcome, why = _classify(target, case, names)
        elapsed = time.perf_counter() - start
        if elapsed > SLOW_CALL_S and not target.interruptible:
            outcome, why = "slow", f"{elapsed:.2f} s"
        tally[outcome] += 1
        if why and len(bad_examples) < 5:
            bad_examples.append(f"{outcome}: {why} <- {_describe(case)}")

    if target.setup is not None:
        target.setup()
    for case in target.known_cases:
        one(case)
    fuzz_settings(given(case=target.cases)(one))()
    out.write_text(json.dumps({"outcomes": dict(tally), "examples": bad_examples}))


def _describe(case: dict[str, Any]) -> str:
    def short(v: Any) -> str:
        if isinstance(v, np.ndarray):
            head = np.array2string(v.ravel()[:8], threshold=8)
            return f"array(shape={v.shape}, dtype={v.dtype}, head={head})"
        text = repr(v)
        return text if len(text) < 200 else text[:200] + "..."

    return "{" + ", ".join(f"{k}={short(v)}" for k, v in case.items()) + "}"


# ---------------------------------------------------------------- the parent


def run_target(module: str, name: str, examples: int = 100, timeout_s: float = 120.0) -> Report:
    """Runs the target ``name`` of ``tests/<module>.py`` for ``examples``
    hypothesis examples in a fresh interpreter and returns its tally; an
    abort or a hang is one more outcome, with the case that caused it."""
    with tempfile.TemporaryDirectory(prefix="melp-fuzz-") as tmp:
        progress, out = Path(tmp) / "case", Path(tmp) / "tally.json"
        command = [sys.executable, __file__, module, name, str(examples), str(progress), str(out)]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS_DIR), *sys.path]))
        start = time.perf_counter()
        try:
            child = subprocess.run(
                command, capture_output=True, text=True, timeout=timeout_s, env=env
            )
        except subprocess.TimeoutExpired:
            last = progress.read_text() if progress.exists() else "?"
            return Report(name, {"hang": 1}, [f"hang after {timeout_s} s <- {last}"], timeout_s)
        wall = time.perf_counter() - start
        if child.returncode != 0 or not out.exists():
            last = progress.read_text() if progress.exists() else "?"
            kind = "abort" if child.returncode < 0 or child.returncode > 128 else "crash"
            tail = child.stderr.strip().splitlines()[-3:]
            why = f"{kind} (exit {child.returncode}) <- {last}; stderr: {' | '.join(tail)}"
            return Report(name, {kind: 1}, [why], wall)
        data = json.loads(out.read_text())
        return Report(name, data["outcomes"], data["examples"], wall)


def assert_target_clean(module: str, name: str, examples: int, timeout_s: float = 120.0) -> None:
    """Runs the target (:func:`run_target`) and asserts it ran cases and had no
    bad outcome; with ``MELP_FUZZ_REPORT=file.jsonl`` its tally is appended there."""
    report = run_target(module, name, examples=examples, timeout_s=timeout_s)
    if path := os.environ.get("MELP_FUZZ_REPORT"):
        with open(path, "a") as out:
            record = {"target": name, "outcomes": report.outcomes, "wall_s": report.wall_s}
            out.write(json.dumps(record) + "\n")
    assert report.cases > 0, report.describe()
    assert report.bad == {}, report.describe()


if __name__ == "__main__":
    # Run as the module `fuzz_runner`, not `__main__`, so that targets raising
    # fuzz_runner.BadResult are classified by the same class.
    import fuzz_runner

    module_name, target_name, n_examples, progress_path, out_path = sys.argv[1:6]
    try:
        fuzz_runner._child(
            module_name, target_name, int(n_examples), Path(progress_path), Path(out_path)
        )
    except Exception:
        traceback.print_exc()
        sys.exit(3)
