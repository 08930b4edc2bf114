"""How often, and for how long, training runs collapse, read from their progress.csv.

    python bench/collapses.py docs/results/quick_1h/{s0,kn_s0,gm_s0}/progress.csv

A validation counts as collapsed when its success rate is at most `--low` (default 0.15) after
the first `--skip` env steps (default 100k; every run starts there). Printed per run: the
validations after `--skip`, how many are collapsed, how many of those are pacing (timeouts of
at least `--pacing`, default 0.3, the mode in which the robot waits at the crowd's edge), the
longest stretch of consecutive collapsed validations (first and last step) and the last step
read. The runs' own folders say how they were made; this only reads what they logged.
"""

from __future__ import annotations

import argparse
import csv
from itertools import groupby
from pathlib import Path


def validations(path: Path) -> list[tuple[int, float, float]]:
    """(global step, validation success, validation timeouts) of every validated update."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "val_success_rate" not in rows[0]:
        raise SystemExit(f"{path}: not a pas.train progress.csv (no val_success_rate column)")
    return [(int(r["global_step"]), float(r["val_success_rate"]), float(r["val_timeout_rate"]))
            for r in rows if r["val_success_rate"] != ""]


def longest_stretch(flags: list[bool]) -> tuple[int, int]:
    """(start, length) of the longest run of True in flags; (0, 0) when there is none."""
    best, start = (0, 0), 0
    for flag, group in groupby(flags):
        length = len(list(group))
        if flag and length > best[1]:
            best = (start, length)
        start += length
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("progress", nargs="+", type=Path, help="progress.csv files of pas.train runs")
    ap.add_argument("--low", type=float, default=0.15, help="collapsed: success <= this")
    ap.add_argument("--pacing", type=float, default=0.3, help="pacing: timeouts >= this")
    ap.add_argument("--skip", type=int, default=100_000, help="ignore validations before this step")
    args = ap.parse_args()

    print("| run | validations | collapsed | of which pacing | longest collapsed stretch | last step |")
    print("|---|---:|---:|---:|---|---:|")
    for path in args.progress:
        vals = [v for v in validations(path) if v[0] > args.skip]
        if not vals:
            raise SystemExit(f"{path}: no validation after step {args.skip}")
        low = [s <= args.low for _, s, _ in vals]
        pacing = sum(1 for (_, s, t) in vals if s <= args.low and t >= args.pacing)
        start, length = longest_stretch(low)
        stretch = (f"{length} ({vals[start][0]:,}-{vals[start + length - 1][0]:,})"
                   if length else "0")
        name = path.parent.name or str(path)
        print(f"| `{name}` | {len(vals)} | {sum(low)} | {pacing} | {stretch} | {vals[-1][0]:,} |")


if __name__ == "__main__":
    main()
