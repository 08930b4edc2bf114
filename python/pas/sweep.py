"""``python -m pas.sweep``: the command line of :mod:`pas.experiments.sweep`."""

from pas.cli import run
from pas.experiments.sweep import main

if __name__ == "__main__":
    run(main, "pas.sweep")
