"""Benchmarks: ``python -m melp.bench {slip,rollout,train} [--json] [--repeats N]``."""

import argparse
import json
import sys

from melp.bench import rollout, slip, train
from melp.cli import ArgumentParser

BENCHMARKS = {"slip": slip, "rollout": rollout, "train": train}


def positive_int(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = ArgumentParser(prog="python -m melp.bench", description=__doc__)
    parser.add_argument("benchmark", choices=sorted(BENCHMARKS), help="what to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=None,
        help="interleaved repeats of every case (default: slip 9, rollout 7)",
    )
    args = parser.parse_args(argv)
    module = BENCHMARKS[args.benchmark]
    results = module.run() if args.repeats is None else module.run(repeats=args.repeats)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(module.table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
