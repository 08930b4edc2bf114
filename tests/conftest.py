"""Shared test set-up: every test, and every subprocess a test starts, uses the working tree.

pytest puts python/ on sys.path (pyproject: pythonpath); command-line tests start
``python -m pas....`` in subprocesses, which see only PYTHONPATH, so it is set here too.

No silent skips in CI: with ``CI=true`` every skip is reported as a failure (a missing ROS, LCM,
Ray, imageio or ffmpeg, or the ROS build, would otherwise leave CI green without those tests),
except the long tests gated by ``PAS_SLOW=1``, whose skip reason names that variable.
tests/test_ci_skips.py checks both behaviours.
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

SLOW_GATE = "PAS_SLOW=1"  # the one skip reason CI accepts


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _skip_reason(longrepr) -> str:
    # A skip's longrepr is (file, line, "Skipped: reason"); anything else is not a skip.
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_skip(report) -> None:
    reason = _skip_reason(report.longrepr)
    if SLOW_GATE in reason:
        return
    report.outcome = "failed"
    report.longrepr = (f"skipped under CI=true ({reason}); only tests gated by {SLOW_GATE} may "
                       "skip in CI: install the missing piece or unset CI")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if in_ci() and report.skipped and not hasattr(report, "wasxfail"):
        _fail_skip(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if in_ci() and report.skipped:  # module-level pytest.skip / importorskip
        _fail_skip(report)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT
