"""Fault injection on training with real processes: kill -9 of ``python -m pas.train``.

Kinds: fault-injection tests. The trainer runs as a child process (tiny OBS-FE networks, a
checkpoint after every update) under faults/run_with_faults.py, which SIGKILLs it
  * half-way through writing latest.pt's temporary file (torn write),
  * after the temporary is complete and fsynced but before os.replace publishes it,
and (slow) the parent kill -9s it at random times. After every kill (RELIABILITY.md, "training"):
latest.pt loads with weights_only=True, is complete (model, optimizer, counters, RNG states) and
finite, and ``--resume`` continues the same run: the counters pick up where the checkpoint left
them and the finished run has exactly the updates and steps it was asked for.
"""

from __future__ import annotations

import csv
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import SLOW

torch = pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[2]
HOOK = Path(__file__).resolve().parent / "faults" / "run_with_faults.py"
N_ENVS, N_STEPS = 4, 30
PER_UPDATE = N_ENVS * N_STEPS
TINY = ["model.channels=[4,4,8,8,4]", "train.torch_threads=1", f"ppo.num_envs={N_ENVS}",
        f"ppo.num_steps={N_STEPS}", "ppo.num_minibatches=2", "ppo.update_epochs=1",
        "eval.val_episodes=2", "eval.num_envs=2", "train.val_interval=1000",
        "train.checkpoint_interval=1", "train.log_interval=1", "env.scenario.max_steps=40"]
KEYS = {"model", "optimizer", "update", "global_step", "best_val", "nonfinite_total",
        "collector", "rng"}


def _cmd(out, total_updates, resume):
    """The documented command line; with resume, --config too (used only while OUT holds no
    checkpoint yet, as after a kill before the first one)."""
    args = [sys.executable, str(HOOK), "pas.train", "--config", "configs/obs_fe.yaml", "--out",
            str(out), "--total-steps", str(total_updates * PER_UPDATE)]
    if resume:
        args.append("--resume")
    return args + ["--set", *TINY]


def _env(fault=""):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "python"),
                                                        os.environ.get("PYTHONPATH", "")]))
    env.pop("PAS_FAULT", None)
    if fault:
        env["PAS_FAULT"] = fault
    return env


def _run(out, total_updates, resume, fault="", timeout=300):
    return subprocess.run(_cmd(out, total_updates, resume), cwd=ROOT, env=_env(fault),
                          capture_output=True, text=True, timeout=timeout)


def check_checkpoint(out: Path) -> dict:
    """latest.pt loads safely, is complete and finite; returns it."""
    ckpt = torch.load(out / "latest.pt", weights_only=True)
    assert KEYS <= set(ckpt), f"missing {KEYS - set(ckpt)}"
    assert ckpt["global_step"] == ckpt["update"] * PER_UPDATE
    for name, t in ckpt["model"].items():
        if t.is_floating_point():
            assert torch.isfinite(t).all(), name
    assert ckpt["optimizer"]["state"], "optimizer state missing"
    return ckpt


def progress_updates(out: Path) -> list:
    with open(out / "progress.csv") as fh:
        return [int(r["update"]) for r in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def killed_run(tmp_path_factory):
    """One run killed twice inside checkpoint writes, resumed each time, then finished."""
    out = tmp_path_factory.mktemp("train_kill") / "run"
    steps = []
    # 1. Torn write: killed half-way through the 2nd checkpoint (after update 2).
    r = _run(out, 4, resume=False, fault="partial:2")
    steps.append((r, check_checkpoint(out) if (out / "latest.pt").exists() else None))
    # 2. Resumed, then killed with the 2nd temporary complete on disk but not yet renamed.
    r = _run(out, 4, resume=True, fault="before_rename:2")
    steps.append((r, check_checkpoint(out)))
    # 3. Resumed to the end.
    r = _run(out, 4, resume=True)
    steps.append((r, check_checkpoint(out)))
    return out, steps


def test_torn_checkpoint_write_leaves_the_previous_checkpoint_fault_test(killed_run):
    _, steps = killed_run
    r, ckpt = steps[0]
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    assert ckpt is not None and ckpt["update"] == 1  # untouched by the torn 2nd write


def test_kill_before_rename_leaves_the_previous_checkpoint_fault_test(killed_run):
    _, steps = killed_run
    r, ckpt = steps[1]
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    assert "resumed" in r.stdout and "update 1" in r.stdout
    assert ckpt["update"] == 2


def test_resume_after_kills_finishes_the_same_run_fault_test(killed_run):
    out, steps = killed_run
    r, ckpt = steps[2]
    assert r.returncode == 0, r.stderr[-3000:]
    assert "resumed" in r.stdout and "update 2" in r.stdout
    assert ckpt["update"] == 4 and ckpt["global_step"] == 4 * PER_UPDATE
    updates = progress_updates(out)
    assert updates[-1] == 4 and sorted(set(updates)) == list(range(1, 5))


def test_resume_logs_each_update_once_fault_test(killed_run):
    out, _ = killed_run
    assert progress_updates(out) == [1, 2, 3, 4]


def test_no_orphan_checkpoint_temporaries_after_resume_fault_test(killed_run):
    out, _ = killed_run
    assert not list(out.glob(".*.tmp"))


@pytest.mark.slow
def test_kill_9_at_random_times_then_resume_fault_test(tmp_path):
    """PAS_SLOW=1: 12 kill -9 at random times (some land inside checkpoint writes), each
    followed by a check of latest.pt and a resume; then a clean resume to the end."""
    rng = random.Random(3)
    out = tmp_path / "run"
    total = 40
    last = 0
    kills = 0
    for k in range(12):
        proc = subprocess.Popen(_cmd(out, total, resume=True), cwd=ROOT, env=_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(8.0, 30.0))  # start-up is ~5-15 s here: most kills land mid-run
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            kills += 1
        proc.wait()
        if (out / "latest.pt").exists():
            ckpt = check_checkpoint(out)
            assert ckpt["update"] >= last  # never goes back
            last = ckpt["update"]
    assert last > 0, "no checkpoint was ever written before a kill"
    r = _run(out, total, resume=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    ckpt = check_checkpoint(out)
    assert ckpt["update"] == total and ckpt["global_step"] == total * PER_UPDATE
    assert sorted(set(progress_updates(out))) == list(range(1, total + 1))
    print(f"{kills} kills, last checkpoint before the final resume at update {last}")
