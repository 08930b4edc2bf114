"""``python -m pas.table``: the command line of :mod:`pas.eval.table`."""

from pas.cli import run
from pas.eval.table import main

if __name__ == "__main__":
    run(main, "pas.table")
