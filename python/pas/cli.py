"""The one place where failures become exit statuses: every ``python -m pas.X`` goes through here.

Library code raises exceptions (``PasError`` and its subclasses for what the user must fix); the
entry point prints ``pas.X: message`` on stderr and exits with status 1, or 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from pas.util import PasError

__all__ = ["run", "positive_int", "nonneg_int"]


def run(main: Callable[[Sequence[str] | None], int | None], prog: str) -> None:
    """Calls ``main()`` and exits: with its return value, or 1 and one line for a ``PasError``
    or a missing file, or 130 on Ctrl-C."""
    try:
        code = main(None)
    except PasError as e:
        sys.exit(f"{prog}: {e}")
    except FileNotFoundError as e:
        sys.exit(f"{prog}: {e}")
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(code or 0)


def _int_at_least(lo: int, what: str):
    """An argparse type: an integer >= `lo`, else a message naming `what` was expected."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = lo - 1
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v
    return parse


positive_int = _int_at_least(1, "a positive integer")
nonneg_int = _int_at_least(0, "an integer >= 0")
