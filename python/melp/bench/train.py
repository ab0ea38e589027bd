"""Training benchmark: where an ARS iteration's wall time goes.

``python -m melp.bench train`` runs short trainings (:class:`melp.train.Trainer`
in a temporary directory: the default config with ``DIRECTIONS`` directions,
``EVAL_EPISODES`` evaluation episodes, ``EPISODE_SECONDS`` s episodes) and
splits every iteration's wall time into

* ``rollout``: the one batched run of the 2N perturbed policies and the
  evaluation episodes (physics, controller, Python loop);
* ``transfer``: the rest of the backend's ``evaluate``: ARS ``ask``, the
  episodes' draws and the weights (and, on Ray, the messages and the merge);
* ``update``: ARS ``tell``;
* ``bookkeeping``: progress line and row, TensorBoard, the checkpoint and the
  policies (fsynced writes).

With ``--timestep S`` (:func:`run_timestep`) it times the same trainings on
the model's physics timestep and on the training config's ``timestep = S``,
alternating repeat by repeat, and prints the speed-up.

With ``--backend ray`` (:func:`run_ray`) it times, in one run and
alternating repeat by repeat, the same trainings on the local backend and on
Ray with ``RAY_WORKERS`` actors of a local Ray instance, at the default
configuration (8 directions, 2 evaluation episodes) with ``EPISODE_SECONDS``
s episodes, after one warm-up iteration each; it reports the iteration wall
time of both, Ray's overhead over local, the Ray split (rollouts: the slowest
actor's batched run; transfer: the rest of ``evaluate``, i.e. sending the ARS
state, waiting for and unpickling the results, the merge; update: ARS
``tell``; bookkeeping) and the bytes sent and received per iteration.

Reported: per repeat the share of everything but the rollout in the iterations'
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

from melp.bench.timing import per_repeat_ratio
from melp.train import Trainer, load_config

DIRECTIONS, EVAL_EPISODES, EPISODE_SECONDS = 8, 2, 3.0
ITERATIONS, REPEATS = 2, 3
RAY_WORKERS = 2


def _one_training(root: Path, repeat: int, threads: int, timestep: float = 0.0) -> dict[str, float]:
    config = load_config(overrides={
        "iterations": ITERATIONS, "directions": DIRECTIONS, "top": DIRECTIONS // 2,
        "eval_episodes": EVAL_EPISODES, "episode_seconds": EPISODE_SECONDS,
        "threads": threads, "seed": repeat, "timestep": timestep,
    })  # fmt: skip
    name = f"run{repeat}-{timestep}"
    trainer = Trainer.start(config, root / name, ["melp.bench train"], log=io.StringIO())
    trainer.train()
    trainer.scalars.close()
    return dict(trainer.totals)


def run(
    repeats: int = REPEATS, threads: int = 0, backend: str = "local", timestep: float = 0.0
) -> dict:
    if backend == "ray":
        return run_ray(repeats)
    if timestep:
        return run_timestep(repeats, timestep, threads)
    n_repeats, repeats = repeats, []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(n_repeats):
            repeats.append(_one_training(Path(tmp), r, threads))
    shares = [(sum(t.values()) - t["rollout_s"]) / sum(t.values()) for t in repeats]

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


def run_timestep(repeats: int, timestep: float, threads: int = 0) -> dict:
    """The same trainings on the model's physics timestep and on ``timestep``
    (the config key), alternating repeat by repeat: iteration wall times and
    their ratio."""
    load_config(overrides={"timestep": timestep})  # a bad timestep fails before any run
    model, coarse = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            model.append(sum(_one_training(Path(tmp), r, threads).values()) / ITERATIONS)
            coarse.append(sum(_one_training(Path(tmp), r, threads, timestep).values()) / ITERATIONS)
    return {
        "directions": DIRECTIONS, "eval_episodes": EVAL_EPISODES,
        "episode_seconds": EPISODE_SECONDS, "iterations": ITERATIONS, "repeats": repeats,
        "timestep": timestep, "model_wall_s": model, "timestep_wall_s": coarse,
        "speedup": per_repeat_ratio(model, coarse),
    }  # fmt: skip


def timestep_table(r: dict) -> str:
    return "\n".join([
        f"Training iterations on the model's physics timestep and on {r['timestep']} s: "
        f"{2 * r['directions']} perturbed + {r['eval_episodes']} evaluation episodes of "
        f"{r['episode_seconds']} s, {r['iterations']} iterations x {r['repeats']} alternating "
        "repeats (median [range])",
        f"  model's timestep, per iteration   {_spread(r['model_wall_s'], 1e3, '.0f')} ms",
        f"  {r['timestep']} s, per iteration        {_spread(r['timestep_wall_s'], 1e3, '.0f')} ms",
        f"  speed-up                          {_spread(r['speedup'], 1, '.2f')} x",
    ])  # fmt: skip


def _timed_training(root: Path, name: str, config, backend) -> dict[str, float]:
    """Per-iteration seconds of ITERATIONS iterations after a warm-up one."""
    trainer = Trainer.start(config, root / name, ["melp.bench train"], log=io.StringIO(),
                            backend=backend)  # fmt: skip
    trainer.iterate()  # warm-up: first touches of the simulations
    trainer.totals = dict.fromkeys(trainer.totals, 0.0)
    sent = received = 0
    for _ in range(ITERATIONS):
        trainer.iterate()
        last = getattr(backend, "last", None)
        sent, received = (last.sent_bytes, last.received_bytes) if last else (0, 0)
    trainer.scalars.close()
    per = {k: v / ITERATIONS for k, v in trainer.totals.items()}
    return {**per, "wall_s": sum(per.values()), "sent_bytes": sent, "received_bytes": received}


def run_ray(repeats: int = REPEATS) -> dict:
    """Local against Ray with RAY_WORKERS actors, alternating, on one Ray instance."""
    from melp.cluster import require_ray
    from melp.train.backend import LocalBackend, RayBackend
    from melp.train.loop import initial_checkpoint

    ray = require_ray()
    config = load_config(overrides={
        "iterations": ITERATIONS + 1, "directions": DIRECTIONS, "eval_episodes": EVAL_EPISODES,
        "episode_seconds": EPISODE_SECONDS, "tensorboard": False,
    })  # fmt: skip
    scale = initial_checkpoint(config).scale
    ray.init(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    try:
        ray_config = config.replace(backend="ray", workers=RAY_WORKERS)
        local, remote = LocalBackend(config, scale), RayBackend(ray_config, scale)
        runs: dict[str, list[dict[str, float]]] = {"local": [], "ray": []}
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(repeats):
                runs["local"].append(_timed_training(Path(tmp), f"local{r}", config, local))
                runs["ray"].append(_timed_training(Path(tmp), f"ray{r}", ray_config, remote))
        remote.close()
        cpus = int(ray.cluster_resources().get("CPU", 0))
    finally:
        ray.shutdown()
    overhead = [ry["wall_s"] / lo["wall_s"] - 1.0
                for lo, ry in zip(runs["local"], runs["ray"], strict=True)]  # fmt: skip
    return {
        "directions": DIRECTIONS, "eval_episodes": EVAL_EPISODES,
        "episode_seconds": EPISODE_SECONDS, "iterations": ITERATIONS, "repeats": repeats,
        "workers": RAY_WORKERS, "cpus": cpus, "overhead": overhead,
        "overhead_median": statistics.median(overhead),
        **{f"{backend}_{key}": [t[key] for t in repeats]
           for backend, repeats in runs.items()
           for key in ("wall_s", "rollout_s", "transfer_s", "update_s", "bookkeeping_s")},
        "sent_bytes": runs["ray"][-1]["sent_bytes"],
        "received_bytes": runs["ray"][-1]["received_bytes"],
    }  # fmt: skip


def table(r: dict) -> str:
    if "workers" in r:
        return ray_table(r)
    if "speedup" in r:
        return timestep_table(r)

    return "\n".join([
        f"Training iterations: {2 * r['directions']} perturbed + {r['eval_episodes']} evaluation "
        f"episodes of {r['episode_seconds']} s, {r['iterations']} iterations x {r['repeats']} "
        "repeats (median [range])",
        f"  all but the rollout, share   {_spread(r['overhead_share'], 1, '.3%')}   (target < 5 %)",
        f"  rollout per iteration        {_spread(r['rollout_ms'], 1, '.0f')} ms",
        f"  ARS tell per iteration       {_spread(r['update_ms'], 1, '.2f')} ms",
        f"  bookkeeping per iteration    {_spread(r['bookkeeping_ms'], 1, '.1f')} ms",
    ])  # fmt: skip


def _spread(values: list[float], scale: float, fmt: str) -> str:
    values = [scale * v for v in values]
    return (f"{format(statistics.median(values), fmt)} "
            f"[{format(min(values), fmt)} .. {format(max(values), fmt)}]")  # fmt: skip


def ray_table(r: dict) -> str:
    lines = [
        f"Training iterations, local against Ray ({r['workers']} workers, local Ray instance "
        f"of {r['cpus']} CPUs): {2 * r['directions']} perturbed + {r['eval_episodes']} "
        f"evaluation episodes of {r['episode_seconds']} s, {r['iterations']} iterations after "
        f"a warm-up x {r['repeats']} repeats (median [range]; a shared, loaded machine)",
        f"  Ray overhead over local      {_spread(r['overhead'], 100, '+.1f')} %   "
        "(target <= 10 %)",
        "  per iteration (ms)           local                     ray",
    ]
    for part in ("wall", "rollout", "transfer", "update", "bookkeeping"):
        lines.append(f"  {part:<28} {_spread(r[f'local_{part}_s'], 1e3, '.1f'):<25} "
                     f"{_spread(r[f'ray_{part}_s'], 1e3, '.1f')}")  # fmt: skip
    lines.append(f"  sent per iteration           {r['sent_bytes']} B (ARS state + episode "
                 f"indices), received {r['received_bytes']} B")  # fmt: skip
    return "\n".join(lines)
