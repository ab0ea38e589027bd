"""Command line of the trainer: ``python -m melp.train [options]`` (``--help`` lists them)."""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import time
from pathlib import Path
from typing import NoReturn

from melp.cluster import ClusterError
from melp.train.checkpoint import POLICY
from melp.train.config import DEFAULT_CONFIG_PATH, load_config
from melp.train.loop import RESUMABLE, Trainer

PROG = "python -m melp.train"
# Flags that set a config key: flag -> (key, type).
OVERRIDES = {
    "seed": int, "iterations": int, "directions": int, "top": int, "step_size": float,
    "noise": float, "episode_seconds": float, "threads": int, "mask": str,
    "eval_episodes": int, "version": str, "backend": str, "address": str, "workers": int,
    "snapshot_every": int,
}  # fmt: skip


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"{PROG}: error: {message}", file=sys.stderr)
        sys.exit(2)


def parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Train the MELP policy with ARS from the warm start on the embedded Digit "
        f"model. Defaults and every config key: {DEFAULT_CONFIG_PATH}.",
    )
    defaults = load_config().to_dict()
    p.add_argument("--config", metavar="TOML",
                   help="config file (keys of default.toml); flags override it")  # fmt: skip
    p.add_argument("--out", metavar="DIR",
                   help="new run directory (default: runs/<timestamp>)")  # fmt: skip
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    for key, kind in OVERRIDES.items():
        p.add_argument(f"--{key.replace('_', '-')}", dest=key, type=kind, default=None,
                       help=f"config key {key} (default.toml: {defaults[key]!r})")  # fmt: skip
    p.add_argument("--no-tensorboard", action="store_true",
                   help="do not write TensorBoard scalars")  # fmt: skip
    return p


def default_out() -> Path:
    """``runs/<timestamp>``, made unique with a suffix if needed."""
    base = Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    path, n = base, 1
    while path.exists():
        path, n = base.with_name(f"{base.name}-{n}"), n + 1
    return path


def _raise_interrupt(_signum, _frame) -> NoReturn:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parser().parse_args(argv)
    overrides = {k: getattr(args, k) for k in OVERRIDES if getattr(args, k) is not None}
    if args.no_tensorboard:
        overrides["tensorboard"] = False
    command = f"{PROG} {shlex.join(argv)}".strip()
    try:
        if args.resume is not None:
            fixed = sorted(set(overrides) - set(RESUMABLE))
            if args.config or args.out or fixed:
                given = (["--config"] if args.config else []) + (["--out"] if args.out else [])
                given += [f"--{k.replace('_', '-')}" for k in fixed]
                raise ValueError(
                    "--resume continues a run with its own config; only --iterations, "
                    "--threads, --backend, --address, --workers, --snapshot-every and "
                    "--no-tensorboard "
                    f"may be given, not {given}"
                )
            trainer = Trainer.resume(args.resume, [command], **overrides)
        else:
            config = load_config(args.config, overrides)
            trainer = Trainer.start(config, args.out or default_out(), [command])
    except ValueError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2

    signal.signal(signal.SIGTERM, _raise_interrupt)
    run, config = trainer.run.path, trainer.config
    print(
        f"run directory {run} (iteration {trainer.checkpoint.iteration} of "
        f"{config.iterations}, {config.nsim} simulations per iteration)",
        file=sys.stderr,
    )
    try:
        trainer.train()
    except ClusterError as error:
        print(f"{PROG}: error: {error}; checkpoint of iteration {trainer.checkpoint.iteration} "
              f"is intact: {PROG} --resume {run}", file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        print(f"interrupted; checkpoint of iteration {trainer.checkpoint.iteration} is intact: "
              f"{PROG} --resume {run}", file=sys.stderr)  # fmt: skip
        print(trainer.split(), file=sys.stderr)
        return 130
    finally:
        trainer.close()
    ck = trainer.checkpoint
    print(trainer.split(), file=sys.stderr)
    print(json.dumps({"run": str(run), "iterations": ck.iteration, "policy": str(run / POLICY),
                      "best_eval_return": ck.best_return, "best_iteration": ck.best_iteration,
                      "sim_seconds": ck.sim_seconds, "wall_seconds": ck.wall_seconds}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
