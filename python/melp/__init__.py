"""MELP — Model Embedded Linear Policies for robust bipedal hopping.

A sparse linear policy tracks a Spring-Loaded Inverted Pendulum (SLIP)
trajectory re-planned at every touchdown, trained with Augmented Random
Search (ARS). The deterministic tight loops live in the Rust extension
``melp._core``; this package couples them to MuJoCo and gymnasium.

Modules:

* :mod:`melp.slip` — the SLIP template model (stance, flight, hop reference,
  return map and its fixed points, batches).
* :mod:`melp.policy` — the sparse linear policy and its file format.
* :mod:`melp.ars` — Augmented Random Search, driven by ask/tell.
* :mod:`melp.digit` — the project's Digit v3 MuJoCo model.
* :mod:`melp.bench` — benchmarks (``python -m melp.bench slip``).
"""

from melp import ars, policy, slip
from melp._core import __version__

__all__ = ["__version__", "ars", "policy", "slip"]
