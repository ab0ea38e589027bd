"""Benchmarks that time the baseline and MELP's code in one run and print ratios.

    python -m melp.bench slip                 # table (or: melp bench slip)
    python -m melp.bench rollout --json       # one JSON object
    python -m melp.bench slip --repeats 15

Rules that matter:

* Every case is repeated, the cases interleaved, and each figure is reported
  as the median and the range (min–max) over the repeats, never the best;
  ratios (speedups, scaling) are taken per repeat and summarised the same
  way. The statistics live in :mod:`melp.bench.timing`, for every benchmark.
* In ``--json`` every timed figure is ``{"median", "min", "max", "n"}``.
* Never use these figures as test assertions: shared machines make timings
  noisy.
"""
