"""Aggregate a sweep: per row, mean and standard error over seeds of every metric.

    python -m pas.report runs/sweep_quick            # -> report.md, report.csv, rates.png, curves.png

Reads only finished runs (``<row>/seed_<k>/result.json``, written last by pas.sweep): work in
progress is never counted. "Every metric" is every value of the evaluation JSON that has a
per-run standard error (``<key>_se``: the rates, navigation time, path length, swept collisions,
the IS terms); the table gives its mean over the seeds and the standard error of that mean
(sample standard deviation / sqrt(n), "–" with a single seed), the number of seeds and the
training budget of the row (configured steps, steps trained, test episodes). Rows the sweep
planned (``sweep.json``) without a result are listed as missing.

``rates.png``: success and collision rate per row (mean ± SE over seeds, seeds as dots).
``curves.png``: training curves per row from each seed's ``train/progress.csv`` (training success
over the last 100 episodes and validation success against steps).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from pathlib import Path
from typing import Sequence

from pas.config import METHODS
from pas.util import atomic_write_bytes

__all__ = ["load_results", "aggregate", "write_report", "main", "MAIN_METRICS"]

# (key, label, scale, decimals) of the main table; the CSV has every metric.
MAIN_METRICS = (
    ("success_rate", "success [%]", 100, 1),
    ("collision_rate", "collision [%]", 100, 1),
    ("timeout_rate", "timeout [%]", 100, 1),
    ("discomfort_rate", "discomfort [%]", 100, 2),
    ("nav_time", "nav. time [s]", 1, 2),
    ("path_length", "path length [m]", 1, 2),
)
IS_METRICS = ("is_obs_occupied_free", "is_est_occupied_free")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def load_results(sweep_dir: Path) -> dict[str, list[dict]]:
    """{row: [result, ...] sorted by seed} of the finished runs under `sweep_dir`."""
    rows: dict[str, list[dict]] = {}
    for path in sorted(Path(sweep_dir).glob("*/seed_*/result.json")):
        try:
            res = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            print(f"pas.report: skipping {path}: {e}", file=sys.stderr)
            continue
        s = res.setdefault("sweep", {})
        s.setdefault("row", path.parent.parent.name)
        s.setdefault("seed", int(path.parent.name.split("_", 1)[1]))
        s["dir"] = str(path.parent)
        rows.setdefault(s["row"], []).append(res)
    for v in rows.values():
        v.sort(key=lambda r: r["sweep"]["seed"])
    return rows


def _order(names) -> list[str]:
    def key(n):
        return (METHODS.index(n) if n in METHODS else len(METHODS), n)
    return sorted(names, key=key)


def _mean_se(values: list[float]) -> tuple[float, float]:
    vals = [float(v) for v in values if _finite(v)]
    if not vals:
        return math.nan, math.nan
    m = sum(vals) / len(vals)
    if len(vals) < 2:
        return m, math.nan
    var = sum((v - m) ** 2 for v in vals) / (len(vals) - 1)
    return m, math.sqrt(var / len(vals))


def metric_keys(results: list[dict]) -> list[str]:
    """Keys that are a metric in at least one result: numeric with a ``_se`` companion."""
    keys: list[str] = []
    for r in results:
        for k, v in r.items():
            if not k.endswith("_se") and f"{k}_se" in r and (_finite(v) or v is None) \
                    and k not in keys:
                keys.append(k)
    return keys


def _budget(values) -> str:
    vals = sorted({int(v) for v in values})
    return "/".join(str(v) for v in vals) if vals else "–"


def aggregate(rows: dict[str, list[dict]]) -> tuple[list[str], list[dict]]:
    """(metric keys, one dict per row) with means, SEs, seeds and budgets."""
    keys = metric_keys([r for v in rows.values() for r in v])
    table = []
    for name in _order(rows):
        runs = rows[name]
        sw = [r["sweep"] for r in runs]
        rec = {"row": name, "method": runs[0].get("method", sw[0].get("method", name)),
               "seeds": len(runs), "seed_list": " ".join(str(s["seed"]) for s in sw),
               "total_steps": _budget(s.get("total_steps", 0) for s in sw),
               "train_steps": _budget(s.get("train_steps", 0) for s in sw),
               "eval_episodes": _budget(r.get("episodes", 0) for r in runs),
               "attempts": sum(int(s.get("attempts", 1) or 1) for s in sw),
               "train_wall_time_s": _mean_se([s.get("train_wall_time_s") for s in sw
                                              if s.get("learned", True)])[0],
               "run_wall_time_s": _mean_se([s.get("wall_time_s") for s in sw])[0]}
        for k in keys:
            rec[f"{k}_mean"], rec[f"{k}_se"] = _mean_se([r.get(k) for r in runs])
        table.append(rec)
    return keys, table


def _cell(rec: dict, key: str, scale: float, decimals: int) -> str:
    m, se = rec.get(f"{key}_mean", math.nan), rec.get(f"{key}_se", math.nan)
    if not _finite(m):
        return "–"
    text = f"{m * scale:.{decimals}f}"
    return text + (f" ± {se * scale:.{decimals}f}" if _finite(se) else "")


def _invocations(d: Path) -> list[dict]:
    try:
        return [json.loads(x) for x in (d / "invocations.jsonl").read_text().splitlines()
                if x.strip()]
    except (OSError, ValueError):
        return []


def format_markdown(keys: list[str], table: list[dict], plan: dict | None,
                    rows: dict[str, list[dict]], plan_dir: Path | None = None) -> str:
    lines = []
    name = (plan or {}).get("name", "")
    lines.append(f"# Sweep report{': ' + name if name else ''}\n")
    lines.append("Mean ± standard error over seeds (sample std / sqrt(n); a single seed has no "
                 "SE). Rates in %, times in s, lengths in m. *steps* is the configured training "
                 "budget of the row, *trained* the steps each seed actually trained (learned rows; "
                 "the ORCA rows only evaluate), *episodes* the test episodes per seed.\n")
    head = ["row", "seeds", "steps", "trained", "episodes"] + [m[1] for m in MAIN_METRICS]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|")
    for rec in table:
        cells = [rec["row"], str(rec["seeds"]), rec["total_steps"],
                 rec["train_steps"], rec["eval_episodes"]]
        if rec["total_steps"] == "0":
            cells[2] = cells[3] = "–"
        cells += [_cell(rec, *m[:1], *m[2:]) for m in MAIN_METRICS]
        lines.append("| " + " | ".join(cells) + " |")
    other = [k for k in keys if k not in {m[0] for m in MAIN_METRICS}]
    if other:
        lines.append("\nEvery other metric (IS: image similarity, lower is better):\n")
        lines.append("| metric | " + " | ".join(r["row"] for r in table) + " |")
        lines.append("|---|" + "---:|" * len(table))
        for k in other:
            scale, dec = (100, 1) if k.endswith("_rate") else (1, 2)
            label = f"{k} [%]" if scale == 100 else k
            lines.append(f"| {label} | " + " | ".join(_cell(r, k, scale, dec) for r in table)
                         + " |")
    lines.append("\nRuns (seeds, attempts, mean wall time per run):\n")
    lines.append("| row | seeds | attempts | train wall [s] | run wall [s] |")
    lines.append("|---|---|---:|---:|---:|")
    for rec in table:
        tw = rec["train_wall_time_s"]
        lines.append(f"| {rec['row']} | {rec['seed_list']} | {rec['attempts']} | "
                     f"{tw:.0f} | {rec['run_wall_time_s']:.0f} |".replace("nan", "–"))
    inv = _invocations(plan_dir) if plan_dir else []
    if inv:
        lines.append("\nSweep invocations (python -m pas.sweep into this folder):\n")
        lines.append("| started (UTC) | wall [s] | ran | skipped | failed | Ray | CPUs | nodes |")
        lines.append("|---|---:|---:|---:|---:|---|---:|---:|")
        for r in inv:
            lines.append(f"| {r.get('started', '')} | {r.get('wall_time_s', 0):.0f} | "
                         f"{r.get('ran', 0)} | {r.get('skipped', 0)} | "
                         f"{len(r.get('failed') or [])} | {r.get('ray', '–')} | "
                         f"{r.get('cpus', '–')} | {r.get('nodes', '–')} |")
        total = sum(float(r.get("wall_time_s", 0)) for r in inv)
        lines.append(f"\nTotal sweep wall time: {total:.0f} s ({total / 60:.1f} min).")
    if plan:
        planned = {(r["row"], r["seed"]) for r in plan.get("runs", [])}
        have = {(n, r["sweep"]["seed"]) for n, v in rows.items() for r in v}
        missing = sorted(planned - have)
        if missing:
            lines.append("\nPlanned but not finished (no result.json): "
                         + ", ".join(f"{r}/seed_{s}" for r, s in missing) + ".")
        else:
            lines.append(f"\nAll {len(planned)} planned runs finished.")
    return "\n".join(lines) + "\n"


def write_csv(keys: list[str], table: list[dict]) -> bytes:
    fields = ["row", "method", "seeds", "seed_list", "total_steps", "train_steps",
              "eval_episodes", "attempts", "train_wall_time_s", "run_wall_time_s"]
    for k in keys:
        fields += [f"{k}_mean", f"{k}_se"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for rec in table:
        w.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in rec.items()})
    return buf.getvalue().encode()


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return buf.getvalue()


def plot_rates(table: list[dict], rows: dict[str, list[dict]]) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    names = [r["row"] for r in table]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(names) + 2), 3.6))
    w = 0.38
    for off, key, label, color in ((-w / 2, "success_rate", "success", "tab:green"),
                                   (w / 2, "collision_rate", "collision", "tab:red")):
        means = [100 * r.get(f"{key}_mean", math.nan) for r in table]
        ses = [100 * r[f"{key}_se"] if _finite(r.get(f"{key}_se")) else 0 for r in table]
        ax.bar(x + off, means, w, yerr=ses, capsize=3, label=label, color=color, alpha=0.75)
        for i, n in enumerate(names):  # every seed as a dot
            vals = [100 * v[key] for v in rows[n] if _finite(v.get(key))]
            ax.plot([x[i] + off] * len(vals), vals, "k.", ms=3)
    ax.set_xticks(x, [f"{n}\n({r['seeds']} seeds)" for n, r in zip(names, table)], fontsize=8)
    ax.set_ylabel("rate [%] (mean ± SE over seeds)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.grid(axis="y", alpha=0.3)
    data = _png(fig)
    plt.close(fig)
    return data


def _read_progress(path: Path) -> dict[str, list[float]]:
    cols: dict[str, list[float]] = {"global_step": [], "success_rate": [],
                                    "val_success_rate": [], "val_step": []}
    try:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                step = float(row.get("global_step") or "nan")
                if row.get("success_rate"):
                    cols["global_step"].append(step)
                    cols["success_rate"].append(float(row["success_rate"]))
                if row.get("val_success_rate"):
                    cols["val_step"].append(step)
                    cols["val_success_rate"].append(float(row["val_success_rate"]))
    except (OSError, ValueError):
        pass
    return cols


def plot_curves(rows: dict[str, list[dict]]) -> bytes | None:
    curves = {}
    for name in _order(rows):
        per_seed = []
        for r in rows[name]:
            p = Path(r["sweep"]["dir"]) / "train" / "progress.csv"
            if p.is_file():
                per_seed.append((r["sweep"]["seed"], _read_progress(p)))
        if per_seed:
            curves[name] = per_seed
    if not curves:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, per_seed) in enumerate(curves.items()):
        c = colors[i % len(colors)]
        for j, (_seed, cols) in enumerate(per_seed):
            lab = f"{name} ({len(per_seed)} seeds)" if j == 0 else None
            axes[0].plot(cols["global_step"], cols["success_rate"], color=c, lw=1, alpha=0.8,
                         label=lab)
            axes[1].plot(cols["val_step"], cols["val_success_rate"], color=c, lw=1,
                         alpha=0.8, marker=".", ms=4, label=lab)
    axes[0].set_title("training success (last 100 episodes)", fontsize=9)
    axes[1].set_title("validation success", fontsize=9)
    for ax in axes:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=7, loc="best")
    data = _png(fig)
    plt.close(fig)
    return data


def write_report(sweep_dir: str | Path) -> dict:
    """Writes report.md, report.csv, rates.png and curves.png into `sweep_dir`; returns
    {"rows": n, "runs": n, "files": [...]}."""
    d = Path(sweep_dir)
    rows = load_results(d)
    try:
        plan = json.loads((d / "sweep.json").read_text())
    except (OSError, ValueError):
        plan = None
    keys, table = aggregate(rows)
    files = []
    atomic_write_bytes(d / "report.md", format_markdown(keys, table, plan, rows, d).encode())
    atomic_write_bytes(d / "report.csv", write_csv(keys, table))
    files += ["report.md", "report.csv"]
    if table:
        atomic_write_bytes(d / "rates.png", plot_rates(table, rows))
        files.append("rates.png")
        curves = plot_curves(rows)
        if curves is not None:
            atomic_write_bytes(d / "curves.png", curves)
            files.append("curves.png")
    return {"rows": len(table), "runs": sum(len(v) for v in rows.values()), "files": files}


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pas.report", description=__doc__.split("\n")[0])
    p.add_argument("sweep_dir", help="the --out folder of python -m pas.sweep")
    args = p.parse_args(argv)
    d = Path(args.sweep_dir)
    if not d.is_dir():
        print(f"pas.report: {d}: not a folder", file=sys.stderr)
        return 2
    info = write_report(d)
    print((d / "report.md").read_text())
    print(f"pas.report: {info['runs']} finished runs in {info['rows']} rows -> "
          + ", ".join(str(d / f) for f in info["files"]))
    return 0
