"""pas.faults: a tiny real fault study (ORCA baselines and a random learned checkpoint), the
level parsing, and bad input failing before any work."""

from __future__ import annotations

import json

import pytest

from pas.eval.faults import format_markdown, parse_levels
from pas.util import PasError

from test_evaluate import random_checkpoint, run_cli


def test_sweep_and_levels_parse():
    key, levels = parse_levels("env.detector.miss_prob=0, 0.5", [])
    assert key == "miss_prob"
    assert [(lv["x"], lv["values"]) for lv in levels] == [(0.0, {"miss_prob": "0"}),
                                                          (0.5, {"miss_prob": "0.5"})]
    key, levels = parse_levels(None, ["latency_steps=1", "latency_steps=2,position_noise=0.1"])
    assert key is None
    assert [lv["label"] for lv in levels] == ["latency_steps=1",
                                              "latency_steps=2,position_noise=0.1"]
    assert [lv["x"] for lv in levels] == [0.0, 1.0]


@pytest.mark.parametrize("sweep, levels, message", [
    (None, [], "give --sweep"),
    ("miss_prob=0", ["miss_prob=1"], "give --sweep"),
    ("miss_rate=0,1", [], "unknown detector key"),
    ("miss_prob", [], "expected KEY=V1"),
    ("miss_prob=a", [], "not a number"),
    (None, ["latency_steps"], "expected K=V"),
])
def test_bad_levels_are_refused(sweep, levels, message):
    with pytest.raises(PasError, match=message):
        parse_levels(sweep, levels)


def test_markdown_has_a_row_per_cell():
    cells = [{"policy": p, "level": f"miss_prob={x}", "episodes": 3, "success_rate": 0.5,
              "success_rate_se": 0.1} for p in ("a", "b") for x in (0, 1)]
    text = format_markdown(cells, "miss_prob")
    assert "| policy | miss_prob | success [%] |" in text
    assert "| b | 1 | 50.0 ± 10.0 |" in text
    assert len([line for line in text.splitlines() if line.startswith("| a |")]) == 2


def test_cli_tiny_study_writes_json_table_and_plot(tmp_path):
    run = random_checkpoint(tmp_path / "random_pas")
    out = tmp_path / "study"
    r = run_cli("pas.faults", "--method", "gt-orca", "--method", "obs-orca", "--checkpoint",
                str(run), "--sweep", "miss_prob=0,1", "--episodes", "3", "--num-envs", "3",
                "--set", "env.scenario.max_steps=40", "--device", "cpu", "--quiet",
                "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["faults.json", "faults.md", "faults.png"]
    res = json.loads((out / "faults.json").read_text())
    assert res["swept"] == "env.detector.miss_prob"
    assert res["policies"] == ["gt-orca", "obs-orca", "random_pas"]
    cells = {(c["policy"], c["x"]): c for c in res["cells"]}
    assert len(cells) == 6
    for c in cells.values():
        assert c["episodes"] == 3
        assert c["success_rate"] + c["collision_rate"] + c["timeout_rate"] == pytest.approx(1)
        assert c["detector"]["miss_prob"] == c["x"]
    # gt-orca never reads detections: the faults leave its episodes exactly as they were.
    gt0, gt1 = cells[("gt-orca", 0.0)], cells[("gt-orca", 1.0)]
    assert {k: v for k, v in gt0.items() if k.endswith("rate") or k in ("nav_time",
            "path_length")} == {k: v for k, v in gt1.items() if k.endswith("rate") or k in (
            "nav_time", "path_length")}
    assert gt0["config_hash"] != gt1["config_hash"]
    assert cells[("random_pas", 0.0)]["method"] == "pas-vae"
    assert (out / "faults.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = (out / "faults.md").read_text()
    assert "| obs-orca | 1 |" in table and "| random_pas | 0 |" in table
    assert "| policy | miss_prob |" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["--method", "obs-orca", "--sweep", "miss_prob=0,2"], "env.detector.miss_prob"),
    (["--method", "obs-orca"], "give --sweep"),
    (["--sweep", "miss_prob=0"], "at least one --method"),
    (["--method", "obs-orca", "--method", "obs-orca", "--sweep", "miss_prob=0"], "distinct"),
    (["--checkpoint", "/nonexistent/run", "--sweep", "miss_prob=0"], "not a run folder"),
])
def test_bad_arguments_fail_before_any_work(tmp_path, args, message):
    out = tmp_path / "study"
    r = run_cli("pas.faults", *args, "--episodes", "2", "--out", str(out))
    assert r.returncode != 0 and message in r.stderr, r.stderr
    assert not out.exists()


def test_module_runs_as_pas_eval_faults(tmp_path):
    r = run_cli("pas.eval.faults", "--method", "gt-orca", "--level", "latency_steps=1",
                "--episodes", "2", "--num-envs", "2", "--quiet", "--out", str(tmp_path / "s"))
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "s" / "faults.json").read_text())["swept"] is None
