"""``python -m pas.evaluate``: the command line of :mod:`pas.eval.evaluate`."""

from pas.cli import run
from pas.eval.evaluate import main

if __name__ == "__main__":
    run(main, "pas.evaluate")
