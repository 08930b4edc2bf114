"""Runs ``python -m MODULE ARGS...`` with fault-injection hooks on checkpoint writes.

    python tests/reliability/faults/run_with_faults.py pas.train --out DIR ...

$PAS_FAULT selects the fault, counted over this process's writes of files whose temporary name
contains $PAS_FAULT_FILE (default ``.latest.pt.``, the temporary of pas.config.atomic_write_bytes):
  partial:K        on the K-th write, write half of the bytes, flush, fsync, then SIGKILL itself
  before_rename:K  on the K-th write, let the whole temporary reach the disk (fsync), then SIGKILL
                   before os.replace can publish it
Unset: no fault (the parent may still kill -9 the process at a random time).
"""

import os
import runpy
import signal
import sys

FAULT = os.environ.get("PAS_FAULT", "")
MATCH = os.environ.get("PAS_FAULT_FILE", ".latest.pt.")
_count = 0


def _name(fd):
    try:
        return os.readlink(f"/proc/self/fd/{fd}")
    except OSError:
        return ""


def _die():
    os.kill(os.getpid(), signal.SIGKILL)


if FAULT:
    mode, k = FAULT.split(":")
    k = int(k)
    real_fdopen, real_fsync = os.fdopen, os.fsync

    class _HalfWriter:
        def __init__(self, fh):
            self._fh = fh

        def write(self, data):
            self._fh.write(data[: len(data) // 2])
            self._fh.flush()
            real_fsync(self._fh.fileno())
            _die()

        def __getattr__(self, name):
            return getattr(self._fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self._fh.__exit__(*exc)

    def fdopen(fd, *args, **kwargs):
        global _count
        fh = real_fdopen(fd, *args, **kwargs)
        if MATCH in _name(fd):
            _count += 1
            if mode == "partial" and _count == k:
                return _HalfWriter(fh)
        return fh

    def fsync(fd):
        real_fsync(fd)
        if mode == "before_rename" and MATCH in _name(fd) and _count == k:
            _die()

    os.fdopen, os.fsync = fdopen, fsync

module = sys.argv[1]
sys.argv = [module] + sys.argv[2:]
runpy.run_module(module, run_name="__main__", alter_sys=True)
