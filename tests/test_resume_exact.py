"""A run killed after a checkpoint and resumed ends as the uninterrupted run: the same weights
(torch.equal) and the same progress.csv rows, timing columns aside (CPU, one thread, same seed).

The kill is a SIGKILL as soon as latest.pt holds the chosen update; 25-step episodes make sure
that episodes are in flight, end, and time out (bootstrapped) around the checkpoint.
"""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import pas
from pas.learn.checkpoints import TIMING_FIELDS

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = ["model.channels=[4,4,8,8,4]", "train.torch_threads=1", "ppo.num_envs=4",
            "ppo.num_steps=16", "ppo.num_minibatches=2", "ppo.update_epochs=2",
            "eval.val_episodes=4", "eval.num_envs=4", "train.val_interval=3",
            "train.checkpoint_interval=1", "train.log_interval=1", "train.keep_top=2",
            "env.scenario.max_steps=25", "train.device=cpu"]
STEPS = "512"  # 8 updates of 64 frames


def _env():
    return dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))


def _command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "pas.train", "--out", str(out), "--total-steps", STEPS, *extra]


def _fresh(out: Path) -> list[str]:
    return _command(out, "--config", "configs/obs_fe.yaml", "--set", *SETTINGS)


def _rows(run: Path) -> list[dict]:
    with open(run / "progress.csv") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING_FIELDS}
                for r in csv.DictReader(fh)]


def _weights(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)["model"]


def _kill_after(out: Path, update: int) -> None:
    proc = subprocess.Popen(_fresh(out), cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            latest = out / "latest.pt"
            if latest.exists():
                try:
                    if torch.load(latest, weights_only=True)["update"] >= update:
                        break
                except (RuntimeError, EOFError, OSError):
                    pass  # being replaced right now
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume") / "full"
    r = subprocess.run(_fresh(out), cwd=ROOT, env=_env(), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.mark.parametrize("kill_at", [2])  # between two validations
def test_killed_and_resumed_run_is_the_uninterrupted_run(uninterrupted, tmp_path, kill_at):
    out = tmp_path / "killed"
    _kill_after(out, kill_at)
    at = torch.load(out / "latest.pt", weights_only=True)["update"]
    assert kill_at <= at < 8, "the run ended before it could be killed"
    r = subprocess.run(_command(out, "--resume"), cwd=ROOT, env=_env(), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resumed" in r.stdout
    assert _rows(out) == _rows(uninterrupted)
    for name in ("latest.pt", "best.pt"):
        a, b = _weights(uninterrupted / name), _weights(out / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    assert sorted(p.name for p in (out / "top").iterdir()) == \
        sorted(p.name for p in (uninterrupted / "top").iterdir())
