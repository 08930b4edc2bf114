"""No silent skips in CI (tests/conftest.py): with CI=true a skip fails the run, except the
PAS_SLOW=1 gate; without CI a missing piece skips as before.

Kinds: pytest run in a subprocess on small generated test files (a missing module, a module-level
skip, the slow gate) and on tests/test_ros_chain.py with roscore hidden from PATH.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

GENERATED = {
    "test_needs_missing.py": """
        import pytest

        def test_needs_a_missing_module():
            pytest.importorskip("pas_no_such_module_for_ci_check")
        """,
    "test_module_skip.py": """
        import pytest

        pytest.importorskip("pas_no_such_module_for_ci_check")

        def test_never_collected():
            pass
        """,
    "test_slow_gate.py": """
        import pytest

        def test_slow():
            pytest.skip("long test: run with PAS_SLOW=1")

        def test_passes():
            pass
        """,
}


def _pytest(args, cwd, ci: bool, path: str | None = None):
    env = {k: v for k, v in os.environ.items()
           if k not in ("CI", "PAS_SLOW", "PAS_ROS_PACKAGE_DIR")}
    if ci:
        env["CI"] = "true"
    if path is not None:
        env["PATH"] = path
    # tests/conftest.py loaded as a plugin, so that the generated files outside tests/ get its hooks
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests"), str(ROOT / "python")])
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
                           "-p", "conftest", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.fixture
def generated(tmp_path):
    for name, body in GENERATED.items():
        (tmp_path / name).write_text(textwrap.dedent(body))
    return tmp_path


def _count(out: str, word: str) -> int:
    last = out.strip().splitlines()[-1]  # "1 failed, 1 passed, 2 skipped in 0.1s"
    for part in last.replace("=", "").split(","):
        bits = part.split()
        if len(bits) >= 2 and bits[1].startswith(word):
            return int(bits[0])
    return 0


def test_skip_for_a_missing_piece_fails_in_ci(generated):
    r = _pytest([str(generated), "--continue-on-collection-errors"], generated, ci=True)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    # the missing module (test and module level) fails; the PAS_SLOW gate still skips
    assert _count(out, "failed") == 1 and _count(out, "error") == 1, out
    assert _count(out, "skipped") == 1 and _count(out, "passed") == 1, out
    assert "skipped under CI=true" in out and "pas_no_such_module_for_ci_check" in out


def test_skip_for_a_missing_piece_skips_outside_ci(generated):
    r = _pytest([str(generated)], generated, ci=False)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert _count(out, "skipped") == 3 and _count(out, "passed") == 1, out
    assert "failed" not in out.splitlines()[-1] and "error" not in out.splitlines()[-1]


def test_ci_without_ros_fails(tmp_path):
    """The ROS chain with roscore and roslaunch hidden from PATH: fails in CI, skips outside."""
    (tmp_path / "bin").mkdir()
    args = [str(ROOT / "tests" / "test_ros_chain.py"), "--collect-only"]
    r = _pytest(args, tmp_path, ci=True, path=str(tmp_path / "bin"))
    out = r.stdout + r.stderr
    assert r.returncode not in (0, 5), out  # 5: nothing collected, the silent case
    assert "skipped under CI=true" in out and "roscore" in out, out
    r = _pytest(args, tmp_path, ci=False, path=str(tmp_path / "bin"))
    out = r.stdout + r.stderr
    assert r.returncode in (0, 5) and "SKIPPED [1]" in out and "roscore" in out, out
