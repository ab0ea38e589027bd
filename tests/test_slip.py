"""Tests of melp.slip: the physics of the stance phase (energy, liftoff,
symmetries, an independent reference solution), batches bit for bit, the hop
reference, the return map and its fixed points, failures reported as values,
and bad input rejected with a ValueError that names the argument.

Every assertion message carries the offending input at full precision.
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from checks import assert_same_bits
from melp.slip import (
    HopReference,
    SlipParams,
    StanceResult,
    energy,
    fixed_points,
    hop_reference,
    hop_reference_batch,
    return_map,
    return_map_batch,
    stance,
    stance_batch,
)
from strategies import (
    radial_velocity,
    slip_params,
    stance_cases,
    touchdown_states,
)

PROPERTY = settings(max_examples=200, deadline=None)
SOME = settings(max_examples=50, deadline=None)

#: (x, xdot, z, zdot) -> (-x, -xdot, z, zdot): the sagittal mirror image.
MIRROR = np.array([-1.0, -1.0, 1.0, 1.0])
#: (x, xdot, z, zdot) -> (-x, xdot, z, -zdot): mirror image run backwards.
MIRROR_REVERSED = np.array([-1.0, 1.0, 1.0, -1.0])

#: Radial speed (m/s) at both ends of a stance above which a liftoff is
#: "clear". Grazing liftoffs (r' -> 0) are missed by the core: see
#: test_a_grazing_liftoff_is_not_missed.
CLEAR_RADIAL_SPEED = 0.25

HOPPER = SlipParams(mass=47.9, leg_length=1.0, stiffness=12_000.0)


def describe(params: SlipParams, state) -> str:
    """The input of a case, at full precision, to reproduce a failure."""
    return f"params={params!r}, touchdown_state={[float(v) for v in np.ravel(state)]!r}"


def leg_length_of(state) -> float:
    return float(np.hypot(state[0], state[2]))


def test_hop_reference_batch_equals_a_loop_of_hop_reference_bit_for_bit():
    angles = np.linspace(-0.3, 0.1, 9)
    states = np.stack([np.sin(angles), 0.8 + angles, np.cos(angles), -0.4 - 0.5 * angles], 1)
    soft = SlipParams(mass=50.0, leg_length=1.0, stiffness=400.0)
    params = [HOPPER if i % 3 else soft for i in range(len(states))]
    for batch_params, angle in ((HOPPER, None), (params, -0.2)):
        rows = batch_params if isinstance(batch_params, list) else [batch_params] * len(states)
        expected = [hop_reference(p, s, 1e-3, angle) for p, s in zip(rows, states, strict=True)]
        for threads in (None, 1, 2):
            batch = hop_reference_batch(batch_params, states, 1e-3, angle, threads=threads)
            for i, (got, want) in enumerate(zip(batch, expected, strict=True)):
                where = f"row {i}, threads={threads}"
                assert_same_bits(got.samples, want.samples, where)
                assert got.failure == want.failure, where


# --------------------------------------------------------------------------
# An independent reference: the paper's eqs. (1)-(2), integrated by SciPy.


def polar(state) -> list[float]:
    x, x_dot, z, z_dot = (float(v) for v in state)
    r = math.hypot(x, z)
    return [r, math.atan2(x, z), (x * x_dot + z * z_dot) / r, (z * x_dot - x * z_dot) / r**2]


def cartesian(y) -> np.ndarray:
    r, theta, r_dot, theta_dot = y
    s, c = math.sin(theta), math.cos(theta)
    return np.array([r * s, r_dot * s + r * theta_dot * c, r * c, r_dot * c - r * theta_dot * s])


def reference_stance(params: SlipParams, touchdown, t_max: float = 5.0):
    """``(liftoff time, liftoff state, solution)`` of SciPy's DOP853 at
    rtol = atol = 1e-12, or ``(None, None, solution)`` without liftoff.

    m r'' - m r theta'^2 + m g cos(theta) - k (l0 - r) = 0
    m r^2 theta'' + 2 m r r' theta' - m g r sin(theta) = 0
    """
    m, l0, k, g = params.mass, params.leg_length, params.stiffness, params.gravity

    def rhs(_t, y):
        r, theta, r_dot, theta_dot = y
        return [
            r_dot,
            theta_dot,
            (m * r * theta_dot**2 - m * g * math.cos(theta) + k * (l0 - r)) / m,
            (m * g * r * math.sin(theta) - 2 * m * r * r_dot * theta_dot) / (m * r**2),
        ]

    def liftoff(_t, y):
        return y[0] - l0

    liftoff.terminal = True
    liftoff.direction = 1
    y0 = polar(touchdown)
    y0[0] = min(y0[0], l0)
    solution = solve_ivp(
        rhs,
        (0.0, t_max),
        y0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        events=liftoff,
        dense_output=True,
    )
    if solution.status != 1 or len(solution.t_events[0]) == 0:
        return None, None, solution
    return float(solution.t_events[0][0]), cartesian(solution.y_events[0][0]), solution


# --------------------------------------------------------------------------
# Stance physics.


@PROPERTY
@given(stance_cases())
def test_stance_conserves_energy_over_the_whole_phase(case):
    params, touchdown = case
    phase = stance(params, touchdown, rtol=1e-10)
    assume(phase.failure is None)
    e0 = energy(params, touchdown)
    e1 = energy(params, phase.liftoff)
    assert e0 > 0
    assert abs(e1 - e0) / e0 <= 1e-9, f"{describe(params, touchdown)}: E {e0!r} -> {e1!r}"
    steps = energy(params, phase.states)
    worst = int(np.argmax(np.abs(steps - e0)))
    assert abs(steps[worst] - e0) / e0 <= 1e-9, (
        f"{describe(params, touchdown)}: E {e0!r} -> {steps[worst]!r} at t = {phase.t[worst]!r}"
    )


@PROPERTY
@given(stance_cases())
def test_liftoff_happens_at_rest_length_while_extending(case):
    params, touchdown = case
    phase = stance(params, touchdown)
    assume(phase.failure is None)
    l0 = params.leg_length
    liftoff = phase.liftoff
    r = leg_length_of(liftoff)
    where = f"{describe(params, touchdown)}: liftoff {liftoff.tolist()!r}"
    assert abs(r - l0) <= 1e-12 * l0, f"{where}: r - l0 = {r - l0!r}"
    assert radial_velocity(liftoff) > 0, where
    # (A liftoff below the foot, z <= 0, is test_a_com_that_reaches_the_ground_...)
    assume(liftoff[2] > 0)
    # The accepted steps run from touchdown to liftoff, the leg never longer
    # than at rest in between.
    t, states = phase.t, phase.states
    assert t.shape == (len(states),) and states.shape[1:] == (4,), where
    assert t[0] == 0.0 and t[-1] == phase.duration > 0, where
    assert np.all(np.diff(t) > 0), where
    np.testing.assert_allclose(
        states[0], touchdown, rtol=0, atol=1e-12 * (1 + np.abs(touchdown).max()), err_msg=where
    )
    assert_same_bits(states[-1], liftoff, where)
    assert np.all(np.hypot(states[:, 0], states[:, 2]) <= l0 * (1 + 1e-12)), where


@PROPERTY
@given(stance_cases())
def test_mirrored_touchdown_gives_the_mirrored_liftoff(case):
    params, touchdown = case
    phase = stance(params, touchdown)
    assume(phase.failure is None)
    mirrored = stance(params, touchdown * MIRROR)
    where = describe(params, touchdown)
    assert mirrored.failure is None, where
    np.testing.assert_allclose(
        mirrored.liftoff, phase.liftoff * MIRROR, rtol=0, atol=1e-12, err_msg=where
    )
    assert abs(mirrored.duration - phase.duration) <= 1e-12, where


@PROPERTY
@given(stance_cases())
def test_time_reversed_mirrored_liftoff_returns_to_the_touchdown(case):
    params, touchdown = case
    phase = stance(params, touchdown)
    assume(phase.failure is None)
    # Clear liftoffs at both ends (the reversed stance lifts off where the
    # forward one touched down); grazing ones are tested below.
    assume(radial_velocity(touchdown) <= -CLEAR_RADIAL_SPEED)
    assume(radial_velocity(phase.liftoff) >= CLEAR_RADIAL_SPEED)
    assume(phase.liftoff[2] > 0)  # see test_a_com_that_reaches_the_ground_...
    assume(not liftoff_missed(params, touchdown, phase))
    back = stance(params, phase.liftoff * MIRROR_REVERSED)
    where = f"{describe(params, touchdown)}: liftoff {phase.liftoff.tolist()!r}"
    assert back.failure is None, where
    np.testing.assert_allclose(
        back.liftoff, touchdown * MIRROR_REVERSED, rtol=0, atol=1e-8, err_msg=where
    )
    assert abs(back.duration - phase.duration) <= 1e-8, where


def liftoff_missed(params: SlipParams, touchdown, phase: StanceResult) -> bool:
    """Whether melp's own dense output shows the leg longer than at rest
    before the liftoff it reports: the first liftoff was stepped over."""
    sampled = hop_reference(params, touchdown, dt=phase.duration / 2000, touchdown_angle=0.0)
    before = sampled.t < phase.duration
    r = np.hypot(sampled.x[before], sampled.z[before])
    return bool(np.any(r > params.leg_length * (1 + 1e-9)))


@SOME
@given(stance_cases())
def test_liftoff_agrees_with_an_independent_dop853_reference(case):
    params, touchdown = case
    t_ref, liftoff_ref, _ = reference_stance(params, touchdown)
    assume(t_ref is not None)
    phase = stance(params, touchdown)
    assume(phase.failure is None)
    # A clear liftoff (the grazing case is tested below).
    assume(radial_velocity(liftoff_ref) >= CLEAR_RADIAL_SPEED)
    where = (
        f"{describe(params, touchdown)}: melp {phase.liftoff.tolist()!r} at {phase.duration!r}, "
        f"scipy {liftoff_ref.tolist()!r} at {t_ref!r}"
    )
    np.testing.assert_allclose(phase.liftoff, liftoff_ref, rtol=0, atol=1e-7, err_msg=where)
    assert abs(phase.duration - t_ref) <= 1e-7, where


GRAZING_PARAMS = SlipParams(mass=10.0, leg_length=1.0, stiffness=2000.0)
GRAZING_TOUCHDOWN = np.array([math.sin(-0.15), 0.4, math.cos(-0.15), -0.1])


def test_the_grazing_case_lifts_off_slowly_at_0_423_s_in_the_reference():
    t_ref, liftoff_ref, solution = reference_stance(GRAZING_PARAMS, GRAZING_TOUCHDOWN)
    assert t_ref == pytest.approx(0.42292, abs=1e-5)
    assert 0 < radial_velocity(liftoff_ref) < 0.06
    # The reference leg is never longer than at rest before that liftoff.
    t = np.linspace(0.0, t_ref, 2001)[:-1]
    assert np.all(solution.sol(t)[0] <= GRAZING_PARAMS.leg_length)


def test_a_grazing_liftoff_is_not_missed():
    params, touchdown = GRAZING_PARAMS, GRAZING_TOUCHDOWN
    t_ref, liftoff_ref, _ = reference_stance(params, touchdown)
    phase = stance(params, touchdown)
    where = (
        f"{describe(params, touchdown)}: melp {phase.liftoff.tolist()!r} at {phase.duration!r}, "
        f"scipy {liftoff_ref.tolist()!r} at {t_ref!r}"
    )
    assert abs(phase.duration - t_ref) <= 1e-7, where
    np.testing.assert_allclose(phase.liftoff, liftoff_ref, rtol=0, atol=1e-7, err_msg=where)


def test_a_com_that_reaches_the_ground_is_a_failure_not_a_liftoff():
    params = SlipParams(mass=1.0, leg_length=1.125, stiffness=8.88888888888889, gravity=1.0)
    touchdown = [0.0, -1.125, 1.125, -2.0]
    phase = stance(params, touchdown)
    where = f"{describe(params, touchdown)}: {phase!r}, liftoff {phase.liftoff.tolist()!r}"
    assert phase.failure == "com_below_ground", where
    assert np.all(np.isnan(phase.liftoff)), where


def test_a_com_that_reaches_the_ground_is_a_failure():
    # The same fall with a slightly different leg: z <= 0 at the end of a step.
    params = SlipParams(mass=1.0, leg_length=1.0, stiffness=10.0, gravity=1.0)
    phase = stance(params, [0.0, -1.0, 1.0, -2.0])
    assert phase.failure == "com_below_ground"
    assert np.all(np.isnan(phase.liftoff))


# --------------------------------------------------------------------------
# Batches.


def _stance_loop(params_rows, touchdowns):
    liftoffs, durations = [], []
    for params, touchdown in zip(params_rows, touchdowns, strict=True):
        phase = stance(params, touchdown)
        liftoffs.append(phase.liftoff)
        durations.append(phase.duration if phase.failure is None else math.nan)
    return np.array(liftoffs).reshape(-1, 4), np.array(durations)


@SOME
@given(st.lists(stance_cases(), min_size=1, max_size=12))
def test_stance_batch_equals_a_serial_loop_bit_for_bit_with_per_row_params(cases):
    params = [p for p, _ in cases]
    touchdowns = np.array([s for _, s in cases])
    liftoffs, durations = stance_batch(params, touchdowns)
    expected_liftoffs, expected_durations = _stance_loop(params, touchdowns)
    where = "; ".join(describe(p, s) for p, s in cases)
    assert liftoffs.shape == (len(cases), 4) and durations.shape == (len(cases),)
    assert_same_bits(liftoffs, expected_liftoffs, where)
    assert_same_bits(durations, expected_durations, where)


@st.composite
def _shared_batches(draw):
    params = draw(slip_params())
    return params, np.array(draw(st.lists(touchdown_states(params), min_size=1, max_size=12)))


@SOME
@given(_shared_batches())
def test_stance_batch_equals_a_serial_loop_bit_for_bit_with_shared_params(batch):
    params, touchdowns = batch
    liftoffs, durations = stance_batch(params, touchdowns)
    expected_liftoffs, expected_durations = _stance_loop([params] * len(touchdowns), touchdowns)
    where = describe(params, touchdowns)
    assert_same_bits(liftoffs, expected_liftoffs, where)
    assert_same_bits(durations, expected_durations, where)
    # A one-element list broadcasts like the bare SlipParams.
    listed = stance_batch([params], touchdowns)
    assert_same_bits(listed[0], liftoffs, where)
    assert_same_bits(listed[1], durations, where)


def _fixed_batch(n: int = 64, seed: int = 3):
    """A deterministic batch of touchdowns for one hopper."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-0.45, 0.45, n)
    x_dot = rng.uniform(-3, 3, n)
    z_dot = rng.uniform(-3, -0.1, n)
    flip = np.sin(angles) * x_dot + np.cos(angles) * z_dot > -0.05
    x_dot[flip] *= -1
    return np.column_stack([np.sin(angles), x_dot, np.cos(angles), z_dot])


def test_stance_batch_gives_the_same_bits_with_one_or_two_threads():
    touchdowns = _fixed_batch()
    one = stance_batch(HOPPER, touchdowns, threads=1)
    two = stance_batch(HOPPER, touchdowns, threads=2)
    default = stance_batch(HOPPER, touchdowns)
    for a, b, c in zip(one, two, default, strict=True):
        assert_same_bits(a, b)
        assert_same_bits(a, c)
    assert np.all(np.isfinite(one[0]))


_DIGEST_SCRIPT = """
import hashlib, sys
import numpy as np
from melp.slip import SlipParams, stance_batch
touchdowns = np.frombuffer(bytes.fromhex(sys.argv[1]), dtype=np.float64).reshape(-1, 4)
params = SlipParams(mass=47.9, leg_length=1.0, stiffness=12000.0)
liftoffs, durations = stance_batch(params, touchdowns)
print(hashlib.sha256(liftoffs.tobytes() + durations.tobytes()).hexdigest())
"""


def test_stance_batch_gives_the_same_bits_whatever_rayon_num_threads():
    touchdowns = _fixed_batch()
    digests = {}
    for threads in ("1", "2"):
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        done = subprocess.run(
            [sys.executable, "-c", _DIGEST_SCRIPT, touchdowns.tobytes().hex()],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        digests[threads] = done.stdout.strip()
    liftoffs, durations = stance_batch(HOPPER, touchdowns, threads=1)
    here = hashlib.sha256(liftoffs.tobytes() + durations.tobytes()).hexdigest()
    assert digests["1"] == digests["2"] == here, digests


# --------------------------------------------------------------------------
# Hop reference.


@SOME
@given(stance_cases(), st.sampled_from([1e-3, 2.5e-3, 1e-2]))
def test_hop_reference_samples_stance_then_ballistic_flight(case, dt):
    params, touchdown = case
    phase = stance(params, touchdown)
    assume(phase.failure is None)
    assume(phase.liftoff[2] > 0)  # see test_a_com_that_reaches_the_ground_...
    ref = hop_reference(params, touchdown, dt)
    where = f"{describe(params, touchdown)}, dt={dt!r}: {ref!r}"
    assert isinstance(ref, HopReference)
    g, l0 = params.gravity, params.leg_length
    x_lo, x_dot_lo, z_lo, z_dot_lo = ref.liftoff_state
    apex_height = z_lo + max(z_dot_lo, 0.0) ** 2 / (2 * g)
    if ref.failure is not None:
        # A flight that leaves below the touchdown height, going down, never
        # comes back to it: the hop ends at liftoff.
        assert ref.failure == "no_touchdown", where
        assert apex_height < touchdown[2] and math.isnan(ref.touchdown_time), where
        assert ref.t[-1] <= ref.liftoff_time, where
    # A uniform grid t = i * dt from touchdown up to the next touchdown.
    n = len(ref)
    samples = ref.samples
    assert samples.shape == (n, 7) and ref.dt == dt, where
    assert_same_bits(ref.t, np.arange(n) * dt, where)
    for j, column in enumerate((ref.t, ref.x, ref.xdot, ref.xddot, ref.z, ref.zdot, ref.zddot)):
        assert_same_bits(samples[:, j], column, where)
    # Events in order, the stance the one `stance` computes.
    assert ref.liftoff_time == phase.duration, where
    assert_same_bits(ref.liftoff_state, phase.liftoff, where)
    assert 0 < ref.liftoff_time <= ref.apex_time, where
    assert ref.apex_time - ref.liftoff_time == pytest.approx(max(z_dot_lo, 0.0) / g, abs=1e-12)
    if ref.failure is None:
        assert ref.apex_time <= ref.touchdown_time, where
        assert ref.t[-1] <= ref.touchdown_time < ref.t[-1] + dt, where
    # Stance samples: the touchdown first, then the stance dynamics.
    state_columns = [1, 2, 4, 5]
    np.testing.assert_allclose(
        samples[0, state_columns], touchdown, rtol=0, atol=1e-12, err_msg=where
    )
    in_stance = ref.t <= ref.liftoff_time
    stance_rows = samples[in_stance]
    x, z = stance_rows[:, 1], stance_rows[:, 4]
    r = np.hypot(x, z)
    # A leg longer than at rest before liftoff is the missed grazing liftoff
    # of test_a_grazing_liftoff_is_not_missed.
    assume(np.all(r <= l0 * (1 + 1e-9)))
    push = params.stiffness / params.mass * (l0 - r) / r
    np.testing.assert_allclose(stance_rows[:, 3], push * x, rtol=1e-12, atol=1e-9, err_msg=where)
    np.testing.assert_allclose(
        stance_rows[:, 6], push * z - g, rtol=1e-12, atol=1e-9, err_msg=where
    )
    e0 = energy(params, touchdown)
    e = energy(params, stance_rows[:, state_columns])
    assert np.max(np.abs(e - e0)) / e0 <= 1e-8, where
    # Flight samples: ballistic from the liftoff state.
    if ref.failure is not None:
        return
    flight = samples[~in_stance]
    tau = flight[:, 0] - ref.liftoff_time
    assert np.all(flight[:, 3] == 0.0) and np.all(flight[:, 6] == -g), where
    assert np.all(flight[:, 2] == x_dot_lo), where
    tol = dict(rtol=1e-12, atol=1e-12, err_msg=where)
    np.testing.assert_allclose(flight[:, 1], x_lo + x_dot_lo * tau, **tol)
    np.testing.assert_allclose(flight[:, 4], z_lo + z_dot_lo * tau - 0.5 * g * tau**2, **tol)
    np.testing.assert_allclose(flight[:, 5], z_dot_lo - g * tau, **tol)
    # Touchdown back at the touchdown height (by default), falling.
    assert abs(ref.touchdown_state[2] - touchdown[2]) <= 1e-12 * l0, where
    assert ref.touchdown_state[3] <= 0, where
    assert_same_bits(ref.touchdown_state[[1]], [x_dot_lo], where)


@SOME
@given(stance_cases(), st.floats(-0.45, 0.45))
def test_hop_reference_ends_at_the_touchdown_angle_when_given(case, angle):
    params, touchdown = case
    ref = hop_reference(params, touchdown, 2e-3, touchdown_angle=angle)
    assume(ref.failure in (None, "no_touchdown"))
    l0, g = params.leg_length, params.gravity
    height = l0 * math.cos(angle)
    x, x_dot, z, z_dot = ref.liftoff_state
    apex_height = z + max(z_dot, 0.0) ** 2 / (2 * g)
    where = f"{describe(params, touchdown)}, touchdown_angle={angle!r}: {ref!r}"
    if ref.failure is None:
        assert abs(ref.touchdown_state[2] - height) <= 1e-12 * l0, where
        assert ref.liftoff_time <= ref.apex_time <= ref.touchdown_time, where
    else:
        # The flight never comes down to l0 cos(angle): it never got there.
        assert ref.failure == "no_touchdown", where
        assert apex_height < height, where
        assert math.isnan(ref.touchdown_time), where
        assert ref.t[-1] <= ref.liftoff_time, where


def test_hop_reference_at_interpolates_between_samples_and_holds_the_ends():
    angle = -0.2
    touchdown = [math.sin(angle), 1.0, math.cos(angle), -0.5]
    ref = hop_reference(HOPPER, touchdown, 1e-3)
    samples, dt = ref.samples, ref.dt
    scale = 1 + np.abs(samples).max()
    for i in range(0, len(ref) - 1, 7):
        np.testing.assert_allclose(ref.at(i * dt), samples[i], rtol=0, atol=1e-12 * scale)
        for w in (0.25, 0.5, 0.9):
            expected = samples[i] + w * (samples[i + 1] - samples[i])
            np.testing.assert_allclose(
                ref.at((i + w) * dt), expected, rtol=0, atol=1e-9 * scale, err_msg=f"i={i}, w={w}"
            )
    assert_same_bits(ref.at(-1.0), samples[0])
    assert_same_bits(ref.at(ref.touchdown_time + 1.0), samples[-1])
    with pytest.raises(ValueError, match=r"\bt\b"):
        ref.at(math.nan)


def test_hop_reference_stance_samples_agree_with_the_reference_solution():
    for angle, x_dot, z_dot in [(-0.2, 1.0, -0.5), (0.1, -0.3, -1.2), (-0.35, 2.5, -0.3)]:
        touchdown = [math.sin(angle), x_dot, math.cos(angle), z_dot]
        ref = hop_reference(HOPPER, touchdown, 1e-3)
        t_ref, _, solution = reference_stance(HOPPER, touchdown)
        in_stance = ref.t <= ref.liftoff_time
        expected = np.array([cartesian(y) for y in solution.sol(ref.t[in_stance]).T])
        np.testing.assert_allclose(
            ref.samples[in_stance][:, [1, 2, 4, 5]],
            expected,
            rtol=0,
            atol=1e-7,
            err_msg=describe(HOPPER, touchdown),
        )
        assert abs(ref.liftoff_time - t_ref) <= 1e-7


# --------------------------------------------------------------------------
# Return map and fixed points.


@pytest.mark.parametrize(
    "speed, apex_height", [(0.0, 1.05), (0.5, 1.02), (1.0, 1.05), (1.5, 1.1), (2.5, 1.1)]
)
def test_fixed_points_are_fixed_points_of_the_return_map(speed, apex_height):
    angles = fixed_points(HOPPER, speed, apex_height)
    where = f"{HOPPER!r}, speed={speed!r}, apex_height={apex_height!r}: angles {angles.tolist()!r}"
    assert angles.ndim == 1 and len(angles) >= 1, where
    assert np.all(np.diff(angles) > 0) and np.all(np.abs(angles) < math.pi / 2), where
    for angle in angles:
        next_speed, next_height = return_map(HOPPER, speed, apex_height, angle)
        assert abs(next_speed - speed) <= 1e-8, f"{where}: angle {angle!r} -> {next_speed!r}"
        assert abs(next_height - apex_height) <= 1e-8, (
            f"{where}: angle {angle!r} -> {next_height!r}"
        )
    # Forward hops land with the foot ahead of the COM (negative angle), and
    # the mirror image of a gait is a gait.
    if speed > 0:
        assert np.all(angles < 0), where
    mirrored = fixed_points(HOPPER, -speed, apex_height)
    np.testing.assert_allclose(np.sort(-mirrored), angles, rtol=0, atol=1e-10, err_msg=where)


def test_return_map_batch_equals_a_loop_of_return_map_bit_for_bit():
    speeds, heights, angles = np.meshgrid(
        [-0.5, 0.0, 0.8, 1.6], [0.97, 1.05, 1.2], np.linspace(-0.6, 0.6, 7), indexing="ij"
    )
    speeds, heights, angles = speeds.ravel(), heights.ravel(), angles.ravel()
    soft = SlipParams(mass=50.0, leg_length=1.0, stiffness=400.0)
    params = [HOPPER if i % 3 else soft for i in range(len(speeds))]
    for batch_params in (HOPPER, params):
        rows = batch_params if isinstance(batch_params, list) else [batch_params] * len(speeds)
        expected = np.array(
            [
                return_map(p, s, h, a)
                for p, s, h, a in zip(rows, speeds, heights, angles, strict=True)
            ]
        )
        for threads in (None, 1, 2):
            next_speeds, next_heights = return_map_batch(
                batch_params, speeds, heights, angles, threads=threads
            )
            assert_same_bits(next_speeds, expected[:, 0], f"threads={threads}")
            assert_same_bits(next_heights, expected[:, 1], f"threads={threads}")
        # The grid covers both outcomes: gaits and failures (NaN).
        assert np.isnan(expected).any() and np.isfinite(expected).any()


# --------------------------------------------------------------------------
# Failures are values, not exceptions.


def test_a_very_soft_leg_collapses_and_the_failure_is_reported():
    soft = SlipParams(mass=50.0, leg_length=1.0, stiffness=100.0)
    touchdown = [0.0, 0.0, 1.0, -2.0]
    phase = stance(soft, touchdown)
    assert isinstance(phase.failure, str)
    assert phase.failure in {"leg_collapsed", "com_below_ground"}
    assert np.all(np.isnan(phase.liftoff)) and phase.liftoff.shape == (4,)
    assert 0 < phase.duration < 5.0
    # In a batch: NaN rows for the failures, the other rows untouched.
    good = [math.sin(-0.2), 1.0, math.cos(-0.2), -0.5]
    liftoffs, durations = stance_batch([soft, HOPPER], [touchdown, good])
    assert np.all(np.isnan(liftoffs[0])) and np.isnan(durations[0])
    assert_same_bits(liftoffs[1], stance(HOPPER, good).liftoff)
    # In a hop reference: the failure, NaN event times, stance samples only.
    ref = hop_reference(soft, touchdown, 1e-2)
    assert ref.failure == phase.failure
    assert math.isnan(ref.liftoff_time) and math.isnan(ref.touchdown_time)
    assert np.all(np.isnan(ref.liftoff_state)) and np.all(np.isfinite(ref.samples))
    # In the return map: NaN.
    assert all(math.isnan(v) for v in return_map(soft, 0.0, 1.5, 0.0))
    batch = return_map_batch([soft, HOPPER], [0.0, 1.0], [1.5, 1.05], [0.0, -0.12])
    assert np.isnan(batch[0][0]) and np.isnan(batch[1][0])
    assert np.isfinite(batch[0][1]) and np.isfinite(batch[1][1])


def test_reprs_show_the_failure_as_python_does():
    soft = SlipParams(mass=50.0, leg_length=1.0, stiffness=100.0)
    phase = stance(soft, [0.0, 0.0, 1.0, -2.0])
    reference = hop_reference(soft, [0.0, 0.0, 1.0, -2.0], 1e-2)
    for text in (repr(phase), repr(reference)):
        assert "Some(" not in text and repr(phase.failure) in text, text


def test_no_liftoff_before_t_max_is_reported():
    angle = -0.2
    phase = stance(HOPPER, [math.sin(angle), 1.0, math.cos(angle), -0.5], t_max=0.01)
    assert phase.failure == "no_liftoff"
    assert np.all(np.isnan(phase.liftoff))


# --------------------------------------------------------------------------
# Energy.


def _energy_formula(params: SlipParams, states: np.ndarray) -> np.ndarray:
    x, x_dot, z, z_dot = states.T
    compression = np.maximum(0.0, params.leg_length - np.hypot(x, z))
    return (
        0.5 * params.mass * (x_dot**2 + z_dot**2)
        + params.mass * params.gravity * z
        + 0.5 * params.stiffness * compression**2
    )


@SOME
@given(
    slip_params(),
    st.lists(
        st.tuples(st.floats(-2, 2), st.floats(-5, 5), st.floats(-0.5, 2.5), st.floats(-5, 5)),
        min_size=1,
        max_size=10,
    ),
)
def test_energy_matches_the_formula_for_one_state_and_a_batch(params, rows):
    states = np.array(rows, dtype=float)
    expected = _energy_formula(params, states)
    batch = energy(params, states)
    where = f"params={params!r}, states={states.tolist()!r}"
    assert isinstance(batch, np.ndarray) and batch.shape == (len(rows),), where
    np.testing.assert_allclose(batch, expected, rtol=1e-14, atol=1e-12, err_msg=where)
    single = energy(params, states[0])
    assert isinstance(single, float), where
    assert single == batch[0], where


def test_energy_counts_the_spring_only_while_compressed():
    params = SlipParams(mass=2.0, leg_length=1.0, stiffness=100.0, gravity=10.0)
    assert energy(params, [0.0, 0.0, 0.8, 0.0]) == pytest.approx(2 * 10 * 0.8 + 0.5 * 100 * 0.04)
    assert energy(params, [0.0, 3.0, 1.5, 4.0]) == pytest.approx(0.5 * 2 * 25 + 2 * 10 * 1.5)
    assert energy(params, np.zeros((0, 4))).shape == (0,)


# --------------------------------------------------------------------------
# Bad input: ValueError naming the argument.

TOUCHDOWN = [math.sin(-0.2), 1.0, math.cos(-0.2), -0.5]
FIELDS = ("mass", "leg_length", "stiffness", "gravity")
VALID = dict(mass=47.9, leg_length=1.0, stiffness=12_000.0, gravity=9.81)


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf, -math.inf])
def test_slip_params_rejects_non_positive_and_non_finite_fields(field, value):
    with pytest.raises(ValueError, match=field):
        SlipParams(**{**VALID, field: value})


def test_slip_params_accepts_valid_fields_and_has_getters():
    p = SlipParams(**VALID)
    assert (p.mass, p.leg_length, p.stiffness, p.gravity) == tuple(VALID.values())
    assert SlipParams(47.9, 1.0, 12_000.0).gravity == 9.81
    assert p == SlipParams(**VALID) and p != SlipParams(**{**VALID, "mass": 48.0})
    assert eval(repr(p), {"SlipParams": SlipParams}) == p


def _bad_touchdowns():
    cases = []
    for i in range(4):
        for value in (math.nan, math.inf, -math.inf):
            state = list(TOUCHDOWN)
            state[i] = value
            cases.append(pytest.param(state, id=f"{value}-at-{i}"))
    cases += [
        pytest.param(TOUCHDOWN[:3], id="length-3"),
        pytest.param([*TOUCHDOWN, 0.0], id="length-5"),
        pytest.param([TOUCHDOWN], id="2-D"),
        pytest.param(1.0, id="scalar"),
        pytest.param([0.1, 0.0, 0.0, -1.0], id="z-zero"),
        pytest.param([0.1, 0.0, -0.5, -1.0], id="z-negative"),
        pytest.param([0.0, 0.0, 1.0 + 1e-6, -1.0], id="leg-too-long"),
        pytest.param([0.8, 0.0, 0.8, -1.0], id="leg-too-long-diagonal"),
        pytest.param(["a", "b", "c", "d"], id="not-numbers"),
    ]
    return cases


@pytest.mark.parametrize("touchdown", _bad_touchdowns())
def test_bad_touchdown_states_are_rejected(touchdown):
    with pytest.raises(ValueError, match="touchdown_state"):
        stance(HOPPER, touchdown)
    with pytest.raises(ValueError, match="touchdown_state"):
        hop_reference(HOPPER, touchdown, 1e-3)
    if np.ndim(touchdown) == 1 and len(touchdown) == 4:
        with pytest.raises(ValueError, match="touchdown_state"):
            stance_batch(HOPPER, [TOUCHDOWN, touchdown])


def test_touchdown_messages_say_what_is_wrong():
    with pytest.raises(ValueError, match=r"touchdown_state.*z > 0"):
        stance(HOPPER, [0.0, 0.0, 0.0, -1.0])
    with pytest.raises(ValueError, match=r"touchdown_state.*rest length"):
        stance(HOPPER, [0.0, 0.0, 1.5, -1.0])
    with pytest.raises(ValueError, match=r"touchdown_state.*row 1"):
        stance_batch(HOPPER, [TOUCHDOWN, [0.0, 0.0, -1.0, 0.0]])


@pytest.mark.parametrize(
    "states", [np.zeros((3, 3)), np.zeros((2, 5)), np.zeros(4), np.zeros((2, 2, 4))]
)
def test_stance_batch_rejects_wrong_shapes(states):
    with pytest.raises(ValueError, match="touchdown_states"):
        stance_batch(HOPPER, states)


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_hop_reference_rejects_bad_dt(dt):
    with pytest.raises(ValueError, match=r"\bdt\b"):
        hop_reference(HOPPER, TOUCHDOWN, dt)


@pytest.mark.parametrize("angle", [math.nan, math.inf, math.pi / 2, -2.0])
def test_bad_touchdown_angles_are_rejected(angle):
    with pytest.raises(ValueError, match="touchdown_angle"):
        hop_reference(HOPPER, TOUCHDOWN, 1e-3, touchdown_angle=angle)
    with pytest.raises(ValueError, match="touchdown_angle"):
        return_map(HOPPER, 1.0, 1.05, angle)
    with pytest.raises(ValueError, match="touchdown_angle"):
        return_map_batch(HOPPER, [1.0], [1.05], [angle])


def _tolerance_calls(**kwargs):
    return [
        lambda: stance(HOPPER, TOUCHDOWN, **kwargs),
        lambda: stance_batch(HOPPER, [TOUCHDOWN], **kwargs),
        lambda: hop_reference(HOPPER, TOUCHDOWN, 1e-3, **kwargs),
        lambda: return_map(HOPPER, 1.0, 1.05, -0.1, **kwargs),
        lambda: return_map_batch(HOPPER, [1.0], [1.05], [-0.1], **kwargs),
        lambda: fixed_points(HOPPER, 1.0, 1.05, **kwargs),
    ]


@pytest.mark.parametrize("name", ["rtol", "atol"])
@pytest.mark.parametrize("value", [0.0, -1e-10, math.nan, math.inf])
def test_non_positive_or_non_finite_tolerances_are_rejected(name, value):
    for call in _tolerance_calls(**{name: value}):
        with pytest.raises(ValueError, match=name):
            call()


@pytest.mark.parametrize("t_max", [0.0, -1.0, math.nan])
def test_non_positive_t_max_is_rejected(t_max):
    with pytest.raises(ValueError, match="t_max"):
        stance(HOPPER, TOUCHDOWN, t_max=t_max)
    with pytest.raises(ValueError, match="t_max"):
        stance_batch(HOPPER, [TOUCHDOWN], t_max=t_max)


def test_batch_params_of_the_wrong_length_are_rejected():
    with pytest.raises(ValueError, match="params"):
        stance_batch([HOPPER, HOPPER, HOPPER], [TOUCHDOWN, TOUCHDOWN])
    with pytest.raises(ValueError, match="params"):
        stance_batch([], [TOUCHDOWN])
    with pytest.raises(ValueError, match="params"):
        return_map_batch([HOPPER, HOPPER], [1.0, 1.0, 1.0], [1.05] * 3, [-0.1] * 3)


@pytest.mark.parametrize("params", ["hopper", 1.0, None, [HOPPER, "hopper"], VALID])
def test_batch_params_that_are_not_slip_params_are_rejected(params):
    with pytest.raises(ValueError, match="params"):
        stance_batch(params, [TOUCHDOWN, TOUCHDOWN])
    with pytest.raises(ValueError, match="params"):
        return_map_batch(params, [1.0, 1.0], [1.05, 1.05], [-0.1, -0.1])


@pytest.mark.parametrize("params", ["hopper", 1.0, None, VALID])
def test_single_calls_reject_params_that_are_not_slip_params(params):
    # The binding's argument conversion raises TypeError here, not the
    # ValueError of the batch functions (reported, not a core bug).
    calls = [
        lambda: stance(params, TOUCHDOWN),
        lambda: hop_reference(params, TOUCHDOWN, 1e-3),
        lambda: energy(params, TOUCHDOWN),
        lambda: return_map(params, 1.0, 1.05, -0.1),
        lambda: fixed_points(params, 1.0, 1.05),
    ]
    for call in calls:
        with pytest.raises((TypeError, ValueError)):
            call()


def test_zero_threads_is_rejected():
    with pytest.raises(ValueError, match="threads"):
        stance_batch(HOPPER, [TOUCHDOWN], threads=0)
    with pytest.raises(ValueError, match="threads"):
        return_map_batch(HOPPER, [1.0], [1.05], [-0.1], threads=0)


@pytest.mark.parametrize(
    "states",
    [[0.0, 0.0, 1.0], [[0.0, 0.0, 1.0]], np.zeros((2, 3)), [0.0, math.nan, 1.0, 0.0]],
)
def test_energy_rejects_bad_states(states):
    with pytest.raises(ValueError, match="states"):
        energy(HOPPER, states)


def test_return_map_inputs_are_checked():
    with pytest.raises(ValueError, match="apex_height"):
        return_map(HOPPER, 1.0, 0.0, -0.1)
    with pytest.raises(ValueError, match="apex_height"):
        fixed_points(HOPPER, 1.0, -1.0)
    with pytest.raises(ValueError, match="speed"):
        fixed_points(HOPPER, math.nan, 1.05)
    with pytest.raises(ValueError, match="apex_heights"):
        return_map_batch(HOPPER, [1.0, 1.0], [1.05], [-0.1, -0.1])
    with pytest.raises(ValueError, match="touchdown_angles"):
        return_map_batch(HOPPER, [1.0, 1.0], [1.05, 1.05], [-0.1])


def test_return_map_names_a_non_finite_speed_or_apex_height():
    with pytest.raises(ValueError, match="speed"):
        return_map(HOPPER, math.nan, 1.05, -0.1)
    with pytest.raises(ValueError, match="apex_height"):
        return_map(HOPPER, 1.0, math.nan, -0.1)


def test_the_issue_example_of_a_tiny_dt_is_a_value_error_naming_dt_and_the_bound():
    with pytest.raises(ValueError, match=r"dt.*1000000"):
        hop_reference(HOPPER, [-0.199, 1.0, 0.9798, -0.5], dt=1e-12)


def test_a_stance_that_never_lifts_off_ends_quickly_whatever_t_max():
    """At rest below its rest length the mass bounces on its spring forever:
    the step bound ends it, as no_liftoff, well within a second."""
    start = time.perf_counter()
    result = stance(HOPPER, [0.0, 0.0, 0.99, 0.0], t_max=1e300)
    assert result.failure == "no_liftoff"
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: energy(HOPPER, [0.0, 1e200, 0.5, 0.0]), "states"),
        (lambda: stance_batch(HOPPER, [[-0.2, 1.0, 0.97, -0.5]], threads=-1), "threads"),
        (lambda: stance_batch(HOPPER, [[-0.2, 1.0, 0.97, -0.5]], threads=10**30), "threads"),
        (lambda: hop_reference(HOPPER, [-0.2, 1.0, 0.97, -0.5], dt=10**400), "dt"),
        (lambda: SlipParams(1e-300, 1.0, 1e300), "stiffness"),
    ],
)
def test_overflows_and_out_of_range_integers_are_value_errors_naming_the_argument(call, name):
    with pytest.raises(ValueError) as raised:
        call()
    text = " ".join([str(raised.value), *getattr(raised.value, "__notes__", [])])
    assert name in text


CTRL_C_SCRIPT = """
import os, signal, threading, time
import numpy as np
from melp.slip import SlipParams, stance_batch
params = SlipParams(47.9, 1.0, 12000.0)
resting = np.tile([0.0, 0.0, 0.99, 0.0], (1000, 1))   # 1000 stances of ~0.1 s each
threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
start = time.perf_counter()
try:
    stance_batch(params, resting, t_max=1e300, threads=1)
    print("not interrupted")
except KeyboardInterrupt:
    print(f"interrupted after {time.perf_counter() - start:.2f} s")
"""


def test_a_long_batch_stops_on_ctrl_c():
    child = subprocess.run(
        [sys.executable, "-c", CTRL_C_SCRIPT], capture_output=True, text=True, timeout=120
    )
    assert "interrupted after" in child.stdout, child.stdout + child.stderr
    assert float(child.stdout.split()[2]) < 2.0, child.stdout
