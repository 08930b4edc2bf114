"""The files that ship with pas, and the rule that finds them.

pas ships its presets (``configs/``), the LCM message definitions (``msgs/``), the driver's
launch files and parameters (``launch/``) and the shipped policies (``docs/results/pas_vae``,
``pas_vae_quick``, ``pas_vae_turtlebot``, ``pas_vae_robust``) as package data, in the folder
``pas/share`` of the installed package; a source build (``scripts/test.sh``) links the clone's folders there, so both
work the same way.

A relative path that a command is given, such as ``configs/quick.yaml``, is looked up

1. relative to the current folder (a clone, or the user's own files), then
2. inside the data folder: ``pas/share/configs/quick.yaml``, or ``$PAS_DATA_DIR`` when set.

So every command of the README works from a clone and from any other folder alike. Absolute
paths are taken as given.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["data_dir", "find_data", "shipped", "current_clone"]


def data_dir() -> Path:
    """The folder of pas's own data: ``$PAS_DATA_DIR``, else ``pas/share`` of this package."""
    env = os.environ.get("PAS_DATA_DIR")
    if env:
        return Path(env)
    import importlib.resources

    return Path(str(importlib.resources.files("pas"))) / "share"


def shipped(rel: str | os.PathLike) -> Path:
    """``rel`` (e.g. ``configs/quick.yaml``) inside the data folder; a clear error when the
    data folder or the file is missing."""
    root = data_dir()
    path = root / rel
    if path.exists():
        return path
    if not root.is_dir():
        raise FileNotFoundError(
            f"{root}: pas's data folder is missing (install the package with pip, or build the "
            f"clone with scripts/test.sh, which links configs/, msgs/, launch/ there)")
    raise FileNotFoundError(f"{rel}: not among pas's shipped files ({root})")


def find_data(path: str | os.PathLike) -> Path:
    """``path`` as given when it exists (absolute, or relative to the current folder); else, for a
    relative path, the same path inside the data folder when that exists; else ``path`` as given
    (so that the caller's own error names what the user wrote)."""
    p = Path(path).expanduser()
    if p.exists() or p.is_absolute():
        return p
    cand = data_dir() / p
    return cand if cand.exists() else p


def current_clone(start: str | os.PathLike | None = None) -> Path | None:
    """The clone of pas that holds ``start`` (default: the current folder), or None: the nearest
    folder at or above it with this project's ``pyproject.toml`` and ``msgs/``."""
    here = Path(start or os.getcwd()).resolve()
    for d in (here, *here.parents):
        proj = d / "pyproject.toml"
        if (d / "msgs").is_dir() and proj.is_file():
            try:
                if 'name = "pas"' in proj.read_text(errors="replace"):
                    return d
            except OSError:
                continue
    return None
