"""pas.generalize: tiny real reports (ORCA baselines, a detector level, robot visibility, a random
learned checkpoint), the paired tests recomputed from the per-seed outcomes, and bad arguments
failing before any output."""

from __future__ import annotations

import dataclasses
import json

import pytest
from scipy.stats import binomtest

from pas.config import ScenarioConfig, config_hash, load_config
from pas.eval.generalize import main, parse_humans, parse_visible
from pas.util import PasError

from test_evaluate import random_checkpoint, run_cli

FILES = ["generalization.json", "generalization.md", "generalization.png"]


def report(out, *args: str) -> dict:
    assert main([*args, "--quiet", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == FILES
    assert (out / "generalization.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return json.loads((out / "generalization.json").read_text())


def recount(ref: str, other: str, letter: str) -> tuple[int, int]:
    return (sum(a == letter and b != letter for a, b in zip(ref, other)),
            sum(b == letter and a != letter for a, b in zip(ref, other)))


def check_cells_and_tests(res: dict) -> None:
    """Every cell's numbers agree with its outcome string; every paired test with the two."""
    cells = {(c["policy"], c["setting"], c["humans"]): c for c in res["cells"]}
    assert len(cells) == len(res["cells"]) == \
        len(res["policies"]) * len(res["settings"]) * len(res["humans"])
    for c in cells.values():
        n = c["episodes"]
        assert n == res["episodes"] and len(c["outcomes"]) == n and set(c["outcomes"]) <= set("sct")
        assert c["seed_base"] == res["seed_base"]
        for key, letter in (("success", "s"), ("collision", "c")):
            rate = c[f"{key}_rate"]
            assert 0 <= rate <= 1 and rate == c["outcomes"].count(letter) / n
            lo, hi = c[f"{key}_ci"]
            assert 0 <= lo <= rate <= hi <= 1 and hi - lo > 0.1  # n is small: wide intervals
        assert c["timeout_rate"] == pytest.approx(1 - c["success_rate"] - c["collision_rate"])
    others = [p for p in res["policies"] if p != res["reference"]]
    assert len(res["paired_tests"]) == len(others) * len(res["settings"]) * len(res["humans"])
    for t in res["paired_tests"]:
        ref = cells[(res["reference"], t["setting"], t["humans"])]["outcomes"]
        other = cells[(t["policy"], t["setting"], t["humans"])]["outcomes"]
        for key, letter in (("success", "s"), ("collision", "c")):
            a, b = recount(ref, other, letter)
            s = t[key]
            assert (s["ref_only"], s["other_only"]) == (a, b)
            assert s["diff"] == pytest.approx((ref.count(letter) - other.count(letter)) / len(ref))
            assert s["p"] == pytest.approx(binomtest(a, a + b).pvalue if a + b else 1.0)
    assert len(res["summary"]) == len(others) * len(res["settings"])
    for s in res["summary"]:
        mine = [t["success"] for t in res["paired_tests"]
                if (t["policy"], t["setting"]) == (s["policy"], s["setting"])]
        assert s["at_least_as_good"] == sum(m["ref_only"] >= m["other_only"] for m in mine)


def test_humans_and_visible_parse():
    assert parse_humans("2,4, 15") == [2, 4, 15]
    assert parse_visible("0, 0.5,1") == ["0", "0.5", "1"]


def test_orca_report_over_two_crowds(tmp_path, capsys):
    res = report(tmp_path / "r", "--method", "gt-orca", "--method", "obs-orca",
                 "--humans", "2,4", "--episodes", "6")
    check_cells_and_tests(res)
    assert res["policies"] == ["gt-orca", "obs-orca"] and res["reference"] == "gt-orca"
    assert res["humans"] == [2, 4] and res["seed_base"] == 1000
    assert [s["label"] for s in res["settings"]] == ["visible=0, default detector"]
    assert res["command"].startswith("python -m pas.generalize --method gt-orca")
    cells = {(c["policy"], c["humans"]): c for c in res["cells"]}
    assert cells[("gt-orca", 2)]["outcomes"] == "ssssss"  # seeds 1000..1005, two humans
    assert cells[("obs-orca", 2)]["collision_rate"] > 0
    # The crowd is the one override: the cell's config is the plain one with num_humans (and no
    # robot_visible at 0), hash for hash.
    plain = load_config([], ["method=gt-orca", "eval.episodes=6", "env.scenario.num_humans=4"])
    assert cells[("gt-orca", 4)]["config_hash"] == config_hash(plain)
    table = (tmp_path / "r" / "generalization.md").read_text()
    assert "| policy | 2 | 4 |" in table and "| gt-orca | 100.0 / 0.0 |" in table
    assert "## Paired tests against gt-orca" in table and "| obs-orca | 2 |" in table
    assert "| policy | 2 | 4 |" in capsys.readouterr().out


def test_detector_levels_and_reference(tmp_path):
    res = report(tmp_path / "r", "--method", "gt-orca", "--method", "obs-orca", "--humans", "3",
                 "--level", "miss_prob=1", "--level", "latency_steps=1,position_noise=0.1",
                 "--reference", "obs-orca", "--episodes", "5", "--seed-base", "2000")
    check_cells_and_tests(res)
    assert res["reference"] == "obs-orca" and res["seed_base"] == 2000
    assert [s["detector"] for s in res["settings"]] == [
        {"miss_prob": "1"}, {"latency_steps": "1", "position_noise": "0.1"}]
    assert {t["policy"] for t in res["paired_tests"]} == {"gt-orca"}
    gt = [c for c in res["cells"] if c["policy"] == "gt-orca"]
    # gt-orca never reads detections: the same episodes at both levels, in other configs.
    assert gt[0]["outcomes"] == gt[1]["outcomes"] and gt[0]["config_hash"] != gt[1]["config_hash"]


def test_robot_visible_axis(tmp_path):
    args = ["--method", "obs-orca", "--humans", "4", "--visible", "0,1", "--episodes", "4"]
    if "robot_visible" not in {f.name for f in dataclasses.fields(ScenarioConfig)}:
        with pytest.raises(PasError, match="robot_visible"):
            main([*args, "--out", str(tmp_path / "r")])
        assert not (tmp_path / "r").exists()
        return
    res = report(tmp_path / "r", *args)
    check_cells_and_tests(res)
    assert [s["overrides"] for s in res["settings"]] == [[], ["env.scenario.robot_visible=1"]]
    assert [c["visible"] for c in res["cells"]] == [0.0, 1.0]
    assert res["cells"][0]["config_hash"] != res["cells"][1]["config_hash"]


def test_checkpoint_is_the_default_reference(tmp_path):
    run = random_checkpoint(tmp_path / "random_pas")
    res = report(tmp_path / "r", "--method", "gt-orca", "--checkpoint", str(run), "--humans",
                 "2", "--episodes", "3", "--set", "env.scenario.max_steps=40", "--device", "cpu",
                 "--threads", "1")
    check_cells_and_tests(res)
    assert res["reference"] == "random_pas"
    cell = next(c for c in res["cells"] if c["policy"] == "random_pas")
    assert cell["method"] == "pas-vae" and cell["checkpoint"] == str(run)
    assert [t["policy"] for t in res["paired_tests"]] == ["gt-orca"]


@pytest.mark.parametrize("args, message", [
    (["--humans", "0,x"], "--humans '0,x'"),
    (["--humans", "2,-4"], "distinct positive integers"),
    (["--humans", "2,2"], "distinct positive integers"),
    (["--visible", "0,2"], "--visible"),
    (["--level", "miss_rate=1"], "unknown detector key"),
    (["--checkpoint", "/nonexistent/run"], "not a run folder"),
    (["--set", "nonsense"], "expected key.path=value"),
    (["--set", "env.scenario.time_step=-1"], "time_step"),
    (["--config", "/nonexistent/file.yaml"], "file.yaml"),
    (["--reference", "nobody"], "--reference 'nobody'"),
])
def test_bad_arguments_fail_before_any_output(tmp_path, args, message):
    out = tmp_path / "r"
    with pytest.raises(PasError, match=message):
        main(["--method", "gt-orca", "--method", "obs-orca", *args, "--episodes", "2",
              "--out", str(out)])
    assert not out.exists()


def test_unwritable_out_and_the_command_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(PasError, match="not a folder"):
        main(["--method", "gt-orca", "--episodes", "2", "--out", str(blocker)])
    r = run_cli("pas.generalize", "--method", "gt-orca", "--humans", "x", "--out",
                str(tmp_path / "r"))
    assert r.returncode == 1 and "pas.generalize: --humans 'x'" in r.stderr, r.stderr
    assert not (tmp_path / "r").exists()
