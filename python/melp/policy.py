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
* Wrong shapes and non-finite values raise ``ValueError`` naming the argument.
"""

from melp._core import SparseLinearPolicy, act_batch

__all__ = ["SparseLinearPolicy", "act_batch"]
