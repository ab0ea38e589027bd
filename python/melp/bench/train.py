"""Training benchmark: where an ARS iteration's wall time goes.

``python -m melp.bench train`` runs short trainings (:class:`melp.train.Trainer`
in a temporary directory: the default config with ``DIRECTIONS`` directions,
``EVAL_EPISODES`` evaluation episodes, ``EPISODE_SECONDS`` s episodes) and
splits every iteration's wall time into

* ``rollout``: the one batched run of the 2N perturbed policies and the
  evaluation episodes (physics, controller, Python loop);
* ``update``: ARS ``ask`` + ``tell``;
* ``bookkeeping``: the episodes' draws, the weights, progress line and row,
  TensorBoard, the checkpoint and the policies (fsynced writes).

Reported: per repeat the share of ``update + bookkeeping`` in the iterations'
total, then its median and range over ``REPEATS`` repeats (the issue's
target: < 5 %), and the milliseconds per iteration of each part. The episodes
here are shorter than training's 15 s so the benchmark stays short; the
update and bookkeeping cost does not grow with episode length, so the share
in training is smaller still.
"""

from __future__ import annotations

import io
import statistics
import tempfile
from pathlib import Path

from melp.train import Trainer, load_config

DIRECTIONS, EVAL_EPISODES, EPISODE_SECONDS = 8, 2, 3.0
ITERATIONS, REPEATS = 2, 3


def _one_training(root: Path, repeat: int, threads: int) -> dict[str, float]:
    config = load_config(overrides={
        "iterations": ITERATIONS, "directions": DIRECTIONS, "top": DIRECTIONS // 2,
        "eval_episodes": EVAL_EPISODES, "episode_seconds": EPISODE_SECONDS,
        "threads": threads, "seed": repeat,
    })  # fmt: skip
    trainer = Trainer.start(config, root / f"run{repeat}", ["melp.bench train"], log=io.StringIO())
    trainer.train()
    trainer.scalars.close()
    return dict(trainer.totals)


def run(repeats: int = REPEATS, threads: int = 0) -> dict:
    n_repeats, repeats = repeats, []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(n_repeats):
            repeats.append(_one_training(Path(tmp), r, threads))
    shares = [(t["update_s"] + t["bookkeeping_s"]) / sum(t.values()) for t in repeats]

    def per_iteration_ms(key: str) -> list[float]:
        return [1e3 * t[key] / ITERATIONS for t in repeats]

    return {
        "directions": DIRECTIONS,
        "eval_episodes": EVAL_EPISODES,
        "episode_seconds": EPISODE_SECONDS,
        "iterations": ITERATIONS,
        "repeats": n_repeats,
        "overhead_share": shares,
        "overhead_share_median": statistics.median(shares),
        "rollout_ms": per_iteration_ms("rollout_s"),
        "update_ms": per_iteration_ms("update_s"),
        "bookkeeping_ms": per_iteration_ms("bookkeeping_s"),
    }


def table(r: dict) -> str:
    def spread(values: list[float], fmt: str) -> str:
        return (f"{format(statistics.median(values), fmt)} "
                f"[{format(min(values), fmt)} .. {format(max(values), fmt)}]")  # fmt: skip

    return "\n".join([
        f"Training iterations: {2 * r['directions']} perturbed + {r['eval_episodes']} evaluation "
        f"episodes of {r['episode_seconds']} s, {r['iterations']} iterations x {r['repeats']} "
        "repeats (median [range])",
        f"  update + bookkeeping share   {spread(r['overhead_share'], '.3%')}   (target < 5 %)",
        f"  rollout per iteration        {spread(r['rollout_ms'], '.0f')} ms",
        f"  ARS ask + tell per iteration {spread(r['update_ms'], '.2f')} ms",
        f"  bookkeeping per iteration    {spread(r['bookkeeping_ms'], '.1f')} ms",
    ])  # fmt: skip
