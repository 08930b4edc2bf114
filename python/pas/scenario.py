"""``python -m pas.scenario``: the command line of :mod:`pas.eval.scenario`."""

from pas.cli import run
from pas.eval.scenario import main

if __name__ == "__main__":
    run(main, "pas.scenario")
