"""Benchmarks: ``python -m melp.bench {slip,rollout,train} [--json] [--repeats N]``
(train: ``[--backend ray]`` or ``[--timestep S]``)."""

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
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="train: also time the Ray backend against the local one")  # fmt: skip
    parser.add_argument("--timestep", type=float, default=0.0, metavar="S",
                        help="train: also time trainings on a physics timestep of S s "
                             "(the config key timestep) against the model's")  # fmt: skip
    args = parser.parse_args(argv)
    if args.backend != "local" and args.benchmark != "train":
        parser.error("--backend applies to the train benchmark only")
    if args.timestep and args.benchmark != "train":
        parser.error("--timestep applies to the train benchmark only")
    if args.timestep and args.backend != "local":
        parser.error("--timestep and --backend ray are separate benchmarks")
    module = BENCHMARKS[args.benchmark]
    options = {} if args.repeats is None else {"repeats": args.repeats}
    if args.benchmark == "train":
        options["backend"] = args.backend
        options["timestep"] = args.timestep
    try:
        results = module.run(**options)
    except ValueError as error:  # e.g. melp.cluster.ClusterError: Ray is not installed
        print(f"python -m melp.bench: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(module.table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
