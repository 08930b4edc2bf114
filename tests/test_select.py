"""Keeping the k best validations during training, and re-selecting among them (pas.select)."""

import csv
import json
from pathlib import Path

import pytest
import torch

from pas.learn.select import candidates, select
from pas.learn.checkpoints import TopCheckpoints, top_name
from pas.util import PasError

ROOT = Path(__file__).resolve().parents[1]
TINY = ["model.channels=[4,4,8,8,4]", "train.torch_threads=1", "ppo.num_envs=4",
        "ppo.num_steps=30", "ppo.num_minibatches=2", "ppo.update_epochs=2",
        "eval.val_episodes=4", "eval.num_envs=4", "train.val_interval=1",
        "train.checkpoint_interval=1", "train.log_interval=1"]


def _payload(step, score):
    return {"model": {"w": torch.full((2,), float(step))}, "update": step // 100,
            "global_step": step, "val": {"success_rate": score}}


def test_top_keeps_the_k_best_and_the_later_on_a_tie(tmp_path):
    top = TopCheckpoints(tmp_path / "top", 2)
    assert top.offer(0.5, _payload(100, 0.5))
    assert top.offer(0.7, _payload(200, 0.7))
    assert top.offer(0.5, _payload(300, 0.5))      # ties 100 and is later: 100 goes
    assert not top.offer(0.4, _payload(400, 0.4))
    assert sorted(p.name for p in (tmp_path / "top").iterdir()) == [top_name(200), top_name(300)]
    # resumed at step 250: the file from step 300 belongs to the abandoned continuation
    again = TopCheckpoints(tmp_path / "top", 2, resumed_step=250)
    assert again.ranked == [(0.7, 200)]
    assert [p.name for p in (tmp_path / "top").iterdir()] == [top_name(200)]
    # a fresh run in the same folder starts an empty list
    TopCheckpoints(tmp_path / "top", 2)
    assert list((tmp_path / "top").iterdir()) == []
    assert not TopCheckpoints(tmp_path / "none", 0).offer(1.0, _payload(1, 1.0))


# A 480-step run learns nothing (every real success rate is 0.0), so the validation and selection
# scores are scripted: the real evaluation runs, then its success rate is replaced by a distinct
# value, so that "the best" is one checkpoint and neither the first nor the latest.
VAL_SCORES = [0.25, 0.75, 0.5, 0.0]        # training validations at steps 120, 240, 360, 480
SELECT_SCORES = {240: 0.5, 360: 0.75, 480: 0.25}  # pas.select's re-scoring: step 360 wins


def _scripted(real, scores):
    def score(agent, env, episodes, seed_base):
        out = dict(real(agent, env, episodes, seed_base))
        out["success_rate"] = scores(agent)
        return out
    return score


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from pas.learn import train as T

    out = tmp_path_factory.mktemp("sel") / "run"
    left = list(VAL_SCORES)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        mp.setattr(T, "validation_scores", _scripted(T.validation_scores, lambda a: left.pop(0)))
        assert T.main(["--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps",
                       "480", "--set", *TINY, "train.keep_top=2"]) in (0, None)
    assert not left, "not every validation ran"
    return out


def test_training_keeps_the_two_best_validations(run):
    with open(run / "progress.csv") as fh:
        vals = [(float(r["val_success_rate"]), int(r["global_step"])) for r in csv.DictReader(fh)]
    assert vals == list(zip(VAL_SCORES, [120, 240, 360, 480]))
    expected = sorted(top_name(step) for _, step in sorted(vals, reverse=True)[:2])
    assert expected == [top_name(240), top_name(360)]  # the best two, not the latest two
    assert sorted(p.name for p in (run / "top").iterdir()) == expected
    assert torch.load(run / "best.pt", weights_only=True)["global_step"] == 240


def test_select_installs_the_winner_and_keeps_the_old_best(run, monkeypatch):
    import pas.learn.select as S

    original = (run / "best.pt").read_bytes()
    old_step = torch.load(run / "best.pt", weights_only=True)["global_step"]
    steps = [int(c[1]["global_step"]) for c in candidates(run)]
    assert steps == sorted(set(steps)) and 480 in steps  # latest.pt: the end of the schedule
    assert steps == sorted(SELECT_SCORES)
    # Each candidate's scripted score, told apart by its weights.
    by_weights = {float(sum(v.float().sum() for v in c[1]["model"].values())):
                  SELECT_SCORES[int(c[1]["global_step"])] for c in candidates(run)}
    assert len(by_weights) == len(steps)

    def score(agent):
        key = float(sum(v.float().sum() for v in agent.model.state_dict().values()))
        return by_weights[min(by_weights, key=lambda k: abs(k - key))]

    monkeypatch.setattr(S, "validation_scores", _scripted(S.validation_scores, score))

    dry = select(run, episodes=4, seed_base=100, dry_run=True, progress=False)
    assert not dry["installed"] and (run / "best.pt").read_bytes() == original

    result = select(run, episodes=4, seed_base=100, progress=False)
    assert result["winner"] == dry["winner"]  # deterministic episodes, the same scores
    saved = json.loads((run / "selection.json").read_text())
    assert saved["winner"] == result["winner"] and saved["seeds"] == [100, 103]
    scores = [c["success_rate"] for c in saved["candidates"]]
    assert sorted(scores) == sorted(SELECT_SCORES.values())  # distinct: the ranking means something
    assert result["winner"]["success_rate"] == max(scores) == 0.75
    assert result["winner"]["global_step"] == 360 != old_step
    assert {c["episodes"] for c in saved["candidates"]} == {4}
    best = torch.load(run / "best.pt", weights_only=True)
    assert best["global_step"] == result["winner"]["global_step"]
    if best["global_step"] != old_step:
        assert (run / "best_val.pt").read_bytes() == original
        assert best["selected"]["seeds"] == [100, 103]
    else:
        assert (run / "best.pt").read_bytes() == original

    # the same seeds again: the same winner, and best_val.pt is never overwritten
    kept = (run / "best_val.pt").read_bytes() if (run / "best_val.pt").exists() else None
    again = select(run, episodes=4, seed_base=100, progress=False)
    assert again["winner"]["global_step"] == result["winner"]["global_step"]
    if kept is not None:
        assert (run / "best_val.pt").read_bytes() == kept


def test_candidates_are_one_per_step_best_first(tmp_path):
    (tmp_path / "top").mkdir()
    torch.save(_payload(500, 0.8), tmp_path / "best.pt")
    torch.save(_payload(500, 0.8), tmp_path / "top" / "step_000000500.pt")
    torch.save(_payload(300, 0.7), tmp_path / "top" / "step_000000300.pt")
    torch.save(_payload(500, 0.7), tmp_path / "latest.pt")
    found = candidates(tmp_path)
    assert [p.name for p, _ in found] == ["step_000000300.pt", "best.pt"]


def test_select_refuses_test_seeds_and_non_runs(run, tmp_path):
    with pytest.raises(PasError, match="overlap the test seeds 1000..1499"):
        select(run, episodes=10, seed_base=995, progress=False)
    with pytest.raises(PasError, match="no config.yaml"):
        select(tmp_path, episodes=4, seed_base=100, progress=False)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "config.yaml").write_text((run / "config.yaml").read_text())
    (tmp_path / "bad" / "best.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(PasError, match="cannot read"):
        select(tmp_path / "bad", episodes=4, seed_base=100, progress=False)
