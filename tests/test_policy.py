"""Tests of melp.policy: the action is ``W @ ((s - mean) / std)``, training
touches the masked entries only, the JSON file round-trips bit for bit and is
written atomically, the batch equals a loop bit for bit whatever the thread
count, and bad input raises a ValueError naming the argument.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from checks import assert_same_bits
from melp.policy import SparseLinearPolicy, act_batch

SOME = settings(max_examples=60, deadline=None)

FILE_KEYS = {
    "format",
    "version",
    "observation_names",
    "action_names",
    "weights",
    "mask",
    "observation_mean",
    "observation_std",
}


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _matrix(n_rows: int, n_cols: int, elements: st.SearchStrategy) -> st.SearchStrategy:
    return st.lists(
        st.lists(elements, min_size=n_cols, max_size=n_cols), min_size=n_rows, max_size=n_rows
    ).map(np.array)


@st.composite
def policies(draw, elements=None, std_elements=None):
    """``(policy, weights, mask, mean, std)`` with a random mask and a
    normalization set."""
    elements = _floats(-10, 10) if elements is None else elements
    std_elements = _floats(0.1, 10) if std_elements is None else std_elements
    n_act = draw(st.integers(1, 6))
    n_obs = draw(st.integers(1, 10))
    weights = draw(_matrix(n_act, n_obs, elements)).astype(float)
    mask = draw(_matrix(n_act, n_obs, st.booleans())).astype(bool)
    mean = np.array(draw(st.lists(elements, min_size=n_obs, max_size=n_obs)))
    std = np.array(draw(st.lists(std_elements, min_size=n_obs, max_size=n_obs)))
    policy = SparseLinearPolicy(weights, mask)
    policy.set_normalization(mean, std)
    return policy, weights, mask, mean, std


def describe(weights, mask, mean, std, observation=None) -> str:
    text = (
        f"weights={weights.tolist()!r}, mask={mask.tolist()!r}, "
        f"mean={mean.tolist()!r}, std={std.tolist()!r}"
    )
    if observation is not None:
        text += f", observation={np.asarray(observation).tolist()!r}"
    return text


# --------------------------------------------------------------------------
# The action.


def test_act_is_the_matrix_vector_product_on_a_small_case():
    policy = SparseLinearPolicy([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], [[1, 0, 1], [0, 1, 0]])
    assert policy.act([1.0, 2.0, 3.0]).tolist() == [8.0, 26.0]
    policy.set_normalization([1.0, 0.0, -1.0], [1.0, 2.0, 4.0])
    # normalized: [0, 1, 1]
    assert policy.act([1.0, 2.0, 3.0]).tolist() == [3.0, 9.0]


@SOME
@given(policies(), st.data())
def test_act_is_w_times_the_normalized_observation(case, data):
    policy, weights, mask, mean, std = case
    observation = np.array(
        data.draw(st.lists(_floats(-10, 10), min_size=len(mean), max_size=len(mean)))
    )
    action = policy.act(observation)
    normalized = (observation - mean) / std
    expected = weights @ normalized
    scale = np.abs(weights) @ np.abs(normalized)
    where = describe(weights, mask, mean, std, observation)
    assert action.shape == (weights.shape[0],), where
    error = np.abs(action - expected)
    assert np.all(error <= 1e-13 * (1 + scale)), (
        f"{where}: {action.tolist()!r} vs {expected.tolist()!r}"
    )
    # The mask says what trains, not what acts.
    assert policy.shape == weights.shape and policy.mask.tolist() == mask.tolist(), where
    assert_same_bits(policy.weights, weights, where)
    assert_same_bits(policy.observation_mean, mean, where)
    assert_same_bits(policy.observation_std, std, where)


def test_defaults_are_identity_normalization_all_trainable_and_generated_names():
    policy = SparseLinearPolicy(np.ones((2, 3)))
    assert policy.mask.dtype == bool and policy.mask.all()
    assert policy.observation_names == ["s0", "s1", "s2"]
    assert policy.action_names == ["a0", "a1"]
    assert policy.observation_mean.tolist() == [0.0, 0.0, 0.0]
    assert policy.observation_std.tolist() == [1.0, 1.0, 1.0]
    assert (policy.n_actions, policy.n_observations) == policy.shape == (2, 3)
    assert policy.parameters().tolist() == [1.0] * 6


# --------------------------------------------------------------------------
# Training touches the masked entries only.


@SOME
@given(policies(), st.data())
def test_masked_out_entries_never_change_under_add_to_parameters(case, data):
    policy, weights, mask, mean, std = case
    n = int(mask.sum())
    assert_same_bits(policy.parameters(), weights[mask])
    for _ in range(3):
        before = policy.weights
        delta = np.array(data.draw(st.lists(_floats(-1e3, 1e3), min_size=n, max_size=n)))
        policy.add_to_parameters(delta)
        after = policy.weights
        where = f"{describe(before, mask, mean, std)}, delta={delta.tolist()!r}"
        assert_same_bits(after[~mask], weights[~mask], where)
        assert_same_bits(after[mask], before[mask] + delta, where)
        assert_same_bits(policy.parameters(), after[mask], where)


# --------------------------------------------------------------------------
# The file.

ANY_FINITE = st.floats(allow_nan=False, allow_infinity=False)
ANY_POSITIVE = st.floats(min_value=0.0, exclude_min=True, allow_infinity=False)
NAMES = st.text(min_size=1, max_size=8)


@SOME
@given(policies(elements=ANY_FINITE, std_elements=ANY_POSITIVE), st.data())
def test_save_load_round_trip_is_bit_exact_and_the_file_is_documented_json(case, data):
    policy, weights, mask, mean, std = case
    n_act, n_obs = weights.shape
    observation_names = data.draw(st.lists(NAMES, min_size=n_obs, max_size=n_obs, unique=True))
    action_names = data.draw(st.lists(NAMES, min_size=n_act, max_size=n_act, unique=True))
    named = SparseLinearPolicy(weights, mask, observation_names, action_names)
    named.set_normalization(mean, std)
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "policy.json"
        named.save(path)
        loaded = SparseLinearPolicy.load(path)
        assert SparseLinearPolicy.load(str(path)) == named
        with open(path, encoding="utf-8") as f:
            document = json.load(f)
    where = describe(weights, mask, mean, std)
    assert loaded == named, where
    assert_same_bits(loaded.weights, weights, where)
    assert_same_bits(loaded.observation_mean, mean, where)
    assert_same_bits(loaded.observation_std, std, where)
    assert loaded.mask.tolist() == mask.tolist(), where
    assert loaded.observation_names == observation_names, where
    assert loaded.action_names == action_names, where
    # The JSON text round-trips too.
    assert SparseLinearPolicy.from_json(named.to_json()) == named
    # The documented format.
    assert set(document) == FILE_KEYS, where
    assert document["format"] == "melp-sparse-linear-policy"
    assert document["version"] == 1
    assert document["observation_names"] == observation_names
    assert document["action_names"] == action_names
    assert document["mask"] == mask.tolist()
    assert_same_bits(np.array(document["weights"], dtype=float).reshape(n_act, n_obs), weights)
    assert_same_bits(document["observation_mean"], mean)
    assert_same_bits(document["observation_std"], std)
    assert json.loads(named.to_json()) == document


def test_controller_options_round_trip_and_an_empty_set_is_left_out_of_the_file(tmp_path):
    policy = SparseLinearPolicy(np.eye(2))
    assert policy.controller_options == {}
    assert "controller_options" not in json.loads(policy.to_json())
    policy.set_controller_options({"hip_yaw_in_stance": "neutral", "leg_kp": [1.0, 2.0, 3.0]})
    policy.save(tmp_path / "policy.json")
    loaded = SparseLinearPolicy.load(tmp_path / "policy.json")
    assert loaded == policy
    assert loaded.controller_options == {"hip_yaw_in_stance": "neutral", "leg_kp": [1.0, 2.0, 3.0]}


@pytest.mark.parametrize(
    ("options", "match"),
    [([("a", 1)], "must be a dict"), ("neutral", "must be a dict"),
     ({"a": float("nan")}, "must be JSON values"), ({"a": object()}, "must be JSON values"),
     ({(1, 2): "a"}, "must be JSON values")],
)  # fmt: skip
def test_bad_controller_options_are_value_errors_that_change_nothing(options, match):
    policy = SparseLinearPolicy(np.eye(2))
    policy.set_controller_options({"kept": True})
    with pytest.raises(ValueError, match=match):
        policy.set_controller_options(options)
    assert policy.controller_options == {"kept": True}


def test_an_interrupt_while_setting_controller_options_is_not_turned_into_a_value_error():
    """A KeyboardInterrupt (here a RuntimeError) raised while the options are
    read goes on as it is, so that Ctrl-C stops a training run cleanly."""

    class Interrupting(dict):
        def items(self):
            raise RuntimeError("interrupted")

    policy = SparseLinearPolicy(np.eye(2))
    policy.set_controller_options({"kept": True})
    with pytest.raises(RuntimeError, match="interrupted"):
        policy.set_controller_options(Interrupting(a=1))
    assert policy.controller_options == {"kept": True}


def test_save_replaces_an_existing_file_atomically_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "policy.json"
    path.write_text("not a policy, about to be replaced")
    first = SparseLinearPolicy(np.full((2, 3), 1.0 / 3.0))
    first.save(path)
    assert SparseLinearPolicy.load(path) == first
    second = SparseLinearPolicy(np.full((4, 2), -2.5), np.eye(4, 2, dtype=bool))
    second.save(path)
    assert SparseLinearPolicy.load(path) == second
    assert sorted(os.listdir(tmp_path)) == ["policy.json"]


def test_a_failed_save_names_the_path_and_leaves_nothing(tmp_path):
    path = tmp_path / "missing-directory" / "policy.json"
    with pytest.raises(ValueError, match="missing-directory"):
        SparseLinearPolicy(np.ones((1, 1))).save(path)
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------
# The batch.


@SOME
@given(st.data())
def test_act_batch_equals_a_loop_of_act_bit_for_bit(data):
    batch = data.draw(st.integers(1, 8))
    n_act = data.draw(st.integers(1, 5))
    n_obs = data.draw(st.integers(1, 8))
    weights = np.array(
        data.draw(
            st.lists(
                _floats(-10, 10), min_size=batch * n_act * n_obs, max_size=batch * n_act * n_obs
            )
        )
    ).reshape(batch, n_act, n_obs)
    observations = np.array(
        data.draw(st.lists(_floats(-10, 10), min_size=batch * n_obs, max_size=batch * n_obs))
    ).reshape(batch, n_obs)
    mean = np.array(data.draw(st.lists(_floats(-5, 5), min_size=n_obs, max_size=n_obs)))
    std = np.array(data.draw(st.lists(_floats(0.1, 10), min_size=n_obs, max_size=n_obs)))
    where = (
        f"weights={weights.tolist()!r}, observations={observations.tolist()!r}, "
        f"mean={mean.tolist()!r}, std={std.tolist()!r}"
    )
    expected = []
    for w, s in zip(weights, observations, strict=True):
        policy = SparseLinearPolicy(w)
        policy.set_normalization(mean, std)
        expected.append(policy.act(s))
    expected = np.array(expected)
    actions = act_batch(weights, observations, mean, std)
    assert actions.shape == (batch, n_act), where
    assert_same_bits(actions, expected, where)
    for threads in (1, 2):
        assert_same_bits(act_batch(weights, observations, mean, std, threads=threads), expected)
    # Without mean and std: identity normalization.
    identity = np.array(
        [SparseLinearPolicy(w).act(s) for w, s in zip(weights, observations, strict=True)]
    )
    assert_same_bits(act_batch(weights, observations), identity, where)


def test_act_batch_gives_the_same_bits_with_one_or_two_threads_on_a_large_batch():
    rng = np.random.default_rng(0)
    weights = rng.normal(size=(512, 14, 14))
    observations = rng.normal(size=(512, 14))
    mean, std = rng.normal(size=14), rng.uniform(0.5, 2.0, size=14)
    one = act_batch(weights, observations, mean, std, threads=1)
    two = act_batch(weights, observations, mean, std, threads=2)
    assert_same_bits(one, two)
    assert_same_bits(act_batch(weights, observations, mean, std), one)


# --------------------------------------------------------------------------
# Bad input: ValueError naming the argument.


@pytest.fixture
def policy():
    return SparseLinearPolicy(np.arange(6.0).reshape(2, 3), [[1, 0, 1], [0, 1, 0]])


@pytest.mark.parametrize(
    "observation",
    [
        [1.0, 2.0],
        [1.0, 2.0, 3.0, 4.0],
        [[1.0, 2.0, 3.0]],
        [1.0, math.nan, 3.0],
        [1.0, 2.0, math.inf],
        ["a", "b", "c"],
    ],
)
def test_bad_observations_are_rejected(policy, observation):
    with pytest.raises(ValueError, match="observation"):
        policy.act(observation)


@pytest.mark.parametrize("mask", [np.ones((3, 2)), np.ones((2, 4)), np.ones(6), np.ones((1, 2, 3))])
def test_a_mask_of_the_wrong_shape_is_rejected(mask):
    with pytest.raises(ValueError, match="mask"):
        SparseLinearPolicy(np.zeros((2, 3)), mask)


@pytest.mark.parametrize(
    "weights",
    [
        [[0.0, math.nan]],
        [[math.inf, 0.0]],
        [[0.0, -math.inf]],
        np.zeros(3),
        np.zeros((1, 2, 3)),
        np.zeros((0, 3)),
        np.zeros((2, 0)),
    ],
)
def test_bad_weights_are_rejected(weights):
    with pytest.raises(ValueError, match="weights"):
        SparseLinearPolicy(weights)


def test_set_weights_checks_shape_and_values(policy):
    with pytest.raises(ValueError, match="weights"):
        policy.set_weights(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="weights"):
        policy.set_weights([[0.0, 0.0, math.nan], [0.0, 0.0, 0.0]])


@pytest.mark.parametrize(
    "observation_names, action_names, name",
    [
        (["x", "y"], None, "observation_names"),
        (["x", "y", "z", "w"], None, "observation_names"),
        (["x", "x", "y"], None, "observation_names"),
        (["x", "", "y"], None, "observation_names"),
        (None, ["u"], "action_names"),
        (None, ["u", "v", "w"], "action_names"),
        (None, ["u", "u"], "action_names"),
        (None, ["", "v"], "action_names"),
    ],
)
def test_bad_names_are_rejected(observation_names, action_names, name):
    with pytest.raises(ValueError, match=name):
        SparseLinearPolicy(np.zeros((2, 3)), None, observation_names, action_names)


@pytest.mark.parametrize("delta", [[1.0], [1.0, 2.0, 3.0, 4.0], [1.0, math.nan, 0.0]])
def test_bad_deltas_are_rejected(policy, delta):
    with pytest.raises(ValueError, match="delta"):
        policy.add_to_parameters(delta)


@pytest.mark.parametrize(
    "mean, std, name",
    [
        ([0.0, 0.0], [1.0, 1.0, 1.0], "mean"),
        ([0.0, 0.0, 0.0], [1.0, 1.0], "std"),
        ([0.0, math.nan, 0.0], [1.0, 1.0, 1.0], "mean"),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 1.0], "std"),
        ([0.0, 0.0, 0.0], [1.0, -1.0, 1.0], "std"),
        ([0.0, 0.0, 0.0], [1.0, math.inf, 1.0], "std"),
    ],
)
def test_bad_normalizations_are_rejected(policy, mean, std, name):
    with pytest.raises(ValueError, match=name):
        policy.set_normalization(mean, std)


def test_loading_a_missing_file_names_the_path(tmp_path):
    path = tmp_path / "no-such-policy.json"
    with pytest.raises(ValueError, match="no-such-policy.json"):
        SparseLinearPolicy.load(path)


def _valid_document() -> dict:
    return json.loads(SparseLinearPolicy(np.ones((2, 3))).to_json())


def _corrupt_documents():
    def edited(**changes):
        document = _valid_document()
        document.update(changes)
        return json.dumps(document)

    missing = _valid_document()
    del missing["mask"]
    # (text, what the message names): the path when the JSON does not parse
    # into a policy file, else the offending part.
    return [
        pytest.param("", "corrupt.json", id="empty"),
        pytest.param("{not json", "corrupt.json", id="not-json"),
        pytest.param(json.dumps(_valid_document())[:-10], "corrupt.json", id="truncated"),
        pytest.param("[1, 2, 3]", "corrupt.json", id="a-list"),
        pytest.param(json.dumps(missing), "corrupt.json", id="missing-mask"),
        pytest.param(edited(weights=[[1.0, 1.0, 1.0], [1.0, "x", 1.0]]), "corrupt.json", id="str"),
        pytest.param(edited(format="something-else"), "policy file", id="wrong-format"),
        pytest.param(edited(version=2), "policy file", id="wrong-version"),
        pytest.param(edited(weights=[[1.0, 1.0, 1.0], [1.0, 1.0]]), "weights", id="ragged"),
        pytest.param(edited(mask=[[True, True], [True, True]]), "mask", id="mask-shape"),
        pytest.param(edited(observation_std=[1.0, 0.0, 1.0]), "observation_std", id="zero-std"),
        pytest.param(edited(observation_mean=[0.0, 0.0]), "observation_mean", id="short-mean"),
        pytest.param(edited(action_names=["a", "a"]), "action_names", id="duplicate-names"),
    ]


@pytest.mark.parametrize("text, named", _corrupt_documents())
def test_loading_a_corrupt_file_is_a_value_error(tmp_path, text, named):
    path = tmp_path / "corrupt.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=named):
        SparseLinearPolicy.load(path)
    with pytest.raises(ValueError):
        SparseLinearPolicy.from_json(text)


@pytest.mark.parametrize(
    "weights, observations, kwargs, name",
    [
        (np.zeros((3, 2, 4)), np.zeros((2, 4)), {}, "weights"),
        (np.zeros((2, 2, 3)), np.zeros((2, 4)), {}, "weights"),
        (np.zeros((2, 4)), np.zeros((2, 4)), {}, "weights"),
        (np.zeros((2, 2, 4)), np.zeros(4), {}, "observations"),
        (np.zeros((2, 2, 4)), np.zeros((2, 4, 1)), {}, "observations"),
        (np.zeros((2, 2, 4)), np.full((2, 4), math.nan), {}, "observations"),
        (np.full((2, 2, 4), math.inf), np.zeros((2, 4)), {}, "weights"),
        (np.zeros((2, 2, 4)), np.zeros((2, 4)), {"mean": np.zeros(3)}, "mean"),
        (np.zeros((2, 2, 4)), np.zeros((2, 4)), {"std": np.zeros(4)}, "std"),
        (np.zeros((2, 2, 4)), np.zeros((2, 4)), {"threads": 0}, "threads"),
    ],
)
def test_act_batch_rejects_mismatched_shapes_and_bad_values(weights, observations, kwargs, name):
    with pytest.raises(ValueError, match=name):
        act_batch(weights, observations, **kwargs)


def test_actions_that_overflow_are_value_errors_not_infinities():
    policy = SparseLinearPolicy(np.full((2, 3), 1e300))
    with pytest.raises(ValueError, match="observation"):
        policy.act([1e300, 1e300, 1e300])
    policy.set_normalization(np.zeros(3), np.full(3, 1e-300))
    with pytest.raises(ValueError, match="observation"):
        policy.act([1e10, 0.0, 0.0])
    with pytest.raises(ValueError, match="observations"):
        act_batch(np.full((1, 2, 3), 1e300), np.full((1, 3), 1e300))


def test_a_failed_update_changes_nothing():
    policy = SparseLinearPolicy(np.full((2, 3), 1e308))
    before = policy.to_json()
    with pytest.raises(ValueError, match="delta"):
        policy.add_to_parameters(np.full(6, 1e308))
    assert policy.to_json() == before


@pytest.mark.parametrize("mask", [np.full((2, 3), math.nan), np.full((2, 3), 0.5)])
def test_a_mask_of_other_than_booleans_is_rejected(mask):
    with pytest.raises(ValueError, match="mask"):
        SparseLinearPolicy(np.zeros((2, 3)), mask)
