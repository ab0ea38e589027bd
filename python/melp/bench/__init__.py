"""Benchmarks that time the baseline and MELP's code in one run and print ratios.

    python -m melp.bench slip            # table
    python -m melp.bench slip --json     # one JSON object

Never use these figures as test assertions: shared machines make timings
noisy. Each benchmark repeats its measurements and reports the best run
(the ``timeit`` convention).
"""
