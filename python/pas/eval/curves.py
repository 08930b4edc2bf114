"""Validation curves of several training runs side by side, grouped by a label.

    python -m pas.curves --run quick=runs/q_s10/progress.csv --run quick=runs/q_s11/progress.csv \\
        --run quick_fast=runs/qf_s0/progress.csv --out curves.png

Each ``--run LABEL=CSV`` is one run's ``progress.csv``; runs with the same label share a colour,
and the label's median over its runs (at the validation steps they share) is drawn thicker.
``--column`` picks what is plotted (default ``val_success_rate``), against ``global_step``.
"""

from __future__ import annotations

import argparse
import collections
import csv
import io
from pathlib import Path
from typing import Sequence

import numpy as np

from pas.util import PasError, atomic_write_bytes

__all__ = ["read_curve", "plot_groups", "main"]


def read_curve(path: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, values) of the rows of `path` where `column` is set."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        raise PasError(f"{path}: cannot read: {e.strerror or e}") from None
    if rows and column not in rows[0]:
        raise PasError(f"{path}: no column {column!r}")
    pts = [(float(r["global_step"]), float(r[column])) for r in rows if r.get(column)]
    if not pts:
        raise PasError(f"{path}: no value of {column!r}")
    steps, values = (np.asarray(v) for v in zip(*pts))
    return steps, values


def plot_groups(groups: dict[str, list[tuple[np.ndarray, np.ndarray]]], column: str,
                title: str = "") -> bytes:
    """PNG bytes: every run thin, each group's median at its common steps thick."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, (label, curves) in enumerate(groups.items()):
        color = f"C{k}"
        for steps, values in curves:
            ax.plot(steps, values, color=color, lw=0.7, alpha=0.45)
        common = sorted(set.intersection(*(set(s.tolist()) for s, _ in curves)))
        if common:
            med = [np.median([v[np.searchsorted(s, x)] for s, v in curves]) for x in common]
            ax.plot(common, med, color=color, lw=2.2,
                    label=f"{label} (median of {len(curves)})")
    ax.set_xlabel("env steps")
    ax.set_ylabel(column)
    if column.endswith("_rate"):
        ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(title or column)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pas.curves",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--run", action="append", required=True, metavar="LABEL=CSV",
                        help="a run's progress.csv under a group label (repeatable)")
    parser.add_argument("--column", default="val_success_rate", help="progress.csv column")
    parser.add_argument("--title", default="", help="plot title")
    parser.add_argument("--out", required=True, help="PNG file")
    args = parser.parse_args(argv)
    groups: dict[str, list] = collections.defaultdict(list)
    for spec in args.run:
        label, sep, path = spec.partition("=")
        if not sep or not label or not path:
            parser.error(f"--run {spec!r}: expected LABEL=CSV")
        groups[label].append(read_curve(Path(path), args.column))
    atomic_write_bytes(Path(args.out), plot_groups(dict(groups), args.column, args.title))
    print(f"pas.curves: {sum(map(len, groups.values()))} runs in {len(groups)} groups -> "
          f"{args.out}")
    return 0
