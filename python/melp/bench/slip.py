"""SLIP stance benchmark: Rust (``melp.slip``) against SciPy's ``solve_ivp``.

Measured in one run, on the same inputs:

* one stance phase: ``melp.slip.stance`` (DOP853, liftoff located) against
  ``scipy.integrate.solve_ivp(method="DOP853")`` with the same rtol/atol and
  the same terminal liftoff event, on the same polar dynamics;
* a batch of 10,000 stance phases with ``melp.slip.stance_batch`` on one
  thread and on all threads.
"""

import os
import time

import numpy as np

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


def best_time(fn, repeats: int, number: int) -> float:
    """Best over ``repeats`` of the mean time (s) of ``number`` calls (the
    ``timeit`` convention: the other runs were slowed by something else)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - start) / number)
    return min(times)


def run() -> dict:
    state = touchdown_state(-0.2, 1.0, 0.5)
    rust_liftoff = stance(PARAMS, state, rtol=RTOL, atol=ATOL).liftoff
    scipy_liftoff = scipy_stance(PARAMS, state, RTOL, ATOL)
    rust_s = best_time(lambda: stance(PARAMS, state, rtol=RTOL, atol=ATOL), 7, 2000)
    scipy_s = best_time(lambda: scipy_stance(PARAMS, state, RTOL, ATOL), 5, 10)

    rng = np.random.default_rng(0)
    angles = rng.uniform(-0.35, 0.05, BATCH)
    speeds, sinks = rng.uniform(0.2, 1.5, BATCH), rng.uniform(0.2, 1.0, BATCH)
    batch = touchdown_state(angles, speeds, sinks).T
    threads = os.cpu_count() or 1
    one = best_time(lambda: stance_batch(PARAMS, batch, rtol=RTOL, atol=ATOL, threads=1), 7, 1)
    many = best_time(
        lambda: stance_batch(PARAMS, batch, rtol=RTOL, atol=ATOL, threads=threads), 7, 1
    )
    return {
        "rtol": RTOL,
        "atol": ATOL,
        "rust_stance_s": rust_s,
        "scipy_stance_s": scipy_s,
        "speedup_vs_scipy": scipy_s / rust_s,
        "liftoff_max_abs_difference": float(np.max(np.abs(rust_liftoff - scipy_liftoff))),
        "batch_size": BATCH,
        "batch_1thread_s": one,
        "batch_all_threads_s": many,
        "threads": threads,
        "batch_scaling": one / many,
    }


def table(r: dict) -> str:
    return "\n".join(
        [
            f"SLIP stance (rtol {r['rtol']:g}, atol {r['atol']:g})",
            f"  one stance, melp (Rust)      {r['rust_stance_s'] * 1e6:10.1f} us",
            f"  one stance, scipy DOP853     {r['scipy_stance_s'] * 1e6:10.1f} us",
            f"  speedup vs scipy             {r['speedup_vs_scipy']:10.0f} x",
            f"  liftoff |melp - scipy| max   {r['liftoff_max_abs_difference']:10.2e}",
            f"  batch of {r['batch_size']}, 1 thread   {r['batch_1thread_s'] * 1e3:10.1f} ms",
            f"  batch, {r['threads']} threads           {r['batch_all_threads_s'] * 1e3:10.1f} ms",
            f"  batch scaling                {r['batch_scaling']:10.2f} x",
        ]
    )
