"""Gymnasium environments of MELP (registered on ``import melp``).

* ``melp/DigitHop-v0`` — :class:`DigitHopEnv`: Digit hopping with the MELP
  phase controller.
"""

from melp.envs.digit_hop import DigitHopEnv

__all__ = ["DigitHopEnv"]
