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
"""The shipped policy of the project's ARS runs: stage 9's iteration 10
(``training/digit-trained-stage9``, kept there as ``snapshots/iteration-0010.json``,
with the run's command, configuration, code version, learning curve and
resumable checkpoint) with two controller options and two weights set by hand.
``observation_speed_gains``
(``roll_rate`` 1.33, ``nominal_foot_x`` −0.25, ``yaw_error`` −0.25,
``ydot_error`` 1.0 s/m: the policy sees those observations × ``1 + g |v|``, v
the heading speed of the command it follows, so at 0.6 m/s its roll damping is
× 1.8; ``training/probes/stage9-it10-observation-speed-gains.json``;
``training/README.md``, "Gains that grow with the speed") and
``velocity_trim_gain = 0.1`` with ``velocity_trim_limits = [-0.1, 0.1]`` m/s
(integral action on the heading velocity, per hop, 0 at a zero command, so in
place it is iteration 10 bit for bit; ``training/README.md``, "A speed trim";
``training/probes/stage9-it10-speed-gains-velocity-trim.json``). The weights:
the stance knee's on ``z_error`` × 1.2, and the stance hip pitch's on
``nominal_foot_x`` at 7 (an entry outside the trainable mask, a lean against
the speed), which cut its pitch by 2.8° (``training/README.md``, "The stance
knee's height gain and a speed lean"; kept as
``training/probes/stage9-shipped-knee-height-1.2-speed-lean-7.json``, the same
bytes). Stage 9 trained, with the velocity-gated
reward and a fifth of its episodes in place, from a hand variant
(``training/probes/speed-gated-it30-foot-x-bias-0.001-nominal-0.85.json``: the
``foot_x`` bias at −0.001 and its weight on ``nominal_foot_x`` × 0.85, which
take out the drift) of iteration 30 of the gated speed probe
(``training/probes/speed-jump-slope-0.15-gated-it30.json``), which trained from
the policy shipped before it with the controller option
``jump_height = [0.04, 0.15]`` (m). That policy, stage 8's iteration 105 with
hand edits (the lateral gain, the flight foot lift, the stiffer flight hip roll
and knee, the torso's pitch in the foot placement, the sideways push's roll
weights), is kept as
``training/probes/stage8-it105-lateral-gain-5-foot-lift-flight-hip-roll-flight-knee-pitch-placement-0.65-sideways-push.json``;
``training/README.md`` gives each step. Its file records its controller
options (``hip_yaw_in_stance = "neutral"``, ``command_acceleration = 0.1``
m/s², ``flight_foot_lift = 0.04`` m, ``leg_kp = [1500, 300, 450]`` N m/rad,
``leg_kd = [20, 8, 10]`` N m s/rad, ``jump_height = [0.04, 0.15]``, the
``observation_speed_gains`` and the velocity trim;
``SparseLinearPolicy.controller_options``: pass them as ``controller=`` to
``BatchRollout`` or the environment). Stages 1–4 go back to the warm start
before :data:`DIGIT_WARM_START` (``training/digit-trained/initial_policy.json``)
with the ``physical`` mask. Its Table I row (``python -m melp.eval --controllers trained``)
is in the README, "Evaluation", with the targets it misses; ``training/README.md``
says what limits them."""

__all__ = ["DIGIT_TRAINED", "DIGIT_WARM_START", "SparseLinearPolicy", "act_batch"]
