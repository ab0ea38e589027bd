"""The sparse linear policy of MELP: ``action = W @ ((s - mean) / std)``.

    import numpy as np
    from melp.policy import SparseLinearPolicy, act_batch

    mask = np.zeros((14, 14), bool); mask[13, 13] = True   # trainable entries
    policy = SparseLinearPolicy(np.zeros((14, 14)), mask,
                                observation_names=obs_names, action_names=act_names)
    action = policy.act(observation)                  # (14,)
    policy.save("policy.json"); SparseLinearPolicy.load("policy.json")
    actions = act_batch(weights_B_14_14, observations_B_14)   # (B, 14), rayon

Rules that matter:

* ``W`` has one row per action and one column per observation. Entries outside
  the mask keep their value through training (``add_to_parameters`` touches
  masked entries only).
* The file is JSON: ``format``, ``version``, ``observation_names``,
  ``action_names``, ``weights`` (rows), ``mask`` (rows of booleans),
  ``observation_mean``, ``observation_std``. Numbers round-trip bit for bit;
  ``save`` writes atomically (temporary file, fsync, rename).
* Wrong shapes and non-finite values raise ``ValueError`` naming the argument,
  and so does an action that overflows float64 (huge weights or observations,
  a tiny ``std``): ``act`` and ``act_batch`` never return inf or NaN. A failed
  ``add_to_parameters``/``set_weights``/``set_normalization`` changes nothing.
"""

from pathlib import Path

from melp._core import SparseLinearPolicy, act_batch

DIGIT_WARM_START = Path(__file__).with_name("policies") / "digit_warm_start.json"
"""A warm start for ``melp/DigitHop-v0``: 27 entries, mirror-parity respecting,
designed by hand from sign experiments, refined by random search, then retuned
by hand for soft landings (four entries and ``command_acceleration = 0.1``
m/s², which its file records as ``controller_options``). It hops in place
without drifting and at 0.1 m/s (too fast: 0.26 m/s), falls within 5–7 s at
0.2 and 0.3 m/s, and its feet are on the ground in 97.6–98.7 % of what the
controller calls stance (the README has the figures): a starting point for ARS,
as the paper's "sub-optimal policy that is able to hop for a step or two". The
warm start before (from which training stages 1–4 went, and on which the phase
constants of the controller were tuned) is kept as
``training/digit-trained/initial_policy.json``."""

DIGIT_TRAINED = Path(__file__).with_name("policies") / "digit_trained.json"
"""The shipped policy of the project's ARS runs: stage 8's iteration 105
(``training/digit-trained-stage8``, kept there as ``snapshots/iteration-0105.json``,
with the run's command, configuration, code version, learning curve and
resumable checkpoint) with edits by hand afterwards: its stance hip roll's
weight on ``ydot_error`` × 5, so that it follows lateral commands of ±0.1 m/s
(``training/probes/stage8-it105-lateral-gain-5.json``), then its feet lifted in
flight (the controller option ``flight_foot_lift = 0.04`` m), which halves the
torso's pitch, with its ``foot_x`` placement retuned for the lift (bias
+0.0012, the weight on ``nominal_foot_x`` × 0.95;
``training/probes/stage8-it105-lateral-gain-5-foot-lift.json``), then its hip
roll held stiffer in flight (the controller options ``leg_kp = [1500, 300, 300]``
N m/rad and ``leg_kd = [20, 8, 8]`` N m s/rad, against 300 and 8 on every leg
joint), which keeps the torso's roll within ±1°
(``training/probes/stage8-it105-lateral-gain-5-foot-lift-flight-hip-roll.json``),
then its knee held stiffer in flight too (``leg_kp = [1500, 300, 450]``,
``leg_kd = [20, 8, 10]``) with its ``foot_x`` placement retuned (the weight on
``nominal_foot_x`` × 0.65 and the bias at −0.00152; the ``foot_x_residual``
weights on ``hop_velocity_error`` × 2, on ``pitch`` × 2.5 and on
``xdot_error`` × 1.3) and its stance knee's bias × 1.03, which lets it descend
12°
(``training/probes/stage8-it105-lateral-gain-5-foot-lift-flight-hip-roll-flight-knee-pitch-placement-0.65.json``),
then its stance ``knee_lateral`` weights on ``roll`` × 1.5 and on
``roll_rate`` × 1.25, ``hip_yaw`` on ``yaw_error`` × 0.7 and ``foot_y_residual``
on ``roll`` × 0.67, which let it hop under the 30 N sideways push; the same file as
``training/probes/stage8-it105-lateral-gain-5-foot-lift-flight-hip-roll-flight-knee-pitch-placement-0.65-sideways-push.json``,
and the README gives the one lines that make them. It was trained with the
controller options ``hip_yaw_in_stance = "neutral"`` and
``command_acceleration = 0.1`` (m/s²), which its file records with
``flight_foot_lift``, ``leg_kp`` and ``leg_kd``
(``SparseLinearPolicy.controller_options``; pass them as ``controller=`` to
``BatchRollout`` or the environment), from stage 7's iteration 120 with its
stance hip pitch's weight on ``x_error`` halved by hand, and chosen among the
run's snapshots on Table I. Stages 1–4 go back to the warm start before
:data:`DIGIT_WARM_START` (``training/digit-trained/initial_policy.json``) with
the ``physical`` mask. In the full ``python -m melp.eval`` (30 s trials,
3 seeds) it hops perpetually at every command to 0.45 m/s and under the 30 N
sideways push (2 seeds of 3), tracks ±0.15 m/s sideways and the 0 → 90° turn at
0.2 m/s within 0.045 rad RMS, drifts 0.0075 m/s at a zero command, climbs 14°,
descends 12°, keeps its torso's roll within (−0.68°, 0.74°) and its yaw within
(−0.31°, 0.90°), and survives every transfer row; it is still short of the
paper's trained policy in speed, pitch (10.5°) and the step
(``training/README.md`` says what limits it)."""

__all__ = ["DIGIT_TRAINED", "DIGIT_WARM_START", "SparseLinearPolicy", "act_batch"]
