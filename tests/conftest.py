"""Shared test set-up: every test, and every subprocess a test starts, uses the working tree.

pytest puts python/ on sys.path (pyproject: pythonpath); command-line tests start
``python -m pas....`` in subprocesses, which see only PYTHONPATH, so it is set here too.
"""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_src = str(ROOT / "python")
_tests = str(ROOT / "tests")
os.environ["PYTHONPATH"] = os.pathsep.join(
    [_src, _tests] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT
