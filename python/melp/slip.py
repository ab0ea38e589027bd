"""The Spring-Loaded Inverted Pendulum (SLIP) template model.

    from melp.slip import SlipParams, stance, hop_reference

    params = SlipParams(mass=47.9, leg_length=1.0, stiffness=12_000.0)
    touchdown = [-0.2, 1.0, 0.98, -0.5]         # x, xdot, z, zdot (m, m/s)
    phase = stance(params, touchdown)           # accepted solver steps
    phase.liftoff, phase.duration               # (4,), s
    ref = hop_reference(params, touchdown, dt=1e-3)
    ref.t, ref.x, ref.zdot, ref.liftoff_time    # stance then flight, sampled
    liftoffs, durations = stance_batch(params, many_touchdowns)  # rayon

Frames and conventions:

* Sagittal plane, ``x`` forward, ``z`` up, origin at the stance foot. A state
  is ``[x, xdot, z, zdot]`` of the COM relative to the foot (m, m/s).
* The leg angle ``theta`` is measured from the vertical, positive when the
  COM is ahead of the foot (``x = r sin(theta)``). A forward hop lands with
  a negative touchdown angle.
* Stance integrates the paper's eqs. (1)–(2) (the lost square restored) with
  an adaptive Dormand–Prince 8(5,3) method (``rtol``/``atol`` local error
  control, dense output). Liftoff — ``r`` back at ``leg_length`` while
  extending — is located to machine precision.
* A stance can fail without being an error: the leg collapses, the COM
  reaches the ground, or no liftoff happens before ``t_max``. ``stance``
  reports it in ``.failure``; the batch functions return NaN rows.
* Bad input (non-positive or non-finite parameters, NaN states, wrong
  shapes, a touchdown with the COM at or below the foot or the leg longer
  than its rest length, ``dt <= 0``, ``rtol <= 0``) raises ``ValueError``.
* Batch functions run on all cores (``threads=``, 1 to 1024, to choose) and
  give the same bits as a serial loop, whatever the thread count.
* Work and memory are bounded: a stance takes at most 50,000 solver steps
  (under 0.1 s; then ``failure == "no_liftoff"``), a hop reference holds at
  most 1,000,000 samples and a ``hop_reference_batch`` 10,000,000 in all
  (beyond, ``ValueError`` naming ``dt``). The batch functions and
  ``fixed_points`` stop on Ctrl-C. A result beyond the range of float64 (an
  energy or apex above 1.8e308) is a ``ValueError``, never an inf or a NaN.
"""

from melp._core import (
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

__all__ = [
    "HopReference",
    "SlipParams",
    "StanceResult",
    "energy",
    "fixed_points",
    "hop_reference",
    "hop_reference_batch",
    "return_map",
    "return_map_batch",
    "stance",
    "stance_batch",
]
