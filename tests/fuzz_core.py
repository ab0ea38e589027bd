"""Fuzz targets of the core: every public entry point of melp.slip,
melp.policy and melp.ars (the same objects as the melp._core functions and
classes behind them), driven by :mod:`fuzz_runner` in a subprocess.

Cases mix plausible inputs (so the calls reach deep into the core: liftoffs,
flights, ARS updates) with hostile ones: NaN, infinities, zeros, the
extremes of f64, negative and huge integers, wrong shapes, dtypes and
types. Checks: a result is finite wherever the docs promise it (NaN only as
the documented marker of a failed stance or hop), and a call that fails
leaves its object unchanged.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

from fuzz_runner import (
    WRONG_TYPES,
    BadResult,
    Target,
    hostile_arrays,
    hostile_floats,
    hostile_ints,
    hostile_scalars,
)
from melp import ars, policy, slip
from strategies import slip_params, touchdown_states

#: Names an error may use besides the keyword arguments of a case.
ARGUMENT_NAMES = (
    "params",
    "states",
    "touchdown_state",
    "touchdown_states",
    "observation",
    "observations",
    "returns",
    "delta",
    "weights",
    "mask",
    "mean",
    "std",
    "dim",
    "policy file",
    "ARS state",
    "apex_height",
    "speeds",
    "apex_heights",
    "touchdown_angles",
    "unnormalized",
    "stiffness",
    "batch",
)

EARTH = slip.SlipParams(mass=47.9, leg_length=1.0, stiffness=12_000.0)
#: The touchdown of issue 8's abort example, and a hopper at rest on its
#: spring (it bounces forever, never lifting off).
ISSUE_TOUCHDOWN = [-0.199, 1.0, 0.9798, -0.5]
RESTING = [0.0, 0.0, 0.99, 0.0]
#: Touchdowns worth trying: the issue's example, a hopper at rest on its
#: spring (never lifts off), a grazing and a vertical one.
SPECIAL_STATES = [
    [-0.199, 1.0, 0.9798, -0.5],
    [0.0, 0.0, 0.99, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0, -3.0],
    [-0.5, 5.0, 0.866, -0.01],
]


def finite(values: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


def sometimes(default: Any, hostile: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """The default half of the time, else a hostile value."""
    return st.one_of(st.just(default), hostile)


def params_values() -> st.SearchStrategy[Any]:
    hostile_params = st.builds(
        lambda m, k, g: _try_params(m, k, g),
        hostile_floats(1e-3, 1e3),
        hostile_floats(1.0, 1e6),
        hostile_floats(0.1, 30.0),
    )
    return st.one_of(st.just(EARTH), slip_params(), hostile_params, st.sampled_from(WRONG_TYPES))


def _try_params(mass: float, stiffness: float, gravity: float) -> Any:
    try:
        return slip.SlipParams(mass, 1.0, stiffness, gravity)
    except ValueError:
        return EARTH


def touchdown_values() -> st.SearchStrategy[Any]:
    return st.one_of(
        touchdown_states(EARTH),
        st.sampled_from(SPECIAL_STATES),
        hostile_arrays((4,), -2.0, 2.0),
    )


def batch_values() -> st.SearchStrategy[Any]:
    rows = st.lists(
        st.one_of(touchdown_states(EARTH), st.sampled_from(SPECIAL_STATES)), min_size=1, max_size=6
    ).map(np.array)
    return st.one_of(rows, rows, hostile_arrays((3, 4), -2.0, 2.0))


TOLERANCES = {
    "rtol": sometimes(1e-10, hostile_scalars(1e-14, 1e-2)),
    "atol": sometimes(1e-12, hostile_scalars(1e-14, 1e-2)),
}
T_MAX = sometimes(5.0, hostile_scalars(0.0, 1e3))
THREADS = sometimes(None, hostile_ints(1, 4))


# ---------------------------------------------------------------- slip checks


def check_params(result: Any, case: dict[str, Any]) -> str | None:
    values = [result.mass, result.leg_length, result.stiffness, result.gravity]
    return None if finite(values) and min(values) > 0 else f"accepted {values}"


def check_stance(result: Any, case: dict[str, Any]) -> str | None:
    if not (finite(result.t) and finite(result.states) and math.isfinite(result.duration)):
        return "non-finite trajectory or duration"
    if (result.failure is None) != finite(result.liftoff):
        return f"liftoff {result.liftoff} with failure {result.failure}"
    return None


def check_stance_batch(result: Any, case: dict[str, Any]) -> str | None:
    liftoff, durations = result
    rows = np.column_stack([liftoff, durations])
    if np.any(np.isinf(rows)):
        return "an infinite liftoff or duration"
    nan = np.isnan(rows)
    if not np.all(nan.all(axis=1) == nan.any(axis=1)):
        return "a row partly NaN (NaN rows are the documented failures)"
    return None


def check_energy(result: Any, case: dict[str, Any]) -> str | None:
    return None if finite(result) else f"energy {result}"


def check_reference(result: Any, case: dict[str, Any]) -> str | None:
    references = result if isinstance(result, list) else [result]
    for reference in references:
        if not finite(reference.samples) or len(reference) == 0:
            return "non-finite or empty samples"
        events = [reference.liftoff_time, reference.apex_time, reference.touchdown_time]
        events += [*reference.liftoff_state, *reference.touchdown_state]
        if reference.failure is None and not finite(events):
            return f"non-finite events without a failure: {events}"
        t = float(reference.t[-1]) * 0.5
        if not finite(reference.at(t)):
            return "non-finite at()"
    return None


def check_apex(result: Any, case: dict[str, Any]) -> str | None:
    speed, height = (np.asarray(r, dtype=float) for r in result)
    if np.any(np.isinf(speed)) or np.any(np.isinf(height)):
        return f"infinite apex {result}"
    if not np.array_equal(np.isnan(speed), np.isnan(height)):
        return "half-NaN apex"
    return None


def check_finite(result: Any, case: dict[str, Any]) -> str | None:
    return None if finite(result) else f"non-finite result {result!r}"


def hop_reference_at(case: dict[str, Any]) -> Any:
    reference = slip.hop_reference(EARTH, [-0.199, 1.0, 0.9798, -0.5], dt=1e-3)
    return reference.at(case["t"])


# -------------------------------------------------------------- policy targets

PLAUSIBLE_WEIGHTS = st.lists(
    st.one_of(st.floats(-5, 5), st.sampled_from([1e300, -1e300, 1e-300])), min_size=6, max_size=6
).map(lambda v: np.array(v).reshape(2, 3))


def make_policy(weights: np.ndarray) -> policy.SparseLinearPolicy:
    mask = np.array([[True, False, True], [False, True, True]])
    return policy.SparseLinearPolicy(weights, mask)


def policy_act(case: dict[str, Any]) -> Any:
    p = make_policy(case["weights"])
    p.set_normalization(case["mean"], case["std"])
    return p.act(case["observation"])


def state_of(p: policy.SparseLinearPolicy) -> str:
    return p.to_json()


def policy_mutations(case: dict[str, Any]) -> Any:
    """Each mutator with a hostile argument: a failure changes nothing, a
    success leaves a finite policy that saves and loads back."""
    p = make_policy(case["weights"])
    for method, args in case["calls"]:
        before = state_of(p)
        try:
            getattr(p, method)(*args)
        except (ValueError, TypeError):
            if state_of(p) != before:
                raise BadResult(f"failed {method} changed the policy") from None
            continue
        if not (finite(p.weights) and finite(p.observation_mean) and finite(p.observation_std)):
            raise BadResult(f"{method} left a non-finite policy")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "policy.json"
        p.save(path)
        if policy.SparseLinearPolicy.load(path) != p:
            raise BadResult("save/load is not a round trip")
    return p.weights


POLICY_CALLS = st.lists(
    st.one_of(
        st.tuples(st.just("add_to_parameters"), st.tuples(hostile_arrays((4,), -1e300, 1e300))),
        st.tuples(st.just("set_weights"), st.tuples(hostile_arrays((2, 3)))),
        st.tuples(
            st.just("set_normalization"),
            st.tuples(hostile_arrays((3,)), hostile_arrays((3,), 1e-9, 10.0)),
        ),
    ),
    min_size=1,
    max_size=5,
)


def policy_act_batch(case: dict[str, Any]) -> Any:
    return policy.act_batch(**case)


def mutated_document(document: dict[str, Any]) -> st.SearchStrategy[str]:
    """JSON text of ``document`` with one field replaced by a hostile value."""
    keys = list(document)
    hostile = st.sampled_from(
        [None, -1, 2**64, 1e400, "x", [], {}, [[1e308] * 3] * 2, [[True] * 3] * 2, [0.0] * 10**5]
    )

    def replace(key: str, value: Any) -> str:
        text = json.dumps({**document, key: value}, allow_nan=True)
        return text.replace("1e+400", "1e400")

    return st.one_of(
        st.just(json.dumps(document)), st.builds(replace, st.sampled_from(keys), hostile)
    )


POLICY_DOCUMENT = json.loads(make_policy(np.zeros((2, 3))).to_json())


# ---------------------------------------------------------------- ars targets


def running_stats(case: dict[str, Any]) -> Any:
    stats = ars.RunningStats(case["dim"])
    for rows in case["pushes"]:
        count, mean = stats.count, stats.mean
        try:
            stats.push(rows)
        except (ValueError, TypeError):
            if stats.count != count or not np.array_equal(stats.mean, mean):
                raise BadResult("a failed push changed the statistics") from None
    other = ars.RunningStats(stats.mean.size)
    try:
        other.push(np.full(stats.mean.size, 1e308))
        stats.merge(other)
    except ValueError:
        pass
    if not (finite(stats.mean) and finite(stats.variance)):
        raise BadResult("non-finite statistics")
    return stats.mean


def new_ars(case: dict[str, Any]) -> Any:
    p = make_policy(np.zeros((2, 3)))
    made = ars.ARS(p, **case)
    if not (finite(made.ask()) and all(finite(v) for v in made.normalization)):
        raise BadResult("a new ARS asks or normalizes with non-finite values")
    return made.iteration


def ars_tell(case: dict[str, Any]) -> Any:
    """A run of tells with hostile returns and observations: a failed tell
    changes nothing; the state stays finite, saves and loads back."""
    optimizer = ars.ARS(make_policy(np.zeros((2, 3))), n_directions=2, version=case["version"])
    for returns, observations in case["tells"]:
        before = optimizer.to_json()
        try:
            report = optimizer.tell(returns, observations)
        except (ValueError, TypeError):
            if optimizer.to_json() != before:
                raise BadResult("a failed tell changed the state") from None
            continue
        if not finite(list(report.values())):
            raise BadResult(f"non-finite report {report}")
        weights = optimizer.ask()
        mean, std = optimizer.normalization
        if not (finite(weights) and finite(mean) and finite(std)):
            raise BadResult("a non-finite state after tell")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ars.json"
        optimizer.save(path)
        if ars.ARS.load(path) != optimizer:
            raise BadResult("save/load is not a round trip")
    return optimizer.policy.weights


TELLS = st.lists(
    st.tuples(
        st.one_of(
            st.lists(st.floats(-10, 10), min_size=4, max_size=4).map(np.array),
            hostile_arrays((4,), -1e308, 1e308),
        ),
        st.one_of(
            st.none(),
            st.lists(st.floats(-10, 10), min_size=6, max_size=6).map(
                lambda v: np.array(v).reshape(2, 3)
            ),
            hostile_arrays((2, 3), -1e308, 1e308),
        ),
    ),
    min_size=1,
    max_size=6,
)

ARS_DOCUMENT = json.loads(
    ars.ARS(make_policy(np.zeros((2, 3))), n_directions=2, top_directions=1).to_json()
)


def ars_from_json(case: dict[str, Any]) -> Any:
    text = case["text"]
    try:
        document = json.loads(text)
    except json.JSONDecodeError:
        document = None
    nested = case["nested"]
    if isinstance(document, dict) and nested and isinstance(document.get(nested[0]), dict):
        section, key, value = nested
        document[section][key] = value
        text = json.dumps(document).replace("1e+400", "1e400")
    restored = ars.ARS.from_json(text)
    if not finite(restored.ask()):
        raise BadResult("a loaded state asks non-finite weights")
    return restored.iteration


# ---------------------------------------------------------------- the targets

TARGETS = [
    Target(
        "slip.SlipParams",
        st.fixed_dictionaries(
            {
                "mass": hostile_scalars(1e-3, 1e3),
                "leg_length": hostile_scalars(0.1, 2.0),
                "stiffness": hostile_scalars(1.0, 1e6),
                "gravity": hostile_scalars(0.1, 30.0),
            }
        ),
        lambda case: slip.SlipParams(**case),
        check_params,
    ),
    Target(
        "slip.stance",
        st.fixed_dictionaries(
            {"params": params_values(), "touchdown_state": touchdown_values(), "t_max": T_MAX},
            optional=TOLERANCES,
        ),
        lambda case: slip.stance(**case),
        check_stance,
        known_cases=({"params": EARTH, "touchdown_state": RESTING, "t_max": 1e300},),
    ),
    Target(
        "slip.stance_batch",
        st.fixed_dictionaries(
            {"params": params_values(), "touchdown_states": batch_values(), "threads": THREADS},
            optional={"t_max": T_MAX, **TOLERANCES},
        ),
        lambda case: slip.stance_batch(**case),
        check_stance_batch,
        known_cases=(
            {"params": EARTH, "touchdown_states": [RESTING] * 4, "t_max": 1e300, "threads": 1},
            {"params": EARTH, "touchdown_states": [ISSUE_TOUCHDOWN], "threads": 2**64},
        ),
        interruptible=True,
    ),
    Target(
        "slip.energy",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "states": st.one_of(
                    hostile_arrays((4,), -1e200, 1e200), hostile_arrays((3, 4), -1e200, 1e200)
                ),
            }
        ),
        lambda case: slip.energy(**case),
        check_energy,
        known_cases=(
            {"params": EARTH, "states": [0.0, 1e200, 0.5, 0.0]},
            {"params": EARTH, "states": [0.0, 1e160, -1e300, 0.0]},
        ),
    ),
    Target(
        "slip.hop_reference",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "touchdown_state": touchdown_values(),
                "dt": hostile_scalars(1e-4, 1e-2),
            },
            optional={
                "touchdown_angle": sometimes(None, hostile_scalars(-1.6, 1.6)),
                "t_max": T_MAX,
                **TOLERANCES,
            },
        ),
        lambda case: slip.hop_reference(**case),
        check_reference,
        known_cases=(
            {"params": EARTH, "touchdown_state": ISSUE_TOUCHDOWN, "dt": 1e-12},
            {"params": EARTH, "touchdown_state": ISSUE_TOUCHDOWN, "dt": 5e-324},
            {"params": EARTH, "touchdown_state": RESTING, "dt": 1e-3, "t_max": 1e300},
        ),
    ),
    Target(
        "slip.hop_reference_batch",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "touchdown_states": batch_values(),
                "dt": hostile_scalars(1e-4, 1e-2),
                "threads": THREADS,
            },
            optional={"touchdown_angle": sometimes(None, hostile_scalars(-1.6, 1.6))},
        ),
        lambda case: slip.hop_reference_batch(**case),
        check_reference,
        known_cases=({"params": EARTH, "touchdown_states": [ISSUE_TOUCHDOWN] * 3, "dt": 1e-12},),
        interruptible=True,
    ),
    Target(
        "slip.HopReference.at",
        st.fixed_dictionaries({"t": hostile_scalars(-1.0, 2.0)}),
        hop_reference_at,
        check_finite,
    ),
    Target(
        "slip.return_map",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "speed": hostile_scalars(-3.0, 3.0),
                "apex_height": hostile_scalars(0.5, 2.0),
                "touchdown_angle": hostile_scalars(-1.6, 1.6),
            },
            optional=TOLERANCES,
        ),
        lambda case: slip.return_map(**case),
        check_apex,
    ),
    Target(
        "slip.return_map_batch",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "speeds": hostile_arrays((3,), -3.0, 3.0),
                "apex_heights": hostile_arrays((3,), 0.5, 2.0),
                "touchdown_angles": hostile_arrays((3,), -1.6, 1.6),
                "threads": THREADS,
            }
        ),
        lambda case: slip.return_map_batch(**case),
        check_apex,
        interruptible=True,
    ),
    Target(
        "slip.fixed_points",
        st.fixed_dictionaries(
            {
                "params": params_values(),
                "speed": hostile_scalars(-3.0, 3.0),
                "apex_height": hostile_scalars(0.5, 2.0),
            },
            optional=TOLERANCES,
        ),
        lambda case: slip.fixed_points(**case),
        check_finite,
        interruptible=True,
    ),
    Target(
        "policy.SparseLinearPolicy",
        st.fixed_dictionaries(
            {"weights": hostile_arrays((2, 3))},
            optional={
                "mask": hostile_arrays((2, 3), 0.0, 1.0),
                "observation_names": st.sampled_from(
                    [["a", "b", "c"], ["a", "a", "b"], ["", "b", "c"], "abc", [1, 2, 3], None]
                ),
                "action_names": st.sampled_from([["x", "y"], ["x"], None, [None, None]]),
            },
        ),
        lambda case: policy.SparseLinearPolicy(**case).weights,
        check_finite,
    ),
    Target(
        "policy.SparseLinearPolicy.act",
        st.fixed_dictionaries(
            {
                "weights": PLAUSIBLE_WEIGHTS,
                "mean": sometimes(np.zeros(3), hostile_arrays((3,), -1e300, 1e300)),
                "std": sometimes(np.ones(3), hostile_arrays((3,), 1e-300, 1e3)),
                "observation": hostile_arrays((3,), -1e300, 1e300),
            }
        ),
        policy_act,
        check_finite,
        known_cases=(
            {
                "weights": np.full((2, 3), 1e300),
                "mean": np.zeros(3),
                "std": np.ones(3),
                "observation": np.full(3, 1e300),
            },
        ),
    ),
    Target(
        "policy.SparseLinearPolicy.mutators",
        st.fixed_dictionaries({"weights": PLAUSIBLE_WEIGHTS, "calls": POLICY_CALLS}),
        policy_mutations,
        check_finite,
    ),
    Target(
        "policy.act_batch",
        st.fixed_dictionaries(
            {
                "weights": st.one_of(
                    PLAUSIBLE_WEIGHTS.map(lambda w: np.stack([w, -w])),
                    hostile_arrays((2, 2, 3), -1e300, 1e300),
                ),
                "observations": hostile_arrays((2, 3), -1e300, 1e300),
                "threads": THREADS,
            },
            optional={
                "mean": hostile_arrays((3,), -1e300, 1e300),
                "std": hostile_arrays((3,), 1e-300, 1e3),
            },
        ),
        policy_act_batch,
        check_finite,
        known_cases=(
            {"weights": np.full((1, 2, 3), 1e300), "observations": np.full((1, 3), 1e300)},
            {"weights": np.zeros((1, 2, 3)), "observations": np.zeros((1, 3)), "threads": 2**63},
        ),
    ),
    Target(
        "policy.SparseLinearPolicy.from_json",
        st.fixed_dictionaries({"text": mutated_document(POLICY_DOCUMENT)}),
        lambda case: policy.SparseLinearPolicy.from_json(case["text"]).weights,
        check_finite,
    ),
    Target(
        "ars.RunningStats",
        st.fixed_dictionaries(
            {
                "dim": hostile_ints(0, 4),
                "pushes": st.lists(
                    st.one_of(hostile_arrays((3,), -1e308, 1e308), hostile_arrays((2, 3))),
                    max_size=4,
                ),
            }
        ),
        running_stats,
        check_finite,
        known_cases=(
            {"dim": 10**12, "pushes": []},
            {"dim": -1, "pushes": []},
            {"dim": 2, "pushes": [[[1.0, 2.0], [1e308, -1e308], [-1e308, 1e308]]]},
        ),
    ),
    Target(
        "ars.ARS",
        st.fixed_dictionaries(
            {},
            optional={
                "n_directions": hostile_ints(1, 8),
                "top_directions": sometimes(None, hostile_ints(1, 8)),
                "step_size": hostile_scalars(1e-3, 1.0),
                "noise": hostile_scalars(1e-3, 1.0),
                "version": st.sampled_from(["v1", "v2", "V2-t", "v3", "", None, 2]),
                "seed": hostile_ints(0, 2**64 - 1),
                "unnormalized": st.sampled_from([[], ["s0"], [2], [3], [-1], ["nope"], [1.5]]),
            },
        ),
        new_ars,
        None,
        known_cases=({"n_directions": 10**9}, {"n_directions": -1}, {"noise": 1e308}),
    ),
    Target(
        "ars.ARS.tell",
        st.fixed_dictionaries({"version": st.sampled_from(["v1", "v2"]), "tells": TELLS}),
        ars_tell,
        check_finite,
        known_cases=(
            {
                "version": "v2",
                "tells": [
                    (np.zeros(4), np.array([[1e308, -1e308, 1e308], [-1e308, 1e308, -1e308]]))
                ]
                * 2,
            },
            {"version": "v1", "tells": [(np.array([1e308, -1e308, 0.0, 0.0]), None)] * 2},
        ),
    ),
    Target(
        "ars.ARS.from_json",
        st.fixed_dictionaries(
            {
                "text": st.one_of(mutated_document(ARS_DOCUMENT), st.sampled_from(["", "{", "[]"])),
                "nested": st.one_of(
                    st.none(),
                    st.tuples(
                        st.sampled_from(["config", "stats"]),
                        st.sampled_from(
                            ["n_directions", "top_directions", "noise", "count", "mean", "m2"]
                        ),
                        st.sampled_from(
                            [-1, 0, 2**64, 10**9, 1e400, [1e308, -1e308, 1.0], [-1.0] * 3, "x"]
                        ),
                    ),
                ),
            }
        ),
        ars_from_json,
        None,
    ),
]
