"""bench/collapses.py: the collapse count read from a training run's progress.csv."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "collapses.py"


def _module():
    spec = importlib.util.spec_from_file_location("collapses", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_longest_stretch_by_hand():
    stretch = _module().longest_stretch
    assert stretch([]) == (0, 0)
    assert stretch([False, False]) == (0, 0)
    assert stretch([True]) == (0, 1)
    assert stretch([True, False, True, True, False, True]) == (2, 2)
    assert stretch([False, True, True, True]) == (1, 3)


def _write(path: Path, rows: list[tuple[int, str, str]]) -> None:
    lines = ["update,global_step,val_success_rate,val_timeout_rate"]
    lines += [f"{i},{step},{s},{t}" for i, (step, s, t) in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n")


def test_counts_collapsed_and_pacing_validations(tmp_path):
    run = tmp_path / "r0"
    run.mkdir()
    _write(run / "progress.csv", [
        (50_000, "0.00", "0.90"),    # before --skip: ignored
        (150_000, "0.40", "0.00"),
        (160_000, "", ""),           # an update without validation
        (200_000, "0.10", "0.50"),   # collapsed, pacing
        (250_000, "0.05", "0.10"),   # collapsed, crashing
        (300_000, "0.60", "0.00"),
        (350_000, "0.15", "0.30"),   # collapsed (<= 0.15), pacing (>= 0.3)
    ])
    out = subprocess.run([sys.executable, str(SCRIPT), str(run / "progress.csv")],
                         capture_output=True, text=True, check=True).stdout
    assert "| `r0` | 5 | 3 | 2 | 2 (200,000-250,000) | 350,000 |" in out


def test_refuses_a_file_that_is_not_a_progress_csv(tmp_path):
    bad = tmp_path / "progress.csv"
    bad.write_text("a,b\n1,2\n")
    res = subprocess.run([sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True)
    assert res.returncode != 0
    assert "not a pas.train progress.csv" in res.stderr


@pytest.mark.skipif(not (ROOT / "docs/results/quick_1h/kn_s0/progress.csv").exists(),
                    reason="committed records not present")
def test_committed_collapsed_run():
    path = ROOT / "docs/results/quick_1h/kn_s0/progress.csv"
    out = subprocess.run([sys.executable, str(SCRIPT), str(path)],
                         capture_output=True, text=True, check=True).stdout
    assert "| `kn_s0` | 37 | 20 | 11 | 13 (445,440-629,760) | 660,480 |" in out
