"""Training the MELP policy with ARS: ``python -m melp.train``.

    python -m melp.train                                  # defaults, runs/<timestamp>/
    python -m melp.train --config my.toml --seed 3 --out runs/a
    python -m melp.train --resume runs/a --iterations 500 # continue (bit-identical)
    python -m melp.train.curve runs/a                     # runs/a/learning_curve.png

    from melp.train import load_config, Trainer
    trainer = Trainer.start(load_config(overrides={"iterations": 5}), "runs/b", ["api"])
    trainer.train(); trainer.current_policy().save("p.json")

Modules: :mod:`~melp.train.config` (the TOML config, ``default.toml``),
:mod:`~melp.train.masks` (the trainable entries and why),
:mod:`~melp.train.episodes` (commands, curriculum and perturbations per episode),
:mod:`~melp.train.loop` (the ARS iteration), :mod:`~melp.train.checkpoint`
(the run directory), :mod:`~melp.train.scalars` (TensorBoard),
:mod:`~melp.train.curve` (the learning-curve plot).

Rules that matter:

* Same seed and config → the same policy bytes, whatever the thread count,
  and whether or not the run was killed (even ``kill -9`` during a
  checkpoint write) and resumed.
* Bad input (config key or value, ``--resume`` directory, ``--out``
  collision) is one line on stderr and exit code 2; nothing is written.
"""

from melp.train.config import TrainConfig, load_config
from melp.train.loop import Trainer, initial_checkpoint, policy_of

__all__ = ["TrainConfig", "Trainer", "initial_checkpoint", "load_config", "policy_of"]
