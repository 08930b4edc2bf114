"""``python -m pas.generalize``: the command line of :mod:`pas.eval.generalize`."""

from pas.cli import run
from pas.eval.generalize import main

if __name__ == "__main__":
    run(main, "pas.generalize")
