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
    args = parser.parse_args(argv)
    module = BENCHMARKS[args.benchmark]
    results = module.run()
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(module.table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
