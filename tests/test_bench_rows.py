"""``pas.sweep --bench-training`` (pas.experiments.bench_rows): the learned rows of a sweep file
timed round by round in rotated order, their medians and ratios to a baseline row."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SMALL = {"env.grid.size": 50, "env.grid.resolution": 0.2, "model.channels": [4, 4, 8, 8, 4],
         "ppo.num_envs": 4, "ppo.num_steps": 8, "ppo.num_minibatches": 2,
         "ppo.update_epochs": 1, "train.torch_threads": 1}


@pytest.fixture
def tiny_sweep(tmp_path, monkeypatch):
    """A sweep file of an ORCA row and three learned rows (one a VAE row with a random GT-VAE)
    of a tiny network, 32 frames per update."""
    import torch
    from pas.config import load_config
    from pas.learn.models import GTVAE
    from pas.learn.pretrain import save_gt_vae
    monkeypatch.chdir(REPO)
    cfg = load_config([REPO / "configs" / "pas_vae.yaml"],
                      [f"{k}={json.dumps(v)}" for k, v in SMALL.items()])
    torch.manual_seed(0)
    ck = tmp_path / "gt_vae.pt"
    save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim, grid_size=50), ck)
    overrides = "\n".join(f"  {k}: {json.dumps(v)}" for k, v in SMALL.items())
    path = tmp_path / "bench.yaml"
    path.write_text(f"""name: bench
seeds: [3, 4]
budget: {{total_steps: 64, eval_episodes: 2}}
gt_vae: {{checkpoint: {ck}}}
overrides:
{overrides}
methods:
  gt-orca:
    config: [configs/paper.yaml]
  obs-fe:
    config: [configs/obs_fe.yaml]
  seq-obs-fe:
    config: [configs/seq_obs_fe.yaml]
    seeds: [7]
  pas-vae:
    config: [configs/pas_vae.yaml]
""")
    return path


def _main(*argv) -> int:
    from pas.experiments.sweep import main
    return main([str(a) for a in argv])


def test_round_orders_rotate():
    from pas.experiments.bench_rows import round_orders
    assert round_orders(["a", "b", "c"], 4) == [["a", "b", "c"], ["b", "c", "a"],
                                                ["c", "a", "b"], ["a", "b", "c"]]
    assert round_orders(["a"], 2) == [["a"], ["a"]]


def test_rotation_medians_and_ratios(tiny_sweep, tmp_path, monkeypatch, capsys):
    """Every row once per round in the rotated order; medians over the rounds; ratios to
    seq-obs-fe (selected, so the default baseline); the ORCA row skipped."""
    from pas.learn import timing
    calls = []
    rate = {"obs-fe": 100.0, "seq-obs-fe": 200.0, "pas-vae": 150.0}

    def fake(cfg):
        row = cfg.method  # each row is named after its method
        calls.append((row, cfg.train.seed, cfg.ppo.total_steps, cfg.train.keep_top,
                      cfg.eval.val_episodes))
        fps = rate[row] * (1 + len(calls) / 100)  # the machine slows down
        return {"train_frames_per_s": fps, "warm_seconds": 1.0, "steps": 32, "updates": 1,
                "torch_threads": 1, "device": "cpu", "share": {"update": 0.5}}

    monkeypatch.setattr(timing, "timed_training", fake)
    out = tmp_path / "res" / "bench.json"
    assert _main("--config", tiny_sweep, "--bench-training", "--rounds", 3,
                 "--bench-steps", 40, "--bench-out", out) == 0
    res = json.loads(out.read_text())
    rows = ["obs-fe", "seq-obs-fe", "pas-vae"]
    assert res["order"] == [rows, rows[1:] + rows[:1], rows[2:] + rows[:2]]
    assert [c[0] for c in calls] == [r for order in res["order"] for r in order]
    # the first planned seed, 2 updates of 32 frames (40 steps rounded up), nothing kept
    assert {c[0]: c[1] for c in calls} == {"obs-fe": 3, "seq-obs-fe": 7, "pas-vae": 3}
    assert {c[2:] for c in calls} == {(64, 0, 1)}
    assert list(res["rows"]) == rows and res["baseline"] == "seq-obs-fe"
    assert res["skipped"] == {"gt-orca": "method gt-orca: ORCA does not train"}
    assert res["rounds"] == 3 and res["bench_steps"] == 40 and res["cpus"] >= 1
    base = res["baseline_median"]
    for name, row in res["rows"].items():
        fps = [t["frames_per_s"] for t in row["timings"]]
        assert row["frames_per_s"] == fps and [t["round"] for t in row["timings"]] == [0, 1, 2]
        assert [t["position"] for t in row["timings"]] == [res["order"][r].index(name)
                                                           for r in range(3)]
        assert row["median"] == pytest.approx(sorted(fps)[1])
        assert row["ratio"] == pytest.approx(row["median"] / base)
        for t in row["timings"]:
            assert t["load_average_1min_before"] >= 0 and t["load_average_1min_after"] >= 0
    assert base == res["rows"]["seq-obs-fe"]["median"] and res["rows"]["seq-obs-fe"][
        "ratio"] == 1.0
    printed = capsys.readouterr()
    assert "vs seq-obs-fe" in printed.out and "skipped gt-orca" in printed.out
    assert printed.err.count("pas.sweep: bench [") == 9


@pytest.mark.parametrize("args, message", [
    (["--rows", "obs-fe,nope"], "--rows: nope not in"),
    (["--rounds", "0"], "--rounds: must be >= 1"),
    (["--bench-steps", "0"], "--bench-steps: must be >= 1"),
    (["--rows", "gt-orca"], "no learned row selected"),
    (["--rows", "obs-fe", "--bench-baseline", "pas-vae"], "--bench-baseline: pas-vae is not"),
    (["--seeds", "3"], "--seeds: not with --bench-training"),
])
def test_bad_arguments_are_refused_before_any_timing(tiny_sweep, monkeypatch, capsys, args,
                                                     message):
    from pas.learn import timing

    def never(cfg):
        raise AssertionError("timed before the arguments were checked")

    monkeypatch.setattr(timing, "timed_training", never)
    assert _main("--config", tiny_sweep, "--bench-training", *args) == 2
    assert message in capsys.readouterr().err


def test_out_is_required_without_bench_training(tiny_sweep):
    with pytest.raises(SystemExit) as e:
        _main("--config", tiny_sweep)
    assert e.value.code == 2


def test_real_timings_of_two_rows(tiny_sweep, tmp_path, capsys):
    """The real short trainings: a CNN row and a VAE row, 2 rounds of 2 updates each; the
    baseline is the first row when seq-obs-fe is not selected."""
    out = tmp_path / "bench.json"
    assert _main("--config", tiny_sweep, "--bench-training", "--rows", "pas-vae,obs-fe",
                 "--rounds", 2, "--bench-steps", 1, "--bench-out", out) == 0
    res = json.loads(out.read_text())
    assert res["order"] == [["obs-fe", "pas-vae"], ["pas-vae", "obs-fe"]]  # the file's order
    assert res["baseline"] == "obs-fe" and res["rows"]["obs-fe"]["ratio"] == 1.0
    assert res["torch_threads"] == [1] and res["skipped"] == {}
    for row in res["rows"].values():
        assert len(row["frames_per_s"]) == 2 and all(v > 0 for v in row["frames_per_s"])
        assert all(t["steps"] == 32 and t["updates"] == 1 for t in row["timings"])
        assert row["ratio"] == pytest.approx(row["median"] / res["baseline_median"])
    assert "pas-vae" in capsys.readouterr().out
