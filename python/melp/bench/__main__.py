"""Command line of the benchmarks: ``python -m melp.bench {slip,rollout,train} [--json]``."""

import argparse
import json
import sys

from melp.bench import rollout, slip, train

BENCHMARKS = {"slip": slip, "rollout": rollout, "train": train}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m melp.bench", description=__doc__)
    parser.add_argument("benchmark", choices=sorted(BENCHMARKS), help="what to measure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="train: also time the Ray backend against the local one")  # fmt: skip
    args = parser.parse_args(argv)
    if args.backend != "local" and args.benchmark != "train":
        parser.error("--backend applies to the train benchmark only")
    module = BENCHMARKS[args.benchmark]
    try:
        results = module.run(backend=args.backend) if args.benchmark == "train" else module.run()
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
