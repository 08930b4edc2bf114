"""The paper's comparison table from a sweep of ``configs/sweeps/table.yaml``.

    python -m pas.paper_table docs/results/paper_table/sweep --out docs/results/paper_table.md

Reads the finished runs of the sweep folder (``<row>/seed_<k>/result.json``; work in progress is
never counted) and writes, beside ``--out``:

``paper_table.md``
    per row the median and the mean ± standard error over seeds (sample std / sqrt(n)) of
    success, collision and timeout rate, discomfort, navigation time and path length; the image
    similarity (IS) of the raw O_t and of the decoded estimate, the occluded-person recall and
    the estimate's false-occupied area (docs/evaluation.md); the training time per run; the
    per-seed values; and the paired tests of the paper's PaS-VAE (``REFERENCE``) against every
    other row. Every row is labelled as one of the paper's or an ablation of ours
    (``ROW_NOTES``); a row of the sweep's plan (``sweep.json``) with no finished run is listed
    as not run yet.
``paper_table.csv`` / ``paper_table.json``
    the same numbers, per row (CSV) and per row and seed (JSON).
``paper_table_success.png``
    success per row, every seed as a dot, the median as a bar.
``paper_table_curves.png``
    validation success against env steps, every seed of every learned row.

The same sweep at several budgets (``--budget LABEL=DIR``, repeatable, the first folder usually
among them)::

    python -m pas.paper_table docs/results/paper_table/sweep --out docs/results/paper_table.md \
        --budget 3e6=docs/results/paper_table/sweep \
        --budget 15e6=docs/results/paper_table/sweep_15e6

appends to the markdown, after the table of the first folder, the section "At each budget":
per row and budget the finished seeds, the median and mean ± SE of success and the median
collision rate, and the paper's orderings (``ORDERINGS``: PaS-VAE above OBS-FE and above
Seq-OBS-FE, the oracle Seq-GT-VAE above PaS-VAE, PaS-VAE above obs-orca), each tested at each
budget on that budget's runs alone by the paired tests below, with the verdict *holds* (A above
B, t-test p < 0.05), *reversed* (B above A, p < 0.05), *not significant*, or *not run* (a row
with no finished run there; *not comparable* where the two were tested on other episodes). A learned row counts at a budget its folder's finished runs only; a
row with none shows *k of n running* while seeds of it are started and neither finished nor
failed (``attempts.jsonl``), else *not run*. The ORCA rows do not learn: deterministic, the same
at every budget, each is taken from the first folder that has it. The JSON has the same under
``budgets``; the CSV and the PNGs stay those of the first folder. Without ``--budget`` the files
are exactly the one-folder table. A ``--budget`` that is not ``LABEL=DIR``, names no sweep
folder, or repeats a label is refused before anything is written.

The paired tests, row A against row B on the same test seeds: for every test episode, the share
of A's seeds that succeed on it and the share of B's, and their difference d. The mean of d over
the episodes is the difference of the two rows' mean success rates; the paired t-test (two-sided,
on d over the independent episodes) asks whether it is zero, whatever the two rows' numbers of
seeds. The episodes where d is not zero are also counted for A (d > 0) or B, and the two-sided
sign test (exact binomial, p = 0.5) is taken on those counts, but only where the two rows have
as many seeds: with 3 seeds against one deterministic run, a row that succeeds as often scores
"lower" on every episode where one of its seeds fails and the run does not, so the sign of d is
not even under the null and the sign test would find differences that are not there. With one
run per row it is the usual paired sign test on the episodes where exactly one of the two
succeeds.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Sequence

from pas.config import METHODS, read_yaml
from pas.eval.report import _finite, _mean_se, _png, load_results, plot_curves
from pas.eval.table import _failed_seeds
from pas.sim.orca_policy import ORCA_METHODS
from pas.util import PasError, atomic_write_bytes

__all__ = ["row_summary", "sign_test", "build_table", "build_budgets", "parse_budgets",
           "write_table", "main"]

# The row every other one is tested against: the paper's PaS-VAE (one stream, the encoder
# trained jointly by the RL, PaS and KL losses; docs/results/paper_table/README.md).
REFERENCE = "pas-vae"
# What every row is: the paper's rows, and the ablations of ours that stand beside them (never in
# their place). The ORCA rows' labels also say their robot ORCA settings (_orca_settings).
ROW_NOTES = {
    "gt-orca": "paper: ORCA seeing every human",
    "obs-orca": "paper: ORCA seeing the humans in O_t",
    "gt-orca-crowdnav": "paper: ORCA seeing every human",
    "obs-orca-crowdnav": "paper: ORCA seeing the humans in O_t",
    "obs-fe": "paper: CNN on O_t",
    "gt-fe": "paper: CNN on G_t",
    "seq-obs-fe": "paper: CNN on the O_t stack",
    "seq-gt-fe": "paper: CNN on the G_t stack",
    "pas-vae": "paper: the PaS latent, encoder trained jointly by RL + PaS + KL",
    "pas-vae-detached": "our ablation: the PaS latent, encoder trained by PaS + KL only",
    "pas-vae-two-stream": "our ablation: the detached PaS latent + the policy's own CNN",
    "seq-gt-vae": "paper, the oracle: the PaS-VAE on the G_t stack, trained jointly",
    "seq-gt-vae-two-stream": ("our ablation: the detached latent of the G_t stack + the "
                              "policy's own CNN"),
}

# (key, label, scale, decimals)
OUTCOMES = (("success_rate", "success [%]", 100, 1),
            ("collision_rate", "collision [%]", 100, 1),
            ("timeout_rate", "timeout [%]", 100, 1))
OTHERS = (("discomfort_rate", "discomfort [%]", 100, 2),
          ("nav_time", "nav. time [s]", 1, 2),
          ("path_length", "path length [m]", 1, 2))
OCCLUSION = (("is_obs_occupied_free", "IS O_t occ.+free", 1, 1),
             ("is_est_occupied_free", "IS estimate occ.+free", 1, 1),
             ("is_est_occupied", "IS est. occupied", 1, 1),
             ("is_est_free", "IS est. free", 1, 2),
             ("occluded_recall", "occluded-person recall [%]", 100, 1),
             ("occluded_humans_per_frame", "occluded humans / frame", 1, 2),
             ("est_false_occupied_m2", "false-occupied area [m²]", 1, 2))
METRICS = OUTCOMES + OTHERS + OCCLUSION


def _orca_settings(run_dir: Path) -> str:
    """Which robot ORCA an ORCA row used, from its run_config.yaml."""
    try:
        ro = read_yaml(run_dir / "run_config.yaml").get("robot_orca", {})
    except Exception:  # noqa: BLE001 - a missing config only loses the label
        return ""
    space, speed = ro.get("safety_space"), ro.get("pref_speed")
    if space == 0.0 and speed == 1.0:
        return "CrowdNav's robot ORCA: safety 0 m, 1 m/s"
    return f"today's robot ORCA: safety {space} m, {speed} m/s"


def row_summary(name: str, runs: list[dict]) -> dict:
    """Median, mean and SE over seeds of every metric of one row, and its seeds' values."""
    sw = [r["sweep"] for r in runs]
    learned = bool(sw[0].get("learned", True))
    rec = {"row": name, "method": runs[0].get("method", sw[0].get("method", name)),
           "learned": learned, "seeds": [s["seed"] for s in sw],
           "total_steps": sorted({int(s.get("total_steps", 0) or 0) for s in sw}),
           "train_steps": sorted({int(s.get("train_steps", 0) or 0) for s in sw}),
           "episodes": sorted({int(r.get("episodes", 0) or 0) for r in runs}),
           "settings": "" if learned else _orca_settings(Path(sw[0]["dir"]))}
    for key, *_ in METRICS:
        vals = [r.get(key) for r in runs]
        finite = [float(v) for v in vals if _finite(v)]
        rec[key] = {"values": [float(v) if _finite(v) else None for v in vals],
                    "median": statistics.median(finite) if finite else math.nan,
                    "mean": _mean_se(finite)[0], "se": _mean_se(finite)[1]}
    train = [float(s.get("train_wall_time_s") or 0) for s in sw] if learned else []
    run = [float(s.get("wall_time_s") or 0) for s in sw]
    rec["train_minutes"] = [t / 60 for t in train]
    rec["run_minutes"] = [t / 60 for t in run]
    rec["checkpoints"] = [_tested_checkpoint(s) for s in sw]
    return rec


def _tested_checkpoint(sw: dict) -> str | None:
    """The checkpoint a learned run was tested with: the selection's winner (its step) when the
    run was selected, else the file."""
    try:
        sel = json.loads((Path(sw["dir"]) / "train" / "selection.json").read_text())
        return f"step {int(sel['winner']['global_step']):,} (selected)"
    except (OSError, ValueError, KeyError, TypeError):
        return sw.get("checkpoint")


def _successes(result: dict) -> dict[int, bool]:
    if "collision_seeds" not in result or "seed_base" not in result:
        raise PasError(f"{result.get('sweep', {}).get('dir', '?')}: no per-episode seeds in "
                       f"the result (collision_seeds, seed_base)")
    failed = _failed_seeds(result)
    base, n = int(result["seed_base"]), int(result["episodes"])
    return {s: s not in failed for s in range(base, base + n)}


def sign_test(a_runs: list[dict], b_runs: list[dict]) -> dict:
    """Paired t-test and sign test of two rows on the same test episodes (module docstring)."""
    from scipy.stats import binomtest, ttest_1samp
    a = [_successes(r) for r in a_runs]
    b = [_successes(r) for r in b_runs]
    seeds = set(a[0])
    if any(set(x) != seeds for x in a + b):
        raise PasError("the two rows were not tested on the same episodes: no paired test")
    d = [sum(x[s] for x in a) / len(a) - sum(x[s] for x in b) / len(b) for s in sorted(seeds)]
    better, worse = sum(v > 0 for v in d), sum(v < 0 for v in d)
    n = better + worse
    p = (binomtest(better, n, 0.5).pvalue if n else 1.0) if len(a) == len(b) else None
    mean = statistics.fmean(d)
    se = statistics.stdev(d) / math.sqrt(len(d)) if len(d) > 1 else math.nan
    if se > 0:
        t_p = float(ttest_1samp(d, 0.0).pvalue)
    else:  # every episode the same difference: none (p = 1) or a certain one (p = 0)
        t_p = 0.0 if any(d) else 1.0
    return {"episodes": len(seeds), "seeds": [len(a), len(b)], "diff": mean, "diff_se": se,
            "t_p": t_p, "a_better": better, "b_better": worse, "ties": len(seeds) - n,
            "p": None if p is None else float(p)}


def build_table(sweep_dir: Path) -> dict:
    """Everything the files are written from (also the JSON)."""
    rows = load_results(sweep_dir)
    if not rows:
        raise PasError(f"{sweep_dir}: no finished run (no <row>/seed_<k>/result.json)")
    try:
        plan = json.loads((sweep_dir / "sweep.json").read_text())
    except (OSError, ValueError):
        plan = {}
    planned = _planned(plan, rows)
    methods = {n: r.get("method", n) for n, r in plan.get("rows", {}).items()}
    order = _table_order(rows, [n for n in planned if n not in rows], methods)
    summaries = [row_summary(n, rows[n]) if n in rows else
                 _not_run(n, methods.get(n, n), planned[n]) for n in order]
    for rec in summaries:
        rec["planned_seeds"] = planned.get(rec["row"], rec["seeds"])
    tests = {}
    if REFERENCE in rows:
        for n in order:
            if n != REFERENCE and n in rows:
                tests[n] = sign_test(rows[REFERENCE], rows[n])
    runs = {(n, s) for n, seeds in planned.items() for s in seeds}
    have = {(n, r["sweep"]["seed"]) for n, v in rows.items() for r in v}
    return {"sweep_dir": str(sweep_dir), "rows": summaries, "sign_tests": tests,
            "missing": [f"{r}/seed_{s}" for r, s in sorted(runs - have)],
            "not_run": [r["row"] for r in summaries if not r["seeds"]],
            "planned_runs": len(runs), "finished_runs": len(have), "_results": rows}


def _planned(plan: dict, rows: dict[str, list[dict]]) -> dict[str, list[int]]:
    """{row: planned seeds} from the sweep's plan (sweep.json), and every finished row."""
    out: dict[str, list[int]] = {}
    for r in plan.get("runs", []):
        out.setdefault(r["row"], []).append(int(r["seed"]))
    for n, v in rows.items():
        out.setdefault(n, [r["sweep"]["seed"] for r in v])
    return {n: sorted(set(s)) for n, s in out.items()}


def _not_run(name: str, method: str, seeds: list[int]) -> dict:
    """A planned row with no finished run: every metric NaN, no seed."""
    nan = {"values": [], "median": math.nan, "mean": math.nan, "se": math.nan}
    return {"row": name, "method": method, "learned": method not in ORCA_METHODS,
            "seeds": [], "total_steps": [], "train_steps": [], "episodes": [], "settings": "",
            **{key: dict(nan) for key, *_ in METRICS},
            "train_minutes": [], "run_minutes": [], "checkpoints": []}


def _table_order(rows: dict[str, list[dict]], not_run: Sequence[str] = (),
                 methods: dict[str, str] | None = None) -> list[str]:
    """The paper's row order (METHODS); a variant (gt-orca-crowdnav, pas-vae-detached) right
    after its method's own row. `not_run` rows take their method from `methods`."""
    def key(name):
        if name in rows:
            r = rows[name][0]
            method = r.get("sweep", {}).get("method") or r.get("method", name)
        else:
            method = (methods or {}).get(name, name)
        return (METHODS.index(method) if method in METHODS else len(METHODS), name != method,
                name)
    return sorted([*rows, *not_run], key=key)


def _fmt(v: float, scale: float, dec: int) -> str:
    return f"{v * scale:.{dec}f}" if _finite(v) else "–"


def _median_mean(m: dict, scale: float, dec: int) -> tuple[str, str]:
    mean = _fmt(m["mean"], scale, dec)
    if _finite(m["se"]):
        mean += f" ± {m['se'] * scale:.{dec}f}"
    return _fmt(m["median"], scale, dec), mean


def _label(rec: dict) -> str:
    note = "; ".join(n for n in (ROW_NOTES.get(rec["row"], ""), rec["settings"]) if n)
    return rec["row"] + (f" ({note})" if note else "")


def _seed_count(rec: dict) -> str:
    """'3', or '1 of 3' while some of the planned seeds have not finished."""
    n, planned = len(rec["seeds"]), len(rec.get("planned_seeds", rec["seeds"]))
    return str(n) if n >= planned else f"{n} of {planned}"


def format_markdown(t: dict, out_name: str) -> str:
    L = []
    rows = t["rows"]
    steps = sorted({s for r in rows if r["learned"] for s in r["train_steps"]})
    eps = sorted({e for r in rows for e in r["episodes"]})
    L.append("# The paper's table: every row at one budget\n")
    L.append("Made by `python -m pas.paper_table docs/results/paper_table/sweep --out "
             f"docs/results/{out_name}` from the sweep of `configs/sweeps/table.yaml` "
             "(`python -m pas.sweep --config configs/sweeps/table.yaml --out "
             "docs/results/paper_table/sweep --num-cpus 2`; the commands and the choices are in "
             "`docs/results/paper_table/README.md`).\n")
    L.append(f"Learned rows: {', '.join(f'{s:,}' for s in steps) or '–'} env steps per run; "
             f"every run tested on {', '.join(map(str, eps))} test episodes (seeds 1000 on). "
             "Median and mean ± standard error over seeds (sample std / sqrt(n); a single "
             "run has no SE). The ORCA rows are deterministic: one run each.\n")
    L.append("Every row is one of the paper's (*paper*) or an ablation of ours (*our "
             "ablation*), which stands beside the paper's row it varies, never in its place; "
             f"the paired tests are against the paper's PaS-VAE ({REFERENCE}).\n")
    if t["missing"]:
        L.append(f"**Not finished yet ({len(t['missing'])} of {t['planned_runs']} planned "
                 f"runs):** {', '.join(t['missing'])}.\n")
    head = ["row", "seeds"]
    for _, label, *_ in OUTCOMES:
        head += [f"{label} median", f"{label} mean ± SE"]
    L.append("| " + " | ".join(head) + " |")
    L.append("|" + "|".join(["---", "---:"] + ["---:"] * (len(head) - 2)) + "|")
    for r in rows:
        cells = [_label(r), _seed_count(r)]
        if not r["seeds"]:
            cells += ["not run yet"] + ["–"] * (2 * len(OUTCOMES) - 1)
        else:
            for key, _, sc, dec in OUTCOMES:
                cells += list(_median_mean(r[key], sc, dec))
        L.append("| " + " | ".join(cells) + " |")
    L.append("\nThe other episode metrics (mean ± SE over seeds; navigation time and path length "
             "over successful episodes) and the training time per run:\n")
    head = ["row"] + [label for _, label, *_ in OTHERS] + ["training [min] per run"]
    L.append("| " + " | ".join(head) + " |")
    L.append("|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|")
    for r in rows:
        if not r["seeds"]:
            continue
        cells = [r["row"]] + [_median_mean(r[k], sc, dec)[1] for k, _, sc, dec in OTHERS]
        cells.append(", ".join(f"{m:.0f}" for m in r["train_minutes"]) or "–")
        L.append("| " + " | ".join(cells) + " |")
    occ = [r for r in rows if any(_finite(v) for v in r["is_est_occupied_free"]["values"])]
    L.append("\n## Occlusion inference\n")
    L.append("Image similarity (IS, lower is better; a term is 2 (H + W), 200 on the 50 x 50 "
             "grid, when exactly one of the two maps has no cell of its class) of the raw observation O_t and of the decoded estimate against G_t on every "
             "5th step of the test episodes; the occluded-person recall: of the humans in G_t "
             "that O_t does not show, the share the estimate marks occupied, and the estimate's "
             "occupied area that is free in G_t (definitions: `docs/evaluation.md`). Mean ± SE "
             "over seeds.\n")
    if occ:
        head = ["row"] + [label for _, label, *_ in OCCLUSION]
        L.append("| " + " | ".join(head) + " |")
        L.append("|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|")
        for r in occ:
            L.append("| " + " | ".join([r["row"]] + [_median_mean(r[k], sc, dec)[1]
                                                     for k, _, sc, dec in OCCLUSION]) + " |")
    else:
        L.append("No row with a decoded estimate has finished yet.")
    if t["sign_tests"]:
        L.append(f"\n## Paired tests: {REFERENCE} (the paper's PaS-VAE) against every other "
                 "row\n")
        L.append("On each test episode, the share of each row's seeds that succeed, and d, "
                 f"{REFERENCE}'s share minus the other's. *difference*: the mean of d (the "
                 "difference of the mean success rates) ± its SE over the episodes, with the "
                 "two-sided paired t-test on d. *better* / *worse*: the episodes where d > 0 / "
                 "d < 0, with the two-sided exact sign test on those counts where both rows have "
                 "as many seeds (with unequal numbers the sign of d is not even under the null: "
                 "a row as good as a single run scores lower wherever one of its seeds fails "
                 "alone).\n")
        L.append(f"| {REFERENCE} vs | episodes | seeds | difference [points] | t-test p | "
                 "better | worse | ties | sign test p |")
        L.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for n, s in t["sign_tests"].items():
            sp = "–" if s["p"] is None else f"{s['p']:.3g}"
            L.append(f"| {n} | {s['episodes']} | {s['seeds'][0]} vs {s['seeds'][1]} | "
                     f"{100 * s['diff']:+.1f} ± {100 * s['diff_se']:.1f} | {s['t_p']:.3g} | "
                     f"{s['a_better']} | {s['b_better']} | {s['ties']} | {sp} |")
    L.append("\n## Every seed\n")
    head = ["row", "seed"] + [label for _, label, *_ in OUTCOMES + OTHERS] + [
        "IS estimate occ.+free", "recall [%]", "checkpoint", "training [min]"]
    L.append("| " + " | ".join(head) + " |")
    L.append("|" + "|".join(["---", "---:"] + ["---:"] * (len(head) - 2)) + "|")
    for r in rows:
        for i, seed in enumerate(r["seeds"]):
            cells = [r["row"], str(seed)]
            for k, _, sc, dec in OUTCOMES + OTHERS:
                cells.append(_fmt(r[k]["values"][i] if r[k]["values"][i] is not None
                                  else math.nan, sc, dec))
            for k, sc, dec in (("is_est_occupied_free", 1, 1), ("occluded_recall", 100, 1)):
                v = r[k]["values"][i]
                cells.append(_fmt(v if v is not None else math.nan, sc, dec))
            cells.append(str(r["checkpoints"][i] or "–"))
            cells.append(f"{r['train_minutes'][i]:.0f}" if r["learned"] else "–")
            L.append("| " + " | ".join(cells) + " |")
    L.append(f"\n`{Path(out_name).stem}_success.png`: success per row, every seed a dot, the "
             f"median a bar. `{Path(out_name).stem}_curves.png`: validation success (100 "
             "episodes) against env steps, every seed of every learned row.")
    return "\n".join(L) + "\n"


# The paper's orderings of the rows in test success, each "A above B", checked at every budget
# of the "At each budget" section (--budget).
ORDERINGS = ((REFERENCE, "obs-fe", "PaS-VAE above OBS-FE"),
             (REFERENCE, "seq-obs-fe", "PaS-VAE above Seq-OBS-FE"),
             ("seq-gt-vae", REFERENCE, "the oracle Seq-GT-VAE above PaS-VAE"),
             (REFERENCE, "obs-orca", "PaS-VAE above ORCA on O_t"))
ALPHA = 0.05  # the paired t-test's level for "holds" and "reversed"


def parse_budgets(specs: Sequence[str]) -> list[tuple[str, Path]]:
    """[(label, folder)] of ``--budget LABEL=DIR``; a PasError for a bad form, a folder that is
    not a sweep folder, or a label given twice."""
    out: list[tuple[str, Path]] = []
    for spec in specs:
        label, sep, folder = (x.strip() for x in spec.partition("="))
        if not sep or not label or not folder:
            raise PasError(f"--budget {spec!r}: expected LABEL=DIR, e.g. "
                           "--budget 15e6=docs/results/paper_table/sweep_15e6")
        if any(label == have for have, _ in out):
            raise PasError(f"--budget {spec!r}: the label {label!r} is given twice")
        d = Path(folder)
        if not d.is_dir():
            raise PasError(f"--budget {spec!r}: {folder}: not a folder")
        if not (d / "sweep.json").is_file() and not any(d.glob("*/seed_*")):
            raise PasError(f"--budget {spec!r}: {folder}: not a sweep folder (no sweep.json, "
                           "no <row>/seed_<k>/)")
        out.append((label, d))
    return out


def _last_event(path: Path) -> str | None:
    """The last event of a run's attempts.jsonl (start, failed, done), None without one."""
    event = None
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return None
    for line in lines:
        try:
            event = json.loads(line).get("event", event)
        except (ValueError, AttributeError):
            continue
    return event


def _budget_runs(folder: Path) -> dict:
    """One budget's folder: its finished runs, the plan's seeds and methods per row, and the
    seeds started and neither finished nor failed (attempts.jsonl), per row."""
    rows = load_results(folder)
    try:
        plan = json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError):
        plan = {}
    running: dict[str, list[int]] = {}
    for d in folder.glob("*/seed_*"):
        seed = d.name.split("_", 1)[1]
        if (d.is_dir() and seed.isdigit() and not (d / "result.json").is_file()
                and _last_event(d / "attempts.jsonl") == "start"):
            running.setdefault(d.parent.name, []).append(int(seed))
    methods = {n: r.get("method", n) for n, r in plan.get("rows", {}).items()}
    for n, v in rows.items():
        methods.setdefault(n, v[0]["sweep"].get("method") or v[0].get("method", n))
    return {"rows": rows, "planned": _planned(plan, rows), "methods": methods,
            "running": {n: sorted(s) for n, s in running.items()},
            "total_steps": (plan.get("budget") or {}).get("total_steps")}


def _verdict(s: dict) -> str:
    if s["t_p"] < ALPHA and s["diff"] > 0:
        return "holds"
    if s["t_p"] < ALPHA and s["diff"] < 0:
        return "reversed"
    return "not significant"


def build_budgets(budgets: Sequence[tuple[str, Path]]) -> dict:
    """The rows' success and collisions and the paper's orderings (ORDERINGS) at every budget
    (the JSON's ``budgets``). A learned row is counted at a budget from that budget's folder
    only; an ORCA row, deterministic, from the first folder that has it, at every budget."""
    loaded = {label: _budget_runs(Path(d)) for label, d in budgets}
    methods: dict[str, str] = {}
    for b in loaded.values():
        for n, m in b["methods"].items():
            methods.setdefault(n, m)
    orca_from: dict[str, str] = {}
    for label, b in loaded.items():
        for n in b["rows"]:
            if methods[n] in ORCA_METHODS:
                orca_from.setdefault(n, label)
    learned = {n for b in loaded.values() for n in [*b["rows"], *b["running"]]
               if methods.get(n, n) not in ORCA_METHODS}

    def runs(n: str, label: str) -> list[dict]:
        return loaded[orca_from.get(n, label)]["rows"].get(n, [])

    rows = []
    for n in _table_order({}, [*orca_from, *learned], methods):
        rec = {"row": n, "method": methods.get(n, n), "learned": n not in orca_from,
               "orca_from": orca_from.get(n), "settings": "", "at": {}}
        for label in loaded:
            here = loaded[orca_from.get(n, label)]
            at = {"seeds": [], "running_seeds": here["running"].get(n, [])}
            if runs(n, label):
                s = row_summary(n, runs(n, label))
                rec["settings"] = s["settings"]
                at.update(seeds=s["seeds"], success_rate=s["success_rate"],
                          collision_rate=s["collision_rate"])
            at["planned_seeds"] = sorted({*here["planned"].get(n, []), *at["seeds"],
                                          *at["running_seeds"]})
            rec["at"][label] = at
        rows.append(rec)
    orderings = []
    for a, b, claim in ORDERINGS:
        rec = {"a": a, "b": b, "claim": claim, "at": {}}
        for label in loaded:
            missing = [n for n in (a, b) if not runs(n, label)]
            if missing:
                rec["at"][label] = {"verdict": "not run", "missing": missing}
                continue
            try:
                s = sign_test(runs(a, label), runs(b, label))
            except PasError as e:
                rec["at"][label] = {"verdict": "not comparable", "reason": str(e)}
                continue
            rec["at"][label] = {**s, "verdict": _verdict(s)}
        orderings.append(rec)
    return {"budgets": [{"label": label, "dir": str(d), "total_steps": loaded[label][
                "total_steps"]} for label, d in budgets],
            "orca_from": orca_from, "rows": rows, "orderings": orderings}


def _budget_seeds(at: dict) -> str:
    """'3', '1 of 3', '1 of 3 (+1 running)', '2 of 3 running' or 'not run'."""
    n, running, planned = len(at["seeds"]), len(at["running_seeds"]), len(at["planned_seeds"])
    if not n:
        return f"{running} of {planned} running" if running else "not run"
    text = str(n) if n >= planned else f"{n} of {planned}"
    return text + (f" (+{running} running)" if running else "")


def format_budgets(bt: dict) -> str:
    """The markdown section "At each budget" (build_budgets)."""
    labels = [b["label"] for b in bt["budgets"]]
    L = ["\n## At each budget\n"]
    L.append("The table's sweep at several budgets of env steps per learned run, each from its "
             "own folder (`--budget LABEL=DIR` of `python -m pas.paper_table`): " + ", ".join(
                 f"{b['label']} (`{b['dir']}`" + (f", {b['total_steps']:,} steps" if isinstance(
                     b["total_steps"], int) else "") + ")" for b in bt["budgets"]) +
             ". A learned row at a budget counts that folder's finished runs only. The ORCA rows "
             "do not learn: deterministic, the same at every budget, each is taken from the "
             "first folder that has it (" + (", ".join(
                 f"{n}: {lab}" for n, lab in bt["orca_from"].items()) or "none found") + ").\n")
    L.append("*seeds*: the finished seeds (*1 of 3* while seeds of that folder's plan have not "
             "finished; *running*: seeds started and neither finished nor failed; *not run*: "
             "no run of the row in that folder). Success and collision [%]: the median and the "
             "mean ± SE over seeds.\n")
    head = ["row"] + [f"{lab} {c}" for lab in labels for c in (
        "seeds", "success median", "success mean ± SE", "collision median")]
    L.append("| " + " | ".join(head) + " |")
    L.append("|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|")
    for r in bt["rows"]:
        cells = [r["row"] + ("" if r["learned"] else f" (ORCA, from {r['orca_from']})")]
        for lab in labels:
            at = r["at"][lab]
            cells.append(_budget_seeds(at))
            if at["seeds"]:
                cells += [*_median_mean(at["success_rate"], 100, 1),
                          _fmt(at["collision_rate"]["median"], 100, 1)]
            else:
                cells += ["–"] * 3
        L.append("| " + " | ".join(cells) + " |")
    L.append("\n### The paper's orderings at each budget\n")
    L.append("Each claim, row A above row B in test success, tested at each budget on that "
             "budget's runs alone (an ORCA row from where it is), as the paired tests above: "
             "*A − B*: the difference of the mean success rates ± its SE over the test "
             "episodes, with the two-sided paired t-test; *better* / *worse* / *ties*: the "
             "episodes where A's share of seeds that succeed is above / below / level with "
             "B's, with the sign test where both rows have as many seeds. *holds*: A above B "
             f"with p < {ALPHA}; *reversed*: B above A with p < {ALPHA}; *not significant*; "
             "*not run*: a row has no finished run at that budget.\n")
    L.append("| claim | A vs B | budget | seeds | A − B [points] | t-test p | better | worse | "
             "ties | sign test p | verdict |")
    L.append("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for o in bt["orderings"]:
        for lab in labels:
            s = o["at"][lab]
            cells = [o["claim"], f"{o['a']} vs {o['b']}", lab]
            if "t_p" not in s:
                why = (f"no finished run of {' and '.join(s['missing'])}" if "missing" in s
                       else s.get("reason", ""))
                cells += ["–"] * 7 + [f"{s['verdict']} ({why})"]
            else:
                sp = "–" if s["p"] is None else f"{s['p']:.3g}"
                cells += [f"{s['seeds'][0]} vs {s['seeds'][1]}",
                          f"{100 * s['diff']:+.1f} ± {100 * s['diff_se']:.1f}", f"{s['t_p']:.3g}",
                          str(s["a_better"]), str(s["b_better"]), str(s["ties"]), sp,
                          f"**{s['verdict']}**"]
            L.append("| " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def write_csv(t: dict) -> bytes:
    fields = ["row", "method", "settings", "seeds", "planned_seeds", "total_steps", "episodes"]
    for key, *_ in METRICS:
        fields += [f"{key}_median", f"{key}_mean", f"{key}_se"]
    fields += ["train_minutes_median"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, lineterminator="\n")
    w.writeheader()
    for r in t["rows"]:
        rec = {"row": r["row"], "method": r["method"], "settings": r["settings"],
               "seeds": " ".join(map(str, r["seeds"])),
               "planned_seeds": " ".join(map(str, r["planned_seeds"])),
               "total_steps": "/".join(map(str, r["total_steps"])),
               "episodes": "/".join(map(str, r["episodes"])),
               "train_minutes_median": (f"{statistics.median(r['train_minutes']):.1f}"
                                        if r["train_minutes"] else "")}
        for key, *_ in METRICS:
            for part in ("median", "mean", "se"):
                v = r[key][part]
                rec[f"{key}_{part}"] = repr(float(v)) if _finite(v) else ""
        w.writerow(rec)
    return buf.getvalue().encode()


def plot_success(t: dict) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = t["rows"]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(rows) + 2), 3.8))
    for i, r in enumerate(rows):
        vals = [100 * v for v in r["success_rate"]["values"] if v is not None]
        color = "tab:blue" if r["learned"] else "tab:gray"
        if not vals:
            ax.text(i, 2, "not run", rotation=90, ha="center", va="bottom", fontsize=8,
                    color="0.4")
            continue
        ax.bar(i, 100 * r["success_rate"]["median"], 0.6, color=color, alpha=0.35)
        ax.plot([i] * len(vals), vals, "o", color=color, ms=5, mec="k", mew=0.5)
    ax.set_xticks(range(len(rows)), [r["row"].replace("-crowdnav", "\n(CrowdNav)")
                                     for r in rows], fontsize=8, rotation=30, ha="right")
    ax.set_ylabel("test success [%]\n(bar: median, dots: seeds)")
    ax.set_ylim(0, 102)
    ax.grid(axis="y", alpha=0.3)
    data = _png(fig)
    plt.close(fig)
    return data


def write_table(sweep_dir: str | Path, out: str | Path,
                budgets: Sequence[tuple[str, Path]] = ()) -> list[Path]:
    """The files of the table of `sweep_dir` beside `out`; with `budgets` ([(label, folder)]),
    the markdown ends with the section "At each budget" and the JSON has its ``budgets``."""
    sweep_dir, out = Path(sweep_dir), Path(out)
    t = build_table(sweep_dir)
    bt = build_budgets(budgets) if budgets else None
    out.parent.mkdir(parents=True, exist_ok=True)
    stem = out.with_suffix("")
    files = [out, stem.with_suffix(".csv"), stem.with_suffix(".json"),
             Path(f"{stem}_success.png")]
    md = format_markdown(t, out.name) + (format_budgets(bt) if bt else "")
    atomic_write_bytes(files[0], md.encode())
    atomic_write_bytes(files[1], write_csv(t))
    data = {k: v for k, v in t.items() if not k.startswith("_")}
    if bt:
        data["budgets"] = bt
    atomic_write_bytes(files[2], (json.dumps(_clean(data), indent=2) + "\n").encode())
    atomic_write_bytes(files[3], plot_success(t))
    learned = {n: v for n, v in t["_results"].items() if v[0]["sweep"].get("learned", True)}
    curves = plot_curves(learned) if learned else None
    if curves is not None:
        files.append(Path(f"{stem}_curves.png"))
        atomic_write_bytes(files[-1], curves)
    return files


def _clean(v):
    """NaN -> None, recursively (strict JSON)."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pas.paper_table",
                                description=__doc__.split("\n")[0])
    p.add_argument("sweep_dir", help="the --out folder of the table sweep")
    p.add_argument("--out", required=True, metavar="FILE.md",
                   help="the markdown table; the CSV, JSON and PNGs go beside it")
    p.add_argument("--budget", action="append", default=[], metavar="LABEL=DIR",
                   help="a sweep folder of the same sweep at another budget (repeatable; "
                        "usually SWEEP_DIR among them): the markdown ends with the rows and "
                        "the paper's orderings at each budget, the JSON has them as 'budgets'")
    args = p.parse_args(argv)
    if not Path(args.sweep_dir).is_dir():
        raise PasError(f"{args.sweep_dir}: not a folder")
    budgets = parse_budgets(args.budget)
    files = write_table(args.sweep_dir, args.out, budgets)
    print(Path(args.out).read_text())
    print("pas.paper_table: wrote " + ", ".join(map(str, files)), file=sys.stderr)
    return 0
