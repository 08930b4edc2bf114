"""Where the CMake build put the ROS package (pas_driver, pas_fake_robot, launch files)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def ros_package_dir() -> Path | None:
    """``$PAS_ROS_PACKAGE_DIR``, else the newest ``build*/ros/pas_ros`` holding pas_driver."""
    env = os.environ.get("PAS_ROS_PACKAGE_DIR")
    if env:
        return Path(env)
    cands = sorted(ROOT.glob("build*/ros/pas_ros/pas_driver"), key=lambda p: p.stat().st_mtime)
    return cands[-1].parent if cands else None
