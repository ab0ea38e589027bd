"""Hypothesis strategies shared by the tests of melp: SLIP parameters of
realistic hoppers and touchdown states that start a compressing stance.

* :func:`slip_params`: mass 1–100 kg, leg length 0.5–1.5 m, gravity 9.81 m/s²
  or anything in [1, 20], and the stiffness chosen so that the dimensionless
  stiffness ``k l0 / (m g)`` lies in [10, 60] (the range of running and
  hopping animals and robots).
* :func:`touchdown_states`: the leg at its rest length (``hypot(x, z) ==
  l0`` up to rounding), angle from the vertical in [-0.45, 0.45] rad,
  velocity components of magnitude 0.1–3 m/s with the leg compressing: the
  radial velocity is at most ``-MIN_COMPRESSION_SPEED``.
* :func:`stance_cases`: ``(params, touchdown_state)`` pairs.

Nearly every case lifts off (about one in a thousand does not: very low
gravity, soft leg, fast sink); tests that need a liftoff filter with
``assume(result.failure is None)``.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from melp.slip import SlipParams

#: Touchdown states compress the leg at least this fast (m/s).
MIN_COMPRESSION_SPEED = 0.05

G_EARTH = 9.81


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def slip_params(draw: st.DrawFn) -> SlipParams:
    """Valid SLIP parameters with a dimensionless stiffness in [10, 60]."""
    mass = draw(_floats(1.0, 100.0))
    leg_length = draw(_floats(0.5, 1.5))
    gravity = draw(st.one_of(st.just(G_EARTH), _floats(1.0, 20.0)))
    relative_stiffness = draw(_floats(10.0, 60.0))
    stiffness = relative_stiffness * mass * gravity / leg_length
    return SlipParams(mass=mass, leg_length=leg_length, stiffness=stiffness, gravity=gravity)


def radial_velocity(state: np.ndarray) -> float:
    """``r'`` of a state ``[x, xdot, z, zdot]``: > 0 while the leg extends."""
    x, x_dot, z, z_dot = state
    return float((x * x_dot + z * z_dot) / np.hypot(x, z))


def touchdown_states(params: SlipParams) -> st.SearchStrategy[np.ndarray]:
    """Touchdown states ``[x, xdot, z, zdot]`` with the leg at rest length and
    compressing (``r' <= -MIN_COMPRESSION_SPEED``)."""

    @st.composite
    def build(draw: st.DrawFn) -> np.ndarray:
        angle = draw(_floats(-0.45, 0.45))
        x_dot = draw(_floats(0.1, 3.0)) * draw(st.sampled_from([-1.0, 1.0]))
        z_dot = -draw(_floats(0.1, 3.0))
        sin, cos = np.sin(angle), np.cos(angle)
        # z_dot <= -0.1 contributes cos * z_dot <= -0.09 to r'; if x_dot
        # pushes the leg out, turning x_dot around makes it compress by
        # more than MIN_COMPRESSION_SPEED. No case is rejected.
        if sin * x_dot + cos * z_dot > -MIN_COMPRESSION_SPEED:
            x_dot = -x_dot
        l0 = params.leg_length
        return np.array([l0 * sin, x_dot, l0 * cos, z_dot])

    return build()


@st.composite
def stance_cases(draw: st.DrawFn) -> tuple[SlipParams, np.ndarray]:
    """``(params, touchdown_state)``: a SLIP and a touchdown that compresses
    its leg from rest length."""
    params = draw(slip_params())
    return params, draw(touchdown_states(params))
