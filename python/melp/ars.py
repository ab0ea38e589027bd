"""Augmented Random Search (Mania, Guy & Recht, 2018) over a sparse policy.

    from melp.ars import ARS

    ars = ARS(policy, n_directions=8, top_directions=4, step_size=0.02,
              noise=0.03, version="v2", seed=0, unnormalized=["bias"])
    for _ in range(iterations):
        weights = ars.ask()                     # (2N, n_act, n_obs)
        mean, std = ars.normalization           # evaluate with these
        returns, visited = evaluate(weights, mean, std)   # (2N,), (M, n_obs)
        report = ars.tell(returns, visited)     # W += alpha/(b sigma_R) sum ...
    ars.save("ars.json"); ARS.load("ars.json")

Rules that matter:

* ``ask`` returns ``W + noise * delta_k`` in rows ``k < N`` and
  ``W - noise * delta_k`` in rows ``N + k``; ``tell`` takes the returns in the
  same order. Directions are zero outside the policy's mask.
* ``tell`` keeps the ``top_directions`` best directions by ``max(r+, r-)``
  (all of them by default: plain V1/V2; fewer: V1-t/V2-t) and steps with the
  standard deviation of the returns kept.
* ``version="v2"`` normalizes observations by a running mean and standard
  deviation (Welford; merged from the ``RunningStats`` or states handed to
  ``tell``); ``unnormalized`` observations (e.g. a constant bias) pass through.
* Randomness is counter-based, keyed by ``(seed, iteration, direction)``:
  the same seed gives the same bits whatever the thread count or evaluation
  order, and ``save``/``load`` (atomic JSON) resume a run exactly.
* A call that fails changes nothing: ``tell`` validates the returns, the
  observations, the statistics they lead to and the update before any of
  it enters the state (values whose mean, variance or step overflow float64
  are rejected), so the state stays finite and ``save`` never replaces a
  good checkpoint with one that does not load (it refuses to).
* Bounds: ``1 <= n_directions <= 100_000``, ``2 n_directions n_actions
  n_observations <= 2**24`` numbers per ``ask``, ``RunningStats(dim)`` with
  ``dim <= 2**20``; beyond, ``ValueError`` naming the argument.
"""

from melp._core import ARS, RunningStats

__all__ = ["ARS", "RunningStats"]
