"""Training frames/s of several rows of a sweep file, measured in the same minutes:
``python -m pas.sweep --config FILE --bench-training [--rows a,b] [--bench-steps N]
[--rounds R] [--bench-baseline ROW] [--bench-out FILE.json]``.

Every selected learned row, with its own resolved config (its files, the sweep's and the row's
overrides, its first planned seed), is timed once per round by ``pas.learn.timing`` (a short
real training with a random GT-VAE, frames/s over the warm loop). Round r starts at row
r mod n of the selection (in the file's order) and goes round, so that over the rounds every
row is timed at every position and meets the same machine conditions on average: a row always
timed first would always meet a cooler machine or a quieter neighbour. Per row: the frames/s of
every round, their median and the median's ratio to the baseline row's median. The 1-minute
load average before and after each timing, the cpu count and the torch threads are recorded
beside them. ORCA rows do not train and are skipped.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from pas.config import ConfigError, config_from_dict
from pas.experiments.sweep import ORCA_METHODS, SweepError, load_sweep, plan_runs
from pas.learn import timing
from pas.util import atomic_write_bytes

__all__ = ["DEFAULT_BASELINE", "round_orders", "plan_bench", "bench_rows", "format_table",
           "run_from_args"]

DEFAULT_BASELINE = "seq-obs-fe"


def round_orders(rows: list[str], rounds: int) -> list[list[str]]:
    """The timing order of each round: round r starts at row r mod n and goes round."""
    n = len(rows)
    return [rows[r % n:] + rows[:r % n] for r in range(rounds)]


def plan_bench(sweep: dict, rows: list[str] | None, steps: int, rounds: int,
               baseline: str | None = None) -> dict:
    """Checks the arguments and resolves every selected row before any timing: {"rows": {row:
    (method, seed, short-run config)}, "skipped": {row: why}, "baseline": row}."""
    if rounds < 1:
        raise SweepError(f"--rounds: must be >= 1, got {rounds}")
    if steps < 1:
        raise SweepError(f"--bench-steps: must be >= 1, got {steps}")
    # plan_runs writes nothing: the folder only names the runs' (unused) folders
    _, specs = plan_runs(sweep, Path(tempfile.gettempdir()) / "pas_bench_rows", rows)
    learned, skipped = {}, {}
    for s in specs:
        if s["row"] in learned or s["row"] in skipped:
            continue  # the row's first planned seed only
        if not s["learned"]:
            skipped[s["row"]] = f"method {s['method']}: ORCA does not train"
            continue
        cfg = config_from_dict(s["config"])
        threads = None
        if cfg.train.torch_threads == 0:  # as the sweep runs it: its num_cpus threads
            threads = max(1, int(s["resources"]["num_cpus"]))
        learned[s["row"]] = (s["method"], s["seed"], timing.short_run_config(cfg, steps, threads))
    if not learned:
        raise SweepError(f"--bench-training: no learned row selected (skipped: "
                         f"{', '.join(skipped) or 'none'})")
    if baseline is None:
        baseline = DEFAULT_BASELINE if DEFAULT_BASELINE in learned else next(iter(learned))
    elif baseline not in learned:
        raise SweepError(f"--bench-baseline: {baseline} is not a selected learned row "
                         f"({', '.join(learned)})")
    return {"rows": learned, "skipped": skipped, "baseline": baseline}


def _time_one(cfg) -> tuple[dict, float, float]:
    before = os.getloadavg()[0]
    res = timing.timed_training(cfg)
    return res, before, os.getloadavg()[0]


def bench_rows(plan: dict, rounds: int, log=None) -> dict:
    """Times every row of `plan` (``plan_bench``) once per round in the rotated order; a line
    per timing to `log` (default stderr)."""
    import torch

    log = log or sys.stderr

    names = list(plan["rows"])
    orders = round_orders(names, rounds)
    timings = {name: [] for name in names}
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    total, done = rounds * len(names), 0
    for r, order in enumerate(orders):
        for position, name in enumerate(order):
            res, before, after = _time_one(plan["rows"][name][2])
            done += 1
            timings[name].append({
                "round": r, "position": position, "frames_per_s": res["train_frames_per_s"],
                "load_average_1min_before": before, "load_average_1min_after": after,
                "warm_seconds": res["warm_seconds"], "steps": res["steps"],
                "updates": res["updates"], "torch_threads": res["torch_threads"],
                "device": res["device"], "share": res["share"]})
            print(f"pas.sweep: bench [{done}/{total}] round {r + 1}/{rounds} {name}: "
                  f"{res['train_frames_per_s']:.0f} frames/s over {res['steps']} frames, "
                  f"load {before:.2f} -> {after:.2f}", file=log, flush=True)
    base = statistics.median(t["frames_per_s"] for t in timings[plan["baseline"]])
    rows = {}
    for name in names:
        method, seed, cfg = plan["rows"][name]
        fps = [t["frames_per_s"] for t in timings[name]]
        median = statistics.median(fps)
        rows[name] = {"method": method, "seed": seed, "frames_per_s": fps, "median": median,
                      "ratio": median / base,
                      "torch_threads": sorted({t["torch_threads"] for t in timings[name]}),
                      "async_collect": cfg.train.async_collect,
                      "frames_per_update": cfg.ppo.num_envs * cfg.ppo.num_steps,
                      "timings": timings[name]}
    return {"started": started, "wall_time_s": time.perf_counter() - t0, "rounds": rounds,
            "baseline": plan["baseline"], "baseline_median": base, "order": orders,
            "cpus": os.cpu_count(),
            "torch_threads": sorted({t["torch_threads"] for ts in timings.values() for t in ts}),
            "torch_default_threads": torch.get_num_threads(),
            "rows": rows, "skipped": plan["skipped"]}


def format_table(res: dict) -> str:
    head = " ".join(f"{'r' + str(r + 1):>7}" for r in range(res["rounds"]))
    lines = [f"{'row':<24} {'method':<11} {'seed':>4} {head} {'median':>8} "
             f"{'vs ' + res['baseline']:>14} threads"]
    for name, row in res["rows"].items():
        fps = " ".join(f"{v:7.0f}" for v in row["frames_per_s"])
        lines.append(f"{name:<24} {row['method']:<11} {row['seed']:>4} {fps} "
                     f"{row['median']:8.0f} {row['ratio']:14.3f} "
                     f"{','.join(map(str, row['torch_threads']))}")
    loads = [x for row in res["rows"].values() for t in row["timings"]
             for x in (t["load_average_1min_before"], t["load_average_1min_after"])]
    lines.append(f"frames/s of the warm loop; {res['cpus']} cpus, 1-minute load "
                 f"{min(loads):.2f}-{max(loads):.2f}, {res['wall_time_s']:.0f} s")
    lines += [f"skipped {name}: {why}" for name, why in res["skipped"].items()]
    return "\n".join(lines)


def run_from_args(args) -> int:
    """``pas.sweep --bench-training``: the options of ``pas.sweep.parse_args``."""
    try:
        if args.seeds:
            raise SweepError("--seeds: not with --bench-training (it times each row's first "
                             "planned seed; --set seeds=[...] changes the plan)")
        sweep = load_sweep(args.config, args.set)
        if args.gt_vae:
            sweep["gt_vae"] = {"checkpoint": args.gt_vae}
        rows = [r.strip() for r in args.rows.split(",") if r.strip()] if args.rows else None
        plan = plan_bench(sweep, rows, args.bench_steps, args.rounds, args.bench_baseline)
        if args.bench_out:
            Path(args.bench_out).resolve().parent.mkdir(parents=True, exist_ok=True)
    except ConfigError as e:
        print(f"pas.sweep: {e}", file=sys.stderr)
        return 2
    for name, why in plan["skipped"].items():
        print(f"pas.sweep: bench skips {name} ({why})", file=sys.stderr)
    res = bench_rows(plan, args.rounds)
    res = {"sweep": sweep["name"], "source": sweep["source"], "bench_steps": args.bench_steps,
           **res}
    print(format_table(res))
    if args.bench_out:
        atomic_write_bytes(args.bench_out, (json.dumps(res, indent=2) + "\n").encode())
        print(f"pas.sweep: bench -> {args.bench_out}")
    return 0
