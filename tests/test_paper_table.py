"""pas.paper_table on a hand-made sweep folder: medians, means and SEs over seeds, the paired
t-test and sign test episode by episode, the files beside --out, work in progress left out, a
planned row with no finished run listed as not run yet; with --budget, the rows and the paper's
orderings at each budget of synthetic folders, and the committed table regenerated unchanged."""

from __future__ import annotations

import csv
import json
import math
import statistics

import pytest

from pas.eval.paper_table import REFERENCE as REF
from pas.eval.paper_table import build_table, main, sign_test

BASE, N = 1000, 10


def _result(row: str, seed: int, failed: list[int], learned: bool, **extra) -> dict:
    sr = 1 - len(failed) / N
    return {"method": row.replace("-crowdnav", ""), "episodes": N, "seed_base": BASE,
            "success_rate": sr, "success_rate_se": 0.1, "collision_rate": 1 - sr,
            "collision_rate_se": 0.1, "timeout_rate": 0.0, "timeout_rate_se": 0.0,
            "collision_seeds": failed, "timeout_seeds": [], **extra,
            "sweep": {"row": row, "seed": seed, "learned": learned,
                      "total_steps": 3000 if learned else 0,
                      "train_steps": 3072 if learned else 0,
                      "train_wall_time_s": 600.0 * (seed + 1) if learned else 0.0,
                      "wall_time_s": 700.0, "checkpoint": "train/best.pt" if learned else None}}


def _write(root, row, seed, res, orca=None):
    d = root / row / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "result.json").write_text(json.dumps(res))
    if orca is not None:
        (d / "run_config.yaml").write_text(
            f"robot_orca:\n  safety_space: {orca[0]}\n  pref_speed: {orca[1]}\n")


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    # pas-vae fails on 1000 (all seeds), 1001 (seed 0 only), 1002 (seeds 0 and 1)
    fails = {0: [1000, 1001, 1002], 1: [1000, 1002], 2: [1000]}
    for seed, f in fails.items():
        _write(root, REF, seed, _result(REF, seed, f, True, is_est_occupied_free=20.0 + seed,
                                        is_est_occupied_free_se=1.0, occluded_recall=0.5,
                                        occluded_recall_se=0.1))
    # obs-orca (one deterministic run) fails on 1000, 1001, 1003, 1004
    _write(root, "obs-orca", 0, _result("obs-orca", 0, [1000, 1001, 1003, 1004], False),
           orca=(0.15, 2.0))
    _write(root, "obs-orca-crowdnav", 0, _result("obs-orca-crowdnav", 0, [1005], False),
           orca=(0.0, 1.0))
    (root / REF / "seed_3").mkdir()  # work in progress: no result.json
    # pas-vae-detached (an ablation of pas-vae) is planned but has not run
    (root / "sweep.json").write_text(json.dumps({
        "rows": {"pas-vae-detached": {"method": "pas-vae", "seeds": [0]}},
        "runs": [{"row": REF, "seed": s} for s in range(4)] + [
            {"row": "obs-orca", "seed": 0}, {"row": "obs-orca-crowdnav", "seed": 0},
            {"row": "pas-vae-detached", "seed": 0}]}))
    return root


def test_medians_means_and_sign_tests(sweep):
    t = build_table(sweep)
    rows = {r["row"]: r for r in t["rows"]}
    assert REF == "pas-vae"  # the paper's design is the reference
    assert list(rows) == ["obs-orca", "obs-orca-crowdnav", REF, "pas-vae-detached"]
    pv = rows[REF]
    assert pv["seeds"] == [0, 1, 2]
    assert pv["success_rate"]["values"] == pytest.approx([0.7, 0.8, 0.9])
    assert pv["success_rate"]["median"] == pytest.approx(0.8)
    assert pv["success_rate"]["mean"] == pytest.approx(0.8)
    assert pv["success_rate"]["se"] == pytest.approx(0.1 / math.sqrt(3))
    assert pv["is_est_occupied_free"]["median"] == pytest.approx(21.0)
    assert pv["train_minutes"] == pytest.approx([10, 20, 30])
    assert math.isnan(rows["obs-orca"]["success_rate"]["se"])  # one run: no SE
    assert rows["obs-orca"]["settings"].startswith("today's")
    assert rows["obs-orca-crowdnav"]["settings"].startswith("CrowdNav's")
    assert t["missing"] == [f"{REF}/seed_3", "pas-vae-detached/seed_0"]
    assert t["not_run"] == ["pas-vae-detached"] and rows["pas-vae-detached"]["seeds"] == []
    assert rows[REF]["planned_seeds"] == [0, 1, 2, 3]
    assert "pas-vae-detached" not in t["sign_tests"]
    # Episode shares of pas-vae's seeds: 1000: 0, 1001: 2/3, 1002: 1/3, the others 1; obs-orca:
    # 0 on 1000, 1001, 1003 and 1004, else 1. pas-vae is higher on 1001, 1003 and 1004, lower
    # on 1002, level on the other six.
    s = t["sign_tests"]["obs-orca"]
    assert (s["a_better"], s["b_better"], s["ties"]) == (3, 1, 6)
    assert s["seeds"] == [3, 1] and s["p"] is None  # no sign test with 3 seeds against 1
    d = [0, 2 / 3, -2 / 3, 1, 1, 0, 0, 0, 0, 0]
    from scipy.stats import binomtest, ttest_1samp
    assert s["diff"] == pytest.approx(0.2)  # 80% against 60%
    assert s["diff_se"] == pytest.approx(statistics.stdev(d) / math.sqrt(10))
    assert s["t_p"] == pytest.approx(ttest_1samp(d, 0.0).pvalue)
    # one run against one run: the sign test on the episodes where exactly one succeeds
    one = sign_test([_result(REF, 0, [1000, 1001, 1002], True)],
                    [_result("obs-orca", 0, [1000, 1001, 1003, 1004], False)])
    assert (one["a_better"], one["b_better"]) == (2, 1)
    assert one["p"] == pytest.approx(binomtest(2, 3, 0.5).pvalue)


def test_sign_test_refuses_other_episodes():
    from pas.util import PasError
    a = [_result(REF, 0, [], True)]
    b = [dict(_result("obs-orca", 0, [], False), seed_base=2000)]
    with pytest.raises(PasError, match="same episodes"):
        sign_test(a, b)


def test_command_writes_every_file(sweep, tmp_path, capsys):
    out = tmp_path / "docs" / "paper_table.md"
    assert main([str(sweep), "--out", str(out)]) == 0
    md = out.read_text()
    assert f"| {REF} (paper: the PaS latent, encoder trained jointly" in md  # what the row is
    assert "| pas-vae-detached (our ablation: " in md
    assert "| 3 of 4 | 80.0 | 80.0 ± 5.8 |" in md  # seed 3 of the plan has not finished
    assert "| 0 of 1 | not run yet | – |" in md
    assert ("obs-orca (paper: ORCA seeing the humans in O_t; today's robot ORCA: safety 0.15 m, "
            "2.0 m/s)") in md
    assert (f"Not finished yet (2 of 7 planned runs):** {REF}/seed_3, "
            "pas-vae-detached/seed_0") in md
    assert "| obs-orca | 10 | 3 vs 1 | +20.0 ± 16.6 |" in md and "| 3 | 1 | 6 | – |" in md
    with open(out.with_suffix(".csv"), newline="") as fh:
        rows = {r["row"]: r for r in csv.DictReader(fh)}
    assert float(rows[REF]["success_rate_median"]) == pytest.approx(0.8)
    assert rows[REF]["train_minutes_median"] == "20.0"
    assert rows["pas-vae-detached"]["seeds"] == "" and rows["pas-vae-detached"][
        "planned_seeds"] == "0" and rows["pas-vae-detached"]["success_rate_median"] == ""
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["finished_runs"] == 5 and data["sign_tests"]["obs-orca"]["a_better"] == 3
    for name in ("paper_table_success.png",):
        assert (out.parent / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_every_row_of_the_table_sweep_says_what_it_is():
    """Every row of configs/sweeps/table.yaml is labelled as the paper's or an ablation of ours,
    and the reference is the paper's PaS-VAE: its method's preset with no detached encoder and
    no second stream."""
    from pathlib import Path
    from pas.config import read_yaml
    from pas.eval.paper_table import ROW_NOTES
    rows = read_yaml(Path(__file__).parents[1] / "configs" / "sweeps" / "table.yaml")["methods"]
    assert set(rows) == set(ROW_NOTES)
    for name, note in ROW_NOTES.items():
        assert note.startswith(("paper", "our ablation: ")), name
        if note.startswith("our ablation"):
            assert rows[name].get("method", name) != name, name  # beside its method's own row
    assert ROW_NOTES[REF].startswith("paper") and "overrides" not in rows[REF]


def test_empty_folder_is_a_clear_error(tmp_path):
    from pas.util import PasError
    with pytest.raises(PasError, match="no finished run"):
        build_table(tmp_path)


def _budget(root, fails: dict[str, list[int]], seeds=(0, 1, 2), plan=None):
    """A sweep folder of one budget: every learned row in `fails` on `seeds`, failing the same
    episodes on every seed; `plan` ({row: seeds}) its sweep.json."""
    for row, f in fails.items():
        learned = row not in ("obs-orca", "gt-orca")
        for seed in (seeds if learned else (0,)):
            _write(root, row, seed, _result(row, seed, f, learned),
                   orca=None if learned else (0.15, 2.0))
    if plan is not None:
        (root / "sweep.json").write_text(json.dumps({
            "rows": {r: {"method": r, "seeds": s} for r, s in plan.items()},
            "runs": [{"row": r, "seed": k} for r, s in plan.items() for k in s]}))
    return root


def _started(root, row, seed, events=("start",)):
    d = root / row / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "attempts.jsonl").write_text("".join(json.dumps({"event": e}) + "\n" for e in events))


@pytest.fixture
def budgets(tmp_path):
    six = [1000, 1001, 1002, 1003, 1004, 1005]
    # at "small": pas-vae above obs-fe on 6 of 10 episodes, seq-obs-fe started on one seed
    # only, seq-gt-vae started and failed; obs-orca is only here
    small = _budget(tmp_path / "small", {REF: [], "obs-fe": six, "obs-orca": [1000, 1001]},
                    plan={REF: [0, 1, 2], "obs-fe": [0, 1, 2], "seq-obs-fe": [0, 1, 2],
                          "obs-orca": [0]})
    _started(small, "seq-obs-fe", 1)
    _started(small, "seq-gt-vae", 0, ("start", "failed"))
    # at "big": obs-fe above pas-vae, seq-obs-fe level with it, no plan, no ORCA row
    big = _budget(tmp_path / "big", {REF: six, "obs-fe": [], "seq-obs-fe": six})
    _started(big, REF, 3)
    return [("small", small), ("big", big)]


def test_orderings_at_each_budget(budgets):
    from pas.eval.paper_table import build_budgets
    bt = build_budgets(budgets)
    assert [b["label"] for b in bt["budgets"]] == ["small", "big"]
    assert bt["orca_from"] == {"obs-orca": "small"}
    rows = {r["row"]: r for r in bt["rows"]}
    assert list(rows) == ["obs-orca", "obs-fe", "seq-obs-fe", REF]  # seq-gt-vae only failed
    # the ORCA row found only at "small" is the same run at "big"
    assert rows["obs-orca"]["at"]["big"]["success_rate"] == rows["obs-orca"]["at"]["small"][
        "success_rate"] and rows["obs-orca"]["at"]["big"]["seeds"] == [0]
    assert rows["seq-obs-fe"]["at"]["small"]["seeds"] == []
    assert rows["seq-obs-fe"]["at"]["small"]["running_seeds"] == [1]
    assert rows[REF]["at"]["big"]["running_seeds"] == [3]
    assert rows[REF]["at"]["big"]["success_rate"]["median"] == pytest.approx(0.4)
    o = {(x["a"], x["b"]): x["at"] for x in bt["orderings"]}
    fe, seq, oracle, orca = (o[REF, "obs-fe"], o[REF, "seq-obs-fe"], o["seq-gt-vae", REF],
                             o[REF, "obs-orca"])
    assert fe["small"]["verdict"] == "holds" and fe["small"]["diff"] == pytest.approx(0.6)
    assert fe["small"]["t_p"] < 0.05 and fe["small"]["seeds"] == [3, 3]
    assert (fe["small"]["a_better"], fe["small"]["b_better"]) == (6, 0)
    assert fe["small"]["p"] == pytest.approx(2 / 2 ** 6)  # the sign test: 3 seeds against 3
    assert fe["big"]["verdict"] == "reversed" and fe["big"]["diff"] == pytest.approx(-0.6)
    assert seq["small"] == {"verdict": "not run", "missing": ["seq-obs-fe"]}
    assert seq["big"]["verdict"] == "not significant" and seq["big"]["diff"] == 0
    assert oracle["small"]["verdict"] == oracle["big"]["verdict"] == "not run"
    # pas-vae against the one ORCA run of "small", at both budgets (no sign test: 3 against 1)
    assert orca["small"]["seeds"] == orca["big"]["seeds"] == [3, 1]
    assert orca["small"]["diff"] == pytest.approx(0.2) and orca["small"]["p"] is None
    assert orca["small"]["verdict"] == "not significant"
    assert orca["big"]["diff"] == pytest.approx(-0.4)


def test_command_with_budgets(budgets, tmp_path):
    small, big = (str(d) for _, d in budgets)
    alone, both = tmp_path / "alone" / "t.md", tmp_path / "both" / "t.md"
    assert main([small, "--out", str(alone)]) == 0
    assert main([small, "--out", str(both), "--budget", f"small={small}",
                 "--budget", f"big={big}"]) == 0
    md = both.read_text()
    assert md.startswith(alone.read_text())  # the one-budget table, then the section
    assert "\n## At each budget\n" in md and "## At each budget" not in alone.read_text()
    assert "| obs-orca (ORCA, from small) | 1 | 80.0 | 80.0 | 20.0 | 1 | 80.0 | 80.0 | 20.0 |" in md
    assert "| seq-obs-fe | 1 of 3 running | – | – | – | 3 | 40.0 | 40.0 ± 0.0 | 60.0 |" in md
    assert f"| {REF} | 3 | 100.0 | 100.0 ± 0.0 | 0.0 | 3 of 4 (+1 running) |" in md
    assert "| obs-fe | 3 | 40.0 | 40.0 ± 0.0 | 60.0 | 3 | 100.0 | 100.0 ± 0.0 | 0.0 |" in md
    assert (f"| PaS-VAE above OBS-FE | {REF} vs obs-fe | small | 3 vs 3 | +60.0 ± 16.3 |") in md
    assert "| **holds** |" in md and "| **reversed** |" in md
    assert "| **not significant** |" in md
    assert "not run (no finished run of seq-gt-vae) |" in md
    assert "budgets" not in json.loads(alone.with_suffix(".json").read_text())
    data = json.loads(both.with_suffix(".json").read_text())
    assert [b["dir"] for b in data["budgets"]["budgets"]] == [small, big]
    assert data["budgets"]["orderings"][0]["at"]["big"]["verdict"] == "reversed"
    assert alone.with_suffix(".csv").read_bytes() == both.with_suffix(".csv").read_bytes()


@pytest.mark.parametrize("spec, message", [
    ("small", "expected LABEL=DIR"), ("=x", "expected LABEL=DIR"), ("a=", "expected LABEL=DIR"),
    ("a=MISSING", "not a folder"), ("a=EMPTY", "not a sweep folder"),
    ("small=SMALL", "given twice")])
def test_bad_budget_fails_before_writing(budgets, tmp_path, spec, message):
    from pas.util import PasError
    (tmp_path / "empty").mkdir()
    spec = (spec.replace("MISSING", str(tmp_path / "missing"))
            .replace("EMPTY", str(tmp_path / "empty")).replace("SMALL", str(budgets[0][1])))
    out = tmp_path / "out" / "t.md"
    with pytest.raises(PasError, match=message):
        main([str(budgets[0][1]), "--out", str(out), "--budget", f"small={budgets[0][1]}",
              "--budget", spec])
    assert not out.parent.exists()


def test_committed_table_regenerates_byte_for_byte(monkeypatch):
    """docs/results/paper_table.{md,csv,json} are what the command makes of the committed sweep
    folder (no --budget): the section added by --budget leaves the one-budget table as it was."""
    from pathlib import Path
    from pas.eval.paper_table import _clean, format_markdown, write_csv
    root = Path(__file__).parents[1]
    sweep = Path("docs/results/paper_table/sweep")
    if not (root / sweep).is_dir():
        pytest.skip("no committed sweep folder")
    monkeypatch.chdir(root)
    t = build_table(sweep)
    out = Path("docs/results/paper_table.md")
    assert format_markdown(t, out.name) == out.read_text()
    assert write_csv(t) == out.with_suffix(".csv").read_bytes()
    data = {k: v for k, v in t.items() if not k.startswith("_")}
    assert json.dumps(_clean(data), indent=2) + "\n" == out.with_suffix(".json").read_text()
