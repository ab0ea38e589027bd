"""``python -m melp.eval``: Table I for any controller (see docs/evaluation.md).

    python -m melp.eval --controllers initial,raibert,slip --out results/
    python -m melp.eval --controllers my_policy.json --quick --json
    python -m melp.eval --controllers trained --metrics max_decline_deg,max_velocity_mps
    python -m melp.eval --backend ray --address HEAD:6379   # trials on a Ray cluster

Prints the Markdown table (or, with ``--json``, ``{controller: {metric: value}}``)
on stdout and writes ``table.md`` and ``results.json`` to ``--out``; progress
goes to stderr. Bad input is one line on stderr and exit code 2, before any
trial runs and without writing anything.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from melp.hopping import HopOptions, HopWorld

from .cli import OneLineParser, user_error
from .controllers import resolve_controller
from .metrics import METRIC_KEYS, EvalConfig, evaluate, selected_metrics
from .table import markdown_table


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m melp.eval", description=__doc__.splitlines()[0],
                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    p.add_argument(
        "--controllers",
        default="initial",
        help="comma-separated: initial, raibert, slip, trained or PATH.json",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="10 s trials, 1 seed, shorter sweeps (<= 5 min per controller)",
    )
    p.add_argument("--metrics", default=None,
                   help="comma-separated metric keys (melp.eval.METRIC_KEYS) to measure, from "
                        "only the trials they need; default: every metric")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print {controller: {metric: value}}")
    p.add_argument("--out", type=Path, default=None, help="directory for table.md, results.json")
    p.add_argument(
        "--seeds", type=int, default=None, help="seeds per trial (default 3, 1 with --quick)"
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=None,
        help='trial length that counts as "perpetual" (default 30, 10 with --quick)',
    )
    p.add_argument(
        "--model-path", default=None, help="Agility's digit-v3.xml instead of the embedded model"
    )
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="run the trials here, or on Ray actors (docs/cluster.md)")  # fmt: skip
    p.add_argument("--address", default="",
                   help='Ray cluster address; "" starts a local Ray instance')  # fmt: skip
    p.add_argument("--workers", type=int, default=0,
                   help="Ray actors; 0 = one per CPU of the cluster")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        names = [n.strip() for n in args.controllers.split(",") if n.strip()]
        if not names:
            raise ValueError("--controllers is empty")
        if len(set(names)) != len(names):
            raise ValueError(f"--controllers names a controller twice: {args.controllers!r}")
        controllers = [resolve_controller(n) for n in names]
        metrics = None
        if args.metrics is not None:
            metrics = selected_metrics([k.strip() for k in args.metrics.split(",") if k.strip()])
        overrides = {}
        if args.seeds is not None:
            overrides["seeds"] = args.seeds
        if args.seconds is not None:
            overrides["seconds"] = args.seconds
            overrides["window"] = min(10.0, args.seconds / 2)
        config = EvalConfig.quick(**overrides) if args.quick else EvalConfig(**overrides)
        base_options = {}
        if args.model_path is not None:
            if not Path(args.model_path).is_file():
                raise ValueError(f"--model-path {args.model_path!r} does not exist")
            base_options["model_path"] = str(args.model_path)
            HopWorld(HopOptions(model_path=str(args.model_path)))  # a bad model fails here
        if args.out is not None and args.out.exists() and not args.out.is_dir():
            raise ValueError(f"--out {str(args.out)!r} exists and is not a directory")
        if args.workers < 0:
            raise ValueError(f"--workers must be >= 0, got {args.workers}")
        pool = None
        if args.backend == "ray":  # last: it starts or joins a cluster
            from melp.cluster import WorkerPool
            from melp.eval.trials import TrialRunner

            pool = WorkerPool(TrialRunner, address=args.address, workers=args.workers)
    except ValueError as error:  # melp.cluster.ClusterError included
        return user_error("melp.eval", error)

    results = {}
    try:
        for controller in controllers:
            start, cpu = time.perf_counter(), time.process_time()
            print(f"[eval {controller.name}] {controller.source}: {config}", file=sys.stderr)
            results[controller.name] = evaluate(controller, config, base_options,
                                                progress=_stderr, pool=pool,
                                                metrics=metrics)  # fmt: skip
            print(f"[eval {controller.name}] done in {time.perf_counter() - start:.0f} s "
                  f"({time.process_time() - cpu:.0f} s CPU)", file=sys.stderr)  # fmt: skip
    except ValueError as error:  # a ClusterError: the actors kept dying
        return user_error("melp.eval", error)
    finally:
        if pool is not None:
            pool.close()
    table = markdown_table(results)
    print(json.dumps(results, indent=2) if args.json else table)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "table.md").write_text(table)
        record = {"controllers": results,
                  "config": _config_record(config, base_options, names, metrics)}  # fmt: skip
        (args.out / "results.json").write_text(json.dumps(record, indent=2) + "\n")
    return 0


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _config_record(config: EvalConfig, base_options: dict, names: list[str],
                   metrics: list[str] | None) -> dict:  # fmt: skip
    """What produced the figures: the options, the command, melp's and MuJoCo's versions
    (long trials are chaotic in the simulator's arithmetic, so MuJoCo's version matters)."""
    import dataclasses

    import mujoco

    from melp.version import code_version

    return {"eval": dataclasses.asdict(config), "world": base_options, "controllers": names,
            "metrics": metrics or list(METRIC_KEYS),
            "command": "python -m melp.eval " + " ".join(sys.argv[1:]),
            "code_version": code_version(), "mujoco_version": mujoco.__version__}  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())
