"""The learning curve of a run, as a PNG, from its ``progress.csv``.

    python -m melp.train.curve runs/a                 # writes runs/a/learning_curve.png
    python -m melp.train.curve runs/a --out curve.png

    from melp.train.curve import plot_learning_curve
    plot_learning_curve("runs/a/progress.csv", "curve.png")

Rules that matter:

* Needs ``matplotlib`` (``pip install matplotlib``), imported only here; it
  draws with the non-interactive ``Agg`` backend (headless).
* Top: mean and max return of the perturbed policies, evaluation return of
  the current policy and its best so far, against the iteration and the
  simulated hours; bottom: mean episode length and falls.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from melp.train.checkpoint import PROGRESS

CURVE = "learning_curve.png"


def read_progress(path: str | Path) -> dict[str, list[float]]:
    """The columns of a ``progress.csv`` as lists of floats (ValueError if unreadable)."""
    path = Path(path)
    try:
        with path.open() as f:
            rows = list(csv.DictReader(f))
    except OSError as error:
        raise ValueError(f"cannot read {str(path)!r}: {error.strerror}") from None
    if not rows:
        raise ValueError(f"{str(path)!r} has no iteration yet")
    try:
        return {key: [float(r[key]) for r in rows] for key in rows[0]}
    except (TypeError, ValueError):
        raise ValueError(f"{str(path)!r} is not a melp.train progress file") from None


def plot_learning_curve(progress: str | Path, out: str | Path, title: str = "") -> Path:
    """Draws the curve of ``progress`` (a progress.csv) into the PNG ``out``."""
    try:
        import matplotlib
    except ImportError:
        raise ValueError("plotting needs matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = read_progress(progress)
    it = p["iteration"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})  # fmt: skip
    top.plot(it, p["mean_return"], label="perturbed, mean", color="tab:blue", alpha=0.6)
    top.plot(it, p["max_return"], label="perturbed, max", color="tab:blue", lw=0.6, ls=":")
    top.plot(it, p["eval_return"], label="current policy (evaluation)", color="tab:orange")
    top.plot(it, p["best_eval_return"], label="best evaluation so far", color="tab:red", ls="--")
    top.set_ylabel("episode return (eq. 13)")
    top.legend(fontsize=8, loc="lower right")
    top.grid(alpha=0.3)
    hours = p["sim_seconds_total"][-1] / 3600.0
    top.set_title(title or f"{len(it)} iterations, {hours:.2f} simulated hours")
    bottom.plot(it, p["mean_length_s"], color="tab:green", label="mean episode length (s)")
    bottom.set_ylabel("episode length (s)")
    twin = bottom.twinx()
    twin.plot(it, p["falls"], color="tab:gray", lw=0.8, label="falls")
    twin.set_ylabel("falls per iteration")
    bottom.set_xlabel("ARS iteration")
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m melp.train.curve",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run", help="a run directory (or its progress.csv)")
    parser.add_argument("--out", help=f"PNG to write (default: RUN/{CURVE})")
    parser.add_argument("--title", default="", help="plot title")
    args = parser.parse_args(argv)
    run = Path(args.run)
    progress = run / PROGRESS if run.is_dir() else run
    out = Path(args.out) if args.out else progress.with_name(CURVE)
    try:
        print(plot_learning_curve(progress, out, args.title))
    except ValueError as error:
        print(f"python -m melp.train.curve: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
