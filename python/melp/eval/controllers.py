"""The controllers ``melp.eval`` and ``melp.play`` run, by name or policy file.

    from melp.eval.controllers import resolve_controller

    controller = resolve_controller("initial")      # or raibert, slip, trained, PATH.json
    rollout = BatchRollout(nsim, **controller.world_options())
    rollout.run(**controller.run_arguments(nsim), commands=...)

Rules that matter:

* ``initial`` is :data:`melp.policy.DIGIT_WARM_START`, ``trained`` is
  ``melp.policy.DIGIT_TRAINED`` (a clear ``ValueError`` while the build ships
  none), a path ending in ``.json`` is a :class:`melp.policy.SparseLinearPolicy`
  file of shape 14 × 14.
* ``raibert`` and ``slip`` are the baselines of the paper's Table I: the world
  option ``law`` selects them and ``BatchRollout.run`` takes no weights. A build
  whose :class:`melp.hopping.HopOptions` has no ``law`` option answers them with
  a ``ValueError`` saying so.
* A policy file's ``controller_options`` (the options of the controller it was
  trained with, e.g. ``hip_yaw_in_stance``) come with it in
  :meth:`Controller.world_options`.
* Every problem (unknown name, missing, corrupt or wrong-shape file) is a
  ``ValueError`` whose one-line message names the controller.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import melp.policy
from melp.digit.controller import controller_config
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy

BASELINES = ("raibert", "slip")
"""Hand-tuned baselines of Table I, selected by the world option ``law``."""
NAMES = ("initial", "trained", *BASELINES)
POLICY_SHAPE = (14, 14)


@dataclasses.dataclass(frozen=True)
class Controller:
    """A controller to evaluate: a MELP policy, or a baseline control law."""

    name: str
    """How the user named it (``initial``, ``raibert``, a path, ...)."""
    law: str
    """``melp`` (a policy), ``raibert`` or ``slip``."""
    policy: SparseLinearPolicy | None = None
    source: str = ""
    """The policy file, or the law, for the record."""

    def world_options(self, options: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The world ``options`` with those that select this controller: a baseline's
        ``law``, or the controller options a policy file records
        (``SparseLinearPolicy.controller_options``), under those of
        ``options["controller"]``, which win."""
        options = dict(options or {})
        if self.law != "melp":
            options["law"] = self.law
        recorded = {} if self.policy is None else self.policy.controller_options
        if recorded:
            options["controller"] = {**recorded, **options.get("controller", {})}
        return options

    def run_arguments(self, nsim: int) -> dict[str, Any]:
        """``BatchRollout.run`` arguments for ``nsim`` simulations of this controller."""
        if self.policy is None:
            return {"weights": None}
        return {
            "weights": np.broadcast_to(self.policy.weights, (nsim, *POLICY_SHAPE)).copy(),
            "mean": self.policy.observation_mean,
            "std": self.policy.observation_std,
        }


def load_policy(path: str | Path, name: str | None = None) -> SparseLinearPolicy:
    """A 14 × 14 policy from ``path``; ValueError naming ``name`` (or the path)."""
    label = name or str(path)
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"controller {label!r}: policy file {str(path)!r} does not exist")
    try:
        policy = SparseLinearPolicy.load(path)
    except ValueError as error:
        detail = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ValueError(
            f"controller {label!r}: {str(path)!r} is not a policy file ({detail})"
        ) from None
    if tuple(policy.shape) != POLICY_SHAPE:
        raise ValueError(
            f"controller {label!r}: the policy in {str(path)!r} has shape "
            f"{tuple(policy.shape)}, expected {POLICY_SHAPE}"
        )
    try:
        controller_config(policy.controller_options)
    except ValueError as error:
        raise ValueError(
            f"controller {label!r}: {str(path)!r} records a bad controller option: {error}"
        ) from None
    return policy


def resolve_controller(name: str) -> Controller:
    """The controller called ``name`` (see the module docstring)."""
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"controller must be a name or a PATH.json, got {name!r}")
    name = name.strip()
    if name == "initial":
        return Controller(name, "melp", load_policy(DIGIT_WARM_START, name), str(DIGIT_WARM_START))
    if name == "trained":
        path = getattr(melp.policy, "DIGIT_TRAINED", None)
        if path is None or not Path(path).is_file():
            raise ValueError(
                "controller 'trained': this build ships no trained policy "
                "(melp.policy.DIGIT_TRAINED); train one with python -m melp.train "
                "and pass its PATH.json"
            )
        return Controller(name, "melp", load_policy(path, name), str(path))
    if name in BASELINES:
        return Controller(name, name, None, f"law={name}")
    if name.endswith(".json") or Path(name).is_file():
        return Controller(name, "melp", load_policy(name), str(Path(name)))
    raise ValueError(
        f"unknown controller {name!r}; expected one of {', '.join(NAMES)} or a PATH.json"
    )
