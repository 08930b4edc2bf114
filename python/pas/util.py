"""Small helpers shared by every layer: the error type of user-facing failures and atomic writes.

Library functions raise ``PasError`` (or a subclass such as ``pas.config.ConfigError``) with a
message meant for the user; only the command-line entry points (``pas.cli.run``) turn it into
an exit status and one line on stderr.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

__all__ = ["PasError", "atomic_replace", "atomic_write_bytes", "default_file_mode"]


class PasError(Exception):
    """A failure whose message tells the user what to fix (bad input, missing file, ...)."""


def default_file_mode() -> int:
    """0o666 minus the process umask: the mode ``open()`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def _temporary_beside(path: Path, suffix: str) -> Iterator[tuple[int, str]]:
    """(fd, name) of a new temporary file beside `path`; on success it gets the mode ``open()``
    would give and replaces `path` in one step, on any failure it is removed."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    try:
        yield fd, tmp
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600; results are for everyone
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


@contextlib.contextmanager
def atomic_replace(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yields a temporary file beside `path` for a writer that takes a file name (a video
    encoder); it replaces `path` when the block ends, or is removed on a failure. Readers see
    the old file or the whole new one."""
    with _temporary_beside(Path(path), suffix) as (fd, tmp):
        os.close(fd)
        yield Path(tmp)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Writes `data` to `path` so that readers see the old file or the whole new one."""
    with _temporary_beside(Path(path), ".tmp") as (fd, _):
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
