"""``python -m pas.faults``: the command line of :mod:`pas.eval.faults`."""

from pas.cli import run
from pas.eval.faults import main

if __name__ == "__main__":
    run(main, "pas.faults")
