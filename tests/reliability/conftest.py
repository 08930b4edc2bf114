"""Reliability suite: property, stress, fuzz and fault-injection tests across the stack.

Sizes: by default (CI) every test runs a small, fixed-seed budget. ``PAS_SLOW=1`` runs the tests
marked ``@pytest.mark.slow`` (long stress, 1e6-message fuzzing, kill -9 loops) and switches
hypothesis to its large profile. See docs/reliability.md for the commands and measured figures.

``PAS_EXPECT_ASAN=1`` (set by scripts/sanitize.sh) makes the session fail unless ``pas._core`` is
the AddressSanitizer build, so a sanitizer run can never silently test the normal module.
"""

from __future__ import annotations

import os
import sys

import pytest
from hypothesis import HealthCheck, settings

from helpers import SLOW

# tests/reference.py (the slow NumPy reference of the laser and grids) is shared with tests/.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# CI: deterministic (derandomize) and no example database written into the checkout.
settings.register_profile(
    "ci", max_examples=60, deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile(
    "slow", max_examples=3000, deadline=None, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("slow" if SLOW else "ci")


def pytest_collection_modifyitems(config, items):
    if SLOW:
        return
    skip = pytest.mark.skip(reason="slow reliability test: run with PAS_SLOW=1")
    here = os.path.dirname(__file__)
    for item in items:
        if "slow" in item.keywords and str(item.fspath).startswith(here):
            item.add_marker(skip)


def pytest_sessionstart(session):
    if os.environ.get("PAS_EXPECT_ASAN") == "1":
        from pas import _core

        if "asan" not in _core.__file__:
            raise pytest.UsageError(f"PAS_EXPECT_ASAN=1 but pas._core is {_core.__file__}")

