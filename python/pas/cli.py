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

def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v

def nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v
