"""``python -m melp.eval``: the paper's Table I, and more, for any controller.

    from melp.eval import EvalConfig, evaluate, resolve_controller

    metrics = evaluate(resolve_controller("initial"), EvalConfig.quick())
    print(markdown_table({"initial": metrics}))

Rules that matter:

* :mod:`melp.eval.controllers` names the controllers (``initial``, ``raibert``,
  ``slip``, ``trained``, ``PATH.json``); :mod:`melp.eval.trials` runs trials as
  batched rollouts and records the simulator's state; :mod:`melp.eval.metrics`
  turns records into metrics; :mod:`melp.eval.table` sets them beside the
  paper's Table I.
* docs/evaluation.md defines each metric, its trial and the aggregation over seeds.
"""

from .controllers import Controller, resolve_controller
from .metrics import METRIC_KEYS, EvalConfig, evaluate
from .table import PAPER, markdown_table

__all__ = [
    "METRIC_KEYS",
    "PAPER",
    "Controller",
    "EvalConfig",
    "evaluate",
    "markdown_table",
    "resolve_controller",
]
