"""Tests of melp.ars on a toy objective evaluated in Python (the negative
squared distance of W to a target): determinism by seed, the mask, save and
restore mid-run, the running normalizer, ask/tell against a NumPy
re-implementation of the update, progress on the objective, and bad input
raising a ValueError that names the argument.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from checks import assert_same_bits
from melp.ars import ARS, RunningStats
from melp.policy import SparseLinearPolicy

SOME = settings(max_examples=60, deadline=None)

OBSERVATIONS = ["roll", "pitch", "height", "bias"]
TARGET = np.array([[1.0, -0.5, 0.0, 0.25], [0.0, 2.0, -1.0, 0.5], [0.5, 0.0, 1.5, -2.0]])
MASK = np.array([[True, False, True, True], [False, True, True, False], [True, True, False, True]])


def make_policy(initial=None, mask=MASK) -> SparseLinearPolicy:
    weights = np.zeros(TARGET.shape) if initial is None else np.asarray(initial, dtype=float)
    return SparseLinearPolicy(weights, mask, OBSERVATIONS, ["a0", "a1", "a2"])


def objective(weights: np.ndarray) -> np.ndarray:
    """Return of each weight matrix (..., n_act, n_obs): -||W - TARGET||^2."""
    return -np.sum((weights - TARGET) ** 2, axis=(-2, -1))


def visited(iteration: int, n: int = 16) -> np.ndarray:
    """Deterministic 'states visited' of an iteration, with a constant bias."""
    rng = np.random.default_rng(iteration)
    states = rng.normal([0.1, -0.2, 1.0, 1.0], [0.05, 0.3, 0.1, 0.0], size=(n, 4))
    states[:, 3] = 1.0
    return states


def run(ars: ARS, iterations: int) -> list[dict]:
    reports = []
    for _ in range(iterations):
        weights = ars.ask()
        reports.append(ars.tell(objective(weights), visited(ars.iteration)))
    return reports


def new_ars(**kwargs) -> ARS:
    options = dict(n_directions=6, top_directions=3, step_size=0.05, noise=0.1, seed=7)
    options.update(kwargs)
    policy = options.pop("policy", None) or make_policy()
    return ARS(policy, **options)


# --------------------------------------------------------------------------
# Determinism.


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_the_same_seed_gives_the_same_bits(version):
    a, b = new_ars(version=version, seed=11), new_ars(version=version, seed=11)
    reports_a, reports_b = run(a, 20), run(b, 20)
    assert a.policy.weights.tobytes() == b.policy.weights.tobytes()
    for x, y in zip(a.normalization, b.normalization, strict=True):
        assert x.tobytes() == y.tobytes()
    assert reports_a == reports_b
    assert a == b and a.iteration == 20
    assert a.to_json() == b.to_json()


def test_different_seeds_give_different_weights():
    a, b = new_ars(seed=1), new_ars(seed=2)
    assert a.ask().tobytes() != b.ask().tobytes()
    run(a, 20)
    run(b, 20)
    assert a.policy.weights.tobytes() != b.policy.weights.tobytes()
    assert not a == b


def test_ask_does_not_advance_and_tell_draws_new_directions():
    ars = new_ars()
    first_weights, first = ars.policy.weights, ars.ask()
    assert_same_bits(ars.ask(), first)
    assert ars.iteration == 0
    run(ars, 1)
    assert ars.iteration == 1
    second_weights, second = ars.policy.weights, ars.ask()
    noise = ars.config["noise"]
    first_directions = (first - first_weights)[:, MASK] / noise
    second_directions = (second - second_weights)[:, MASK] / noise
    assert np.abs(first_directions - second_directions).min() > 1e-9


# --------------------------------------------------------------------------
# The mask.


def test_masked_out_entries_never_change_even_when_nonzero():
    rng = np.random.default_rng(0)
    initial = rng.normal(size=TARGET.shape)
    for version in ("v1", "v2"):
        ars = new_ars(policy=make_policy(initial), version=version)
        for _ in range(25):
            asked = ars.ask()
            assert_same_bits(
                asked[:, ~MASK], np.broadcast_to(initial[~MASK], asked[:, ~MASK].shape)
            )
            ars.tell(objective(asked), visited(ars.iteration))
            weights = ars.policy.weights
            assert_same_bits(weights[~MASK], initial[~MASK])
        assert not np.array_equal(weights[MASK], initial[MASK])
        assert ars.policy.mask.tolist() == MASK.tolist()


# --------------------------------------------------------------------------
# Save and restore.


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_save_and_restore_mid_run_continues_identically(tmp_path, version):
    a = new_ars(version=version, unnormalized=["bias"])
    run(a, 10)
    path = tmp_path / "ars.json"
    a.save(path)
    assert sorted(os.listdir(tmp_path)) == ["ars.json"]
    b = ARS.load(path)
    assert a == b
    assert b.iteration == 10 and b.config == a.config
    assert b.stats == a.stats
    reports_a, reports_b = run(a, 10), run(b, 10)
    assert reports_a == reports_b
    assert a == b
    assert a.policy.weights.tobytes() == b.policy.weights.tobytes()
    for x, y in zip(a.normalization, b.normalization, strict=True):
        assert x.tobytes() == y.tobytes()
    # Saving over the file replaces it, leaving no temporary behind.
    a.save(path)
    assert ARS.load(path) == a and ARS.from_json(a.to_json()) == a
    assert sorted(os.listdir(tmp_path)) == ["ars.json"]
    document = json.loads(path.read_text())
    assert document["format"] == "melp-ars" and document["iteration"] == 20


# --------------------------------------------------------------------------
# The normalizer.


@st.composite
def observation_chunks(draw):
    dim = draw(st.integers(1, 5))
    n = draw(st.integers(1, 60))
    values = draw(
        st.lists(
            st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False),
            min_size=n * dim,
            max_size=n * dim,
        )
    )
    rows = np.array(values).reshape(n, dim)
    cuts = sorted(draw(st.lists(st.integers(0, n), max_size=6)))
    return rows, np.split(rows, cuts)


@SOME
@given(observation_chunks())
def test_merging_statistics_of_chunks_equals_pushing_every_row(case):
    rows, chunks = case
    dim = rows.shape[1]
    sequential = RunningStats(dim)
    for row in rows:
        sequential.push(row)
    merged = RunningStats(dim)
    for chunk in chunks:
        part = RunningStats(dim)
        if len(chunk):
            part.push(chunk)
        merged.merge(part)
    where = f"rows={rows.tolist()!r}, chunk sizes={[len(c) for c in chunks]!r}"
    assert merged.count == sequential.count == len(rows), where
    scale = 1.0 + np.abs(rows).max()
    np.testing.assert_allclose(
        merged.mean, sequential.mean, rtol=1e-12, atol=1e-12 * scale, err_msg=where
    )
    np.testing.assert_allclose(
        merged.variance, sequential.variance, rtol=1e-12, atol=1e-12 * scale**2, err_msg=where
    )
    # And both are the mean and population variance of the rows.
    np.testing.assert_allclose(sequential.mean, rows.mean(axis=0), rtol=1e-10, atol=1e-10 * scale)
    np.testing.assert_allclose(
        sequential.variance, rows.var(axis=0), rtol=1e-9, atol=1e-10 * scale**2
    )
    # A batch push is the pushes of its rows.
    batch = RunningStats(dim)
    batch.push(rows)
    assert batch == sequential


def test_running_stats_start_empty():
    stats = RunningStats(3)
    assert stats.count == 0
    assert stats.mean.tolist() == [0.0, 0.0, 0.0] and stats.variance.tolist() == [0.0] * 3


@pytest.mark.parametrize("unnormalized", [["bias"], [3], ["bias", "roll"], [0, "bias"]])
def test_v2_normalizes_by_the_running_stats_except_unnormalized_observations(unnormalized):
    ars = new_ars(version="v2", unnormalized=unnormalized)
    skipped = {OBSERVATIONS.index(u) if isinstance(u, str) else u for u in unnormalized}
    assert set(ars.config["unnormalized"]) == skipped
    mean, std = ars.normalization
    assert mean.tolist() == [0.0] * 4 and std.tolist() == [1.0] * 4  # no data yet
    seen = []
    for _ in range(3):
        states = visited(ars.iteration)
        seen.append(states)
        ars.tell(objective(ars.ask()), states)
    seen = np.concatenate(seen)
    mean, std = ars.normalization
    assert ars.stats.count == len(seen)
    for i in range(4):
        if i in skipped:
            assert mean[i] == 0.0 and std[i] == 1.0, i
        elif seen[:, i].std() < 1e-8:
            assert std[i] == 1.0, i  # a constant observation is not scaled
        else:
            assert mean[i] == pytest.approx(seen[:, i].mean(), rel=1e-12, abs=1e-14), i
            assert std[i] == pytest.approx(seen[:, i].std(), rel=1e-10), i
    # The policy ARS hands out carries that normalization.
    assert_same_bits(ars.policy.observation_mean, mean)
    assert_same_bits(ars.policy.observation_std, std)


def test_v2_leaves_a_constant_observation_unscaled_and_v1_never_normalizes():
    v2 = new_ars(version="v2")
    v1 = new_ars(version="v1")
    for ars in (v1, v2):
        ars.tell(objective(ars.ask()), visited(0))
    mean, std = v2.normalization
    assert std[3] == 1.0 and mean[3] == 1.0  # the bias: mean removed, not scaled
    mean, std = v1.normalization
    assert mean.tolist() == [0.0] * 4 and std.tolist() == [1.0] * 4
    assert v1.stats.count == len(visited(0))


def test_tell_takes_running_stats_or_an_array_of_states():
    a, b = new_ars(), new_ars()
    for _ in range(3):
        states = visited(a.iteration)
        stats = RunningStats(4)
        stats.push(states)
        a.tell(objective(a.ask()), states)
        b.tell(objective(b.ask()), stats)
    assert a == b


# --------------------------------------------------------------------------
# ask and tell.


def test_ask_returns_symmetric_perturbations_zero_outside_the_mask():
    rng = np.random.default_rng(1)
    ars = new_ars(policy=make_policy(rng.normal(size=TARGET.shape)), n_directions=5)
    run(ars, 2)
    weights = ars.policy.weights
    asked = ars.ask()
    n, noise = 5, ars.config["noise"]
    assert asked.shape == (2 * n, *TARGET.shape)
    plus, minus = asked[:n], asked[n:]
    np.testing.assert_allclose(plus + minus, 2 * np.broadcast_to(weights, plus.shape), atol=1e-15)
    delta = (plus - weights) / noise
    assert np.all(delta[:, ~MASK] == 0.0)
    assert np.all(delta[:, MASK] != 0.0)
    # Standard normal directions, independent across k.
    assert 0.2 < np.std(delta[:, MASK]) < 3.0
    assert len({d.tobytes() for d in delta}) == n


def numpy_tell(weights, asked, returns, noise, step_size, top):
    """The ARS update, re-implemented: keep the `top` directions with the
    largest max(r+, r-) (ties: lower index first), then
    W += step / (b sigma_R) sum_k (r+_k - r-_k) delta_k."""
    n = len(returns) // 2
    plus, minus = returns[:n], returns[n:]
    order = sorted(range(n), key=lambda k: (-max(plus[k], minus[k]), k))
    kept = order[:top]
    sigma = np.std(np.concatenate([plus[kept], minus[kept]]))
    step = np.zeros_like(weights)
    for k in kept:
        step += (plus[k] - minus[k]) * (asked[k] - weights) / noise
    return weights + step_size / (top * sigma) * step, kept, sigma


@pytest.mark.parametrize("n_directions, top", [(8, 8), (8, 3), (8, 1), (5, 2)])
def test_tell_matches_a_numpy_reimplementation_of_the_update(n_directions, top):
    rng = np.random.default_rng(n_directions * 10 + top)
    ars = new_ars(
        policy=make_policy(rng.normal(size=TARGET.shape)),
        n_directions=n_directions,
        top_directions=top,
        step_size=0.03,
        noise=0.05,
        version="v1",
    )
    for _ in range(5):
        weights = ars.policy.weights
        asked = ars.ask()
        returns = objective(asked) + rng.normal(scale=0.1, size=2 * n_directions)
        expected, kept, sigma = numpy_tell(weights, asked, returns, 0.05, 0.03, top)
        report = ars.tell(returns)
        where = f"weights={weights.tolist()!r}, returns={returns.tolist()!r}, kept={kept!r}"
        np.testing.assert_allclose(
            ars.policy.weights, expected, rtol=1e-9, atol=1e-12, err_msg=where
        )
        assert report["reward_std"] == pytest.approx(sigma, rel=1e-12), where
        assert report["mean_return"] == pytest.approx(returns.mean(), rel=1e-12)
        assert report["max_return"] == returns.max()
        assert report["step_norm"] == pytest.approx(
            np.linalg.norm(ars.policy.weights - weights), rel=1e-9
        )


def test_top_directions_ignores_the_returns_of_the_other_directions():
    def step_with(returns):
        ars = new_ars(n_directions=6, top_directions=2)
        ars.tell(returns)
        return ars.policy.weights

    returns = np.array([-1.0, -5.0, 0.5, -6.0, -2.0, -7.0, -3.0, -5.5, -0.5, -6.5, -4.0, -8.0])
    # Kept: k = 2 (max 0.5) and k = 0 (max -1.0); the others change freely
    # as long as they stay below.
    changed = returns.copy()
    changed[[1, 3, 5, 7, 9, 11]] = [-9.0, -20.0, -1.5, -3.0, -30.0, -1.2]
    assert_same_bits(step_with(changed), step_with(returns))
    # Promoting another direction into the top 2 changes the step.
    promoted = returns.copy()
    promoted[4] = 10.0
    assert not np.array_equal(step_with(promoted), step_with(returns))


def test_equal_returns_skip_the_step():
    ars = new_ars()
    before = ars.policy.weights
    report = ars.tell(np.full(12, 3.0))
    assert report["reward_std"] == 0.0 and report["step_norm"] == 0.0
    assert_same_bits(ars.policy.weights, before)
    assert ars.iteration == 1


@pytest.mark.parametrize("version, top", [("v1", None), ("v1", 4), ("v2", 4)])
def test_ars_improves_the_toy_objective(version, top):
    ars = new_ars(n_directions=8, top_directions=top, step_size=0.02, noise=0.05, version=version)

    def distance(weights):
        return float(np.sum((weights - TARGET)[MASK] ** 2))

    start = distance(ars.policy.weights)
    reports = run(ars, 150)
    end = distance(ars.policy.weights)
    # The trainable part of the distance to the target shrinks by 90 %.
    assert end < 0.1 * start, (start, end)
    assert reports[-1]["mean_return"] > reports[0]["mean_return"]


# --------------------------------------------------------------------------
# Bad input: ValueError naming the argument.


@pytest.mark.parametrize(
    "returns",
    [
        np.zeros(11),
        np.zeros(13),
        np.zeros((2, 6)),
        np.r_[np.zeros(11), math.nan],
        np.r_[np.zeros(11), math.inf],
    ],
)
def test_bad_returns_are_rejected(returns):
    ars = new_ars()
    with pytest.raises(ValueError, match="returns"):
        ars.tell(returns)
    assert ars.iteration == 0


@pytest.mark.parametrize("states", [np.zeros((3, 5)), np.zeros((3, 3)), np.full((2, 4), math.nan)])
def test_bad_observations_to_tell_are_rejected(states):
    ars = new_ars()
    with pytest.raises(ValueError, match="observation"):
        ars.tell(np.zeros(12), states)
    with pytest.raises(ValueError, match="observation"):
        ars.tell(np.zeros(12), RunningStats(5))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"n_directions": 4, "top_directions": 5}, "top_directions"),
        ({"top_directions": 0}, "top_directions"),
        ({"n_directions": 0, "top_directions": None}, "n_directions"),
        ({"step_size": 0.0}, "step_size"),
        ({"step_size": -0.1}, "step_size"),
        ({"step_size": math.nan}, "step_size"),
        ({"noise": 0.0}, "noise"),
        ({"noise": -0.03}, "noise"),
        ({"noise": math.inf}, "noise"),
        ({"version": "v3"}, "version"),
        ({"version": ""}, "version"),
        ({"unnormalized": ["no-such-observation"]}, "unnormalized"),
        ({"unnormalized": [4]}, "unnormalized"),
        ({"unnormalized": [1.5]}, "unnormalized"),
    ],
)
def test_bad_hyper_parameters_are_rejected(kwargs, name):
    with pytest.raises(ValueError, match=name):
        new_ars(**kwargs)


def test_a_policy_without_trainable_entries_is_rejected():
    with pytest.raises(ValueError, match="policy"):
        ARS(make_policy(mask=np.zeros(TARGET.shape, bool)))


def test_loading_a_missing_or_corrupt_state_is_a_value_error(tmp_path):
    missing = tmp_path / "no-such-ars.json"
    with pytest.raises(ValueError, match="no-such-ars.json"):
        ARS.load(missing)
    corrupt = tmp_path / "corrupt-ars.json"
    corrupt.write_text('{"format": "melp-ars", "version": 1')
    with pytest.raises(ValueError, match="corrupt-ars.json"):
        ARS.load(corrupt)
    document = json.loads(new_ars().to_json())
    document["format"] = "something-else"
    with pytest.raises(ValueError, match="ARS state"):
        ARS.from_json(json.dumps(document))


@pytest.mark.parametrize("rows", [np.zeros(3), np.zeros((2, 3)), [0.0, math.nan, 0.0, 0.0]])
def test_running_stats_reject_bad_observations(rows):
    stats = RunningStats(4)
    with pytest.raises(ValueError, match="observation"):
        stats.push(rows)
    assert stats.count == 0


def test_running_stats_of_different_dimensions_do_not_merge():
    with pytest.raises(ValueError):
        RunningStats(3).merge(RunningStats(4))


def run_a_few_iterations(ars: ARS, iterations: int = 3) -> None:
    for _ in range(iterations):
        ars.tell(objective(ars.ask()), np.arange(8.0).reshape(2, 4))


def test_huge_observations_are_rejected_before_they_enter_the_state(tmp_path):
    """The issue's case: observations of ±1e308 used to poison the statistics
    (every later call panicked) and save replaced a good checkpoint with one
    that could not be loaded."""
    ars = new_ars(version="v2")
    run_a_few_iterations(ars)
    checkpoint = tmp_path / "ars.json"
    ars.save(checkpoint)
    before = ars.to_json()
    huge = np.array([[1e308, -1e308, 1e308, -1e308], [-1e308, 1e308, -1e308, 1e308]])
    with pytest.raises(ValueError, match="observation"):
        ars.tell(objective(ars.ask()), huge)
    assert ars.to_json() == before
    run_a_few_iterations(ars)
    ars.save(checkpoint)
    assert ARS.load(checkpoint) == ars


def test_returns_whose_statistics_overflow_are_rejected_and_change_nothing():
    ars = new_ars()
    before = ars.to_json()
    returns = np.zeros(12)
    returns[0], returns[6] = 1e308, -1e308
    with pytest.raises(ValueError, match="returns"):
        ars.tell(returns)
    assert ars.to_json() == before and ars.iteration == 0


def test_a_failed_push_of_a_batch_adds_no_row():
    stats = RunningStats(2)
    with pytest.raises(ValueError, match="observation"):
        stats.push([[1.0, 2.0], [1e308, -1e308], [-1e308, 1e308]])
    assert stats.count == 0
    stats.push([1e308, 0.0])
    with pytest.raises(ValueError, match="observation"):
        stats.push([-1e308, 0.0])
    assert stats.count == 1 and np.all(np.isfinite(stats.variance))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"n_directions": -1}, "n_directions"),
        ({"n_directions": 10**9}, "n_directions"),
        ({"n_directions": 2**64}, "n_directions"),
        ({"top_directions": -3}, "top_directions"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**64}, "seed"),
        ({"unnormalized": [-1]}, "unnormalized"),
        ({"step_size": 10**400}, "step_size"),
    ],
)
def test_integers_and_sizes_out_of_range_are_value_errors_naming_them(kwargs, name):
    with pytest.raises(ValueError) as raised:
        new_ars(**kwargs)
    text = " ".join([str(raised.value), *getattr(raised.value, "__notes__", [])])
    assert name in text


@pytest.mark.parametrize("dim", [-1, 2**20 + 1, 10**30])
def test_running_stats_dimension_is_bounded(dim):
    with pytest.raises(ValueError, match="dim"):
        RunningStats(dim)


def test_the_values_one_ask_would_allocate_are_bounded():
    wide = SparseLinearPolicy(np.zeros((100, 200)))
    with pytest.raises(ValueError, match=r"n_directions.*16777216"):
        ARS(wide, n_directions=1000)
