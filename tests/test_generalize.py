"""pas.generalize: tiny real reports (ORCA baselines, a detector level, robot visibility, a random
learned checkpoint), the paired tests recomputed from the per-seed outcomes, bad arguments
failing before any output, cells reused from a stored report, and a checkpoint trained on a
randomised crowd tested on exactly the cell's crowd, visibility and detector."""

from __future__ import annotations

import dataclasses
import json

import pytest
from scipy.stats import binomtest

import pas.eval.generalize as generalize
from pas.config import DetectorConfig, ScenarioConfig, config_hash, load_config, save_config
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
    assert [s["label"] for s in res["settings"]] == ["visible=0, perfect detector"]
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


def test_a_variant_of_the_robot_orca_stands_beside_the_baseline(tmp_path):
    variant = "obs-orca:robot_orca.responsibility=1,robot_orca.pref_speed=1.5"
    res = report(tmp_path / "r", "--method", "obs-orca", "--method", variant, "--humans", "10",
                 "--episodes", "4")
    check_cells_and_tests(res)
    assert res["policies"] == ["obs-orca", variant]
    cells = {c["policy"]: c for c in res["cells"]}
    assert cells[variant]["method"] == "obs-orca"
    mine = load_config([], ["method=obs-orca", "robot_orca.responsibility=1",
                            "robot_orca.pref_speed=1.5", "eval.episodes=4",
                            "env.scenario.num_humans=10"])
    assert cells[variant]["config_hash"] == config_hash(mine)
    assert cells[variant]["config_hash"] != cells["obs-orca"]["config_hash"]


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
                 "2", "--episodes", "3", "--set", "env.scenario.max_steps=40", "--device", "cpu")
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
    (["--method", "orca"], "the method must be one of"),
    (["--method", "obs-orca:env.scenario.time_step=1"], "robot_orca.K=V"),
    (["--method", "obs-orca:robot_orca.responsibility"], "robot_orca.K=V"),
    (["--method", "obs-orca:robot_orca.responsibility=2"], "responsibility"),
    (["--method", "obs-orca:robot_orca.pace=2"], "pace"),
    (["--set", "env.scenario.num_humans=4"], "num_humans is an axis .*use --humans"),
    (["--set", "env.scenario.robot_visible=1"], "robot_visible is an axis .*use --visible"),
    (["--set", "env.scenario={num_humans: [2, 8]}"], "use --humans"),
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


def test_threads_default_to_one():
    assert generalize._parser().parse_args(["--out", "x"]).threads == 1


class Spy:
    """Counts the cells played (``run_evaluation`` calls); raises KeyboardInterrupt at call
    ``stop`` (an interrupted report)."""

    def __init__(self, monkeypatch, stop: int | None = None):
        self.calls, self.stop, self.real = 0, stop, generalize.run_evaluation
        monkeypatch.setattr(generalize, "run_evaluation", self)

    def __call__(self, *args, **kwargs):
        self.calls += 1
        if self.calls == self.stop:
            raise KeyboardInterrupt
        return self.real(*args, **kwargs)


def test_stored_cells_are_reused(tmp_path, monkeypatch, capsys):
    out = tmp_path / "r"
    args = ["--humans", "2,4", "--episodes", "4"]
    spy = Spy(monkeypatch)
    first = report(out, "--method", "gt-orca", *args)
    assert spy.calls == 2 and first["complete"] and first["reused_cells"] == 0
    # One more policy: only its cells are played; the stored ones come back as they were.
    second = report(out, "--method", "gt-orca", "--method", "obs-orca", *args)
    check_cells_and_tests(second)
    assert spy.calls == 4 and second["reused_cells"] == 2
    assert second["cells"][:2] == first["cells"]
    assert "4 cells (2 reused from generalization.json, 2 played)" in capsys.readouterr().out
    # --fresh plays all of them again, to the same outcomes.
    fresh = report(out, "--method", "gt-orca", "--method", "obs-orca", *args, "--fresh")
    assert spy.calls == 8 and fresh["reused_cells"] == 0
    assert [c["outcomes"] for c in fresh["cells"]] == [c["outcomes"] for c in second["cells"]]
    # Other episodes: nothing matches; the stored cells not in the plan are dropped.
    other = report(out, "--method", "obs-orca", "--humans", "2", "--episodes", "5")
    assert spy.calls == 9 and other["reused_cells"] == 0
    assert [(c["policy"], c["humans"], c["episodes"]) for c in other["cells"]] == \
        [("obs-orca", 2, 5)]


def test_an_interrupted_report_goes_on_where_it_stopped(tmp_path, monkeypatch):
    out = tmp_path / "r"
    args = ["--humans", "2,4", "--episodes", "3"]
    spy = Spy(monkeypatch)
    report(out, "--method", "gt-orca", *args)
    table = (out / "generalization.md").read_text()
    spy.stop = 4  # the second cell of obs-orca, first in the plan
    with pytest.raises(KeyboardInterrupt):
        main(["--method", "obs-orca", "--method", "gt-orca", *args, "--quiet", "--out", str(out)])
    # The JSON holds the cell played and the stored ones still in the plan; md and png wait.
    partial = json.loads((out / "generalization.json").read_text())
    assert not partial["complete"] and partial["paired_tests"] == []
    assert [(c["policy"], c["humans"]) for c in partial["cells"]] == [
        ("obs-orca", 2), ("gt-orca", 2), ("gt-orca", 4)]
    assert (out / "generalization.md").read_text() == table
    res = report(out, "--method", "obs-orca", "--method", "gt-orca", *args)
    check_cells_and_tests(res)
    assert spy.calls == 5 and res["reused_cells"] == 3 and res["complete"]


@pytest.mark.parametrize("text", ["{not json", '{"cells": 3}', '{"cells": [{"policy": "x"}]}'])
def test_an_unreadable_report_is_refused_and_kept(tmp_path, monkeypatch, text):
    out = tmp_path / "r"
    out.mkdir()
    (out / "generalization.json").write_text(text)
    spy = Spy(monkeypatch)
    with pytest.raises(PasError, match="generalization.json: not a readable .*--fresh"):
        main(["--method", "gt-orca", "--humans", "2", "--episodes", "2", "--out", str(out)])
    assert spy.calls == 0 and (out / "generalization.json").read_text() == text
    assert [p.name for p in out.iterdir()] == ["generalization.json"]
    assert report(out, "--method", "gt-orca", "--humans", "2", "--episodes", "2",
                  "--fresh")["complete"]


def randomised_checkpoint(run):
    """``random_checkpoint`` whose config trains on a randomised crowd: a crowd range, humans
    who see the robot and detector faults (one a range); and the plain config of before."""
    run = random_checkpoint(run)
    plain = load_config([run / "config.yaml"])
    cfg = load_config([], ["env.scenario.num_humans=[2, 15]", "env.scenario.robot_visible=0.5",
                           "env.detector.miss_prob=[0, 0.3]", "env.detector.latency_steps=1"],
                      base=plain)
    assert cfg.env.randomized() and not plain.env.randomized()
    save_config(cfg, run / "config.yaml")
    return run, plain


def test_a_randomised_checkpoint_plays_exactly_the_cell(tmp_path):
    run, plain = randomised_checkpoint(tmp_path / "random_pas")
    policies = generalize._policies(["obs-orca"], [str(run)])
    settings = generalize.make_settings(["0", "1"], [])
    overrides = ["eval.episodes=2"]
    jobs = generalize._plan(policies, settings, [3, 5], [], overrides, "cpu")
    assert len(jobs) == 2 * 2 * 2
    for pol, _, st, h, cfg in jobs:
        assert cfg.env.scenario.num_humans == h and cfg.env.detector == DetectorConfig()
        assert cfg.env.scenario.robot_visible == st["visible"]
        assert cfg.env.randomized() == bool(st["visible"])  # no range left
        if pol["checkpoint"]:  # the config of a checkpoint trained on the plain crowd
            sets = ([f"env.scenario.robot_visible={st['visible']}"] if st["visible"] else [])
            want = load_config([], [*overrides, *sets, f"env.scenario.num_humans={h}"],
                               base=plain)
            assert config_hash(cfg) == config_hash(want)
    # A level sets its keys, the others stay perfect; a --config file's robot_visible gives way.
    extra = tmp_path / "visible.yaml"
    extra.write_text("env:\n  scenario:\n    robot_visible: 0.5\n")
    jobs = generalize._plan(policies, generalize.make_settings(["0"], ["position_noise=0.1"]),
                            [4], [str(extra)], overrides, "cpu")
    for _, _, _, _, cfg in jobs:
        assert cfg.env.detector == DetectorConfig(position_noise=0.1)
        assert cfg.env.scenario.robot_visible == 0 and cfg.env.scenario.num_humans == 4


def test_a_checkpoint_cell_is_reused_while_its_weights_stay(tmp_path, monkeypatch):
    torch = pytest.importorskip("torch")
    run, _ = randomised_checkpoint(tmp_path / "random_pas")
    out = tmp_path / "r"
    args = ["--checkpoint", str(run), "--humans", "2", "--episodes", "2", "--set",
            "env.scenario.max_steps=20", "--device", "cpu"]
    spy = Spy(monkeypatch)
    first = report(out, *args)
    cell = first["cells"][0]
    assert cell["setting"] == "visible=0, perfect detector" and len(cell["weights_sha256"]) == 64
    assert report(out, *args)["cells"] == first["cells"] and spy.calls == 1
    weights = torch.load(run / "best.pt", weights_only=True)
    next(iter(weights["model"].values())).add_(0.01)
    torch.save(weights, run / "best.pt")
    res = report(out, *args)
    assert spy.calls == 2 and res["reused_cells"] == 0
    assert res["cells"][0]["weights_sha256"] != cell["weights_sha256"]
