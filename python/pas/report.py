"""``python -m pas.report``: the command line of :mod:`pas.eval.report`."""

from pas.cli import run
from pas.eval.report import main

if __name__ == "__main__":
    run(main, "pas.report")
