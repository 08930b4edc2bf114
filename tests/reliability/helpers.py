"""Shared helpers of the reliability suite (budgets, finite checks, child processes)."""

from __future__ import annotations

import os
import resource

SLOW = os.environ.get("PAS_SLOW", "") not in ("", "0")


def scale(ci: int, slow: int) -> int:
    """An iteration budget: `ci` in CI, `slow` under PAS_SLOW=1; $PAS_FUZZ_ITERS overrides both."""
    if os.environ.get("PAS_FUZZ_ITERS"):
        return int(float(os.environ["PAS_FUZZ_ITERS"]))
    return slow if SLOW else ci


def peak_rss_kb() -> int:
    """Peak resident set size of this process so far [kB] (Linux ru_maxrss)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
