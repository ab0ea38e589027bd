"""SLIP stance benchmark: Rust (``melp.slip``) against SciPy's ``solve_ivp``.

Measured in one run, on the same inputs:

* one stance phase: ``melp.slip.stance`` (DOP853, liftoff located) against
  ``scipy.integrate.solve_ivp(method="DOP853")`` with the same rtol/atol and
  the same terminal liftoff event, on the same polar dynamics;
* a batch of 10,000 stance phases with ``melp.slip.stance_batch`` on one
  thread and on all threads.

The cases run interleaved, :data:`melp.bench.timing.REPEATS` times; each
figure is the median and range over the repeats, each ratio (speedup, batch
scaling) the median and range of the per-repeat ratios.
"""

import os

import numpy as np

from melp.bench.timing import REPEATS, format_spread, measure, per_repeat_ratio, spread
from melp.slip import SlipParams, stance, stance_batch

RTOL, ATOL = 1e-10, 1e-12
BATCH = 10_000
PARAMS = SlipParams(mass=47.9, leg_length=1.0, stiffness=12_000.0)


def touchdown_state(angle: float, speed: float, sink: float, leg_length: float = 1.0) -> np.ndarray:
    """COM state ``[x, xdot, z, zdot]`` with the leg at ``leg_length`` and
    ``angle`` (rad) from the vertical."""
    return np.array([leg_length * np.sin(angle), speed, leg_length * np.cos(angle), -sink])


def scipy_stance(params: SlipParams, state: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """The baseline: the liftoff state by ``solve_ivp`` on eqs. (1)–(2)."""
    from scipy.integrate import solve_ivp

    m, l0, k, g = params.mass, params.leg_length, params.stiffness, params.gravity
    x, xd, z, zd = state
    r = np.hypot(x, z)
    polar = [r, np.arctan2(x, z), (x * xd + z * zd) / r, (z * xd - x * zd) / r**2]

    def dynamics(_t, y):
        r, th, rd, thd = y
        return [
            rd,
            thd,
            r * thd**2 - g * np.cos(th) + k / m * (l0 - r),
            (g * np.sin(th) - 2 * rd * thd) / r,
        ]

    def liftoff(_t, y):
        return y[0] - l0

    liftoff.terminal, liftoff.direction = True, 1.0
    sol = solve_ivp(
        dynamics, (0.0, 5.0), polar, method="DOP853", rtol=rtol, atol=atol, events=liftoff
    )
    r, th, rd, thd = sol.y_events[0][0]
    return np.array(
        [
            r * np.sin(th),
            rd * np.sin(th) + r * thd * np.cos(th),
            r * np.cos(th),
            rd * np.cos(th) - r * thd * np.sin(th),
        ]
    )


def run(repeats: int = REPEATS) -> dict:
    """Times the cases interleaved over ``repeats``; every figure is a
    :func:`melp.bench.timing.spread` (median, min, max over the repeats),
    ratios taken per repeat."""
    state = touchdown_state(-0.2, 1.0, 0.5)
    rust_liftoff = stance(PARAMS, state, rtol=RTOL, atol=ATOL).liftoff
    scipy_liftoff = scipy_stance(PARAMS, state, RTOL, ATOL)

    rng = np.random.default_rng(0)
    angles = rng.uniform(-0.35, 0.05, BATCH)
    speeds, sinks = rng.uniform(0.2, 1.5, BATCH), rng.uniform(0.2, 1.0, BATCH)
    batch = touchdown_state(angles, speeds, sinks).T
    threads = os.cpu_count() or 1
    times = measure(
        {
            "rust": lambda: stance(PARAMS, state, rtol=RTOL, atol=ATOL),
            "scipy": lambda: scipy_stance(PARAMS, state, RTOL, ATOL),
            "one": lambda: stance_batch(PARAMS, batch, rtol=RTOL, atol=ATOL, threads=1),
            "many": lambda: stance_batch(PARAMS, batch, rtol=RTOL, atol=ATOL, threads=threads),
        },
        repeats=repeats,
        number={"rust": 2000, "scipy": 10},
    )
    return {
        "rtol": RTOL,
        "atol": ATOL,
        "repeats": repeats,
        "rust_stance_s": spread(times["rust"]),
        "scipy_stance_s": spread(times["scipy"]),
        "speedup_vs_scipy": spread(per_repeat_ratio(times["scipy"], times["rust"])),
        "liftoff_max_abs_difference": float(np.max(np.abs(rust_liftoff - scipy_liftoff))),
        "batch_size": BATCH,
        "batch_1thread_s": spread(times["one"]),
        "batch_all_threads_s": spread(times["many"]),
        "threads": threads,
        "batch_scaling": spread(per_repeat_ratio(times["one"], times["many"])),
    }


def table(r: dict) -> str:
    rows = [  # label, key, format, scale, unit
        ("one stance, melp (Rust)", "rust_stance_s", "{:.1f}", 1e6, "us"),
        ("one stance, scipy DOP853", "scipy_stance_s", "{:.0f}", 1e6, "us"),
        ("speedup vs scipy", "speedup_vs_scipy", "{:.0f}", 1.0, "x"),
        (f"batch of {r['batch_size']}, 1 thread", "batch_1thread_s", "{:.1f}", 1e3, "ms"),
        (f"batch, {r['threads']} threads", "batch_all_threads_s", "{:.1f}", 1e3, "ms"),
        ("batch scaling", "batch_scaling", "{:.2f}", 1.0, "x"),
    ]
    lines = [
        f"SLIP stance (rtol {r['rtol']:g}, atol {r['atol']:g}): "
        f"median (min–max) of {r['repeats']} interleaved repeats"
    ]
    lines += [
        f"  {label:<28} {format_spread(r[key], fmt, scale)} {unit}"
        for label, key, fmt, scale, unit in rows
    ]
    lines.insert(4, f"  {'liftoff |melp - scipy| max':<28} {r['liftoff_max_abs_difference']:.2e}")
    return "\n".join(lines)
