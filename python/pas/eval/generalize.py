"""Generalisation report: policies over crowd sizes, robot visibility and detector faults
(docs/evaluation.md, "Generalisation report").

Usage::

    python -m pas.generalize --method gt-orca --method obs-orca --checkpoint docs/results/pas_vae \\
        --humans 2,3,4,6,8,10,12,15 --episodes 500 --out runs/generalize
    python -m pas.generalize --method obs-orca --checkpoint runs/pas_vae --humans 4,8 \\
        --visible 0,1 --level miss_prob=0.2 --level latency_steps=1 --episodes 200 --out runs/gen

Policies are those of ``pas.faults`` (``--method gt-orca|obs-orca``, or a variant of its robot ORCA
such as ``obs-orca:robot_orca.responsibility=1``; ``--checkpoint DIR|FILE.pt``; each repeatable). A setting is one value of ``--visible`` (``env.scenario.robot_visible``) and one
``--level K=V[,K=V...]`` of ``env.detector`` (default: none, a perfect detector unless
``--config`` / ``--set`` say otherwise); a cell is a policy, a setting and one crowd size of
``--humans`` (``env.scenario.num_humans``). Every cell plays the same test seeds
(``eval.seed_base`` .., ``--episodes``), so the cells of two policies are paired episode by
episode. A checkpoint's own config is its base, less its detector faults: a policy trained on
one crowd, or on a randomised one, is tested on exactly the cell's crowd, visibility and detector.
``--set`` of ``env.scenario.num_humans`` or ``robot_visible`` is refused (the axes set them).

Output in ``--out DIR``: ``generalization.json`` (every cell: rates, 95% Wilson intervals, nav
time, config hash, and the outcome of every seed as one letter, s/c/t, from ``seed_base``; every
paired test; the command and the date), ``generalization.md`` (per setting a table of success % /
collision % by crowd size, then the paired tests) and ``generalization.png`` (success and
collision rate against crowd size, one column per setting, one line per policy). The paired
tests compare ``--reference`` (default: the first checkpoint, else the first policy) with every
other policy in every cell: the difference of the rates, the episodes where only one of the two
succeeded (collided), and the two-sided exact sign test (McNemar) on those. Bad arguments or an
unwritable folder fail before any episode runs.

A ``generalization.json`` already in ``--out`` is reused: a cell of the plan with the same policy,
method, checkpoint (and sha256 of its weights), config hash, seeds, setting and crowd is taken
from it, the others are played (``--fresh``: all), and the JSON is rewritten after every played
cell, so that adding a policy plays only its cells and an interrupted report goes on where it
stopped. An unreadable JSON is refused, not overwritten.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import io
import json
import math
import platform
import shlex
import sys
import textwrap
import time
from pathlib import Path
from typing import Sequence

import pas
from pas.cli import nonneg_int
from pas.config import DetectorConfig, config_hash, load_config
from pas.config.loader import parse_override
from pas.eval.evaluate import (check_writable_dir, load_checkpoint_agent, make_policy,
                               run_evaluation)
from pas.eval.faults import (DETECTOR_KEYS, _level_overrides, _policies, add_cell_arguments,
                             add_policy_arguments, cell_overrides, parse_levels)
from pas.util import PasError, atomic_write_bytes

__all__ = ["parse_humans", "parse_visible", "make_settings", "run_cells", "paired_tests",
           "format_markdown", "plot_rates", "main"]

DEFAULT_HUMANS = "2,3,4,6,8,10,12,15"
LETTERS = {"success": "s", "collision": "c", "timeout": "t"}
# Every detector key at its default, a perfect detector: the base of a checkpoint trained with
# detector faults, so that its cells see the detector of the setting, as every other policy does.
PERFECT_DETECTOR = [f"env.detector.{k}={getattr(DetectorConfig(), k)}" for k in DETECTOR_KEYS]
AXIS_KEYS = ("num_humans", "robot_visible")  # of env.scenario, set by --humans and --visible
# The fields of a cell that must match for a stored cell to be reused (weights_sha256: None for
# a method).
CELL_KEY = ("policy", "method", "checkpoint", "weights_sha256", "config_hash", "seed_base",
            "episodes", "setting", "humans")
STORED_FIELDS = (*(k for k in CELL_KEY if k != "weights_sha256"), "outcomes", "success_rate",
                 "collision_rate", "success_ci", "collision_ci")


def parse_humans(text: str) -> list[int]:
    """``2,4,8`` -> [2, 4, 8]: distinct positive crowd sizes."""
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        out = []
    if not out or min(out) < 1 or len(set(out)) != len(out):
        raise PasError(f"--humans {text!r}: expected distinct positive integers, e.g. 2,4,8")
    return out


def parse_visible(text: str) -> list[str]:
    """``0,0.5,1`` -> the texts: distinct probabilities in [0, 1]."""
    out = [v.strip() for v in text.split(",")]
    try:
        ok = all(0 <= float(v) <= 1 for v in out) and len({float(v) for v in out}) == len(out)
    except ValueError:
        ok = False
    if not ok:
        raise PasError(f"--visible {text!r}: expected distinct probabilities in [0, 1], e.g. 0,1")
    return out


def make_settings(visible: Sequence[str], levels: Sequence[str],
                  perfect: bool = True) -> list[dict]:
    """One setting per (visible, level): its label, values and overrides. robot_visible is set
    only where it is not 0, its default, so that those configs keep their hashes (``_plan`` adds
    it at 0 for a policy whose config has it). ``perfect``: whether the detector without a
    level is a perfect one (not one of ``--config`` / ``--set``), for its label."""
    default = {"label": "perfect detector" if perfect else "detector as configured", "x": 0.0,
               "values": {}}
    levels = parse_levels(None, levels)[1] if levels else [default]
    return [{"label": f"visible={v}, {lv['label']}", "visible": float(v), "level": lv["label"],
             "detector": lv["values"], "overrides": ([f"env.scenario.robot_visible={v}"]
                                                     if float(v) else []) + _level_overrides(lv)}
            for v in visible for lv in levels]


def refuse_axis_overrides(overrides: Sequence[str]) -> None:
    """PasError for a ``--set`` of ``env.scenario.num_humans`` or ``robot_visible``: the
    ``--humans`` and ``--visible`` axes set those in every cell."""
    for text in overrides:
        if "=" not in text:
            continue  # the config loader names the bad override
        env = parse_override(text).get("env")
        scenario = env.get("scenario") if isinstance(env, dict) else None
        for key in AXIS_KEYS:
            if isinstance(scenario, dict) and key in scenario:
                flag = "--humans" if key == "num_humans" else "--visible"
                raise PasError(f"--set {text!r}: env.scenario.{key} is an axis of the report: "
                               f"use {flag} instead")


def _weights_sha256(checkpoint: str) -> str:
    """sha256 of the weights file ``load_agent`` loads for ``checkpoint``."""
    from pas.deploy.export import sha256_file
    from pas.learn.agent import weights_file
    from pas.resources import find_data
    path = find_data(checkpoint)
    return sha256_file(path if path.is_file() else weights_file(path))


def _plan(policies: list[dict], settings: list[dict], humans: list[int], files: Sequence[str],
          overrides: Sequence[str], device: str | None) -> list[tuple]:
    """(policy, agent, setting, humans, config) of every cell; loads every checkpoint and
    resolves every config, so that a bad value fails before any episode. The cell's crowd,
    visibility and detector are exactly the setting's, whatever ranges or faults a checkpoint
    was trained with: its detector is reset to a perfect one under ``--config`` / ``--set``,
    and robot_visible is set at 0 too where the policy's config has it non-zero."""
    jobs = []
    for pol in policies:
        agent = base = None
        if pol["checkpoint"] is not None:
            agent = load_checkpoint_agent(pol["checkpoint"],
                                          device or load_config(files, overrides).train.device)
            base = agent.config
            if base.env.detector != DetectorConfig():
                base = load_config([], PERFECT_DETECTOR, base=base)
            pol = {**pol, "weights_sha256": _weights_sha256(pol["checkpoint"])}
        method = ([] if pol["method"] is None else [f"method={pol['method']}"]) + pol["sets"]
        visible_set = load_config(files, [*overrides, *method],
                                  base=base).env.scenario.robot_visible != 0
        for st in settings:
            at_zero = [f"env.scenario.robot_visible={st['visible']}"] \
                if visible_set and not st["visible"] else []
            for h in humans:
                cfg = load_config(files, [*overrides, *st["overrides"], *at_zero,
                                          f"env.scenario.num_humans={h}", *method], base=base)
                jobs.append((pol, agent, st, h, cfg))
    return jobs


def _finite(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def _wilson(k: int, n: int) -> list[float]:
    from scipy.stats import binomtest
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return [float(ci.low), float(ci.high)]


def _cell_head(pol: dict, st: dict, humans: int, cfg) -> dict:
    """What a cell is before it is played: the fields of ``CELL_KEY`` among them."""
    return {"policy": pol["label"], "method": cfg.method, "checkpoint": pol["checkpoint"],
            "weights_sha256": pol.get("weights_sha256"), "setting": st["label"],
            "visible": st["visible"], "level": st["level"], "humans": humans,
            "episodes": cfg.eval.episodes, "config_hash": config_hash(cfg),
            "seed_base": cfg.eval.seed_base}


def _cell(head: dict, res: dict, rows: list[dict]) -> dict:
    base = head["seed_base"]
    if [r["seed"] for r in rows] != list(range(base, base + len(rows))):
        raise PasError(f"{head['policy']}: the episodes are not the seeds {base}.. in order")
    outcomes = "".join(LETTERS.get(r["outcome"], "?") for r in rows)
    n = len(outcomes)
    return {**head, "episodes": n,
            "success_rate": outcomes.count("s") / n, "collision_rate": outcomes.count("c") / n,
            "timeout_rate": outcomes.count("t") / n,
            "success_ci": _wilson(outcomes.count("s"), n),
            "collision_ci": _wilson(outcomes.count("c"), n),
            "nav_time": _finite(res.get("nav_time")),
            "nav_time_se": _finite(res.get("nav_time_se")), "outcomes": outcomes}


def _key(cell: dict) -> tuple:
    return tuple(cell.get(k) for k in CELL_KEY)


def read_stored_cells(path: Path) -> dict[tuple, dict]:
    """The cells of a ``generalization.json`` by ``CELL_KEY``; PasError naming the file when it
    cannot be read as one (it is left as it is)."""
    try:
        cells = json.loads(path.read_text())["cells"]
        if not isinstance(cells, list):
            raise TypeError("cells is not a list")
        for c in cells:
            missing = [k for k in STORED_FIELDS if k not in c]
            if missing or not isinstance(c["outcomes"], str) \
                    or len(c["outcomes"]) != c["episodes"]:
                raise ValueError(f"a cell without {', '.join(missing) or 'its outcomes'}")
        return {_key(c): c for c in cells}
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise PasError(f"{path}: not a readable generalization report ({type(e).__name__}: "
                       f"{e}); move it away, or pass --fresh to play every cell again and "
                       "overwrite it") from None


def run_cells(jobs: list[tuple], progress: bool = True, stored: dict | None = None,
              save=None) -> tuple[list[dict], int]:
    """(every cell of ``_plan``, in order; how many were reused): a cell of ``stored`` (by
    ``CELL_KEY``) is taken from it, every other is played, and after each ``save`` gets the
    cells known so far (the reused ones included); a progress bar over the cells."""
    from tqdm import tqdm
    heads = [_cell_head(pol, st, h, cfg) for pol, _, st, h, cfg in jobs]
    cells = [(stored or {}).get(_key(head)) for head in heads]  # None: still to play
    reused = sum(c is not None for c in cells)
    with tqdm(total=len(jobs), initial=reused, desc="cells", unit="cell", file=sys.stderr,
              dynamic_ncols=True, disable=not progress) as bar:
        for i, ((pol, agent, st, h, cfg), head) in enumerate(zip(jobs, heads)):
            if cells[i] is not None:
                continue
            bar.set_postfix_str(f"{pol['label']}, {st['label']}, {h} humans")
            rows: list[dict] = []
            res = run_evaluation(cfg, make_policy(cfg.method, cfg, agent), compute_is=False,
                                 progress=False, per_episode=rows)
            cells[i] = _cell(head, res, rows)
            if save is not None:
                save([c for c in cells if c is not None])
            bar.update()
    return cells, reused


def _sign_test(ref: str, other: str, letter: str) -> dict:
    """McNemar's exact test of outcome ``letter`` on two paired outcome strings."""
    from scipy.stats import binomtest
    ref_only = sum(a == letter != b for a, b in zip(ref, other))
    other_only = sum(b == letter != a for a, b in zip(ref, other))
    n = ref_only + other_only
    return {"diff": (ref_only - other_only) / len(ref), "ref_only": ref_only,
            "other_only": other_only, "p": float(binomtest(ref_only, n).pvalue) if n else 1.0}


def paired_tests(cells: list[dict], reference: str) -> tuple[list[dict], list[dict]]:
    """(one test per other policy and cell, one summary per other policy and setting)."""
    by_key = {(c["policy"], c["setting"], c["humans"]): c for c in cells}
    tests = []
    for c in cells:
        if c["policy"] == reference:
            continue
        ref = by_key[(reference, c["setting"], c["humans"])]
        if (ref["seed_base"], ref["episodes"]) != (c["seed_base"], c["episodes"]):
            raise PasError(f"{reference} and {c['policy']} played other seeds: no paired test")
        tests.append({"reference": reference, "policy": c["policy"], "setting": c["setting"],
                      "humans": c["humans"], "episodes": c["episodes"],
                      "success": _sign_test(ref["outcomes"], c["outcomes"], "s"),
                      "collision": _sign_test(ref["outcomes"], c["outcomes"], "c")})
    summary = []
    for pol, setting in dict.fromkeys((t["policy"], t["setting"]) for t in tests):
        mine = [t["success"] for t in tests if (t["policy"], t["setting"]) == (pol, setting)]
        summary.append({"reference": reference, "policy": pol, "setting": setting,
                        "crowd_sizes": len(mine),
                        "at_least_as_good": sum(s["diff"] >= 0 for s in mine),
                        "better_p05": sum(s["diff"] > 0 and s["p"] < 0.05 for s in mine),
                        "worse_p05": sum(s["diff"] < 0 and s["p"] < 0.05 for s in mine)})
    return tests, summary


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def format_markdown(result: dict) -> str:
    cells, humans, ref = result["cells"], result["humans"], result["reference"]
    by_key = {(c["policy"], c["setting"], c["humans"]): c for c in cells}
    lines = [f"# Generalisation report\n\n{result['episodes']} episodes per cell, the test seeds "
             f"{result['seed_base']}..{result['seed_base'] + result['episodes'] - 1} in every "
             "cell; success % / collision % by crowd size (humans).\n"]
    for st in result["settings"]:
        lines += [f"## {st['label']}\n", "| policy | " + " | ".join(map(str, humans)) + " |",
                  "|---|" + "---:|" * len(humans)]
        for pol in result["policies"]:
            row = [by_key[(pol, st["label"], h)] for h in humans]
            lines.append(f"| {pol} | " + " | ".join(
                f"{_pct(c['success_rate'])} / {_pct(c['collision_rate'])}" for c in row) + " |")
        lines.append("")
    if not result["paired_tests"]:
        return "\n".join(lines)
    lines += [f"## Paired tests against {ref}\n",
              f"Δ: {ref} minus the policy [points]; only {ref} / only the policy: the episodes "
              "where just one of the two succeeded (collided); p: two-sided exact sign test "
              "(McNemar) on those episodes.\n",
              "| setting | policy | humans | Δ success | only ref / only policy | p | "
              "Δ collision | only ref / only policy | p |", "|---|---|---:|" + "---:|" * 6]
    for t in result["paired_tests"]:
        s, c = t["success"], t["collision"]
        lines.append(f"| {t['setting']} | {t['policy']} | {t['humans']} | "
                     f"{100 * s['diff']:+.1f} | {s['ref_only']} / {s['other_only']} | "
                     f"{s['p']:.3g} | {100 * c['diff']:+.1f} | {c['ref_only']} / "
                     f"{c['other_only']} | {c['p']:.3g} |")
    lines.append("")
    for s in result["summary"]:
        lines.append(f"- {s['setting']}: {ref} succeeds at least as often as {s['policy']} at "
                     f"{s['at_least_as_good']} of {s['crowd_sizes']} crowd sizes (more often "
                     f"with p < 0.05 at {s['better_p05']}, less often at {s['worse_p05']})")
    return "\n".join(lines) + "\n"


def plot_rates(result: dict) -> bytes:
    """PNG: success (top) and collision rate (bottom) [%] against crowd size, one column per
    setting, one line per policy with its 95% Wilson interval."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    settings, policies, humans = result["settings"], result["policies"], result["humans"]
    fig, axes = plt.subplots(2, len(settings), figsize=(1.5 + 4.5 * len(settings), 7),
                             sharex=True, sharey="row", squeeze=False)
    step = min((b - a for a, b in zip(humans, humans[1:])), default=1)
    for col, st in enumerate(settings):
        for row, key in enumerate(("success", "collision")):
            ax = axes[row, col]
            for i, pol in enumerate(policies):
                mine = sorted((c for c in result["cells"] if c["policy"] == pol
                               and c["setting"] == st["label"]), key=lambda c: c["humans"])
                dx = (i - (len(policies) - 1) / 2) * 0.12 * step  # keeps the bars apart
                y = [100 * c[f"{key}_rate"] for c in mine]
                err = [[v - 100 * c[f"{key}_ci"][0] for v, c in zip(y, mine)],
                       [100 * c[f"{key}_ci"][1] - v for v, c in zip(y, mine)]]
                ax.errorbar([c["humans"] + dx for c in mine], y, yerr=err, marker="o",
                            capsize=3, label=pol)
            ax.set_ylim(-2, 102)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"{key} rate [%]")
            if row == 0:
                ax.set_title("\n".join(textwrap.wrap(st["label"].replace(",", ", "), 40)),
                             fontsize=10)
            else:
                ax.set_xlabel("humans in the crowd")
                ax.set_xticks(humans)
    axes[0, -1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(f"{result['episodes']} episodes per point, the same seeds; bars: 95% Wilson "
                 "intervals", fontsize=10, y=1.06)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m pas.generalize", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_policy_arguments(p)
    p.add_argument("--humans", default=DEFAULT_HUMANS, metavar="N1,N2,...",
                   help=f"crowd sizes, the x axis (default {DEFAULT_HUMANS})")
    p.add_argument("--visible", default="0", metavar="P1,P2,...",
                   help="values of env.scenario.robot_visible (default 0)")
    p.add_argument("--level", action="append", default=[], metavar="K=V[,K=V...]",
                   help="one detector fault level of env.detector values (repeatable; "
                        "default: a perfect detector, unless --config/--set set one)")
    p.add_argument("--reference", metavar="NAME",
                   help="the policy of the paired tests (default: the first checkpoint, else "
                        "the first policy)")
    add_cell_arguments(p)
    p.add_argument("--threads", type=nonneg_int, default=1, metavar="N",
                   help="torch threads for checkpoints (default 1: many small cells run one "
                        "after the other, often beside other work; 0: torch's default)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for generalization.json, generalization.md, generalization.png")
    p.add_argument("--fresh", action="store_true",
                   help="play every cell, ignoring the cells of a generalization.json in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    humans = parse_humans(args.humans)
    visible = parse_visible(args.visible)
    policies = _policies(args.method, args.checkpoint)
    names = [p["label"] for p in policies]
    reference = args.reference or next((p["label"] for p in policies if p["checkpoint"]),
                                       names[0])
    if reference not in names:
        raise PasError(f"--reference {reference!r}: not one of the policies {names}")
    out = Path(args.out)
    check_writable_dir(out)
    refuse_axis_overrides(args.overrides)
    overrides = cell_overrides(args)
    try:
        base = load_config(args.config, overrides)  # a bad file or --set fails before any work
        settings = make_settings(visible, args.level, base.env.detector == DetectorConfig())
        # The same seeds in every cell, whatever a checkpoint's own config says.
        overrides += [f"eval.seed_base={base.eval.seed_base}",
                      f"eval.episodes={base.eval.episodes}"]
        report = out / "generalization.json"
        stored = {} if args.fresh or not report.exists() else read_stored_cells(report)
        if args.checkpoint:
            from pas.learn.agent import configure_torch
            configure_torch(args.threads)
        jobs = _plan(policies, settings, humans, args.config, overrides, args.device)
    except FileNotFoundError as e:
        raise PasError(str(e)) from None
    t0 = time.perf_counter()
    result = {
        "command": "python -m pas.generalize " + shlex.join(argv),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "meta": {"pas_version": pas.__version__, "python": platform.python_version(),
                 "platform": platform.platform()},
        "episodes": base.eval.episodes, "seed_base": base.eval.seed_base, "humans": humans,
        "settings": settings, "policies": names, "reference": reference,
    }

    def save(cells: list[dict], **final) -> None:
        """The report so far (``complete`` false, no tests until every cell is in)."""
        done = {"complete": False, "cells": cells, "paired_tests": [], "summary": [], **final,
                "wall_time_s": time.perf_counter() - t0}
        result.update(done)
        atomic_write_bytes(report, (json.dumps(result, indent=2) + "\n").encode())

    out.mkdir(parents=True, exist_ok=True)
    cells, reused = run_cells(jobs, progress=not args.quiet, stored=stored, save=save)
    tests, summary = paired_tests(cells, reference)
    save(cells, complete=True, reused_cells=reused, paired_tests=tests, summary=summary)
    table = format_markdown(result)
    atomic_write_bytes(out / "generalization.md", table.encode())
    atomic_write_bytes(out / "generalization.png", plot_rates(result))
    print(table + f"\n{len(cells)} cells ({reused} reused from {report.name}, "
          f"{len(cells) - reused} played) in {result['wall_time_s']:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    from pas.cli import run
    run(main, "pas.eval.generalize")
