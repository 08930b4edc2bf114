"""Sweeps on Ray (pas.sweep) and their aggregation (pas.report).

The end-to-end test runs configs/sweeps/tiny.yaml (gt-orca + obs-fe, 2 seeds each, 256 training
steps, 10 test episodes) on a local Ray bound to 127.0.0.1, with the first attempt of one run
killed mid-training: it must be retried from its checkpoint, the table must count every seed,
and a second sweep into the same folder must skip every finished run.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "sweeps" / "tiny.yaml"


def _env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "python"), env.get("PYTHONPATH", "")])
    env.pop("RAY_ADDRESS", None)  # never join someone else's cluster
    env["MPLBACKEND"] = "Agg"
    env.update(extra)
    return env


@pytest.fixture
def run_sweep():
    """Runs python -m pas.sweep in its own process group; whatever is left of it (a local Ray
    it started included) is terminated at the end, pass or fail."""
    procs = []

    def run(*args, timeout=420, **env):
        proc = subprocess.Popen([sys.executable, "-m", "pas.sweep", *map(str, args)], cwd=REPO,
                                env=_env(**env), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
        procs.append(proc)
        out, _ = proc.communicate(timeout=timeout)
        return proc.returncode, out

    try:
        yield run
    finally:
        for proc in procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()


def test_tiny_sweep_retry_skip_and_report(tmp_path, run_sweep):
    pytest.importorskip("ray")
    out = tmp_path / "sweep"
    rc, log = run_sweep("--config", TINY, "--out", out, "--num-cpus", 2,
                        PAS_SWEEP_FAIL_ONCE="obs-fe/seed_1")
    assert rc == 0, log
    assert "(local, 127.0.0.1)" in log, log

    keys = [f"{m}/seed_{s}" for m in ("gt-orca", "obs-fe") for s in (0, 1)]
    for key in keys:
        res = json.loads((out / key / "result.json").read_text())
        sw = res["sweep"]
        assert sw["row"] == key.split("/")[0] and res["episodes"] == 10
        assert 0.0 <= res["success_rate"] <= 1.0
        if key.startswith("obs-fe"):
            assert sw["total_steps"] == 256 and sw["train_steps"] == 256
            assert (out / key / "train" / "latest.pt").is_file()
            assert sw["checkpoint"] in ("train/best.pt", "train/latest.pt")
            sel = json.loads((out / key / "train" / "selection.json").read_text())
            assert sw["select_episodes"] == 4 and sel["episodes"] == 4, sel
        else:
            assert sw["total_steps"] == 0 and not (out / key / "train").exists()

    # The injected failure: attempt 1 killed after its first checkpoint, attempt 2 resumed it.
    failed = out / "obs-fe" / "seed_1"
    events = [json.loads(x) for x in (failed / "attempts.jsonl").read_text().splitlines()]
    assert [e["event"] for e in events] == ["start", "failed", "start", "done"], events
    assert events[2]["resume"] is True
    assert "pas.train: resumed" in (failed / "logs" / "attempt_2.train.log").read_text()
    assert json.loads((failed / "result.json").read_text())["sweep"]["attempts"] == 2
    assert json.loads((out / "obs-fe" / "seed_0" / "result.json").read_text())[
        "sweep"]["attempts"] == 1

    # The aggregated table: 2 rows, 2 seeds each, mean and SE of every metric, the budget.
    with open(out / "report.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["row"] for r in rows] == ["gt-orca", "obs-fe"]
    for r in rows:
        assert r["seeds"] == "2" and r["seed_list"] == "0 1" and r["eval_episodes"] == "10"
        for m in ("success_rate", "collision_rate", "timeout_rate", "discomfort_rate",
                  "nav_time", "path_length", "is_obs_occupied_free"):
            assert f"{m}_mean" in r and f"{m}_se" in r
    assert rows[1]["total_steps"] == "256" and rows[1]["train_steps"] == "256"
    assert rows[0]["success_rate_se"] == "0.0"  # ORCA is deterministic: identical seeds
    # Every mean is the mean of its seeds' results. A 256-step obs-fe policy succeeds in no
    # episode (0.0 == 0.0 proves nothing), so the comparison must include non-zero values:
    # gt-orca's success rate and both rows' timeout / collision rates and path lengths.
    nonzero = 0
    for r in rows:
        res = [json.loads((out / r["row"] / f"seed_{s}" / "result.json").read_text())
               for s in (0, 1)]
        for m in ("success_rate", "collision_rate", "timeout_rate", "discomfort_rate",
                  "path_length", "is_obs_occupied_free"):
            # a seed without a success has no path length (null): the report skips it
            vals = [x[m] for x in res if x[m] is not None and math.isfinite(x[m])]
            if not vals:
                assert r[f"{m}_mean"] in ("", "nan"), (r["row"], m, r[f"{m}_mean"])
                continue
            assert float(r[f"{m}_mean"]) == pytest.approx(sum(vals) / len(vals)), (r["row"], m)
            nonzero += any(v != 0 for v in vals)
    assert float(rows[0]["success_rate_mean"]) > 0.5  # gt-orca on 10 episodes
    assert nonzero >= 6, nonzero
    md = (out / "report.md").read_text()
    assert "| gt-orca | 2 |" in md and "| obs-fe | 2 | 256 | 256 | 10 |" in md
    assert "All 4 planned runs finished." in md
    for f in ("rates.png", "curves.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # A re-started sweep skips the finished runs (no Ray started, nothing rewritten).
    stamp = {k: (out / k / "result.json").stat().st_mtime_ns for k in keys}
    rc, log = run_sweep("--config", TINY, "--out", out, "--num-cpus", 2, timeout=120)
    assert rc == 0, log
    assert "4 already done, 0 to run" in log and "Ray " not in log.split("to run")[1], log
    assert stamp == {k: (out / k / "result.json").stat().st_mtime_ns for k in keys}

    # A changed config never mixes with the finished results.
    rc, log = run_sweep("--config", TINY, "--out", out, "--set", "budget.eval_episodes=11",
                        timeout=120)
    assert rc == 2 and "another config" in log, log


def test_sweep_joins_a_cluster_on_loopback(tmp_path, run_sweep):
    """The --address path: a one-node cluster (`ray start --head`) on 127.0.0.1, the ORCA rows."""
    pytest.importorskip("ray")
    import shutil
    import tempfile
    import time
    ray_cli = shutil.which("ray") or str(Path(sys.executable).parent / "ray")
    from pas.deploy.lcm_tools import free_port
    port = free_port()
    temp = tempfile.mkdtemp(prefix="rpas", dir="/tmp")  # short: Ray's unix socket paths
    log = tmp_path / "head.log"
    with open(log, "wb") as fh:
        head = subprocess.Popen(
            [ray_cli, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1",
             "--num-cpus=2", "--include-dashboard=false", f"--temp-dir={temp}",
             "--disable-usage-stats", "--block"],
            env=_env(RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0"), stdout=fh,
            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while "Ray runtime started" not in log.read_text(errors="replace"):
            assert head.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.5)
        out = tmp_path / "sweep"
        rc, text = run_sweep("--config", TINY, "--out", out, "--address", f"127.0.0.1:{port}",
                             "--rows", "gt-orca", timeout=180)
        assert rc == 0, text
        assert f"at 127.0.0.1:{port}" in text, text
        for seed in (0, 1):
            assert json.loads((out / "gt-orca" / f"seed_{seed}" / "result.json").read_text())[
                "episodes"] == 10
        md = (out / "report.md").read_text()
        assert "obs-fe/seed_0, obs-fe/seed_1" in md  # planned rows without results: listed
    finally:
        try:
            os.killpg(head.pid, signal.SIGTERM)  # `ray start --block` stops what it started
            head.wait(timeout=60)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        shutil.rmtree(temp, ignore_errors=True)


# ---- fast checks (no Ray) -----------------------------------------------------------------------


def _sweep_main(*argv) -> int:
    from pas.experiments.sweep import main
    return main([str(a) for a in argv])


def test_sweep_file_is_strict(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(REPO)
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.read_text().replace("  eval_episodes: 10", "  eval_episode: 10"))
    assert _sweep_main("--config", bad, "--out", tmp_path / "o", "--dry-run") == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "budget.eval_episode: unknown key" in err

    bad.write_text(TINY.read_text().replace("      ppo: {num_envs: 4,", "      ppo: {num_env: 4,"))
    assert _sweep_main("--config", bad, "--out", tmp_path / "o", "--dry-run") == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "methods.obs-fe.overrides.ppo.num_env: unknown key" in err

    assert _sweep_main("--config", TINY, "--out", tmp_path / "o", "--dry-run",
                       "--set", "methods.pas-vae.config=configs/pas_vae.yaml") == 2
    assert "ppo.gt_vae runs/gt_vae/gt_vae.pt does not exist" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing is written before the plan is valid


def test_seeds_runs_a_subset_of_the_plan(tmp_path, capsys, monkeypatch):
    """--seeds picks runs of the planned seeds (the plan itself stays whole) and refuses others."""
    monkeypatch.chdir(REPO)
    assert _sweep_main("--config", TINY, "--out", tmp_path / "o", "--dry-run",
                       "--seeds", "1") == 0
    out = capsys.readouterr().out
    assert "2 runs" in out and "obs-fe/seed_1" in out and "seed_0" not in out
    for bad, msg in (("7", "--seeds: 7 not planned (planned seeds: 0, 1)"),
                     ("one", "--seeds: 'one': expected comma-separated integers")):
        assert _sweep_main("--config", TINY, "--out", tmp_path / "o", "--dry-run",
                           "--seeds", bad) == 2
        assert msg in capsys.readouterr().err


@pytest.mark.parametrize("preset", ["paper", "quick"])
def test_presets_have_every_method(preset, tmp_path, capsys, monkeypatch):
    """paper.yaml and quick.yaml: all 8 rows resolve (the GT-VAE is pre-trained by the sweep)."""
    from pas.config import METHODS
    from pas.experiments.sweep import load_sweep, plan_runs
    monkeypatch.chdir(REPO)
    sweep = load_sweep(REPO / "configs" / "sweeps" / f"{preset}.yaml")
    gt_vae, specs = plan_runs(sweep, tmp_path)
    assert sorted({s["method"] for s in specs}) == sorted(METHODS)
    seeds = {0, 1, 2} if preset == "paper" else {0, 1}
    assert {s["seed"] for s in specs} == seeds
    assert gt_vae is not None and sum(s["needs_gt_vae"] for s in specs) == 2 * len(seeds)
    assert {s["eval_episodes"] for s in specs} == {500}
    learned = [s for s in specs if s["learned"]]
    if preset == "paper":
        assert {s["total_steps"] for s in learned} == {15_000_000}
        return
    # quick: every learned row trains with configs/quick.yaml's schedule and network size, and
    # keeps its method's identity (inputs, encoder, frame stacks) from the method's own file.
    from dataclasses import asdict
    from pas.config import load_config
    quick = load_config([REPO / "configs" / "quick.yaml"])
    files = {"obs-fe": "obs_fe", "gt-fe": "gt_fe", "seq-obs-fe": "seq_obs_fe",
             "seq-gt-fe": "seq_gt_fe", "pas-vae": "pas_vae", "seq-gt-vae": "seq_gt_vae"}
    for s in learned:
        ppo, want = dict(s["config"]["ppo"]), asdict(quick.ppo)
        ppo.pop("gt_vae"), want.pop("gt_vae")
        want["total_steps"] = 80_000  # the sweep's budget, the rest is quick.yaml's
        assert ppo == want, s["key"]
        assert s["config"]["train"] == {**asdict(quick.train), "seed": s["seed"]}, s["key"]
        own = load_config([REPO / "configs" / f"{files[s['method']]}.yaml"])
        m = s["config"]["model"]
        assert m["channels"] == list(quick.model.channels), s["key"]
        assert (m["encoder"], m["grid_input"], m["sequence"]) == (
            own.model.encoder, own.model.grid_input, own.model.sequence), s["key"]
        assert s["config"]["env"]["obs_frames"] == own.env.obs_frames, s["key"]
        assert s["config"]["env"]["gt_frames"] == own.env.gt_frames, s["key"]


def test_report_mean_and_se(tmp_path):
    from pas.eval.report import write_report
    for seed, sr in ((0, 0.5), (1, 0.7), (2, 0.9)):
        d = tmp_path / "obs-fe" / f"seed_{seed}"
        d.mkdir(parents=True)
        (d / "result.json").write_text(json.dumps({
            "method": "obs-fe", "episodes": 100, "success_rate": sr, "success_rate_se": 0.05,
            "collision_rate": 1 - sr, "collision_rate_se": 0.05, "nav_time": None,
            "nav_time_se": None, "sweep": {"row": "obs-fe", "seed": seed, "total_steps": 1000,
                                           "train_steps": 1024, "attempts": 1}}))
    wip = tmp_path / "obs-fe" / "seed_3"  # work in progress: never counted
    wip.mkdir()
    (wip / "run.json").write_text("{}")
    write_report(tmp_path)
    with open(tmp_path / "report.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["seeds"] == "3" and row["total_steps"] == "1000" and row["train_steps"] == "1024"
    assert float(row["success_rate_mean"]) == pytest.approx(0.7)
    assert float(row["success_rate_se"]) == pytest.approx(0.2 / 3 ** 0.5)
    assert row["nav_time_mean"] == ""
    assert "70.0 ± 11.5" in (tmp_path / "report.md").read_text()


def test_runs_are_submitted_seed_major():
    from pas.experiments.sweep import submission_order
    specs = [{"row": r, "seed": s} for r in ("a", "b", "c") for s in (3, 1)]
    order = [(x["row"], x["seed"]) for x in submission_order(specs)]
    assert order == [("a", 3), ("b", 3), ("c", 3), ("a", 1), ("b", 1), ("c", 1)]


def test_table_preset_one_budget_every_row(tmp_path, monkeypatch):
    """configs/sweeps/table.yaml: thirteen rows; every learned row is quick_fast's schedule at
    3e6 steps with its method's identity (the paper's VAE rows trained jointly with the RL, the
    ablations' encoders detached from it); the CrowdNav rows differ only in the robot's ORCA; the
    hash follows the GT-VAE's contents, not its path, and includes the selection."""
    import shutil
    from dataclasses import asdict
    import torch
    from pas.config import load_config
    from pas.experiments.sweep import load_sweep, plan_runs
    from pas.learn.models import GTVAE
    from pas.learn.pretrain import save_gt_vae
    monkeypatch.chdir(REPO)
    fast = load_config([REPO / "configs" / "quick_fast.yaml"])
    torch.manual_seed(0)
    ck = tmp_path / "a" / "gt_vae.pt"
    ck.parent.mkdir()
    save_gt_vae(GTVAE(fast.model.channels, fast.model.latent_dim, grid_size=50), ck)
    (tmp_path / "b").mkdir()
    shutil.copy(ck, tmp_path / "b" / "gt_vae.pt")
    plans = [plan_runs(load_sweep(REPO / "configs" / "sweeps" / "table.yaml",
                                  [f"gt_vae.checkpoint={d / 'gt_vae.pt'}"]), tmp_path / "o")[1]
             for d in (tmp_path / "a", tmp_path / "b")]
    specs = plans[0]
    assert [s["config_hash"] for s in specs] == [s["config_hash"] for s in plans[1]]
    rows = {s["row"]: s for s in specs}
    # 8 learned rows of 3 seeds, the ablation pas-vae-detached of 2
    assert len(rows) == 13 and len(specs) == 4 + 8 * 3 + 2
    detached = {"pas-vae-detached", "pas-vae-two-stream", "seq-gt-vae-two-stream"}
    for name in ("pas-vae", "pas-vae-detached", "pas-vae-two-stream", "seq-gt-vae",
                 "seq-gt-vae-two-stream"):
        assert rows[name]["config"]["model"]["rl_features"] is name.endswith("two-stream"), name
    for name in ("gt-orca", "obs-orca"):
        plain, crowdnav = rows[name]["config"], rows[f"{name}-crowdnav"]["config"]
        assert (plain["robot_orca"]["safety_space"], plain["robot_orca"]["pref_speed"]) == (
            0.15, 2.0)
        assert (crowdnav["robot_orca"]["safety_space"], crowdnav["robot_orca"]["pref_speed"],
                crowdnav["robot_orca"]["max_neighbors"]) == (0.0, 1.0, 10)
        assert {k: v for k, v in crowdnav.items() if k != "robot_orca"} == {
            k: v for k, v in plain.items() if k != "robot_orca"}
    learned = [s for s in specs if s["learned"]]
    assert {s["method"] for s in learned} == {"obs-fe", "gt-fe", "seq-obs-fe", "seq-gt-fe",
                                              "pas-vae", "seq-gt-vae"}
    for s in learned:
        ppo, want = dict(s["config"]["ppo"]), asdict(fast.ppo)
        ppo.pop("gt_vae"), want.pop("gt_vae")
        # the ablations' encoders learn from the PaS losses alone, the paper's rows' from all
        assert ppo == {**want, "total_steps": 3_000_000,
                       "rl_trains_encoder": s["row"] not in detached}, s["key"]
        assert s["config"]["model"]["channels"] == [8, 16, 32, 16], s["key"]
        assert s["config"]["train"]["async_collect"] is True
        assert s["select_episodes"] == 400
    for s in specs:
        assert (s["config"]["env"]["grid"]["size"], s["config"]["env"]["grid"]["resolution"]) \
            == (50, 0.2), s["key"]
    no_select = plan_runs(load_sweep(REPO / "configs" / "sweeps" / "table.yaml",
                                     [f"gt_vae.checkpoint={ck}", "budget.select_episodes=0"]),
                          tmp_path / "o")[1]
    assert {a["config_hash"] == b["config_hash"] for a, b in zip(specs, no_select)
            if a["learned"]} == {False}
