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
* :mod:`melp.digit` — the project's Digit v3 MuJoCo model, its kinematics and
  the phase controller.
* :mod:`melp.envs` — ``melp/DigitHop-v0`` (registered here).
* :mod:`melp.rollout` — batched closed-loop rollouts on ``mujoco.batch``.
* :mod:`melp.rendering` — the OpenGL backend MuJoCo renders with.
* :mod:`melp.version` — ``code_version()``, the version and commit results record.
* :mod:`melp.bench` — benchmarks (``python -m melp.bench slip``).

Command line: ``melp {train,eval,play,bench} ...`` (``python -m melp --help``).
"""

# Headless rendering: pick a GL backend that loads, before anything imports
# mujoco (see melp.rendering). Never one that would break `import mujoco`.
from melp import rendering

rendering.select_backend()

import gymnasium  # noqa: E402

from melp import ars, policy, slip  # noqa: E402
from melp._core import __version__  # noqa: E402

gymnasium.register(id="melp/DigitHop-v0", entry_point="melp.envs.digit_hop:DigitHopEnv")

__all__ = ["__version__", "ars", "policy", "rendering", "slip"]
