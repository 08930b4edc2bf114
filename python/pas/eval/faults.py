"""Evaluate policies under person-detector faults (``env.detector``, docs/evaluation.md).

Usage::

    python -m pas.faults --method gt-orca --method obs-orca --checkpoint runs/pas_vae \\
        --sweep miss_prob=0,0.2,0.4,0.6 --episodes 100 --out runs/faults_miss
    python -m pas.faults --method obs-orca --level latency_steps=1 \\
        --level latency_steps=2,position_noise=0.05 --episodes 50 --out runs/faults_mixed

Every policy (``--method gt-orca|obs-orca``, or a variant of its robot ORCA such as
``--method obs-orca:robot_orca.responsibility=1``; ``--checkpoint DIR|FILE.pt``; each repeatable) plays
the same test seeds at every fault level, so the levels differ only by the faults. A level is a
set of ``env.detector`` values: ``--sweep KEY=V1,V2,...`` gives one level per value of one key
(the plot's x axis is that value), ``--level K=V[,K=V...]`` one level each (x is its position).
Keys are those of ``env.detector`` (``miss_prob``, ``false_positives``, ``position_noise``,
``latency_steps``); ``--config`` / ``--set`` apply to every cell before the level, and a
checkpoint's own config is its base, as in ``pas.evaluate``.

Output in ``--out DIR``: ``faults.json`` (every cell's metrics of SPEC section 5 with standard
errors, the level, the policy, the config hash), ``faults.md`` (one table row per policy and
level) and ``faults.png`` (success and collision rate against the fault level, one line per
policy, ± 1 SE). gt-orca ignores detections, so its rows are a check that the faults leave the
world alone. Bad arguments or an unwritable folder fail before any work.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import io
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Sequence

from pas.cli import nonneg_int, positive_int
from pas.config import Config, DetectorConfig, config_hash, load_config
from pas.eval.evaluate import (check_checkpoint, check_writable_dir, load_checkpoint_agent,
                               make_policy, run_evaluation)
from pas.eval.table import format_value
from pas.sim.orca_policy import ORCA_METHODS
from pas.util import PasError, atomic_write_bytes

__all__ = ["parse_levels", "run_fault_study", "format_markdown", "plot_rates",
           "add_policy_arguments", "add_cell_arguments", "cell_overrides", "main"]

DETECTOR_KEYS = tuple(f.name for f in dataclasses.fields(DetectorConfig))
# Metrics kept per cell (each with its *_se where it has one).
CELL_KEYS = ("episodes", "success_rate", "collision_rate", "timeout_rate", "discomfort_rate",
             "nav_time", "path_length", "swept_collision_rate")
# (key, label, scale, decimals) of the markdown columns.
COLUMNS = (("success_rate", "success [%]", 100, 1), ("collision_rate", "collision [%]", 100, 1),
           ("timeout_rate", "timeout [%]", 100, 1), ("discomfort_rate", "discomfort [%]", 100, 2),
           ("nav_time", "nav time [s]", 1, 2))


def _key(text: str) -> str:
    key = text.strip().removeprefix("env.detector.")
    if key not in DETECTOR_KEYS:
        raise PasError(f"unknown detector key {text!r}: expected one of {', '.join(DETECTOR_KEYS)}")
    return key


def parse_levels(sweep: str | None, levels: Sequence[str]) -> tuple[str | None, list[dict]]:
    """(swept key or None, levels): each level {"label", "x", "values": {key: text}}.

    ``sweep`` is ``KEY=V1,V2,...``; ``levels`` are ``K=V[,K=V...]``; exactly one is given. Values
    stay text: the config loader parses and range-checks them."""
    if (sweep is None) == (not levels):
        raise PasError("give --sweep KEY=V1,V2,... or one or more --level K=V[,K=V...]")
    if sweep is not None:
        key, sep, values = sweep.partition("=")
        key = _key(key)
        texts = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not texts:
            raise PasError(f"--sweep {sweep!r}: expected KEY=V1,V2,...")
        out = []
        for v in texts:
            try:
                x = float(v)
            except ValueError:
                raise PasError(f"--sweep {sweep!r}: {v!r} is not a number") from None
            out.append({"label": f"{key}={v}", "x": x, "values": {key: v}})
        return key, out
    out = []
    for i, text in enumerate(levels):
        values = {}
        for part in (p for p in text.split(",") if p.strip()):
            key, sep, v = part.partition("=")
            if not sep or not v.strip():
                raise PasError(f"--level {text!r}: expected K=V[,K=V...]")
            values[_key(key)] = v.strip()
        if not values:
            raise PasError(f"--level {text!r}: expected K=V[,K=V...]")
        out.append({"label": ",".join(f"{k}={v}" for k, v in values.items()), "x": float(i),
                    "values": values})
    return None, out


def _level_overrides(level: dict) -> list[str]:
    return [f"env.detector.{k}={v}" for k, v in level["values"].items()]


def method_variant(text: str) -> dict:
    """A model-based policy of ``--method``: ``gt-orca`` or ``obs-orca``, or a variant of its robot
    ORCA, ``obs-orca:robot_orca.K=V[,robot_orca.K=V...]`` (labelled by the whole text), e.g.
    ``obs-orca:robot_orca.responsibility=1`` beside the plain baseline in one report."""
    method, _, tail = text.partition(":")
    if method not in ORCA_METHODS:
        raise PasError(f"--method {text!r}: the method must be one of {', '.join(ORCA_METHODS)}")
    sets = [kv.strip() for kv in tail.split(",")] if tail else []
    for kv in sets:
        key, eq, _ = kv.partition("=")
        if not eq or not key.startswith("robot_orca.") or key == "robot_orca.":
            raise PasError(f"--method {text!r}: after the colon, robot_orca.K=V values separated "
                           f"by commas (a variant of the robot's ORCA), got {kv!r}")
    return {"label": text, "method": method, "checkpoint": None, "sets": sets}


def _policies(methods: Sequence[str], checkpoints: Sequence[str]) -> list[dict]:
    out = [method_variant(m) for m in methods]
    for c in checkpoints:
        check_checkpoint(c)
        path = Path(c)
        label = path.name if path.is_dir() else f"{path.parent.name}/{path.stem}"
        out.append({"label": label, "method": None, "checkpoint": c, "sets": []})
    labels = [p["label"] for p in out]
    if not out:
        raise PasError("give at least one --method or --checkpoint")
    if len(set(labels)) != len(labels):
        raise PasError(f"policies need distinct names, got {labels}")
    return out


def _cell_configs(policy: dict, levels: list[dict], files: Sequence[str],
                  overrides: Sequence[str], base: Config | None) -> list[Config]:
    """The resolved config of every level of one policy; fails on any bad value first."""
    extra = ([] if policy["method"] is None else [f"method={policy['method']}"]) + policy["sets"]
    return [load_config(files, list(overrides) + _level_overrides(lv) + extra, base=base)
            for lv in levels]


def run_fault_study(policies: list[dict], levels: list[dict], files: Sequence[str] = (),
                    overrides: Sequence[str] = (), device: str | None = None,
                    progress: bool = True) -> list[dict]:
    """One cell per (policy, level), policies outer: the level, the policy and the metrics."""
    load_config(files, overrides)  # a bad file or --set fails before any checkpoint loads
    plans = []
    for pol in policies:
        agent = None
        if pol["checkpoint"] is not None:
            base = load_config(files, overrides)
            agent = load_checkpoint_agent(pol["checkpoint"], device or base.train.device)
        configs = _cell_configs(pol, levels, files, overrides,
                                None if agent is None else agent.config)
        plans.append((pol, agent, configs))
    cells = []
    for pol, agent, configs in plans:
        for lv, cfg in zip(levels, configs):
            if progress:
                print(f"{pol['label']} at {lv['label']}: {cfg.eval.episodes} episodes",
                      file=sys.stderr, flush=True)
            res = run_evaluation(cfg, make_policy(cfg.method, cfg, agent), compute_is=False,
                                 progress=False)
            metrics = {k: res[k] for k in CELL_KEYS if k in res}
            metrics.update({f"{k}_se": res[f"{k}_se"] for k in CELL_KEYS if f"{k}_se" in res})
            cells.append({"policy": pol["label"], "method": cfg.method,
                          "checkpoint": pol["checkpoint"], "level": lv["label"], "x": lv["x"],
                          "detector": dataclasses.asdict(cfg.env.detector),
                          "config_hash": config_hash(cfg), **metrics})
    return cells


def format_markdown(cells: list[dict], swept: str | None) -> str:
    head = ["policy", swept or "level", *(c[1] for c in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * len(COLUMNS)]
    for c in cells:
        level = c["level"].split("=", 1)[1] if swept else c["level"]
        vals = [format_value(c, k, scale, dec) for k, _, scale, dec in COLUMNS]
        lines.append(f"| {c['policy']} | {level} | " + " | ".join(vals) + " |")
    n = sorted({c["episodes"] for c in cells})
    lines.append("")
    lines.append(f"{'/'.join(map(str, n))} episodes per cell, the same test seeds in every "
                 "cell; mean ± standard error.")
    return "\n".join(lines) + "\n"


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def plot_rates(cells: list[dict], levels: list[dict], swept: str | None) -> bytes:
    """PNG: success and collision rate [%] against the fault level, one line per policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
    policies = list(dict.fromkeys(c["policy"] for c in cells))
    for ax, key, title in ((axes[0], "success_rate", "success rate"),
                           (axes[1], "collision_rate", "collision rate")):
        for name in policies:
            mine = sorted((c for c in cells if c["policy"] == name), key=lambda c: c["x"])
            x = [c["x"] for c in mine]
            y = [100 * c[key] if _finite(c.get(key)) else math.nan for c in mine]
            se = [100 * c.get(f"{key}_se", 0) if _finite(c.get(f"{key}_se")) else 0
                  for c in mine]
            ax.errorbar(x, y, yerr=se, marker="o", capsize=3, label=name)
        ax.set_title(title)
        ax.set_ylabel(f"{title} [%] (± SE)")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        if swept:
            ax.set_xlabel(f"env.detector.{swept}")
        else:
            ax.set_xticks([lv["x"] for lv in levels], [lv["label"] for lv in levels],
                          rotation=30, ha="right", fontsize=7)
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def add_policy_arguments(p: argparse.ArgumentParser) -> None:
    """``--method`` and ``--checkpoint`` (also of pas.generalize): see ``_policies``."""
    p.add_argument("--method", action="append", default=[], metavar="M[:robot_orca.K=V,...]",
                   help="a model-based policy, gt-orca or obs-orca, optionally a variant of its "
                        "robot ORCA, e.g. obs-orca:robot_orca.responsibility=1 (repeatable)")
    p.add_argument("--checkpoint", action="append", default=[], metavar="DIR|FILE.pt",
                   help="a learned policy: run folder or weights file (repeatable)")


def add_cell_arguments(p: argparse.ArgumentParser) -> None:
    """The config of every cell (also of pas.generalize): see ``cell_overrides``."""
    p.add_argument("--config", metavar="F", action="append", default=[],
                   help="YAML overrides for every cell (repeatable)")
    p.add_argument("--set", metavar="K=V", action="append", default=[], dest="overrides",
                   help="one override for every cell (repeatable)")
    p.add_argument("--episodes", type=positive_int, help="episodes per cell (eval.episodes)")
    p.add_argument("--seed-base", type=nonneg_int, help="first test seed (eval.seed_base)")
    p.add_argument("--num-envs", type=positive_int, help="envs stepped together (eval.num_envs)")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), help="for checkpoints")


def cell_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides, then ``--episodes`` / ``--seed-base`` / ``--num-envs``."""
    overrides = list(args.overrides)
    for flag, key in ((args.episodes, "eval.episodes"), (args.seed_base, "eval.seed_base"),
                      (args.num_envs, "eval.num_envs")):
        if flag is not None:
            overrides.append(f"{key}={flag}")
    return overrides


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m pas.faults", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_policy_arguments(p)
    p.add_argument("--sweep", metavar="KEY=V1,V2,...", help="one env.detector key, its values")
    p.add_argument("--level", action="append", default=[], metavar="K=V[,K=V...]",
                   help="one fault level of env.detector values (repeatable)")
    add_cell_arguments(p)
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for faults.json, faults.md, faults.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    swept, levels = parse_levels(args.sweep, args.level)
    policies = _policies(args.method, args.checkpoint)
    out = Path(args.out)
    check_writable_dir(out)
    overrides = cell_overrides(args)
    for pol in policies:  # every ORCA cell's config is valid before any episode runs
        if pol["method"] is not None:
            _cell_configs(pol, levels, args.config, overrides, None)
    t0 = time.perf_counter()
    cells = run_fault_study(policies, levels, args.config, overrides, args.device,
                            progress=not args.quiet)
    result = {
        "swept": f"env.detector.{swept}" if swept else None,
        "levels": levels,
        "policies": [p["label"] for p in policies],
        "cells": cells,
        "wall_time_s": time.perf_counter() - t0,
        "command": "python -m pas.faults " + shlex.join(argv),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    out.mkdir(parents=True, exist_ok=True)
    table = format_markdown(cells, swept)
    atomic_write_bytes(out / "faults.json", (json.dumps(result, indent=2) + "\n").encode())
    atomic_write_bytes(out / "faults.md", table.encode())
    atomic_write_bytes(out / "faults.png", plot_rates(cells, levels, swept))
    print(table + f"\n{len(cells)} cells in {result['wall_time_s']:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    from pas.cli import run
    run(main, "pas.eval.faults")
