"""Markdown table of evaluation results, several runs side by side.

Usage::

    python -m pas.table docs/results/gt_orca.json docs/results/obs_orca.json --out table.md

Rows are the metrics of SPEC section 5 (rates in %, times in s, lengths in m, each "mean ± SE"),
swept collisions and the image similarity (IS, lower is better) of the raw observation grid and,
where present, of the decoded estimate. Columns are the result files, named by their method (or
``--names``). A metric that no result has is left out; a missing or undefined value shows "–".

``--paired`` adds, for the first result against each other one, a paired comparison on the same
test seeds: the episodes that fail (collision or timeout) for only one of the two, and the
two-sided sign test on those (exact binomial, scipy).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["ROWS", "format_value", "format_table", "main"]

# (key, label, scale, decimals): value shown = result[key] * scale.
ROWS: tuple[tuple[str, str, float, int], ...] = (
    ("episodes", "episodes", 1, 0),
    ("success_rate", "success rate [%]", 100, 1),
    ("collision_rate", "collision rate [%]", 100, 1),
    ("wall_collision_rate", "  of them with a wall [%]", 100, 1),
    ("timeout_rate", "timeout rate [%]", 100, 1),
    ("discomfort_rate", "discomfort rate [%]", 100, 2),
    ("nav_time", "navigation time [s]", 1, 2),
    ("path_length", "path length [m]", 1, 2),
    ("swept_collision_rate", "swept collision rate [%]", 100, 1),
    ("swept_only_rate", "swept-only collision rate [%]", 100, 1),
    ("is_obs_occupied_free", "IS O_t: occupied + free", 1, 2),
    ("is_obs_occupied", "IS O_t: occupied", 1, 2),
    ("is_obs_free", "IS O_t: free", 1, 2),
    ("is_obs_occluded", "IS O_t: occluded (vs unobserved)", 1, 2),
    ("is_obs_total_upstream", "IS O_t: total (upstream)", 1, 2),
    ("is_est_occupied_free", "IS estimate: occupied + free", 1, 2),
    ("is_est_occupied", "IS estimate: occupied", 1, 2),
    ("is_est_free", "IS estimate: free", 1, 2),
    ("is_est_occluded", "IS estimate: occluded (vs unobserved)", 1, 2),
    ("is_est_total_upstream", "IS estimate: total (upstream)", 1, 2),
    ("wall_time_s", "wall time [s]", 1, 1),
    ("cpu_time_s", "CPU time [s]", 1, 1),
)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def format_value(result: dict, key: str, scale: float = 1.0, decimals: int = 2) -> str:
    """"mean ± se" of ``result[key]`` (and ``result[key + '_se']`` when present), or "–"."""
    v = result.get(key)
    if not _finite(v):
        return "–"
    text = f"{v * scale:.{decimals}f}"
    se = result.get(f"{key}_se")
    if _finite(se):
        text += f" ± {se * scale:.{decimals}f}"
    return text


def format_table(results: Sequence[dict], names: Sequence[str] | None = None) -> str:
    """A markdown table: one column per result, one row per metric that some result has."""
    if names is None:
        names = [_name(r) for r in results]
    if len(names) != len(results):
        raise ValueError(f"names should have {len(results)} entries, got {len(names)}")
    lines = ["| metric | " + " | ".join(names) + " |",
             "|---|" + "---:|" * len(results)]
    for key, label, scale, dec in ROWS:
        if not any(key in r for r in results):
            continue
        cells = [format_value(r, key, scale, dec) for r in results]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _failed_seeds(result: dict) -> set[int]:
    return set(result.get("collision_seeds", [])) | set(result.get("timeout_seeds", []))


def paired_comparison(a: dict, b: dict) -> dict:
    """Success of `a` and `b` on the same test seeds, episode by episode: how many fail for `a`
    only, for `b` only, for both, and the two-sided sign-test p-value of the discordant ones."""
    for r in (a, b):
        if "collision_seeds" not in r or "episodes" not in r:
            raise ValueError(f"{_name(r)}: no per-episode seeds in the result (collision_seeds)")
    if (a.get("seed_base"), a["episodes"]) != (b.get("seed_base"), b["episodes"]):
        raise ValueError(f"{_name(a)} and {_name(b)} were evaluated on different seeds "
                         f"({a.get('seed_base')}+{a['episodes']} vs "
                         f"{b.get('seed_base')}+{b['episodes']}): no paired comparison")
    fa, fb = _failed_seeds(a), _failed_seeds(b)
    only_a, only_b = len(fa - fb), len(fb - fa)
    from scipy.stats import binomtest
    n = only_a + only_b
    p = binomtest(only_b, n, 0.5).pvalue if n else 1.0
    return {"episodes": int(a["episodes"]), "fail_only_a": only_a, "fail_only_b": only_b,
            "fail_both": len(fa & fb), "sign_test_p": float(p)}


def format_paired(results: Sequence[dict], names: Sequence[str]) -> str:
    lines = ["| paired on the same seeds | fails only for the first | fails only for the other "
             "| fails for both | sign test p |", "|---|---:|---:|---:|---:|"]
    for r, name in zip(results[1:], names[1:]):
        c = paired_comparison(results[0], r)
        lines.append(f"| {names[0]} vs {name} | {c['fail_only_a']} | {c['fail_only_b']} | "
                     f"{c['fail_both']} | {c['sign_test_p']:.3g} |")
    return "\n".join(lines)


def _name(result: dict) -> str:
    name = str(result.get("method", "?"))
    if result.get("checkpoint"):
        name += f" ({Path(result['checkpoint']).name})"
    return name


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pas.table",
                                description="Markdown table of pas.evaluate result JSONs.")
    p.add_argument("results", nargs="+", metavar="RESULT.json")
    p.add_argument("--names", help="comma-separated column names (default: the methods)")
    p.add_argument("--out", metavar="FILE.md", help="write the table there too")
    p.add_argument("--paired", action="store_true", help="add the paired comparison of the "
                   "first result with each other one (same seeds: discordant episodes, sign test)")
    args = p.parse_args(argv)
    results = []
    for path in args.results:
        try:
            data = json.loads(Path(path).read_text())
        except OSError as e:
            p.error(f"{path}: cannot read: {e.strerror}")
        except json.JSONDecodeError as e:
            p.error(f"{path}: not valid JSON: {e}")
        if not isinstance(data, dict):
            p.error(f"{path}: expected a JSON object of results")
        results.append(data)
    names = args.names.split(",") if args.names else None
    if names is not None and len(names) != len(results):
        p.error(f"--names should have {len(results)} entries, got {len(names)}")
    table = format_table(results, names)
    if args.paired:
        if len(results) < 2:
            p.error("--paired needs at least two results")
        try:
            table += "\n\n" + format_paired(results, names or [_name(r) for r in results])
        except ValueError as e:
            p.error(str(e))
    if args.out:
        from pas.util import atomic_write_bytes
        atomic_write_bytes(args.out, (table + "\n").encode())
    print(table)
    return 0
